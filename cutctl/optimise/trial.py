"""One trial of the full chain: generate(rho, seed) → execute → features.

:func:`run_trial` is a top-level function taking plain dataclasses, so it can be
sent to process pools (``spawn``/``forkserver``) and Ray workers by reference.
A trial that the robot cannot execute safely (:class:`ExecutionRefused`), whose
force signal is too short to fit the force model (:class:`NotEnoughDataError`),
whose HMM fit fails (:class:`SolverError`), or that yields non-finite features
is a *failed trial* with its reason; anything else wrong (a bad model file, a
bug) propagates and stops the run.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from typing import TYPE_CHECKING, Any

from cutctl.errors import ExecutionRefused, NotEnoughDataError, SolverError
from cutctl.optimise.bo import Evaluation, Evaluator
from cutctl.optimise.journal import ROLE_TRIAL, STATUS_FAILED, STATUS_OK
from cutctl.optimise.objectives import Features, Objective

if TYPE_CHECKING:
    from cutctl.skill.model import BehaviourModel
    from cutctl.trajectory import Trajectory


@dataclass(frozen=True)
class TrialSettings:
    """Everything a trial needs besides (rho, seed); plain data, picklable.

    Attributes:
        model: Behaviour-model JSON file (None: the shipped model).
        nominal: Nominal traj.npz (None: the generator's nominal excision).
        execute_options: Keyword arguments of ``cutctl.execute.pipeline.ExecuteOptions``
            (empty: its defaults).
        realism: Realism profile of the simulated executions, "lab" or "ideal"
            (:mod:`cutctl.sim.realism`); each trial seeds the sensor noise with its seed.
        scene: Scene TOML placing the phantom (``--scene``; None: ``robots/scene.toml``).
    """

    model: str | None = None
    nominal: str | None = None
    execute_options: Mapping[str, Any] = field(default_factory=dict)
    realism: str = "lab"
    scene: str | None = None

    def to_json(self) -> dict[str, Any]:
        """JSON-able form (journal headers compare it)."""
        return {"model": self.model, "nominal": self.nominal,
                "execute_options": dict(self.execute_options), "realism": self.realism,
                **({"scene": self.scene} if self.scene is not None else {})}


@dataclass(frozen=True)
class TrialResult:
    """Outcome of one trial.

    Attributes:
        rho: Behaviour parameter.
        seed: Trial seed (generator and force-model fit).
        status: ``"ok"`` or ``"failed"``.
        reason: Why it failed (None when ok).
        raw: Raw features (empty when failed).
        z: z-scored features (empty when failed).
        wall_s: Wall time of the trial [s].
        role: ``ROLE_TRIAL``, or on a robot ``ROLE_ABORTED`` (stopped before its end) or
            ``ROLE_REJECTED`` (its plan failed check; nothing moved).
    """

    rho: float
    seed: int
    status: str
    reason: str | None = None
    raw: Mapping[str, float] = field(default_factory=dict)
    z: Mapping[str, float] = field(default_factory=dict)
    wall_s: float = 0.0
    role: str = ROLE_TRIAL

    @property
    def ok(self) -> bool:
        """True when the trial succeeded."""
        return self.status == STATUS_OK


TrialFunction = Callable[[float, int, TrialSettings], TrialResult]


def run_trial(rho: float, seed: int, settings: TrialSettings) -> TrialResult:
    """Generate a trajectory for (rho, seed), execute it in simulation, extract features.

    Args:
        rho: Behaviour parameter in [1, 10].
        seed: Random seed of the generator (and of the force-model fit).
        settings: Model, nominal contour and execution options.

    Returns:
        The trial's result; failed trials carry their reason.
    """
    from cutctl.execute.pipeline import ExecuteOptions, execute_trajectory
    from cutctl.forces.features import features_from_log
    from cutctl.skill.generate import generate_trajectory

    start = time.perf_counter()
    try:
        trajectory = generate_trajectory(float(rho), seed=int(seed),
                                         model=_model(settings.model),
                                         nominal=_nominal(settings.nominal))
        options = ExecuteOptions(**{"realism": settings.realism, "noise_seed": int(seed),
                                    **dict(settings.execute_options)})
        panda, scene = _scene(settings.scene)
        execution = execute_trajectory(trajectory, options, panda=panda, scene=scene)
        if not execution.ok:
            error = execution.report.get("error") or "execution failed"
            return _failed(rho, seed, str(error), start)
        result = features_from_log(execution.log, seed=int(seed))
    except ExecutionRefused as exc:
        return _failed(rho, seed, exc.reason, start)
    except (NotEnoughDataError, SolverError) as exc:
        return _failed(rho, seed, str(exc), start)
    raw = {k: float(v) for k, v in result.raw.items()}
    z = {k: float(v) for k, v in result.z.items()}
    bad = [k for k, v in raw.items() if not math.isfinite(v)]
    if bad:
        return _failed(rho, seed, f"feature {bad[0]} is not finite", start)
    return TrialResult(float(rho), int(seed), STATUS_OK, None, raw, z,
                       time.perf_counter() - start)


@lru_cache(maxsize=4)
def _model(path: str | None) -> BehaviourModel | None:
    """The behaviour model at ``path`` (None: the generator's default), read once per process."""
    from cutctl.skill.model import load_model

    return None if path is None else load_model(path)


@lru_cache(maxsize=4)
def _scene(path: str | None) -> tuple[Any, Any]:
    """The Panda model and MuJoCo scene placed by ``path`` (None: the default), once."""
    from cutctl.execute.check import load_scene_file

    return load_scene_file(path)


@lru_cache(maxsize=4)
def _nominal(path: str | None) -> Trajectory | None:
    """The nominal trajectory at ``path`` (None: the default), read once per process."""
    from cutctl.trajectory import load_trajectory

    return None if path is None else load_trajectory(path)


def prepare_worker(settings: TrialSettings) -> None:
    """Load, once in this process, what every trial of ``settings`` reuses (the process
    pool's initializer): the chain's modules, the robot model and scene (keyed by the
    scene file: realism, tissue and execute options do not change them), the behaviour
    model and nominal, and the human reference of the features (an HMM fit of the human
    data, seconds: without this the first trial of each worker pays for it)."""
    from cutctl.forces.reference import reference_for
    from cutctl.forces.settings import default_settings
    from cutctl.skill.generate import generate_trajectory

    _scene(settings.scene)
    generate_trajectory(1.0, seed=0, model=_model(settings.model),
                        nominal=_nominal(settings.nominal))
    reference_for(default_settings())


def _failed(rho: float, seed: int, reason: str, start: float) -> TrialResult:
    return TrialResult(float(rho), int(seed), STATUS_FAILED, reason.splitlines()[0] if reason
                       else "failed", {}, {}, time.perf_counter() - start)


def objective_evaluator(objective: Objective, settings: TrialSettings,
                        trial_fn: TrialFunction = run_trial) -> Evaluator:
    """BO evaluator ``(rho, seed) -> Evaluation``: one trial scored by ``objective``."""

    def evaluate(rho: float, seed: int) -> Evaluation:
        result = trial_fn(rho, seed, settings)
        if not result.ok:
            return Evaluation.failure(result.reason or "failed", result.role)
        value = objective.score(Features(result.raw, result.z))
        return Evaluation.success(value, result.raw, result.z)

    return evaluate

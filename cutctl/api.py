"""The Python API: generate -> check -> execute -> features -> bo / sweep.

The functions the ``cutctl`` command line is a thin layer over (each command parses
its flags, calls one of these, prints and maps errors to exit codes)::

    traj = generate(rho=3.0, seed=1)                 # Trajectory (traj.save(path))
    traj = load_trajectory("traj.npz")
    chk = check(traj, robot_model="fr3")             # CheckResult: ok, reason, diagnosis
    run = execute(traj, out="run/", realism="lab")   # Run: status, report, log, out
    f = features(run)                                # FeatureResult: raw, z
    res = bo(objective="Smoothness", iterations=6, out="bo/")
    res = sweep(rho="1:10:4", seeds=2, out="sweep/")

Errors: bad input (a file, key, value or option) raises :class:`InputError` (a
``ValueError``) with the one-line message the command line prints after
``cutctl: error:``. A trajectory that cannot be executed safely is not an error: the
result's ``status`` is ``"failed"`` with the reason and diagnosis, and
``raise_for_status()`` raises :class:`cutctl.errors.RunFailed`.

Options: ``check`` and ``execute`` take the fields of
:class:`cutctl.execute.pipeline.ExecuteOptions` as keywords (``ik_backend``,
``tissue``, ``realism``, ``noise_seed``, ``robot_model``, ``task_limits``,
``ik_position_tolerance_m``, ...) or a whole ``options=`` record; that record is the
one set of execution options, so a field added to it is a keyword here too.
Units are SI as everywhere (m, s, rad, N).

This module sits on top of every package (it imports ``optimise``); nothing in
cutctl below the command modules imports it. Heavy modules (MuJoCo, Pinocchio,
hmmlearn) are imported by the functions that need them.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cutctl.errors import InputError, RunFailed
from cutctl.trajectory import Trajectory
from cutctl.trajectory import load_trajectory as _load_trajectory

if TYPE_CHECKING:
    from cutctl.execute.executor import Executor
    from cutctl.execute.pipeline import ExecuteOptions, ExecutionResult
    from cutctl.forces.features import FeatureResult
    from cutctl.forces.settings import ForceModelSettings
    from cutctl.optimise.bo import BOResult, BOSettings
    from cutctl.optimise.journal import JournalRecord
    from cutctl.robot.panda import PandaModel

PathLike = str | Path
TrajectoryLike = Trajectory | PathLike
# A robot in place of the simulation: (placed model, options) -> (executor, model with
# the robot's limits); cutctl.fci.cli.make_robot_executor for --robot HOST.
RobotFactory = Callable[["PandaModel", "ExecuteOptions"], "tuple[Executor, PandaModel]"]



# --------------------------------------------------------------------------- results

@dataclass
class _Outcome:
    """What :class:`CheckResult` and :class:`Run` share: a report, its log, a folder."""

    report: dict[str, Any]
    log: dict[str, np.ndarray] = field(default_factory=dict)
    out: Path | None = None

    @property
    def status(self) -> str:
        """``"ok"`` or ``"failed"`` (report.json's ``status``)."""
        return str(self.report["status"])

    @property
    def ok(self) -> bool:
        """True when nothing was refused and no limit was broken."""
        return self.status == "ok"

    @property
    def reason(self) -> str | None:
        """Why it failed (one line naming time, joint or axis), None when ok."""
        error = self.report.get("error")
        return None if error is None else str(error)

    @property
    def diagnosis(self) -> dict[str, Any] | None:
        """The cause of an IK refusal (``joint_limit | fully_extended | singular |
        velocity_saturation | out_of_reach``, time_s, joint, margin, message), or None."""
        return self.report.get("diagnosis")

    @property
    def margins(self) -> dict[str, Any]:
        """The reach margins along q_ref: minimum and time of σ_min [m/rad], reach [mm],
        joint limit [rad] (and which joint), combined (report.json's ``margins``)."""
        return dict(self.report.get("margins") or {})

    @property
    def limit_ratios(self) -> dict[str, float]:
        """Largest |value| / limit over the run and the 7 joints, per quantity
        (position, velocity, acceleration, jerk; torque, torque_rate once executed)."""
        return dict((self.report.get("limits") or {}).get("max_ratio") or {})

    @property
    def joint_margin_rad(self) -> float | None:
        """Closest approach of q_ref to a joint position limit [rad] (None: no IK ran)."""
        joint = self.margins.get("joint_limit_margin_rad")
        return None if joint is None else float(joint["min"])

    def describe(self) -> str:
        """One line: the status, and for a failure the reason and the diagnosis."""
        if self.ok:
            return "ok"
        text = f"refused: {self.reason}"
        diagnosis = self.diagnosis
        if diagnosis:
            joint = "" if diagnosis.get("joint") is None else f", joint {diagnosis['joint']}"
            text += (f" [cause {diagnosis['cause']} at t = {diagnosis['time_s']:.3f} s"
                     f"{joint}, margin {diagnosis['margin']:.4g} {diagnosis['margin_unit']}"
                     f" (threshold {diagnosis['threshold']:g})]")
        return text

    def raise_for_status(self) -> None:
        """Raise :class:`cutctl.errors.RunFailed` (reason, details, report) if failed."""
        if not self.ok:
            raise RunFailed(self.describe(), dict(self.report.get("error_details") or {}),
                            self.report)


@dataclass
class CheckResult(_Outcome):
    """Outcome of :func:`check`: every check made before motion, nothing simulated.

    Attributes:
        report: check's report.json content (``plan``, ``ik``, ``margins``, ``scene``,
            ``limits`` and, when refused, ``diagnosis`` and ``error_details``).
        log: The IK log (t, q_ref, qd_ref, pose_cmd, pose_ik, phase and the margins;
            empty when refused before the IK).
        out: The folder written (None: nothing written).
    """


@dataclass
class Run(_Outcome):
    """Outcome of :func:`execute`.

    Attributes:
        report: report.json's content (written as is when ``out`` is given).
        log: log.npz's arrays (DESIGN.md; empty when refused before the IK, the IK part
            when refused after it).
        out: The folder written (None: nothing written).
    """


# --------------------------------------------------------------------------- trajectories

def generate(rho: float, seed: int = 0, *, model: PathLike | None = None,
             nominal: TrajectoryLike | None = None) -> Trajectory:
    """A blade trajectory with behaviour ``rho`` from model T (``cutctl generate``).

    Args:
        rho: Behaviour parameter in [1, 10] (1: pronounced sawing, 10: smooth).
        seed: Non-negative random seed; the same seed gives the same trajectory.
        model: Behaviour-model JSON (default: the shipped one).
        nominal: Nominal trajectory or traj.npz (default: the nominal excision).

    Raises:
        InputError: rho outside [1, 10], a bad seed, model or nominal file.
    """
    from cutctl.skill.generate import generate_trajectory, validate_rho, validate_seed
    from cutctl.skill.model import load_model

    rho = validate_rho(rho)
    seed = validate_seed(seed)
    behaviour = load_model(model)
    contour = (nominal if nominal is None or isinstance(nominal, Trajectory)
               else _load_trajectory(nominal))
    return generate_trajectory(rho, seed=seed, model=behaviour, nominal=contour)


def load_trajectory(path: PathLike) -> Trajectory:
    """Read a traj.npz (DESIGN.md contract; InputError naming the key otherwise)."""
    return _load_trajectory(path)


def _trajectory(source: TrajectoryLike) -> tuple[Trajectory, str | None]:
    if isinstance(source, Trajectory):
        return source, None
    if isinstance(source, str | Path):
        return _load_trajectory(source), str(source)
    raise InputError(f"expected a Trajectory or a traj.npz path, got {type(source).__name__}")


# --------------------------------------------------------------------------- options

def execute_options(options: ExecuteOptions | None = None, **fields: Any) -> ExecuteOptions:
    """``options`` (default: the defaults) with ``fields`` replaced, checked.

    Raises:
        InputError: an unknown field, or a value out of its domain (a backend, tissue,
            realism or robot model not known, a non-positive tolerance, a negative noise
            seed, a tissue configuration that cannot be read).
    """
    from cutctl.execute.check import IK_BACKENDS
    from cutctl.execute.command import REALISM_NAMES
    from cutctl.execute.pipeline import ExecuteOptions
    from cutctl.robot.limits import ROBOT_MODELS
    from cutctl.sim.tissue.config import TISSUE_KINDS

    known = {f.name for f in dataclasses.fields(ExecuteOptions)}
    unknown = sorted(set(fields) - known)
    if unknown:
        raise InputError(f"unknown execute option {unknown[0]!r} (known: "
                         f"{', '.join(sorted(known))})")
    options = dataclasses.replace(options or ExecuteOptions(), **fields)
    for name, value, allowed in (("ik_backend", options.ik_backend, IK_BACKENDS),
                                 ("tissue", options.tissue, TISSUE_KINDS),
                                 ("realism", options.realism, REALISM_NAMES),
                                 ("robot_model", options.robot_model, ROBOT_MODELS)):
        if value not in allowed:
            raise InputError(f"{name} must be one of {', '.join(allowed)}, got {value!r}")
    for name in ("ik_position_tolerance_m", "ik_orientation_tolerance_rad"):
        value = getattr(options, name)
        if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
            raise InputError(f"{name} must be a positive number, got {value!r}")
    seed = options.noise_seed
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"--noise-seed must be non-negative, got {seed}")
    if options.task_limits is not None and not options.task_limits.cut_speed > 0:
        raise InputError(f"--cut-speed must be positive, got {options.task_limits.cut_speed:g}")
    if options.tissue_config is not None:  # refuse a bad file now, naming the key
        from cutctl.sim.tissue.config import load_tissue_config

        load_tissue_config(Path(options.tissue_config))
    return options


def _figure_format(figures: str) -> None:
    """Refuse a figure format other than :data:`cutctl.plotting.FIGURE_FORMATS`."""
    from cutctl.plotting import FIGURE_FORMATS

    if figures not in FIGURE_FORMATS:
        raise InputError(f"figures must be one of {', '.join(FIGURE_FORMATS)}, "
                         f"got {figures!r}")


def _out_dir(out: PathLike | None) -> Path | None:
    if out is None:
        return None
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise InputError(f"--out {path}: exists and is not a directory")
    return path


def _written_log(result: ExecutionResult) -> dict[str, np.ndarray]:
    from cutctl.execute.outputs import log_arrays

    return log_arrays(result.log)


# --------------------------------------------------------------------------- check

def check(trajectory: TrajectoryLike, *, robot_model: str | None = None,
          scene: PathLike | None = None, out: PathLike | None = None, plots: bool = True,
          figures: str = "png", always_log: bool = False,
          options: ExecuteOptions | None = None,
          **option_fields: Any) -> CheckResult:
    """Every check ``execute`` makes before motion, without simulating (``cutctl check``).

    Plans (ruckig timing, depth checks), tracks with the differential IK, checks the
    IK tolerance, the reach margins and the Franka limits of q_ref (the Panda's, or
    the FR3's).

    Args:
        trajectory: A Trajectory or a traj.npz path.
        robot_model: Whose limits: "panda" or "fr3" (None: ``options``' own, "panda").
        scene: Scene TOML placing the phantom (None: ``robots/scene.toml``).
        out: Folder for report.json (None: write nothing). The IK log and its plots
            are written too when refused or with ``always_log``.
        plots: Draw the plots with a written log.
        figures: The figures' format: "png", "pdf" or "svg" (:mod:`cutctl.plotting`).
        always_log: Write the log (and plots) when the check passes too.
        options: Execution options (:class:`cutctl.execute.pipeline.ExecuteOptions`).
        **option_fields: ExecuteOptions fields replacing ``options``' (e.g.
            ``ik_backend="mink"``, ``ik_position_tolerance_m=5e-4``).

    Returns:
        The result (``ok`` False with the reason and diagnosis when refused).

    Raises:
        InputError: a bad trajectory, scene, option or output folder.
    """
    start = time.perf_counter()
    traj, path = _trajectory(trajectory)
    if robot_model is not None:
        option_fields["robot_model"] = robot_model
    opts = execute_options(options, **option_fields)
    _figure_format(figures)
    out_dir = _out_dir(out)
    from cutctl.execute.check import load_placed_panda
    from cutctl.execute.pipeline import ExecutionResult, check_trajectory

    panda = load_placed_panda(scene)  # a dry run needs no MuJoCo (mink builds a scene)
    result = check_trajectory(traj, opts, panda=panda)
    if path is not None:
        result.report["trajectory"]["path"] = path
    result.report["check"] = {"dry_run": True, "simulated": False}
    if out_dir is not None:
        from cutctl.execute.outputs import write_outputs
        from cutctl.files import save_json_atomic

        try:
            out_dir.mkdir(parents=True, exist_ok=True)
            outputs_start = time.perf_counter()
            if result.ok and not always_log:
                write_outputs(ExecutionResult(result.ok, result.report, {}, result.timed),
                              out_dir, plots=False)
            else:
                write_outputs(result, out_dir, plots=plots, figure_format=figures)
            timing = result.report.setdefault("timing", {})
            timing.setdefault("stages", {})["outputs_s"] = time.perf_counter() - outputs_start
            timing["command_wall_s"] = time.perf_counter() - start
            save_json_atomic(out_dir / "report.json", result.report)
        except OSError as exc:
            raise InputError(f"--out {out_dir}: cannot write there ({exc.strerror})") from exc
    written = (out_dir is None or not (result.ok and not always_log))
    return CheckResult(result.report, _written_log(result) if written else {}, out_dir)


# --------------------------------------------------------------------------- execute

def execute(trajectory: TrajectoryLike, out: PathLike | None = None, *,
            realism: str | None = None, scene: PathLike | None = None, plots: bool = True,
            figures: str = "png", video: bool = False, quiet: bool = True,
            robot: RobotFactory | None = None,
            options: ExecuteOptions | None = None, **option_fields: Any) -> Run:
    """Plan, IK, check and execute a trajectory (``cutctl execute``).

    In the MuJoCo simulation (torque control, blade in the tissue phantom) by default,
    or on a robot given by ``robot``. With ``out`` it writes log.npz, report.json, the
    plots and the keyframe strip (``plots``) and the video (``video``).

    Args:
        trajectory: A Trajectory or a traj.npz path.
        out: Output folder (None: write nothing; the Run holds report and log).
        realism: "lab" or "ideal" (None: ``options``' own, "lab").
        scene: Scene TOML placing the phantom (None: ``robots/scene.toml``).
        plots: Draw the figures and the keyframe strip (with ``out``).
        figures: The figures' format: "png", "pdf" or "svg" (:mod:`cutctl.plotting`).
        video: Also render ``out``/excision.mp4 (needs OpenGL and ffmpeg).
        quiet: No progress bar and no rendering messages.
        robot: A robot in place of the simulation (:data:`RobotFactory`); no MuJoCo
            scene is built and nothing else runs beside it.
        options: Execution options (:class:`cutctl.execute.pipeline.ExecuteOptions`).
        **option_fields: ExecuteOptions fields replacing ``options``' (``tissue``,
            ``noise_seed``, ``robot_model``, ``ik_backend``, ...).

    Returns:
        The run; status "failed" with the reason (and diagnosis) when refused or when
        a limit was broken, never raised (``run.raise_for_status()`` raises).

    Raises:
        InputError: a bad trajectory, scene, option or output folder; no OpenGL for
            ``video``.
    """
    start = time.perf_counter()
    # mujoco binds an OpenGL platform when first imported and, unless told, loads GLFW
    # for it; the simulation needs none, and the keyframe strip and the video make their
    # own context (cutctl.render.gl). A set MUJOCO_GL wins.
    os.environ.setdefault("MUJOCO_GL", "disable")
    traj, path = _trajectory(trajectory)
    if realism is not None:
        option_fields["realism"] = realism
    if not quiet and "progress" not in option_fields:
        import sys

        option_fields["progress"] = sys.stderr.isatty()
    opts = execute_options(options, **option_fields)
    _figure_format(figures)
    from cutctl.execute.check import load_placed_panda, load_scene_file

    keyframes = figure_worker = None
    try:  # bad input or a refusal from here on: stop the children first
        # A bad scene file: InputError, nothing written. On a robot no MuJoCo scene.
        scene_model = None
        if robot is None:
            panda, scene_model = load_scene_file(scene)
        else:
            panda = load_placed_panda(scene)
        # The strip's and the figures' children, forked once the scene is read (before
        # the folder's check: a refusal there closes them, below).
        if out is not None and scene_model is not None and plots:
            from cutctl.execute.figure_worker import FigureWorker
            from cutctl.execute.keyframe_worker import KeyframeWorker

            keyframes = KeyframeWorker(scene_model.config)  # no GL here before the fork
            figure_worker = FigureWorker()
        out_dir = _out_dir(out)
        if video:
            if out_dir is None:
                raise InputError("video needs an output folder (out=)")
            from cutctl.render.command import require_gl

            require_gl()  # no OpenGL: refuse now (before out is made), not after the run
        if out_dir is not None:
            from cutctl.files import require_writable_dir

            require_writable_dir(out_dir, f"--out {out_dir}")  # now, not after the run
        from cutctl.execute.pipeline import execute_trajectory

        executor = None
        if robot is not None:  # a Franka over the FCI instead of the simulation
            executor, panda = robot(panda, opts)
        result = execute_trajectory(traj, opts, panda=panda, scene=scene_model,
                                    executor=executor)
        if path is not None:
            result.report["trajectory"]["path"] = path
    except BaseException:
        for worker in (figure_worker, keyframes):
            if worker is not None:
                worker.close()
        raise
    if out_dir is not None:
        _write_run(result, out_dir, plots, figures, keyframes, figure_worker, start)
        if video and "q_ref" in result.log:
            from cutctl.render.command import render_after_execute

            render_after_execute(out_dir, quiet=quiet)
    return Run(result.report, _written_log(result), out_dir)


def _write_run(result: ExecutionResult, out_dir: Path, plots: bool, figure_format: str,
               keyframes: Any, figure_worker: Any, start: float) -> None:
    """log.npz, the plots (in ``figure_format``), the strip and report.json (with the
    command's wall time)."""
    from cutctl.execute.outputs import write_outputs
    from cutctl.files import save_json_atomic

    plots_start = time.perf_counter()
    write_outputs(result, out_dir, plots=plots, keyframes=keyframes, figures=figure_worker,
                  figure_format=figure_format)
    total = time.perf_counter() - start
    timing = result.report.setdefault("timing", {})
    timing.setdefault("stages", {})["outputs_s"] = time.perf_counter() - plots_start
    timing["command_wall_s"] = total
    if "sim_s" in timing:
        timing["total_realtime_factor"] = timing["sim_s"] / total
    # Rewritten with the command's own wall time (atomic, so still never partial).
    save_json_atomic(out_dir / "report.json", result.report)


# --------------------------------------------------------------------------- features

def features(source: Run | Mapping[str, np.ndarray] | PathLike, *, seed: int = 0,
             config: PathLike | None = None,
             settings: ForceModelSettings | None = None) -> FeatureResult:
    """Force features (model F) of an executed run, its log.npz, or a log's arrays.

    Args:
        source: A :class:`Run`, a log.npz path, or the log arrays.
        seed: Seed of the HMM restarts (>= 0).
        config: Force-model settings TOML (default ``robots/force_model.toml``).
        settings: The settings themselves (in place of ``config``).

    Returns:
        Raw and z-scored (against the 18 human trials) Amplitude, Consistency,
        Smoothness, Energy, Confidence, with the HMM fit and the profiles.

    Raises:
        InputError: a bad log or settings file, a negative seed, a run without a
            simulated force (refused), or a force signal too short to fit.
    """
    from cutctl.files import load_npz
    from cutctl.forces.features import features_from_log
    from cutctl.forces.settings import default_settings, load_settings

    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"features: --seed must be an integer >= 0, got {seed}")
    if settings is None:
        settings = load_settings(config) if config is not None else default_settings()
    if isinstance(source, Run):
        log, what = source.log, "run" if source.out is None else f"log {source.out}"
    elif isinstance(source, str | Path):
        log, what = load_npz(Path(source), what="log"), f"log {source}"
    else:
        log, what = dict(source), "log"
    return features_from_log(log, settings, seed=int(seed), what=what)


# --------------------------------------------------------------------------- bo, sweep

@dataclass
class Study:
    """Outcome of :func:`bo` or :func:`sweep`.

    Attributes:
        records: Every evaluation (journal records: rho, seed, status, value, features).
        out: The output folder (journal, results, figures).
        files: The files written.
        result: The BO's result (posterior, best, recommended); None for a sweep.
        correlations: The sweep's Pearson r of rho against each feature; empty for a BO.
        bo_settings: The BO's settings (GP, EI, iterations); None for a sweep.
    """

    records: list[JournalRecord]
    out: Path
    files: list[Path]
    result: BOResult | None = None
    correlations: dict[str, dict[str, Any]] = field(default_factory=dict)
    bo_settings: BOSettings | None = None


def trial_settings(*, model: PathLike | None = None, nominal: PathLike | None = None,
                   ik_backend: str | None = None, tissue: str | None = None,
                   tissue_config: PathLike | None = None, scene: PathLike | None = None,
                   realism: str = "lab") -> Any:
    """The trial settings of a BO or sweep (``cutctl.optimise.trial.TrialSettings``),
    every file read and checked now (InputError), not in every trial."""
    from cutctl.optimise.trial import TrialSettings

    for option, value in (("model", model), ("nominal", nominal)):
        if value is not None and not Path(value).is_file():
            raise InputError(f"--{option} {value}: no such file")
    fields: dict[str, Any] = {}
    if ik_backend is not None:
        fields["ik_backend"] = ik_backend
    if tissue is not None:
        fields["tissue"] = tissue
    if tissue_config is not None:
        fields["tissue_config"] = str(Path(tissue_config).resolve())
    execute_options(realism=realism, **fields)  # the values and the tissue file
    if scene is not None:  # the file and the placement (each trial builds its scene)
        from cutctl.execute.check import load_placed_panda

        load_placed_panda(scene)
    return TrialSettings(model=None if model is None else str(model),
                         nominal=None if nominal is None else str(nominal),
                         execute_options=fields,
                         scene=None if scene is None else str(Path(scene).resolve()),
                         realism=realism)


def _journal_path(out: PathLike, resume: bool) -> Path:
    from cutctl.optimise.journal import JOURNAL_NAME

    if Path(out).exists() and not Path(out).is_dir():
        raise InputError(f"--out {out}: not a directory")
    path = Path(out) / JOURNAL_NAME
    if path.exists() and not resume:
        raise InputError(f"{path} already exists: add --resume to continue that run, "
                         "or choose another --out")
    return path


def _plot_reference() -> Any:
    """The human reference drawn in the sweep figure."""
    from cutctl.forces.reference import human_reference

    return human_reference()


def _require_chain() -> None:
    import importlib.util

    chain = ("cutctl.skill.generate", "cutctl.execute.pipeline", "cutctl.forces.features")
    missing = [m for m in chain if importlib.util.find_spec(m) is None]
    if missing:
        raise InputError(f"the simulation chain is not available ({', '.join(missing)} "
                         "missing)")


def bo(objective: str, iterations: int = 6, out: PathLike = "bo_out", *,
       target: float | None = None, seed: int = 0, epsilon: float = 2.0,
       noise: float | None = None, resume: bool = False, plots: bool = True,
       figures: str = "png",
       on_record: Callable[[JournalRecord, int], None] | None = None,
       robot_trial: Callable[[Any], Any] | None = None, **trial: Any) -> Study:
    """Bayesian optimisation of rho in [1, 10] for a force objective (``cutctl bo``).

    GP Matérn 2.5 (length scale 1), Expected Improvement (``epsilon`` in normalised
    objective units), first sample rho = 1; every evaluation (generate -> execute ->
    features) is journaled in ``out`` as it completes, so ``resume=True`` continues.

    Args:
        objective: Objective spec (a feature, ``FEATURE_z``, ``match:FEATURE``, an
            expert, ...; ``cutctl.optimise.objectives``).
        iterations: Total number of evaluations.
        out: Output folder (journal, bo_result.json, figures).
        target: Target of a ``match:`` objective.
        seed: Base seed of the trial seeds.
        epsilon: EI exploration margin.
        noise: GP observation noise variance, normalised (None: the near-noiseless
            default).
        resume: Continue the run journaled in ``out``.
        plots: Draw the figures.
        figures: The figures' format: "png", "pdf" or "svg".
        on_record: Called with (record, total) after each evaluation.
        robot_trial: Makes the trial that runs on a Franka from the trial settings
            (``cutctl.optimise.robot.RobotTrial``: one ``cutctl execute --robot`` per
            trial, after a prompt; its ``screen`` keeps candidates whose plan fails
            ``check`` out of the acquisition); None: simulated trials.
        **trial: :func:`trial_settings` keywords (model, nominal, ik_backend, tissue,
            tissue_config, scene, realism).

    Raises:
        InputError: a bad objective, setting, file or output folder.
    """
    import math

    from cutctl.optimise import trial as trials_module
    from cutctl.optimise.bo import BOSettings, run_bo
    from cutctl.optimise.gp import NOISE_VARIANCE
    from cutctl.optimise.objectives import parse_objective
    from cutctl.optimise.outputs import write_bo_outputs
    from cutctl.optimise.provenance import input_digests

    spec = parse_objective(objective, target=target)
    _figure_format(figures)
    noise = NOISE_VARIANCE if noise is None else noise
    if not math.isfinite(epsilon):
        raise InputError(f"--epsilon {epsilon} is not finite")
    if not (math.isfinite(noise) and noise > 0.0):
        raise InputError(f"--noise must be a finite variance > 0, got {noise}")
    settings = BOSettings(iterations=iterations, seed=seed, epsilon=epsilon,
                          noise_variance=noise)
    trials = trial_settings(**trial)
    journal = _journal_path(out, resume)
    _require_chain()
    robot = None if robot_trial is None else robot_trial(trials)
    config = {"objective": spec.describe(), "trial": trials.to_json(),
              "inputs": input_digests(trials),
              **({} if robot is None else {"robot": robot.describe()})}
    evaluate = (trials_module.objective_evaluator(spec, trials) if robot is None
                else trials_module.objective_evaluator(spec, trials, trial_fn=robot))
    result = run_bo(evaluate, settings, journal, config=config, resume=resume,
                    on_record=on_record, screen=None if robot is None else robot.screen)
    written = write_bo_outputs(out, result, settings, spec,
                               extra={"trial": trials.to_json(), "realism": trials.realism,
                                      "journal": str(journal)},
                               plot=plots, figure_format=figures)
    return Study(list(result.records), Path(out), written, result=result,
                 bo_settings=settings)


def sweep(rho: str | float | Sequence[float] = "1:10:19", seeds: int = 5,
          out: PathLike = "sweep_out", *,
          workers: int | None = None, ray: str | None = None, resume: bool = False,
          plots: bool = True, figures: str = "png", progress: bool = False,
          robot_trial: Callable[[Any], Any] | None = None, **trial: Any) -> Study:
    """Trials over a rho grid x seeds 0..seeds-1, Pearson r of rho against each feature
    (``cutctl sweep``).

    Args:
        rho: ``START:STOP:COUNT`` (inclusive), one value, or a sequence of values,
            in [1, 10].
        seeds: Seeds per rho.
        out: Output folder (journal, sweep.csv, correlations.json, figure).
        workers: Parallel workers (None: os.cpu_count(); 1: in this process).
        ray: "local" or a Ray cluster's address to run on Ray (None: a process pool).
        resume: Skip the trials already journaled in ``out``.
        plots: Draw the figure.
        figures: The figure's format: "png", "pdf" or "svg".
        progress: Show a progress bar.
        robot_trial: Makes the trial that runs on a Franka from the trial settings (as
            in :func:`bo`); the trials then run one at a time in this process.
        **trial: :func:`trial_settings` keywords.

    Raises:
        InputError: a bad grid, count, file or output folder; Ray not installed.
    """
    from cutctl.optimise.outputs import write_sweep_outputs
    from cutctl.optimise.sweep import import_ray, make_tasks, parse_rho_grid, run_sweep

    if isinstance(rho, str | int | float):
        rhos = parse_rho_grid(str(rho))
    else:
        from cutctl.skill.rho import validate_rho

        rhos = np.array([validate_rho(value) for value in rho], dtype=float)
        if rhos.size == 0:
            raise InputError("sweep: no rho values given")
    make_tasks(rhos, seeds)  # checks seeds
    _figure_format(figures)
    if workers is not None and workers < 1:
        raise InputError(f"--workers must be at least 1, got {workers}")
    backend = "pool"
    if ray is not None:
        if not ray.strip():
            raise InputError("--ray needs 'local' or a cluster address")
        import_ray()
        backend = "ray"
    trials = trial_settings(**trial)
    journal = _journal_path(out, resume)
    _require_chain()
    if robot_trial is not None:  # one trial at a time, in this process, between prompts
        records = run_sweep(rhos, seeds, journal, trials, backend="serial",
                            trial_fn=robot_trial(trials), resume=resume, progress=False)
    else:
        records = run_sweep(rhos, seeds, journal, trials, backend=backend, workers=workers,
                            ray_address=(ray or "local").strip(), resume=resume,
                            progress=progress)
    reference = _plot_reference() if plots else None
    table, written = write_sweep_outputs(out, records, reference, plot=plots,
                                         figure_format=figures)
    return Study(list(records), Path(out), written, correlations=table)

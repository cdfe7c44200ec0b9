"""Bayesian optimisation of the behaviour parameter rho (paper settings as defaults).

Loop (DESIGN "Bayesian optimisation"):

1. Evaluation 0 is at rho = 1 (the paper's first sample).
2. Evaluation i ≥ 1: fit a GP (Matérn ν = 5/2, ℓ = 1, fixed, normalised targets,
   :mod:`cutctl.optimise.gp`) to evaluations 0..i−1 and evaluate at the rho in
   [1, 10] that maximises Expected Improvement with ξ = ε = 2 (normalised units,
   :mod:`cutctl.optimise.acquisition`): a 901-point grid (step 0.01) refined by
   a bounded Brent search.
3. Stop after ``iterations`` evaluations in total (default 6, rho = 1
   included): "iterations" counts evaluations, not proposals after the first.

Result: two answers, because the objective is noisy (the force features vary
across seeds at a fixed rho):

- the **best observed** sample, the evaluation with the largest value: with
  noise it is partly the luckiest draw;
- the **recommended** rho, the maximiser of the GP posterior mean over
  [rho_min, rho_max] = [1, 10] (grid + Brent, like EI), with the posterior mean
  and sd there. With the default near-noiseless GP (``noise_variance`` = 1e−6,
  the paper's) the mean interpolates the samples and the two mostly agree; with
  ``noise_variance`` > 0 (``cutctl bo --noise VAR``, normalised target units,
  :mod:`cutctl.optimise.gp`) the mean averages neighbouring samples, and the
  recommendation lands closer to the true optimum than the best sample
  (tests/optimise/test_bo.py measures it on a noisy synthetic objective).

Trial seeds: evaluation i runs with seed ``trial_seed(seed, i)``, drawn from
``numpy.random.SeedSequence([seed, i])``, so every evaluation is a fresh
excision, reproducible from ``--seed``.

Failed evaluations (execution refused, too little force data) stay in the GP
with the worst successful value observed so far (0 while there is none), so
the search moves away from them instead of proposing the same rho again.

Robot runs (:mod:`cutctl.optimise.robot`) add two kinds of record
(:mod:`cutctl.optimise.journal` roles). An **aborted** trial (a fault, Ctrl-C, the
operator's skip) is journaled as failed and never given to the GP: it says nothing
about rho, and the same rho may be proposed again with the next seed. A **rejected**
candidate is one whose generated trajectory fails the pre-motion checks (``screen``,
``cutctl check``'s): it is journaled, and every rho within ``EXCLUSION_RADIUS`` = 0.1
of it is removed from the acquisition's domain (log EI = −∞ there), so BO never
proposes a rho whose plan was refused (the check's outcome depends on the seed's
sawing, so a neighbourhood is excluded, not a point). Neither counts towards
``iterations``; after ``MAX_REJECTIONS`` = 50 rejections (dry runs of seconds each; 50
radii cover 10 units of rho, the whole interval) the run stops.

Every completed evaluation goes to the journal at once; ``resume=True``
reloads it and continues with evaluation ``len(journal)``. Because a proposal
is a deterministic function of the journaled (rho, value, status) only, a
resumed run proposes exactly what an uninterrupted one would have. The
iteration count is not part of the journal header: resuming with a larger
``iterations`` extends a finished run.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cutctl.errors import ExecutionRefused, InputError
from cutctl.optimise.acquisition import (
    EPSILON,
    log_expected_improvement,
    maximise_on_interval,
)
from cutctl.optimise.gp import LENGTH_SCALE, NOISE_VARIANCE, GaussianProcess
from cutctl.optimise.journal import (
    ROLE_REJECTED,
    ROLE_TRIAL,
    STATUS_FAILED,
    STATUS_OK,
    Journal,
    JournalRecord,
    make_header,
)
from cutctl.skill.rho import RHO_MAX, RHO_MIN

EXCLUSION_RADIUS = 0.1  # [units of rho] domain removed about a rejected candidate
MAX_REJECTIONS = 50  # rejected candidates after which a run stops (each: one dry run)


@dataclass(frozen=True)
class BOSettings:
    """Settings of one BO run (paper defaults).

    Attributes:
        iterations: Total number of evaluations (first one at ``first_rho``).
        seed: Base seed of the trial seeds.
        rho_min: Lower end of the search interval.
        rho_max: Upper end of the search interval.
        first_rho: rho of evaluation 0.
        epsilon: EI margin ξ [normalised target units].
        length_scale: Matérn length scale ℓ [units of rho].
        noise_variance: GP observation noise σ_n² [normalised target units², i.e. a
            fraction of the observed objective values' variance]; 1e−6 (default)
            is the paper's near-noiseless GP.
        grid_points: Points of the EI grid on [rho_min, rho_max].
    """

    iterations: int = 6
    seed: int = 0
    rho_min: float = RHO_MIN
    rho_max: float = RHO_MAX
    first_rho: float = RHO_MIN
    epsilon: float = EPSILON
    length_scale: float = LENGTH_SCALE
    noise_variance: float = NOISE_VARIANCE
    grid_points: int = 901

    def __post_init__(self) -> None:
        if self.iterations < 1:
            raise InputError(f"iterations must be at least 1, got {self.iterations}")
        if self.seed < 0:
            raise InputError(f"seed must be non-negative, got {self.seed}")
        if not (RHO_MIN <= self.rho_min < self.rho_max <= RHO_MAX):
            raise InputError(f"rho interval [{self.rho_min}, {self.rho_max}] must lie in "
                             f"[{RHO_MIN}, {RHO_MAX}] and not be empty")
        if not self.rho_min <= self.first_rho <= self.rho_max:
            raise InputError(f"first rho {self.first_rho} is outside "
                             f"[{self.rho_min}, {self.rho_max}]")
        if not (self.epsilon >= 0.0 and math.isfinite(self.epsilon)):
            raise InputError(f"epsilon must be a finite number >= 0, got {self.epsilon}")
        if not (self.noise_variance > 0.0 and math.isfinite(self.noise_variance)):
            raise InputError(f"GP noise variance must be a finite number > 0, got "
                             f"{self.noise_variance}")
        if not (self.length_scale > 0.0 and math.isfinite(self.length_scale)):
            raise InputError(f"GP length scale must be a finite number > 0, got "
                             f"{self.length_scale}")
        if self.grid_points < 2:
            raise InputError(f"grid_points must be at least 2, got {self.grid_points}")

    def header_config(self) -> dict[str, Any]:
        """What a resumed run must share with the journal (all but ``iterations``)."""
        config = asdict(self)
        del config["iterations"]
        return config


@dataclass(frozen=True)
class Evaluation:
    """Result of evaluating the objective at one rho.

    Attributes:
        status: ``"ok"`` or ``"failed"``.
        value: Objective value (None when failed).
        reason: Why it failed.
        raw: Raw features (may be empty, e.g. for synthetic objectives).
        z: z-scored features.
        role: ``ROLE_TRIAL``, or ``ROLE_ABORTED`` for a trial stopped before its end
            (failed; never given to the GP).
    """

    status: str
    value: float | None = None
    reason: str | None = None
    raw: Mapping[str, float] = field(default_factory=dict)
    z: Mapping[str, float] = field(default_factory=dict)
    role: str = ROLE_TRIAL

    @classmethod
    def success(cls, value: float, raw: Mapping[str, float] | None = None,
                z: Mapping[str, float] | None = None) -> Evaluation:
        """A successful evaluation."""
        return cls(STATUS_OK, float(value), None, dict(raw or {}), dict(z or {}))

    @classmethod
    def failure(cls, reason: str, role: str = ROLE_TRIAL) -> Evaluation:
        """A failed evaluation (``role``: ``ROLE_ABORTED`` for an aborted trial)."""
        return cls(STATUS_FAILED, None, reason, role=role)


Evaluator = Callable[[float, int], Evaluation]
# (rho, seed) -> None when the candidate's plan passes the pre-motion checks, else why not.
Screen = Callable[[float, int], "str | None"]


@dataclass(frozen=True)
class PosteriorPoint:
    """The GP posterior at one rho, in the objective's units.

    Attributes:
        rho: Behaviour parameter.
        mean: Posterior mean μ(rho).
        std: Posterior standard deviation σ(rho) of the latent objective (≥ 0).
    """

    rho: float
    mean: float
    std: float

    def to_json(self) -> dict[str, float]:
        """{"rho", "posterior_mean", "posterior_std"}."""
        return {"rho": self.rho, "posterior_mean": self.mean, "posterior_std": self.std}


@dataclass(frozen=True)
class BOResult:
    """Outcome of a BO run.

    Attributes:
        records: Every evaluation, in order.
        best: The best observed (successful) evaluation (None if all failed).
        gp: GP fitted to all evaluations (None if there are none).
        recommended: The recommended rho: the maximiser of the posterior mean over
            [rho_min, rho_max], with the posterior there (None without a GP).
        best_posterior: The posterior at the best observed sample's rho (None
            without a best sample).
        evaluated_now: Number of evaluations run by this call (the rest came
            from the journal).
    """

    records: list[JournalRecord]
    best: JournalRecord | None
    gp: GaussianProcess | None
    recommended: PosteriorPoint | None
    best_posterior: PosteriorPoint | None
    evaluated_now: int


def trial_seed(base_seed: int, index: int) -> int:
    """Seed of evaluation ``index``: a 31-bit integer from SeedSequence([base, index])."""
    state = np.random.SeedSequence([int(base_seed), int(index)]).generate_state(1, np.uint32)
    return int(state[0] >> np.uint32(1))


def gp_training_data(records: Sequence[JournalRecord]) -> tuple[np.ndarray, np.ndarray]:
    """(rho, y) for the GP: failed evaluations get the worst successful value (0 if none);
    aborted trials and rejected candidates are left out."""
    records = [r for r in records if r.is_trial]
    ok_values = [r.value for r in records if r.ok and r.value is not None]
    fill = min(ok_values) if ok_values else 0.0
    x = np.array([r.rho for r in records], dtype=np.float64)
    y = np.array([r.value if (r.ok and r.value is not None) else fill for r in records],
                 dtype=np.float64)
    return x, y


def fit_gp(records: Sequence[JournalRecord], settings: BOSettings) -> GaussianProcess | None:
    """GP on the trials so far (None when there are none)."""
    if not any(r.is_trial for r in records):
        return None
    x, y = gp_training_data(records)
    return GaussianProcess(x, y, settings.length_scale, settings.noise_variance)


def excluded_mask(rho: np.ndarray, records: Sequence[JournalRecord]) -> np.ndarray:
    """True where ``rho`` lies within ``EXCLUSION_RADIUS`` of a rejected candidate."""
    rejected = np.array([r.rho for r in records if r.role == ROLE_REJECTED])
    if rejected.size == 0:
        return np.zeros(np.shape(rho), dtype=bool)
    distance = np.abs(np.asarray(rho, dtype=np.float64)[..., None] - rejected)
    return np.asarray(np.any(distance <= EXCLUSION_RADIUS, axis=-1))


def propose_next(records: Sequence[JournalRecord], settings: BOSettings) -> float:
    """The rho of the next evaluation, a deterministic function of ``records``.

    Before any trial: ``first_rho``, or, when a rejection excluded it, the smallest grid
    point still in the domain. Then the EI maximiser over the domain.

    Raises:
        ExecutionRefused: rejections have excluded the whole domain.
    """
    gp = fit_gp(records, settings)
    if gp is None:
        if not excluded_mask(np.array([settings.first_rho]), records)[0]:
            return settings.first_rho

        def log_prior(rho: np.ndarray) -> np.ndarray:  # flat: the first point left wins
            return np.where(rho >= settings.first_rho, 0.0, -1.0)

        objective = log_prior
    else:
        best = gp.normalise(gp.y_best)

        def log_ei(rho: np.ndarray) -> np.ndarray:
            mean, std = gp.predict_normalised(rho)
            return log_expected_improvement(mean, std, best, settings.epsilon)

        objective = log_ei

    def in_domain(rho: np.ndarray) -> np.ndarray:
        return np.where(excluded_mask(rho, records), -np.inf, objective(rho))

    with np.errstate(invalid="ignore"):  # Brent's steps at the domain's -inf edges
        rho = maximise_on_interval(in_domain, settings.rho_min, settings.rho_max,
                                   settings.grid_points)
    if excluded_mask(np.array([rho]), records)[0]:
        raise ExecutionRefused(f"no rho in [{settings.rho_min:g}, {settings.rho_max:g}] is "
                               "left whose plan passes check (every candidate rejected)",
                               {"stage": "check"})
    return rho


def best_record(records: Sequence[JournalRecord]) -> JournalRecord | None:
    """Successful evaluation with the largest value (the earliest on ties)."""
    best: JournalRecord | None = None
    for record in records:
        if not record.is_trial:
            continue
        if record.ok and record.value is not None and (best is None or record.value > (
                best.value if best.value is not None else -math.inf)):
            best = record
    return best


def posterior_at(gp: GaussianProcess, rho: float) -> PosteriorPoint:
    """The GP posterior mean and sd at one rho."""
    post = gp.predict(np.array([rho]))
    return PosteriorPoint(float(rho), float(post.mean[0]), float(post.std[0]))


def recommend(gp: GaussianProcess, settings: BOSettings) -> PosteriorPoint:
    """The recommended rho: argmax of the posterior mean over [rho_min, rho_max].

    Maximised like EI (:func:`maximise_on_interval`: ``grid_points`` grid, then
    a bounded Brent search around the best grid point; first on ties).
    """
    rho = maximise_on_interval(lambda x: gp.predict(x).mean, settings.rho_min,
                               settings.rho_max, settings.grid_points)
    return posterior_at(gp, rho)


def trial_count(records: Sequence[JournalRecord]) -> int:
    """Evaluations that count towards ``iterations`` (neither aborted nor rejected)."""
    return sum(r.is_trial for r in records)


def run_bo(evaluate: Evaluator, settings: BOSettings, journal_path: str | Path,
           config: Mapping[str, Any] | None = None, resume: bool = False,
           on_record: Callable[[JournalRecord, int], None] | None = None,
           screen: Screen | None = None) -> BOResult:
    """Run (or resume) Bayesian optimisation of rho.

    Args:
        evaluate: ``(rho, seed) -> Evaluation``; it may raise to abort the run
            (every evaluation completed before stays in the journal).
        settings: BO settings.
        journal_path: JSONL journal (created, or continued when ``resume``).
        config: Extra header content that a resumed run must match (the
            objective, the trial settings).
        resume: Continue the journal at ``journal_path`` if it exists.
        on_record: Called after each new evaluation with (record, total).
        screen: Pre-motion checks of a candidate (robot runs): a reason rejects it
            (journaled, excluded from the domain, not evaluated).

    Returns:
        The run's result.

    Raises:
        InputError: The journal exists and ``resume`` is False, or it was written
            by a different run (objective/settings), or it is corrupt.
    """
    header = make_header("bo", {"bo": settings.header_config(), **dict(config or {})})
    path = Path(journal_path)
    journal = Journal.open(path, header, resume)
    evaluated_now = 0
    with journal:
        records = journal.records
        _check_sequence(records, settings, path)
        while trial_count(records) < settings.iterations:
            index = len(records)
            rho = propose_next(records, settings)
            seed = trial_seed(settings.seed, index)
            start = time.perf_counter()
            rejection = None if screen is None else screen(rho, seed)
            if rejection is not None:
                record = JournalRecord(index, rho, seed, STATUS_FAILED, rejection, None, {}, {},
                                       time.perf_counter() - start, ROLE_REJECTED)
                journal.append(record)
                evaluated_now += 1
                if on_record is not None:
                    on_record(record, settings.iterations)
                if sum(r.role == ROLE_REJECTED for r in records) >= MAX_REJECTIONS:
                    raise ExecutionRefused(f"{MAX_REJECTIONS} candidates rejected by check; "
                                           f"the last: {rejection}", {"stage": "check"})
                continue
            outcome = evaluate(rho, seed)
            wall = time.perf_counter() - start
            value = outcome.value
            status = outcome.status
            reason = outcome.reason
            if status == STATUS_OK and (value is None or not math.isfinite(value)):
                status, value, reason = STATUS_FAILED, None, "objective value is not finite"
            record = JournalRecord(index, rho, seed, status, reason,
                                   value if status == STATUS_OK else None,
                                   dict(outcome.raw), dict(outcome.z), wall,
                                   outcome.role if status == STATUS_FAILED else ROLE_TRIAL)
            journal.append(record)
            evaluated_now += 1
            if on_record is not None:
                on_record(record, settings.iterations)
    gp = fit_gp(records, settings)
    best = best_record(records)
    return BOResult(list(records), best, gp,
                    None if gp is None else recommend(gp, settings),
                    None if gp is None or best is None else posterior_at(gp, best.rho),
                    evaluated_now)


def _check_sequence(records: Sequence[JournalRecord], settings: BOSettings, path: Path) -> None:
    for position, record in enumerate(records):
        if record.index != position or record.seed != trial_seed(settings.seed, position):
            raise InputError(f"journal {path}: evaluation {position} is out of sequence "
                             f"(index {record.index}, seed {record.seed})")

"""``cutctl calibrate``: fit the lab phantom to the 18 human excisions' force features.

The phantom must be the material the humans cut (DESIGN.md "Tissue model"), so
that the robot's force features, and the expert and z-score objectives built on
them, mean what they mean for the humans. Two things are fitted, in this order,
over a sweep of rho (:mod:`cutctl.optimise.sweep`'s machinery: the full chain
generate → execute in lab realism → features, in a process pool). What is
calibrated is the *lab* phantom: ``[heterogeneity]`` of the tissue file, its mean
toughness ``mean_toughness`` included; the ideal (homogeneous) phantom keeps
``cutting.fracture_toughness``, today's value, so that ``--realism ideal`` stays
today's world bit for bit.

1. **The heterogeneity** (``[heterogeneity]``: CV and correlation length of the
   toughness field, amplitude and cycle length of the stick–slip) to the *spread*
   of the human features: a small grid of candidates (the product of the values
   given), each run over the screening grid (every other rho of ``--rho``) and
   scored by

       J = Σ_{f ∈ C, S, E} ((med_r,f − med_h,f) / IQR_h,f)²
           + Σ_{f ∈ A, C, S, E} ln²(IQR_r,f / IQR_h,f),

   med and IQR (interquartile range) over the population of trials, robot (rho
   uniform over the grid, seeds: the operators' technique and the material) and
   human (the 18 trials: technique, material and sensor), A/C/S/E Amplitude,
   Consistency, Smoothness, Energy. Each candidate is scored *at the human median
   Amplitude*: A, C and E are linear in the force level (the HMM of a scaled
   profile has scaled regime means; S is scale-free), so the candidate's features
   are rescaled by k = med_h(A) / med_r(A) before J is taken, as if its
   toughness had been fitted already. The spread at a fixed rho then comes from
   the material (field, stick–slip) and the lab sensor only.
   With ``--objective coverage`` (the default, issue 20) the candidates are scored
   instead by how near the robot's trials come to *every* human trial: the robot's
   rescaled features are z-scored against the humans and, for each human h, d_h is
   the distance to its nearest robot trial in z over (A, C, S, E)
   (:func:`cutctl.optimise.profile_targets.coverage`, the ``match:SUBJECT``
   distance), scored by

       J_cov = √(mean_h d_h²),

   the root mean square of the 18 nearest distances (one human standard deviation
   per unit). The candidate grid then also spans the issue-20 mechanisms: the
   per-trial sheet-and-blade CV (``--between-cv``) and the lab phantom's relaxation
   time (``--relaxation-time``), each from its literature range (robots/tissue.toml).
2. **The force level** of the chosen candidate: the median Amplitude of the robot
   equals the human median (0.30).

Which of toughness and ``force_scale_N`` is held. The humans' profiles are
normalised to their data set's largest force, so the data fix only the force
level *relative to* that normalisation: toughness R and ``force_scale_N`` s enter
the features through R/s (the fracture part; the kerf-wall friction does not scale
with R). We **hold s = 10 N** (``robots/force_model.toml``: peaks under ~10 N map
onto the data set's largest force) **and fit R** (``heterogeneity.mean_toughness``),
because

- the calibrated tissue file is then the whole calibration: ``--tissue-config
  FILE`` carries it on its own, and the force model, its settings digest and the
  human z-scores stay one fixed yardstick for every phantom;
- the robot then cuts with the fitted material's forces in newtons, so what the
  execution reports under load (tracking, joint torques, limits) is for the
  material the humans cut, not for a renormalised one;
- the fitted R can be checked against physics: cutting toughness of skin is
  ~1-3 kJ/m² (porcine skin 1.14 kJ/m²; robots/tissue.toml), whereas any s is
  "plausible".

The price: Amplitude is affine, not linear, in R (friction is a constant offset),
so the fit is a 1-D root find, med_r(A)(R) = med_h(A), by the secant method: the
first step assumes A = A_friction + A_fracture·R/R₀ with the fracture share of the
force measured on the kinematic nominal excision (no simulation), later steps are
secants through the last two sweeps; it stops within ``--tolerance`` (3 %). The
last step's sweep over the full grid is the validation the report gives: median
Amplitude against the human median, the mean of every feature at every rho
against the human range, the trial-to-trial spread at a fixed rho, and the
Pearson r of rho with each feature.

Every sweep is journaled under ``--work`` (a ``cutctl sweep`` journal: same
header, so a killed calibration resumes where it stopped). The written file is
the base configuration (``--tissue-config``, default ``robots/tissue.toml``)
with the fitted values and a header block documenting the fit; it is validated
by the loader before it replaces ``-o``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import re
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cutctl.errors import ConfigError, InputError
from cutctl.optimise.journal import Journal, JournalRecord
from cutctl.optimise.objectives import FEATURE_NAMES

if TYPE_CHECKING:
    from cutctl.optimise.sweep import Task
    from cutctl.optimise.trial import TrialSettings

LEVEL_FEATURES = ("Consistency", "Smoothness", "Energy")
SPREAD_FEATURES = ("Amplitude", "Consistency", "Smoothness", "Energy")
FORCE_LINEAR_FEATURES = ("Amplitude", "Consistency", "Energy")  # scale with the force level
MAX_TOUGHNESS = 20000.0  # [J/m^2] refuse to fit beyond (tearing energies of skin: 10-30 kJ/m^2)
HEADER_BEGIN = "# --- calibration (written by cutctl calibrate) ---"
HEADER_END = "# --- end of calibration ---"


@dataclass(frozen=True)
class Population:
    """Median and interquartile range of each feature over a population of trials.

    Attributes:
        median: Feature -> median.
        iqr: Feature -> 75th minus 25th percentile (linear interpolation).
        n: Number of trials.
    """

    median: Mapping[str, float]
    iqr: Mapping[str, float]
    n: int

    @classmethod
    def of(cls, values: Mapping[str, Sequence[float] | np.ndarray]) -> Population:
        """Population statistics of ``values`` (feature -> values over trials)."""
        arrays = {k: np.asarray(v, dtype=float) for k, v in values.items()}
        n = min((a.size for a in arrays.values()), default=0)
        if n == 0:
            raise InputError("calibration: no successful trial to take statistics of")
        return cls({k: float(np.median(a)) for k, a in arrays.items()},
                   {k: float(np.subtract(*np.percentile(a, [75, 25]))) for k, a in arrays.items()},
                   n)


def human_values() -> dict[str, np.ndarray]:
    """The 18 human trials' raw features."""
    from cutctl.forces.reference import human_reference

    return {k: np.asarray(v, dtype=float) for k, v in human_reference().features.items()}


def robot_values(records: Sequence[JournalRecord]) -> dict[str, np.ndarray]:
    """Raw features of the successful trials (feature -> values)."""
    ok = [r for r in records if r.ok and all(math.isfinite(r.raw.get(k, math.nan))
                                             for k in FEATURE_NAMES)]
    return {k: np.array([r.raw[k] for r in ok]) for k in FEATURE_NAMES}


def rescale_force_level(values: Mapping[str, np.ndarray], factor: float) -> dict[str, np.ndarray]:
    """Features of the same trials with every force multiplied by ``factor``.

    Amplitude, Consistency and Energy are linear in the force (the normalised
    profile, its virtual velocity and the HMM regime means scale with it),
    Smoothness is scale-free, and Confidence = z(Smoothness) + z(Consistency) is
    recomputed from the rescaled Consistency with the human z-score statistics
    (:func:`cutctl.forces.model_fit.score_features`).
    """
    from cutctl.forces.feature_names import MODEL_FEATURES
    from cutctl.forces.model_fit import score_features
    from cutctl.forces.reference import human_reference

    out = {k: np.asarray(v, dtype=float).copy() for k, v in values.items()}
    for name in FORCE_LINEAR_FEATURES:
        out[name] = out[name] * factor
    if not all(name in out for name in MODEL_FEATURES):
        return out
    ref = human_reference()
    out["Confidence"] = np.array([
        score_features({name: out[name][i] for name in MODEL_FEATURES}, ref.mean,
                       ref.std)[0]["Confidence"] for i in range(out["Smoothness"].size)])
    return out


def coverage_objective(values: Mapping[str, np.ndarray]) -> tuple[float, dict[str, float]]:
    """J_cov of the module docstring of robot raw features (already at the force level
    wanted) and its terms (``median``, ``max``: the median and largest d_h)."""
    from cutctl.forces.feature_names import MODEL_FEATURES
    from cutctl.forces.reference import human_reference
    from cutctl.optimise.profile_targets import coverage, feature_matrix

    ref = human_reference()
    robot_z = {name: (np.asarray(values[name], dtype=float) - ref.mean[name]) / ref.std[name]
               for name in MODEL_FEATURES}
    cover = coverage(feature_matrix(ref.z), feature_matrix(robot_z))
    return (float(np.sqrt(np.mean(cover.distance ** 2))),
            {"median": cover.median, "max": cover.worst})


def spread_objective(robot: Population, human: Population) -> tuple[float, dict[str, float]]:
    """J of the module docstring and its terms (``level:F``, ``spread:F``)."""
    terms: dict[str, float] = {}
    for name in LEVEL_FEATURES:
        terms[f"level:{name}"] = ((robot.median[name] - human.median[name])
                                  / human.iqr[name]) ** 2
    for name in SPREAD_FEATURES:
        ratio = max(robot.iqr[name], 1e-12) / human.iqr[name]
        terms[f"spread:{name}"] = math.log(ratio) ** 2
    return float(sum(terms.values())), terms


@dataclass(frozen=True)
class ToughnessStep:
    """One evaluation of the force-level fit: toughness [J/m²] and median Amplitude."""

    toughness: float
    amplitude: float


@dataclass(frozen=True)
class ToughnessFit:
    """Result of :func:`fit_toughness`.

    Attributes:
        toughness: Fitted R [J/m²] (the last step's).
        steps: Every evaluation, in order.
        converged: The last step's median Amplitude is within the tolerance.
    """

    toughness: float
    steps: tuple[ToughnessStep, ...]
    converged: bool


def fit_toughness(evaluate: Callable[[float], float], target: float, start: ToughnessStep,
                  first_guess: float, tolerance: float = 0.03, max_steps: int = 3,
                  upper: float = MAX_TOUGHNESS) -> ToughnessFit:
    """Secant root find of ``evaluate(R) = target`` (median Amplitude as a function of R).

    Args:
        evaluate: R [J/m²] -> median Amplitude (a sweep at that toughness).
        target: The human median Amplitude.
        start: An evaluation already made (R₀, A(R₀)).
        first_guess: The first R to evaluate.
        tolerance: Stop when |A / target − 1| <= tolerance.
        max_steps: Most evaluations made here (besides ``start``).
        upper: Largest R tried [J/m²].

    Returns:
        The fit; ``converged`` False when ``max_steps`` ran out (the last step is kept).

    Raises:
        InputError: The root cannot be bracketed within (0, ``upper``].
    """
    steps = [start]
    if abs(start.amplitude / target - 1.0) <= tolerance:
        return ToughnessFit(start.toughness, tuple(steps), True)
    guess = first_guess
    for _ in range(max_steps):
        if not (0.0 < guess <= upper and math.isfinite(guess)):
            raise InputError(f"calibration: the force-level fit left (0, {upper:g}] J/m^2 "
                             f"(next toughness {guess:g}); the phantom cannot reach the human "
                             "median Amplitude")
        step = ToughnessStep(guess, float(evaluate(guess)))
        steps.append(step)
        if abs(step.amplitude / target - 1.0) <= tolerance:
            return ToughnessFit(step.toughness, tuple(steps), True)
        a, b = steps[-2], steps[-1]
        if b.amplitude == a.amplitude:
            guess = b.toughness * target / b.amplitude  # no slope: proportional step
        else:
            guess = b.toughness + (target - b.amplitude) * (b.toughness - a.toughness) / (
                b.amplitude - a.amplitude)
    return ToughnessFit(steps[-1].toughness, tuple(steps), False)


def fracture_share(config: Any, toughness: float) -> float:
    """Fraction of the cutting model's in-plane force that is fracture at toughness R
    [J/m²] (homogeneous), on the nominal excision with 2 Hz sawing driven kinematically
    (:mod:`cutctl.sim.tissue.drive`)."""
    from cutctl.sim.tissue.cutting import CuttingModel
    from cutctl.sim.tissue.drive import Sawing, excision

    model = CuttingModel(replace(config.cutting, fracture_toughness=float(toughness)),
                         config.phantom, config.blade)
    motion = excision(sawing=Sawing(frequency=2.0))
    fracture = friction = 0.0
    dt = float(motion.t[1] - motion.t[0])
    for k in range(len(motion)):
        if model.wrench(motion.state(k), dt).in_tissue:
            diag = model.diagnostics()
            fracture += diag.fracture_force
            friction += diag.friction_force
    total = fracture + friction
    return fracture / total if total > 0.0 else 1.0


# ----------------------------------------------------------------------------- files


def set_toml_values(text: str, values: Mapping[tuple[str, str], float]) -> str:
    """``text`` with the value of each ``[table] key = value`` line replaced.

    The line's trailing comment and every other line are kept.

    Raises:
        ConfigError: A key is not found exactly once in its table.
    """
    lines = text.split("\n")
    table = None
    found: dict[tuple[str, str], int] = {}
    for i, line in enumerate(lines):
        header = re.match(r"^\s*\[([A-Za-z0-9_]+)\]\s*(#.*)?$", line)
        if header:
            table = header.group(1)
            continue
        match = re.match(r"^(\s*)([A-Za-z0-9_]+)(\s*=\s*)([^#]*?)(\s*)(#.*)?$", line)
        if match and table is not None and (table, match.group(2)) in values:
            key = (table, match.group(2))
            found[key] = found.get(key, 0) + 1
            value = values[key]
            comment = match.group(6) or ""
            new_value = repr(float(value))
            lines[i] = (f"{match.group(1)}{match.group(2)}{match.group(3)}{new_value}"
                        + (max(1, len(match.group(4)) + len(match.group(5)) - len(new_value))
                           * " " + comment if comment else ""))
    for key in values:
        if found.get(key) != 1:
            raise ConfigError(f"tissue config: key {key[0]}.{key[1]} found "
                              f"{found.get(key, 0)} times (expected once)")
    return "\n".join(lines)


def with_header(text: str, header_lines: Sequence[str]) -> str:
    """``text`` with its calibration header block (if any) replaced by ``header_lines``."""
    pattern = re.compile(re.escape(HEADER_BEGIN) + r".*?" + re.escape(HEADER_END) + r"\n?",
                         re.S)
    text = pattern.sub("", text)
    block = "\n".join([HEADER_BEGIN, *(f"# {line}" if line else "#" for line in header_lines),
                       HEADER_END])
    return block + "\n" + text


def write_config_atomic(path: Path, text: str) -> None:
    """Validate ``text`` as a tissue configuration, then write it to ``path`` atomically.

    The text is written to :func:`cutctl.files.atomic_path`'s temporary file, read back
    with :func:`~cutctl.sim.tissue.config.load_tissue_config` and only then renamed onto
    ``path``.

    Raises:
        ConfigError: ``text`` is not a valid tissue configuration (the message names
            ``path``, not the temporary file); ``path`` is left as it was.
    """
    from cutctl.files import atomic_path
    from cutctl.sim.tissue.config import load_tissue_config

    with atomic_path(path) as temporary:
        temporary.write_text(text)
        try:
            load_tissue_config(temporary)
        except ConfigError as exc:
            raise ConfigError(str(exc).replace(str(temporary), str(path))) from None


# ----------------------------------------------------------------------------- sweeps


@dataclass(frozen=True)
class Batch:
    """One sweep of the calibration: a tissue file over a rho grid × seeds.

    Attributes:
        name: Label (journal file stem).
        tissue_config: The tissue file the trials use.
        rhos: rho grid.
        seeds: Seeds 0..seeds−1 per rho.
    """

    name: str
    tissue_config: Path
    rhos: tuple[float, ...]
    seeds: int


@dataclass
class CalibrationSettings:
    """How to calibrate.

    Attributes:
        rhos: Validation grid (the screening uses every other value).
        seeds: Seeds per rho.
        workers: Process-pool workers.
        realism: Realism profile of the executions: lab (the phantom calibrated is the
            lab's heterogeneous one; the ideal phantom is today's, left alone).
        cv: Candidate toughness CVs.
        correlation_length: Candidate correlation lengths [m].
        stick_slip_amplitude: Candidate stick–slip amplitudes.
        stick_slip_length: Candidate stick–slip cycle lengths [m].
        between_trial_cv: Candidate sheet-and-blade CVs (empty: the base's).
        relaxation_time: Candidate lab relaxation times [s] (empty: the base's).
        objective: ``coverage`` (J_cov) or ``spread`` (J) scores the candidates.
        tolerance: Relative tolerance of the median Amplitude.
        max_steps: Most force-level sweeps after the screening.
        execute_options: Further ExecuteOptions keywords of every trial.
    """

    rhos: tuple[float, ...]
    seeds: int = 2
    workers: int = 2
    realism: str = "lab"
    cv: tuple[float, ...] = (0.25, 0.5)
    correlation_length: tuple[float, ...] = (0.005,)
    stick_slip_amplitude: tuple[float, ...] = (0.2, 0.4)
    stick_slip_length: tuple[float, ...] = (0.0025,)
    between_trial_cv: tuple[float, ...] = ()
    relaxation_time: tuple[float, ...] = ()
    objective: str = "coverage"
    tolerance: float = 0.03
    max_steps: int = 3
    execute_options: Mapping[str, Any] = field(default_factory=dict)


def run_batches(batches: Sequence[Batch], settings: CalibrationSettings, work: Path,
                log: Callable[[str], None] = print) -> dict[str, list[JournalRecord]]:
    """Run every batch's trials in one process pool, journaling each batch as a sweep.

    Each batch's journal (``work/<name>.jsonl``) has the header ``cutctl sweep``
    would write for the same trials, so a rerun resumes it.
    """
    from cutctl.optimise.sweep import make_tasks, run_trials, sweep_header, trial_record
    from cutctl.optimise.trial import TrialSettings, run_trial

    journals: dict[str, Journal] = {}
    pending: list[tuple[str, Task, TrialSettings]] = []
    try:
        for batch in batches:
            config = str(Path(batch.tissue_config).resolve())  # as cutctl sweep records it
            trial = TrialSettings(realism=settings.realism, execute_options={
                **dict(settings.execute_options), "tissue_config": config})
            header = sweep_header(batch.rhos, batch.seeds, trial, run_trial)
            path = work / f"{batch.name}.jsonl"
            journal = Journal.open(path, header, resume=True)
            journals[batch.name] = journal
            done = {r.index for r in journal.records}
            pending += [(batch.name, task, trial) for task in make_tasks(batch.rhos, batch.seeds)
                        if task.index not in done]
        total, start = len(pending), time.perf_counter()
        if pending:
            log(f"calibrate: {total} trials on {settings.workers} workers "
                f"({', '.join(b.name for b in batches)})")
        jobs = [(task, trial) for _, task, trial in pending]
        for finished_count, (position, result) in enumerate(
                run_trials(jobs, run_trial, settings.workers), start=1):
            name, task, _ = pending[position]
            journals[name].append(trial_record(task, result))
            if settings.workers > 1 and (finished_count % 10 == 0 or finished_count == total):
                log(f"  {finished_count}/{total} trials [{time.perf_counter() - start:.0f} s]")
        return {name: sorted(j.records, key=lambda r: r.index) for name, j in journals.items()}
    finally:
        for journal in journals.values():
            journal.close()


# ----------------------------------------------------------------------------- driver


@dataclass
class Candidate:
    """One heterogeneity candidate and its screening result."""

    name: str
    heterogeneity: Any  # HeterogeneityParameters
    objective: float = math.nan
    terms: dict[str, float] = field(default_factory=dict)
    amplitude: float = math.nan
    failed: int = 0


def candidate_grid(settings: CalibrationSettings, base: Any) -> list[Candidate]:
    """The product of the candidate values, on the base ``[heterogeneity]``."""
    out = []
    for cv, length, amplitude, cycle, between, tau in itertools.product(
            settings.cv, settings.correlation_length, settings.stick_slip_amplitude,
            settings.stick_slip_length, settings.between_trial_cv or (base.between_trial_cv,),
            settings.relaxation_time or (base.relaxation_time,)):
        het = replace(base, toughness_cv=float(cv), correlation_length=float(length),
                      stick_slip_amplitude=float(amplitude), stick_slip_length=float(cycle),
                      between_trial_cv=float(between), relaxation_time=float(tau))
        name = (f"cv{cv:g}_l{length * 1e3:g}mm_a{amplitude:g}_ls{cycle * 1e3:g}mm"
                + (f"_b{between:g}_tau{tau:g}s" if settings.between_trial_cv
                   or settings.relaxation_time else "")).replace(".", "p")
        out.append(Candidate(name, het))
    return out


def heterogeneity_values(het: Any, toughness: float) -> dict[tuple[str, str], float]:
    """The TOML values a candidate (at the lab phantom's mean toughness R) sets."""
    return {("heterogeneity", "mean_toughness"): float(toughness),
            ("heterogeneity", "toughness_cv"): het.toughness_cv,
            ("heterogeneity", "correlation_length"): het.correlation_length,
            ("heterogeneity", "stick_slip_amplitude"): het.stick_slip_amplitude,
            ("heterogeneity", "stick_slip_length"): het.stick_slip_length,
            ("heterogeneity", "between_trial_cv"): het.between_trial_cv,
            ("heterogeneity", "relaxation_time"): het.relaxation_time}


def per_rho_statistics(records: Sequence[JournalRecord]) -> dict[str, dict[str, Any]]:
    """Per rho of the grid (key ``f"{rho:g}"``, rho ascending): the number of successful
    trials ``n`` and, per feature, the ``mean`` and sample standard deviation ``sd``
    (ddof 1; None for a single trial) of the raw features and the mean of the z-scored
    ones ``mean_z``. Failed trials are left out."""
    by_rho: dict[float, list[JournalRecord]] = {}
    for r in records:
        if r.ok:
            by_rho.setdefault(round(r.rho, 9), []).append(r)
    table: dict[str, dict[str, Any]] = {}
    for rho in sorted(by_rho):
        group = by_rho[rho]
        table[f"{rho:g}"] = {
            "n": len(group),
            "mean": {k: float(np.mean([r.raw[k] for r in group])) for k in FEATURE_NAMES},
            "sd": {k: float(np.std([r.raw[k] for r in group], ddof=1)) if len(group) > 1
                   else None for k in FEATURE_NAMES},
            "mean_z": {k: float(np.mean([r.z[k] for r in group])) for k in FEATURE_NAMES}}
    return table


def validation_figures(records: Sequence[JournalRecord]) -> dict[str, Any]:
    """The targets of issue 12 on one sweep (see the module docstring)."""
    from cutctl.optimise.sweep import correlations

    human = human_values()
    values = robot_values(records)
    ok = [r for r in records if r.ok]
    per_rho: dict[str, dict[str, Any]] = {}
    inside_all = True
    for key, stats in per_rho_statistics(ok).items():
        inside = {k: bool(human[k].min() <= stats["mean"][k] <= human[k].max())
                  for k in FEATURE_NAMES}
        inside_all &= all(inside.values())
        per_rho[key] = {"n": stats["n"], "mean": stats["mean"], "sd": stats["sd"],
                        "inside_human_range": inside}
    median_a = float(np.median(values["Amplitude"])) if values["Amplitude"].size else math.nan
    human_a = float(np.median(human["Amplitude"]))
    spread = {k: float(np.mean([v["sd"][k] for v in per_rho.values() if v["sd"][k] is not None]))
              if any(v["sd"][k] is not None for v in per_rho.values()) else None
              for k in FEATURE_NAMES}
    return {
        "trials": len(records), "failed": len(records) - len(ok),
        "median_amplitude": median_a, "human_median_amplitude": human_a,
        "median_amplitude_ratio": median_a / human_a,
        "median_amplitude_within_10pct": bool(abs(median_a / human_a - 1.0) <= 0.10),
        "every_rho_mean_inside_human_range": bool(inside_all),
        "human_range": {k: [float(human[k].min()), float(human[k].max())] for k in FEATURE_NAMES},
        "mean_sd_at_fixed_rho": spread,
        # The same estimator as the robot's per-rho sd (ddof 1), so the two compare; the
        # z-scores' own statistics stay population ones (ddof 0, cutctl.forces.reference).
        "human_sd": {k: float(np.std(human[k], ddof=1)) for k in FEATURE_NAMES},
        "per_rho": per_rho,
        "correlations": correlations(records),
        "coverage": (dict(zip(("rms", "terms"), coverage_objective(values), strict=True))
                     if values["Amplitude"].size else None),
    }


def run_calibration(settings: CalibrationSettings, base_path: Path | None, out: Path,
                    work: Path, log: Callable[[str], None] = print) -> dict[str, Any]:
    """The whole calibration (module docstring); writes ``out`` and ``work/calibration.json``.

    Returns:
        The calibration report (also in ``work/calibration.json``).
    """
    from cutctl.forces.settings import default_settings
    from cutctl.sim.tissue.config import load_tissue_config, tissue_path

    started = time.perf_counter()
    base_file = tissue_path(base_path)
    base = load_tissue_config(base_file)
    base_text = base_file.read_text()
    work.mkdir(parents=True, exist_ok=True)
    human = human_values()
    human_population = Population.of(human)
    target = human_population.median["Amplitude"]
    r0 = base.heterogeneity.mean_toughness

    def tissue_file(name: str, het: Any, toughness: float) -> Path:
        path = work / f"{name}.toml"
        text = set_toml_values(base_text, heterogeneity_values(het, toughness))
        if not path.exists() or path.read_text() != text:
            write_config_atomic(path, text)
        return path

    # 1. Heterogeneity: screen the candidates at R0, each rescaled to the human median A.
    screen_rhos = tuple(settings.rhos[::2]) if len(settings.rhos) > 2 else settings.rhos
    candidates = candidate_grid(settings, base.heterogeneity)
    batches = [Batch(f"screen_{c.name}", tissue_file(f"screen_{c.name}", c.heterogeneity, r0),
                     screen_rhos, settings.seeds) for c in candidates]
    results = run_batches(batches, settings, work, log)
    for candidate, batch in zip(candidates, batches, strict=True):
        records = results[batch.name]
        values = robot_values(records)
        candidate.failed = sum(not r.ok for r in records)
        if values["Amplitude"].size < 3:
            continue
        candidate.amplitude = float(np.median(values["Amplitude"]))
        scaled = rescale_force_level(values, target / candidate.amplitude)
        if settings.objective == "coverage":
            candidate.objective, candidate.terms = coverage_objective(scaled)
        else:
            candidate.objective, candidate.terms = spread_objective(Population.of(scaled),
                                                                    human_population)
    scored = [c for c in candidates if math.isfinite(c.objective)]
    if not scored:
        raise InputError("calibration: every candidate's trials failed (see the journals in "
                         f"{work})")
    best = min(scored, key=lambda c: c.objective)
    for c in candidates:
        log(f"  {c.name:<34} J = {c.objective:7.3f}  median A = {c.amplitude:.4f}"
            f"{'  <- best' if c is best else ''}")

    # 2. Force level: toughness so that the median Amplitude is the humans'.
    share = fracture_share(base, r0)
    first_guess = r0 * (1.0 + (target / best.amplitude - 1.0) / share)
    log(f"calibrate: fracture share of the force {share:.3f}; median A {best.amplitude:.4f} at "
        f"R = {r0:g} J/m^2, target {target:.4f}; first guess R = {first_guess:.1f} J/m^2")
    last_records: list[JournalRecord] = []

    def evaluate(toughness: float) -> float:
        nonlocal last_records
        name = f"level_R{toughness:.1f}".replace(".", "p")
        batch = Batch(name, tissue_file(name, best.heterogeneity, toughness), settings.rhos,
                      settings.seeds)
        last_records = run_batches([batch], settings, work, log)[name]
        values = robot_values(last_records)
        if values["Amplitude"].size == 0:
            raise InputError(f"calibration: every trial at R = {toughness:g} failed")
        amplitude = float(np.median(values["Amplitude"]))
        log(f"  R = {toughness:8.1f} J/m^2: median A = {amplitude:.4f} "
            f"({amplitude / target - 1.0:+.1%})")
        return amplitude

    # Every step runs the full grid, so the last one is also the validation.
    fit = fit_toughness(evaluate, target, ToughnessStep(r0, best.amplitude), first_guess,
                        settings.tolerance, settings.max_steps)
    if not last_records:  # the screening already matched: validate on the full grid
        evaluate(fit.toughness)
    figures = validation_figures(last_records)
    scale = default_settings().force_scale_N
    het = best.heterogeneity
    header = [
        f"Fitted {time.strftime('%Y-%m-%d', time.gmtime())} by `cutctl calibrate` "
        f"(cutctl/optimise/calibrate.py) to the 18 human",
        "trials of human_excisions.npz, realism " + settings.realism
        + f", rho grid {', '.join(f'{r:g}' for r in settings.rhos)}, "
        + f"seeds 0..{settings.seeds - 1}.",
        "Held fixed: force_scale_N = " + f"{scale:g} N (robots/force_model.toml); fitted: the",
        "toughness, so that the robot's median Amplitude is the humans' (secant on sweeps),",
        f"and [heterogeneity], by the {settings.objective} objective of the module docstring "
        "over the",
        f"candidates CV {settings.cv}, correlation length {settings.correlation_length} m,",
        f"stick-slip amplitude {settings.stick_slip_amplitude}, cycle "
        f"{settings.stick_slip_length} m, sheet-and-blade CV "
        f"{settings.between_trial_cv or 'as the base'}, relaxation time "
        f"{settings.relaxation_time or 'as the base'} s.",
        f"Result: R = {fit.toughness:.1f} J/m^2 (R / force_scale_N = "
        f"{fit.toughness / scale:.1f} 1/m), CV {het.toughness_cv:g}, correlation length "
        f"{het.correlation_length:g} m,",
        f"stick-slip {het.stick_slip_amplitude:g} over {het.stick_slip_length:g} m, "
        f"sheet CV {het.between_trial_cv:g}, tau {het.relaxation_time:g} s; "
        f"J = {best.objective:.3f}. Validation ({figures['trials']} trials):",
        f"median Amplitude {figures['median_amplitude']:.4f} vs human "
        f"{figures['human_median_amplitude']:.4f} "
        f"({figures['median_amplitude_ratio'] - 1.0:+.1%}); every rho's mean feature inside "
        f"the human range: {figures['every_rho_mean_inside_human_range']}.",
    ]
    text = with_header(set_toml_values(base_text, heterogeneity_values(het, fit.toughness)),
                       header)
    write_config_atomic(out, text)
    report = {
        "output": str(out), "base": str(base_file), "work": str(work),
        "settings": {"rhos": list(settings.rhos), "seeds": settings.seeds,
                     "workers": settings.workers, "realism": settings.realism,
                     "cv": list(settings.cv),
                     "correlation_length": list(settings.correlation_length),
                     "stick_slip_amplitude": list(settings.stick_slip_amplitude),
                     "stick_slip_length": list(settings.stick_slip_length),
                     "between_trial_cv": list(settings.between_trial_cv),
                     "relaxation_time": list(settings.relaxation_time),
                     "objective": settings.objective,
                     "tolerance": settings.tolerance},
        "held_fixed": {"force_scale_N": scale},
        "human": {"median": dict(human_population.median), "iqr": dict(human_population.iqr)},
        "candidates": [{"name": c.name, "objective": c.objective, "terms": c.terms,
                        "median_amplitude_at_R0": c.amplitude, "failed": c.failed}
                       for c in candidates],
        "chosen": best.name,
        "fracture_share": share,
        "toughness_steps": [{"toughness": s.toughness, "median_amplitude": s.amplitude}
                            for s in fit.steps],
        "converged": fit.converged,
        "fitted": {"mean_toughness": fit.toughness,
                   "toughness_over_force_scale_per_m": fit.toughness / scale,
                   "toughness_cv": het.toughness_cv,
                   "correlation_length": het.correlation_length,
                   "stick_slip_amplitude": het.stick_slip_amplitude,
                   "stick_slip_length": het.stick_slip_length,
                   "between_trial_cv": het.between_trial_cv,
                   "relaxation_time": het.relaxation_time},
        "validation": figures,
        "wall_s": time.perf_counter() - started,
    }
    from cutctl.files import save_json_atomic

    save_json_atomic(work / "calibration.json", report)
    return report


# ----------------------------------------------------------------------------- command


def _floats(text: str, flag: str, low: float, high: float) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise InputError(f"{flag} '{text}': expected comma-separated numbers") from None
    if not values or not all(math.isfinite(v) and low <= v <= high for v in values):
        raise InputError(f"{flag} '{text}': values must lie in [{low:g}, {high:g}]")
    return values


def register(subparsers: Any) -> None:
    """Add the ``calibrate`` sub-command."""
    parser = subparsers.add_parser(
        "calibrate", help="fit the lab phantom to the human reference forces",
        description="Fit the phantom's heterogeneity to the spread of the 18 human trials' "
                    "force features and its toughness so that the robot's median Amplitude "
                    "is theirs (force_scale_N held), over sweeps of rho; write the tissue "
                    "configuration (cutctl/optimise/calibrate.py documents the objective).")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="FILE",
                        help="the calibrated tissue configuration to write")
    parser.add_argument("--seeds", type=int, default=2, help="seeds per rho (default 2)")
    parser.add_argument("--rho", default="1:10:10", metavar="START:STOP:COUNT",
                        help="validation grid (default 1:10:10; screening: every other)")
    parser.add_argument("--workers", type=int, default=2, help="process-pool workers (default 2)")
    parser.add_argument("--tissue-config", type=Path, default=None, metavar="FILE",
                        help="base configuration (default robots/tissue.toml)")
    parser.add_argument("--cv", default="0.25,0.5", help="candidate toughness CVs")
    parser.add_argument("--correlation-length", default="0.005",
                        help="candidate correlation lengths [m]")
    parser.add_argument("--stick-slip", default="0.2,0.4",
                        help="candidate stick-slip amplitudes")
    parser.add_argument("--stick-slip-length", default="0.0025",
                        help="candidate stick-slip cycle lengths [m]")
    parser.add_argument("--between-cv", default="",
                        help="candidate per-trial sheet-and-blade CVs (default: the base's)")
    parser.add_argument("--relaxation-time", default="",
                        help="candidate lab relaxation times [s] (default: the base's)")
    parser.add_argument("--objective", choices=("coverage", "spread"), default="coverage",
                        help="how candidates are scored: coverage of every human trial "
                             "(default) or the spread objective J")
    parser.add_argument("--tolerance", type=float, default=0.03,
                        help="relative tolerance on the median Amplitude (default 0.03)")
    parser.add_argument("--work", type=Path, default=None, metavar="DIR",
                        help="journals and candidate files (default FILE.calibration/); a "
                             "rerun resumes them")
    parser.set_defaults(func=calibrate_command)


def calibrate_command(args: argparse.Namespace) -> int:
    """Handler of ``cutctl calibrate``."""
    from cutctl.optimise.sweep import parse_rho_grid
    from cutctl.sim.tissue.config import load_tissue_config

    rhos = parse_rho_grid(args.rho)
    if args.seeds < 1:
        raise InputError(f"--seeds must be at least 1, got {args.seeds}")
    if args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    if not (0.0 < args.tolerance < 0.5):
        raise InputError(f"--tolerance must lie in (0, 0.5), got {args.tolerance}")
    if len(rhos) < 3:
        raise InputError(f"--rho '{args.rho}': at least 3 values")
    base = load_tissue_config(args.tissue_config)  # refuse a bad base now (exit 2)
    if args.output.exists() and args.output.is_dir():
        raise InputError(f"-o {args.output}: is a directory")
    settings = CalibrationSettings(
        rhos=tuple(float(r) for r in rhos), seeds=args.seeds, workers=args.workers,
        cv=_floats(args.cv, "--cv", 0.0, 3.0),
        correlation_length=_floats(args.correlation_length, "--correlation-length",
                                   4 * base.heterogeneity.field_cell, 0.1),
        stick_slip_amplitude=_floats(args.stick_slip, "--stick-slip", 0.0, 0.95),
        stick_slip_length=_floats(args.stick_slip_length, "--stick-slip-length", 1e-5, 0.1),
        between_trial_cv=(_floats(args.between_cv, "--between-cv", 0.0, 3.0)
                          if args.between_cv.strip() else ()),
        relaxation_time=(_floats(args.relaxation_time, "--relaxation-time", 0.0, 10.0)
                         if args.relaxation_time.strip() else ()),
        objective=args.objective, tolerance=args.tolerance)
    work = args.work if args.work is not None else args.output.with_name(
        args.output.name + ".calibration")
    from cutctl.files import require_writable_dir

    # Both places are written: find out now, not after every sweep (exit 2, one line).
    require_writable_dir(args.output.parent, f"-o {args.output}")
    require_writable_dir(work, f"--work {work}")
    report = run_calibration(settings, args.tissue_config, args.output, work,
                             log=lambda line: print(line, flush=True))
    fitted, figures = report["fitted"], report["validation"]
    print(f"calibrate: R = {fitted['mean_toughness']:.1f} J/m^2 (force_scale_N held at "
          f"{report['held_fixed']['force_scale_N']:g} N), CV {fitted['toughness_cv']:g}, "
          f"correlation length {fitted['correlation_length'] * 1e3:g} mm, stick-slip "
          f"{fitted['stick_slip_amplitude']:g} over {fitted['stick_slip_length'] * 1e3:g} mm")
    print(f"  median Amplitude {figures['median_amplitude']:.4f} vs human "
          f"{figures['human_median_amplitude']:.4f} "
          f"({figures['median_amplitude_ratio'] - 1.0:+.1%}); every rho's mean inside the "
          f"human range: {figures['every_rho_mean_inside_human_range']}")
    print(json.dumps({k: (None if v is None else round(v, 4))
                      for k, v in figures["mean_sd_at_fixed_rho"].items()}),
          "(mean sd at a fixed rho)")
    print(f"wrote {args.output}")
    print(f"wrote {work / 'calibration.json'}")
    return 0

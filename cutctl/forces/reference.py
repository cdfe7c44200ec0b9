"""The human reference set: the force features of the 18 real excision trials.

``human_excisions.npz`` (cutctl/data, MIT, from Straižys et al. 2023) holds
the normalised 30 Hz force profiles of 18 trials (10-12 cuts each, NaN
padded). Each trial is processed like a robot log after resampling: every
cut is cut to its first ``analysis_samples`` samples (4 s, as in the original
analysis) with its NaN padding removed, and one HMM is fitted per trial over
its cuts as separate sequences (seed 0). The features' mean and population
standard deviation (ddof = 0: the 18 trials are the whole reference
population the robot is placed in, not a sample of a larger one; z-scores of
the 18 then have mean 0 and std 1 exactly) define the z-scores.

The 18 fits (about 8 s: ``n_restarts`` EM runs each) are kept in memory
(functools.lru_cache) for the process and on disk for the machine
(:mod:`cutctl.forces.reference_cache`: JSON, keyed by the data file, the settings, the
force model's code and its libraries' versions, so a stale entry is never read).
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from cutctl.errors import ConfigError
from cutctl.files import load_npz
from cutctl.forces import reference_cache
from cutctl.forces.feature_names import FEATURE_NAMES, MODEL_FEATURES
from cutctl.forces.hmm import HmmFit
from cutctl.forces.model_fit import fit_profiles
from cutctl.forces.settings import ForceModelSettings, default_settings
from cutctl.paths import HUMAN_EXCISIONS_PATH

FloatArray = NDArray[np.float64]

HUMAN_SEED = 0  # seed of the HMM restarts of every human trial
N_EXPERTS = 4  # experts who scored the trials (A..D)
N_EXPERT_TRIALS = 15  # expert scores exist for the first 15 human trials (DESIGN)
EXPERT_SCORE_RANGE = (0, 3)  # scores are integers 0..3


@dataclass(frozen=True, eq=False)
class HumanReference:
    """Features of the 18 human trials and the statistics of their z-scores.

    Attributes:
        features: Feature name -> (18,) raw values.
        z: Feature name -> (18,) z-scores (mean 0, std 1 over the 18).
        mean: Feature name -> mean over the 18 trials.
        std: Feature name -> population standard deviation (ddof = 0).
        subjects: (18,) subject designators (A1, B, ..., SA, SB).
        is_surgeon: (18,) True for the two practising surgeons.
        expert_scores: (4, 15) scores 0..3 of four experts for trials 0..14.
        expert_names: (4,) expert designators.
        fits: The 18 HMM fits.
        n_cuts: (18,) cuts per trial.
    """

    features: dict[str, FloatArray]
    z: dict[str, FloatArray]
    mean: dict[str, float]
    std: dict[str, float]
    subjects: NDArray[np.str_]
    is_surgeon: NDArray[np.bool_]
    expert_scores: NDArray[np.int64]
    expert_names: NDArray[np.str_]
    fits: tuple[HmmFit, ...] = ()
    n_cuts: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


@dataclass(frozen=True)
class HumanData:
    """The arrays of ``human_excisions.npz`` the reference needs.

    Attributes:
        profiles: Per trial, the list of its cuts' normalised force profiles
            (full length, NaN padding removed).
        dt: Sampling period recorded in the file [s].
        analysis_samples: Window of the original analysis (samples per cut).
        subjects: (18,) designators.
        is_surgeon: (18,) flags.
        expert_scores: (4, 15) scores.
        expert_names: (4,) designators.
    """

    profiles: tuple[tuple[FloatArray, ...], ...]
    dt: float
    analysis_samples: int
    subjects: NDArray[np.str_]
    is_surgeon: NDArray[np.bool_]
    expert_scores: NDArray[np.int64]
    expert_names: NDArray[np.str_]


@functools.lru_cache(maxsize=1)
def load_human_data() -> HumanData:
    """Read the shipped ``human_excisions.npz`` (once per process), see :func:`read_human_data`.

    Raises:
        ConfigError: The shipped file is missing or inconsistent.
    """
    return read_human_data(HUMAN_EXCISIONS_PATH)


def read_human_data(path: str | os.PathLike[str]) -> HumanData:
    """Read a human data file (no pickle) into per-trial cut profiles, checking its arrays.

    Args:
        path: An ``.npz`` with the keys of ``human_excisions.npz``.

    Returns:
        The arrays the reference needs.

    Raises:
        ConfigError: Missing file or key, or an array of the wrong shape, naming the key
            (``expert_scores`` must be (4, 15) integers 0..3, ``expert_names`` (4,)).
    """
    where = f"human reference data {path}"
    data = load_npz(path, what="human reference data")
    for key in ("force", "n_cuts", "dt", "analysis_samples", "subjects", "is_surgeon",
                "expert_scores", "expert_names"):
        if key not in data:
            raise ConfigError(f"{where}: missing key '{key}'")
    force = np.asarray(data["force"], dtype=np.float64)
    n_cuts = np.asarray(data["n_cuts"], dtype=np.int64)
    if force.ndim != 3 or n_cuts.shape != (force.shape[0],):
        raise ConfigError(f"{where}: 'force' must be "
                          "(trials, cuts, samples) with one 'n_cuts' per trial")
    n_trials = force.shape[0]
    for key in ("subjects", "is_surgeon"):
        if np.shape(data[key]) != (n_trials,):
            raise ConfigError(f"{where}: key '{key}' must have shape ({n_trials},) (one per "
                              f"trial of 'force'), got {np.shape(data[key])}")
    scores = np.asarray(data["expert_scores"])
    expected = (N_EXPERTS, N_EXPERT_TRIALS)
    if scores.shape != expected or n_trials < N_EXPERT_TRIALS:
        raise ConfigError(f"{where}: key 'expert_scores' must have shape {expected} ("
                          f"{N_EXPERTS} experts x the first {N_EXPERT_TRIALS} trials), "
                          f"got {scores.shape} with {n_trials} trials")
    low, high = EXPERT_SCORE_RANGE
    if not np.issubdtype(scores.dtype, np.integer) or scores.min() < low or scores.max() > high:
        raise ConfigError(f"{where}: key 'expert_scores' must hold integers {low}..{high}, "
                          f"got {scores.dtype} in [{scores.min()}, {scores.max()}]")
    names = np.asarray(data["expert_names"])
    if names.shape != (N_EXPERTS,) or names.dtype.kind != "U":
        raise ConfigError(f"{where}: key 'expert_names' must be {N_EXPERTS} strings, "
                          f"got {names.dtype} {names.shape}")
    trials = []
    for i in range(force.shape[0]):
        cuts = []
        for j in range(int(n_cuts[i])):
            cut = force[i, j]
            finite = np.isfinite(cut)
            n = cut.size if finite.all() else int(np.argmin(finite))  # leading finite run
            cuts.append(cut[:n].copy())
        trials.append(tuple(cuts))
    return HumanData(profiles=tuple(trials), dt=float(data["dt"]),
                     analysis_samples=int(data["analysis_samples"]),
                     subjects=np.asarray(data["subjects"]).astype(str),
                     is_surgeon=np.asarray(data["is_surgeon"], dtype=bool),
                     expert_scores=scores.astype(np.int64), expert_names=names.astype(str))


@functools.lru_cache(maxsize=1)
def human_reference() -> HumanReference:
    """The human reference set under ``robots/force_model.toml`` (computed once per process)."""
    return reference_for(default_settings())


def reference_for(settings: ForceModelSettings) -> HumanReference:
    """The human reference set computed with the given settings.

    Only the settings that shape the features of a 30 Hz profile matter (rate,
    window, Maxwell constants, HMM fitting); the robot-side ones (force scale,
    anti-aliasing filter, minimum cut length) do not, and results are shared
    across them.
    """
    return _reference(settings.sample_rate_hz, settings.analysis_samples, settings.E,
                      settings.eta, settings.n_restarts, settings.n_iter, settings.tol,
                      settings.min_covar, settings.min_fit_samples)


@functools.lru_cache(maxsize=8)
def _reference(sample_rate_hz: float, analysis_samples: int, E: float, eta: float,
               n_restarts: int, n_iter: int, tol: float, min_covar: float,
               min_fit_samples: int) -> HumanReference:
    settings = ForceModelSettings(
        sample_rate_hz=sample_rate_hz, analysis_samples=analysis_samples, E=E, eta=eta,
        n_restarts=n_restarts, n_iter=n_iter, tol=tol, min_covar=min_covar,
        min_fit_samples=min_fit_samples)
    data = load_human_data()
    if abs(data.dt * sample_rate_hz - 1.0) > 0.01:
        raise ConfigError(f"sample_rate_hz = {sample_rate_hz:g} Hz does not match the human "
                          f"reference data (dt = {data.dt} s)")
    key = reference_cache.entry_key(HUMAN_EXCISIONS_PATH, {
        "sample_rate_hz": sample_rate_hz, "analysis_samples": analysis_samples, "E": E,
        "eta": eta, "n_restarts": n_restarts, "n_iter": n_iter, "tol": tol,
        "min_covar": min_covar, "min_fit_samples": min_fit_samples, "seed": HUMAN_SEED})
    cached = reference_cache.load(key, MODEL_FEATURES, len(data.profiles))
    if cached is not None:
        model, fits = cached
    else:
        model = {name: [] for name in MODEL_FEATURES}
        fitted = []
        for cuts in data.profiles:
            fit, _, values, _ = fit_profiles(cuts, settings, seed=HUMAN_SEED)
            fitted.append(fit)
            for name in MODEL_FEATURES:
                model[name].append(values[name])
        fits = tuple(fitted)
        reference_cache.store(key, model, fits)
    features = {name: np.asarray(model[name]) for name in MODEL_FEATURES}
    mean = {name: float(np.mean(features[name])) for name in MODEL_FEATURES}
    std = {name: float(np.std(features[name], ddof=0)) for name in MODEL_FEATURES}
    z = {name: (features[name] - mean[name]) / std[name] for name in MODEL_FEATURES}
    features["Confidence"] = z["Smoothness"] + z["Consistency"]
    mean["Confidence"] = float(np.mean(features["Confidence"]))
    std["Confidence"] = float(np.std(features["Confidence"], ddof=0))
    z["Confidence"] = (features["Confidence"] - mean["Confidence"]) / std["Confidence"]
    for name in FEATURE_NAMES:  # read-only: shared by every caller of the cache
        features[name].setflags(write=False)
        z[name].setflags(write=False)
    return HumanReference(features=features, z=z, mean=mean, std=std,
                          subjects=data.subjects, is_surgeon=data.is_surgeon,
                          expert_scores=data.expert_scores, expert_names=data.expert_names,
                          fits=fits,
                          n_cuts=np.asarray([len(c) for c in data.profiles], dtype=np.int64))


def standing(value: float, humans: FloatArray) -> tuple[int, float]:
    """Where a value falls among the humans: (number below, percentile rank [%]).

    The percentile rank counts ties as half: 100 (below + 0.5 equal) / n.
    """
    below = int(np.sum(humans < value))
    equal = int(np.sum(humans == value))
    return below, 100.0 * (below + 0.5 * equal) / humans.size


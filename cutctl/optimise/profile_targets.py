"""Targets of the phantom's calibration from the human force profiles as a whole (issue 20).

The lab phantom must produce forces like the humans', not only their median
Amplitude. Every target here is computed from the 18 human trials of
``human_excisions.npz`` alone (the paper's correlations, BO optima and
surgeons-vs-trainees comparison are held out as validation), with the same window,
normalisation and HMM as the features (:mod:`cutctl.forces`). For one trial, its
windowed cuts f_c[n] (normalised force, 30 Hz, first ``analysis_samples`` samples) and
its HMM fit (sorted regimes L, U; transition matrix Q; stationary π; Maxwell
viscosity η):

| statistic          | definition                                                   |
|--------------------|--------------------------------------------------------------|
| cut mean  m_c      | mean_n f_c[n]                                                |
| within-cut CV      | std_n f_c[n] / m_c (population std)                          |
| hold time  h_c     | dt · #{n : f_c[n] >= 0.8 · max_n f_c[n]} [s]                 |
| peak               | max_{c,n} f_c[n] (× force_scale_N: newtons)                  |
| π_U, v_L, v_U      | the fit's stationary share of U and its regime means         |
| levels η v_L, η v_U| the force levels the regimes relax to                        |
| dwell in U         | dt / (1 − Q_UU) [s], the expected time per visit of U        |

Over a population of trials (:func:`population_targets`): the between-trial CV of the
per-trial mean force (CV_b = std_t(M_t) / mean_t(M_t), M_t the mean of trial t's cut
means, population std), the share of the variance of the cut means that lies between
trials (var_t(M_t) / var_{t,c}(m_c), the one-way decomposition with every cut weighted
equally), the medians and interquartile ranges of within-cut CV, hold time, π_U, dwell
and the two levels, the largest peak, and the Pearson correlation matrix of the four
model features (the joint distribution's shape).

Coverage (:func:`coverage`), the main objective: for each human trial h, the nearest
robot trial over every rho and seed,

    d_h = min_r ‖z_r − z_h‖₂,   z over Amplitude, Consistency, Smoothness, Energy,

(the ``match:SUBJECT`` distance, :class:`cutctl.optimise.objectives.SubjectObjective`);
summarised by the median and the largest d_h.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cutctl.errors import InputError
from cutctl.forces.feature_names import MODEL_FEATURES
from cutctl.forces.hmm import HmmFit

FloatArray = NDArray[np.float64]
HOLD_FRACTION = 0.8  # "near the peak": at least 80 % of the cut's largest force


@dataclass(frozen=True)
class ProfileStats:
    """Force-profile statistics of one trial (normalised force; times in s).

    Attributes:
        cut_means: (C,) mean force of each cut [-].
        cut_cvs: (C,) within-cut coefficient of variation [-].
        hold_s: (C,) time each cut spends at >= 80 % of its peak [s].
        peak: Largest force of the trial [-].
        pi_u: Stationary share of the upper regime [-].
        level_l: η v_L, the lower regime's force level [-].
        level_u: η v_U, the upper regime's force level [-].
        dwell_u_s: dt / (1 − Q_UU), expected time per visit of U [s].
    """

    cut_means: FloatArray
    cut_cvs: FloatArray
    hold_s: FloatArray
    peak: float
    pi_u: float
    level_l: float
    level_u: float
    dwell_u_s: float

    def to_json(self) -> dict[str, Any]:
        """Plain-JSON view."""
        return {"cut_means": self.cut_means.tolist(), "cut_cvs": self.cut_cvs.tolist(),
                "hold_s": self.hold_s.tolist(), "peak": self.peak, "pi_u": self.pi_u,
                "level_l": self.level_l, "level_u": self.level_u,
                "dwell_u_s": self.dwell_u_s}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> ProfileStats:
        """Inverse of :meth:`to_json`."""
        return cls(np.asarray(data["cut_means"], dtype=float),
                   np.asarray(data["cut_cvs"], dtype=float),
                   np.asarray(data["hold_s"], dtype=float), float(data["peak"]),
                   float(data["pi_u"]), float(data["level_l"]), float(data["level_u"]),
                   float(data["dwell_u_s"]))


def profile_stats(profiles: Sequence[np.ndarray], fit: HmmFit, eta: float,
                  dt: float) -> ProfileStats:
    """Statistics of one trial's windowed cuts and its HMM fit.

    Args:
        profiles: The trial's windowed, normalised cuts (30 Hz).
        fit: The trial's HMM fit (regimes sorted, L first).
        eta: Normalised Maxwell viscosity [s].
        dt: Sampling period of the profiles [s].

    Raises:
        InputError: No cut, or an empty one.
    """
    cuts = [np.asarray(p, dtype=np.float64) for p in profiles]
    if not cuts or any(c.size == 0 for c in cuts):
        raise InputError("profile statistics: a trial needs at least one non-empty cut")
    means = np.array([c.mean() for c in cuts])
    stds = np.array([c.std() for c in cuts])
    cvs = np.divide(stds, np.abs(means), out=np.full_like(stds, np.nan), where=means != 0)
    hold = np.array([dt * np.count_nonzero(c >= HOLD_FRACTION * c.max()) for c in cuts])
    q_uu = float(fit.Q[1, 1])
    dwell = dt / max(1.0 - q_uu, 1.0 / max(fit.n_samples, 1))
    return ProfileStats(means, cvs, hold, float(max(c.max() for c in cuts)),
                        float(fit.pi[1]), eta * fit.v_L, eta * fit.v_U, dwell)


def human_profile_stats() -> list[ProfileStats]:
    """:func:`profile_stats` of the 18 human trials (the reference's fits and window)."""
    from cutctl.forces.reference import human_reference, load_human_data
    from cutctl.forces.settings import default_settings

    settings = default_settings()
    reference = human_reference()
    data = load_human_data()
    window = settings.analysis_samples
    return [profile_stats([np.asarray(p)[:window] for p in cuts], fit, settings.eta,
                          settings.dt)
            for cuts, fit in zip(data.profiles, reference.fits, strict=True)]


def _median_iqr(values: FloatArray) -> tuple[float, float, float]:
    q25, q50, q75 = np.nanpercentile(values, [25, 50, 75])
    return float(q50), float(q25), float(q75)


def population_targets(stats: Sequence[ProfileStats],
                       features: Mapping[str, Sequence[float] | np.ndarray] | None = None
                       ) -> dict[str, Any]:
    """The population statistics of the module docstring over ``stats``.

    Args:
        stats: One entry per trial.
        features: Feature name -> values per trial (same order), for the correlation
            matrix of the four model features; None: omitted.

    Returns:
        JSON-able dict: ``between_cv``, ``between_share``, ``within_cv``, ``hold_s``,
        ``pi_u``, ``level_l``, ``level_u``, ``dwell_u_s`` (each [median, q25, q75] but the
        first two), ``peak_max``, ``peak`` ([median, q25, q75]) and ``feature_correlation``.

    Raises:
        InputError: Fewer than two trials.
    """
    if len(stats) < 2:
        raise InputError("profile targets need at least two trials")
    trial_means = np.array([s.cut_means.mean() for s in stats])
    every_cut = np.concatenate([s.cut_means for s in stats])
    total_var = float(every_cut.var())
    out: dict[str, Any] = {
        "between_cv": float(trial_means.std() / abs(trial_means.mean())),
        "between_share": float(trial_means.var() / total_var) if total_var > 0 else 0.0,
        "within_cv": _median_iqr(np.concatenate([s.cut_cvs for s in stats])),
        "hold_s": _median_iqr(np.concatenate([s.hold_s for s in stats])),
        "pi_u": _median_iqr(np.array([s.pi_u for s in stats])),
        "level_l": _median_iqr(np.array([s.level_l for s in stats])),
        "level_u": _median_iqr(np.array([s.level_u for s in stats])),
        "dwell_u_s": _median_iqr(np.array([s.dwell_u_s for s in stats])),
        "peak": _median_iqr(np.array([s.peak for s in stats])),
        "peak_max": float(max(s.peak for s in stats)),
    }
    if features is not None:
        matrix = np.array([np.asarray(features[name], dtype=float) for name in MODEL_FEATURES])
        out["feature_correlation"] = np.corrcoef(matrix).tolist()
    return out


def feature_matrix(z: Mapping[str, Sequence[float] | np.ndarray]) -> FloatArray:
    """(N, 4) z-scores over MODEL_FEATURES from a feature -> values mapping."""
    return np.stack([np.asarray(z[name], dtype=np.float64) for name in MODEL_FEATURES],
                    axis=-1)


@dataclass(frozen=True)
class Coverage:
    """Nearest robot trial of each human trial, in z over the four model features.

    Attributes:
        distance: (H,) d_h [human std].
        nearest: (H,) index of the nearest robot trial.
    """

    distance: FloatArray
    nearest: NDArray[np.int64]

    @property
    def median(self) -> float:
        """Median d_h."""
        return float(np.median(self.distance))

    @property
    def worst(self) -> float:
        """Largest d_h."""
        return float(np.max(self.distance))


def coverage(human_z: FloatArray, robot_z: FloatArray) -> Coverage:
    """For each human (row of ``human_z``, (H, 4)) the nearest robot row of ``robot_z``.

    Raises:
        InputError: No robot trial, or the columns differ.
    """
    h = np.asarray(human_z, dtype=np.float64)
    r = np.asarray(robot_z, dtype=np.float64)
    if r.ndim != 2 or r.shape[0] == 0 or r.shape[1] != h.shape[1]:
        raise InputError("coverage needs at least one robot trial with the humans' features")
    d = np.sqrt(((h[:, None, :] - r[None, :, :]) ** 2).sum(axis=-1))  # (H, R)
    nearest = np.argmin(d, axis=1)
    return Coverage(d[np.arange(h.shape[0]), nearest], nearest.astype(np.int64))

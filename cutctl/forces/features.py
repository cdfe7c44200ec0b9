"""The five force features of an excision (DESIGN.md "Force model F and features").

From the sorted HMM fit of the virtual velocity (means v_L <= v_U, transition
matrix Q, its stationary distribution pi), with eta the Maxwell viscosity and
dt = 1 / 30 s the sampling period:

| feature     | definition                          | higher means                  |
|-------------|-------------------------------------|-------------------------------|
| Amplitude   | eta (v_L + v_U) / 2                 | higher force levels           |
| Consistency | -eta (v_U - v_L)                    | narrower spread of levels     |
| Smoothness  | (Q_LL + Q_UU) / 2                   | fewer abrupt rises and falls  |
| Energy      | pi_U eta v_U dt / (1 - Q_UU)        | high force held longer        |
| Confidence  | z(Smoothness) + z(Consistency)      | uniform and consistent        |

eta v_k is the force level regime k relaxes to (:mod:`cutctl.forces.maxwell`),
dt / (1 - Q_UU) the expected time spent in U per visit [s], so Energy is the
stationary share of U times its force level times its dwell time.

z(.) is the z-score against the 18 human trials of ``human_excisions.npz``
(:mod:`cutctl.forces.reference`): z = (value - mean) / std with the
population std (ddof = 0). Confidence is defined on z-scores, so its "raw"
value is z(Smoothness) + z(Consistency) and its z-score is that sum
standardised over the humans in turn.

One guard, documented: a fit in which U is never left (1 - Q_UU -> 0, e.g.
every cut entirely in one regime) would make Energy infinite; the expected
dwell time is then capped at the duration of all the fitted data
(1 - Q_UU >= 1 / n_samples) and a note says so. It never acts on the human
trials (their largest Q_UU is ~0.99 with ~1300 samples each).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cutctl.errors import NotEnoughDataError
from cutctl.forces.cuts import cut_profiles
from cutctl.forces.feature_names import FEATURE_NAMES, MODEL_FEATURES
from cutctl.forces.hmm import HmmFit
from cutctl.forces.model_fit import fit_profiles, model_features, score_features, zscore
from cutctl.forces.reference import reference_for
from cutctl.forces.settings import ForceModelSettings, default_settings

FloatArray = NDArray[np.float64]

# The fit and the arithmetic live in model_fit (below reference); re-exported here.
__all__ = ["FEATURE_NAMES", "MODEL_FEATURES", "FeatureResult", "features_from_log",
           "features_from_profiles", "fit_profiles", "model_features", "score_features",
           "zscore"]



@dataclass(frozen=True, eq=False)
class FeatureResult:
    """Features of one excision (a robot log or a set of profiles).

    Attributes:
        raw: Feature name -> raw value (Confidence: z(Smoothness) + z(Consistency)).
        z: Feature name -> z-score against the 18 human trials.
        hmm: The HMM fit behind them.
        n_cuts: Number of cuts analysed.
        n_samples: Number of 30 Hz force samples analysed (all cuts).
        profiles: The normalised 30 Hz force profiles analysed, one per cut.
        humans_below: Feature name -> number of human trials with a lower value.
        n_humans: Size of the human reference set.
        settings: The settings used.
        cut_times: (start, end) [s] of each cut in the log (empty for profiles).
        notes: Remarks about the fit (e.g. the Energy guard acted).
    """

    raw: dict[str, float]
    z: dict[str, float]
    hmm: HmmFit
    n_cuts: int
    n_samples: int
    profiles: tuple[FloatArray, ...] = ()
    humans_below: dict[str, int] = field(default_factory=dict)
    n_humans: int = 0
    settings: ForceModelSettings = field(default_factory=ForceModelSettings)
    cut_times: tuple[tuple[float, float], ...] = ()
    notes: tuple[str, ...] = ()

    def to_json(self) -> dict[str, Any]:
        """Plain-JSON view: features (raw, z, standing among humans), HMM, provenance."""
        return {
            "features": {name: {"raw": self.raw[name], "z": self.z[name],
                                "humans_below": self.humans_below.get(name),
                                "humans": self.n_humans} for name in FEATURE_NAMES},
            "raw": dict(self.raw),
            "z": dict(self.z),
            "hmm": self.hmm.to_json(),
            "n_cuts": self.n_cuts,
            "n_samples": self.n_samples,
            "cut_times_s": [list(c) for c in self.cut_times],
            "settings": self.settings.to_json(),
            "notes": list(self.notes),
        }


def features_from_profiles(profiles: Sequence[np.ndarray], seed: int = 0,
                           settings: ForceModelSettings | None = None) -> FeatureResult:
    """Features of already-normalised 30 Hz force profiles (one array per cut).

    Each profile is cut to its first ``analysis_samples`` samples, turned into a
    virtual velocity, and one HMM is fitted over all cuts (one sequence each).

    Args:
        profiles: Normalised force profiles (force / force_scale_N) at 30 Hz.
        seed: Seed of the HMM restarts.
        settings: Force-model settings (``robots/force_model.toml`` when None).

    Returns:
        The features, raw and z-scored against the human trials (processed with
        the same window, Maxwell constants and HMM settings).

    Raises:
        InputError: A profile is not a finite 1-D array.
        NotEnoughDataError: No profile, or too few samples to fit.
    """
    s = settings if settings is not None else default_settings()
    fit, windowed, model, notes = fit_profiles(profiles, s, seed)
    return _scored(fit, windowed, model, notes, s)


def features_from_log(log: Mapping[str, np.ndarray], settings: ForceModelSettings | None = None,
                      seed: int = 0, what: str = "log") -> FeatureResult:
    """Features of a robot execution log.

    The cutting force -force_x (blade frame) [N] of each cut (contiguous
    ``in_tissue`` run of at least ``min_cut_s``) is low-passed, resampled to
    30 Hz, normalised by ``force_scale_N`` and windowed (:mod:`cutctl.forces.cuts`),
    then fitted as in :func:`features_from_profiles`.

    Args:
        log: Execution log with ``t`` (M,) [s], ``force`` (M, 3) [N], ``in_tissue`` (M,).
        settings: Force-model settings (``robots/force_model.toml`` when None).
        seed: Seed of the HMM restarts.
        what: Name of the log in error messages (e.g. its path).

    Returns:
        The features, raw and z-scored against the human trials.

    Raises:
        InputError: A key is missing or malformed (the message names it).
        NotEnoughDataError: No cut, or too few samples to fit.
    """
    s = settings if settings is not None else default_settings()
    profiles, cuts = cut_profiles(log, s, what)
    try:
        fit, windowed, model, notes = fit_profiles(profiles, s, seed)
    except NotEnoughDataError as exc:
        raise NotEnoughDataError(f"{what}: {exc}") from exc
    return _scored(fit, windowed, model, notes, s,
                   cut_times=tuple((c.t_start, c.t_end) for c in cuts))


def _scored(fit: HmmFit, windowed: list[FloatArray], model: dict[str, float],
            notes: tuple[str, ...], settings: ForceModelSettings,
            cut_times: tuple[tuple[float, float], ...] = ()) -> FeatureResult:
    """Attach z-scores and the standing among the human trials."""
    ref = reference_for(settings)
    raw, z = score_features(model, ref.mean, ref.std)
    below = {name: int(np.sum(ref.features[name] < raw[name])) for name in FEATURE_NAMES}
    for name in FEATURE_NAMES:
        if not math.isfinite(raw[name]):
            raise NotEnoughDataError(f"feature {name} is not finite ({raw[name]}): degenerate fit")
    return FeatureResult(raw=raw, z=z, hmm=fit, n_cuts=len(windowed),
                         n_samples=int(sum(p.size for p in windowed)),
                         profiles=tuple(windowed), humans_below=below,
                         n_humans=int(ref.subjects.size), settings=settings,
                         cut_times=cut_times, notes=notes)

"""Fit of the force model F to normalised profiles, and the feature arithmetic.

The lower half of the force model, free of the human reference: window the
30 Hz profiles, Maxwell-invert them to the virtual velocity, fit the 2-state
HMM (:mod:`cutctl.forces.hmm`), and turn the sorted fit into the four model
features (definitions in :mod:`cutctl.forces.features`). z-scoring against a
reference's mean and std is plain arithmetic here; which reference, and the
standing among the humans, is :mod:`cutctl.forces.features`' business, so that
:mod:`cutctl.forces.reference` can fit the human trials with this module
without importing the features module that scores against it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cutctl.errors import InputError, NotEnoughDataError
from cutctl.forces.feature_names import MODEL_FEATURES
from cutctl.forces.hmm import HmmFit, fit_hmm
from cutctl.forces.maxwell import virtual_velocity
from cutctl.forces.settings import ForceModelSettings

FloatArray = NDArray[np.float64]

def model_features(fit: HmmFit, eta: float, dt: float) -> tuple[dict[str, float], tuple[str, ...]]:
    """Amplitude, Consistency, Smoothness and Energy of an HMM fit.

    Args:
        fit: Sorted HMM fit (v_L <= v_U).
        eta: Normalised Maxwell viscosity [s].
        dt: Sampling period [s].

    Returns:
        (features, notes): the four model features and remarks (the Energy guard).
    """
    q_ll, q_uu = float(fit.Q[0, 0]), float(fit.Q[1, 1])
    leave_u = 1.0 - q_uu  # P(U -> L) per sample
    notes: tuple[str, ...] = ()
    floor = 1.0 / max(fit.n_samples, 1)
    if leave_u < floor:
        notes = (f"Energy: the fit never leaves regime U (1 - Q_UU = {leave_u:.3g}); its "
                 f"expected dwell time is capped at the {fit.n_samples} samples fitted",)
        leave_u = floor
    features = {
        "Amplitude": eta * (fit.v_L + fit.v_U) / 2.0,
        "Consistency": -eta * (fit.v_U - fit.v_L),
        "Smoothness": (q_ll + q_uu) / 2.0,
        "Energy": float(fit.pi[1]) * eta * fit.v_U * dt / leave_u,
    }
    return features, notes


def zscore(value: float, mean: float, std: float) -> float:
    """(value - mean) / std (0 when std is 0: no spread to measure against)."""
    return (value - mean) / std if std > 0.0 else 0.0


def score_features(model: Mapping[str, float], mean: Mapping[str, float],
                   std: Mapping[str, float]) -> tuple[dict[str, float], dict[str, float]]:
    """Complete the four model features with Confidence and z-score all five.

    Args:
        model: Amplitude, Consistency, Smoothness, Energy.
        mean: Reference mean of each of the five features.
        std: Reference (population) standard deviation of each.

    Returns:
        (raw, z) over the five features.
    """
    z = {name: zscore(float(model[name]), mean[name], std[name]) for name in MODEL_FEATURES}
    raw = {name: float(model[name]) for name in MODEL_FEATURES}
    raw["Confidence"] = z["Smoothness"] + z["Consistency"]
    z["Confidence"] = zscore(raw["Confidence"], mean["Confidence"], std["Confidence"])
    return raw, z


def fit_profiles(profiles: Sequence[ArrayLike], settings: ForceModelSettings,
                 seed: int = 0) -> tuple[HmmFit, list[FloatArray], dict[str, float],
                                         tuple[str, ...]]:
    """Window, Maxwell-invert and fit normalised 30 Hz profiles (no z-scores).

    Args:
        profiles: One normalised force profile per cut at ``settings.sample_rate_hz``.
        settings: Force-model settings.
        seed: Seed of the HMM restarts.

    Returns:
        (fit, windowed profiles, the four model features, notes).

    Raises:
        InputError: A profile is not a finite 1-D array.
        NotEnoughDataError: No profile, or too few samples to fit.
    """
    if len(profiles) == 0:
        raise NotEnoughDataError("no cut to analyse")
    windowed = []
    for i, p in enumerate(profiles):
        arr = np.asarray(p, dtype=np.float64)
        if arr.ndim != 1:
            raise InputError(f"profile {i}: must be a 1-D array, got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise InputError(f"profile {i}: has non-finite values")
        windowed.append(arr[: settings.analysis_samples])
    n_velocity = sum(max(p.size - 1, 0) for p in windowed)
    if n_velocity < settings.min_fit_samples:
        raise NotEnoughDataError(
            f"{len(windowed)} cut(s) give {n_velocity} virtual-velocity samples at "
            f"{settings.sample_rate_hz:g} Hz; the force model needs at least "
            f"{settings.min_fit_samples} (about {settings.min_fit_samples * settings.dt:.1f} s "
            "of cutting)")
    velocities = [virtual_velocity(p, settings.dt, settings.E, settings.eta)
                  for p in windowed if p.size >= 2]
    fit = fit_hmm(velocities, n_restarts=settings.n_restarts, seed=seed,
                  n_iter=settings.n_iter, tol=settings.tol, min_covar=settings.min_covar,
                  min_samples=settings.min_fit_samples)
    model, notes = model_features(fit, settings.eta, settings.dt)
    return fit, windowed, model, notes

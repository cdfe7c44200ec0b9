"""Expected Improvement (EI) with an exploration margin, and its maximiser on [a, b].

For a Gaussian posterior f(x) ~ N(μ, σ²), the incumbent f* (best observed
value) and a margin ξ ≥ 0, EI is the expected improvement over f* + ξ:

    EI(x) = E[max(f(x) − f* − ξ, 0)] = (μ − f* − ξ) Φ(Z) + σ φ(Z),
    Z = (μ − f* − ξ) / σ,

and EI = max(μ − f* − ξ, 0) when σ = 0 (the limit σ → 0).

Reading of the paper's "ε = 2": ε is the additive exploration margin ξ of the
``bayesian-optimization`` / scikit-optimize EI (``xi``; Lizotte 2008), not a
multiple of σ. We apply it **in normalised target units** (the GP is fitted to
(y − mean)/std of the observed values, see :mod:`cutctl.optimise.gp`), so
ε = 2 asks for an improvement of two standard deviations of the observed
objective values, whatever the objective's units. That is a strongly
exploring setting: with six evaluations on [1, 10] and ℓ = 1 it spreads the
samples over the range before it refines (EI is then dominated by the σ φ(Z)
term). Applied in raw units, ε = 2 would be meaningless for features whose
whole range is < 1 (Smoothness ≈ 0.5..1: EI would underflow to 0 everywhere).

The maximiser works on log EI, computed stably for very negative Z, so it still
ranks candidates where EI itself underflows.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.special import erfcx, ndtr

EPSILON = 2.0  # ξ, exploration margin [normalised target units] (paper: ε = 2)
_SQRT_HALF_PI = float(np.sqrt(np.pi / 2.0))
_LOG_SQRT_2PI = float(0.5 * np.log(2.0 * np.pi))


def _std_normal_pdf(z: np.ndarray) -> np.ndarray:
    return np.exp(-0.5 * z**2 - _LOG_SQRT_2PI)


def expected_improvement(mean: np.ndarray, std: np.ndarray, best: float,
                         xi: float = EPSILON) -> np.ndarray:
    """Closed-form EI = (μ − f* − ξ) Φ(Z) + σ φ(Z), Z = (μ − f* − ξ)/σ (maximisation).

    Args:
        mean: Posterior mean μ, any shape.
        std: Posterior std σ ≥ 0, same shape.
        best: Incumbent f*.
        xi: Exploration margin ξ (same units as μ).

    Returns:
        EI ≥ 0, same shape; where σ = 0, max(μ − f* − ξ, 0).
    """
    mu = np.asarray(mean, dtype=np.float64)
    sigma = np.asarray(std, dtype=np.float64)
    gain = mu - best - xi
    positive = sigma > 0.0
    safe_sigma = np.where(positive, sigma, 1.0)
    z = gain / safe_sigma
    ei = gain * ndtr(z) + safe_sigma * _std_normal_pdf(z)
    return np.where(positive, np.maximum(ei, 0.0), np.maximum(gain, 0.0))


def log_h(z: np.ndarray) -> np.ndarray:
    """log h(z), h(z) = φ(z) + z Φ(z) (so EI = σ h(Z)), stable for very negative z.

    For z < −1: h(z) = φ(z) (1 − |z| m(|z|)) with the Mills ratio
    m(a) = Φ(−a)/φ(a) = √(π/2) erfcx(a/√2); beyond |z| = 1e3 the asymptotic
    1 − a m(a) ≈ 1/a² − 3/a⁴ avoids cancellation.
    """
    z = np.asarray(z, dtype=np.float64)
    out = np.empty_like(z)
    direct = z >= -1.0
    zd = z[direct]
    out[direct] = np.log(_std_normal_pdf(zd) + zd * ndtr(zd))
    a = -z[~direct]
    with np.errstate(over="ignore"):
        tail = np.where(a < 1e3, 1.0 - a * _SQRT_HALF_PI * erfcx(a / np.sqrt(2.0)),
                        1.0 / a**2 - 3.0 / a**4)
    out[~direct] = -0.5 * a**2 - _LOG_SQRT_2PI + np.log(tail)
    return out


def log_expected_improvement(mean: np.ndarray, std: np.ndarray, best: float,
                             xi: float = EPSILON) -> np.ndarray:
    """log EI, finite wherever σ > 0 (−inf where σ = 0 and μ ≤ f* + ξ)."""
    mu = np.asarray(mean, dtype=np.float64)
    sigma = np.asarray(std, dtype=np.float64)
    gain = mu - best - xi
    positive = sigma > 0.0
    safe_sigma = np.where(positive, sigma, 1.0)
    with np.errstate(divide="ignore"):
        value = np.log(safe_sigma) + log_h(gain / safe_sigma)
        degenerate = np.log(np.maximum(gain, 0.0))
    return np.where(positive, value, degenerate)


def maximise_on_interval(log_acquisition: Callable[[np.ndarray], np.ndarray],
                         lower: float, upper: float, grid_points: int = 901,
                         refine: bool = True) -> float:
    """Maximise a 1-D acquisition on [lower, upper]: dense grid, then local refinement.

    The grid has ``grid_points`` equally spaced points including both ends
    (901 on [1, 10]: a 0.01 step); the best grid point (first on ties) is then
    refined by bounded Brent search within one grid step on each side. Fully
    deterministic.

    Args:
        log_acquisition: Vectorised function x (Q,) -> log a(x) (Q,) (any function
            to maximise, e.g. a posterior mean).
        lower: Lower bound.
        upper: Upper bound.
        grid_points: Number of grid points (≥ 2).
        refine: Refine the best grid point locally.

    Returns:
        The maximiser x in [lower, upper].
    """
    grid = np.linspace(lower, upper, grid_points)
    values = log_acquisition(grid)
    values = np.where(np.isnan(values), -np.inf, values)
    index = int(np.argmax(values))
    best_x, best_value = float(grid[index]), float(values[index])
    if not refine or not np.isfinite(best_value):
        return best_x
    step = (upper - lower) / (grid_points - 1)
    a, b = max(lower, best_x - step), min(upper, best_x + step)
    from scipy.optimize import minimize_scalar  # lazily: `cutctl sweep` never needs it

    result = minimize_scalar(lambda x: -float(log_acquisition(np.array([x]))[0]),
                             bounds=(a, b), method="bounded",
                             options={"xatol": 1e-6 * step})
    if result.success and -float(result.fun) > best_value:
        return float(np.clip(result.x, lower, upper))
    return best_x

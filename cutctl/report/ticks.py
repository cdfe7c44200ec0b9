"""Axis view limits and ticks of the raster plotter (:mod:`cutctl.report.raster`).

View limits: the data limits of the lines, reference lines and spans (each only on
its data axes) widened by ``MARGIN`` (5 %) of their range on each side (in log10 for a
log axis) unless fixed by ``set_ylim``; axes made with ``sharex`` share their x limits.

Ticks: at most ``n = clip(L / (c · fontsize), 1, 9)`` intervals (c = 3 along x, 2
along y, L in points), the step the smallest of {1, 2, 2.5, 5, 10} · 10^k that covers
the view in n intervals with at least two ticks inside; labels carry the fewest
decimals that represent every tick exactly. Log axes tick the decades 10^k inside the
view (every m-th when there are more than n), labelled 10 with a superscript k.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

MARGIN = 0.05  # autoscaled view = data range widened by this fraction on each side
MAX_TICK_INTERVALS = 9
TICK_STEPS = (1.0, 2.0, 2.5, 5.0, 10.0)


def nice_ticks(low: float, high: float, max_intervals: int) -> NDArray[np.float64]:
    """Ticks of a linear axis viewing [low, high] (see the module docstring).

    The step is the smallest of {1, 2, 2.5, 5, 10} · 10^k for which the multiples of it
    inside the view number at most ``max_intervals + 1`` and at least 2 (fewer only if
    no step gives 2: a view narrower than its own rounding).
    """
    if not (math.isfinite(low) and math.isfinite(high)) or high <= low:
        return np.array([low]) if math.isfinite(low) else np.empty(0)
    intervals = max(1, int(max_intervals))
    span = high - low
    tolerance = span * 1e-9
    exponent = math.floor(math.log10(span / intervals))
    best: NDArray[np.float64] | None = None
    for power in (exponent - 1, exponent, exponent + 1, exponent + 2):
        for base in TICK_STEPS:
            step = base * 10.0 ** power
            first = math.ceil((low - tolerance) / step)
            last = math.floor((high + tolerance) / step)
            count = last - first + 1
            if count > intervals + 1:
                continue
            ticks = np.arange(first, last + 1, dtype=np.float64) * step
            if count >= 2:
                return np.where(np.abs(ticks) < step * 1e-9, 0.0, ticks)
            if best is None:
                best = ticks
    return best if best is not None else np.empty(0)


def tick_decimals(ticks: NDArray[np.float64]) -> int:
    """The fewest decimals (0–12) that write every tick exactly (to 1e-6 of its step)."""
    if len(ticks) < 2:
        scale = abs(float(ticks[0])) if len(ticks) and ticks[0] != 0 else 1.0
    else:
        scale = float(np.min(np.diff(ticks)))
    for decimals in range(13):
        if np.all(np.abs(np.round(ticks, decimals) - ticks) <= 1e-6 * scale):
            return decimals
    return 12


def format_ticks(ticks: NDArray[np.float64], minus: str = "-") -> list[str]:
    """Labels of linear ticks: fixed point with :func:`tick_decimals` decimals, or
    4 significant digits in e-notation beyond 1e6 or with more than 6 decimals."""
    if len(ticks) == 0:
        return []
    decimals = tick_decimals(ticks)
    largest = float(np.max(np.abs(ticks)))
    if largest >= 1e6 or decimals > 6:
        labels = [f"{v:.4g}" if v != 0 else "0" for v in ticks]
    else:
        labels = [f"{v:.{decimals}f}" for v in ticks]
    return [label.replace("-", minus) if label.startswith("-") or "e-" in label else label
            for label in labels]


def log_ticks(low: float, high: float, max_intervals: int) -> NDArray[np.float64]:
    """Decade exponents k (10^k inside [10^low, 10^high]); every m-th decade, m the
    smallest keeping at most ``max_intervals + 1`` of them. ``low``/``high`` in log10."""
    first, last = math.ceil(low - 1e-9), math.floor(high + 1e-9)
    if last < first:
        return np.empty(0)
    stride = max(1, math.ceil((last - first + 1) / (max_intervals + 1)))
    start = math.ceil(first / stride) * stride  # multiples of the stride, as matplotlib
    return np.arange(start, last + 1, stride, dtype=np.float64)


def view_limits(data_low: float, data_high: float, log: bool) -> tuple[float, float]:
    """Autoscaled view of data spanning [data_low, data_high] (log10 values if ``log``):
    widened by :data:`MARGIN` of the range each side; a single value is widened to
    ±5 % of itself (±1 for 0; ±1 decade on a log axis)."""
    if not (math.isfinite(data_low) and math.isfinite(data_high)):
        return (0.0, 1.0)
    span = data_high - data_low
    if span <= 0.0:
        half = 1.0 if log else (0.05 * abs(data_low) or 1.0)
        return (data_low - half, data_high + half)
    return (data_low - MARGIN * span, data_high + MARGIN * span)

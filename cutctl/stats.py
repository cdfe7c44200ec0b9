"""Order statistics without ``numpy.ma``: the median, a percentile, the sorted distinct values.

``np.median``, ``np.percentile`` (its partition indices go through ``np.unique``) and
``np.unique`` itself import ``numpy.ma`` on their first call in a process (a masked-array
check: ~18–30 ms of start-up, for an import nothing here uses). These helpers give the
same numbers from ``np.partition`` / ``np.sort`` alone (tests/io/test_stats.py compares
them with numpy exactly):

* median of n values x₍₀₎ <= … <= x₍ₙ₋₁₎ (the order statistics): x₍ₖ₎ for n = 2k + 1,
  (x₍ₖ₋₁₎ + x₍ₖ₎) / 2 for n = 2k, the sum rounded then halved, as ``np.mean`` of the two;
* percentile q ∈ [0, 100], numpy's default ``method="linear"`` (Hyndman & Fan's 7th):
  the virtual index h = (n − 1)·(q / 100), i = ⌊h⌋, γ = h − i, and the value
  x₍ᵢ₎ + γ (x₍ᵢ₊₁₎ − x₍ᵢ₎) for γ < 0.5, x₍ᵢ₊₁₎ − (1 − γ)(x₍ᵢ₊₁₎ − x₍ᵢ₎) otherwise (numpy's
  two-sided lerp, exact at both ends); h >= n − 1 gives x₍ₙ₋₁₎;
* NaN as numpy: a NaN among the values gives NaN; no
  values give NaN (numpy: NaN with a warning for the median, an error for a percentile).

The arithmetic is float64 (integer input is converted first: exact below 2⁵³), so for
float64 input the results are numpy's bit for bit.
"""

from __future__ import annotations

from typing import TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

_ScalarT = TypeVar("_ScalarT", bound=np.generic)


def median(values: ArrayLike) -> float:
    """The median of all ``values``: ``np.median``'s result.

    With x₍₀₎ <= … <= x₍ₙ₋₁₎ the n values sorted: x₍ₖ₎ for n = 2k + 1, (x₍ₖ₋₁₎ + x₍ₖ₎) / 2
    for n = 2k; only those order statistics (and the largest, for the NaN check: NaN
    sorts last) are placed, by ``np.partition``.

    Args:
        values: The values (any shape, flattened; converted to float64).

    Returns:
        The median; NaN where a NaN is among the values or there are none.
    """
    data = np.asarray(values, dtype=np.float64).reshape(-1)
    n = data.shape[0]
    if n == 0:
        return float("nan")
    half = n // 2
    kth = [half - 1, half, n - 1] if n % 2 == 0 else [half, n - 1]
    part = np.partition(data, kth)
    if np.isnan(part[n - 1]):
        return float("nan")
    if n % 2 == 0:
        return float((part[half - 1] + part[half]) / 2.0)
    return float(part[half])


def percentile(values: ArrayLike, q: float) -> float:
    """The q-th percentile of all ``values``: ``np.percentile(values, q)`` (linear).

    h = (n − 1)·(q / 100), i = ⌊h⌋, γ = h − i; the value is x₍ᵢ₎ + γ (x₍ᵢ₊₁₎ − x₍ᵢ₎) for
    γ < 0.5 and x₍ᵢ₊₁₎ − (1 − γ)(x₍ᵢ₊₁₎ − x₍ᵢ₎) for γ >= 0.5, numpy's operations in its
    order; h >= n − 1 gives the largest value x₍ₙ₋₁₎.

    Args:
        values: The values (any shape, flattened; converted to float64).
        q: The percentile [%], in [0, 100].

    Returns:
        The percentile; NaN if a NaN is among the values or there are none.

    Raises:
        ValueError: ``q`` outside [0, 100] (or NaN): a caller's bug, not the user's input.
    """
    if not 0.0 <= q <= 100.0:
        raise ValueError(f"a percentile must be in [0, 100], got {q!r}")
    data = np.asarray(values, dtype=np.float64).reshape(-1)
    n = data.shape[0]
    if n == 0:
        return float("nan")
    virtual = (n - 1) * (float(q) / 100.0)
    # numpy's indices: ⌊h⌋ and ⌊h⌋ + 1, both -1 (the last) for h >= n − 1; γ = h − the
    # first of them (so h + 1 there: the lerp then returns x₍ₙ₋₁₎ − 0).
    lower = -1 if virtual >= n - 1 else int(np.floor(virtual))
    upper = -1 if lower == -1 else lower + 1
    part = np.partition(data, sorted({0, lower % n, upper % n, n - 1}))
    if np.isnan(part[n - 1]):
        return float("nan")
    below, above = part[lower], part[upper]
    gamma = virtual - float(lower)
    difference = above - below
    if gamma >= 0.5:
        return float(above - difference * (1.0 - gamma))
    return float(below + difference * gamma)


def unique_sorted(values: NDArray[_ScalarT]) -> NDArray[_ScalarT]:
    """The sorted distinct values of ``values`` (flattened): ``np.unique(values)``.

    Sorts, then keeps each element that differs from its predecessor (``!=``: 0.0 and
    −0.0 are one value, which of the two is kept is unspecified, as in numpy); all NaNs
    are one value, last (numpy's ``equal_nan=True``). The dtype is kept.

    Args:
        values: The values (any shape).

    Returns:
        A 1-D array of the distinct values, ascending.
    """
    ordered = np.sort(np.asarray(values).reshape(-1))
    keep = np.empty(ordered.shape[0], dtype=np.bool_)
    keep[:1] = True
    np.not_equal(ordered[1:], ordered[:-1], out=keep[1:])
    if ordered.dtype.kind in "fc" and ordered.shape[0] > 0 and np.isnan(ordered[-1]):
        first_nan = int(np.argmax(np.isnan(ordered)))
        keep[first_nan + 1:] = False
    return ordered[keep]

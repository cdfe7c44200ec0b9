"""cutctl.stats against numpy: the same float64 numbers, bit for bit, over random inputs.

Exact equality throughout (``==`` / ``np.array_equal``, NaN where numpy gives NaN): the
helpers perform numpy's operations in numpy's order (the median's (a + b) / 2, the
percentile's two-sided lerp), so not even 1 ulp is allowed.
"""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest

from cutctl.stats import median, percentile, unique_sorted


def _samples(rng: np.random.Generator, n: int) -> np.ndarray:
    """n values on a random scale; every other draw rounded (ties)."""
    values = rng.normal(size=n) * 10.0 ** float(rng.integers(-6, 7))
    return np.round(values) if rng.random() < 0.5 else values


def _same(ours: float, numpy_value: float) -> bool:
    return ours == numpy_value or (np.isnan(ours) and np.isnan(numpy_value))


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 8, 11, 64, 1001])
def test_median_equals_numpy(n: int) -> None:
    rng = np.random.default_rng(n)
    for _ in range(50):
        values = _samples(rng, n)
        assert median(values) == np.median(values)
        assert isinstance(median(values), float)


def test_median_of_integers_equals_numpy() -> None:
    rng = np.random.default_rng(1)
    for n in (1, 2, 7, 10):
        values = rng.integers(-1000, 1000, size=n)
        assert median(values) == np.median(values)


@pytest.mark.parametrize("q", [0, 50, 99, 100, 0.5, 25, 37.3, 99.9])
@pytest.mark.parametrize("n", [1, 2, 3, 10, 101, 1000])
def test_percentile_equals_numpy(n: int, q: float) -> None:
    rng = np.random.default_rng(1000 * n + int(10 * q))
    for _ in range(30):
        values = _samples(rng, n)
        assert percentile(values, q) == np.percentile(values, q)


def test_percentile_at_random_q_equals_numpy() -> None:
    rng = np.random.default_rng(3)
    for _ in range(2000):
        values = _samples(rng, int(rng.integers(1, 60)))
        q = float(rng.uniform(0.0, 100.0))
        assert percentile(values, q) == np.percentile(values, q)


def test_percentile_ends_are_the_extremes_and_the_median_is_p50() -> None:
    rng = np.random.default_rng(4)
    values = rng.normal(size=37)
    assert percentile(values, 0) == values.min()
    assert percentile(values, 100) == values.max()
    assert percentile(values, 50) == median(values)


@pytest.mark.parametrize("values", [[np.nan, 1.0], [1.0, 2.0, np.nan, 3.0], [np.nan],
                                    [np.inf, np.inf], [1.0, np.inf], [-np.inf, np.inf],
                                    [-np.inf, 1.0, 2.0]])
def test_nan_and_infinite_values_as_numpy(values: list[float]) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # inf - inf, numpy's too
        assert _same(median(values), float(np.median(values)))
        for q in (0, 30, 50, 70, 100):
            assert _same(percentile(values, q), float(np.percentile(values, q)))


def test_a_nan_among_the_values_gives_nan() -> None:
    values = np.arange(12.0).reshape(3, 4)
    assert median(values) == np.median(values)  # flattened, as numpy's
    values[1, 2] = np.nan
    assert np.isnan(median(values)) and np.isnan(np.median(values))
    assert np.isnan(median(values[1])) and median(values[0]) == np.median(values[0])


def test_no_values_give_nan() -> None:
    assert np.isnan(median([])) and np.isnan(percentile([], 50))
    assert np.isnan(median(np.empty((0, 3))))


@pytest.mark.parametrize("q", [-1.0, 100.5, float("nan")])
def test_percentile_outside_0_100_is_refused(q: float) -> None:
    with pytest.raises(ValueError, match="percentile"):
        percentile([1.0, 2.0], q)


def test_unique_sorted_equals_numpy() -> None:
    rng = np.random.default_rng(5)
    for n in (0, 1, 2, 9, 100):
        integers = rng.integers(0, 12, size=n)
        ours = unique_sorted(integers)
        assert ours.dtype == integers.dtype
        assert np.array_equal(ours, np.unique(integers))
        floats = np.round(rng.normal(size=(n, 2)), 1)
        assert np.array_equal(unique_sorted(floats), np.unique(floats))


def test_unique_sorted_collapses_nans_as_numpy() -> None:
    values = np.array([3.0, np.nan, 1.0, np.nan, 3.0, -np.inf])
    assert np.array_equal(unique_sorted(values), np.unique(values), equal_nan=True)
    assert np.array_equal(unique_sorted(values), [-np.inf, 1.0, 3.0, np.nan],
                          equal_nan=True)


def test_helpers_import_no_numpy_ma() -> None:
    """The point of the module: a fresh interpreter using all three has no numpy.ma."""
    probe = ("import sys; from cutctl.stats import median, percentile, unique_sorted; "
             "median([3.0, 1.0, 2.0, 4.0]); median([[1.0, 2.0]]); "
             "percentile([1.0, 5.0, 2.0], 99); unique_sorted([2, 1, 2]); "
             "print('numpy.ma' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          check=True)
    assert done.stdout.strip() == "False"

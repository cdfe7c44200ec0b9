"""The lab phantom: the seeded toughness field, the stick–slip crack advance, and that the
ideal phantom is still today's model (stored arrays, within a stated tolerance)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import curve_fit

from cutctl.sim.tissue.config import TissueConfig, build_tissue_model
from cutctl.sim.tissue.cutting import CuttingModel
from cutctl.sim.tissue.drive import Sawing, drive, excision
from cutctl.sim.tissue.heterogeneity import HeterogeneityParameters, ToughnessField
from tests.data.make_references import load_reference, thinned
from tests.tissue.helpers import (
    drive_with_storage,
    energy_defect,
    ideal_excision_wrench,
    random_smooth_motion,
    steady_motion,
)


def lab_model(config: TissueConfig, seed: int = 0, **changes: float) -> CuttingModel:
    """The heterogeneous cutting model with some heterogeneity parameters changed."""
    het = dataclasses.replace(config.heterogeneity, **changes)
    return CuttingModel(config.cutting, config.phantom, config.blade, het, seed)


def make_field(config: TissueConfig, seed: int, **changes: float) -> ToughnessField:
    het = dataclasses.replace(config.heterogeneity, **changes)
    return ToughnessField(het.mean_toughness, het, config.phantom.length,
                          config.phantom.width, seed)


def test_ideal_phantom_is_todays_model(config: TissueConfig) -> None:
    """The ideal phantom's wrench on the nominal excision (3 Hz sawing) is still the
    stored one, tests/data/ideal_excision.npz, made by
    ``python -m tests.data.make_references ideal_excision`` from today's code (when it was
    made, equal to the pre-heterogeneity model of commit ac5a70b bit for bit with that
    commit's scipy-made blade axes, and to 1e-14 N with cutctl.spatial's).

    Tolerance: 1e-10 of each array's peak (3.5 N, 0.011 N·m), absolute. Across machines
    only rounding differs (libm's last bit, numpy's SIMD reductions): feeding the model
    inputs that differ in the last bit (cutctl.spatial's rotation formulas against
    scipy's, ~3e-16 relative) moves the force by 1e-14 N and the torque by 3e-17 N·m,
    ~3e-15 of the peaks, with no growth along the 10.8 s run. 1e-10 leaves four orders of
    margin over that and is far below any change of the model: the fracture toughness
    changed by 1 ppm moves force and torque by 8e-7 of their peaks.
    """
    stored, stride = load_reference("ideal_excision")
    today = thinned(ideal_excision_wrench(config), stride)
    assert today.keys() == stored.keys() == {"force", "torque"}
    for key, reference in stored.items():
        assert today[key].shape == reference.shape
        peak = float(np.max(np.abs(reference)))
        assert peak > 0.0
        np.testing.assert_allclose(today[key], reference, rtol=0.0, atol=1e-10 * peak,
                                   err_msg=key)


def test_lab_without_spread_or_stick_slip_is_the_ideal_model(config: TissueConfig) -> None:
    # CV = 0, a = 0 and the ideal phantom's toughness: the lab code path reduces exactly
    # to R = R0.
    motion = excision(sawing=Sawing(frequency=3.0))
    ideal = drive(build_tissue_model("cutting", config), motion)
    flat = drive(lab_model(config, 3, toughness_cv=0.0, stick_slip_amplitude=0.0,
                           between_trial_cv=0.0, relaxation_time=0.0,
                           mean_toughness=config.cutting.fracture_toughness), motion)
    assert np.array_equal(ideal.force, flat.force)
    assert np.array_equal(ideal.torque, flat.torque)


def test_same_seed_same_field_different_seeds_differ(config: TissueConfig) -> None:
    a, b, c = make_field(config, 5), make_field(config, 5), make_field(config, 6)
    assert np.array_equal(a.values, b.values) and a.jitter == b.jitter
    assert not np.allclose(a.values, c.values)
    assert (a.values > 0).all()
    # The model built twice with one seed gives the same forces; another seed does not.
    motion = excision(sawing=Sawing(frequency=2.0))
    first = drive(lab_model(config, 5), motion).force
    assert np.array_equal(first, drive(lab_model(config, 5), motion).force)
    assert not np.allclose(first, drive(lab_model(config, 6), motion).force)


def gaussian_correlation(lag: np.ndarray, length: float) -> np.ndarray:
    return np.exp(-0.5 * (lag / length) ** 2)


@pytest.mark.parametrize("changes", [
    # The shipped field (CV 0.25 over 40 mm) has only ~6 correlation areas per sheet: 12
    # sheets cannot estimate its statistics to 10 %; its CV with the shipped cell size:
    {"toughness_cv": 0.25, "correlation_length": 0.005},
    {"toughness_cv": 0.5, "correlation_length": 0.003},
    {"toughness_cv": 0.1, "correlation_length": 0.008, "field_cell": 0.001},
])
def test_field_statistics_are_the_configured_ones(config: TissueConfig,
                                                  changes: dict[str, float]) -> None:
    # The field of one sheet: no sheet-to-sheet factor (tests/tissue/test_phantom_mechanisms).
    changes = {**changes, "between_trial_cv": 0.0}
    het = dataclasses.replace(config.heterogeneity, **changes)
    fields = [make_field(config, seed, **changes) for seed in range(12)]
    values = np.stack([f.values for f in fields])
    mean = het.mean_toughness
    # Lognormal with mean R0 and the configured CV (pooled over 12 seeds).
    assert values.mean() == pytest.approx(mean, rel=0.05)
    assert values.std() / values.mean() == pytest.approx(het.toughness_cv, rel=0.1)
    # Correlation of the standardised log-field (known mean 0 and variance 1) along x
    # and y, fitted with exp(-r^2 / (2 l^2)): l is the configured correlation length.
    g = np.stack([f.gaussian for f in fields])
    assert g.var() == pytest.approx(1.0, rel=0.1)
    cell = het.field_cell
    lags = np.arange(0, int(2.5 * het.correlation_length / cell) + 1)
    corr_x = np.array([np.mean(g[:, : g.shape[1] - k] * g[:, k:]) for k in lags])
    corr_y = np.array([np.mean(g[:, :, : g.shape[2] - k] * g[:, :, k:]) for k in lags])
    for corr in (corr_x, corr_y):
        (fitted,), _ = curve_fit(gaussian_correlation, lags * cell, corr,
                                 p0=[het.correlation_length])
        assert fitted == pytest.approx(het.correlation_length, rel=0.1)
    # And the log-toughness is that field: ln R = ln R0 - s^2/2 + s g.
    s = np.sqrt(np.log1p(het.toughness_cv**2))
    assert np.allclose(np.log(values), np.log(mean) - 0.5 * s * s + s * g)


def test_field_reads_bilinearly_between_cell_centres(config: TissueConfig) -> None:
    field = make_field(config, 2)
    cell, x0, y0 = field.cell, -0.5 * config.phantom.length, -0.5 * config.phantom.width
    i, j = 57, 31
    cx, cy = x0 + (i + 0.5) * cell, y0 + (j + 0.5) * cell
    assert field.at(cx, cy) == pytest.approx(field.values[i, j], rel=1e-12)
    mid = field.at(cx + 0.5 * cell, cy + 0.25 * cell)
    v = field.values
    expected = 0.5 * (0.75 * v[i, j] + 0.25 * v[i, j + 1]) + 0.5 * (0.75 * v[i + 1, j]
                                                                  + 0.25 * v[i + 1, j + 1])
    assert mid == pytest.approx(expected, rel=1e-12)
    assert field.at(-1.0, -1.0) == v[0, 0] and field.at(1.0, 1.0) == v[-1, -1]  # clamped


def test_fracture_law_reads_the_field_at_the_tip(config: TissueConfig) -> None:
    model = lab_model(config, 4)
    motion = steady_motion(0.01, 0.003, pitch=-0.7, duration=0.3)
    for k in range(len(motion)):
        model.wrench(motion.state(k), 0.001)
        diag = model.diagnostics()
        x, y = motion.position[k, :2]
        assert diag.toughness == pytest.approx(model.toughness_field.at(x, y) * diag.load_factor,
                                               rel=1e-12)


def test_stick_slip_cycles_keep_the_mean_toughness(config: TissueConfig) -> None:
    # A homogeneous phantom (CV = 0) with stick-slip, a steady straight cut 3 mm deep at
    # 10 mm/s through virgin material: the load factor saw-tooths within [1 - a, 1 + a],
    # one cycle per stick_slip_length of advance on average, and averages 1 over the
    # advance (the mean energy per crack area is the toughness).
    a, cycle = 0.3, 0.001
    model = lab_model(config, 1, toughness_cv=0.0, stick_slip_amplitude=a,
                      stick_slip_length=cycle)
    motion = steady_motion(0.01, 0.003, duration=3.0, start=(-0.05, 0.0))
    loads = []
    for k in range(len(motion)):
        model.wrench(motion.state(k), 0.001)
        loads.append(model.diagnostics().load_factor)
    load = np.array(loads)
    assert load.min() >= 1.0 - a - 1e-12 and load.max() < 1.0 + a
    drops = int(np.sum(np.diff(load) < -a))
    advance = 0.01 * 3.0  # [m] all of it in virgin material, pushing (pitch 0)
    assert drops == pytest.approx(advance / cycle, rel=0.15)
    assert load.mean() == pytest.approx(1.0, abs=0.03)
    assert np.abs(np.diff(load)[np.diff(load) > -a]).max() < 0.05  # rises gradually


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_lab_phantom_never_gains_energy(config: TissueConfig, seed: int) -> None:
    # Random smooth motions from the virgin lab phantom (a strongly heterogeneous field
    # and stick-slip): the tissue's work on the blade is paid from its stored energy at
    # every tick, so the cumulative work is never positive.
    dt = 0.001
    motion = random_smooth_motion(seed, dt)
    model = lab_model(config, seed % 1000, toughness_cv=0.8, stick_slip_amplitude=0.6,
                      stick_slip_length=0.0005)
    result, stored = drive_with_storage(model, motion)
    work = np.cumsum(result.power) * dt
    assert np.isfinite(work).all()
    assert stored.min() >= 0.0
    assert energy_defect(result, stored).max() <= 1e-15
    assert (work + stored).max() <= 1e-15


def test_parameters_are_checked(config: TissueConfig) -> None:
    from cutctl.errors import ConfigError

    with pytest.raises(ConfigError, match=r"heterogeneity\.stick_slip_amplitude"):
        dataclasses.replace(config.heterogeneity, stick_slip_amplitude=1.5)
    with pytest.raises(ConfigError, match=r"heterogeneity\.toughness_cv"):
        HeterogeneityParameters(1000.0, -0.1, 0.005, 0.0005, 0.2, 0.001)
    with pytest.raises(ConfigError, match=r"heterogeneity\.mean_toughness"):
        HeterogeneityParameters(-1.0, 0.1, 0.005, 0.0005, 0.2, 0.001)


@pytest.mark.parametrize("radius", [1, 6, 23])
def test_field_convolution_is_scipys_bit_for_bit(radius: int) -> None:
    """correlate_symmetric makes the same field as scipy.ndimage.correlate1d did (the
    seeded fields of earlier runs and calibrations are unchanged)."""
    from scipy.ndimage import correlate1d

    from cutctl.sim.tissue.heterogeneity import correlate_symmetric

    offsets = np.arange(-radius, radius + 1, dtype=np.float64)
    kernel = np.exp(-0.5 * (offsets / (0.4 * radius + 0.3)) ** 2)
    kernel /= np.sqrt(np.sum(kernel**2))
    noise = np.random.default_rng(radius).standard_normal((70, 53))
    for axis in (0, 1):
        np.testing.assert_array_equal(correlate_symmetric(noise, kernel, axis),
                                      correlate1d(noise, kernel, axis=axis, mode="constant"))

"""The lab phantom's issue-20 mechanisms: the per-trial sheet-and-blade factor (lognormal
over the seeds)
and the stored-energy relaxation time, against their analytic statistics and solutions."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from cutctl.sim.tissue.config import TissueConfig
from cutctl.sim.tissue.cutting import CuttingModel
from cutctl.sim.tissue.heterogeneity import ToughnessField, lognormal_sigma, trial_factor
from tests.tissue.helpers import drive_with_storage, energy_defect, steady_motion


def flat_lab(config: TissueConfig, seed: int = 0, **changes: float) -> CuttingModel:
    """A homogeneous lab phantom (no field, no stick-slip), some parameters changed."""
    het = dataclasses.replace(config.heterogeneity, toughness_cv=0.0, stick_slip_amplitude=0.0,
                              **changes)
    return CuttingModel(config.cutting, config.phantom, config.blade, het, seed)


@pytest.mark.parametrize("cv", [0.2, 0.4])
def test_trial_factor_is_lognormal_with_mean_one_and_the_configured_cv(cv: float) -> None:
    # The factors of 6000 consecutive seeds (a low-discrepancy sequence: closer to the
    # distribution than 6000 independent draws, whose standard errors would be ~cv/77
    # and ~cv/110).
    factors = np.array([trial_factor(cv, seed) for seed in range(6000)])
    assert (factors > 0).all()
    assert factors.mean() == pytest.approx(1.0, abs=4 * cv / 77)
    assert factors.std() / factors.mean() == pytest.approx(cv, rel=0.06)
    logs = np.log(factors)
    sigma = lognormal_sigma(cv)
    assert logs.std() == pytest.approx(sigma, rel=0.04)
    assert logs.mean() == pytest.approx(-0.5 * sigma**2, abs=4 * sigma / 77)
    skew = float(np.mean((logs - logs.mean()) ** 3) / logs.std() ** 3)
    assert abs(skew) < 0.15  # the log is normal (a symmetric distribution)
    assert trial_factor(cv, 11) == trial_factor(cv, 11)
    assert trial_factor(0.0, 11) == 1.0
    # Seed 0 cuts the median sheet; any 10 consecutive seeds span its deciles evenly.
    assert trial_factor(cv, 0) == pytest.approx(math.exp(-0.5 * sigma**2), rel=1e-12)
    for first in (0, 37, 1000):
        u = np.sort([(0.5 + k * (math.sqrt(5) - 1) / 2) % 1.0 for k in range(first, first + 10)])
        assert np.diff(np.concatenate([[0.0], u, [1.0]])).max() < 0.2


def test_sheet_factor_scales_the_whole_field(config: TissueConfig) -> None:
    base = dataclasses.replace(config.heterogeneity, between_trial_cv=0.0)
    spread = dataclasses.replace(config.heterogeneity, between_trial_cv=0.4)
    length, width = config.phantom.length, config.phantom.width
    for seed in (0, 1, 2):
        a = ToughnessField(base.mean_toughness, base, length, width, seed)
        b = ToughnessField(spread.mean_toughness, spread, length, width, seed)
        factor = trial_factor(0.4, seed)
        assert b.trial_factor == factor and b.sheet_mean == pytest.approx(
            base.mean_toughness * factor, rel=1e-12)
        np.testing.assert_allclose(b.values, a.values * factor, rtol=1e-12)
        model = CuttingModel(config.cutting, config.phantom, config.blade, spread, seed)
        assert model._toughness == b.sheet_mean  # cap and spring of the trial's sheet


@pytest.mark.parametrize("tau", [0.03, 0.5, 1.9])
def test_relaxation_step_response_is_the_first_order_rise(config: TissueConfig,
                                                          tau: float) -> None:
    # A blade already engaged 3 mm deep starts at 10 mm/s into virgin material: every
    # term of the steady law is constant, so the force is the Maxwell element's step
    # response F(t) = F_ss (1 - exp(-t / tau)) at t = (k + 1) dt, exactly.
    dt = 0.001
    model = flat_lab(config, relaxation_time=tau)
    motion = steady_motion(0.01, 0.003, duration=min(5 * tau, 2.0), dt=dt)
    force = np.array([model.wrench(motion.state(k), dt).force[0] for k in range(len(motion))])
    steady = force[-1] / -math.expm1(-len(force) * dt / tau)  # F_ss from the last sample
    t = (np.arange(len(force)) + 1) * dt
    np.testing.assert_allclose(force, steady * -np.expm1(-t / tau), rtol=1e-9)
    assert steady < 0  # resists the +x motion
    # After one tau the force is 63 % of the steady force, whatever tau.
    k = round(tau / dt) - 1
    assert force[k] / steady == pytest.approx(1 - math.exp(-1), rel=1e-9)


def test_sawing_reversal_releases_the_stored_load_and_stays_passive(config: TissueConfig
                                                                    ) -> None:
    # Forward 0.8 s at 10 mm/s (the load builds over tau = 0.5 s), then back at 10 mm/s:
    # the element's spring gives its load back on the reversal (stored energy falls to a
    # small fraction within a few ms, the blade recovers at most what was stored) and the
    # tissue never does net work.
    dt = 0.001
    model = flat_lab(config, relaxation_time=0.5)
    forward = steady_motion(0.01, 0.003, duration=0.8, dt=dt)
    back = steady_motion(-0.01, 0.003, duration=0.4, dt=dt,
                         start=(float(forward.position[-1, 0]) + 0.01 * dt, 0.0))
    t = np.concatenate([forward.t, forward.t[-1] + dt + back.t])
    motion = dataclasses.replace(
        forward, t=t, position=np.concatenate([forward.position, back.position]),
        rotation=np.concatenate([forward.rotation, back.rotation]),
        linear_velocity=np.concatenate([forward.linear_velocity, back.linear_velocity]),
        angular_velocity=np.concatenate([forward.angular_velocity, back.angular_velocity]),
        travel=np.concatenate([forward.travel, back.travel]))
    result, stored = drive_with_storage(model, motion)
    turn = len(forward.t)
    held = stored[turn - 1]
    assert held > 0
    # Released within 0.1 s of the reversal (the spring unloads at K |u|, K = c_max / tau:
    # |g| / (K |u|) ~ 50 ms here; then the resistance builds the other way).
    assert stored[turn:turn + 100].min() < 0.05 * held
    given_back = np.sum(np.clip(result.power[turn:], 0.0, None)) * dt
    assert 0 < given_back <= held * (1 + 1e-9)
    assert energy_defect(result, stored).max() <= 1e-15
    assert (np.cumsum(result.power) * dt + stored).max() <= 1e-15

"""Profile statistics and coverage (issue 20): known profiles, known answers."""

from __future__ import annotations

import numpy as np
import pytest

from cutctl.errors import InputError
from cutctl.forces.hmm import HmmFit
from cutctl.optimise.profile_targets import (
    ProfileStats,
    coverage,
    population_targets,
    profile_stats,
)


def fit(q_uu: float = 0.9, pi_u: float = 0.6) -> HmmFit:
    q = np.array([[0.8, 0.2], [1.0 - q_uu, q_uu]])
    return HmmFit(v_L=0.2, v_U=1.0, var_L=0.01, var_U=0.01, Q=q,
                  startprob=np.array([1.0, 0.0]), pi=np.array([1.0 - pi_u, pi_u]),
                  n_samples=240)


def test_profile_stats_of_known_cuts() -> None:
    dt = 1.0 / 30.0
    ramp = np.linspace(0.0, 1.0, 31)  # 0..1: 7 samples at >= 0.8 of the peak
    flat = np.full(60, 0.5)  # CV 0, held the whole cut
    stats = profile_stats([ramp, flat], fit(), eta=0.5, dt=dt)
    assert stats.cut_means == pytest.approx([0.5, 0.5])
    assert stats.cut_cvs[0] == pytest.approx(ramp.std() / 0.5)
    assert stats.cut_cvs[1] == 0.0
    assert stats.hold_s == pytest.approx([7 * dt, 60 * dt])
    assert stats.peak == 1.0
    assert (stats.level_l, stats.level_u, stats.pi_u) == pytest.approx((0.1, 0.5, 0.6))
    assert stats.dwell_u_s == pytest.approx(dt / 0.1)
    assert ProfileStats.from_json(stats.to_json()).to_json() == stats.to_json()
    with pytest.raises(InputError):
        profile_stats([], fit(), 0.5, dt)


def test_between_trial_share_and_cv_of_a_known_design() -> None:
    # Trials of means 1 +- d (half each), every trial's cuts at +-w around it: the cut
    # means' variance is d^2 + w^2, of which d^2 lies between trials; CV_b = d.
    rng = np.random.default_rng(3)
    d, w = 0.4, 0.2
    trials = []
    for t in range(40):
        level = 1.0 + (d if t % 2 else -d)
        cuts = level + w * np.array([1.0, -1.0, 1.0, -1.0])
        trials.append(ProfileStats(cuts, np.full(4, 0.3), np.full(4, 1.0), 2.0,
                                   float(rng.uniform()), 0.1, 0.5, 1.0))
    targets = population_targets(trials)
    assert targets["between_cv"] == pytest.approx(d, rel=1e-12)
    assert targets["between_share"] == pytest.approx(d**2 / (d**2 + w**2), rel=1e-12)
    assert targets["within_cv"][0] == pytest.approx(0.3)
    assert targets["peak_max"] == 2.0
    with pytest.raises(InputError):
        population_targets(trials[:1])


def test_coverage_finds_the_nearest_robot_trial_of_every_human() -> None:
    rng = np.random.default_rng(0)
    humans = rng.normal(size=(18, 4))
    robots = rng.normal(size=(50, 4))
    cover = coverage(humans, robots)
    brute = np.array([[np.linalg.norm(h - r) for r in robots] for h in humans])
    assert cover.distance == pytest.approx(brute.min(axis=1), rel=1e-12)
    assert (cover.nearest == brute.argmin(axis=1)).all()
    # A robot trial exactly at a human is at distance 0 from it.
    exact = coverage(humans, np.vstack([robots, humans[5]]))
    assert exact.distance[5] == 0.0 and exact.nearest[5] == 50
    assert cover.median == pytest.approx(float(np.median(cover.distance)))
    with pytest.raises(InputError):
        coverage(humans, np.zeros((0, 4)))

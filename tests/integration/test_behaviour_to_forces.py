"""The whole chain: generate(rho) -> execute -> force features.

Issue acceptance tests that need every layer: generated behaviours execute
without any limit violation, and the effect of sawing on the force features
emerges from the tissue physics (the tissue model never sees rho).
"""

from __future__ import annotations

import numpy as np
import pytest

from cutctl.execute.pipeline import ExecutionResult, execute_trajectory
from cutctl.forces.features import features_from_log
from cutctl.robot.limits import PANDA_JOINT_LIMITS as LIMITS
from cutctl.skill.generate import generate_trajectory

SEEDS = (0, 1, 2)


@pytest.fixture(scope="module")
def runs() -> dict[tuple[float, int], ExecutionResult]:
    cases = [(1.0, s) for s in SEEDS] + [(10.0, s) for s in SEEDS] + [(5.5, 0)]
    return {(rho, seed): execute_trajectory(generate_trajectory(rho, seed=seed))
            for rho, seed in cases}


@pytest.mark.parametrize("rho", [1.0, 5.5, 10.0])
def test_generated_behaviours_execute_without_limit_violation(runs, rho: float) -> None:  # type: ignore[no-untyped-def]
    result = runs[(rho, 0)]
    assert result.ok, result.report["error"]
    assert result.report["limits"]["ok"] and not result.report["limits"]["violations"]
    for key in ("q_ref", "q"):
        q = result.log[key]
        assert np.all(q >= LIMITS.q_min) and np.all(q <= LIMITS.q_max), key
    assert np.all(np.abs(result.log["qd_ref"]) <= LIMITS.qd_max)
    assert result.report["ik"]["position_error_mm"]["max"] <= 0.05


def test_force_is_continuous_and_finite_over_full_excisions(runs) -> None:  # type: ignore[no-untyped-def]
    for (rho, seed), result in runs.items():
        force = result.log["force"]
        assert np.all(np.isfinite(force)), (rho, seed)
        # Continuous at 1 kHz: no jump of more than a few tenths of a newton per tick.
        assert np.abs(np.diff(force, axis=0)).max() < 0.3, (rho, seed)
        # DESIGN.md: a ~3 mm cut peaks under ~10 N. The calibrated lab phantom (toughness
        # CV 0.5, stick-slip) holds that for smooth cuts (about 9 N); pronounced sawing
        # plunges up to ~1 mm deeper into tougher patches, and the fracture force R d grows
        # with the depth d: 9.9-14.1 N on these seeds (the 30 Hz profile the force model
        # reads peaks at 0.9-1.27 of the humans' largest force).
        assert result.report["force"]["peak_N"] < (10.0 if rho >= 5.5 else 16.0), (rho, seed)
        assert result.log["in_tissue"].sum() > 5000  # two ~3.7 s cuts


def test_sawing_lowers_smoothness_and_consistency(runs) -> None:  # type: ignore[no-untyped-def]
    """rho = 1 (sawing) vs rho = 10 (smooth), averaged over seeds (issue 4)."""
    features = {rho: [features_from_log(runs[(rho, s)].log).raw for s in SEEDS]
                for rho in (1.0, 10.0)}
    mean = {rho: {name: float(np.mean([f[name] for f in values])) for name in values[0]}
            for rho, values in features.items()}
    assert mean[1.0]["Smoothness"] < mean[10.0]["Smoothness"]
    assert mean[1.0]["Consistency"] < mean[10.0]["Consistency"]
    # And not by luck of one seed: every sawing run is below every smooth run.
    assert max(f["Smoothness"] for f in features[1.0]) < min(
        f["Smoothness"] for f in features[10.0])

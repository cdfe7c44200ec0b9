"""The cutting model in the real closed loop: MuJoCo at 1 kHz, joint impedance, F/T feedforward.

The blade at rest inside the tissue is where an explicit coupling is most
fragile: the previous law acted there as a damper of ~3400 N·s/m, above what
the arm's 0.45 kg at the blade can take in a 1 ms tick, and the force flipped
sign every tick (torque rate 4.6 times the Franka limit on joint 4).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from cutctl.execute.pipeline import ExecutionResult, execute_trajectory
from cutctl.trajectory import Trajectory, load_trajectory

EXAMPLE = Path(__file__).resolve().parents[2] / "trajectories" / "example.npz"
DEPTH = 0.003  # [m]
LAB_SMOOTHNESS_N = 0.35  # [N] bound on the force's second difference (see below)


def in_depth(example: Trajectory) -> Trajectory:
    """The example never shallower than 3 mm: it starts, crosses over and ends 3 mm deep."""
    position = example.position.copy()
    position[:, 2] = np.minimum(position[:, 2], -DEPTH)
    return dataclasses.replace(example, position=position)


@pytest.fixture(scope="module")
def example() -> Trajectory:
    return load_trajectory(EXAMPLE)


@pytest.fixture(scope="module")
def in_depth_run(example: Trajectory) -> ExecutionResult:
    return execute_trajectory(in_depth(example))


@pytest.fixture(scope="module")
def example_run(example: Trajectory) -> ExecutionResult:
    return execute_trajectory(example)


def second_difference(force: np.ndarray) -> np.ndarray:
    """|F_k+1 - 2 F_k + F_k-1| per axis [N]."""
    return np.abs(force[2:] - 2.0 * force[1:-1] + force[:-2])


def test_blade_at_rest_in_the_tissue_executes_within_limits(
        in_depth_run: ExecutionResult) -> None:
    result = in_depth_run
    assert result.ok, result.report["error"]
    log = result.log
    # The run does rest in the tissue: the blade is inside at the start and end of the
    # trajectory (the dwells around the descent and the retract).
    inside = log["in_tissue"]
    cut = np.flatnonzero(log["phase"] == 3)
    assert inside[cut[0] - 150:cut[0]].all() and inside[cut[-1]:cut[-1] + 150].all()
    assert result.report["limits"]["max_ratio"]["torque_rate"] < 1.0
    assert result.report["limits"]["max_ratio"]["torque"] < 1.0
    # The sensed force is smooth at every tick: no 500 Hz oscillation (of several N).
    # The bound leaves room for the lab F/T sensor's white noise (std <= 0.02 N: its
    # second difference has std <= 0.05 N, max ~0.23 N over 15 000 ticks).
    assert second_difference(log["force"]).max() < LAB_SMOOTHNESS_N  # [N]
    assert second_difference(log["torque"]).max() < 0.02  # [N m]


def test_example_forces_stay_in_the_calibrated_range(example_run: ExecutionResult) -> None:
    # DESIGN: a sharp No. 10 blade ~3 mm deep at 5-20 mm/s: mean cutting force of a few
    # newtons, peaks under ~10 N, on the mean sheet. The lab phantom's sheet of this run
    # (seed 0) is b times as tough as the mean sheet (lognormal sheet-and-blade factor,
    # issue 20: seed 0 is the median sheet, b = 0.93), so its forces are compared after
    # dividing by b.
    from cutctl.sim.tissue.config import load_tissue_config
    from cutctl.sim.tissue.heterogeneity import trial_factor

    sheet = trial_factor(load_tissue_config().heterogeneity.between_trial_cv, 0)
    result = example_run
    assert result.ok, result.report["error"]
    force = result.report["force"]
    assert 1.0 < force["cutting_direction"]["mean_N"] / sheet < 5.0
    assert force["cutting_direction"]["peak_N"] / sheet < 10.0
    assert force["peak_N"] / sheet < 10.0
    log = result.log
    cutting = log["in_tissue"] & (log["phase"] == 3)
    assert 1.0 < float(np.mean(-log["force"][cutting, 0])) / sheet < 5.0  # [N] along blade x
    assert second_difference(log["force"]).max() < LAB_SMOOTHNESS_N  # [N]
    assert result.report["limits"]["max_ratio"]["torque_rate"] < 1.0

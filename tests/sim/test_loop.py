"""The 1 kHz loop: free-space tracking, the F/T sensor sees exactly the tissue wrench."""

from __future__ import annotations

import numpy as np
import pytest

from cutctl.robot.execution import JointReference
from cutctl.robot.panda import load_panda_model
from cutctl.robot.scene import build_scene
from cutctl.sim.controller import ImpedanceGains
from cutctl.sim.loop import simulate
from cutctl.sim.tissue.base import BladeState, TissueWrench
from cutctl.spatial import quaternion_to_matrix

DT = 1e-3


class ConstantLoad:
    """A known wrench at the blade tip after ``onset`` [s] (phantom frame)."""

    def __init__(self, force: np.ndarray, torque: np.ndarray, onset: float) -> None:
        self.force, self.torque, self.onset = force, torque, onset
        self.calls = 0

    def reset(self) -> None:
        self.calls = 0

    def wrench(self, blade: BladeState, dt: float) -> TissueWrench:
        self.calls += 1
        if blade.time < self.onset:
            return TissueWrench.zero()
        return TissueWrench(self.force.copy(), self.torque.copy(), True)


@pytest.fixture(scope="module")
def scene():  # type: ignore[no-untyped-def]
    return build_scene()


def _smooth_joint_reference(duration: float = 2.0) -> JointReference:
    q_home = load_panda_model().q_home
    t = np.arange(int(duration / DT)) * DT
    s = 0.5 * (1.0 - np.cos(np.pi * np.clip(t / (0.8 * duration), 0.0, 1.0)))
    sd = 0.5 * np.pi / (0.8 * duration) * np.sin(np.pi * np.clip(t / (0.8 * duration), 0, 1))
    sdd = 0.5 * (np.pi / (0.8 * duration)) ** 2 * np.cos(np.pi * t / (0.8 * duration))
    sdd[t > 0.8 * duration] = 0.0
    delta = np.array([0.3, -0.2, 0.2, 0.3, -0.3, 0.2, 0.4])
    return JointReference(t, q_home + s[:, None] * delta, sd[:, None] * delta,
                          sdd[:, None] * delta)


def test_free_space_tracking_is_tight(scene) -> None:  # type: ignore[no-untyped-def]
    reference = _smooth_joint_reference()
    load = ConstantLoad(np.zeros(3), np.zeros(3), onset=1e9)
    record = simulate(scene, reference, load)
    assert load.calls == len(reference.t)
    error = np.abs(record.q - reference.q).max()
    assert error < 2e-5  # [rad]
    assert not record.torque_saturated
    assert not record.in_tissue.any()
    # Free space: the compensated sensor reads (almost) nothing — only the
    # scalpel's inertial load (41 g at < 2 m/s^2).
    assert np.abs(record.force).max() < 0.15


def test_sensor_reads_the_applied_wrench_in_blade_frame(scene) -> None:  # type: ignore[no-untyped-def]
    q_home = load_panda_model().q_home
    n = 1500
    t = np.arange(n) * DT
    hold = JointReference(t, np.tile(q_home, (n, 1)), np.zeros((n, 7)), np.zeros((n, 7)))
    force = np.array([-3.0, 0.8, 1.5])  # [N] phantom (= world) axes
    torque = np.array([0.01, -0.02, 0.005])  # [N m] about the tip
    record = simulate(scene, hold, ConstantLoad(force, torque, onset=0.5), ImpedanceGains())
    k = n - 1  # settled under the load
    rotation = quaternion_to_matrix(record.pose_sim[k, 3:])
    expected_force = rotation.T @ force
    np.testing.assert_allclose(record.force[k], expected_force, atol=0.02)
    # Torque about the mount: the tip torque plus (tip - mount) x F, in blade axes.
    # The tool axis (mount -> tip) is -z of the blade frame.
    lever = np.array([0.0, 0.0, -scene.scalpel.tool_length])
    expected_torque = rotation.T @ torque + np.cross(lever, expected_force)
    np.testing.assert_allclose(record.torque[k], expected_torque, atol=0.005)
    assert record.in_tissue[k] and not record.in_tissue[0]
    # Before the load the arm holds still at home.
    assert np.abs(record.q[:500] - q_home).max() < 1e-6

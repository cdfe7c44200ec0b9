"""Tracking the excision-like arc on the phantom: accuracy of both backends, their
agreement, OSQP = daqp, and the physical consistency of q_ref, qd_ref, qdd_ref."""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from cutctl.ik.synthetic import PoseSamples
from cutctl.ik.track import IKTrackingResult
from cutctl.robot.panda import PandaModel
from cutctl.robot.scene import Scene, blade_pose_world
from cutctl.spatial import quaternion_to_matrix, rotation_angle_between

TrackArc = Callable[..., IKTrackingResult]
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
SETTLE = 5  # ticks ignored at the start


@pytest.mark.parametrize("variant", ["pinocchio-daqp", "pinocchio-osqp", "mink"])
def test_tracking_accuracy_on_the_arc(track_arc: TrackArc, arc: PoseSamples,
                                      panda: PandaModel, variant: str) -> None:
    result = track_arc(variant)
    assert result.q_ref.shape == (len(arc.t), 7) and result.solve_us.shape == (len(arc.t) - 1,)
    # The brief's requirement: 0.05 mm and 0.05 deg ...
    assert result.position_error[SETTLE:].max() <= 0.05e-3
    assert result.orientation_error[SETTLE:].max() <= np.radians(0.05)
    # ... and what the dead-beat law achieves here (no limit active): < 1 µm, < 1e-5 rad.
    assert result.position_error.max() < 1e-6
    assert result.orientation_error.max() < 1e-5
    # The arc is comfortably inside the limits and never needs the velocity box.
    assert np.all(np.abs(result.qd_ref) < 0.8 * panda.limits.qd_max)
    assert np.all(result.q_ref >= panda.limits.q_min + 0.05)
    assert np.all(result.q_ref <= panda.limits.q_max - 0.05)


def test_pose_ik_is_the_kinematics_of_q_ref(track_arc: TrackArc, scene: Scene) -> None:
    """pose_ik (Pinocchio FK) equals MuJoCo's blade site pose at q_ref."""
    result = track_arc("pinocchio-daqp")
    data = mujoco.MjData(scene.model)
    for k in range(0, len(result.q_ref), 97):
        data.qpos[scene.qpos_adr] = result.q_ref[k]
        mujoco.mj_kinematics(scene.model, data)
        position, rotation = blade_pose_world(scene, data)
        np.testing.assert_allclose(result.pose_ik[k, :3], position, atol=1e-12)
        assert rotation_angle_between(quaternion_to_matrix(result.pose_ik[k, 3:]),
                                      rotation) < 1e-9


def test_backends_agree(track_arc: TrackArc) -> None:
    pinocchio_run, mink_run = track_arc("pinocchio-daqp"), track_arc("mink")
    assert np.abs(pinocchio_run.pose_ik[:, :3] - mink_run.pose_ik[:, :3]).max() < 1e-6  # [m]
    # Same QP, same posture in the null space: the joint paths coincide too.
    assert np.abs(pinocchio_run.q_ref - mink_run.q_ref).max() < 1e-4  # [rad]
    assert np.abs(pinocchio_run.qd_ref - mink_run.qd_ref).max() < 1e-2  # [rad/s]


def test_osqp_gives_the_daqp_solution(track_arc: TrackArc) -> None:
    daqp_run, osqp_run = track_arc("pinocchio-daqp"), track_arc("pinocchio-osqp")
    assert osqp_run.solver == "osqp" and daqp_run.solver == "daqp"
    assert np.abs(daqp_run.q_ref - osqp_run.q_ref).max() < 1e-7  # [rad]
    assert np.abs(daqp_run.qd_ref - osqp_run.qd_ref).max() < 1e-3  # [rad/s]


def test_qd_ref_moves_the_blade_with_the_target_twist(track_arc: TrackArc, arc: PoseSamples,
                                                      panda: PandaModel) -> None:
    """J(q_ref) qd_ref reproduces the commanded blade twist (an independent check that
    qd_ref is the velocity of q_ref at the same instant)."""
    result = track_arc("pinocchio-daqp")
    data = panda.model.createData()
    worst_linear = worst_angular = 0.0
    for k in range(SETTLE, len(arc.t) - SETTLE, 7):
        jac = pin.computeFrameJacobian(panda.model, data, result.q_ref[k],
                                       panda.blade_frame_id, LWA)
        twist = jac @ result.qd_ref[k]
        worst_linear = max(worst_linear,
                           float(np.abs(twist[:3] - arc.linear_velocities[k]).max()))
        worst_angular = max(worst_angular,
                            float(np.abs(twist[3:] - arc.angular_velocities[k]).max()))
    # Peak target speeds: 38 mm/s, 0.83 rad/s; central differences are O(dt²).
    assert worst_linear < 2e-5  # [m/s]
    assert worst_angular < 1e-4  # [rad/s]


def test_qdd_ref_gives_the_blade_acceleration(track_arc: TrackArc, arc: PoseSamples,
                                              panda: PandaModel) -> None:
    """(q_ref, qd_ref, qdd_ref) give the target's linear acceleration at the blade tip."""
    result = track_arc("pinocchio-daqp")
    data = panda.model.createData()
    target_acceleration = np.gradient(arc.linear_velocities, arc.dt, axis=0)
    worst = 0.0
    peak = float(np.abs(target_acceleration).max())
    for k in range(SETTLE, len(arc.t) - SETTLE, 7):
        pin.forwardKinematics(panda.model, data, result.q_ref[k], result.qd_ref[k],
                              result.qdd_ref[k])
        acceleration = pin.getFrameClassicalAcceleration(panda.model, data,
                                                         panda.blade_frame_id, LWA).linear
        worst = max(worst, float(np.abs(acceleration - target_acceleration[k]).max()))
    assert peak > 0.5  # [m/s²]: the 3 Hz, 2 mm depth oscillation
    assert worst < 1e-3 * peak


def test_feedforward_carries_the_tracking_at_low_feedback_gain(track_arc: TrackArc) -> None:
    """With K = 0.2 the Pinocchio backend still tracks to a few µm thanks to its
    feedforward twist (the per-tick residual of the dead-beat run, divided by K);
    mink (feedback only, same gain) lags by tens of µm (v dt (1 − K) / K)."""
    dead_beat = track_arc("pinocchio-daqp").position_error.max()
    with_feedforward = track_arc("pinocchio-daqp", feedback_gain=0.2).position_error.max()
    feedback_only = track_arc("mink", feedback_gain=0.2).position_error.max()
    assert with_feedforward < 2e-6  # [m]
    assert with_feedforward < 10 * dead_beat
    assert feedback_only > 20 * with_feedforward

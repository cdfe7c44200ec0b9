"""Limit checks find the right joint, time and signal, and nothing on a safe motion."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from cutctl.robot.checks import check_joint_motion, check_torques
from cutctl.robot.limits import PANDA_JOINT_LIMITS as LIM

DT = 1e-3


def _smooth_motion(amplitude: np.ndarray, freq_hz: float, n: int = 3000) -> tuple:
    t = np.arange(n) * DT
    q = LIM.q_center + amplitude * np.sin(2 * np.pi * freq_hz * t)[:, None]
    return t, q


def test_safe_motion_has_no_violation_and_exact_ratios() -> None:
    amplitude = 0.5 * LIM.q_half_range
    t, q = _smooth_motion(amplitude, 0.2)
    check = check_joint_motion(t, q)
    assert check.ok
    assert abs(check.max_ratio["position"] - 0.5) < 1e-6
    omega = 2 * np.pi * 0.2
    expected_velocity = np.max(amplitude * omega / LIM.qd_max)
    assert abs(check.max_ratio["velocity"] - expected_velocity) < 2e-3 * expected_velocity


def test_position_violation_names_joint_and_time() -> None:
    t, q = _smooth_motion(np.zeros(7), 0.1)
    q[1500:, 3] = LIM.q_max[3] + 0.01  # joint 4 beyond its upper limit at t = 1.5 s
    check = check_joint_motion(t, q, derivatives=())
    assert not check.ok
    (violation,) = check.violations
    assert violation.signal == "position" and violation.joint == 4
    assert abs(violation.time_s - 1.5) < 1e-9
    assert violation.limit == LIM.q_max[3]


@settings(max_examples=40, deadline=None)
@given(joint=st.integers(0, 6), factor=st.floats(1.05, 3.0))
def test_velocity_violation_detected(joint: int, factor: float) -> None:
    n = 300
    t = np.arange(n) * DT
    qd = np.zeros((n, 7))
    qd[200:, joint] = factor * LIM.qd_max[joint]  # 0.1 s: stays inside the position range
    q = LIM.q_center + np.cumsum(qd, axis=0) * DT
    check = check_joint_motion(t, q, qd, derivatives=("velocity",))
    assert [(v.signal, v.joint) for v in check.violations] == [("velocity", joint + 1)]
    assert abs(check.max_ratio["velocity"] - factor) < 1e-9


def test_jerk_from_finite_differences() -> None:
    n = 400
    t = np.arange(n) * DT
    # Bang-bang jerk at half the limit, switching every 2 ms; integrate it exactly as the
    # backward differences do, so the check must recover it.
    sign = np.where((np.arange(n) // 2) % 2 == 0, 1.0, -1.0)
    jerk = 0.5 * LIM.qddd_max * sign[:, None]
    acceleration = np.cumsum(jerk, axis=0) * DT
    velocity = np.cumsum(acceleration, axis=0) * DT
    q = LIM.q_center + np.cumsum(velocity, axis=0) * DT
    check = check_joint_motion(t, q)
    assert check.ok
    assert abs(check.max_ratio["jerk"] - 0.5) < 1e-6


def test_torque_rate_uses_initial_torque() -> None:
    t = np.arange(10) * DT
    tau = np.zeros((10, 7))
    check = check_torques(t, tau, tau_initial=np.full(7, 2.0))  # 2 N m drop in 1 ms
    assert {v.signal for v in check.violations} == {"torque_rate"}
    assert abs(check.max_ratio["torque_rate"] - 2.0) < 1e-9
    assert check_torques(t, tau, tau_initial=np.zeros(7)).ok


def test_torque_rate_is_per_robot_period_where_one_is_given() -> None:
    # A Franka that lost a control cycle applies two command steps in 2 ms of its own
    # time: 1.8 N m in 2 ms is 900 N m/s (within the limit), not 1800 N m/s.
    t = np.arange(6) * DT
    tau = np.zeros((6, 7))
    tau[3:, 1] = 1.8
    assert not check_torques(t, tau, tau_initial=np.zeros(7)).ok
    robot_dt = np.full(6, DT)
    robot_dt[3] = 2 * DT
    check = check_torques(t, tau, tau_initial=np.zeros(7), rate_dt=robot_dt)
    assert check.ok
    assert abs(check.max_ratio["torque_rate"] - 0.9) < 1e-9
    robot_dt[3] = 0.0  # no period reported (the session's first read): the nominal period
    assert not check_torques(t, tau, tau_initial=np.zeros(7), rate_dt=robot_dt).ok

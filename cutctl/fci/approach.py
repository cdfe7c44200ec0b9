"""The slow move from wherever the robot stands to the reference's start configuration.

A time-synchronised, jerk-limited joint motion (ruckig, 7 DOF, rest to rest, a whole
number of control periods) with limits that are a small fraction of the robot
model's: by default 10 % of the velocity limit (the FR3's constant part), 10 % of the
acceleration limit and 1 % of the jerk limit. It is sampled at the control rate and
checked against the full limits (including the FR3's position-dependent velocity
limits) like any plan, before anything moves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ruckig import DurationDiscretization, InputParameter, Result, Ruckig, Trajectory

from cutctl.errors import LimitViolation, SolverError
from cutctl.robot.checks import check_joint_motion
from cutctl.robot.execution import JointReference
from cutctl.robot.limits import CONTROL_PERIOD_S, JointLimits
from cutctl.spatial import FloatArray

AT_START_RAD = 1e-4  # [rad] closer than this on every joint: no approach needed


@dataclass(frozen=True)
class ApproachSettings:
    """Fractions of the robot model's limits the approach may use."""

    velocity_fraction: float = 0.10  # [-] of qd_max
    acceleration_fraction: float = 0.10  # [-] of qdd_max
    jerk_fraction: float = 0.01  # [-] of qddd_max


def plan_approach(q_from: FloatArray, q_to: FloatArray, limits: JointLimits,
                  settings: ApproachSettings | None = None,
                  dt: float = CONTROL_PERIOD_S) -> JointReference:
    """Jerk-limited rest-to-rest joint motion from ``q_from`` to ``q_to``, sampled at ``dt``.

    Returns:
        The approach reference; sample 0 is ``q_from`` and the last is exactly ``q_to``
        (a single sample when already there).

    Raises:
        SolverError: ruckig failed (a bug: the inputs are valid by construction).
    """
    settings = settings or ApproachSettings()
    q_from = np.asarray(q_from, dtype=np.float64)
    q_to = np.asarray(q_to, dtype=np.float64)
    if np.max(np.abs(q_to - q_from)) < AT_START_RAD:
        zeros = np.zeros((1, 7))
        return JointReference(np.zeros(1), q_to[None, :].copy(), zeros, zeros.copy())
    inp = InputParameter(7)
    inp.current_position = q_from.tolist()
    inp.current_velocity = [0.0] * 7
    inp.current_acceleration = [0.0] * 7
    inp.target_position = q_to.tolist()
    inp.target_velocity = [0.0] * 7
    inp.target_acceleration = [0.0] * 7
    inp.max_velocity = (settings.velocity_fraction * np.asarray(limits.qd_max)).tolist()
    inp.max_acceleration = (settings.acceleration_fraction * np.asarray(limits.qdd_max)).tolist()
    inp.max_jerk = (settings.jerk_fraction * np.asarray(limits.qddd_max)).tolist()
    inp.duration_discretization = DurationDiscretization.Discrete
    trajectory = Trajectory(7)
    result = Ruckig(7, dt).calculate(inp, trajectory)
    if result != Result.Working:
        raise SolverError(f"ruckig failed on the approach to the start configuration: {result}")
    n = max(1, round(trajectory.duration / dt))
    q = np.empty((n + 1, 7))
    qd = np.empty((n + 1, 7))
    qdd = np.empty((n + 1, 7))
    for k in range(n + 1):
        position, velocity, acceleration = trajectory.at_time(k * dt)
        q[k], qd[k], qdd[k] = position, velocity, acceleration
    q[0], q[-1] = q_from, q_to
    qd[0] = qd[-1] = qdd[0] = qdd[-1] = 0.0
    return JointReference(np.arange(n + 1) * dt, q, qd, qdd)


def check_approach(approach: JointReference, limits: JointLimits) -> None:
    """Refuse an approach (or a robot standing) outside the limits.

    Raises:
        LimitViolation: naming the joint, the limit and the time into the approach.
    """
    check = check_joint_motion(approach.t, approach.q, source="approach", limits=limits)
    if not check.ok:
        first = min(check.violations, key=lambda v: v.time_s)
        raise LimitViolation(
            f"the approach to the start configuration would break a Franka "
            f"{limits.robot_model} limit: {first.describe()}; nothing moved",
            {"stage": "approach", "violations": [v.to_json() for v in check.violations]})

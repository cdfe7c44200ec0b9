"""Franka joint limits: the Panda (FER arm) and the FR3 (Franka Research 3), DESIGN.md tables.

The Panda's limits are constant. The FR3's joint velocity limit depends on the joint
position as well: near a position limit the joint may only move as fast as it can
still brake before it (Franka, "Limits for Franka Research 3",
https://frankarobotics.github.io/docs/control_parameters.html#limits-for-franka-research-3,
as implemented by libfranka's ``include/franka/rate_limiting.h``,
``computeUpperLimitsJointVelocity`` / ``computeLowerLimitsJointVelocity``)::

    qd_upper_i(q_i) = min(qd_max_i, max(0, -c_i + sqrt(max(0, k_i (a_upper_i - q_i)))))
    qd_lower_i(q_i) = max(-qd_max_i, min(0, c_i - sqrt(max(0, k_i (q_i - a_lower_i)))))

with qd_max the constant part [rad/s], c a velocity offset [rad/s], k = 2 x the
braking deceleration [rad/s^2] and a_upper/a_lower [rad] just outside the position
range, so that the allowed velocity towards a limit reaches zero at that limit
(e.g. joint 1: -0.30 + sqrt(12.0 (2.7501 - 2.7437)) < 0 at q_max = 2.7437 rad).
The FR3's joint acceleration (10 rad/s^2) and jerk (5000 rad/s^3) limits come from the
same header (``kMaxJointAcceleration``, ``kMaxJointJerk``; libfranka subtracts a 1e-3
numerical margin from each, not applied here); torque and torque-rate limits equal
the Panda's.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cutctl.errors import InputError
from cutctl.spatial import FloatArray


def _arr(*values: float) -> FloatArray:
    a = np.array(values, dtype=np.float64)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class VelocityEnvelope:
    """Position-dependent joint velocity limits (the FR3 law in the module docstring).

    Attributes:
        offset: (7,) c [rad/s].
        gain: (7,) k = 2 x braking deceleration [rad/s^2].
        upper_position: (7,) a_upper [rad], where the positive velocity limit vanishes
            (less c^2 / k).
        lower_position: (7,) a_lower [rad], the same for the negative velocity limit.
    """

    offset: FloatArray  # [rad/s]
    gain: FloatArray  # [rad/s^2]
    upper_position: FloatArray  # [rad]
    lower_position: FloatArray  # [rad]

    def bounds(self, q: FloatArray, qd_max: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Lower (<= 0) and upper (>= 0) velocity limits [rad/s] at positions ``q`` (..., 7)."""
        q = np.asarray(q, dtype=np.float64)
        upper = -self.offset + np.sqrt(np.maximum(0.0, self.gain * (self.upper_position - q)))
        lower = self.offset - np.sqrt(np.maximum(0.0, self.gain * (q - self.lower_position)))
        return (np.maximum(-qd_max, np.minimum(0.0, lower)),
                np.minimum(qd_max, np.maximum(0.0, upper)))


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits of the 7 arm joints (SI units).

    ``velocity_envelope`` (None: constant limits, the Panda) makes the velocity limit
    depend on the position (the FR3); :meth:`velocity_bounds` gives it either way.
    """

    q_min: FloatArray = field(default_factory=lambda: _arr(
        -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973))  # [rad]
    q_max: FloatArray = field(default_factory=lambda: _arr(
        2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973))  # [rad]
    qd_max: FloatArray = field(default_factory=lambda: _arr(
        2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61))  # [rad/s]
    qdd_max: FloatArray = field(default_factory=lambda: _arr(
        15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0))  # [rad/s^2]
    qddd_max: FloatArray = field(default_factory=lambda: _arr(
        7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0))  # [rad/s^3]
    tau_max: FloatArray = field(default_factory=lambda: _arr(
        87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0))  # [N m]
    tau_rate_max: FloatArray = field(default_factory=lambda: _arr(
        1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0))  # [N m / s]
    velocity_envelope: VelocityEnvelope | None = None
    robot_model: str = "panda"  # "panda" | "fr3"

    def velocity_bounds(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Lower and upper joint velocity limits [rad/s] at positions ``q`` (..., 7)."""
        q = np.asarray(q, dtype=np.float64)
        if self.velocity_envelope is None:
            upper = np.broadcast_to(self.qd_max, q.shape)
            return -upper, upper
        return self.velocity_envelope.bounds(q, self.qd_max)

    @property
    def q_center(self) -> FloatArray:
        """Middle of each joint's range [rad]."""
        return 0.5 * (self.q_min + self.q_max)

    @property
    def q_half_range(self) -> FloatArray:
        """Half of each joint's range [rad]."""
        return 0.5 * (self.q_max - self.q_min)


@dataclass(frozen=True)
class CartesianLimits:
    """Franka Cartesian limits of the end effector (DESIGN.md)."""

    translation_velocity: float = 1.7  # [m/s]
    translation_acceleration: float = 13.0  # [m/s^2]
    translation_jerk: float = 6500.0  # [m/s^3]
    rotation_velocity: float = 2.5  # [rad/s]
    rotation_acceleration: float = 25.0  # [rad/s^2]
    rotation_jerk: float = 12500.0  # [rad/s^3]


PANDA_JOINT_LIMITS = JointLimits()
# FR3: positions and constant velocity parts from DESIGN.md (Franka's FR3 table); the
# envelope, acceleration and jerk from libfranka's rate_limiting.h (module docstring).
FR3_JOINT_LIMITS = JointLimits(
    q_min=_arr(-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159),  # [rad]
    q_max=_arr(2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159),  # [rad]
    qd_max=_arr(2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26),  # [rad/s]
    qdd_max=_arr(10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0),  # [rad/s^2]
    qddd_max=_arr(5000.0, 5000.0, 5000.0, 5000.0, 5000.0, 5000.0, 5000.0),  # [rad/s^3]
    velocity_envelope=VelocityEnvelope(
        offset=_arr(0.30, 0.20, 0.20, 0.30, 0.35, 0.35, 0.35),  # [rad/s]
        gain=_arr(12.0, 5.17, 7.00, 8.00, 34.0, 11.0, 34.0),  # [rad/s^2]
        upper_position=_arr(2.75010, 1.79180, 2.90650, -0.1458, 2.81010, 4.52050,
                            3.01960),  # [rad]
        lower_position=_arr(-2.75010, -1.79180, -2.90650, -3.0481, -2.81010, 0.54092,
                            -3.01960)),  # [rad]
    robot_model="fr3")
ROBOT_MODELS = ("panda", "fr3")


def joint_limits_for(robot_model: str) -> JointLimits:
    """The joint limits of ``robot_model`` ("panda" or "fr3")."""
    try:
        return {"panda": PANDA_JOINT_LIMITS, "fr3": FR3_JOINT_LIMITS}[robot_model]
    except KeyError:
        raise InputError(f"unknown robot model {robot_model!r} (choose from "
                         f"{', '.join(ROBOT_MODELS)})") from None

PANDA_CARTESIAN_LIMITS = CartesianLimits()
CONTROL_RATE_HZ = 1000.0  # [Hz]
CONTROL_PERIOD_S = 1.0 / CONTROL_RATE_HZ  # [s]
ARM_JOINT_NAMES = tuple(f"panda_joint{i}" for i in range(1, 8))

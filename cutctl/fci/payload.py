"""What the robot is told before it moves: the scalpel payload and collision thresholds,
and how its external wrench estimate becomes the log's force/torque.

Payload. libfranka's ``set_load(m, F_x_Cload, I_load)`` takes the load's mass [kg], its
centre of mass in the flange frame F [m] and its inertia about that centre, in F's
axes, column-major [kg m^2]. The scalpel of ``robots/scalpel.toml`` is held in the
hand; its centre of mass and inertia are given in the ``panda_hand`` frame H, fixed to
the flange (``panda_link8``) by T_FH (a rotation about the flange axis), so

    F_x_Cload = T_FH . c_H,        I_F = R_FH I_H R_FH^T.

(The Franka Hand itself is the end effector configured in Desk, not part of the load.)

External wrench. ``O_F_ext_hat_K`` is the estimated external wrench (f, m) acting on
the stiffness frame K, expressed in the base frame O. The log, like the simulation's
mount F/T sensor, holds it at the scalpel mount M in the blade axes B:

    f_B = R_OB^T f,    m_B = R_OB^T (m + (p_K - p_M) x f),

with p_K the origin of K = F . F_T_EE . EE_T_K (both read from the robot) and R_OB,
p_M from the same Pinocchio model as the blade pose, at the measured q.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from cutctl.robot.panda import HAND_FRAME, PandaModel
from cutctl.spatial import FloatArray

FLANGE_FRAME = "panda_link8"


@dataclass(frozen=True)
class Payload:
    """A load on the flange, as libfranka's ``set_load`` takes it.

    Attributes:
        mass: [kg].
        com_flange: (3,) centre of mass in the flange frame [m].
        inertia_flange: (3, 3) inertia about the centre of mass, flange axes [kg m^2].
    """

    mass: float  # [kg]
    com_flange: FloatArray  # (3,) [m]
    inertia_flange: FloatArray  # (3, 3) [kg m^2]

    def set_load_arguments(self) -> tuple[float, list[float], list[float]]:
        """(mass, F_x_Cload, I_load column-major) for ``Robot.set_load``."""
        return (float(self.mass), self.com_flange.tolist(),
                self.inertia_flange.flatten(order="F").tolist())


@dataclass(frozen=True)
class CollisionThresholds:
    """``set_collision_behavior`` thresholds: contact (lower) and collision (upper).

    Above an upper threshold the robot stops in a reflex. The defaults are
    libfranka's example defaults (``examples_common.cpp``, ``setDefaultBehavior``:
    10/20 N m per joint, 10/20 N and N m Cartesian); an excision needs a few newtons
    (peaks under ~10 N, DESIGN.md), so a collision is well above it.
    """

    lower_torque: tuple[float, ...] = (10.0,) * 7  # [N m]
    upper_torque: tuple[float, ...] = (20.0,) * 7  # [N m]
    lower_force: tuple[float, ...] = (10.0,) * 6  # [N, N m]
    upper_force: tuple[float, ...] = (20.0,) * 6  # [N, N m]

    def to_json(self) -> dict[str, list[float]]:
        """For the report."""
        return {"lower_torque_Nm": list(self.lower_torque),
                "upper_torque_Nm": list(self.upper_torque),
                "lower_force_N_Nm": list(self.lower_force),
                "upper_force_N_Nm": list(self.upper_force)}


def flange_to_hand(panda: PandaModel) -> pin.SE3:
    """T_FH: the hand frame in the flange frame (constant)."""
    data = panda.model.createData()
    pin.framesForwardKinematics(panda.model, data, panda.q_home)
    flange = data.oMf[panda.model.getFrameId(FLANGE_FRAME)]
    hand = data.oMf[panda.model.getFrameId(HAND_FRAME)]
    return flange.actInv(hand)


def scalpel_payload(panda: PandaModel) -> Payload:
    """The scalpel of ``robots/scalpel.toml`` as a flange load."""
    transform = flange_to_hand(panda)
    rotation = transform.rotation
    scalpel = panda.scalpel
    return Payload(mass=scalpel.mass,
                   com_flange=np.asarray(transform.act(scalpel.com_position)),
                   inertia_flange=np.asarray(rotation @ scalpel.inertia_in_hand @ rotation.T))


def column_major_transform(values: list[float] | tuple[float, ...]) -> FloatArray:
    """A libfranka 4x4 homogeneous transform (16 values, column-major) as an array."""
    return np.asarray(values, dtype=np.float64).reshape(4, 4, order="F")


def flange_to_stiffness(f_t_ee: list[float], ee_t_k: list[float]) -> FloatArray:
    """(4, 4) T_FK = F_T_EE . EE_T_K from the robot state's column-major transforms."""
    return column_major_transform(f_t_ee) @ column_major_transform(ee_t_k)


def wrench_at_mount_in_blade(panda: PandaModel, q: FloatArray, wrench_base: FloatArray,
                             flange_stiffness: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The external wrench estimate at the mount, in blade axes, for every sample.

    Args:
        panda: The Pinocchio model (blade and mount frames).
        q: (M, 7) measured joint positions [rad].
        wrench_base: (M, 6) ``O_F_ext_hat_K``: force [N] then torque [N m] about K's
            origin, base axes.
        flange_stiffness: (4, 4) T_FK.

    Returns:
        force (M, 3) [N] and torque (M, 3) [N m] at the mount, blade axes.
    """
    model = panda.model
    data = model.createData()
    flange_id = model.getFrameId(FLANGE_FRAME)
    stiffness = pin.SE3(flange_stiffness[:3, :3], flange_stiffness[:3, 3])
    force = np.empty((len(q), 3))
    torque = np.empty((len(q), 3))
    for k in range(len(q)):
        pin.framesForwardKinematics(model, data, q[k])
        blade = data.oMf[panda.blade_frame_id]
        p_mount = data.oMf[panda.mount_frame_id].translation
        p_k = (data.oMf[flange_id] * stiffness).translation
        f, m = wrench_base[k, :3], wrench_base[k, 3:]
        rotation_t = blade.rotation.T
        force[k] = rotation_t @ f
        torque[k] = rotation_t @ (m + np.cross(p_k - p_mount, f))
    return force, torque

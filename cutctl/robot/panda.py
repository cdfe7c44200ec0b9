"""Pinocchio model of the Panda with the scalpel, from example-robot-data's URDF.

The same URDF is compiled by MuJoCo in :mod:`cutctl.robot.scene`, so both see the
same kinematics. The fingers are locked (removed) and the scalpel is appended
to joint 7: its inertia, and a ``blade`` operational frame at the blade tip.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache

import pinocchio as pin

from cutctl.paths import panda_urdf_path
from cutctl.robot.config import (
    ScalpelConfig,
    SceneConfig,
    load_scalpel_config,
    load_scene_config,
)
from cutctl.robot.limits import ARM_JOINT_NAMES, PANDA_JOINT_LIMITS, JointLimits
from cutctl.spatial import FloatArray

BLADE_FRAME = "blade"
MOUNT_FRAME = "scalpel_mount"
HAND_FRAME = "panda_hand"
FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")


@dataclass(frozen=True)
class PandaModel:
    """The Panda + scalpel in Pinocchio.

    Attributes:
        model: 7-DOF Pinocchio model (fingers locked).
        blade_frame_id: Frame id of the blade tip frame.
        mount_frame_id: Frame id of the force/torque sensor mount.
        scalpel: Scalpel geometry.
        scene: Scene placement (phantom, home).
        limits: Franka joint limits (DESIGN.md).
    """

    model: pin.Model
    blade_frame_id: int
    mount_frame_id: int
    scalpel: ScalpelConfig
    scene: SceneConfig
    limits: JointLimits

    @property
    def q_home(self) -> FloatArray:
        """Home configuration [rad]."""
        return self.scene.q_home.copy()

    def with_scene(self, scene: SceneConfig) -> PandaModel:
        """The same model (shared, read-only) placed in another scene (phantom, home)."""
        return replace(self, scene=scene)

    def blade_pose_world(self, q: FloatArray, data: pin.Data | None = None) -> pin.SE3:
        """Blade frame in the world (robot base) frame at configuration ``q``."""
        data = data or self.model.createData()
        pin.framesForwardKinematics(self.model, data, q)
        return data.oMf[self.blade_frame_id].copy()

    def blade_pose_phantom(self, q: FloatArray,
                           data: pin.Data | None = None) -> tuple[FloatArray, FloatArray]:
        """Blade tip position [m] and rotation in the phantom frame at ``q``."""
        pose = self.blade_pose_world(q, data)
        return (self.scene.transform_world_to_phantom(pose.translation),
                self.scene.rotate_world_to_phantom(pose.rotation.copy()))


def _hand_to_joint7(model: pin.Model) -> tuple[int, pin.SE3, int]:
    hand_id = model.getFrameId(HAND_FRAME)
    hand = model.frames[hand_id]
    return hand.parentJoint, hand.placement, hand_id


def load_panda_model() -> PandaModel:
    """The Pinocchio model placed by ``robots/scene.toml`` (shared and cached: read-only).

    Another placement: :func:`cutctl.robot.reach.load_panda_in_scene` (it checks the
    placement and solves a home), or :meth:`PandaModel.with_scene`.
    """
    return _default_panda_model()


@lru_cache(maxsize=1)
def _default_panda_model() -> PandaModel:
    """Build the model in the ``robots/scene.toml`` scene (once per process)."""
    full = pin.buildModelFromUrdf(str(panda_urdf_path()))
    lock_ids = [full.getJointId(name) for name in FINGER_JOINTS]
    model = pin.buildReducedModel(full, lock_ids, pin.neutral(full))
    names = tuple(model.names[1:])
    if names != ARM_JOINT_NAMES:
        raise RuntimeError(f"unexpected Panda joints {names}")
    scalpel = load_scalpel_config()
    scene = load_scene_config()

    joint7, joint7_hand, hand_id = _hand_to_joint7(model)
    hand_blade = pin.SE3(scalpel.rotation_hand_blade, scalpel.tip_position)
    hand_mount = pin.SE3(scalpel.rotation_hand_blade, scalpel.mount_position)
    blade_id = model.addFrame(pin.Frame(BLADE_FRAME, joint7, hand_id, joint7_hand * hand_blade,
                                        pin.FrameType.OP_FRAME))
    mount_id = model.addFrame(pin.Frame(MOUNT_FRAME, joint7, hand_id, joint7_hand * hand_mount,
                                        pin.FrameType.OP_FRAME))
    # Scalpel inertia, rigidly attached to joint 7 (as in the MuJoCo scene).
    inertia = pin.Inertia(scalpel.mass, scalpel.com_position, scalpel.inertia_in_hand)
    model.appendBodyToJoint(joint7, inertia, joint7_hand)
    return PandaModel(model=model, blade_frame_id=blade_id, mount_frame_id=mount_id,
                      scalpel=scalpel, scene=scene, limits=PANDA_JOINT_LIMITS)

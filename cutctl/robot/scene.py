"""The MuJoCo scene: Panda (same URDF as Pinocchio), scalpel, phantom, F/T sensor.

Built with ``MjSpec`` from example-robot-data's ``panda_collision.urdf``:
static bodies are not fused (``panda_hand`` is kept), the finger joints are removed
(the fingers are locked in the Pinocchio model too), seven torque motors drive the arm,
and a ``scalpel`` body is fixed to the hand with a ``blade`` site at the tip and
a ``mount`` site carrying force and torque sensors. MuJoCo cannot cut, so all
contacts are disabled: the tissue acts through ``data.xfrc_applied`` on the
scalpel body (see :mod:`cutctl.sim.tissue`). Integrator ``implicitfast``, 1 ms.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from cutctl.paths import panda_urdf_path
from cutctl.robot.config import ScalpelConfig, SceneConfig, load_scalpel_config, load_scene_config
from cutctl.robot.limits import ARM_JOINT_NAMES, CONTROL_PERIOD_S, PANDA_JOINT_LIMITS
from cutctl.robot.table import TABLE_HALF_SIZE_M, table_centre
from cutctl.spatial import FloatArray, matrix_to_quaternion

SCALPEL_BODY = "scalpel"
BLADE_SITE = "blade"
MOUNT_SITE = "mount"
PHANTOM_SITE = "phantom"
FORCE_SENSOR = "mount_force"
TORQUE_SENSOR = "mount_torque"


@dataclass(frozen=True)
class Scene:
    """Compiled MuJoCo model and the ids the execution loop needs.

    Attributes:
        model: The compiled model (timestep = control period).
        scalpel_body_id: Body the tissue wrench is applied to.
        blade_site_id: Site at the blade tip, oriented as the blade frame.
        mount_site_id: Site of the F/T sensor, oriented as the blade frame.
        force_sensor_adr: Start of the force sensor's 3 values in ``sensordata``.
        torque_sensor_adr: Start of the torque sensor's 3 values in ``sensordata``.
        qpos_adr: (7,) qpos addresses of the arm joints (joint order 1..7).
        dof_adr: (7,) dof addresses of the arm joints.
        scalpel: Scalpel geometry.
        config: Scene placement.
    """

    model: mujoco.MjModel
    scalpel_body_id: int
    blade_site_id: int
    mount_site_id: int
    force_sensor_adr: int
    torque_sensor_adr: int
    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    scalpel: ScalpelConfig
    config: SceneConfig


def _add_scalpel(spec: mujoco.MjSpec, scalpel: ScalpelConfig) -> None:
    hand = spec.body("panda_hand")
    quat_blade = matrix_to_quaternion(scalpel.rotation_hand_blade).tolist()
    quat_tool = matrix_to_quaternion(scalpel.rotation_hand_tool).tolist()
    body = hand.add_body(name=SCALPEL_BODY)
    # Inertia given explicitly (full tensor) so that it equals the one in Pinocchio.
    body.explicitinertial = True
    body.mass = scalpel.mass
    body.ipos = scalpel.com_position.tolist()
    inertia = scalpel.inertia_in_hand
    body.fullinertia = [inertia[0, 0], inertia[1, 1], inertia[2, 2],
                        inertia[0, 1], inertia[0, 2], inertia[1, 2]]
    mount = scalpel.mount_position
    axis = scalpel.tool_axis
    handle_end = mount + scalpel.handle_length * axis
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[scalpel.handle_radius, 0, 0],
                  fromto=[*mount.tolist(), *handle_end.tolist()], rgba=[0.7, 0.7, 0.75, 1],
                  mass=0, contype=0, conaffinity=0)
    blade_centre = handle_end + 0.5 * scalpel.blade_length * axis
    blade_x = scalpel.rotation_hand_blade[:, 0]
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX,
                  size=[0.5 * scalpel.blade_width, 0.5 * scalpel.blade_thickness,
                        0.5 * scalpel.blade_length],
                  pos=(blade_centre - 0.5 * scalpel.blade_width * blade_x).tolist(),
                  quat=quat_tool, rgba=[0.85, 0.85, 0.9, 1], mass=0, contype=0,
                  conaffinity=0)
    body.add_site(name=BLADE_SITE, pos=scalpel.tip_position.tolist(), quat=quat_blade,
                  size=[0.002, 0, 0])
    body.add_site(name=MOUNT_SITE, pos=mount.tolist(), quat=quat_blade, size=[0.004, 0, 0])


def _add_phantom_and_table(spec: mujoco.MjSpec, config: SceneConfig) -> None:
    world = spec.worldbody
    length, width, thickness = config.phantom_size
    top = config.phantom_position
    # The phantom frame is turned by the scene's yaw about z (R = Rz(yaw)).
    yaw_quat = matrix_to_quaternion(config.rotation).tolist()
    world.add_site(name=PHANTOM_SITE, pos=top.tolist(), quat=yaw_quat, size=[0.003, 0, 0])
    world.add_geom(name="phantom", type=mujoco.mjtGeom.mjGEOM_BOX,
                   size=[0.5 * length, 0.5 * width, 0.5 * thickness],
                   pos=[top[0], top[1], top[2] - 0.5 * thickness], quat=yaw_quat,
                   rgba=[0.95, 0.75, 0.7, 1], contype=0, conaffinity=0)
    table_top = config.table_height
    centre = config.transform_phantom_to_world(np.array([*table_centre(config), 0.0]))
    world.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX,
                   size=[*TABLE_HALF_SIZE_M, 0.01],
                   pos=[centre[0], centre[1], table_top - 0.01], quat=yaw_quat,
                   rgba=[0.4, 0.4, 0.45, 1], contype=0, conaffinity=0)


def build_scene(scalpel: ScalpelConfig | None = None, config: SceneConfig | None = None,
                *, visual: bool = False, skybox: bool = True) -> Scene:
    """Compile the scene from the Panda URDF and the ``robots/`` configuration.

    ``visual=True`` adds the render-only geometry (meshes, materials, lights, cameras:
    :mod:`cutctl.robot.scene_visual`), with the sky's texture unless ``skybox=False``
    (a view that shows no sky: its texture costs a software rasteriser ~0.13 s of
    shader compilation per render context); the physics is the same either way.
    """
    scalpel = scalpel or load_scalpel_config()
    config = config or load_scene_config()
    spec = mujoco.MjSpec.from_file(str(panda_urdf_path()))
    spec.compiler.fusestatic = False
    # Fingers closed on the scalpel: rigid, as in the Pinocchio model (joints locked at 0).
    for equality in list(spec.equalities):  # the URDF's finger mimic constraint
        spec.delete(equality)
    for finger_joint in ("panda_finger_joint1", "panda_finger_joint2"):
        spec.delete(spec.joint(finger_joint))
    spec.option.timestep = CONTROL_PERIOD_S
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # MuJoCo cannot cut and the robot must not collide with itself: no contacts at all.
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    for geom in spec.geoms:
        geom.contype = 0
        geom.conaffinity = 0
    _add_scalpel(spec, scalpel)
    _add_phantom_and_table(spec, config)
    if visual:
        from cutctl.robot.scene_visual import add_visual_geometry

        add_visual_geometry(spec, scalpel, config, skybox=skybox)
    for name, tau_max in zip(ARM_JOINT_NAMES, PANDA_JOINT_LIMITS.tau_max, strict=True):
        act = spec.add_actuator(name=f"motor_{name}", target=name,
                                trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_motor()
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [-tau_max, tau_max]
    spec.add_sensor(name=FORCE_SENSOR, type=mujoco.mjtSensor.mjSENS_FORCE,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname=MOUNT_SITE)
    spec.add_sensor(name=TORQUE_SENSOR, type=mujoco.mjtSensor.mjSENS_TORQUE,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname=MOUNT_SITE)
    model = spec.compile()
    qpos_adr = np.array([model.jnt_qposadr[model.joint(n).id] for n in ARM_JOINT_NAMES])
    dof_adr = np.array([model.jnt_dofadr[model.joint(n).id] for n in ARM_JOINT_NAMES])
    if model.nq != 7 or not np.array_equal(qpos_adr, np.arange(7)):
        raise RuntimeError(f"unexpected MuJoCo Panda joints (nq = {model.nq})")
    return Scene(
        model=model,
        scalpel_body_id=model.body(SCALPEL_BODY).id,
        blade_site_id=model.site(BLADE_SITE).id,
        mount_site_id=model.site(MOUNT_SITE).id,
        force_sensor_adr=int(model.sensor_adr[model.sensor(FORCE_SENSOR).id]),
        torque_sensor_adr=int(model.sensor_adr[model.sensor(TORQUE_SENSOR).id]),
        qpos_adr=qpos_adr,
        dof_adr=dof_adr,
        scalpel=scalpel,
        config=config,
    )


def blade_pose_world(scene: Scene, data: mujoco.MjData) -> tuple[FloatArray, FloatArray]:
    """Blade tip position [m] and rotation (3, 3) in the world after kinematics."""
    return (data.site_xpos[scene.blade_site_id].copy(),
            data.site_xmat[scene.blade_site_id].reshape(3, 3).copy())

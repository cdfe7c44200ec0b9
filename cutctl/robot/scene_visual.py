"""Visual-only geometry for the MuJoCo scene: Panda meshes, scalpel, phantom skin, lights.

:func:`add_visual_geometry` dresses the spec that :func:`cutctl.robot.scene.build_scene`
has built (``build_scene(visual=True)``), just before it is compiled; the 1 kHz physics
model (``visual=False``, the default) is left exactly as it is. Why a separate model
rather than always carrying the meshes: the URDF import sets
``compiler.discardvisual``, which drops every geom that cannot collide, so the physics
model has no geoms at all (``model.ngeom == 0``) and its step does no geom kinematics;
the render model keeps them (``discardvisual = False``). Everything added here is inert:

- every geom has ``contype = conaffinity = 0`` (and contacts are disabled anyway);
- every geom has ``mass = 0`` and every body of the Panda and the scalpel has an
  explicit inertial (URDF ``<inertial>``, the scalpel's ``fullinertia``), so geoms add
  nothing to the mass matrix; no body, joint, actuator or sensor is added.

The physics of the two models is therefore the same; ``tests/render`` checks that a
simulated run's log is bit-identical with and without these geoms.

The Panda's meshes are example-robot-data's STL collision meshes
(``panda_description/meshes/collision/*.stl``, in each link's frame, as in
``panda.urdf``): MuJoCo cannot read the DAE visual meshes. The URDF's primitive
collision shapes (spheres and cylinders of ``panda_collision.urdf``) are replaced by
them. The scalpel keeps the scene's handle capsule; its stand-in box blade is replaced
by a No. 10 blade profile (straight back, curved belly, point at the blade tip)
extruded to the blade's thickness. Cameras (world-fixed, placed from the phantom's pose
and yaw): ``overview`` (robot and phantom), ``blade`` (close-up of the phantom's top
face, where the blade works) and ``top`` (straight down on the phantom, its x to the
right).
"""

from __future__ import annotations

import mujoco
import numpy as np

from cutctl.paths import panda_urdf_path
from cutctl.robot.config import ScalpelConfig, SceneConfig
from cutctl.spatial import FloatArray, euler_to_quaternion, matrix_to_quaternion

CAMERA_NAMES = ("overview", "blade", "top")
SKIN_MATERIAL = "skin"
# The render model's default offscreen framebuffer [px] (cutctl.render.renderer makes
# each context the size of its own frames).
OFFSCREEN_SIZE = (1920, 1080)

# Bodies of the Panda and their STL mesh (panda.urdf: no collision origin offsets).
_LINK_MESHES = {f"panda_link{i}": f"link{i}" for i in range(8)} | {"panda_hand": "hand"}
_FINGER_BODIES = {"panda_leftfinger": 0.0, "panda_rightfinger": np.pi}  # mesh yaw [rad]
_PANDA_WHITE = [0.92, 0.92, 0.93, 1.0]
_PANDA_DARK = [0.18, 0.18, 0.2, 1.0]


def _inert(geom: mujoco.MjsGeom) -> None:
    """No contacts and no mass: a purely visual geom."""
    geom.contype = 0
    geom.conaffinity = 0
    geom.mass = 0.0
    geom.group = 1


def _look_at_quaternion(position: FloatArray, target: FloatArray,
                        up: FloatArray | None = None) -> list[float]:
    """Quaternion (w, x, y, z) of a MuJoCo camera at ``position`` looking at ``target``.

    A MuJoCo camera looks along its -z axis with y up: z = (position - target)/|.|,
    x = up × z / |.|, y = z × x.
    """
    up = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, dtype=float)
    z_axis = np.asarray(position, dtype=float) - np.asarray(target, dtype=float)
    z_axis /= np.linalg.norm(z_axis)
    x_axis = np.cross(up, z_axis)
    x_axis /= np.linalg.norm(x_axis)
    y_axis = np.cross(z_axis, x_axis)
    return matrix_to_quaternion(np.column_stack([x_axis, y_axis, z_axis])).tolist()


def blade_profile(length: float, width: float, samples: int = 12) -> FloatArray:
    """Outline of a No. 10 blade in the blade frame's (x, z) plane [m], counter-clockwise.

    The tip is at the origin, the blade rises along +z to ``length`` and lies on the
    -x side of the tip: the cutting edge (belly) bulges forward of the line from the
    tip to the top of the edge by ``0.18 width`` and the back is straight from the top
    down to 40 % of the length, then curves into the point.

    Returns:
        (K, 2) points (x, z), no repeated first point.
    """
    s = np.linspace(0.0, 1.0, samples)
    belly = np.column_stack([0.18 * width * np.sin(np.pi * s) - 0.1 * width * s,
                             length * s])  # tip -> top of the edge
    top = np.array([[-width, length]])
    back_s = np.linspace(0.0, 1.0, samples)[1:-1]  # back, top -> point, curving in
    back_start = np.array([-width, 0.4 * length])
    control = np.array([-width, 0.05 * length])
    point = np.zeros(2)
    back = ((1 - back_s)[:, None] ** 2 * back_start + 2 * ((1 - back_s) * back_s)[:, None]
            * control + back_s[:, None] ** 2 * point)
    outline = np.vstack([belly, top, back_start[None, :], back])
    # Counter-clockwise seen from +y (x right, z up) means clockwise in (x, z): reverse.
    return np.asarray(outline[::-1])


def _extruded_mesh(outline_xz: FloatArray, thickness: float) -> tuple[FloatArray, np.ndarray]:
    """Vertices and faces of a planar outline (x, z) extruded along y by ±thickness/2.

    The outline is triangulated as a fan around its centroid (the No. 10 outline is
    star-shaped about it), each side gets that fan, and the rim gets two triangles
    per edge.
    """
    k = len(outline_xz)
    centre = outline_xz.mean(axis=0)
    ring = np.vstack([outline_xz, centre[None, :]])  # k outline points then the centre
    half = 0.5 * thickness
    front = np.column_stack([ring[:, 0], np.full(k + 1, -half), ring[:, 1]])
    back = np.column_stack([ring[:, 0], np.full(k + 1, half), ring[:, 1]])
    vertices = np.vstack([front, back])
    faces = []
    c_front, c_back = k, 2 * k + 1
    for i in range(k):
        j = (i + 1) % k
        faces.append([c_front, i, j])
        faces.append([c_back, k + 1 + j, k + 1 + i])
        faces.append([i, k + 1 + i, k + 1 + j])
        faces.append([i, k + 1 + j, j])
    return vertices, np.asarray(faces, dtype=np.int32)


def _add_panda_meshes(spec: mujoco.MjSpec) -> None:
    mesh_dir = panda_urdf_path().parent.parent / "meshes" / "collision"
    for body_name in (*_LINK_MESHES, *_FINGER_BODIES):
        body = spec.body(body_name)
        for geom in list(body.geoms):  # the URDF's primitive collision shapes
            spec.delete(geom)
    for body_name, mesh_name in _LINK_MESHES.items():
        spec.add_mesh(name=f"vis_{mesh_name}", file=str(mesh_dir / f"{mesh_name}.stl"))
        geom = spec.body(body_name).add_geom(type=mujoco.mjtGeom.mjGEOM_MESH,
                                             meshname=f"vis_{mesh_name}",
                                             material="panda_white")
        _inert(geom)
    spec.add_mesh(name="vis_finger", file=str(mesh_dir / "finger.stl"))
    for body_name, yaw in _FINGER_BODIES.items():
        geom = spec.body(body_name).add_geom(
            type=mujoco.mjtGeom.mjGEOM_MESH, meshname="vis_finger", material="panda_dark",
            quat=euler_to_quaternion(0.0, 0.0, yaw).tolist())
        _inert(geom)


def _add_blade(spec: mujoco.MjSpec, scalpel: ScalpelConfig) -> None:
    body = spec.body("scalpel")
    for geom in list(body.geoms):  # the stand-in box blade (the handle capsule stays)
        if geom.type == mujoco.mjtGeom.mjGEOM_BOX:
            spec.delete(geom)
    vertices, faces = _extruded_mesh(blade_profile(scalpel.blade_length, scalpel.blade_width),
                                     scalpel.blade_thickness)
    mesh = spec.add_mesh(name="vis_blade_no10")
    mesh.uservert = vertices.ravel().tolist()
    mesh.userface = faces.ravel().tolist()
    mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
    geom = body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname="vis_blade_no10",
                         material="steel", pos=scalpel.tip_position.tolist(),
                         quat=matrix_to_quaternion(scalpel.rotation_hand_blade).tolist())
    _inert(geom)
    for geom in body.geoms:
        if geom.type == mujoco.mjtGeom.mjGEOM_CAPSULE:
            geom.material = "handle_steel"


def _add_materials(spec: mujoco.MjSpec) -> None:
    # Skin: a matte pinkish beige with fine random darker speckle (pores), low specular.
    spec.add_texture(name="skin_tex", type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_FLAT, width=256, height=256,
                     rgb1=[0.93, 0.74, 0.66], rgb2=[0.93, 0.74, 0.66],
                     mark=mujoco.mjtMark.mjMARK_RANDOM, markrgb=[0.82, 0.6, 0.54],
                     random=0.04)
    skin = spec.add_material(name=SKIN_MATERIAL, specular=0.15, shininess=0.2,
                             texuniform=True, texrepeat=[40, 40])
    skin.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "skin_tex"
    # Floor: a plain matte colour; no texture (the software rasteriser's cost grows
    # with textured pixels, and the floor fills half the overview) and no reflection
    # (a second pass over the scene).
    spec.add_material(name="floor", rgba=[0.3, 0.32, 0.36, 1], specular=0.1, shininess=0.1)
    spec.add_material(name="table", rgba=[0.55, 0.57, 0.6, 1], specular=0.3, shininess=0.3)
    spec.add_material(name="panda_white", rgba=_PANDA_WHITE, specular=0.4, shininess=0.5)
    spec.add_material(name="panda_dark", rgba=_PANDA_DARK, specular=0.3, shininess=0.3)
    spec.add_material(name="steel", rgba=[0.82, 0.84, 0.88, 1], specular=0.9, shininess=0.9,
                      reflectance=0.2)
    spec.add_material(name="handle_steel", rgba=[0.6, 0.62, 0.66, 1], specular=0.6,
                      shininess=0.6)


def _add_environment(spec: mujoco.MjSpec, config: SceneConfig, skybox: bool) -> None:
    from cutctl.robot.table import TABLE_HALF_SIZE_M, table_centre

    world = spec.worldbody
    for name, material in (("phantom", SKIN_MATERIAL), ("table", "table")):
        geom = spec.geom(name)  # added by cutctl.robot.scene
        geom.material = material
        geom.rgba = [0.5, 0.5, 0.5, 1.0]  # MuJoCo's default: the material's colour rules
    table_top = config.table_height
    top = np.asarray(config.phantom_position, dtype=float)
    yaw_quat = matrix_to_quaternion(config.rotation).tolist()
    # Table legs down to the floor (z = 0) under the corners of the scene's table slab,
    # 0.03 m inside its edges.
    leg_height = max(table_top - 0.02, 0.01)
    centre = table_centre(config)
    inset = np.asarray(TABLE_HALF_SIZE_M) - 0.03
    for sx in (-1, 1):
        for sy in (-1, 1):
            corner = config.transform_phantom_to_world(
                np.array([centre[0] + sx * inset[0], centre[1] + sy * inset[1], 0.0]))
            leg = world.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX,
                                 size=[0.015, 0.015, 0.5 * leg_height],
                                 pos=[corner[0], corner[1], 0.5 * leg_height],
                                 quat=yaw_quat, material="table")
            _inert(leg)
    floor = world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE,
                           size=[2.0, 2.0, 0.5], material="floor")  # coarse render grid
    _inert(floor)
    # Lights: a key light above-front of the phantom (shadows), a fill from the other side.
    key = world.add_light(name="key", pos=[top[0] + 0.6, top[1] - 0.6, top[2] + 1.4],
                          dir=[-0.4, 0.4, -1.0], castshadow=True,
                          diffuse=[0.75, 0.75, 0.72], specular=[0.3, 0.3, 0.3])
    key.mode = mujoco.mjtCamLight.mjCAMLIGHT_FIXED
    world.add_light(name="fill", pos=[-0.6, 0.8, 1.6], dir=[0.5, -0.4, -1.0],
                    castshadow=False, diffuse=[0.35, 0.35, 0.38], specular=[0.0, 0.0, 0.0])
    spec.visual.headlight.ambient = [0.25, 0.25, 0.25]
    spec.visual.headlight.diffuse = [0.25, 0.25, 0.25]
    spec.visual.headlight.specular = [0.05, 0.05, 0.05]
    spec.visual.global_.offwidth, spec.visual.global_.offheight = OFFSCREEN_SIZE
    spec.visual.quality.shadowsize = 2048  # shadows are off in videos (renderer flag)
    spec.visual.quality.numslices = 16  # the handle capsule: fewer triangles
    spec.visual.quality.numstacks = 8
    spec.visual.quality.offsamples = 0  # 4x MSAA: 2.6-3.2x the CPU (render_bench.py, 5)
    if skybox:
        spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                         builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, width=64, height=384,
                         rgb1=[0.78, 0.8, 0.84], rgb2=[0.38, 0.4, 0.45])
    spec.visual.map.znear = 0.005  # of the model extent: close-ups do not clip


def _add_cameras(spec: mujoco.MjSpec, config: SceneConfig) -> None:
    top = np.asarray(config.phantom_position, dtype=float)
    world = spec.worldbody
    overview_pos = top + np.array([0.55, -0.85, 0.42])
    world.add_camera(name="overview", pos=overview_pos.tolist(), fovy=40.0,
                     quat=_look_at_quaternion(overview_pos, np.array([0.33, 0.0, 0.40])))
    blade_pos = config.transform_phantom_to_world(np.array([0.055, -0.095, 0.07]))
    # The ellipse, with the blade above it.
    blade_target = config.transform_phantom_to_world(np.array([0.0, 0.004, 0.008]))
    world.add_camera(name="blade", pos=blade_pos.tolist(), fovy=36.0,
                     quat=_look_at_quaternion(blade_pos, blade_target))
    top_pos = top + np.array([0.0, 0.0, 0.9])  # high and narrow: the hand stays small
    phantom_y = config.rotation[:, 1]  # image up = phantom y, phantom x to the right
    world.add_camera(name="top", pos=top_pos.tolist(), fovy=10.0,
                     quat=_look_at_quaternion(top_pos, top, up=phantom_y))


def add_visual_geometry(spec: mujoco.MjSpec, scalpel: ScalpelConfig,
                        config: SceneConfig, skybox: bool = True) -> None:
    """Dress a built scene spec for rendering (visual-only: no mass, no contacts).

    Call after the scalpel, phantom and table have been added and before compiling.
    ``skybox=False`` leaves out the sky's texture (for views that show no sky).
    """
    spec.compiler.discardvisual = False
    _add_materials(spec)
    _add_panda_meshes(spec)
    _add_blade(spec, scalpel)
    _add_environment(spec, config, skybox)
    _add_cameras(spec, config)
    for geom in spec.geoms:  # the scene's own geoms (handle, phantom, table) included
        _inert(geom)

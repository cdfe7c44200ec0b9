"""Robot and scene configuration read from ``robots/*.toml``."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from cutctl.errors import ConfigError
from cutctl.files import load_toml, toml_number, toml_numbers
from cutctl.paths import ROBOTS_DIR
from cutctl.spatial import FloatArray, euler_to_matrix


def _get(table: dict[str, Any], dotted: str, source: Path) -> Any:
    node: Any = table
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            raise ConfigError(f"config {source}: missing key '{dotted}'")
        node = node[part]
    return node


def _float(table: dict[str, Any], dotted: str, source: Path, positive: bool = True) -> float:
    value = _get(table, dotted, source)
    number = toml_number(value)
    if number is None or (positive and number <= 0):
        raise ConfigError(f"config {source}: key '{dotted}' must be a "
                          f"{'positive ' if positive else ''}number, got {value!r}")
    return float(number)


def _vector(table: dict[str, Any], dotted: str, source: Path, size: int) -> FloatArray:
    arr = toml_numbers(_get(table, dotted, source), (size,))
    if arr is None:
        raise ConfigError(f"config {source}: key '{dotted}' must be a list of {size} numbers")
    return arr


@dataclass(frozen=True)
class ScalpelConfig:
    """Scalpel geometry in the ``panda_hand`` frame (see ``robots/scalpel.toml``).

    The tool axis runs from the mount point (on the flange axis) to the blade tip,
    along -z of the blade frame: axis = -R_hand_blade e_z, R_hand_blade =
    Rx(pi) Ry(pitch_in_hand).
    """

    mount_offset_z: float  # [m]
    pitch_in_hand: float  # [rad]
    handle_length: float  # [m]
    handle_radius: float  # [m]
    handle_mass: float  # [kg]
    blade_length: float  # [m]
    blade_width: float  # [m]
    blade_thickness: float  # [m]
    blade_mass: float  # [kg]

    @property
    def rotation_hand_blade(self) -> FloatArray:
        """(3, 3) blade frame axes in the hand frame."""
        return np.asarray(euler_to_matrix(np.pi, 0.0, 0.0) @ euler_to_matrix(
            0.0, self.pitch_in_hand, 0.0))

    @property
    def rotation_hand_tool(self) -> FloatArray:
        """(3, 3) tool frame: z along the tool axis (mount -> tip), x = blade x."""
        return np.asarray(self.rotation_hand_blade @ euler_to_matrix(np.pi, 0.0, 0.0))

    @property
    def tool_axis(self) -> FloatArray:
        """(3,) unit vector from the mount towards the tip, hand frame."""
        return np.asarray(self.rotation_hand_tool[:, 2])

    @property
    def mount_position(self) -> FloatArray:
        """(3,) mount point in the hand frame [m]."""
        return np.array([0.0, 0.0, self.mount_offset_z])

    @property
    def tool_length(self) -> float:
        """Mount-to-tip distance along the tool axis [m]."""
        return self.handle_length + self.blade_length

    @property
    def tip_position(self) -> FloatArray:
        """(3,) blade tip in the hand frame [m]."""
        return self.mount_position + self.tool_length * self.tool_axis

    @property
    def mass(self) -> float:
        """Total scalpel mass [kg]."""
        return self.handle_mass + self.blade_mass

    @property
    def com_distance(self) -> float:
        """Distance of the centre of mass from the mount along the tool axis [m]."""
        handle_com = 0.5 * self.handle_length
        blade_com = self.handle_length + 0.5 * self.blade_length
        return (self.handle_mass * handle_com + self.blade_mass * blade_com) / self.mass

    @property
    def com_position(self) -> FloatArray:
        """(3,) centre of mass in the hand frame [m]."""
        return self.mount_position + self.com_distance * self.tool_axis

    @property
    def inertia_in_tool(self) -> FloatArray:
        """(3, 3) inertia about the CoM in tool axes [kg m^2] (rod + thin plate)."""
        lh, rh, mh = self.handle_length, self.handle_radius, self.handle_mass
        lb, wb, mb = self.blade_length, self.blade_width, self.blade_mass
        zh = 0.5 * lh - self.com_distance
        zb = lh + 0.5 * lb - self.com_distance
        ixx_h = mh * (3 * rh**2 + lh**2) / 12.0 + mh * zh**2
        izz_h = 0.5 * mh * rh**2
        ixx_b = mb * (wb**2 + lb**2) / 12.0 + mb * zb**2
        iyy_b = mb * lb**2 / 12.0 + mb * zb**2
        izz_b = mb * wb**2 / 12.0
        return np.diag([ixx_h + ixx_b, ixx_h + iyy_b, izz_h + izz_b])

    @property
    def inertia_in_hand(self) -> FloatArray:
        """(3, 3) inertia about the CoM in hand axes [kg m^2]."""
        rotation = self.rotation_hand_tool
        return np.asarray(rotation @ self.inertia_in_tool @ rotation.T)


@dataclass(frozen=True)
class SceneConfig:
    """Placement of the phantom, table and home configuration (``robots/scene.toml``).

    The phantom frame (DESIGN.md) has its origin at ``phantom_position`` and is turned
    about the world z axis by ``phantom_yaw``: with R = Rz(yaw),
    p_world = R p_phantom + o and R_world_blade = R R_phantom_blade (velocities and
    wrenches rotate by R too). ``q_home`` is None when the file gives no home: the
    loader (:func:`cutctl.robot.panda.load_panda_model`) then solves one.
    """

    phantom_position: FloatArray  # (3,) [m] world position of the phantom frame origin
    phantom_size: FloatArray  # (3,) [m] length, width, thickness
    table_height: float  # [m]
    q_home: FloatArray  # (7,) [rad]
    phantom_yaw: float = 0.0  # [rad] rotation of the phantom frame about the world z
    source: str | None = None  # the file it was read from (None: built in code)
    home_solved: bool = False  # True when q_home was solved, not read from the file

    @property
    def rotation(self) -> FloatArray:
        """(3, 3) R = Rz(phantom_yaw): phantom axes as columns in the world frame."""
        c, s = float(np.cos(self.phantom_yaw)), float(np.sin(self.phantom_yaw))
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    @property
    def rotated(self) -> bool:
        """True when the phantom axes are not the world's (yaw != 0)."""
        return self.phantom_yaw != 0.0

    def transform_phantom_to_world(self, point_phantom: FloatArray) -> FloatArray:
        """Phantom-frame point(s) [m] -> world [m]: R p + o (``...x3`` arrays)."""
        point = np.asarray(point_phantom, dtype=np.float64)
        if self.rotated:
            point = point @ self.rotation.T
        return point + self.phantom_position

    def transform_world_to_phantom(self, point_world: FloatArray) -> FloatArray:
        """World point(s) [m] -> phantom frame [m]: R^T (p - o)."""
        point = np.asarray(point_world, dtype=np.float64) - self.phantom_position
        return point @ self.rotation if self.rotated else point

    def rotate_phantom_to_world(self, vector_or_rotation: FloatArray) -> FloatArray:
        """Free vectors (``...x3``) or rotations (``...x3x3``) from phantom to world axes."""
        value = np.asarray(vector_or_rotation, dtype=np.float64)
        if not self.rotated:
            return value
        if value.ndim >= 2 and value.shape[-2:] == (3, 3):
            return np.asarray(self.rotation @ value)
        return value @ self.rotation.T

    def rotate_world_to_phantom(self, vector_or_rotation: FloatArray) -> FloatArray:
        """Free vectors (``...x3``) or rotations (``...x3x3``) from world to phantom axes."""
        value = np.asarray(vector_or_rotation, dtype=np.float64)
        if not self.rotated:
            return value
        if value.ndim >= 2 and value.shape[-2:] == (3, 3):
            return np.asarray(self.rotation.T @ value)
        return value @ self.rotation

    def with_home(self, q_home: FloatArray, solved: bool = True) -> SceneConfig:
        """The same placement with another home configuration [rad]."""
        return replace(self, q_home=np.asarray(q_home, dtype=np.float64).copy(),
                       home_solved=solved)

    def to_toml(self) -> str:
        """The placement as a ``robots/scene.toml`` document (read back identically)."""
        def vec(values: FloatArray, digits: int) -> str:
            return "[" + ", ".join(f"{float(v):.{digits}f}" for v in values) + "]"

        return (
            "# Where things stand in the world (the Panda's base frame, link0 at the origin).\n"
            "\n[phantom]\n"
            f"position = {vec(self.phantom_position, 4)}   # [m] top-face centre, world\n"
            f"yaw_deg = {np.degrees(self.phantom_yaw):.3f}   # [deg] phantom x axis from "
            "world x, about z\n"
            f"size = {vec(self.phantom_size, 4)}   # [m] length (x), width (y), thickness (z)\n"
            "\n[table]\n"
            f"height = {self.table_height:.4f}   # [m] top surface of the platform\n"
            "\n[home]\n"
            f"q = {vec(self.q_home, 6)}   # [rad]\n")


SCENE_KEYS = {"phantom": ("position", "size", "yaw_deg"), "table": ("height",),
              "home": ("q",),
              # Written by `cutctl register` (the touched points and the fit): provenance,
              # not read by the placement.
              "registration": ("host", "robot_model", "captured_utc", "marks",
                               "points_phantom", "points_robot", "q", "residual_rms_mm",
                               "rigid_residual_rms_mm", "tilt_deg")}


def load_scalpel_config(path: Path | None = None) -> ScalpelConfig:
    """Read ``robots/scalpel.toml`` (or ``path``)."""
    source = path or ROBOTS_DIR / "scalpel.toml"
    table = load_toml(source, "config")
    return ScalpelConfig(
        mount_offset_z=_float(table, "mount.offset_z", source),
        pitch_in_hand=float(np.radians(_float(table, "holder.pitch_in_hand_deg", source,
                                              positive=False))),
        handle_length=_float(table, "handle.length", source),
        handle_radius=_float(table, "handle.radius", source),
        handle_mass=_float(table, "handle.mass", source),
        blade_length=_float(table, "blade.length", source),
        blade_width=_float(table, "blade.width", source),
        blade_thickness=_float(table, "blade.thickness", source),
        blade_mass=_float(table, "blade.mass", source),
    )


def load_scene_config(path: Path | str | None = None) -> SceneConfig:
    """Read ``robots/scene.toml`` (or ``path``, same format).

    ``[phantom] position`` (3 numbers [m]), ``size`` (3 positive numbers [m]) and
    ``yaw_deg`` (optional, [deg], default 0), ``[table] height`` [m] (at or below the
    phantom's bottom face), ``[home] q`` (optional: 7 angles [rad] inside the Franka
    ranges), ``[registration]`` (optional: what ``cutctl register`` measured, not read
    here). Unknown tables or keys are refused too (a misspelt ``yaw`` would otherwise
    be silently ignored).

    Raises:
        ConfigError: one line naming the file and the key.
    """
    from cutctl.robot.limits import PANDA_JOINT_LIMITS

    source = Path(path) if path is not None else ROBOTS_DIR / "scene.toml"
    table = load_toml(source, "config")
    for name, value in table.items():
        if name not in SCENE_KEYS:
            raise ConfigError(f"config {source}: unknown table '{name}' (expected "
                              f"{', '.join(SCENE_KEYS)})")
        if not isinstance(value, dict):
            raise ConfigError(f"config {source}: '{name}' must be a table")
        for key in value:
            if key not in SCENE_KEYS[name]:
                raise ConfigError(f"config {source}: unknown key '{name}.{key}' (expected "
                                  f"{', '.join(f'{name}.{k}' for k in SCENE_KEYS[name])})")
    size = _vector(table, "phantom.size", source, 3)
    if np.any(size <= 0):
        raise ConfigError(f"config {source}: key 'phantom.size' must be 3 positive numbers")
    position = _vector(table, "phantom.position", source, 3)
    yaw_deg = (_float(table, "phantom.yaw_deg", source, positive=False)
               if "yaw_deg" in table.get("phantom", {}) else 0.0)
    if abs(yaw_deg) > 180.0:
        raise ConfigError(f"config {source}: key 'phantom.yaw_deg' must be in [-180, 180], "
                          f"got {yaw_deg:g}")
    table_height = _float(table, "table.height", source, positive=False)
    if table_height > position[2] - size[2] + 1e-9:
        raise ConfigError(f"config {source}: key 'table.height' {table_height:g} m is above "
                          f"the phantom's bottom face ({position[2] - size[2]:g} m)")
    home = table.get("home", {})
    if "q" in home:
        q_home = _vector(table, "home.q", source, 7)
        limits = PANDA_JOINT_LIMITS
        outside = np.flatnonzero((q_home < limits.q_min) | (q_home > limits.q_max))
        if outside.size:
            j = int(outside[0])
            raise ConfigError(f"config {source}: key 'home.q' joint {j + 1} = "
                              f"{q_home[j]:.4f} rad is outside its range "
                              f"[{limits.q_min[j]:.4f}, {limits.q_max[j]:.4f}]")
        solved = False
    else:
        q_home = np.full(7, np.nan)  # solved by the model loader for this placement
        solved = True
    return SceneConfig(phantom_position=position, phantom_size=size,
                       table_height=table_height, q_home=q_home,
                       phantom_yaw=float(np.radians(yaw_deg)), source=str(source),
                       home_solved=solved)

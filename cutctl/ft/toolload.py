"""The tool's weight on the F/T sensor: its model, the least-squares fit, the TOML file.

In the sensor frame S, with R = R_PS the sensor's orientation in the phantom frame
(z up, so gravity is g = (0, 0, -9.81) m/s^2 there), a tool of mass m [kg] with its
centre of mass at c [m] (in S) loads the sensor with

    F = R^T m g + F0,        T = c x F_g + T0,        F_g = R^T m g,

F0 [N] and T0 [N m] the sensor's offsets. From K >= 3 static poses (4-6 in practice,
with the tool pointing in different directions) the force equations are linear in
(m, F0): rows [R_i^T g | I3]; given m, the torque equations are linear in (c, T0):
T_i = -[F_g,i]x c + T0, rows [-[F_g,i]x | I3]. Both are solved by least squares; poses
whose gravity directions in S do not span a plane leave c undetermined and are refused
(the condition number of the torque system with unit weights over ``MAX_CONDITION``); a
fitted mass under ``MIN_MASS`` is none (m = 0, c = 0, F0 and T0 the mean readings), one
under -``MIN_MASS`` a sensor whose axes are not the ones given, refused.

``cutctl ft-calibrate`` writes the result with the sensor's mounting (R_BS, the sensor
axes in the blade frame, and the sensor origin relative to the scalpel mount) to a TOML
file (atomically); ``execute --ft-calibration FILE`` reads it back.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cutctl.errors import ConfigError, InputError
from cutctl.files import load_toml, save_text_atomic
from cutctl.spatial import FloatArray

GRAVITY = np.array([0.0, 0.0, -9.81])  # [m/s^2] in the phantom (and base) frame, z up
MAX_CONDITION = 1e3  # the torque fit's condition number above which c is not determined
MIN_POSES = 3
MIN_MASS = 0.005  # [kg] below it the centre of mass is not fitted (c = 0)


@dataclass(frozen=True)
class ToolLoad:
    """The tool as the sensor sees it (sensor frame S).

    Attributes:
        mass: [kg].
        com: (3,) centre of mass in S [m].
        force_offset: (3,) F0 [N].
        torque_offset: (3,) T0 [N m].
    """

    mass: float  # [kg]
    com: FloatArray  # (3,) [m]
    force_offset: FloatArray  # (3,) [N]
    torque_offset: FloatArray  # (3,) [N m]

    def gravity_wrench(self, rotations: FloatArray) -> FloatArray:
        """(K, 6) the tool's weight (F_g, c x F_g) in S for sensor orientations (K, 3, 3)."""
        force = self.mass * np.einsum("kji,j->ki", rotations, GRAVITY)
        return np.hstack([force, np.cross(self.com, force)])

    def predict(self, rotations: FloatArray) -> FloatArray:
        """(K, 6) what the sensor reads without contact: weight plus offsets."""
        return self.gravity_wrench(rotations) + np.concatenate([self.force_offset,
                                                                self.torque_offset])


@dataclass(frozen=True)
class SensorMount:
    """Where the sensor frame S sits: R_BS (S's axes in the blade frame) and the origin
    of S minus the scalpel mount's, in blade axes [m]."""

    rotation: FloatArray = field(default_factory=lambda: np.eye(3))  # (3, 3) R_BS
    offset: FloatArray = field(default_factory=lambda: np.zeros(3))  # (3,) [m]


@dataclass(frozen=True)
class ToolLoadFit:
    """A fit's result: the load, its residuals and the poses it used."""

    load: ToolLoad
    rms_force: float  # [N]
    rms_torque: float  # [N m]
    condition: float  # of the torque system
    poses: int


def _skew(v: FloatArray) -> FloatArray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def fit_tool_load(rotations: FloatArray, wrenches: FloatArray) -> ToolLoadFit:
    """Least-squares (m, c, F0, T0) from static poses (see the module docstring).

    Args:
        rotations: (K, 3, 3) R_PS at each pose.
        wrenches: (K, 6) the mean sensor reading at each pose [N, N m].

    Raises:
        InputError: fewer than 3 poses, or orientations too alike to determine c.
    """
    rotations = np.asarray(rotations, dtype=np.float64)
    wrenches = np.asarray(wrenches, dtype=np.float64)
    k = len(rotations)
    if k < MIN_POSES or wrenches.shape != (k, 6):
        raise InputError(f"the tool-load fit needs >= {MIN_POSES} poses with a wrench "
                         f"each, got {k}")
    g_sensor = np.einsum("kji,j->ki", rotations, GRAVITY)  # R_i^T g, (K, 3)
    a = np.zeros((3 * k, 4))
    a[:, 0] = g_sensor.reshape(-1)
    a[:, 1:] = np.tile(np.eye(3), (k, 1))
    (mass, *f0), *_ = np.linalg.lstsq(a, wrenches[:, :3].reshape(-1), rcond=None)
    # The geometry alone decides whether c is determined: the system with unit weights
    # (the gravity directions in S, in m s^-2 / 9.81), scaled by m for the solve.
    b = np.zeros((3 * k, 6))
    for i in range(k):
        b[3 * i:3 * i + 3, :3] = -_skew(g_sensor[i] / np.linalg.norm(GRAVITY))
        b[3 * i:3 * i + 3, 3:] = np.eye(3)
    singular = np.linalg.svd(b, compute_uv=False)
    condition = float(singular[0] / singular[-1]) if singular[-1] > 0 else float("inf")
    if condition > MAX_CONDITION:
        raise InputError(f"the tool-load fit's poses do not determine the centre of mass "
                         f"(condition {condition:.3g}): tilt the tool in at least two "
                         f"different directions")
    if mass < -MIN_MASS:
        raise InputError(f"the tool-load fit finds a negative mass ({mass * 1e3:.0f} g): the "
                         f"sensor axes are not the ones given (--mount-rpy-deg)")
    if mass < MIN_MASS:  # no weight to speak of: c means nothing, T0 is the mean
        mass = 0.0
        f0 = list(wrenches[:, :3].mean(axis=0))
        solution = np.concatenate([np.zeros(3), wrenches[:, 3:].mean(axis=0)])
    else:
        b[:, :3] *= mass * np.linalg.norm(GRAVITY)
        solution, *_ = np.linalg.lstsq(b, wrenches[:, 3:].reshape(-1), rcond=None)
    load = ToolLoad(float(mass), np.asarray(solution[:3], dtype=np.float64),
                    np.asarray(f0, dtype=np.float64),
                    np.asarray(solution[3:], dtype=np.float64))
    residual = wrenches - load.predict(rotations)
    return ToolLoadFit(load, float(np.sqrt(np.mean(residual[:, :3] ** 2))),
                       float(np.sqrt(np.mean(residual[:, 3:] ** 2))), condition, k)


def _vector(values: FloatArray) -> str:
    return "[" + ", ".join(repr(float(v)) for v in values) + "]"


def save_ft_calibration(path: str | Path, fit: ToolLoadFit, mount: SensorMount,
                        source: str) -> None:
    """Write the fit and the mounting as TOML, atomically."""
    rotation = ", ".join(_vector(row) for row in mount.rotation)
    load = fit.load
    text = (
        f"# cutctl ft-calibrate: the tool's weight on the F/T sensor ({source}).\n"
        f"# F = R^T m g + F0, T = c x F_g + T0, sensor frame S (cutctl/ft/toolload.py)\n\n"
        f"[tool]\nmass_kg = {load.mass!r}\ncom_m = {_vector(load.com)}\n"
        f"force_offset_N = {_vector(load.force_offset)}\n"
        f"torque_offset_Nm = {_vector(load.torque_offset)}\n\n"
        f"[mount]\n# R_BS: the sensor axes in the blade frame (rows); the sensor origin "
        f"minus the scalpel mount, blade axes\nrotation = [{rotation}]\n"
        f"offset_m = {_vector(mount.offset)}\n\n"
        f"[fit]\nsource = {source!r}\nposes = {fit.poses}\n"
        f"rms_force_N = {fit.rms_force!r}\nrms_torque_Nm = {fit.rms_torque!r}\n"
        f"condition = {fit.condition!r}\n")
    save_text_atomic(path, text.replace("'", '"'))


def _array(table: dict[str, Any], key: str, shape: tuple[int, ...], where: str) -> FloatArray:
    try:
        value = np.asarray(table[key], dtype=np.float64)
    except KeyError:
        raise ConfigError(f"{where}: missing {key}") from None
    except (TypeError, ValueError):
        raise ConfigError(f"{where}: {key} must be numbers") from None
    if value.shape != shape or not np.all(np.isfinite(value)):
        raise ConfigError(f"{where}: {key} must be {shape} finite numbers")
    return value


def load_ft_calibration(path: str | Path) -> tuple[ToolLoad, SensorMount]:
    """Read a file :func:`save_ft_calibration` wrote.

    Raises:
        ConfigError: unreadable, a missing or malformed key, a rotation that is not one.
    """
    document = load_toml(path, "ft calibration")
    where = f"ft calibration {path}"
    unknown = set(document) - {"tool", "mount", "fit"}
    if unknown or not isinstance(document.get("tool"), dict):
        raise ConfigError(f"{where}: needs a [tool] table"
                          + (f"; unknown {sorted(unknown)}" if unknown else ""))
    tool = document["tool"]
    mass = float(_array(tool, "mass_kg", (), f"{where} [tool]"))
    if mass < 0:
        raise ConfigError(f"{where} [tool]: mass_kg must be >= 0")
    load = ToolLoad(mass, _array(tool, "com_m", (3,), f"{where} [tool]"),
                    _array(tool, "force_offset_N", (3,), f"{where} [tool]"),
                    _array(tool, "torque_offset_Nm", (3,), f"{where} [tool]"))
    mount_table = document.get("mount", {})
    if not isinstance(mount_table, dict):
        raise ConfigError(f"{where}: [mount] must be a table")
    mount = SensorMount()
    if mount_table:
        rotation = _array(mount_table, "rotation", (3, 3), f"{where} [mount]")
        if (np.abs(rotation @ rotation.T - np.eye(3)).max() > 1e-6
                or np.linalg.det(rotation) < 0):
            raise ConfigError(f"{where} [mount]: rotation is not a rotation matrix")
        mount = SensorMount(rotation, _array(mount_table, "offset_m", (3,),
                                             f"{where} [mount]"))
    return load, mount

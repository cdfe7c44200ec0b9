"""Realism profiles: how far the simulated lab departs from the controller's ideal model.

A profile says what the plant and the sensors add to the ideal simulation:

* ``ideal`` (built in): the plant is the controller's model, no friction, the torque
  computed at tick k acts at tick k, noiseless sensors. Today's behaviour, kept for
  regression comparison.
* ``lab`` (``robots/realism.toml``): the identified Panda of Gaz et al. 2019 as the
  plant (joint friction and link inertias, :mod:`cutctl.sim.plant`), one control tick
  of command delay, white noise on the measured joint torques the load feedforward
  uses, and the wrist F/T sensor's noise and per-run bias (:mod:`cutctl.sim.sensor`).

Every lab value carries its source or its stated assumption in the TOML file. A
malformed file is refused with one :class:`~cutctl.errors.ConfigError` line naming
the file and the key.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cutctl import paths
from cutctl.errors import ConfigError
from cutctl.files import load_toml, toml_numbers
from cutctl.sim.plant import PandaDynamics, load_panda_dynamics
from cutctl.spatial import FloatArray

REALISM_NAMES = ("ideal", "lab")
DEFAULT_REALISM = "lab"
DEFAULT_REALISM_PATH = paths.ROBOTS_DIR / "realism.toml"


@dataclass(frozen=True)
class FTSensorNoise:
    """Noise and bias of the wrist F/T sensor, in the sensor (blade) axes.

    Attributes:
        model: Sensor named as the source of the figures.
        force_noise_std: (3,) white noise std [N].
        torque_noise_std: (3,) white noise std [N m].
        force_bias_std: (3,) std of the per-run bias [N].
        torque_bias_std: (3,) std of the per-run bias [N m].
    """

    model: str
    force_noise_std: FloatArray
    torque_noise_std: FloatArray
    force_bias_std: FloatArray
    torque_bias_std: FloatArray

    @property
    def noise_std(self) -> FloatArray:
        """(6,) force then torque noise std [N, N m]."""
        return np.concatenate([self.force_noise_std, self.torque_noise_std])

    @property
    def bias_std(self) -> FloatArray:
        """(6,) force then torque bias std [N, N m]."""
        return np.concatenate([self.force_bias_std, self.torque_bias_std])


@dataclass(frozen=True)
class RealismProfile:
    """What the plant and the sensors add to the ideal simulation.

    Attributes:
        name: "ideal" or "lab".
        dynamics: Identified Panda (friction, inertia) or None (ideal).
        friction: The plant has the identified joint friction.
        identified_inertia: The plant has the identified link inertias.
        command_delay_ticks: Ticks between computing a torque and its acting (0 or 1).
        joint_torque_noise_std: (7,) noise on the measured joint torques [N m].
        ft_sensor: F/T sensor noise and bias (None: noiseless).
        source: The file it was read from (None: built in).
    """

    name: str
    dynamics: PandaDynamics | None = None
    friction: bool = False
    identified_inertia: bool = False
    command_delay_ticks: int = 0
    joint_torque_noise_std: FloatArray | None = None
    ft_sensor: FTSensorNoise | None = None
    source: str | None = None

    @property
    def is_ideal(self) -> bool:
        """True when nothing departs from the ideal simulation."""
        return (not self.friction and not self.identified_inertia
                and self.command_delay_ticks == 0 and self.ft_sensor is None
                and (self.joint_torque_noise_std is None
                     or not self.joint_torque_noise_std.any()))

    def to_json(self) -> dict[str, Any]:
        """The profile as report.json / journal data."""
        out: dict[str, Any] = {
            "name": self.name, "source": self.source, "friction": self.friction,
            "identified_inertia": self.identified_inertia,
            "command_delay_ticks": self.command_delay_ticks,
            "joint_torque_noise_std_Nm": (None if self.joint_torque_noise_std is None
                                          else self.joint_torque_noise_std.tolist()),
            "dynamics": None if self.dynamics is None else self.dynamics.source,
        }
        if self.ft_sensor is not None:
            ft = self.ft_sensor
            out["ft_sensor"] = {"model": ft.model,
                                "force_noise_std_N": ft.force_noise_std.tolist(),
                                "torque_noise_std_Nm": ft.torque_noise_std.tolist(),
                                "force_bias_std_N": ft.force_bias_std.tolist(),
                                "torque_bias_std_Nm": ft.torque_bias_std.tolist()}
        else:
            out["ft_sensor"] = None
        return out


IDEAL = RealismProfile("ideal")


def _nonnegative(table: dict[str, Any], key: str, size: int, where: str,
                 path: Path) -> FloatArray:
    if key not in table:
        raise ConfigError(f"config {path}: missing key '{where}.{key}'")
    value = toml_numbers(table[key], (size,))
    if value is None or (value < 0).any():
        raise ConfigError(f"config {path}: key '{where}.{key}' must be a list of {size} "
                          "non-negative numbers")
    return value


def _bool(table: dict[str, Any], key: str, where: str, path: Path) -> bool:
    value = table.get(key)
    if not isinstance(value, bool):
        raise ConfigError(f"config {path}: key '{where}.{key}' must be true or false")
    return value


def _ft_sensor(table: Any, where: str, path: Path) -> FTSensorNoise:
    if not isinstance(table, dict):
        raise ConfigError(f"config {path}: missing table '[{where}]'")
    model = table.get("model")
    if not isinstance(model, str) or not model:
        raise ConfigError(f"config {path}: key '{where}.model' must be a sensor name")
    return FTSensorNoise(model, *(_nonnegative(table, key, 3, where, path) for key in (
        "force_noise_std", "torque_noise_std", "force_bias_std", "torque_bias_std")))


def load_realism(name: str = DEFAULT_REALISM, path: Path | None = None) -> RealismProfile:
    """The realism profile ``name`` ("ideal" is built in; others from ``path``).

    Raises:
        ConfigError: unknown name, or a missing or malformed key (naming file and key).
    """
    if name == "ideal":
        return IDEAL
    path = Path(path) if path is not None else DEFAULT_REALISM_PATH
    raw = load_toml(path, "config")
    table = raw.get(name)
    if not isinstance(table, dict):
        known = ", ".join(["ideal", *(k for k, v in raw.items() if isinstance(v, dict))])
        raise ConfigError(f"config {path}: no realism profile '[{name}]' (known: {known})")
    friction = _bool(table, "friction", name, path)
    inertia = _bool(table, "identified_inertia", name, path)
    dynamics = None
    if friction or inertia:
        file = table.get("dynamics")
        if not isinstance(file, str) or not file:
            raise ConfigError(f"config {path}: key '{name}.dynamics' must name a file")
        dynamics = load_panda_dynamics(path.parent / file)
    delay = table.get("command_delay_ticks")
    if isinstance(delay, bool) or not isinstance(delay, int) or delay not in (0, 1):
        raise ConfigError(f"config {path}: key '{name}.command_delay_ticks' must be 0 or 1")
    noise = _nonnegative(table, "joint_torque_noise_std", 7, name, path)
    ft = _ft_sensor(table.get("ft_sensor"), f"{name}.ft_sensor", path)
    return RealismProfile(name=name, dynamics=dynamics, friction=friction,
                          identified_inertia=inertia, command_delay_ticks=delay,
                          joint_torque_noise_std=noise, ft_sensor=ft, source=str(path))

"""The plant: the simulated Panda as it is, apart from the model its controller uses.

In the ``ideal`` realism the plant *is* the controller's model (example-robot-data's
URDF compiled by :func:`cutctl.robot.scene.build_scene`). In ``lab`` it is the Panda
identified by Gaz et al. (IEEE RA-L 2019, ``robots/panda_dynamics.toml``):

* sigmoidal joint friction, per joint i, on the link side [N m]:

      tau_f,i(qd_i) = phi1_i / (1 + exp(-phi2_i (qd_i + phi3_i)))
                      - phi1_i / (1 + exp(-phi2_i phi3_i))

  zero at rest, with slope phi1 phi2 e/(1 + e)^2 there (e = exp(-phi2 phi3)), and
  Coulomb-like levels phi1 e/(1 + e) for qd -> +inf and -phi1/(1 + e) for
  qd -> -inf (0.12-0.70 N m). The plant adds -tau_f(qd) to the generalised forces
  (``qfrc_applied``), explicitly at the tick's velocity. The slopes at rest are
  0.69-1.95 N m s/rad; on the lightest joint, 7 (1.46 N m s/rad against ~0.005 kg m^2
  with the scalpel), b dt / I ~ 0.3, well inside explicit stability (2);
* the identified link inertias (mass, centre of mass, inertia about it) written into
  a copy of the compiled MuJoCo model, and with ``hand_in_link7`` the URDF's hand and
  fingers massless (their inertia is in the identified link 7). The principal axes
  of each tensor give ``body_inertia`` and ``body_iquat``; ``mj_setConst`` then
  recomputes the model's derived constants.

The controller keeps the URDF model (:class:`Plant.controller_model`), so it knows
neither the friction nor the identified inertias.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from cutctl.errors import ConfigError
from cutctl.files import load_toml, toml_numbers
from cutctl.robot.scene import Scene
from cutctl.spatial import FloatArray

LINK_BODIES = tuple(f"panda_link{i}" for i in range(1, 8))
HAND_BODIES = ("panda_hand", "panda_leftfinger", "panda_rightfinger")


@dataclass(frozen=True)
class JointFriction:
    """Sigmoidal joint friction parameters, one per joint (see the module docstring).

    Attributes:
        phi1: (7,) level [N m].
        phi2: (7,) steepness [s/rad].
        phi3: (7,) velocity offset [rad/s].
    """

    phi1: FloatArray
    phi2: FloatArray
    phi3: FloatArray

    @property
    def offset(self) -> FloatArray:
        """(7,) phi1 / (1 + exp(-phi2 phi3)) [N m]: the term that makes tau_f(0) = 0."""
        return self.phi1 / (1.0 + np.exp(-self.phi2 * self.phi3))

    def torque(self, qd: FloatArray) -> FloatArray:
        """tau_f(qd) [N m] for joint velocities ``qd`` (..., 7) [rad/s]."""
        qd = np.asarray(qd, dtype=np.float64)
        return self.phi1 / (1.0 + np.exp(-self.phi2 * (qd + self.phi3))) - self.offset


class FrictionTorque:
    """-tau_f(qd) evaluated into a caller's buffer without allocating (the 1 kHz loop's).

    With 1/(1 + exp(-x)) = (1 + tanh(x/2))/2:
    -tau_f(qd) = -(phi1/2) tanh(phi2 (qd + phi3)/2) + (offset - phi1/2).
    """

    def __init__(self, friction: JointFriction) -> None:
        self.phi3 = np.asarray(friction.phi3, dtype=np.float64)
        self.half_phi2 = 0.5 * np.asarray(friction.phi2, dtype=np.float64)
        self.minus_half_phi1 = -0.5 * np.asarray(friction.phi1, dtype=np.float64)
        self.constant = friction.offset + self.minus_half_phi1
        self._buffer = np.zeros(7)

    def opposing(self, qd: FloatArray, out: FloatArray) -> FloatArray:
        """Write -tau_f(qd) into ``out`` (7,) [N m] (the force the joints feel) and return it."""
        buffer = self._buffer
        np.add(qd, self.phi3, out=buffer)
        buffer *= self.half_phi2
        np.tanh(buffer, out=buffer)
        np.multiply(buffer, self.minus_half_phi1, out=out)
        out += self.constant
        return out


@dataclass(frozen=True)
class LinkInertia:
    """Inertial parameters of links 1-7.

    Attributes:
        mass: (7,) [kg].
        com: (7, 3) centre of mass in the link frame [m].
        inertia: (7, 6) inertia about the centre of mass in link axes, [Ixx, Ixy, Ixz,
            Iyy, Iyz, Izz] [kg m^2].
        hand_in_link7: The hand and fingers' inertia is part of link 7's.
    """

    mass: FloatArray
    com: FloatArray
    inertia: FloatArray
    hand_in_link7: bool

    def tensor(self, link: int) -> FloatArray:
        """(3, 3) inertia tensor of link ``link`` (0-based) about its centre of mass."""
        ixx, ixy, ixz, iyy, iyz, izz = self.inertia[link]
        return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


@dataclass(frozen=True)
class PandaDynamics:
    """The identified Panda (``robots/panda_dynamics.toml``)."""

    friction: JointFriction
    inertia: LinkInertia
    source: str


def _array(table: dict, key: str, shape: tuple[int, ...], path: Path) -> FloatArray:
    if key not in table:
        raise ConfigError(f"config {path}: missing key '{key}'")
    value = toml_numbers(table[key], shape)
    if value is None:
        raise ConfigError(f"config {path}: key '{key}' must be {shape} numbers")
    return value


def load_panda_dynamics(path: Path) -> PandaDynamics:
    """Read the identified friction and inertia; a malformed file is a :class:`ConfigError`."""
    raw = load_toml(path, "config")
    for section in ("friction", "inertia"):
        if not isinstance(raw.get(section), dict):
            raise ConfigError(f"config {path}: missing table '[{section}]'")
    fr, ine = raw["friction"], raw["inertia"]
    friction = JointFriction(*(_array(fr, key, (7,), path) for key in ("phi1", "phi2", "phi3")))
    if (friction.phi1 < 0).any() or (friction.phi2 <= 0).any():
        raise ConfigError(f"config {path}: key 'friction.phi1' must be >= 0 and "
                          "'friction.phi2' > 0")
    mass = _array(ine, "mass", (7,), path)
    if (mass <= 0).any():
        raise ConfigError(f"config {path}: key 'inertia.mass' must be positive")
    hand = ine.get("hand_in_link7", False)
    if not isinstance(hand, bool):
        raise ConfigError(f"config {path}: key 'inertia.hand_in_link7' must be true or false")
    inertia = LinkInertia(mass, _array(ine, "com", (7, 3), path),
                          _array(ine, "inertia", (7, 6), path), hand)
    for link in range(7):
        if np.linalg.eigvalsh(inertia.tensor(link)).min() <= 0:
            raise ConfigError(f"config {path}: key 'inertia.inertia' row {link + 1} is not "
                              "positive definite")
    return PandaDynamics(friction, inertia, str(path))


def _set_body_inertia(model: mujoco.MjModel, body: int, mass: float, com: FloatArray,
                      tensor: FloatArray) -> None:
    model.body_mass[body] = mass
    model.body_ipos[body] = com
    if mass == 0.0:
        model.body_inertia[body] = 0.0
        model.body_iquat[body] = (1.0, 0.0, 0.0, 0.0)
        return
    principal, axes = np.linalg.eigh(tensor)
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, axes.flatten())
    model.body_inertia[body] = principal
    model.body_iquat[body] = quat


def identified_model(scene: Scene, inertia: LinkInertia) -> mujoco.MjModel:
    """A copy of the scene's model with the identified link inertias (the lab plant)."""
    model = scene.model.__copy__()
    for link, name in enumerate(LINK_BODIES):
        _set_body_inertia(model, model.body(name).id, float(inertia.mass[link]),
                          inertia.com[link], inertia.tensor(link))
    if inertia.hand_in_link7:
        for name in HAND_BODIES:
            _set_body_inertia(model, model.body(name).id, 0.0, np.zeros(3), np.zeros((3, 3)))
    mujoco.mj_setConst(model, mujoco.MjData(model))
    return model


@dataclass(frozen=True)
class Plant:
    """The simulated robot and the model its controller believes in.

    Attributes:
        model: The plant's MuJoCo model (what is simulated).
        controller_model: The controller's model (the URDF scene's); ``model`` itself
            when plant and controller agree (ideal).
        friction: Joint friction of the plant (None: none beyond the URDF's damping).
    """

    model: mujoco.MjModel
    controller_model: mujoco.MjModel
    friction: JointFriction | None = None

    @property
    def separate(self) -> bool:
        """True when the controller's model is not the plant's."""
        return self.model is not self.controller_model


_PLANT_CACHE: dict[tuple[int, str, bool], tuple[mujoco.MjModel, mujoco.MjModel]] = {}


def build_plant(scene: Scene, dynamics: PandaDynamics | None, friction: bool,
                identified_inertia: bool) -> Plant:
    """The plant for ``scene``: its own model with the identified inertias, or the scene's.

    The identified model is compiled once per scene model and dynamics file (cached; the
    cache holds the scene's model too, so its id is not reused). Friction alone needs
    no model of its own: it enters through ``qfrc_applied``, which the controller's
    feedforward (M, bias, passive forces) does not read.
    """
    if dynamics is None or not (friction or identified_inertia):
        return Plant(scene.model, scene.model, None)
    model = scene.model
    if identified_inertia:
        key = (id(scene.model), dynamics.source, dynamics.inertia.hand_in_link7)
        if key not in _PLANT_CACHE:
            _PLANT_CACHE[key] = (scene.model, identified_model(scene, dynamics.inertia))
        model = _PLANT_CACHE[key][1]
    return Plant(model, scene.model, dynamics.friction if friction else None)

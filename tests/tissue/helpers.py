"""Helpers of the tissue-model tests: models with changed parameters, steady motions."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from cutctl.sim.tissue.config import TissueConfig
from cutctl.sim.tissue.cutting import CuttingModel
from cutctl.sim.tissue.drive import BladeMotion, DriveResult
from cutctl.spatial import euler_to_matrix


def make_cutting(config: TissueConfig, **changes: Any) -> CuttingModel:
    """A cutting model with some parameters changed."""
    return CuttingModel(dataclasses.replace(config.cutting, **changes), config.phantom,
                        config.blade)


def no_friction(config: TissueConfig, **changes: Any) -> CuttingModel:
    """Fracture and relaxation only: no wall friction, no kerf spring."""
    return make_cutting(config, friction_coefficient=0.0, wall_viscosity=0.0,
                        wall_stiffness=0.0, wall_damping=0.0, **changes)


def steady_motion(speed: float, depth: float, pitch: float = 0.0, yaw: float = 0.0,
                  duration: float = 0.5, start: tuple[float, float] = (-0.02, 0.0),
                  dt: float = 0.001, vertical_speed: float = 0.0) -> BladeMotion:
    """Constant-velocity motion with constant orientation, starting inside the tissue.

    The tip starts at ``start`` (x, y) and ``depth`` below the surface and moves
    horizontally along the yaw heading at ``speed`` [m/s] (plus ``vertical_speed``
    along z); velocities are exact, angular velocity zero.
    """
    n = round(duration / dt) + 1
    t = np.arange(n, dtype=np.float64) * dt
    heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    velocity = speed * heading + np.array([0.0, 0.0, vertical_speed])
    position = np.array([start[0], start[1], -depth]) + t[:, None] * velocity
    rotation = np.repeat(euler_to_matrix(0.0, pitch, yaw)[None], n, axis=0)
    return BladeMotion(t, position, rotation, np.tile(velocity, (n, 1)), np.zeros((n, 3)),
                       np.tile(heading, (n, 1)))


def drive_with_storage(model: CuttingModel, motion: BladeMotion) -> tuple[DriveResult, np.ndarray]:
    """Drive ``model`` along ``motion`` from the virgin phantom; also the stored energy S [J].

    S is the model's own account of the energy held by its springs after each tick
    (:attr:`CuttingDiagnostics.stored_energy`; zero out of contact).
    """
    model.reset()
    n = len(motion)
    force = np.zeros((n, 3))
    torque = np.zeros((n, 3))
    in_tissue = np.zeros(n, dtype=bool)
    stored = np.zeros(n)
    dt = float(motion.t[1] - motion.t[0])
    for k in range(n):
        w = model.wrench(motion.state(k), dt)
        force[k], torque[k], in_tissue[k] = w.force, w.torque, w.in_tissue
        stored[k] = model.diagnostics().stored_energy if w.in_tissue else 0.0
    return DriveResult(motion, force, torque, in_tissue), stored


def energy_defect(result: DriveResult, stored: np.ndarray) -> np.ndarray:
    """Per tick P·dt + S_k - S_k-1 [J]: <= 0 for a passive model with storage S."""
    dt = float(result.motion.t[1] - result.motion.t[0])
    return result.power * dt + np.diff(stored, prepend=0.0)


def random_smooth_motion(seed: int, dt: float = 0.001, n: int = 600) -> BladeMotion:
    """A random smooth blade motion that enters, cuts, saws, twists and leaves the phantom.

    Three sines per position axis (10, 4, 3 mm scales, 0.2-4 Hz), one per rotation-vector
    axis (0.1, 0.5, 0.3 rad, 0.2-3 Hz), around a random depth (-4..1 mm), a random x
    offset (+-55 mm) and a pitch near the nominal -40 deg; ``n`` samples at ``dt`` [s].
    """
    from scipy.spatial.transform import Rotation

    from cutctl.sim.tissue.drive import motion_from_poses

    rng = np.random.default_rng(seed)
    t = np.arange(n, dtype=np.float64) * dt
    position = np.zeros((n, 3))
    rotvec = np.zeros((n, 3))
    for axis, scale in enumerate((0.01, 0.004, 0.003)):
        for _ in range(3):
            amp, freq, phase = rng.normal() * scale, rng.uniform(0.2, 4.0), rng.uniform(0, 6.3)
            position[:, axis] += amp * np.sin(2 * np.pi * freq * t + phase)
    position[:, 2] += rng.uniform(-0.004, 0.001)
    position[:, 0] += rng.uniform(-0.055, 0.055)
    for axis, scale in enumerate((0.1, 0.5, 0.3)):
        amp, freq, phase = rng.normal() * scale, rng.uniform(0.2, 3.0), rng.uniform(0, 6.3)
        rotvec[:, axis] = amp * np.sin(2 * np.pi * freq * t + phase)
    rotvec[:, 1] += rng.uniform(-1.0, 0.2)  # around the nominal -40 deg pitch
    return motion_from_poses(t, position, Rotation.from_rotvec(rotvec).as_matrix())


def ideal_excision_wrench(config: TissueConfig) -> dict[str, np.ndarray]:
    """The ideal (homogeneous) phantom's wrench on the nominal excision with 3 Hz sawing.

    The cutting model of ``config`` built as ``--realism ideal`` builds it (no toughness
    field; the seed is then unused), driven at 1 kHz along
    :func:`cutctl.sim.tissue.drive.excision` with :class:`Sawing` at 3 Hz (the other
    sawing values the defaults).

    Returns:
        ``force`` [N] and ``torque`` [N·m], (N, 3) each, blade frame.
    """
    from cutctl.sim.tissue.config import build_tissue_model
    from cutctl.sim.tissue.drive import Sawing, drive, excision

    model = build_tissue_model("cutting", config, heterogeneous=False, seed=7)
    assert isinstance(model, CuttingModel) and model.toughness_field is None
    result = drive(model, excision(sawing=Sawing(frequency=3.0)))
    return {"force": result.force, "torque": result.torque}

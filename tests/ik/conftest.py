"""Shared fixtures of the IK tests: models, the excision-like arc, cached tracking runs."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from cutctl.ik.base import IKSettings
from cutctl.ik.factory import make_backend
from cutctl.ik.synthetic import PoseSamples, excision_arc
from cutctl.ik.track import IKTrackingResult, track_pose_trajectory
from cutctl.robot.panda import PandaModel, load_panda_model
from cutctl.robot.scene import Scene, build_scene
from tests.ik.helpers import converge_to_pose

BACKEND_VARIANTS = {
    "pinocchio-daqp": ("pinocchio", "daqp"),
    "pinocchio-osqp": ("pinocchio", "osqp"),
    "mink": ("mink", "daqp"),
}


@pytest.fixture(scope="session")
def panda() -> PandaModel:
    return load_panda_model()


@pytest.fixture(scope="session")
def scene() -> Scene:
    return build_scene()


@pytest.fixture(scope="session")
def arc(panda: PandaModel) -> PoseSamples:
    """The excision-like arc of the brief, placed on the phantom (world frame)."""
    return excision_arc(origin=panda.scene.phantom_position)


@pytest.fixture(scope="session")
def arc_q0(panda: PandaModel, arc: PoseSamples) -> np.ndarray:
    """A configuration with the blade at the arc's start pose (static IK from home)."""
    backend = make_backend("pinocchio", panda)
    q0, position_error, orientation_error = converge_to_pose(
        backend, arc.positions[0], arc.rotations[0], panda.q_home,
        position_tolerance=1e-8, orientation_tolerance=1e-7)
    assert position_error < 1e-6 and orientation_error < 1e-5
    return q0


@pytest.fixture(scope="session")
def track_arc(panda: PandaModel, scene: Scene, arc: PoseSamples, arc_q0: np.ndarray
              ) -> Callable[..., IKTrackingResult]:
    """track_arc(variant, **settings) -> tracking result on the arc (cached)."""
    cache: dict[tuple, IKTrackingResult] = {}

    def run(variant: str, **overrides: Any) -> IKTrackingResult:
        key = (variant, tuple(sorted(overrides.items())))
        if key not in cache:
            name, solver = BACKEND_VARIANTS[variant]
            backend = make_backend(name, panda, scene, IKSettings(solver=solver, **overrides))
            cache[key] = track_pose_trajectory(
                backend, arc.positions, arc.rotations, arc.linear_velocities,
                arc.angular_velocities, arc_q0, arc.dt, panda)
        return cache[key]

    return run

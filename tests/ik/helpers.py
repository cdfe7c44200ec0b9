"""Shared test inputs for the IK tests."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from cutctl.ik.base import PoseTarget
from cutctl.robot.panda import PandaModel


def random_start(panda: PandaModel, rng: np.random.Generator, reach: float
                 ) -> tuple[np.ndarray, PoseTarget, PoseTarget]:
    """(q, current target, next target): q within 0.1 rad of home (well conditioned, clear
    of the limits), the targets ``reach`` [m / rad] off the blade pose at q, with small
    random twists; the next target has the same pose and another twist."""
    q = panda.q_home + rng.uniform(-0.1, 0.1, 7)
    pose = panda.blade_pose_world(q)
    current = PoseTarget(pose.translation + reach * rng.normal(size=3),
                         pin.exp3(reach * rng.normal(size=3)) @ pose.rotation,
                         0.01 * rng.normal(size=3), 0.02 * rng.normal(size=3))
    target_next = PoseTarget(current.position, current.rotation,
                             0.01 * rng.normal(size=3), 0.02 * rng.normal(size=3))
    return q, current, target_next

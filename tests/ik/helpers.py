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


def limit_stream(panda: PandaModel, joint_margin: float, upper: bool, ticks: int = 400,
                 twist: bool = False) -> tuple[np.ndarray, list[PoseTarget], float]:
    """Targets that drive joint 4 at 1 rad/s from 0.25 rad inside its margin-reduced limit
    into it (past it from tick 250): (start q, targets, that limit [rad]). ``twist``: each
    target carries a small constant twist (else static targets)."""
    joint = 3
    q0 = panda.q_home.copy()
    margin_limit = (panda.limits.q_max[joint] - joint_margin if upper
                    else panda.limits.q_min[joint] + joint_margin)
    direction = 1.0 if upper else -1.0
    q0[joint] = margin_limit - direction * 0.25
    targets = []
    for k in range(ticks):
        qk = q0.copy()
        qk[joint] += direction * 1e-3 * k  # [rad]
        pose = panda.blade_pose_world(qk)
        targets.append(PoseTarget(pose.translation, pose.rotation, 0.01 * np.ones(3),
                                  0.02 * np.ones(3)) if twist
                       else PoseTarget.static(pose.translation, pose.rotation))
    return q0, targets, float(margin_limit)

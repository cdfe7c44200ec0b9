"""Static IK: both backends reach the blade poses of random reachable configurations
from q_home (checked with MuJoCo's kinematics, independent of the backends' own)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from pinocchio import exp3

from cutctl.ik.base import IKSettings, PoseTarget
from cutctl.ik.factory import make_backend
from cutctl.robot.panda import PandaModel
from cutctl.robot.scene import Scene, blade_pose_world
from cutctl.spatial import rotation_angle_between
from tests.ik.helpers import converge_to_pose


def _random_reachable_poses(panda: PandaModel, n: int, seed: int) -> list[tuple]:
    """Blade poses of configurations around q_home, well inside the margin band."""
    rng = np.random.default_rng(seed)
    low = panda.limits.q_min + 0.15
    high = panda.limits.q_max - 0.15
    poses = []
    for _ in range(n):
        q = np.clip(panda.q_home + rng.uniform(-0.6, 0.6, 7), low, high)
        pose = panda.blade_pose_world(q)
        poses.append((pose.translation.copy(), pose.rotation.copy()))
    return poses


@pytest.mark.parametrize(("name", "solver", "n", "seed"), [
    ("pinocchio", "daqp", 25, 10), ("pinocchio", "osqp", 5, 11), ("mink", "daqp", 10, 12)])
def test_static_targets_converge(panda: PandaModel, scene: Scene, name: str, solver: str,
                                 n: int, seed: int) -> None:
    backend = make_backend(name, panda, scene, IKSettings(solver=solver))
    mj_data = mujoco.MjData(scene.model)
    for position, rotation in _random_reachable_poses(panda, n, seed):
        q, _, _ = converge_to_pose(backend, position, rotation, panda.q_home,
                                  position_tolerance=1e-8, orientation_tolerance=1e-7)
        mj_data.qpos[scene.qpos_adr] = q
        mujoco.mj_kinematics(scene.model, mj_data)
        reached_position, reached_rotation = blade_pose_world(scene, mj_data)
        assert np.linalg.norm(reached_position - position) < 1e-6  # [m]
        assert rotation_angle_between(reached_rotation, rotation) < 1e-5  # [rad]
        assert np.all(q >= panda.limits.q_min + 0.05 - 1e-9)
        assert np.all(q <= panda.limits.q_max - 0.05 + 1e-9)


def test_dead_beat_step_converges_quadratically(panda: PandaModel) -> None:
    """One dead-beat step to a target at distance ε leaves an O(ε²) error (Newton step
    of the linearised kinematics): shrinking ε by 10 shrinks the residual by ~100."""
    backend = make_backend("pinocchio", panda)
    pose = panda.blade_pose_world(panda.q_home)
    rng = np.random.default_rng(3)
    for _ in range(10):
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        residuals = []
        # 0.1 mm / 1 mrad, then 10 µm / 0.1 mrad: small enough for the velocity box.
        for scale in (1e-4, 1e-5):
            target = PoseTarget.static(pose.translation + scale * direction,
                                       exp3(10 * scale * axis) @ pose.rotation)
            backend.reset(panda.q_home, target)
            reached = panda.blade_pose_world(backend.step(target, 1e-3))
            residuals.append(np.linalg.norm(reached.translation - target.position)
                             + 0.1 * rotation_angle_between(reached.rotation, target.rotation))
        assert residuals[0] < 1e-6  # [m]: 100x smaller than the initial error
        assert residuals[1] < residuals[0] / 30

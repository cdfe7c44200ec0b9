"""Joint limits hold at every step, whatever the target: position limits reduced by the
margin and the velocity box, for both backends; unreachable targets fail softly."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cutctl.ik.base import IKBackend, IKSettings, PoseTarget
from cutctl.ik.factory import make_backend
from cutctl.ik.track import track_pose_trajectory
from cutctl.robot.panda import PandaModel
from cutctl.robot.scene import Scene

MARGIN = 0.05  # [rad], the default
TINY = 1e-9


def _run(backend: IKBackend, q0: np.ndarray, target: PoseTarget, steps: int, dt: float
         ) -> np.ndarray:
    backend.reset(q0)
    return np.array([q0] + [backend.step(target, dt) for _ in range(steps)])


def _assert_limits(panda: PandaModel, q: np.ndarray, dt: float, velocity_scale: float = 1.0,
                   margin: float = MARGIN) -> None:
    assert np.all(np.isfinite(q))
    assert np.all(q >= panda.limits.q_min + margin - TINY)
    assert np.all(q <= panda.limits.q_max - margin + TINY)
    speed = np.abs(np.diff(q, axis=0)) / dt  # [rad/s]
    assert np.all(speed <= velocity_scale * panda.limits.qd_max * (1 + 1e-8))


@pytest.fixture(scope="module")
def backends(panda: PandaModel, scene: Scene) -> dict[str, IKBackend]:
    return {"pinocchio": make_backend("pinocchio", panda),
            "mink": make_backend("mink", panda, scene),
            "pinocchio-slow": make_backend("pinocchio", panda,
                                           settings=IKSettings(velocity_scale=0.3))}


@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(name=st.sampled_from(["pinocchio", "mink", "pinocchio-slow"]),
       joint=st.integers(0, 6), upper=st.booleans(),
       start_distance=st.floats(0.0, 0.3), overshoot=st.floats(0.05, 0.8),
       seed=st.integers(0, 2**31 - 1))
def test_targets_beyond_a_joint_limit_keep_limits(
        panda: PandaModel, backends: dict[str, IKBackend], name: str, joint: int,
        upper: bool, start_distance: float, overshoot: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    low = panda.limits.q_min + MARGIN
    high = panda.limits.q_max - MARGIN
    q0 = np.clip(panda.q_home + rng.uniform(-0.3, 0.3, 7), low + 0.3, high - 0.3)
    q0[joint] = high[joint] - start_distance if upper else low[joint] + start_distance
    # The target is the blade pose of a configuration with this joint past its hard limit.
    q_target = q0 + rng.uniform(-0.05, 0.05, 7)
    q_target[joint] = (panda.limits.q_max[joint] + overshoot if upper
                       else panda.limits.q_min[joint] - overshoot)
    pose = panda.blade_pose_world(q_target)
    target = PoseTarget.static(pose.translation, pose.rotation)
    dt = 0.005
    q = _run(backends[name], q0, target, 150, dt)
    _assert_limits(panda, q, dt, 0.3 if name == "pinocchio-slow" else 1.0)


@pytest.mark.parametrize("name", ["pinocchio", "mink"])
def test_limit_is_reached_and_held(panda: PandaModel, backends: dict[str, IKBackend],
                                   name: str) -> None:
    """The blade pose of q_home with joint 6 0.4 rad past its upper limit has no
    solution inside the limits: joint 6 is driven onto its margin (approached
    geometrically, by the limit gain per tick) and held there, and the remaining error
    is reported, not forced."""
    q_target = panda.q_home.copy()
    q_target[5] = panda.limits.q_max[5] + 0.4
    pose = panda.blade_pose_world(q_target)
    dt = 0.005
    q = _run(backends[name], panda.q_home, PoseTarget.static(pose.translation, pose.rotation),
             1200, dt)
    _assert_limits(panda, q, dt)
    gap = panda.limits.q_max[5] - MARGIN - q[:, 5]
    assert gap[-1] < 1e-6
    # Geometric approach: the last 200 ticks close the gap by (1 − g)^200 at least.
    assert gap[-1] <= gap[-201] * (1 - IKSettings().limit_gain) ** 200 * (1 + 1e-6) + 1e-12
    assert np.linalg.norm(panda.blade_pose_world(q[-1]).translation - pose.translation) > 0.05


def test_start_inside_the_margin_is_pushed_back(panda: PandaModel,
                                                backends: dict[str, IKBackend]) -> None:
    """Pinocchio backend from a start 0.04 rad inside the margin band (still within the
    hard limits): the excess shrinks at least geometrically, by (1 − limit gain) per
    tick, at no more than qd_max, and the other joints stay in their band."""
    q0 = panda.q_home.copy()
    q0[3] = panda.limits.q_max[3] - 0.01  # joint 4, 0.04 rad into the 0.05 margin
    pose = panda.blade_pose_world(q0)
    dt = 0.001
    q = _run(backends["pinocchio"], q0, PoseTarget.static(pose.translation, pose.rotation),
             300, dt)
    assert np.all(np.abs(np.diff(q, axis=0)) / dt <= panda.limits.qd_max * (1 + 1e-8))
    excess = q[:, 3] - (panda.limits.q_max[3] - MARGIN)
    decay = (1 - IKSettings().limit_gain) ** np.arange(len(q))
    assert np.all(excess <= excess[0] * decay + 1e-12)
    assert excess[-1] < 0.1 * excess[0]
    others = np.delete(q, 3, axis=1)
    assert np.all(others >= np.delete(panda.limits.q_min, 3) + MARGIN - TINY)
    assert np.all(others <= np.delete(panda.limits.q_max, 3) - MARGIN + TINY)


@pytest.mark.parametrize("name", ["pinocchio", "mink"])
def test_unreachable_target_leaves_a_large_error(panda: PandaModel, scene: Scene,
                                                 name: str) -> None:
    """A target 1.5 m beyond the phantom: no exception, no NaN, limits hold, and the
    error stays large for the caller to refuse on."""
    backend = make_backend(name, panda, scene)
    start = panda.blade_pose_world(panda.q_home)
    m, dt = 1500, 0.002
    positions = np.tile(panda.scene.phantom_position + np.array([1.5, 0.0, 0.0]), (m, 1))
    rotations = np.tile(start.rotation, (m, 1, 1))
    zeros = np.zeros((m, 3))
    result = track_pose_trajectory(backend, positions, rotations, zeros, zeros,
                                   panda.q_home, dt, panda)
    _assert_limits(panda, result.q_ref, dt)
    assert np.all(np.isfinite(result.pose_ik))
    assert result.position_error[-1] > 0.5  # [m]
    # The arm stretched towards it as far as its limits allow.
    assert result.position_error[-1] < result.position_error[0] - 0.2
    # It settles there instead of chattering at full speed (the LM damping's job).
    assert np.abs(result.qd_ref[-100:]).max() < 1e-3  # [rad/s]

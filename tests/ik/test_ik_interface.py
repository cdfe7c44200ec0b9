"""The small interface: settings validation, the factory, input checks of the tracker,
and the synthetic arc the other tests rely on."""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from cutctl.errors import InputError
from cutctl.ik.base import IKBackend, IKSettings, PoseTarget
from cutctl.ik.factory import make_backend
from cutctl.ik.synthetic import PoseSamples, excision_arc
from cutctl.ik.track import track_pose_trajectory
from cutctl.robot.panda import PandaModel
from cutctl.robot.scene import Scene


@pytest.mark.parametrize("bad", [
    {"feedback_gain": 0.0}, {"feedback_gain": 1.5}, {"limit_gain": float("nan")},
    {"posture_gain": -0.1}, {"position_cost": 0.0}, {"velocity_scale": -1.0},
    {"joint_margin": -0.01}, {"damping": -1.0}, {"lm_damping": float("inf")},
    {"posture_cost": 0.0, "damping": 0.0}, {"posture": np.zeros(6)}, {"solver": "quadprog"}])
def test_bad_settings_are_refused(bad: dict) -> None:
    with pytest.raises(InputError, match="IK settings"):
        IKSettings(**bad)


def test_settings_are_hashable_values() -> None:
    posture = np.linspace(-1.0, 1.0, 7)
    settings = IKSettings(posture=posture)
    assert settings == IKSettings(posture=list(posture)) and len({settings}) == 1
    assert settings.posture == tuple(posture)


def test_posture_setting_is_used(panda: PandaModel, scene: Scene) -> None:
    """At a reached static target, the self-motion drifts towards the given posture."""
    pose = panda.blade_pose_world(panda.q_home)
    target = PoseTarget.static(pose.translation, pose.rotation)
    posture = panda.q_home.copy()
    posture[0] += 0.3  # a base rotation: mostly outside the null space, part of it in
    for name in ("pinocchio", "mink"):
        backend = make_backend(name, panda, scene,
                               IKSettings(posture=posture, posture_gain=0.05))
        backend.reset(panda.q_home)
        for _ in range(300):
            q = backend.step(target, 0.01)
        reached = panda.blade_pose_world(q)
        assert np.linalg.norm(reached.translation - pose.translation) < 1e-6
        # Moved along the self-motion so that the distance to the posture decreased.
        assert np.linalg.norm(q - posture) < np.linalg.norm(panda.q_home - posture) - 1e-3


def test_factory_builds_both_backends(panda: PandaModel, scene: Scene) -> None:
    for name, solver in [("pinocchio", "daqp"), ("pinocchio", "osqp"), ("mink", "daqp")]:
        backend = make_backend(name, panda, scene, IKSettings(solver=solver))
        assert isinstance(backend, IKBackend)
        assert (backend.name, backend.solver) == (name, solver)
        np.testing.assert_array_equal(backend.q, panda.q_home)
    with pytest.raises(InputError, match="unknown IK backend"):
        make_backend("trac-ik", panda)


def test_margin_too_large_is_refused(panda: PandaModel) -> None:
    with pytest.raises(InputError, match="joint_margin"):
        make_backend("pinocchio", panda, settings=IKSettings(joint_margin=2.0))


def test_tracker_refuses_bad_input(panda: PandaModel) -> None:
    backend = make_backend("pinocchio", panda)
    m = 4
    good: dict[str, Any] = dict(
        positions=np.zeros((m, 3)), rotations=np.tile(np.eye(3), (m, 1, 1)),
        linear_velocities=np.zeros((m, 3)), angular_velocities=np.zeros((m, 3)))
    bad_cases = [("positions", np.zeros((m, 2))), ("rotations", np.zeros((m, 3))),
                 ("linear_velocities", np.full((m, 3), np.nan)),
                 ("angular_velocities", np.zeros((m + 1, 3)))]
    for key, value in bad_cases:
        with pytest.raises(InputError, match=key):
            track_pose_trajectory(backend, **{**good, key: value}, q0=panda.q_home, dt=1e-3)
    mirrored = good["rotations"].copy()
    mirrored[2] = np.diag([1.0, 1.0, -1.0])
    with pytest.raises(InputError, match=r"rotations\[2\] is not a rotation"):
        track_pose_trajectory(backend, **{**good, "rotations": mirrored}, q0=panda.q_home,
                              dt=1e-3)
    with pytest.raises(InputError, match="dt"):
        track_pose_trajectory(backend, **good, q0=panda.q_home, dt=0.0)
    with pytest.raises(InputError, match="q0"):
        track_pose_trajectory(backend, **good, q0=np.zeros(6), dt=1e-3)


def test_single_sample_trajectory(panda: PandaModel) -> None:
    backend = make_backend("pinocchio", panda)
    pose = panda.blade_pose_world(panda.q_home)
    result = track_pose_trajectory(backend, pose.translation[None], pose.rotation[None],
                                   np.zeros((1, 3)), np.zeros((1, 3)), panda.q_home, 1e-3)
    np.testing.assert_array_equal(result.q_ref, panda.q_home[None])
    assert result.solve_us.shape == (0,) and np.all(result.qd_ref == 0.0)
    assert result.position_error[0] < 1e-12


def test_changing_dt_between_runs(panda: PandaModel) -> None:
    """A backend reused with another dt behaves as a fresh one (cached constants)."""
    pose = panda.blade_pose_world(panda.q_home)
    target = PoseTarget.static(pose.translation + np.array([0.01, -0.02, 0.01]), pose.rotation)

    def run(backend: IKBackend, dt: float, steps: int) -> np.ndarray:
        backend.reset(panda.q_home)
        for _ in range(steps):
            q = backend.step(target, dt)
        return q

    used = make_backend("pinocchio", panda)
    run(used, 0.01, 20)
    np.testing.assert_array_equal(run(used, 0.002, 30),
                                  run(make_backend("pinocchio", panda), 0.002, 30))


def test_arc_velocities_are_the_derivatives_of_the_poses(arc: PoseSamples) -> None:
    dt = arc.dt
    linear = np.gradient(arc.positions, dt, axis=0)
    # Central differences are O(dt²): jerk ~ 13 m/s³ here -> errors ~ 1e-5 m/s.
    np.testing.assert_allclose(arc.linear_velocities[1:-1], linear[1:-1], atol=1e-5)
    rotations = arc.rotations
    angular = np.array([pin.log3(rotations[k + 1] @ rotations[k - 1].T) / (2 * dt)
                        for k in range(1, len(rotations) - 1)])
    np.testing.assert_allclose(arc.angular_velocities[1:-1], angular, atol=1e-4)


def test_arc_geometry(panda: PandaModel, arc: PoseSamples) -> None:
    local = arc.positions - panda.scene.phantom_position
    a, b = 0.0225, 0.0075
    np.testing.assert_allclose((local[:, 0] / a) ** 2 + (local[:, 1] / b) ** 2, 1.0, atol=1e-9)
    assert np.all(local[:, 2] <= -0.001 + 1e-12) and np.all(local[:, 2] >= -0.005 - 1e-12)
    speed_xy = np.linalg.norm(arc.linear_velocities[:, :2], axis=1)
    assert abs(speed_xy.max() - 0.012) < 1e-12  # cruise speed [m/s]
    assert np.all(arc.linear_velocities[[0, -1]] == 0.0)  # starts and ends at rest
    # Nonholonomic blade: its x axis (horizontal part) is along the velocity in xy.
    moving = speed_xy > 1e-4
    blade_x = arc.rotations[moving, :, 0]
    direction = arc.linear_velocities[moving, :2] / speed_xy[moving, None]
    horizontal = blade_x[:, :2] / np.linalg.norm(blade_x[:, :2], axis=1)[:, None]
    np.testing.assert_allclose(horizontal, direction, atol=1e-9)
    np.testing.assert_allclose(blade_x[:, 2], np.sin(0.698), atol=1e-12)  # pitch −40°


def test_arc_refuses_degenerate_parameters() -> None:
    with pytest.raises(InputError, match="excision arc"):
        excision_arc(theta_start=1.0, theta_end=1.0)

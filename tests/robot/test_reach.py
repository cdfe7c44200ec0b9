"""Reach margins, diagnosis, static IK and scene placement (cutctl.robot.reach, config)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from cutctl.errors import ConfigError
from cutctl.robot.config import load_scene_config
from cutctl.robot.panda import PandaModel, load_panda_model
from cutctl.robot.reach import (
    FULL_EXTENSION_MARGIN_M,
    blade_jacobian,
    check_placement,
    diagnose_unreachable,
    elbow_geometry,
    joint_limit_margins,
    load_panda_in_scene,
    manipulability,
    solve_home,
    static_ik,
)
from cutctl.spatial import euler_to_matrix


@pytest.fixture(scope="module")
def panda() -> PandaModel:
    return load_panda_model()


def _random_q(panda: PandaModel, n: int, seed: int = 0) -> np.ndarray:
    lim = panda.limits
    return np.random.default_rng(seed).uniform(lim.q_min, lim.q_max, size=(n, 7))


def _origins(panda: PandaModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    data = panda.model.createData()
    pin.forwardKinematics(panda.model, data, q)
    return data.oMi[2].translation.copy(), data.oMi[6].translation.copy()


def test_shoulder_wrist_distance_matches_the_kinematics(panda: PandaModel) -> None:
    """d(q4) in closed form equals |wrist - shoulder| from Pinocchio at random q."""
    geometry = elbow_geometry(panda)
    for q in _random_q(panda, 50):
        shoulder, wrist = _origins(panda, q)
        assert np.linalg.norm(wrist - shoulder) == pytest.approx(
            float(geometry.distance(q[3])), abs=1e-12)
        np.testing.assert_allclose(shoulder, geometry.shoulder, atol=1e-12)
    # Panda link lengths: r1 = |(0.0825, 0.316)|, r2 = |(0.0825, 0.384)|.
    assert geometry.upper == pytest.approx(np.hypot(0.0825, 0.316), abs=1e-9)
    assert geometry.fore == pytest.approx(np.hypot(0.0825, 0.384), abs=1e-9)
    assert geometry.q4_extended == pytest.approx(
        -(np.arctan(0.0825 / 0.316) + np.arctan(0.0825 / 0.384)), abs=1e-9)


def test_distance_derivative_by_finite_differences(panda: PandaModel) -> None:
    geometry = elbow_geometry(panda)
    h = 1e-6
    for q4 in np.linspace(-3.0, -0.1, 23):
        numeric = (geometry.distance(q4 + h) - geometry.distance(q4 - h)) / (2 * h)
        assert float(geometry.distance_derivative(q4)) == pytest.approx(float(numeric),
                                                                        abs=1e-8)
    # The maximum is at q4*: zero slope, and the margin is quadratic around it.
    assert float(geometry.distance_derivative(geometry.q4_extended)) == pytest.approx(0.0,
                                                                                  abs=1e-12)
    q = np.zeros((2, 7))
    q[:, 3] = geometry.q4_extended + np.array([0.0, 0.1])
    margins = geometry.reach_margin(q)
    assert margins[0] == pytest.approx(0.0, abs=1e-12)
    curvature = geometry.upper * geometry.fore / (2 * geometry.max_distance)
    assert margins[1] == pytest.approx(curvature * 0.01, rel=0.01)


def test_blade_jacobian_by_finite_differences(panda: PandaModel) -> None:
    """J_s = [J_v; L J_w] against central differences of the blade's forward kinematics."""
    data = panda.model.createData()
    h = 1e-6
    for q in _random_q(panda, 5, seed=1):
        jac = blade_jacobian(panda, q, data)
        numeric = np.empty((6, 7))
        for j in range(7):
            dq = np.zeros(7)
            dq[j] = h
            plus, minus = panda.blade_pose_world(q + dq), panda.blade_pose_world(q - dq)
            numeric[:3, j] = (plus.translation - minus.translation) / (2 * h)
            numeric[3:, j] = 0.1 * pin.log3(plus.rotation @ minus.rotation.T) / (2 * h)
        np.testing.assert_allclose(jac, numeric, atol=1e-7)
        sigma = np.linalg.svd(numeric, compute_uv=False)[-1]
        assert float(manipulability(panda, q, data)) == pytest.approx(sigma, abs=1e-7)


def test_manipulability_vanishes_at_full_extension(panda: PandaModel) -> None:
    geometry = elbow_geometry(panda)
    q = panda.q_home.copy()
    q[3] = geometry.q4_extended
    assert float(manipulability(panda, q)) < 1e-6
    assert float(manipulability(panda, panda.q_home)) > 0.04  # scene.toml's survey: 0.048


def test_joint_limit_margins_name_the_closest_joint(panda: PandaModel) -> None:
    q = np.tile(panda.limits.q_center, (3, 1))
    q[1, 6] = panda.limits.q_max[6] - 0.03
    q[2, 3] = panda.limits.q_min[3] + 0.2
    margin, joint = joint_limit_margins(q, panda.limits)
    assert joint[1] == 7 and margin[1] == pytest.approx(0.03)
    assert joint[2] == 4 and margin[2] == pytest.approx(0.2)
    assert margin[0] == pytest.approx(float(panda.limits.q_half_range.min()))


def test_diagnosis_orders_the_causes(panda: PandaModel) -> None:
    """Synthetic joint paths with one cause each are named by that cause."""
    t = np.arange(200) * 1e-3
    geometry = elbow_geometry(panda)
    base = np.tile(panda.q_home, (200, 1))
    quiet = np.zeros((200, 7))
    at_limit = base.copy()
    at_limit[:, 6] = np.linspace(2.0, panda.limits.q_max[6] - 0.06, 200)
    found = diagnose_unreachable(panda, t, at_limit, quiet, 150, 199)
    assert found.cause == "joint_limit" and found.joint == 7
    stretched = base.copy()
    stretched[:, 3] = np.linspace(-1.5, geometry.q4_extended + 0.01, 200)
    found = diagnose_unreachable(panda, t, stretched, quiet, 150, 199)
    assert found.cause == "fully_extended" and found.margin < FULL_EXTENSION_MARGIN_M * 1e3
    assert found.since_s is not None and found.since_s < t[199]
    # Shoulder upright (q2 = 0: joints 1 and 3 coaxial) and the wrist turned so that
    # sigma_min ~ 1.5e-3 m/rad, elbow bent (reach margin 277 mm), joints clear of limits.
    aligned = base.copy()
    aligned[:, 1] = 0.0
    aligned[:, 5] = np.linspace(2.5, 3.29, 200)
    found = diagnose_unreachable(panda, t, aligned, quiet, 150, 199)
    assert found.cause == "singular" and found.margin < 0.01
    fast = quiet.copy()
    fast[190:, 1] = panda.limits.qd_max[1]
    found = diagnose_unreachable(panda, t, base, fast, 150, 199)
    assert found.cause == "velocity_saturation" and found.joint == 2
    assert diagnose_unreachable(panda, t, base, quiet, 150, 199).cause == "out_of_reach"


def test_static_ik_round_trip(panda: PandaModel) -> None:
    """A pose made by forward kinematics of a known q is reached again from home."""
    rng = np.random.default_rng(3)
    for _ in range(5):
        q_goal = panda.q_home + rng.uniform(-0.3, 0.3, 7)
        goal = panda.blade_pose_world(q_goal)
        result = static_ik(panda, goal.translation, goal.rotation, panda.q_home,
                           max_iterations=200)
        assert result.reached(1e-6, 1e-5), (result.position_error, result.orientation_error)


def test_home_of_the_shipped_scene_is_resolved_again(panda: PandaModel) -> None:
    """Solving the home of robots/scene.toml gives back the shipped home's blade pose."""
    q = solve_home(panda, panda.scene)
    shipped = panda.blade_pose_world(panda.q_home)
    solved = panda.blade_pose_world(q)
    np.testing.assert_allclose(solved.translation, shipped.translation, atol=2e-4)


def _write_scene(path: Path, position: str = "[0.55, 0.0, 0.25]", extra: str = "",
                 home: bool = False) -> Path:
    text = (f"[phantom]\nposition = {position}\nsize = [0.12, 0.08, 0.01]\n{extra}"
            "[table]\nheight = 0.2\n")
    if home:
        text += "[home]\nq = [0.0, -0.4003, 0.0, -2.2957, 0.0, 1.8954, 0.7854]\n"
    path.write_text(text)
    return path


def test_yawed_scene_maps_phantom_and_world_both_ways(tmp_path: Path) -> None:
    config = load_scene_config(_write_scene(tmp_path / "s.toml", extra="yaw_deg = 30.0\n"))
    assert config.home_solved and config.phantom_yaw == pytest.approx(np.radians(30))
    points = np.random.default_rng(0).normal(size=(10, 3))
    world = config.transform_phantom_to_world(points)
    np.testing.assert_allclose(config.transform_world_to_phantom(world), points, atol=1e-12)
    # The phantom's x axis points along world (cos 30, sin 30, 0).
    np.testing.assert_allclose(config.rotate_phantom_to_world(np.array([1.0, 0, 0])),
                               [np.cos(np.radians(30)), np.sin(np.radians(30)), 0], atol=1e-12)
    rotation = euler_to_matrix(0.1, -0.5, 0.2)
    np.testing.assert_allclose(config.rotate_world_to_phantom(
        config.rotate_phantom_to_world(rotation)), rotation, atol=1e-12)
    # A solved home puts the blade above apex A in the turned phantom frame.
    panda = load_panda_in_scene(tmp_path / "s.toml")
    position, rotation_ph = panda.blade_pose_phantom(panda.q_home)
    np.testing.assert_allclose(position, [-0.0225, 0.0, 0.08], atol=1e-4)
    np.testing.assert_allclose(rotation_ph, euler_to_matrix(0.0, np.radians(-40.0), 0.0),
                               atol=1e-3)


def test_scene_written_reads_back(tmp_path: Path) -> None:
    config = load_scene_config(_write_scene(tmp_path / "s.toml", extra="yaw_deg = -12.5\n",
                                            home=True))
    (tmp_path / "back.toml").write_text(config.to_toml())
    back = load_scene_config(tmp_path / "back.toml")
    np.testing.assert_allclose(back.phantom_position, config.phantom_position)
    np.testing.assert_allclose(back.q_home, config.q_home, atol=1e-6)
    assert back.phantom_yaw == pytest.approx(config.phantom_yaw, abs=1e-6)
    assert not back.home_solved


@pytest.mark.parametrize(("content", "key"), [
    ("[phantom]\nposition = [0.5, 0.0]\nsize = [0.12, 0.08, 0.01]\n[table]\nheight = 0.2\n",
     "phantom.position"),
    ("[phantom]\nposition = [0.5, 0.0, 0.25]\nsize = [0.12, 0.08, 0.01]\nyaw = 3\n"
     "[table]\nheight = 0.2\n", "phantom.yaw"),
    ("[phantom]\nposition = [0.5, 0.0, 0.25]\nsize = [0.12, 0.08, 0.01]\n", "table.height"),
    ("[phantom]\nposition = [0.5, 0.0, 0.25]\nsize = [0.12, 0.08, -0.01]\n"
     "[table]\nheight = 0.2\n", "phantom.size"),
    ("[phantom]\nposition = [0.5, 0.0, 0.25]\nsize = [0.12, 0.08, 0.01]\nyaw_deg = 'x'\n"
     "[table]\nheight = 0.2\n", "phantom.yaw_deg"),
    ("[phantom]\nposition = [0.5, 0.0, 0.25]\nsize = [0.12, 0.08, 0.01]\n[table]\n"
     "height = 0.2\n[home]\nq = [0, 0, 0, 0, 0, 0, 0]\n", "home.q"),
    ("[phantom\n", "s.toml"),
])
def test_malformed_scene_names_file_and_key(tmp_path: Path, content: str, key: str) -> None:
    path = tmp_path / "s.toml"
    path.write_text(content)
    with pytest.raises(ConfigError) as raised:
        load_scene_config(path)
    message = str(raised.value)
    assert str(path) in message and key in message and "\n" not in message


def test_phantom_through_the_base_is_refused(panda: PandaModel, tmp_path: Path) -> None:
    config = load_scene_config(_write_scene(tmp_path / "s.toml", position="[0.1, 0.0, 0.25]"))
    with pytest.raises(ConfigError, match="base"):
        check_placement(panda, config)
    with pytest.raises(ConfigError, match=r"s\.toml.*phantom\.position.*base"):
        load_panda_in_scene(tmp_path / "s.toml")


def test_phantom_out_of_reach_is_refused(panda: PandaModel, tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="reach"):
        load_panda_in_scene(_write_scene(tmp_path / "s.toml", position="[1.3, 0.0, 0.25]"))

"""The registration fit (cutctl.fci.registration) and the rest test of a capture, without
a robot: round trips with known poses and noise, and the refusals."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cutctl.errors import InputError
from cutctl.fci.capture import REST_TOLERANCE_M, tip_at_rest
from cutctl.fci.registration import (
    RESIDUAL_MAX_M,
    TILT_MAX_DEG,
    design_marks,
    fit_yaw,
    kabsch,
    parse_mark,
    register_points,
)
from cutctl.robot.panda import load_panda_model


def _rz(yaw: float) -> np.ndarray:
    return Rotation.from_euler("z", yaw).as_matrix()


def _design(names: str = "ABCD") -> np.ndarray:
    marks = design_marks()
    return np.array([marks[n] for n in names])


def test_marks_follow_the_nominal_ellipse() -> None:
    from cutctl.skill.nominal import NominalExcision

    marks = design_marks()
    nominal = NominalExcision()
    assert marks["A"][0] == -nominal.semi_major and marks["B"][0] == nominal.semi_major
    assert marks["C"][1] == nominal.semi_minor and marks["D"][1] == -nominal.semi_minor
    assert all(point[2] == 0.0 for point in marks.values())  # on the top surface


def test_kabsch_recovers_random_rigid_poses() -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        design = rng.normal(scale=0.03, size=(rng.integers(3, 8), 3))
        rotation = Rotation.random(random_state=rng).as_matrix()
        translation = rng.normal(scale=0.5, size=3)
        fit = kabsch(design, design @ rotation.T + translation)
        np.testing.assert_allclose(fit.rotation, rotation, atol=1e-9)
        np.testing.assert_allclose(fit.translation, translation, atol=1e-9)
        assert fit.residual_rms < 1e-12
        assert np.isclose(np.linalg.det(fit.rotation), 1.0)


def test_kabsch_with_coplanar_marks_is_a_proper_rotation() -> None:
    # The default marks lie in z = 0: the SVD has a zero singular value, and the
    # reflection through the plane fits equally well; the fit must be the rotation.
    rng = np.random.default_rng(2)
    design = _design("ABC")
    for _ in range(20):
        rotation = Rotation.random(random_state=rng).as_matrix()
        fit = kabsch(design, design @ rotation.T)
        np.testing.assert_allclose(fit.rotation, rotation, atol=1e-9)


def test_noisy_round_trip_within_the_noise() -> None:
    # Level scenes with touching noise sigma = 0.2 mm per axis: the fit's pose error is of
    # the noise's order and the residual estimates it (RMS distance, 3 axes, 4 points: the
    # fit absorbs 4 of 12 degrees of freedom, E[rms^2] = 3 sigma^2 (12 - 4) / 12).
    rng = np.random.default_rng(3)
    sigma = 2e-4
    design = _design("ABCD")
    position_errors, yaw_errors, residuals = [], [], []
    for _ in range(200):
        yaw = rng.uniform(-np.pi, np.pi)
        origin = np.array([rng.uniform(0.3, 0.6), rng.uniform(-0.2, 0.2), rng.uniform(0.1, 0.3)])
        touched = design @ _rz(yaw).T + origin + rng.normal(scale=sigma, size=design.shape)
        fit = fit_yaw(design, touched)
        position_errors.append(np.linalg.norm(fit.origin - origin))
        yaw_errors.append(abs(np.angle(np.exp(1j * (fit.yaw - yaw)))))
        residuals.append(fit.residual_rms)
    # Origin: the centroid's error, sigma * sqrt(3 / 4) per trial on average.
    assert np.sqrt(np.mean(np.square(position_errors))) == pytest.approx(
        sigma * np.sqrt(3 / 4), rel=0.2)
    # Yaw: RMS error sigma / sqrt(sum of the squared planar radii about the centroid).
    radius = np.sqrt(np.sum((design[:, :2] - design[:, :2].mean(axis=0)) ** 2))
    assert np.sqrt(np.mean(np.square(yaw_errors))) == pytest.approx(sigma / radius, rel=0.2)
    assert np.sqrt(np.mean(np.square(residuals))) == pytest.approx(
        sigma * np.sqrt(3 * 8 / 12), rel=0.15)


def test_registration_accepts_a_small_tilt_and_reports_it() -> None:
    design = _design("ABCD")
    tilt = Rotation.from_euler("y", 0.5, degrees=True).as_matrix()
    rotation = _rz(0.3) @ tilt
    origin = np.array([0.5, 0.1, 0.25])
    result = register_points("ABCD", design, design @ rotation.T + origin)
    assert result.rigid.tilt_deg == pytest.approx(0.5, abs=1e-6)
    assert result.rigid.residual_rms < 1e-12
    assert np.degrees(result.scene.yaw) == pytest.approx(np.degrees(0.3), abs=0.01)
    # Level: the apices sit 22.5 mm * sin(0.5 deg) = 0.2 mm off the level plane.
    assert result.scene.residual_rms == pytest.approx(
        0.0225 * np.sin(np.radians(0.5)) * np.sqrt(2 / 4), rel=0.05)


@pytest.mark.parametrize("names", ["AB", "ABO"])
def test_collinear_or_too_few_marks_are_refused(names: str) -> None:
    design = _design(names)
    with pytest.raises(InputError, match=r"collinear|at least 3"):
        register_points(names, design, design + 0.5)


def test_collinear_touches_are_refused() -> None:
    design = _design("ABC")
    touched = np.array([[0.5, 0.0, 0.2], [0.55, 0.0, 0.2], [0.525, 0.0002, 0.2]])
    with pytest.raises(InputError, match="touched points are collinear"):
        register_points("ABC", design, touched)


def test_mirrored_marks_tilt_and_residual_are_refused() -> None:
    design = _design("ABCD")
    origin = np.array([0.5, 0.0, 0.25])
    mirrored = design * np.array([1.0, -1.0, 1.0])  # C and D swapped: z comes out down
    with pytest.raises(InputError, match="points down"):
        register_points("ABCD", design, mirrored + origin)
    tilted = Rotation.from_euler("x", TILT_MAX_DEG + 1.0, degrees=True).as_matrix()
    with pytest.raises(InputError, match="tilted"):
        register_points("ABCD", design, design @ tilted.T + origin)
    bumped = design + origin
    bumped[1, 0] += 5 * RESIDUAL_MAX_M  # B 5 mm too far along the axis: a stretch
    with pytest.raises(InputError, match=r"residual .* worst mark B"):
        register_points("ABCD", design, bumped)


def test_parse_mark() -> None:
    assert parse_mark("a")[0] == "A"
    name, point = parse_mark("30,-20")
    np.testing.assert_allclose(point, [0.03, -0.02, 0.0])
    assert "30" in name
    for bad in ("Z", "1,2,3", "x,1", "nan,1"):
        with pytest.raises(InputError):
            parse_mark(bad)


def test_capture_rest_window() -> None:
    panda = load_panda_model()
    rng = np.random.default_rng(4)
    q = panda.q_home + rng.normal(scale=1e-6, size=(200, 7))
    capture = tip_at_rest(panda, q, np.zeros((200, 7)))
    np.testing.assert_allclose(capture.tip, panda.blade_pose_world(q.mean(axis=0)).translation)
    assert capture.spread < REST_TOLERANCE_M and capture.samples == 200
    moving = panda.q_home + np.outer(np.linspace(0.0, 1e-3, 200), np.ones(7))
    with pytest.raises(InputError, match="moved"):
        tip_at_rest(panda, moving, np.zeros((200, 7)))
    chatter = np.tile([[0.08], [-0.08]], (100, 7))  # a held joint's alternating speed
    assert tip_at_rest(panda, q, chatter).max_speed == pytest.approx(0.08)
    with pytest.raises(InputError, match="only 3"):
        tip_at_rest(panda, q[:3], np.zeros((3, 7)))

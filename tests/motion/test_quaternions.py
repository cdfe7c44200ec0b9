"""cutctl.spatial's quaternion operations (those the motion layer uses) against scipy's
Rotation (signs included) and their algebra."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cutctl.spatial import (
    compose_quaternions,
    conjugate_quaternion,
    quaternion_to_matrix,
    quaternion_to_rotvec,
    relative_rotvec,
    rotvec_to_quaternion,
)


def _quaternions(rng: np.random.Generator, n: int) -> np.ndarray:
    """n random unit quaternions (w, x, y, z), both signs of w."""
    return Rotation.random(n, rng=rng).as_quat(scalar_first=True) * rng.choice([-1, 1], (n, 1))


def _rotation_vectors(rng: np.random.Generator, n: int) -> np.ndarray:
    """Rotation vectors with angles from 1e-9 rad to just under pi (both series ranges)."""
    axes = rng.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    return axes * np.concatenate([np.geomspace(1e-9, 1e-2, n // 2),
                                  rng.uniform(1e-2, np.pi - 1e-6, n - n // 2)])[:, None]


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(2024)


def test_product_equals_scipy_composition(rng: np.random.Generator) -> None:
    p, q = _quaternions(rng, 200), _quaternions(rng, 200)
    expected = (Rotation.from_quat(p, scalar_first=True)
                * Rotation.from_quat(q, scalar_first=True)).as_quat(scalar_first=True)
    np.testing.assert_allclose(compose_quaternions(p, q), expected, rtol=0, atol=1e-15)


def test_rotation_vectors_equal_scipy(rng: np.random.Generator) -> None:
    v = _rotation_vectors(rng, 200)
    q = rotvec_to_quaternion(v)
    np.testing.assert_allclose(q, Rotation.from_rotvec(v).as_quat(scalar_first=True),
                               rtol=0, atol=1e-15)
    unit = _quaternions(rng, 200)
    np.testing.assert_allclose(quaternion_to_rotvec(unit),
                               Rotation.from_quat(unit, scalar_first=True).as_rotvec(),
                               rtol=0, atol=1e-14)
    np.testing.assert_allclose(quaternion_to_rotvec(q), v, rtol=1e-12, atol=1e-20)


def test_products_compose_the_rotations(rng: np.random.Generator) -> None:
    p, q = _quaternions(rng, 100), _quaternions(rng, 100)
    matrices = quaternion_to_matrix(p)
    np.testing.assert_allclose(quaternion_to_matrix(compose_quaternions(p, q)),
                               matrices @ quaternion_to_matrix(q), rtol=0, atol=1e-14)
    identity = quaternion_to_matrix(compose_quaternions(p, conjugate_quaternion(p)))
    np.testing.assert_allclose(identity, np.broadcast_to(np.eye(3), identity.shape), atol=1e-15)


def test_exp_is_the_rotation_about_the_vector(rng: np.random.Generator) -> None:
    """R(exp(v)) v = v and R(exp(v)) u = u cos θ + (k × u) sin θ for u ⊥ k."""
    v = _rotation_vectors(rng, 50)[25:]  # the larger angles
    angle = np.linalg.norm(v, axis=1, keepdims=True)
    k = v / angle
    u = np.cross(k, rng.normal(size=k.shape))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    matrices = quaternion_to_matrix(rotvec_to_quaternion(v))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", matrices, v), v, atol=1e-14)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", matrices, u),
                               u * np.cos(angle) + np.cross(k, u) * np.sin(angle), atol=1e-14)


@pytest.mark.parametrize("frame", ["space", "body"])
def test_relative_rotation_vector_equals_scipy(rng: np.random.Generator, frame: str) -> None:
    """log(b a*) (space) and log(a* b) (body) against scipy's b a⁻¹ and a⁻¹ b, tiny to ~π."""
    start = _quaternions(rng, 200)
    steps = _rotation_vectors(rng, 200)
    start_rotation = Rotation.from_quat(start, scalar_first=True)
    step = Rotation.from_rotvec(steps)
    end_rotation = step * start_rotation if frame == "space" else start_rotation * step
    end = end_rotation.as_quat(scalar_first=True) * rng.choice([-1, 1], (200, 1))
    got = relative_rotvec(start, end, frame)  # type: ignore[arg-type]
    expected = (end_rotation * start_rotation.inv() if frame == "space"
                else start_rotation.inv() * end_rotation).as_rotvec()
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-14)
    np.testing.assert_allclose(got, steps, rtol=1e-9, atol=1e-15)  # the step it was built from
    # The composition it stands for: R_end = exp(v) R_start, or R_start exp(v).
    turn = quaternion_to_matrix(rotvec_to_quaternion(got))
    start_matrix = quaternion_to_matrix(start)
    rebuilt = turn @ start_matrix if frame == "space" else start_matrix @ turn
    np.testing.assert_allclose(rebuilt, quaternion_to_matrix(end), rtol=0, atol=1e-14)
    with pytest.raises(ValueError, match="frame"):
        relative_rotvec(start, end, "world")  # type: ignore[arg-type]


def test_raw_product_is_the_composition_scaled_by_the_norms(rng: np.random.Generator) -> None:
    from cutctl.spatial import quaternion_product

    p, q = rng.normal(size=(100, 4)), rng.normal(size=(100, 4))
    product = quaternion_product(p, q)
    np.testing.assert_allclose(np.linalg.norm(product, axis=1),
                               np.linalg.norm(p, axis=1) * np.linalg.norm(q, axis=1),
                               rtol=1e-14)
    np.testing.assert_allclose(quaternion_to_matrix(product),
                               quaternion_to_matrix(p) @ quaternion_to_matrix(q), atol=1e-14)
    # multiply = the normalised product, against scipy's composition (independent of ours).
    from scipy.spatial.transform import Rotation

    expected = (Rotation.from_quat(p, scalar_first=True)
                * Rotation.from_quat(q, scalar_first=True)).as_quat(scalar_first=True)
    composed = compose_quaternions(p, q)
    sign = np.where(np.sum(composed * expected, axis=1) < 0.0, -1.0, 1.0)[:, None]
    np.testing.assert_allclose(composed, sign * expected, rtol=0, atol=1e-14)


def test_small_angle_split_and_series_at_both_thresholds() -> None:
    """The mask is θ > θ₀; at and below each threshold the series equal the exact ratios
    (mpmath, 50 digits) to rounding: each threshold suits its series' order."""
    import mpmath

    from cutctl.motion.splines import _SMALL_ANGLE, _rate_coefficients
    from cutctl.spatial import ROTVEC_SERIES_ANGLE, split_small_angle

    angle = np.array([0.0, 0.5e-3, 1e-3, np.nextafter(1e-3, 1.0), 2.0])
    large, safe = split_small_angle(angle, 1e-3)
    np.testing.assert_array_equal(large, [False, False, False, True, True])
    np.testing.assert_array_equal(safe, [1.0, 1.0, 1.0, angle[3], 2.0])
    mpmath.mp.dps = 50
    for theta in (ROTVEC_SERIES_ANGLE, 0.3 * ROTVEC_SERIES_ANGLE):
        v = np.array([theta, 0.0, 0.0])
        q = rotvec_to_quaternion(v)
        half = mpmath.mpf(theta) / 2
        assert abs(q[1] - float(mpmath.sin(half))) <= 1e-16 * abs(q[1])
        rotvec = quaternion_to_rotvec(np.array([float(mpmath.cos(half)),
                                                 float(mpmath.sin(half)), 0.0, 0.0]))
        assert abs(rotvec[0] - theta) <= 4e-16 * theta
    for theta in (_SMALL_ANGLE, 0.3 * _SMALL_ANGLE):
        t = mpmath.mpf(theta)
        k1, k2, k1_dash, k2_dash = _rate_coefficients(np.array([theta]))
        assert abs(k1[0] - float((1 - mpmath.cos(t)) / t ** 2)) <= 2e-16
        assert abs(k2[0] - float((t - mpmath.sin(t)) / t ** 3)) <= 2e-16
        exact = (2 * (1 - mpmath.cos(t)) - t * mpmath.sin(t)) / t ** 4
        assert abs(k1_dash[0] - float(exact)) <= 2e-16
        # k₂' keeps scipy RotationSpline's θ²/12604 (the series' own is θ²/1260): ~7e-12
        # at 1e-4 rad, so that the two splines agree to rounding.
        exact = (3 * mpmath.sin(t) - 2 * t - t * mpmath.cos(t)) / t ** 5
        assert abs(k2_dash[0] - float(exact)) <= 1e-11

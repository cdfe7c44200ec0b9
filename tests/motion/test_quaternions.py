"""cutctl.motion.quaternions against scipy's Rotation (signs included) and its algebra."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cutctl.motion import quaternions
from cutctl.spatial import quaternion_to_matrix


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
    np.testing.assert_allclose(quaternions.multiply(p, q), expected, rtol=0, atol=1e-15)


def test_rotation_vectors_equal_scipy(rng: np.random.Generator) -> None:
    v = _rotation_vectors(rng, 200)
    q = quaternions.from_rotvec(v)
    np.testing.assert_allclose(q, Rotation.from_rotvec(v).as_quat(scalar_first=True),
                               rtol=0, atol=1e-15)
    unit = _quaternions(rng, 200)
    np.testing.assert_allclose(quaternions.to_rotvec(unit),
                               Rotation.from_quat(unit, scalar_first=True).as_rotvec(),
                               rtol=0, atol=1e-14)
    np.testing.assert_allclose(quaternions.to_rotvec(q), v, rtol=1e-12, atol=1e-20)


def test_products_compose_the_rotations(rng: np.random.Generator) -> None:
    p, q = _quaternions(rng, 100), _quaternions(rng, 100)
    matrices = quaternion_to_matrix(p)
    np.testing.assert_allclose(quaternion_to_matrix(quaternions.multiply(p, q)),
                               matrices @ quaternion_to_matrix(q), rtol=0, atol=1e-14)
    identity = quaternion_to_matrix(quaternions.multiply(p, quaternions.conjugate(p)))
    np.testing.assert_allclose(identity, np.broadcast_to(np.eye(3), identity.shape), atol=1e-15)


def test_exp_is_the_rotation_about_the_vector(rng: np.random.Generator) -> None:
    """R(exp(v)) v = v and R(exp(v)) u = u cos θ + (k × u) sin θ for u ⊥ k."""
    v = _rotation_vectors(rng, 50)[25:]  # the larger angles
    angle = np.linalg.norm(v, axis=1, keepdims=True)
    k = v / angle
    u = np.cross(k, rng.normal(size=k.shape))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    matrices = quaternion_to_matrix(quaternions.from_rotvec(v))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", matrices, v), v, atol=1e-14)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", matrices, u),
                               u * np.cos(angle) + np.cross(k, u) * np.sin(angle), atol=1e-14)

"""Rotation conventions of DESIGN.md: R = Rz(yaw) Ry(pitch) Rx(roll), quaternions wxyz."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from cutctl.spatial import (
    euler_to_matrix,
    euler_to_quaternion,
    matrix_to_euler,
    quaternion_angle_between,
    quaternion_to_matrix,
    rotation_angle_between,
)

angle = st.floats(-3.0, 3.0)


def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


@settings(max_examples=200, deadline=None)
@given(roll=angle, pitch=st.floats(-1.5, 1.5), yaw=angle)
def test_euler_convention_and_round_trip(roll: float, pitch: float, yaw: float) -> None:
    rotation = euler_to_matrix(roll, pitch, yaw)
    np.testing.assert_allclose(rotation, _rz(yaw) @ _ry(pitch) @ _rx(roll), atol=1e-12)
    back = matrix_to_euler(rotation)
    np.testing.assert_allclose(euler_to_matrix(*back), rotation, atol=1e-12)
    quaternion = euler_to_quaternion(roll, pitch, yaw)
    assert abs(np.linalg.norm(quaternion) - 1.0) < 1e-12 and quaternion[0] >= 0.0
    np.testing.assert_allclose(quaternion_to_matrix(quaternion), rotation, atol=1e-12)


def test_negative_pitch_leans_the_blade_back() -> None:
    """Blade z (towards the handle) gets a -x component for pitch < 0 (handle trailing)."""
    z_axis = euler_to_matrix(0.0, np.radians(-40.0), 0.0)[:, 2]
    assert z_axis[0] < 0.0 and z_axis[2] > 0.0


@settings(max_examples=200, deadline=None)
@given(a=st.tuples(angle, angle, angle), b=st.tuples(angle, angle, angle))
def test_quaternion_angle_matches_matrix_angle(a: tuple, b: tuple) -> None:  # type: ignore[type-arg]
    qa, qb = euler_to_quaternion(*a), euler_to_quaternion(*b)
    expected = rotation_angle_between(quaternion_to_matrix(qa), quaternion_to_matrix(qb))
    assert abs(quaternion_angle_between(qa, qb) - expected) < 1e-9
    assert abs(quaternion_angle_between(qa, -qb) - expected) < 1e-9  # sign-invariant


def test_tiny_angles_are_resolved() -> None:
    q = euler_to_quaternion(0.1, -0.7, 0.3)
    for tiny in (1e-6, 1e-9, 1e-12):
        turned = euler_to_quaternion(0.1 + tiny, -0.7, 0.3)
        assert abs(quaternion_angle_between(q, turned) - tiny) < 1e-3 * tiny + 1e-15


def test_conversions_equal_scipy_rotation() -> None:
    """The numpy conversions against scipy's Rotation on random rotations, to rounding."""
    from scipy.spatial.transform import Rotation

    from cutctl.spatial import matrix_to_quaternion

    rng = np.random.default_rng(7)
    raw = rng.normal(size=(500, 4))  # not normalised: both normalise
    raw[:5] = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [-1, 0, 0, 0]]
    matrices = Rotation.from_quat(raw, scalar_first=True).as_matrix()
    np.testing.assert_allclose(quaternion_to_matrix(raw), matrices, rtol=0, atol=2e-15)
    expected = Rotation.from_matrix(matrices).as_quat(scalar_first=True)
    expected *= np.where(expected[:, :1] < 0.0, -1.0, 1.0)
    np.testing.assert_allclose(matrix_to_quaternion(matrices), expected, rtol=0, atol=2e-15)
    # Every branch of Shepperd's choice occurs (trace, and each diagonal element largest).
    decision = np.stack([matrices[:, 0, 0], matrices[:, 1, 1], matrices[:, 2, 2],
                         np.trace(matrices, axis1=1, axis2=2)], axis=1)
    assert set(np.argmax(decision, axis=1)) == {0, 1, 2, 3}
    # Not quite orthogonal: projected to the nearest rotation first, as scipy does.
    skewed = matrices[:20] + 1e-7 * rng.normal(size=(20, 3, 3))
    reference = Rotation.from_matrix(skewed).as_quat(scalar_first=True)
    reference *= np.where(reference[:, :1] < 0.0, -1.0, 1.0)
    np.testing.assert_allclose(matrix_to_quaternion(skewed), reference, rtol=0, atol=1e-12)
    angles = np.column_stack([rng.uniform(-3, 3, 500), rng.uniform(-1.55, 1.55, 500),
                              rng.uniform(-3, 3, 500)])
    euler = Rotation.from_euler("xyz", angles).as_matrix()
    np.testing.assert_allclose(euler_to_matrix(*angles.T), euler, rtol=0, atol=2e-15)
    np.testing.assert_allclose(np.column_stack(matrix_to_euler(euler)),
                               Rotation.from_matrix(euler).as_euler("xyz"), rtol=0, atol=1e-13)


def test_gimbal_lock_and_bad_matrices() -> None:
    import pytest

    from cutctl.spatial import matrix_to_quaternion

    locked = euler_to_matrix(0.0, np.pi / 2, 0.7)
    roll, pitch, yaw = matrix_to_euler(locked)
    assert roll == 0.0 and abs(pitch - np.pi / 2) < 1e-12
    np.testing.assert_allclose(euler_to_matrix(roll, pitch, yaw), locked, atol=1e-12)
    with pytest.raises(ValueError, match="determinant"):
        matrix_to_quaternion(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ValueError, match="3, 3"):
        matrix_to_quaternion(np.eye(4))


def test_skew_is_the_cross_product_for_one_vector_and_a_stack() -> None:
    from cutctl.spatial import skew

    rng = np.random.default_rng(3)
    v, u = rng.normal(size=(20, 3)), rng.normal(size=(20, 3))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", skew(v), u), np.cross(v, u),
                               rtol=0, atol=1e-15)
    assert skew(v[0]).shape == (3, 3)
    np.testing.assert_array_equal(skew(v[0]), skew(v)[0])

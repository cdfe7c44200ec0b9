"""Unit quaternions q = (w, x, y, z) in numpy: products and rotation vectors.

The operations the motion layer needs, vectorised over leading axes, so that it needs
no ``scipy.spatial.transform`` (whose import loads all of ``scipy.spatial``: k-d trees,
qhull, ``scipy.sparse``). Matrices are :func:`cutctl.spatial.quaternion_to_matrix`'s.
Each agrees with the
corresponding ``scipy.spatial.transform.Rotation`` operation to rounding
(tests/motion/test_quaternions.py), signs included: a product is normalised as scipy
normalises it, and :func:`to_rotvec` takes the representative with w >= 0.

    p ⊗ q = (p_w q_w − p_v·q_v,  p_w q_v + q_w p_v + p_v × q_v),
    exp(v) = (cos(θ/2), sin(θ/2) v/θ),  θ = |v| [rad],
    log(q) = θ v/|v| with θ = 2 atan2(|q_v|, q_w) ∈ [0, π] (q_w >= 0 first).

Below θ = 1e-3 rad the ratios sin(θ/2)/θ and θ/sin(θ/2) are their Taylor series.
"""

from __future__ import annotations

import numpy as np

from cutctl.spatial import FloatArray

_SERIES_ANGLE = 1e-3  # [rad]


def normalize(quaternion: FloatArray) -> FloatArray:
    """(…, 4) quaternions scaled to unit norm."""
    q = np.asarray(quaternion, dtype=np.float64)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def conjugate(quaternion: FloatArray) -> FloatArray:
    """(…, 4) q* = (w, −x, −y, −z): the inverse rotation of a unit q."""
    q = np.array(quaternion, dtype=np.float64, copy=True)
    q[..., 1:] = -q[..., 1:]
    return q


def multiply(p: FloatArray, q: FloatArray) -> FloatArray:
    """(…, 4) p ⊗ q, normalised (the rotation R_p R_q); broadcasts."""
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    pw, pv = p[..., :1], p[..., 1:]
    qw, qv = q[..., :1], q[..., 1:]
    w = pw * qw - np.sum(pv * qv, axis=-1, keepdims=True)
    v = pw * qv + qw * pv + np.cross(pv, qv)
    return normalize(np.concatenate([w, v], axis=-1))


def from_rotvec(rotvec: FloatArray) -> FloatArray:
    """(…, 4) exp(v) of (…, 3) rotation vectors [rad]."""
    v = np.asarray(rotvec, dtype=np.float64)
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    small = angle <= _SERIES_ANGLE
    safe = np.where(small, 1.0, angle)
    scale = np.where(small, 0.5 - angle ** 2 / 48.0 + angle ** 4 / 3840.0,
                     np.sin(0.5 * safe) / safe)
    return np.concatenate([np.cos(0.5 * angle), scale * v], axis=-1)


def to_rotvec(quaternion: FloatArray) -> FloatArray:
    """(…, 3) log(q) [rad] of (…, 4) unit quaternions, angle in [0, π]."""
    q = np.asarray(quaternion, dtype=np.float64)
    q = np.where(q[..., :1] < 0.0, -q, q)
    vector_norm = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(vector_norm, q[..., :1])
    small = angle <= _SERIES_ANGLE
    safe = np.where(small, 1.0, angle)
    scale = np.where(small, 2.0 + angle ** 2 / 12.0 + 7.0 * angle ** 4 / 2880.0,
                     safe / np.sin(0.5 * safe))
    return np.asarray(scale * q[..., 1:], dtype=np.float64)

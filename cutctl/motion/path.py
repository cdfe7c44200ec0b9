"""Geometric pose paths p(s), R(s) and their derivatives with respect to s.

Two kinds of path, evaluated the same way (:class:`PathSample`):

* :class:`SplinePath` through the samples of a :class:`~cutctl.trajectory.Trajectory`,
  parameterised by the trajectory's own time, s = t [s], so that ds/dt = 1
  reproduces its nominal timing. Position: C2 cubic spline (not-a-knot).
  Orientation: cubic in the rotation vector per interval with continuous angular rate
  and acceleration (the construction of scipy's ``RotationSpline``). Both are the numpy
  splines of :mod:`cutctl.motion.splines`, the rotations :mod:`cutctl.spatial`
  (no ``scipy.interpolate`` or ``scipy.spatial`` imported by this module).
* :class:`LinearPath`, a straight segment between two poses for approach and
  retract, s = u ∈ [0, 1]: p(u) = p0 + u (p1 − p0), R(u) = exp(u [θk]×) R0
  (slerp, rotating about a fixed axis of the phantom frame).

Derivatives are with respect to s. The time derivatives along s(t) follow by the
chain rule (ṡ = ds/dt, s̈, s⃛):

    v = p' ṡ,   a = p'' ṡ² + p' s̈,   j = p''' ṡ³ + 3 p'' ṡ s̈ + p' s⃛,

and the same for the angular rate with w(s) = ω/ṡ (phantom frame) in place of p':
ω = w ṡ, α = w' ṡ² + w s̈, ω̈ = w'' ṡ³ + 3 w' ṡ s̈ + w s⃛.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np

from cutctl.errors import InputError
from cutctl.motion.splines import RotationCubic, not_a_knot_spline
from cutctl.spatial import (
    FloatArray,
    compose_quaternions,
    normalize_quaternion,
    quaternion_to_matrix,
    relative_rotvec,
    rotvec_to_quaternion,
)
from cutctl.trajectory import Trajectory

# Step of the central difference giving d²w/ds² of the rotation spline [s].
_ROTATION_JERK_STEP = 1e-5


class PathSample(NamedTuple):
    """A path evaluated at n values of its parameter s (phantom frame).

    Attributes:
        s: (n,) path parameter.
        position: (n, 3) p(s) [m].
        quaternion: (n, 4) orientation (w, x, y, z).
        dp_ds: (n, 3) p'(s) [m per unit s].
        d2p_ds2: (n, 3) p''(s).
        d3p_ds3: (n, 3) p'''(s); zeros unless evaluated with ``order >= 3``.
        omega_s: (n, 3) w(s): angular rate per unit s, phantom frame [rad per unit s].
        domega_ds: (n, 3) w'(s).
        d2omega_ds2: (n, 3) w''(s); zeros unless evaluated with ``order >= 3``.
    """

    s: FloatArray
    position: FloatArray
    quaternion: FloatArray
    dp_ds: FloatArray
    d2p_ds2: FloatArray
    d3p_ds3: FloatArray
    omega_s: FloatArray
    domega_ds: FloatArray
    d2omega_ds2: FloatArray


class PosePath(Protocol):
    """A pose path over s ∈ [0, s_end]."""

    @property
    def s_end(self) -> float:
        """Last value of the path parameter (the first is 0)."""
        ...

    def evaluate(self, s: FloatArray, order: int = 2) -> PathSample:
        """Pose and derivatives up to ``order`` (2 or 3) at the parameters ``s``."""
        ...


class SplinePath:
    """C2 pose spline through trajectory samples, s = the trajectory's time [s].

    Args:
        t: (N,) sample times [s], strictly increasing, t[0] = 0, N >= 2.
        position: (N, 3) blade tip positions [m].
        quaternion: (N, 4) orientations (w, x, y, z), unit norm.
    """

    def __init__(self, t: FloatArray, position: FloatArray, quaternion: FloatArray) -> None:
        t = np.asarray(t, dtype=np.float64)
        if t.ndim != 1 or t.shape[0] < 2 or not np.all(np.diff(t) > 0.0):
            raise InputError("SplinePath: t must be (N,) strictly increasing with N >= 2")
        self._t = t
        self._position = not_a_knot_spline(t, np.asarray(position, dtype=np.float64))
        self._rotation = RotationCubic(t, np.asarray(quaternion, dtype=np.float64))

    @classmethod
    def from_trajectory(cls, trajectory: Trajectory) -> SplinePath:
        """Spline through every sample of ``trajectory``."""
        return cls(trajectory.t, trajectory.position, trajectory.quaternion)

    @property
    def s_end(self) -> float:
        """Duration of the trajectory, the last value of s [s]."""
        return float(self._t[-1])

    @property
    def knots(self) -> FloatArray:
        """(N,) the trajectory's sample times, the spline's knots [s]."""
        return self._t

    def evaluate(self, s: FloatArray, order: int = 2) -> PathSample:
        """Evaluate the pose and its s-derivatives (vectorised).

        The angular quantities come from the spline's body-frame rate ω_b(s)
        and its derivative ω_b'(s), rotated into the phantom frame:
        w = R ω_b, w' = R ω_b', w'' = R (ω_b'' + ω_b × ω_b') (ω_b'' by a
        central difference of ω_b', step 1e-5 s).

        Args:
            s: (n,) path parameters in [0, s_end] (clipped into it).
            order: 2, or 3 for the third derivatives as well.
        """
        s = np.clip(np.atleast_1d(np.asarray(s, dtype=np.float64)), 0.0, self.s_end)
        # Body-frame angular rate [rad/s] and acceleration [rad/s^2].
        quaternion, omega_body, domega_body = self._rotation.evaluate(s)
        matrices = quaternion_to_matrix(quaternion)
        position = self._position.derivatives(s, 3 if order >= 3 else 2)
        zeros = np.zeros((s.shape[0], 3))
        d3p = zeros
        d2omega = zeros
        if order >= 3:
            d3p = position[3]
            s_hi = np.minimum(s + _ROTATION_JERK_STEP, self.s_end)
            s_lo = np.maximum(s - _ROTATION_JERK_STEP, 0.0)
            n = s.shape[0]  # both ends of the difference in one evaluation
            ends = self._rotation.angular_acceleration(np.concatenate([s_hi, s_lo]))
            d2omega_body = (ends[:n] - ends[n:]) / (s_hi - s_lo)[:, None]
            d2omega = np.einsum("nij,nj->ni", matrices,
                                d2omega_body + np.cross(omega_body, domega_body))
        return PathSample(
            s=s,
            position=position[0],
            quaternion=quaternion,
            dp_ds=position[1],
            d2p_ds2=position[2],
            d3p_ds3=d3p,
            omega_s=np.einsum("nij,nj->ni", matrices, omega_body),
            domega_ds=np.einsum("nij,nj->ni", matrices, domega_body),
            d2omega_ds2=d2omega,
        )


class LinearPath:
    """Straight segment between two poses, s = u ∈ [0, 1].

    Position moves linearly; orientation rotates about the fixed phantom-frame
    axis k by the angle θ ∈ [0, π] of R1 R0ᵀ (shortest rotation), uniformly in u.

    Args:
        start_position: (3,) p0 [m].
        start_quaternion: (4,) q0 (w, x, y, z).
        end_position: (3,) p1 [m].
        end_quaternion: (4,) q1 (w, x, y, z).
    """

    def __init__(self, start_position: FloatArray, start_quaternion: FloatArray,
                 end_position: FloatArray, end_quaternion: FloatArray) -> None:
        self.start_position = np.asarray(start_position, dtype=np.float64).reshape(3)
        self.end_position = np.asarray(end_position, dtype=np.float64).reshape(3)
        self._start_quaternion = normalize_quaternion(np.asarray(start_quaternion,
                                                                  np.float64).reshape(4))
        end = normalize_quaternion(np.asarray(end_quaternion, np.float64).reshape(4))
        self.displacement = self.end_position - self.start_position  # [m]
        self.rotation_vector = relative_rotvec(  # [rad]
            self._start_quaternion, end, "space")

    @property
    def s_end(self) -> float:
        """1: the segment is parameterised by u ∈ [0, 1]."""
        return 1.0

    @property
    def length(self) -> float:
        """Distance between the end points [m]."""
        return float(np.linalg.norm(self.displacement))

    @property
    def angle(self) -> float:
        """Rotation angle between the end orientations [rad]."""
        return float(np.linalg.norm(self.rotation_vector))

    def evaluate(self, s: FloatArray, order: int = 2) -> PathSample:
        """Pose and derivatives at u = ``s`` (clipped into [0, 1]); ``order`` is ignored."""
        u = np.clip(np.atleast_1d(np.asarray(s, dtype=np.float64)), 0.0, 1.0)
        n = u.shape[0]
        quaternion = compose_quaternions(
            rotvec_to_quaternion(u[:, None] * self.rotation_vector), self._start_quaternion)
        zeros = np.zeros((n, 3))
        return PathSample(
            s=u,
            position=self.start_position + u[:, None] * self.displacement,
            quaternion=quaternion,
            dp_ds=np.tile(self.displacement, (n, 1)),
            d2p_ds2=zeros,
            d3p_ds3=zeros,
            omega_s=np.tile(self.rotation_vector, (n, 1)),
            domega_ds=zeros,
            d2omega_ds2=zeros,
        )

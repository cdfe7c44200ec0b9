"""Cubic splines in numpy: positions (not-a-knot) and rotations (continuous ω and ω̇).

Numpy only, so that a command that times a path imports no ``scipy.interpolate`` (which
loads ``scipy.optimize``, ``scipy.sparse`` ...: a quarter of a second at start-up). The
two splines are the ones ``scipy.interpolate.CubicSpline`` (default ``bc_type``) and
``scipy.spatial.transform.RotationSpline`` build, the same conditions and the same
iteration, so they agree with them to rounding (tests/motion/test_splines.py).

**Position**, :func:`not_a_knot_spline`: on [t_i, t_{i+1}], h_i = t_{i+1} − t_i, the cubic
Hermite piece through (y_i, m_i) and (y_{i+1}, m_{i+1}) with δ_i = (y_{i+1} − y_i)/h_i:

    y(t) = y_i + m_i x + c_i x² + d_i x³,  x = t − t_i,
    c_i = (3 δ_i − 2 m_i − m_{i+1}) / h_i,   d_i = (m_i + m_{i+1} − 2 δ_i) / h_i².

C2 at the interior knots gives the tridiagonal system
h_i m_{i−1} + 2 (h_{i−1} + h_i) m_i + h_{i−1} m_{i+1} = 3 (h_i δ_{i−1} + h_{i−1} δ_i);
not-a-knot (y''' continuous at t_1 and t_{N−2}) closes it with
h_1 m_0 + (t_2 − t_0) m_1 = ((h_0 + 2 (t_2 − t_0)) h_1 δ_0 + h_0² δ_1) / (t_2 − t_0) and its
mirror. N = 2: the straight line; N = 3: the parabola through the three points.

**Rotation**, :class:`RotationCubic`: R(t) = R_i exp([r_i(t)]×) on [t_i, t_{i+1}], r_i a
cubic rotation vector (body frame of R_i) with r_i(t_i) = 0, r_i(t_{i+1}) = ρ_i =
log(R_iᵀ R_{i+1}). With the body angular rate ω = B(r) ṙ,

    B(r) = I − k₁ [r]× + k₂ [r]×²,  k₁ = (1 − cos θ)/θ²,  k₂ = (θ − sin θ)/θ³,  θ = |r|,
    B⁻¹(r) = I + ½ [r]× + k [r]×²,  k = (1 − (θ/2) cot(θ/2))/θ²,

and ω̇ = B(r) r̈ + ν(r, ṙ), ν the part quadratic in ṙ (:func:`_rate_quadratic_term`).
Evaluation applies B as B v = v − k₁ r × v + k₂ r × (r × v) (:func:`_rate_and_acceleration`),
without forming the (n, 3, 3) matrices (:func:`rate_matrix` serves the knot system); k₁,
k₂ and the derivatives ν needs come from one place (:func:`_rate_coefficients`).
Each piece is the cubic Hermite interpolant of r from (0, ṙ = ω_i) at t_i to
(ρ_i, ṙ = B⁻¹(ρ_i) ω_{i+1}) at t_{i+1} (B(0) = I). Continuity of ω̇ at the interior knots is
a block-tridiagonal system in ω_1 … ω_{N−2} whose right side holds ν: it is solved by
fixed-point iteration (at most 10 solves, until every component moves by less than
1e-9 (1 + |ω|)), with ω_0 = ρ_0/h_0 and ω_{N−1} = ρ_{N−2}/h_{N−2}. The linear solves are
block cyclic reduction (:func:`solve_block_tridiagonal`) without pivoting: the rotation
system is block diagonally dominant (diagonal 4 (1/h_{i−1} + 1/h_i), off-diagonal blocks
2/h · (I + O(θ))), and so is the position system once its first (last) row is eliminated
(the pivot left in row 1 is h_0 + h_1 against an off-diagonal h_0).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from cutctl.spatial import (
    FloatArray,
    compose_quaternions,
    normalize_quaternion,
    relative_rotvec,
    rotvec_to_quaternion,
    split_small_angle,
)
from cutctl.spatial import skew as cross_matrix

# Below this rotation angle [rad] the coefficients k, k1, k2, k3 are Taylor series to
# θ² (scipy's RotationSpline's threshold and series); exp/log use 1e-3 rad with
# series to θ⁴ (cutctl.spatial, "Small angles": the threshold goes with the order).
_SMALL_ANGLE = 1e-4
# Fixed-point iteration of the interior angular rates.
_MAX_ITERATIONS = 10
_TOLERANCE = 1e-9


def solve_block_tridiagonal(lower: FloatArray, diagonal: FloatArray, upper: FloatArray,
                            rhs: FloatArray) -> FloatArray:
    """Solve L_i x_{i−1} + D_i x_i + U_i x_{i+1} = b_i, i = 0 … n−1, by cyclic reduction.

    Each level eliminates the even-indexed unknowns from the odd-indexed equations
    (halving the system, vectorised over the blocks), solves the rest recursively and
    back-substitutes. Without pivoting: for block diagonally dominant systems.

    Args:
        lower: (n, k, k) L_i (L_0 is ignored).
        diagonal: (n, k, k) D_i.
        upper: (n, k, k) U_i (U_{n−1} is ignored).
        rhs: (n, k, r) b_i.

    Returns:
        (n, k, r) x.
    """
    lower = np.array(lower, dtype=np.float64)
    upper = np.array(upper, dtype=np.float64)
    lower[0] = 0.0
    upper[-1] = 0.0
    return _cyclic_reduction(lower, np.asarray(diagonal, dtype=np.float64), upper,
                             np.asarray(rhs, dtype=np.float64))


def _cyclic_reduction(lower: FloatArray, diagonal: FloatArray, upper: FloatArray,
                      rhs: FloatArray) -> FloatArray:
    n = diagonal.shape[0]
    if n == 1:
        return np.asarray(np.linalg.solve(diagonal, rhs), dtype=np.float64)
    even_inverse = np.linalg.inv(diagonal[0::2])  # D_j⁻¹ of the eliminated unknowns
    odd = slice(1, None, 2)
    n_odd = n // 2
    before = even_inverse[:n_odd]  # D_{i−1}⁻¹ for odd i
    alpha = lower[odd] @ before
    reduced_lower = -alpha @ lower[0::2][:n_odd]
    reduced_diagonal = diagonal[odd] - alpha @ upper[0::2][:n_odd]
    reduced_rhs = rhs[odd] - alpha @ rhs[0::2][:n_odd]
    reduced_upper = np.zeros_like(reduced_lower)
    n_after = (n - 1) // 2  # odd i with an even i + 1 < n
    if n_after:
        after = even_inverse[1:n_after + 1]
        gamma = upper[odd][:n_after] @ after
        reduced_diagonal[:n_after] -= gamma @ lower[2::2][:n_after]
        reduced_upper[:n_after] = -gamma @ upper[2::2][:n_after]
        reduced_rhs[:n_after] -= gamma @ rhs[2::2][:n_after]
    x_odd = _cyclic_reduction(reduced_lower, reduced_diagonal, reduced_upper, reduced_rhs)
    x = np.empty_like(rhs)
    x[odd] = x_odd
    residual = rhs[0::2].copy()
    n_even = residual.shape[0]
    residual[1:] -= lower[2::2] @ x_odd[:n_even - 1]  # L_j x_{j−1}, j ≥ 2
    residual[:n_odd] -= upper[0::2][:n_odd] @ x_odd  # U_j x_{j+1}, j + 1 < n
    x[0::2] = even_inverse @ residual
    return x


class PiecewiseCubic:
    """y(t) = c0 x³ + c1 x² + c2 x + c3 on [t_i, t_{i+1}), x = t − t_i (vector-valued).

    Outside [t_0, t_{N−1}] the first or last piece is extended.

    Args:
        coefficients: (4, N − 1, d) c0 … c3 of each piece, highest power first.
        knots: (N,) t, strictly increasing.
    """

    def __init__(self, coefficients: FloatArray, knots: FloatArray) -> None:
        self.coefficients = np.asarray(coefficients, dtype=np.float64)
        self.knots = np.asarray(knots, dtype=np.float64)

    def piece(self, t: FloatArray) -> tuple[NDArray[np.intp], FloatArray]:
        """(index of the piece, x = t − t_index) of each of the (n,) ``t``."""
        index = np.clip(np.searchsorted(self.knots, t, side="right") - 1, 0,
                        self.knots.shape[0] - 2)
        return index.astype(np.intp), t - self.knots[index]

    def __call__(self, t: FloatArray, derivative: int = 0) -> FloatArray:
        """(n, d) the ``derivative``-th derivative (0 … 3) at the (n,) ``t``."""
        if not 0 <= derivative <= 3:
            raise ValueError(f"derivative must be 0 ... 3, got {derivative}")
        return self.derivatives(t, derivative)[derivative]

    def derivatives(self, t: FloatArray, up_to: int) -> list[FloatArray]:
        """[y, y', …] up to the ``up_to``-th derivative (≤ 3), each (n, d), at the (n,) ``t``."""
        index, x = self.piece(np.asarray(t, dtype=np.float64))
        return self.derivatives_in(index, x, up_to)

    def derivatives_in(self, index: NDArray[np.intp], x: FloatArray,
                       up_to: int) -> list[FloatArray]:
        """:meth:`derivatives` from the pieces :meth:`piece` found: (n,) index and x."""
        c0, c1, c2, c3 = (c[index] for c in self.coefficients)
        x = x[:, None]
        values = [((c0 * x + c1) * x + c2) * x + c3]
        if up_to >= 1:
            values.append((3.0 * c0 * x + 2.0 * c1) * x + c2)
        if up_to >= 2:
            values.append(6.0 * c0 * x + 2.0 * c1)
        if up_to >= 3:
            values.append(6.0 * c0)
        return values


def _hermite_coefficients(h: FloatArray, values: FloatArray, slopes_start: FloatArray,
                          slopes_end: FloatArray) -> FloatArray:
    """(4, N − 1, d) cubic pieces from end values and end slopes; h: (N − 1,) widths."""
    hh = h[:, None]
    secant = np.diff(values, axis=0) / hh
    coefficients = np.empty((4, *secant.shape))
    coefficients[0] = (slopes_start + slopes_end - 2.0 * secant) / hh ** 2
    coefficients[1] = (3.0 * secant - 2.0 * slopes_start - slopes_end) / hh
    coefficients[2] = slopes_start
    coefficients[3] = values[:-1]
    return coefficients


def not_a_knot_spline(t: FloatArray, y: FloatArray) -> PiecewiseCubic:
    """The C2 cubic spline through (t_i, y_i) with not-a-knot ends (module docstring).

    Args:
        t: (N,) knots, strictly increasing, N >= 2.
        y: (N, d) values.
    """
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    n = t.shape[0]
    h = np.diff(t)
    hh = h[:, None]
    secant = np.diff(y, axis=0) / hh
    if n == 2:
        slopes = np.concatenate([secant, secant])
    elif n == 3:  # the parabola: not-a-knot at both ends is one and the same condition
        system = np.array([[1.0, 1.0, 0.0],
                           [h[1], 2.0 * (h[0] + h[1]), h[0]],
                           [0.0, 1.0, 1.0]])
        rhs = np.stack([2.0 * secant[0], 3.0 * (h[1] * secant[0] + h[0] * secant[1]),
                        2.0 * secant[1]])
        slopes = np.linalg.solve(system, rhs)
    else:
        lower = np.zeros(n)
        diagonal = np.zeros(n)
        upper = np.zeros(n)
        rhs = np.empty_like(y)
        diagonal[1:-1] = 2.0 * (h[:-1] + h[1:])
        lower[1:-1] = h[1:]
        upper[1:-1] = h[:-1]
        rhs[1:-1] = 3.0 * (hh[1:] * secant[:-1] + hh[:-1] * secant[1:])
        span = t[2] - t[0]
        diagonal[0] = h[1]
        upper[0] = span
        rhs[0] = ((h[0] + 2.0 * span) * h[1] * secant[0] + h[0] ** 2 * secant[1]) / span
        span = t[-1] - t[-3]
        diagonal[-1] = h[-2]
        lower[-1] = span
        rhs[-1] = (h[-1] ** 2 * secant[-2] + (2.0 * span + h[-1]) * h[-2] * secant[-1]) / span
        slopes = solve_block_tridiagonal(lower[:, None, None], diagonal[:, None, None],
                                         upper[:, None, None], rhs[:, None, :])[:, 0, :]
    return PiecewiseCubic(_hermite_coefficients(h, y, slopes[:-1], slopes[1:]), t)


def _split_small(angle: FloatArray) -> tuple[NDArray[np.bool_], FloatArray]:
    """(mask of angles above _SMALL_ANGLE, angles with the small ones set to 1)."""
    return split_small_angle(angle, _SMALL_ANGLE)


def rate_matrix(rotvec: FloatArray) -> FloatArray:
    """(n, 3, 3) B(r): ω = B(r) ṙ, body angular rate of exp([r]×) (module docstring)."""
    k1, k2, _, _ = _rate_coefficients(np.linalg.norm(rotvec, axis=1))
    skew = cross_matrix(rotvec)
    return (np.eye(3) - k1[:, None, None] * skew
            + k2[:, None, None] * (skew @ skew))


def inverse_rate_matrix(rotvec: FloatArray) -> FloatArray:
    """(n, 3, 3) B⁻¹(r): ṙ = B⁻¹(r) ω."""
    angle = np.linalg.norm(rotvec, axis=1)
    large, a = _split_small(angle)
    k = np.where(large, (1.0 - 0.5 * a / np.tan(0.5 * a)) / a ** 2,
                 1.0 / 12.0 + angle ** 2 / 720.0)
    skew = cross_matrix(rotvec)
    return np.eye(3) + 0.5 * skew + k[:, None, None] * (skew @ skew)


def _rate_quadratic_term(rotvec: FloatArray, rotvec_dot: FloatArray) -> FloatArray:
    """(n, 3) ν(r, ṙ) = d/dt(B(r)) ṙ, the part of ω̇ quadratic in ṙ:

    ν = (r·ṙ) (k₁' r × ṙ + k₂' r × (r × ṙ)) + k₂ ṙ × (r × ṙ), with
    k₁' = (2 (1 − cos θ) − θ sin θ)/θ⁴ = −(dk₁/dθ)/θ and
    k₂' = (3 sin θ − 2 θ − θ cos θ)/θ⁵ = (dk₂/dθ)/θ (θ̇ = r·ṙ/θ). Below 1e-4 rad the
    series of scipy's RotationSpline, so that the two agree to rounding.
    """
    _, k2, k1_dash, k2_dash = _rate_coefficients(np.linalg.norm(rotvec, axis=1))
    dot = np.sum(rotvec * rotvec_dot, axis=1)
    cross = np.cross(rotvec, rotvec_dot)
    return (dot[:, None] * (k1_dash[:, None] * cross + k2_dash[:, None] * np.cross(rotvec, cross))
            + k2[:, None] * np.cross(rotvec_dot, cross))


def _matvec(matrices: FloatArray, vectors: FloatArray) -> FloatArray:
    return np.einsum("nij,nj->ni", matrices, vectors)


def _rate_coefficients(angle: FloatArray
                       ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(k₁, k₂, k₁', k₂') at the (n,) angles θ = |r|: B(r)'s coefficients and those of
    ν(r, ṙ) (:func:`_rate_quadratic_term`), with scipy's series below 1e-4 rad.

    k₁ = (1 − cos θ)/θ², k₂ = (θ − sin θ)/θ³, k₁' = (2 (1 − cos θ) − θ sin θ)/θ⁴,
    k₂' = (3 sin θ − 2 θ − θ cos θ)/θ⁵.
    """
    large, a = _split_small(angle)
    sin, cos = np.sin(a), np.cos(a)
    angle2 = angle ** 2
    k1 = np.where(large, (1.0 - cos) / a ** 2, 0.5 - angle2 / 24.0)
    k2 = np.where(large, (a - sin) / a ** 3, 1.0 / 6.0 - angle2 / 120.0)
    k1_dash = np.where(large, (-a * sin - 2.0 * (cos - 1.0)) / a ** 4,
                       1.0 / 12.0 - angle2 / 180.0)
    k2_dash = np.where(large, (-2.0 * a + 3.0 * sin - a * cos) / a ** 5,
                       -1.0 / 60.0 + angle2 / 12604.0)
    return k1, k2, k1_dash, k2_dash


def _rate_and_acceleration(rotvec: FloatArray, rotvec_dot: FloatArray,
                           rotvec_ddot: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(ω = B(r) ṙ, ω̇ = B(r) r̈ + ν(r, ṙ)), each (n, 3), sharing θ, sin θ, cos θ and r × ṙ.

    The coefficients of :func:`rate_matrix` and :func:`_rate_quadratic_term`
    (:func:`_rate_coefficients`), products taken as cross products instead of 3×3 matrices.
    """
    k1, k2, k1_dash, k2_dash = _rate_coefficients(np.linalg.norm(rotvec, axis=1))
    k1, k2 = k1[:, None], k2[:, None]
    cross = np.cross(rotvec, rotvec_dot)  # r × ṙ
    rate = rotvec_dot - k1 * cross + k2 * np.cross(rotvec, cross)
    dot = np.sum(rotvec * rotvec_dot, axis=1)[:, None]
    quadratic = (dot * (k1_dash[:, None] * cross + k2_dash[:, None] * np.cross(rotvec, cross))
                 + k2 * np.cross(rotvec_dot, cross))  # ν(r, ṙ)
    cross_ddot = np.cross(rotvec, rotvec_ddot)  # r × r̈
    acceleration = (rotvec_ddot - k1 * cross_ddot + k2 * np.cross(rotvec, cross_ddot)) + quadratic
    return rate, acceleration


class RotationCubic:
    """Rotation spline with continuous angular rate and acceleration (module docstring).

    Args:
        t: (N,) knots [s], strictly increasing, N >= 2.
        quaternion: (N, 4) orientations (w, x, y, z) at the knots (normalised here).
    """

    def __init__(self, t: FloatArray, quaternion: FloatArray) -> None:
        self.knots = np.asarray(t, dtype=np.float64)
        self.quaternion = normalize_quaternion(quaternion)
        h = np.diff(self.knots)
        steps = relative_rotvec(  # ρ_i [rad]
            self.quaternion[:-1], self.quaternion[1:], "body")
        rates = steps / h[:, None]  # ω at t_0 … t_{N−2}, first guess [rad/s]
        if self.knots.shape[0] == 2:
            end_derivatives = rates
        else:
            rates, end_derivatives = self._interior_rates(h, rates, steps)
        # The pieces start at r = 0 and end at ρ_i: Hermite data on (0, ρ_i) per piece.
        hh = h[:, None]
        coefficients = np.empty((4, *steps.shape))
        coefficients[0] = (-2.0 * steps + hh * rates + hh * end_derivatives) / hh ** 3
        coefficients[1] = (3.0 * steps - 2.0 * hh * rates - hh * end_derivatives) / hh ** 2
        coefficients[2] = rates
        coefficients[3] = 0.0
        self.rotvec = PiecewiseCubic(coefficients, self.knots)

    @staticmethod
    def _interior_rates(h: FloatArray, rates: FloatArray,
                        steps: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(ω at t_0 … t_{N−2}, ṙ_i(t_{i+1}) of each piece) by the fixed-point iteration.

        ``rates`` holds ω_0 … ω_{N−2} as a first guess; the iteration solves for ω_1 …
        ω_{N−2} with ω_0 = ρ_0/h_0 and ω_{N−1} = ρ_{N−2}/h_{N−2} held.
        """
        first = rates[0].copy()
        ahead = rates.copy()  # ahead[i] = ω_{i+1}; ahead[-1] = ω_{N−1} stays fixed
        to_rotvec_dot = inverse_rate_matrix(steps)  # B⁻¹(ρ_i)
        to_rate = rate_matrix(steps)  # B(ρ_i)
        n_unknown = steps.shape[0] - 1
        diagonal = (4.0 * (1.0 / h[:-1] + 1.0 / h[1:]))[:, None, None] * np.eye(3)
        lower = np.zeros((n_unknown, 3, 3))
        upper = np.zeros((n_unknown, 3, 3))
        lower[1:] = 2.0 * to_rate[1:-1] / h[1:-1, None, None]
        upper[:-1] = 2.0 * to_rotvec_dot[1:-1] / h[1:-1, None, None]
        rhs0 = 6.0 * (steps[:-1] * h[:-1, None] ** -2 + steps[1:] * h[1:, None] ** -2)
        rhs0[0] -= 2.0 / h[0] * to_rate[0] @ first
        rhs0[-1] -= 2.0 / h[-1] * to_rotvec_dot[-1] @ ahead[-1]
        for _ in range(_MAX_ITERATIONS):
            rotvec_dot = _matvec(to_rotvec_dot, ahead)
            rhs = rhs0 - _rate_quadratic_term(steps[:-1], rotvec_dot[:-1])
            new = solve_block_tridiagonal(lower, diagonal, upper, rhs[:, :, None])[:, :, 0]
            change = np.abs(new - ahead[:-1])
            ahead[:-1] = new
            if np.all(change < _TOLERANCE * (1.0 + np.abs(new))):
                break
        end_derivatives = _matvec(to_rotvec_dot, ahead)
        return np.vstack([first, ahead[:-1]]), end_derivatives

    def evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(q(t) (n, 4) (w, x, y, z), ω(t) [rad/s], ω̇(t) [rad/s²]) at the (n,) ``t``,
        ω and ω̇ in the body frame."""
        index, x = self.rotvec.piece(np.asarray(t, dtype=np.float64))
        r, r_dot, r_ddot = self.rotvec.derivatives_in(index, x, 2)
        rate, acceleration = _rate_and_acceleration(r, r_dot, r_ddot)
        rotation = compose_quaternions(self.quaternion[index], rotvec_to_quaternion(r))
        return rotation, rate, acceleration

    def angular_acceleration(self, t: FloatArray) -> FloatArray:
        """(n, 3) ω̇(t), body frame [rad/s²]."""
        r, r_dot, r_ddot = self.rotvec.derivatives(t, 2)
        return _rate_and_acceleration(r, r_dot, r_ddot)[1]

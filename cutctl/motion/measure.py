"""Measured Cartesian rates of sampled poses, and their ratios to the limits.

Finite differences of poses sampled every dt (phantom frame):

    v_k = (p_{k+1} − p_k)/dt,   a_k = (v_{k+1} − v_k)/dt,   j_k = (a_{k+1} − a_k)/dt,
    ω_k = log(R_{k+1} R_kᵀ)/dt  (rotation vector, phantom frame), then α, ω̈ likewise.

A k-th difference is an average of the k-th derivative over k periods, so it
never exceeds the largest true value: ratios ≤ 1 mean the limits held.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields
from typing import NamedTuple

import numpy as np

from cutctl.robot.limits import CartesianLimits
from cutctl.spatial import FloatArray, normalize_quaternion, relative_rotvec

LIMIT_NAMES = tuple(f.name for f in fields(CartesianLimits))  # the max_ratio keys


class CartesianRates(NamedTuple):
    """Finite-difference rates of M samples (phantom frame).

    Attributes:
        velocity: (M − 1, 3) [m/s].
        acceleration: (M − 2, 3) [m/s²].
        jerk: (M − 3, 3) [m/s³].
        angular_velocity: (M − 1, 3) [rad/s].
        angular_acceleration: (M − 2, 3) [rad/s²].
        angular_jerk: (M − 3, 3) [rad/s³].
    """

    velocity: FloatArray
    acceleration: FloatArray
    jerk: FloatArray
    angular_velocity: FloatArray
    angular_acceleration: FloatArray
    angular_jerk: FloatArray


def finite_difference_rates(position: FloatArray, quaternion: FloatArray,
                            dt: float) -> CartesianRates:
    """Velocity, acceleration and jerk of sampled poses by forward differences.

    Args:
        position: (M, 3) positions [m].
        quaternion: (M, 4) orientations (w, x, y, z).
        dt: Sampling period [s].
    """
    unit = normalize_quaternion(quaternion)
    velocity = np.diff(position, axis=0) / dt
    angular_velocity = relative_rotvec(unit[:-1], unit[1:], "space") / dt
    acceleration = np.diff(velocity, axis=0) / dt
    angular_acceleration = np.diff(angular_velocity, axis=0) / dt
    return CartesianRates(
        velocity=velocity,
        acceleration=acceleration,
        jerk=np.diff(acceleration, axis=0) / dt,
        angular_velocity=angular_velocity,
        angular_acceleration=angular_acceleration,
        angular_jerk=np.diff(angular_acceleration, axis=0) / dt,
    )


def rates_within(rates: CartesianRates, start: int, stop: int) -> CartesianRates:
    """The rates of the samples start … stop − 1 alone, cut out of those of all samples.

    A k-th difference over samples start … stop − 1 is element k' − start of the
    whole series for k' = start … stop − 1 − k (the differences are row by row), so this
    equals :func:`finite_difference_rates` of the sub-range without computing it again.
    """
    def cut(series: FloatArray, order: int) -> FloatArray:
        return series[start:max(start, stop - order)]

    return CartesianRates(
        velocity=cut(rates.velocity, 1),
        acceleration=cut(rates.acceleration, 2),
        jerk=cut(rates.jerk, 3),
        angular_velocity=cut(rates.angular_velocity, 1),
        angular_acceleration=cut(rates.angular_acceleration, 2),
        angular_jerk=cut(rates.angular_jerk, 3),
    )


def limit_table(runs: Sequence[tuple[CartesianLimits, int]]) -> FloatArray:
    """(M, 6) limits in force at each sample, columns in LIMIT_NAMES order.

    Args:
        runs: (limits, number of consecutive samples under them), in sample order.
    """
    rows = [np.tile([getattr(limits, name) for name in LIMIT_NAMES], (count, 1))
            for limits, count in runs]
    return np.concatenate(rows, axis=0)


def max_limit_ratios(rates: CartesianRates, limits: FloatArray) -> dict[str, float]:
    """Largest |rate| / limit of each quantity over the samples.

    Args:
        rates: Finite-difference rates of M samples.
        limits: (M, 6) limits in force at each sample (:func:`limit_table`); a
            difference spanning samples k..k+m is compared with the most lenient
            limit among them (at a junction both sides are at rest anyway).

    Returns:
        Dict keyed by LIMIT_NAMES (translation_velocity, ..., rotation_jerk);
        0.0 where there are too few samples.
    """
    series = (rates.velocity, rates.acceleration, rates.jerk,
              rates.angular_velocity, rates.angular_acceleration, rates.angular_jerk)
    orders = (1, 2, 3, 1, 2, 3)
    ratios: dict[str, float] = {}
    for column, (name, values, order) in enumerate(zip(LIMIT_NAMES, series, orders,
                                                       strict=True)):
        n = values.shape[0]
        if n == 0:
            ratios[name] = 0.0
            continue
        window = np.max(np.stack([limits[m:m + n, column] for m in range(order + 1)]), axis=0)
        ratios[name] = float(np.max(np.linalg.norm(values, axis=1) / window))
    return ratios

"""Sensor errors of one run, drawn before it starts (the 1 kHz loop allocates nothing).

For a run of n ticks with seed s:

* the wrist F/T sensor reads W_meas,k = W_k + b + e_k in its own (blade) axes, with a
  per-run bias b ~ N(0, diag(bias_std^2)) and white noise e_k ~ N(0,
  diag(noise_std^2)), force then torque [N, N m];
* the measured joint torques the load feedforward uses carry white noise
  n_k ~ N(0, diag(joint_torque_noise_std^2)) [N m].

The F/T error and the joint-torque noise come from independent streams of
``numpy.random.default_rng`` seeded by (s, stream), so the same seed gives the same
errors, and changing one profile entry does not reshuffle the other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cutctl.sim.realism import RealismProfile
from cutctl.spatial import FloatArray

FT_STREAM = 1
JOINT_TORQUE_STREAM = 2


@dataclass(frozen=True)
class SensorErrors:
    """The additive sensor errors of one run.

    Attributes:
        ft: (n, 6) F/T error per tick, bias included (force [N], torque [N m], sensor
            axes), or None for a noiseless sensor.
        ft_bias: (6,) the run's F/T bias (zeros for a noiseless sensor).
        joint_torque: (n, 7) noise on the measured joint torques [N m], or None.
    """

    ft: FloatArray | None
    ft_bias: FloatArray
    joint_torque: FloatArray | None


def draw_sensor_errors(profile: RealismProfile, ticks: int, seed: int) -> SensorErrors:
    """Draw the run's sensor errors for ``ticks`` control ticks from ``seed``."""
    ft, bias, joint = None, np.zeros(6), None
    if profile.ft_sensor is not None:
        rng = np.random.default_rng([seed, FT_STREAM])
        bias = rng.normal(0.0, 1.0, 6) * profile.ft_sensor.bias_std
        ft = rng.normal(0.0, 1.0, (ticks, 6)) * profile.ft_sensor.noise_std
        ft += bias
    std = profile.joint_torque_noise_std
    if std is not None and std.any():
        rng = np.random.default_rng([seed, JOINT_TORQUE_STREAM])
        joint = rng.normal(0.0, 1.0, (ticks, 7)) * std
    return SensorErrors(ft, bias, joint)

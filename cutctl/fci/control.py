"""cutctl's joint impedance law on a Franka, in torque mode (the simulation's law).

    tau_c = M(q) [qdd_ref + w^2 (q_ref - q) + 2 zeta w (qd_ref - qd)] + c(q, qd)

the inertia-shaped joint impedance of :mod:`cutctl.sim.controller` (every joint-space
mode closes with bandwidth w [rad/s] and damping ratio zeta), with M(q) and the
Coriolis/centrifugal torque c = C(q, qd) qd from libfranka's ``Model`` at the measured
state. The robot adds g(q) itself, so the command has no gravity term (and is zero,
as the FCI requires at the start, for a robot at rest on its reference). The command
is saturated at the torque limits and its rate at the torque-rate limit (a necessary
condition of the FCI's torque interface, 1000 N m/s); both are counted, never hidden.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cutctl.robot.limits import CONTROL_PERIOD_S, JointLimits
from cutctl.spatial import FloatArray

RATE_MARGIN = 0.95  # [-] of the torque-rate limit the command may use


@dataclass(frozen=True)
class ImpedanceLawGains:
    """Closed-loop bandwidth and damping ratio (the simulation's defaults)."""

    bandwidth_hz: float = 20.0  # [Hz]
    damping_ratio: float = 1.0  # [-]


class TorqueImpedanceLaw:
    """tau_c from M, c and the state, with its saturations counted.

    Args:
        gains: Bandwidth and damping ratio.
        limits: Torque and torque-rate limits for the saturation.
        dt: Control period [s].
    """

    def __init__(self, gains: ImpedanceLawGains, limits: JointLimits,
                 dt: float = CONTROL_PERIOD_S) -> None:
        omega = 2.0 * np.pi * gains.bandwidth_hz  # [rad/s]
        self.stiffness = omega**2  # [1/s^2]
        self.damping = 2.0 * gains.damping_ratio * omega  # [1/s]
        self.tau_max = np.asarray(limits.tau_max, dtype=np.float64)
        self.step_max = RATE_MARGIN * np.asarray(limits.tau_rate_max) * dt  # [N m / tick]
        self.previous = np.zeros(7)  # the last command [N m]
        self.saturated_ticks = 0
        self.rate_limited_ticks = 0

    def compute(self, mass: FloatArray, coriolis: FloatArray, q: FloatArray, qd: FloatArray,
                q_ref: FloatArray, qd_ref: FloatArray, qdd_ref: FloatArray) -> FloatArray:
        """The torque command [N m] (fused numpy expressions: ~5 us a tick)."""
        out = mass @ (qdd_ref + self.stiffness * (q_ref - q) + self.damping * (qd_ref - qd))
        out += coriolis
        if not (np.abs(out) <= self.tau_max).all():
            self.saturated_ticks += 1
            np.clip(out, -self.tau_max, self.tau_max, out=out)
        step = out - self.previous
        if not (np.abs(step) <= self.step_max).all():
            self.rate_limited_ticks += 1
            out = self.previous + np.clip(step, -self.step_max, self.step_max)
        self.previous = out
        return out

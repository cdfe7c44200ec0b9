"""Check joint trajectories against the Franka limits (DESIGN.md "Panda limits", FR3).

Ratios are |value| / limit, the largest over the run and over the 7 arm joints;
for position the ratio says how far into the range a joint went,
|q - q_center| / half_range, so 1.0 means at a limit. Velocity, acceleration and
jerk come from the samples by finite differences at the control period when
they are not given.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cutctl.robot.limits import PANDA_JOINT_LIMITS, JointLimits
from cutctl.spatial import FloatArray

SIGNALS = ("position", "velocity", "acceleration", "jerk", "torque", "torque_rate")


@dataclass(frozen=True)
class Violation:
    """First sample where one joint broke one limit."""

    signal: str  # one of SIGNALS
    joint: int  # 1..7
    time_s: float  # [s]
    value: float  # in the signal's SI unit
    limit: float  # the bound that was crossed (signed for position)
    source: str  # "q_ref", "simulation", "tau"

    def describe(self) -> str:
        """One line for humans."""
        return (f"joint {self.joint} {self.signal} {self.value:.4g} beyond limit "
                f"{self.limit:.4g} at t = {self.time_s:.3f} s ({self.source})")

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {"signal": self.signal, "joint": self.joint, "time_s": self.time_s,
                "value": self.value, "limit": self.limit, "source": self.source,
                "message": self.describe()}


@dataclass
class LimitCheck:
    """Largest limit ratios and the violations found (the first per joint and signal)."""

    max_ratio: dict[str, float] = field(default_factory=dict)
    argmax_joint: dict[str, int] = field(default_factory=dict)
    argmax_time_s: dict[str, float] = field(default_factory=dict)
    violations: list[Violation] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """True if nothing was violated."""
        return not self.violations

    def merge(self, other: LimitCheck) -> LimitCheck:
        """Combine two checks (reference, torque, simulation), keeping the worst ratios."""
        out = LimitCheck(dict(self.max_ratio), dict(self.argmax_joint),
                         dict(self.argmax_time_s), [*self.violations, *other.violations])
        for key, value in other.max_ratio.items():
            if value >= out.max_ratio.get(key, -np.inf):
                out.max_ratio[key] = value
                out.argmax_joint[key] = other.argmax_joint[key]
                out.argmax_time_s[key] = other.argmax_time_s[key]
        return out

    def to_json(self) -> dict[str, Any]:
        """The ``limits`` block of report.json."""
        return {"ok": self.ok, "violations": [v.to_json() for v in self.violations],
                "max_ratio": {k: float(v) for k, v in self.max_ratio.items()},
                "worst": {k: {"joint": self.argmax_joint[k], "time_s": self.argmax_time_s[k]}
                          for k in self.max_ratio}}


def finite_difference(signal: FloatArray, dt: float) -> FloatArray:
    """Backward difference (x_k - x_{k-1}) / dt, with the first row repeated."""
    out = np.empty_like(signal)
    out[1:] = np.diff(signal, axis=0) / dt
    out[:1] = out[1:2] if len(signal) > 1 else 0.0
    return out


def _check_ratio(name: str, t: FloatArray, ratio: FloatArray, value: FloatArray,
                 limit: FloatArray, source: str, tolerance: float, check: LimitCheck) -> None:
    """Record the max ratio of one signal and the first violation of each joint."""
    k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    check.max_ratio[name] = float(ratio[k, j])
    check.argmax_joint[name] = int(j) + 1
    check.argmax_time_s[name] = float(t[k])
    over = ratio > 1.0 + tolerance
    for joint in np.flatnonzero(over.any(axis=0)):
        first = int(np.argmax(over[:, joint]))
        check.violations.append(Violation(name, int(joint) + 1, float(t[first]),
                                          float(value[first, joint]),
                                          float(limit[first, joint]), source))


def check_joint_motion(t: FloatArray, q: FloatArray, qd: FloatArray | None = None,
                       qdd: FloatArray | None = None, source: str = "q_ref",
                       limits: JointLimits = PANDA_JOINT_LIMITS,
                       derivatives: tuple[str, ...] = ("velocity", "acceleration", "jerk"),
                       tolerance: float = 1e-9) -> LimitCheck:
    """Check positions and (finite-difference) derivatives of a joint trajectory.

    Args:
        t: (M,) sample times [s], uniformly spaced.
        q: (M, 7) joint positions [rad].
        qd: (M, 7) joint velocities [rad/s]; finite differences of q if None.
        qdd: (M, 7) joint accelerations [rad/s^2]; finite differences of qd if None.
        source: Label for the violations ("q_ref" or "simulation").
        limits: Joint limits.
        derivatives: Which derivative limits to check besides position.
        tolerance: Relative slack on the ratios (round-off).

    Returns:
        The ratios and violations.
    """
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    check = LimitCheck()
    centre, half = limits.q_center, limits.q_half_range
    pos_ratio = np.abs(q - centre) / half
    pos_limit = np.where(q >= centre, limits.q_max, limits.q_min) * np.ones_like(q)
    _check_ratio("position", t, pos_ratio, q, pos_limit, source, tolerance, check)
    velocity = finite_difference(q, dt) if qd is None else qd
    if "velocity" in derivatives:
        # Signed bounds at each sample's position (constant on the Panda; the FR3's
        # shrink near a position limit): the ratio is against the bound on the side the
        # joint moves to, floored at 1e-9 rad/s where that bound vanishes at a limit.
        lower, upper = limits.velocity_bounds(q)
        lim = np.where(velocity >= 0.0, upper, lower)
        ratio = np.abs(velocity) / np.maximum(np.abs(lim), 1e-9)
        _check_ratio("velocity", t, ratio, velocity, lim, source, tolerance, check)
    acceleration = finite_difference(velocity, dt) if qdd is None else qdd
    if "acceleration" in derivatives:
        lim = np.broadcast_to(limits.qdd_max, q.shape)
        _check_ratio("acceleration", t, np.abs(acceleration) / lim, acceleration, lim, source,
                     tolerance, check)
    if "jerk" in derivatives:
        jerk = finite_difference(acceleration, dt)
        lim = np.broadcast_to(limits.qddd_max, q.shape)
        _check_ratio("jerk", t, np.abs(jerk) / lim, jerk, lim, source, tolerance, check)
    return check


def check_torques(t: FloatArray, tau: FloatArray, tau_initial: FloatArray | None = None,
                  limits: JointLimits = PANDA_JOINT_LIMITS,
                  tolerance: float = 1e-9,
                  rate_of: FloatArray | None = None, rate_binds: bool = True,
                  rate_dt: FloatArray | None = None) -> LimitCheck:
    """Check commanded torques [N m] and their rate [N m/s] against the limits.

    Args:
        t: (M,) sample times [s].
        tau: (M, 7) commanded joint torques.
        tau_initial: (7,) torque held before the first sample (for the first rate).
        rate_of: (M, 7) the torques whose rate the limit binds, if not ``tau`` (a Franka
            in torque mode: the commands cutctl sent, while ``tau`` is measured); its
            first row is then its own previous (the first step is not checked).
        rate_binds: False: the rate is reported (``max_ratio``) but is no violation (a
            Franka in position mode: its own controller makes the torques).
        rate_dt: (M,) the time [s] over which each sample's torque step was made, if not
            the nominal period (a Franka: the robot's own period between two commands,
            2 ms where a control cycle was lost; zero or missing entries fall back to
            the nominal period).
    """
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    check = LimitCheck()
    lim = np.broadcast_to(limits.tau_max, tau.shape)
    _check_ratio("torque", t, np.abs(tau) / lim, tau, lim, "tau", tolerance, check)
    if rate_of is not None:
        tau, tau_initial = rate_of, rate_of[0]
    previous = np.vstack([tau[:1] if tau_initial is None else tau_initial[None, :], tau[:-1]])
    step_dt = np.full(len(tau), dt)
    if rate_dt is not None:
        measured = np.asarray(rate_dt, dtype=np.float64)
        step_dt = np.where(measured > 0.0, measured, dt)
    rate = (tau - previous) / step_dt[:, None]
    lim_rate = np.broadcast_to(limits.tau_rate_max, tau.shape)
    rate_check = check if rate_binds else LimitCheck()
    _check_ratio("torque_rate", t, np.abs(rate) / lim_rate, rate, lim_rate, "tau", tolerance,
                 rate_check)
    if not rate_binds:
        for table in ("max_ratio", "argmax_joint", "argmax_time_s"):
            getattr(check, table)["torque_rate"] = getattr(rate_check, table)["torque_rate"]
    return check

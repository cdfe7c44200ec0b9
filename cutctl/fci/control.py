"""cutctl's joint impedance law on a Franka in torque mode, with gains set by the loop delay.

    M_p(q)  = M(q) + R                                   plant inertia [kg m^2]
    J_i(q)  = 1 / [M_p(q)^-1]_ii                         effective inertia of joint i
    tau_c   = M_p(q) qdd_ref + c(q, qd) + K(q) (q_ref - q) + D(q) (qd_ref - qd)
    K_i     = J_i w^2,   D_i = 2 zeta J_i w              (diagonal)

M(q) and the Coriolis/centrifugal torque c = C(q, qd) qd are libfranka's ``Model`` at the
measured state; R is the reflected rotor inertia of each joint (``rotor_inertia``: libfranka's
M is the links' only, from the URDF the robot serves). The robot adds g(q) itself, so the
command has no gravity term (it is zero, as the FCI requires at the start, for a robot at
rest on its reference). The feed-forward M_p qdd_ref + c is open loop: it does not move the
poles. The feedback is diagonal, each joint closed at bandwidth w [rad/s] on J_i.

Why not the inertia-shaped law M(q) (qdd_ref + w^2 e + 2 zeta w e') of the simulation.
Its feedback is w^2 M, and libfranka's M is the links' only: on a plant M_p = M + R its
modes close at sqrt(lambda) w, lambda the eigenvalues of M_p^-1 M, 0.08-0.92 at the FR3's
home (the wrist's are the rotors'). Wrist: M_77 = 1e-4 kg m^2 at home (M_55, M_66 ~
0.03) against 0.076 (0.11) with the rotor, so at 5-10 Hz joint 7's stiffness is 0.1-0.4
N m/rad and joints 5-6's 30-120, and the joints' Coulomb friction (0.25-0.76 N m in
franka-sim's Menagerie FR3) holds them 15-30 mrad off: the 19-34 mm blade drift. At 20 Hz
the same law's proximal modes carry 13-40 kN m/rad on joints 4 and 2 and run away on
franka-sim within 0.2-0.5 s (a pylibfranka probe tracking 0.1 rad at 0.5 Hz on joint 4:
tau_J_range_violation after 0.32 s). The linear sampled model below, with M and M_p
of the FR3 at home, Coulomb friction, the rate limiter and 1-4 ticks of (random) delay,
does NOT reproduce that runaway (it predicts the old law stable to 4 ticks), so its
mechanism on franka-sim is not shown here; what the model does show, and franka-sim
confirms (the example at 10 Hz on J_i runs clean, 1.2 mm), is that a diagonal loop on J_i
gives every joint the same stated margin and a wrist stiff enough against friction. A
diagonal loop on the plant's own diagonal M_p,ii instead of J_i is unstable in the model
at 10 Hz even with one tick of delay (and ran away on franka-sim at 10-20 Hz): with the
other joints free, joint 1 moves as J_1 = 0.41 kg m^2, not M_p,11 = 1.74.

Delay margin (one joint, continuous time). With the command applied d ticks after the
state it was computed from and held for one tick (zero-order hold, h/2 more), the loop is
L(s) = (K + D s) e^{-s T} / (J s^2), T = (d + 1/2) h. Its crossover |L(j wc)| = 1 solves
J^2 wc^4 = K^2 + D^2 wc^2; the phase margin is PM = atan(D wc / K) - wc T, so the loop is
stable for every delay below the delay margin T_dm = atan(D wc / K) / wc - h/2
(:func:`delay_margin`). With K = J w^2, D = 2 zeta J w at zeta = 1: wc = 2.058 w and
atan(D wc / K) = 76.3 deg, T_dm = 1.332 / (2.058 w) - h/2. At the default w = 2 pi 10 Hz:
wc = 129 rad/s, T_dm = 9.8 ms, i.e. PM = 57 deg at d = 2 (T = 2.5 ms), for every joint
and configuration (J_i scales out). At 20 Hz: T_dm = 4.6 ms, PM = 39 deg at d = 2.

The coupled loop (discrete time). The joints share M_p, so the per-joint figure is checked
on the full 7-joint sampled loop: x_{k+1} = A x_k + B u_{k-d}, u_k = -[K D] x_k, A, B the
exact hold-equivalent of M_p q'' = u, h = 1 ms (:func:`spectral_radius`). At the FR3's
home configuration (M from the FR3 model, R the Menagerie FR3's rotor inertia, which
franka-sim simulates) the default 10 Hz loop is stable for d = 1..4 ticks and unstable
from d = 6; at 20 Hz unstable from d = 3; at 15 Hz from d = 4. The coupled loop keeps
about 0.6-0.7 of the per-joint margin, hence the default: 10 Hz keeps d = 2 with two
further ticks of jitter (franka-sim under load delivers the command 1-3 ticks late).

The command is saturated at the torque limits, and its rate is limited as libfranka's
``limitRate`` does (``rate_limiting.h``): against ``tau_J_d``, the last commanded torque
the robot reports in the state, not against cutctl's own last command, so a command that
never reached the robot is not assumed to have (both counted, never hidden).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cutctl.robot.limits import CONTROL_PERIOD_S, JointLimits
from cutctl.spatial import FloatArray

RATE_MARGIN = 0.95  # [-] of the torque-rate limit the command may use
# Reflected rotor inertia of the FR3's joints [kg m^2]: the armature of MuJoCo Menagerie's
# franka_fr3 model (calibrated against the real FR3; franka-sim simulates it). libfranka's
# Model has the links' inertia only.
FR3_ROTOR_INERTIA = (0.195, 0.195, 0.195, 0.195, 0.074, 0.074, 0.074)


@dataclass(frozen=True)
class ImpedanceLawGains:
    """Closed-loop bandwidth on each joint's effective inertia, damping, rotor inertia.

    Attributes:
        bandwidth_hz: w / 2 pi [Hz]; 10 Hz keeps a 9.8 ms delay margin per joint.
        damping_ratio: zeta [-].
        rotor_inertia: R [kg m^2] added to libfranka's M on the diagonal.
    """

    bandwidth_hz: float = 10.0  # [Hz]
    damping_ratio: float = 1.0  # [-]
    rotor_inertia: tuple[float, ...] = FR3_ROTOR_INERTIA  # [kg m^2]


def effective_inertia(plant_mass: FloatArray) -> FloatArray:
    """J_i = 1 / [M_p^-1]_ii [kg m^2]: the inertia joint i moves with the others free."""
    return 1.0 / np.diag(np.linalg.inv(plant_mass))


def joint_gains(gains: ImpedanceLawGains, inertia: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(K [N m/rad], D [N m s/rad]) = (J w^2, 2 zeta J w) per joint for inertia J."""
    omega = 2.0 * np.pi * gains.bandwidth_hz
    inertia = np.asarray(inertia, dtype=np.float64)
    return inertia * omega**2, 2.0 * gains.damping_ratio * omega * inertia


def delay_margin(stiffness: FloatArray, damping: FloatArray, inertia: FloatArray,
                 dt: float = CONTROL_PERIOD_S) -> FloatArray:
    """Per joint, the largest pure delay [s] beyond the hold at which the PD loop is stable.

    T_dm = atan(D wc / K) / wc - dt/2 with wc the crossover of (K + D s) / (J s^2):
    wc^2 = (D^2/J^2 + sqrt(D^4/J^4 + 4 K^2/J^2)) / 2.
    """
    k, d, j = (np.asarray(x, dtype=np.float64) for x in (stiffness, damping, inertia))
    wc = np.sqrt((d**2 / j**2 + np.sqrt(d**4 / j**4 + 4.0 * k**2 / j**2)) / 2.0)  # [rad/s]
    return np.arctan(d * wc / k) / wc - dt / 2.0


def spectral_radius(stiffness: FloatArray, damping: FloatArray, plant_mass: FloatArray,
                    delay_ticks: int, dt: float = CONTROL_PERIOD_S) -> float:
    """Spectral radius of the sampled coupled loop with ``delay_ticks`` of command delay.

    Plant M_p q'' = u held over each period (exact: q += h v + h^2/2 a, v += h a); the
    command computed from the state at tick k acts from tick k + d. < 1: stable. The
    gains are per joint (7,) or full (7, 7) matrices (an inertia-shaped feedback).
    """
    n = len(plant_mass)
    inverse = np.linalg.inv(plant_mass)
    a = np.block([[np.eye(n), dt * np.eye(n)], [np.zeros((n, n)), np.eye(n)]])
    b = np.vstack([0.5 * dt * dt * inverse, dt * inverse])
    gain = [np.diag(x) if np.ndim(x) == 1 else np.asarray(x) for x in (stiffness, damping)]
    feedback = -np.hstack(gain)
    if delay_ticks == 0:
        return float(np.max(np.abs(np.linalg.eigvals(a + b @ feedback))))
    size = 2 * n + delay_ticks * n
    loop = np.zeros((size, size))
    loop[:2 * n, :2 * n] = a
    loop[:2 * n, size - n:] = b  # the oldest stored command acts now
    loop[2 * n:3 * n, :2 * n] = feedback  # the newest command, from this state
    for j in range(1, delay_ticks):
        loop[2 * n + j * n:2 * n + (j + 1) * n, 2 * n + (j - 1) * n:2 * n + j * n] = np.eye(n)
    return float(np.max(np.abs(np.linalg.eigvals(loop))))


def margin_report(gains: ImpedanceLawGains, mass: FloatArray,
                  dt: float = CONTROL_PERIOD_S, max_ticks: int = 8) -> dict[str, object]:
    """The law's gains and delay margins at one configuration (libfranka's M there)."""
    plant = np.asarray(mass, dtype=np.float64) + np.diag(gains.rotor_inertia)
    inertia = effective_inertia(plant)
    stiffness, damping = joint_gains(gains, inertia)
    stable = [d for d in range(max_ticks + 1)
              if spectral_radius(stiffness, damping, plant, d, dt) < 1.0]
    first_unstable = next((d for d in range(max_ticks + 1) if d not in stable), None)
    return {"bandwidth_hz": gains.bandwidth_hz, "damping_ratio": gains.damping_ratio,
            "rotor_inertia": list(gains.rotor_inertia),
            "effective_inertia": inertia.tolist(), "stiffness": stiffness.tolist(),
            "damping": damping.tolist(),
            "delay_margin_ms": (delay_margin(stiffness, damping, inertia, dt) * 1e3).tolist(),
            "coupled_first_unstable_delay_ticks": first_unstable,
            "note": "at the session's start configuration; per joint: continuous-time "
                    "delay margin beyond the hold; coupled: the sampled 7-joint loop"}


class TorqueImpedanceLaw:
    """tau_c from M, c, the state and tau_J_d, with its saturations counted.

    Args:
        gains: Bandwidth, damping ratio and rotor inertia.
        limits: Torque and torque-rate limits for the saturation.
        dt: Control period [s].
    """

    def __init__(self, gains: ImpedanceLawGains, limits: JointLimits,
                 dt: float = CONTROL_PERIOD_S) -> None:
        omega = 2.0 * np.pi * gains.bandwidth_hz  # [rad/s]
        self.stiffness = omega**2  # [1/s^2] per unit effective inertia
        self.damping = 2.0 * gains.damping_ratio * omega  # [1/s]
        self.rotor = np.asarray(gains.rotor_inertia, dtype=np.float64)
        self.tau_max = np.asarray(limits.tau_max, dtype=np.float64)
        self.step_max = RATE_MARGIN * np.asarray(limits.tau_rate_max) * dt  # [N m / tick]
        self.previous = np.zeros(7)  # the last command [N m]
        self.saturated_ticks = 0
        self.rate_limited_ticks = 0
        self._diagonal = np.arange(7) * 8  # flat indices of a 7 x 7 diagonal

    def compute(self, mass: FloatArray, coriolis: FloatArray, q: FloatArray, qd: FloatArray,
                q_ref: FloatArray, qd_ref: FloatArray, qdd_ref: FloatArray,
                tau_last: FloatArray | None = None) -> FloatArray:
        """The torque command [N m].

        Args:
            mass: libfranka's M(q) (7, 7) [kg m^2] (links only; the rotors are added).
            coriolis: c(q, qd) [N m].
            q, qd: Measured state [rad], [rad/s].
            q_ref, qd_ref, qdd_ref: Reference [rad], [rad/s], [rad/s^2].
            tau_last: The robot's ``tau_J_d`` [N m], the base of the rate limit; None:
                the law's own last command.
        """
        plant = np.array(mass, dtype=np.float64)
        plant.flat[self._diagonal] += self.rotor
        inertia = 1.0 / np.diag(np.linalg.inv(plant))  # [kg m^2]
        out = plant @ qdd_ref
        out += coriolis
        out += inertia * (self.stiffness * (q_ref - q) + self.damping * (qd_ref - qd))
        if not (np.abs(out) <= self.tau_max).all():
            self.saturated_ticks += 1
            np.clip(out, -self.tau_max, self.tau_max, out=out)
        base = self.previous if tau_last is None else np.asarray(tau_last, dtype=np.float64)
        step = out - base
        if not (np.abs(step) <= self.step_max).all():
            self.rate_limited_ticks += 1
            out = base + np.clip(step, -self.step_max, self.step_max)
        self.previous = out
        return out

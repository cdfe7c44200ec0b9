"""The torque-mode law (cutctl.fci.control): its loop, its delay margin, its limiter.

The plant is the robot model's M(q) (Pinocchio, example-robot-data) plus the law's rotor
inertia, driven through a command delay of d ticks held for one period, at 1 kHz.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from cutctl.fci.control import (
    ImpedanceLawGains,
    TorqueImpedanceLaw,
    delay_margin,
    effective_inertia,
    joint_gains,
    margin_report,
    spectral_radius,
)
from cutctl.robot.limits import FR3_JOINT_LIMITS as FR3
from cutctl.robot.panda import load_panda_model

H = 1e-3  # [s]


def _links_mass(q: np.ndarray) -> np.ndarray:
    panda = load_panda_model()
    mass = pin.crba(panda.model, panda.model.createData(), q)
    return np.triu(mass) + np.triu(mass, 1).T


def _simulate(law: TorqueImpedanceLaw, links: np.ndarray, plant: np.ndarray,
              delay_ticks: int, e0: float = 1e-3, seconds: float = 1.5) -> np.ndarray:
    """|q| per tick of the sampled loop: command from the state at k acts from k + d."""
    rng = np.random.default_rng(7)
    q, qd = rng.uniform(-e0, e0, 7), np.zeros(7)
    zero = np.zeros(7)
    pending = [zero.copy() for _ in range(delay_ticks)]
    inverse = np.linalg.inv(plant)
    peaks = []
    for _ in range(int(seconds / H)):
        pending.append(law.compute(links, zero, q, qd, zero, zero, zero).copy())
        acceleration = inverse @ pending.pop(0)
        q = q + H * qd + 0.5 * H * H * acceleration
        qd = qd + H * acceleration
        peaks.append(np.abs(q).max())
        if peaks[-1] > 1.0:
            break
    return np.asarray(peaks)


def _unlimited(gains: ImpedanceLawGains) -> TorqueImpedanceLaw:
    law = TorqueImpedanceLaw(gains, FR3)
    law.step_max = np.full(7, np.inf)  # the linear loop: no saturation, no rate limit
    law.tau_max = np.full(7, np.inf)
    return law


def test_law_on_a_decoupled_plant_is_critically_damped_at_its_bandwidth() -> None:
    """Diagonal M_p: J_i = M_p,ii, so e'' + 2 zeta w e' + w^2 e = 0 on every joint:
    from e0 at rest, e(t) = e0 (1 + w t) exp(-w t) (no delay, 10 kHz)."""
    gains = ImpedanceLawGains(bandwidth_hz=5.0)
    links = np.diag([0.8, 1.7, 1.1, 1.0, 0.04, 0.06, 0.007])
    plant = links + np.diag(gains.rotor_inertia)
    law = TorqueImpedanceLaw(gains, FR3, dt=1e-4)
    law.step_max[:] = np.inf
    q, qd, zero = np.full(7, 0.01), np.zeros(7), np.zeros(7)
    dt, steps = 1e-4, 1000
    for _ in range(steps):  # semi-implicit Euler
        tau = law.compute(links, zero, q, qd, zero, zero, zero)
        qd = qd + dt * np.linalg.solve(plant, tau)
        q = q + dt * qd
    omega, t = 2 * np.pi * gains.bandwidth_hz, steps * dt
    np.testing.assert_allclose(q, 0.01 * (1 + omega * t) * np.exp(-omega * t), rtol=0.03)
    assert law.saturated_ticks == 0


def test_delay_margin_formula_matches_the_sampled_single_joint_loop() -> None:
    """Per joint, T_dm from the continuous loop bounds the sampled loop's delay: stable
    at (d + 1/2) h a tick inside T_dm, unstable a tick and a half beyond it."""
    for hz in (5.0, 10.0, 20.0):
        gains = ImpedanceLawGains(bandwidth_hz=hz)
        inertia = np.array([0.4])
        k, d = joint_gains(gains, inertia)
        margin = float(delay_margin(k, d, inertia)[0])
        inside = int(np.floor(margin / H)) - 1  # total delay (inside + 1/2) h < T_dm
        beyond = int(np.ceil(margin / H)) + 1
        assert spectral_radius(k, d, np.diag(inertia), inside) < 1.0, hz
        assert spectral_radius(k, d, np.diag(inertia), beyond) > 1.0, hz
    # The zeta = 1 closed form: wc = 2.058 w, T_dm = 1.332 / wc - h/2 for any J.
    omega = 2 * np.pi * 10.0
    for inertia_value in (0.07, 0.4, 3.0):
        inertia = np.array([inertia_value])
        k, d = joint_gains(ImpedanceLawGains(), inertia)
        expected = np.arctan(2 * 2.0582) / (2.0582 * omega) - H / 2
        assert delay_margin(k, d, inertia)[0] == pytest.approx(expected, rel=1e-3)


def test_default_gains_keep_the_coupled_loop_stable_with_two_ticks_and_past_the_margin_not(
) -> None:
    """The 7-joint sampled loop with the robot's M at home plus the rotors: the default
    10 Hz law decays from a 1 mrad error with 2 ticks of delay (and 4); a law past its
    margin (40 Hz: T_dm 2.1 ms < 2.5 ms) grows. The time-domain runs use the law itself."""
    q_home = load_panda_model().q_home
    links = _links_mass(q_home)
    default = ImpedanceLawGains()
    plant = links + np.diag(default.rotor_inertia)
    report = margin_report(default, links)
    assert min(report["delay_margin_ms"]) > 9.0  # type: ignore[call-overload]
    assert report["coupled_first_unstable_delay_ticks"] == 6
    for ticks in (1, 2, 4):
        peaks = _simulate(_unlimited(default), links, plant, ticks)
        assert peaks[-1] < 1e-3 * peaks[:50].max(), ticks  # decays by 1000 in 1.5 s
    past = ImpedanceLawGains(bandwidth_hz=40.0)
    stiffness, damping = joint_gains(past, effective_inertia(plant))
    assert max(delay_margin(stiffness, damping, effective_inertia(plant))) < 2.5e-3
    assert spectral_radius(stiffness, damping, plant, 2) > 1.0
    peaks = _simulate(_unlimited(past), links, plant, 2)
    assert peaks[-1] > 100 * peaks[0]


def test_the_simulations_inertia_shaped_law_leaves_the_wrist_to_friction() -> None:
    """The old law, tau = M (qdd_ref + w^2 e + 2 w e') with the links-only M: at 5 Hz
    joint 7's stiffness w^2 M_77 lets a Coulomb friction of 0.25 N m hold it over 20 mrad
    off (the drift); the modes of M_p^-1 M spread over a decade, so no one w serves all
    joints. The law on J_i holds the wrist within 3 mrad of its friction (0.76 N m)."""
    links = _links_mass(load_panda_model().q_home)
    plant = links + np.diag(ImpedanceLawGains().rotor_inertia)
    at_5_hz = (2 * np.pi * 5.0) ** 2 * np.diag(links)
    assert 0.25 / at_5_hz[6] > 0.02  # [rad] (libfranka's FR3 M_77 is 70 x smaller still)
    shares = np.linalg.eigvals(np.linalg.solve(plant, links)).real
    assert shares.max() / shares.min() > 10.0
    new_k, _ = joint_gains(ImpedanceLawGains(), effective_inertia(plant))
    assert np.all(0.76 / new_k[4:] < 3e-3)


def test_rate_limit_is_taken_from_the_robots_tau_j_d() -> None:
    """libfranka's limitRate: the step is clipped around the reported tau_J_d, so after a
    command the robot never received (tau_J_d one behind) the next is limited from what
    the robot applied, not from the lost one (the report checks the applied tau_J_d)."""
    law = TorqueImpedanceLaw(ImpedanceLawGains(), FR3)
    eye, zero = np.eye(7), np.zeros(7)
    far = np.full(7, 1.0)
    step = 0.95 * 1000.0 * 1e-3  # [N m] one tick of rate
    first = law.compute(eye, zero, zero, zero, far, zero, zero, tau_last=zero).copy()
    np.testing.assert_allclose(first, step)
    # The robot reports the first command was not applied: the base stays at zero.
    second = law.compute(eye, zero, zero, zero, far, zero, zero, tau_last=zero).copy()
    np.testing.assert_allclose(second, step)  # not 2 steps: limited from tau_J_d
    # A reported tau_J_d of -step (e.g. the robot's own last command): +-step around it.
    third = law.compute(eye, zero, zero, zero, far, zero, zero, tau_last=-first).copy()
    np.testing.assert_allclose(third, 0.0, atol=1e-12)
    assert law.rate_limited_ticks == 3
    # Against tau_J_d the consecutive commands are no longer bounded by construction:
    # second -> third differs by one step, first -> third too, third -> fourth by two.
    fourth = law.compute(eye, zero, zero, zero, far, zero, zero, tau_last=first).copy()
    assert np.all(np.abs(fourth - third) > 1.5 * step)


def test_law_saturates_at_the_torque_limits() -> None:
    law = TorqueImpedanceLaw(ImpedanceLawGains(), FR3)
    zero, far = np.zeros(7), np.full(7, 1.0)
    tau = zero
    for _ in range(200):
        tau = law.compute(np.eye(7), zero, zero, zero, far, zero, zero, tau_last=tau).copy()
    assert law.saturated_ticks > 0
    assert np.all(np.abs(tau) <= np.asarray(FR3.tau_max) + 1e-12)


def test_a_robot_still_moving_is_refused_before_anything_is_configured(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The approach is planned from rest: a robot moving at the start (e.g. franka-sim
    just after recovering from a reflex) would make the first command jump."""
    import pylibfranka

    from . import test_fci_units as units

    def moving_state(self: units._FakeState, q: np.ndarray) -> None:
        original(self, q)
        self.dq = [0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0]

    original = units._FakeState.__init__
    monkeypatch.setattr(units._FakeState, "__init__", moving_state)
    robot, refused = units._fake_run(monkeypatch, pylibfranka.ControlException("unused"), 10)
    assert "is moving (0.500 rad/s" in refused.reason and "nothing moved" in refused.reason
    assert robot.configured == []


def test_position_commands_follow_the_robots_time_over_a_lost_cycle(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A 2 ms period (a lost cycle) advances the command by two samples, as the robot
    extrapolated its reference; the skipped sample holds the state read after it."""
    from dataclasses import replace

    import pylibfranka

    from cutctl.fci import executor as fci_executor
    from cutctl.robot.execution import JointReference

    from . import test_fci_units as units

    periods = iter([1e-3] * 10 + [2e-3] + [1e-3] * 1000)
    written: list[list[float]] = []
    monkeypatch.setattr(units._Period, "to_sec", lambda self: next(periods))
    monkeypatch.setattr(units._FakeRobot, "writeOnce",
                        lambda self, command: written.append(list(command.q)))
    panda = replace(load_panda_model(), limits=FR3)
    q = panda.q_home
    robot = units._FakeRobot(q, pylibfranka.ControlException("unused"), 10_000)
    from cutctl.fci.client_pylibfranka import PylibfrankaClient

    monkeypatch.setattr(fci_executor, "probe", lambda *a, **k: 10)
    monkeypatch.setattr(fci_executor, "client_connector",
                        lambda model: lambda *a: PylibfrankaClient(pylibfranka, robot))
    m = 100
    ramp = np.tile(q, (m, 1))
    ramp[:, 2] += np.arange(m) * 1e-5  # a slow reference, one value per sample
    zeros = np.zeros((m, 7))
    reference = JointReference(np.arange(m) * 1e-3, ramp, zeros, zeros)
    record = fci_executor.FciExecutor("192.0.2.1", panda,
                                      fci_executor.FciSettings(realtime=True)).run(reference)
    sent = np.asarray(written)[:, 2] - q[2]
    steps = np.round(np.diff(sent) / 1e-5).astype(int)
    assert len(record.t) == m  # every sample logged, the skipped one included
    assert sorted(set(steps.tolist())) == [1, 2] and int(np.sum(steps == 2)) == 1

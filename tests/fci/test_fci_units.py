"""fci parts that need no robot: refusals before connecting, FR3 limits, payload and
wrench frames, the approach (the torque-mode law: test_fci_control)."""

from __future__ import annotations

import contextlib
import io
import socket
import threading
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from cutctl.cli import main
from cutctl.errors import ExecutionFault, ExecutionRefused, LimitViolation
from cutctl.fci import client_pylibfranka, connection
from cutctl.fci.approach import ApproachSettings, check_approach, plan_approach
from cutctl.fci.client_pylibfranka import PylibfrankaClient
from cutctl.fci.payload import (
    FLANGE_FRAME,
    flange_to_hand,
    flange_to_stiffness,
    scalpel_payload,
    wrench_at_mount_in_blade,
)
from cutctl.robot.checks import check_joint_motion
from cutctl.robot.limits import FR3_JOINT_LIMITS as FR3
from cutctl.robot.limits import PANDA_JOINT_LIMITS as PANDA
from cutctl.robot.panda import load_panda_model

from .conftest import short_trajectory

# No pylibfranka wheel for CPython 3.13 (the dev extra leaves it out there).
pylibfranka = pytest.importorskip("pylibfranka")


class _NoTerminal(io.StringIO):
    def isatty(self) -> bool:
        return False


def test_robot_run_without_terminal_or_yes_is_refused_before_connecting(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def no_connection(*args: object, **kwargs: object) -> None:
        raise AssertionError("connected although the run was refused")

    probed: list[str] = []  # the generation check's probe (a refused Connect) may run
    monkeypatch.setattr(connection, "probe", lambda host, **kwargs: probed.append(host))
    monkeypatch.setattr(pylibfranka, "Robot", no_connection)
    monkeypatch.setattr("sys.stdin", _NoTerminal())
    out = tmp_path / "run"
    code = main(["execute", str(short_trajectory(tmp_path / "t.npz")), "--out", str(out),
                 "--robot", "192.0.2.1", "--robot-model", "fr3", "--no-realtime"])
    assert code == 2 and probed == ["192.0.2.1"]
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("cutctl: error:") and "--yes" in err[0]
    assert not (out / "report.json").exists()


def test_robot_only_flags_without_robot_are_bad_usage(tmp_path: Path) -> None:
    assert main(["execute", str(short_trajectory(tmp_path / "t.npz")), "--out",
                 str(tmp_path / "run"), "--yes"]) == 2


def test_realtime_refusal_is_one_line_naming_the_flag(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(host: str, config: object) -> None:
        assert config == pylibfranka.RealtimeConfig.kEnforce
        raise pylibfranka.RealtimeException(
            "libfranka: Running kernel does not have realtime capabilities.")

    monkeypatch.setattr(pylibfranka, "Robot", refuse)
    with pytest.raises(ExecutionRefused) as refused:
        client_pylibfranka.connect("192.0.2.1", True, None)
    assert "--no-realtime" in refused.value.reason and "\n" not in refused.value.reason


def test_host_that_refuses_the_port_is_refused_and_named() -> None:
    with socket.socket() as free:  # a loopback port nobody listens on
        free.bind(("127.0.0.1", 0))
        port = free.getsockname()[1]
    with pytest.raises(ExecutionRefused) as refused:
        connection.probe("127.0.0.1", port=port, timeout_s=1.0)
    assert "127.0.0.1" in refused.value.reason and "nothing moved" in refused.value.reason


@pytest.mark.parametrize("behaviour", ["silent", "http", "close"])
def test_host_that_does_not_answer_as_an_fci_is_refused(behaviour: str) -> None:
    """A listener that accepts the TCP connection but stays silent (libfranka itself would
    wait 60 s), answers something else, or hangs up: refused by the probe's timeout."""
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen(1)
        port = server.getsockname()[1]

        def serve() -> None:
            client, _ = server.accept()
            with client:
                client.recv(16)
                if behaviour == "http":
                    client.sendall(b"HTTP/1.1 400 Bad Request\r\n\r\n")
                elif behaviour == "silent":
                    client.settimeout(2.0)
                    with contextlib.suppress(OSError):
                        client.recv(1)  # until the probe gives up and closes

        thread = threading.Thread(target=serve, daemon=True)
        thread.start()
        with pytest.raises(ExecutionRefused, match="nothing moved"):
            connection.probe("127.0.0.1", port=port, timeout_s=0.3)
        thread.join(3.0)


def test_fr3_velocity_envelope_is_constant_inside_and_vanishes_at_the_limits() -> None:
    lower, upper = FR3.velocity_bounds(FR3.q_center)
    np.testing.assert_allclose(upper, FR3.qd_max)  # mid-range: the constant part
    np.testing.assert_allclose(lower, -np.asarray(FR3.qd_max))
    anywhere = FR3.q_min + np.random.default_rng(0).uniform(0, 1, (500, 7)) * (
        FR3.q_max - FR3.q_min)
    lower, upper = FR3.velocity_bounds(anywhere)
    assert np.all(upper <= FR3.qd_max) and np.all(lower >= -np.asarray(FR3.qd_max))
    assert np.all(upper >= 0.0) and np.all(lower <= 0.0)
    at_max = FR3.velocity_bounds(FR3.q_max)[1]
    at_min = FR3.velocity_bounds(FR3.q_min)[0]
    assert np.all(at_max <= 0.006) and np.all(at_min >= -0.006)  # < 0.25 % of qd_max
    # Monotone towards each limit, and a braking law: a joint at the allowed velocity
    # stops before the limit at the deceleration k / 2 of the envelope.
    q = np.linspace(FR3.q_center, FR3.q_max, 400)
    upper_path = FR3.velocity_bounds(q)[1]
    assert np.all(np.diff(upper_path, axis=0) <= 1e-12)
    envelope = FR3.velocity_envelope
    assert envelope is not None
    braking = upper_path**2 / envelope.gain  # v^2 / (2 a), a = k / 2 [rad]
    assert np.all(q + braking <= envelope.upper_position + 1e-12)


def test_plan_breaking_an_fr3_limit_but_no_panda_limit() -> None:
    t = np.arange(1000) * 1e-3
    q = np.tile(load_panda_model().q_home, (len(t), 1))
    q[:, 5] = 0.30  # inside the Panda's joint 6 range, below the FR3's 0.5445 rad
    assert check_joint_motion(t, q, limits=PANDA).ok
    fr3 = check_joint_motion(t, q, limits=FR3)
    assert [(v.signal, v.joint) for v in fr3.violations] == [("position", 6)]
    # Joint 1 at 2.70 rad moving at 0.5 rad/s towards its limit: inside both position
    # ranges and both constant velocity limits, beyond the FR3's envelope there.
    q = np.tile(load_panda_model().q_home, (len(t), 1))
    q[:, 0] = 2.70 + 0.5 * (t - t[-1])
    assert check_joint_motion(t, q, limits=PANDA, derivatives=("velocity",)).ok
    fr3 = check_joint_motion(t, q, limits=FR3, derivatives=("velocity",))
    assert {(v.signal, v.joint) for v in fr3.violations} == {("velocity", 1)}


def test_payload_in_the_flange_frame_round_trips_to_the_hand() -> None:
    panda = load_panda_model()
    payload = scalpel_payload(panda)
    transform = flange_to_hand(panda)
    np.testing.assert_allclose(transform.actInv(payload.com_flange),
                               panda.scalpel.com_position, atol=1e-12)
    inertia = payload.inertia_flange
    np.testing.assert_allclose(inertia, inertia.T, atol=1e-15)
    np.testing.assert_allclose(np.linalg.eigvalsh(inertia),
                               np.linalg.eigvalsh(panda.scalpel.inertia_in_hand), rtol=1e-10)
    mass, com, flat = payload.set_load_arguments()
    np.testing.assert_allclose(com, payload.com_flange)
    assert mass == pytest.approx(panda.scalpel.mass)
    np.testing.assert_allclose(np.reshape(flat, (3, 3), order="F"), inertia)


def test_external_wrench_round_trips_from_the_stiffness_frame_to_the_blade_frame() -> None:
    panda = load_panda_model()
    rng = np.random.default_rng(1)
    q = panda.q_home + rng.uniform(-0.2, 0.2, (5, 7))
    # Some K frame on the flange: EE 0.1034 m along z, K a further offset and rotation.
    f_t_ee = pin.SE3(pin.rpy.rpyToMatrix(0, 0, -np.pi / 4), np.array([0, 0, 0.1034]))
    ee_t_k = pin.SE3(pin.rpy.rpyToMatrix(0.1, -0.2, 0.3), np.array([0.01, -0.02, 0.03]))
    flange_stiffness = flange_to_stiffness(f_t_ee.homogeneous.flatten(order="F").tolist(),
                                           ee_t_k.homogeneous.flatten(order="F").tolist())
    force_b = rng.normal(size=(5, 3))
    torque_b = rng.normal(size=(5, 3))
    wrench_base = np.empty((5, 6))
    data = panda.model.createData()
    for k in range(5):  # the same wrench, moved to K and into base axes independently
        pin.framesForwardKinematics(panda.model, data, q[k])
        blade = data.oMf[panda.blade_frame_id]
        mount = data.oMf[panda.mount_frame_id].translation
        k_origin = (data.oMf[panda.model.getFrameId(FLANGE_FRAME)] * f_t_ee * ee_t_k).translation
        f = blade.rotation @ force_b[k]
        wrench_base[k, :3] = f
        wrench_base[k, 3:] = blade.rotation @ torque_b[k] + np.cross(mount - k_origin, f)
    force, torque = wrench_at_mount_in_blade(panda, q, wrench_base, flange_stiffness)
    np.testing.assert_allclose(force, force_b, atol=1e-12)
    np.testing.assert_allclose(torque, torque_b, atol=1e-12)


def test_approach_is_rest_to_rest_slow_and_checked() -> None:
    q_from = load_panda_model().q_home
    q_to = q_from + np.array([0.3, -0.2, 0.1, 0.25, -0.4, 0.2, 0.5])
    approach = plan_approach(q_from, q_to, FR3)
    np.testing.assert_array_equal(approach.q[0], q_from)
    np.testing.assert_array_equal(approach.q[-1], q_to)
    settings = ApproachSettings()
    velocity = np.diff(approach.q, axis=0) / 1e-3
    assert np.all(np.abs(velocity) <= settings.velocity_fraction * FR3.qd_max * 1.001)
    assert np.all(np.abs(approach.qd[[0, -1]]) == 0.0)
    check_approach(approach, FR3)  # does not raise
    standing_outside = q_from.copy()
    standing_outside[5] = 0.3  # a Panda may stand there, not an FR3
    with pytest.raises(LimitViolation, match="fr3"):
        check_approach(plan_approach(standing_outside, q_from, FR3), FR3)
    assert len(plan_approach(q_to, q_to, FR3)) == 1


class _FakeState:
    """What the executor reads of a Franka standing idle at ``q``."""

    def __init__(self, q: np.ndarray) -> None:
        self.q = q.tolist()
        self.dq = [0.0] * 7
        self.tau_J = [0.0] * 7
        self.tau_J_d = [0.0] * 7
        self.O_F_ext_hat_K = [0.0] * 6
        self.control_command_success_rate = 1.0
        self.robot_mode = pylibfranka.RobotMode.Idle
        self.current_errors = "[]"
        identity = np.eye(4).flatten(order="F").tolist()
        self.F_T_EE = identity
        self.EE_T_K = identity


class _FakeRobot:
    """A robot whose control session raises ``error`` after ``ticks`` commands."""

    def __init__(self, q: np.ndarray, error: BaseException, ticks: int) -> None:
        self.state, self.error, self.ticks = _FakeState(q), error, ticks
        self.configured: list[str] = []

    def read_once(self) -> _FakeState:
        return self.state

    def set_collision_behavior(self, *args: object) -> None:
        self.configured.append("collision")

    def set_load(self, *args: object) -> None:
        self.configured.append("load")

    def set_joint_impedance(self, *args: object) -> None:
        self.configured.append("impedance")

    def stop(self) -> None:
        self.configured.append("stop")

    def start_joint_position_control(self, mode: object) -> _FakeRobot:
        if self.ticks == 0:
            raise self.error
        self.configured.append("start")
        return self

    def readOnce(self) -> tuple[_FakeState, _Period]:  # libfranka's name
        if self.ticks == 0:
            raise self.error
        self.ticks -= 1
        return self.state, _Period()

    def writeOnce(self, command: object) -> None:  # libfranka's name
        pass


class _Period:
    def to_sec(self) -> float:
        return 1e-3


def _fake_run(monkeypatch: pytest.MonkeyPatch, error: BaseException, ticks: int,
              confirm: Callable[[str], bool] | None = None
              ) -> tuple[_FakeRobot, ExecutionRefused]:
    from dataclasses import replace

    from cutctl.fci import executor as fci_executor
    from cutctl.robot.execution import JointReference

    panda = replace(load_panda_model(), limits=FR3)
    q = panda.q_home
    robot = _FakeRobot(q, error, ticks)
    monkeypatch.setattr(fci_executor, "probe", lambda *a, **k: 10)
    monkeypatch.setattr(fci_executor, "client_connector",
                        lambda model: lambda *a: PylibfrankaClient(pylibfranka, robot))
    m = 100
    zeros = np.zeros((m, 7))
    reference = JointReference(np.arange(m) * 1e-3, np.tile(q, (m, 1)), zeros, zeros)
    run = fci_executor.FciExecutor("192.0.2.1", panda,
                                   fci_executor.FciSettings(realtime=True), confirm)
    with pytest.raises(ExecutionRefused) as raised:
        run.run(reference)
    return robot, raised.value


def test_realtime_refusal_at_the_session_start_names_the_flag(
        monkeypatch: pytest.MonkeyPatch) -> None:
    robot, refused = _fake_run(monkeypatch, pylibfranka.RealtimeException(
        "libfranka: unable to set realtime scheduling: Operation not permitted"), 0)
    assert "--no-realtime" in refused.reason and "\n" not in refused.reason
    assert robot.configured == ["collision", "load", "impedance"]  # set before motion


def test_reflex_mid_run_keeps_the_log_until_then(monkeypatch: pytest.MonkeyPatch) -> None:
    robot, fault = _fake_run(monkeypatch, pylibfranka.ControlException(
        "libfranka: Move command aborted: motion aborted by reflex! [\"joint_reflex\"]"), 40)
    assert isinstance(fault, ExecutionFault)
    assert fault.reason.startswith("libfranka: Move command aborted")
    assert "t = 0.040 s into the excision" in fault.reason
    assert fault.record is not None and len(fault.record.t) == 40
    assert "stop" not in robot.configured  # the robot stopped itself (no blocking stop)


def test_realtime_exception_mid_run_keeps_the_log(monkeypatch: pytest.MonkeyPatch) -> None:
    """A real-time exception once the session runs is a fault with the partial log, not
    a refusal (the robot moved) and not an exception without a report."""
    robot, fault = _fake_run(monkeypatch, pylibfranka.RealtimeException(
        "libfranka: real-time loop missed its deadline"), 25)
    assert isinstance(fault, ExecutionFault)
    assert "t = 0.025 s into the excision" in fault.reason and "--no-realtime" not in \
        fault.reason
    assert fault.record is not None and len(fault.record.t) == 25
    assert fault.details["exception"] == "RealtimeException"
    assert "stop" not in robot.configured


def test_second_ctrl_c_while_stopping_still_reports(monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C in the loop, then again during Robot.stop: the fault is still reported with
    the log until the first one."""

    def stop_interrupted(self: _FakeRobot) -> None:
        self.configured.append("stop")
        raise KeyboardInterrupt

    monkeypatch.setattr(_FakeRobot, "stop", stop_interrupted)
    robot, fault = _fake_run(monkeypatch, KeyboardInterrupt(), 30)
    assert isinstance(fault, ExecutionFault)
    assert fault.reason.startswith("interrupted (Ctrl-C)")
    assert fault.record is not None and len(fault.record.t) == 30
    assert robot.configured[-1] == "stop"  # the stop was asked for


def test_nothing_is_configured_or_moved_without_confirmation(
        monkeypatch: pytest.MonkeyPatch) -> None:
    asked: list[str] = []

    def decline(summary: str) -> bool:
        asked.append(summary)
        return False

    robot, refused = _fake_run(monkeypatch, RuntimeError("unused"), 100, decline)
    assert not isinstance(refused, ExecutionFault)
    assert refused.details["stage"] == "confirm" and "nothing moved" in refused.reason
    assert len(asked) == 1 and "fr3" in asked[0] and "approach" in asked[0]
    assert robot.configured == []  # no thresholds, no payload, no control session
    assert robot.ticks == 100  # not one state read in a control loop

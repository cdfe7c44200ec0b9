"""The two FCI clients: which model takes which, the refusals of the other generation,
and the Panda client at its API boundary.

No simulator speaks the Panda's FCI (libfranka 0.9, protocol 5): franky-sim and
franka-sim 1.1.7 both speak protocol 10 (franka-sim's ``protocol_version=5`` only picks
the FER's limit tables). So panda-python's adapter is checked against a recording double
of ``panda_py.libfranka`` that calls the control callback as libfranka 0.9 does (once a
cycle, a fresh state, until a command says ``motion_finished``): the calls it makes,
their arguments and every command. The refusals run the real libraries against a
process that answers libfranka's Connect as a robot of the other generation does
(:mod:`tests.fci.fake_fci`), and against franky-sim (an FR3).
"""

from __future__ import annotations

import contextlib
import gc
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from cutctl.cli import main
from cutctl.errors import ExecutionFault, InputError
from cutctl.fci import client_panda_py, connection, executor
from cutctl.fci.client import check_generation, generation_of
from cutctl.fci.connection import probe
from cutctl.fci.control import ImpedanceLawGains, TorqueImpedanceLaw
from cutctl.fci.payload import CollisionThresholds, scalpel_payload
from cutctl.robot.execution import JointReference
from cutctl.robot.limits import PANDA_JOINT_LIMITS
from cutctl.robot.panda import load_panda_model

from .conftest import short_trajectory

FAKE_FCI = Path(__file__).with_name("fake_fci.py")


@contextlib.contextmanager
def fake_robot(protocol: int) -> Iterator[str]:
    """A process answering libfranka's Connect as a robot of FCI ``protocol``; its host."""
    process = subprocess.Popen([sys.executable, str(FAKE_FCI), str(protocol)],
                               stdout=subprocess.PIPE, text=True)
    try:
        assert process.stdout is not None
        line = process.stdout.readline()
        assert line.startswith("listening on "), line
        yield line.split()[-1]
    finally:
        process.kill()
        process.wait(10.0)


# -- a recording double of panda_py.libfranka (libfranka 0.9's callback API) ---------------

class _Mode:
    def __init__(self, name: str) -> None:
        self.name = name


class _State:
    """A Panda's state: q follows the last position command (or integrates the torque)."""

    def __init__(self, q: np.ndarray, dq: np.ndarray, tau_J_d: list[float]) -> None:
        self.q, self.dq = q.tolist(), dq.tolist()
        self.tau_J = [0.0] * 7
        self.tau_J_d = list(tau_J_d)
        self.O_F_ext_hat_K = [0.0] * 6
        self.control_command_success_rate = 1.0
        self.robot_mode = _Mode("kIdle")
        self.current_errors = "[]"
        identity = np.eye(4).flatten(order="F").tolist()
        self.F_T_EE, self.EE_T_K = identity, identity


class _Duration:
    def __init__(self, ms: int) -> None:
        self.ms = ms

    def to_sec(self) -> float:
        return self.ms * 1e-3


class _Command:
    def __init__(self, values: list[float]) -> None:
        assert len(values) == 7 and all(isinstance(v, float) for v in values)
        self.values = list(values)
        self.motion_finished = False


class _Model:
    """A constant diagonal inertia and zero Coriolis torque."""

    inertia = np.diag([0.6, 0.5, 0.4, 0.3, 0.2, 0.1, 0.05])

    def mass(self, state: _State) -> list[float]:
        return self.inertia.flatten(order="F").tolist()

    def coriolis(self, state: _State) -> list[float]:
        return [0.0] * 7


class _Robot:
    """Records every call; runs a callback session like libfranka 0.9's control loop."""

    raise_after: int | None = None  # ticks, then raise ``error`` from the loop
    error: BaseException = RuntimeError("unused")
    stop_raises: BaseException | None = None

    def __init__(self, host: str, config: str) -> None:
        self.calls: list[tuple[str, Any]] = [("Robot", (host, config))]
        self.q = load_panda_model().q_home.copy()
        self.commands: list[_Command] = []
        _Robot.last = self

    last: _Robot

    def read_once(self) -> _State:
        self.calls.append(("read_once", None))
        return _State(self.q, np.zeros(7), [0.0] * 7)

    def set_collision_behavior(self, *args: list[float]) -> None:
        self.calls.append(("set_collision_behavior", args))

    def set_load(self, *args: Any) -> None:
        self.calls.append(("set_load", args))

    def set_joint_impedance(self, stiffness: list[float]) -> None:
        self.calls.append(("set_joint_impedance", stiffness))

    def load_model(self) -> _Model:
        self.calls.append(("load_model", None))
        return _Model()

    def stop(self) -> None:
        self.calls.append(("stop", None))
        if self.stop_raises is not None:
            raise self.stop_raises

    def _loop(self, callback: Any, position: bool) -> None:
        self.gc_during = (gc.isenabled(), gc.get_freeze_count())
        k, tau_d = 0, [0.0] * 7
        while True:
            if self.raise_after is not None and k == self.raise_after:
                raise self.error
            state = _State(self.q, np.zeros(7), tau_d)
            command = callback(state, _Duration(0 if k == 0 else 1))
            self.commands.append(command)
            if position:
                self.q = np.array(command.values)
            else:
                tau_d = command.values
            k += 1
            if command.motion_finished:
                return

    def control_joint_position(self, callback: Any, controller_mode: str, *,
                               limit_rate: bool, cutoff_frequency: float) -> None:
        self.calls.append(("control_joint_position",
                           (controller_mode, limit_rate, cutoff_frequency)))
        self._loop(callback, position=True)

    def control(self, callback: Any, *, limit_rate: bool, cutoff_frequency: float) -> None:
        self.calls.append(("control", (limit_rate, cutoff_frequency)))
        self._loop(callback, position=False)


def _fake_panda_py() -> SimpleNamespace:
    libfranka = SimpleNamespace(
        Robot=_Robot, JointPositions=_Command, Torques=_Command,
        ControllerMode=SimpleNamespace(JointImpedance="JointImpedance"),
        RealtimeConfig=SimpleNamespace(kEnforce="kEnforce", kIgnore="kIgnore"))
    return SimpleNamespace(libfranka=libfranka, __version__="1.1.1",
                           IncompatibleVersionError=type("IncompatibleVersionError",
                                                         (RuntimeError,), {}))


def _reference(m: int = 120) -> JointReference:
    """A small joint sine from the home configuration, m ticks."""
    q0 = load_panda_model().q_home
    t = np.arange(m) * 1e-3
    wave = 0.02 * np.sin(2 * np.pi * t / (m * 1e-3))[:, None] * np.array([1, 0, 0, 1, 0, 0, 0])
    rate = np.gradient(wave, t, axis=0)
    return JointReference(t, q0 + wave, rate, np.gradient(rate, t, axis=0))


def _run_panda(monkeypatch: pytest.MonkeyPatch, control: str,
               reference: JointReference | None = None) -> tuple[Any, _Robot]:
    fake = _fake_panda_py()
    monkeypatch.setattr(client_panda_py, "import_panda_py", lambda: fake)
    monkeypatch.setattr(executor, "probe", lambda *a, **k: 5)
    panda = replace(load_panda_model(), limits=PANDA_JOINT_LIMITS)
    run = executor.FciExecutor("192.0.2.5", panda,
                               executor.FciSettings(control=control, realtime=True))
    reference = reference or _reference()
    return run.run(reference), _Robot.last


def test_panda_position_session_makes_libfranka_0_9s_calls(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Connect with real time enforced, configure before motion (thresholds, payload,
    joint impedance), one joint-position session, rate limiter and filter off, every
    command the plan's q (approach + excision), the last one finishing the motion."""
    reference = _reference()
    record, robot = _run_panda(monkeypatch, "position", reference)
    names = [name for name, _ in robot.calls]
    assert names == ["Robot", "read_once", "set_collision_behavior", "set_load",
                     "set_joint_impedance", "control_joint_position"]
    args = dict(robot.calls)
    assert args["Robot"] == ("192.0.2.5", "kEnforce")
    c = CollisionThresholds()
    assert args["set_collision_behavior"] == (list(c.lower_torque), list(c.upper_torque),
                                              list(c.lower_force), list(c.upper_force))
    mass, com, inertia = scalpel_payload(load_panda_model()).set_load_arguments()
    assert args["set_load"][0] == pytest.approx(mass)
    np.testing.assert_allclose(args["set_load"][1], com)
    np.testing.assert_allclose(args["set_load"][2], inertia)
    assert args["set_joint_impedance"] == list(executor.JOINT_IMPEDANCE)
    assert args["control_joint_position"] == ("JointImpedance", False, 1000.0)
    sent = np.array([command.values for command in robot.commands])
    n_approach = record.report["fci"]["approach"]["ticks"]
    assert len(sent) == n_approach + len(reference.t)
    np.testing.assert_allclose(sent[n_approach:], reference.q, atol=1e-12)
    assert [command.motion_finished for command in robot.commands].count(True) == 1
    assert robot.commands[-1].motion_finished
    # The log is the state read at each tick (before its command): q lags one command.
    np.testing.assert_allclose(record.q[1:], sent[n_approach:-1], atol=1e-12)
    fci = record.report["fci"]
    assert fci["client"] == {"package": "panda-python", "version": "1.1.1",
                             "libfranka": client_panda_py.bundled_libfranka(), "protocol": 5}
    assert fci["robot_model"] == "panda" and fci["lost_cycles"] == 0
    # No garbage collection in the loop: disabled, the heap frozen; restored after.
    assert robot.gc_during[0] is False and robot.gc_during[1] > 0
    assert gc.isenabled() and gc.get_freeze_count() == 0
    assert set(fci["tick_us"]["own"]) == {"median", "p99", "p99.9", "max"}


def test_panda_torque_session_sends_the_laws_torques(monkeypatch: pytest.MonkeyPatch) -> None:
    """Torque mode: libfranka's Model is loaded, one torque session with the limiter and
    filter off, no joint impedance set, and every command is the law's torque for the
    state the callback received (replayed through the same law)."""
    record, robot = _run_panda(monkeypatch, "torque")
    names = [name for name, _ in robot.calls]
    assert names == ["Robot", "read_once", "set_collision_behavior", "set_load",
                     "load_model", "control"]
    assert dict(robot.calls)["control"] == (False, 1000.0)
    sent = np.array([command.values for command in robot.commands])
    law = TorqueImpedanceLaw(ImpedanceLawGains(), PANDA_JOINT_LIMITS)
    n_approach = record.report["fci"]["approach"]["ticks"]
    reference = _reference()
    q0 = load_panda_model().q_home
    for k in range(len(sent)):
        q_ref = reference.q[k - n_approach] if k >= n_approach else q0
        qd_ref = reference.qd[k - n_approach] if k >= n_approach else np.zeros(7)
        qdd_ref = reference.qdd[k - n_approach] if k >= n_approach else np.zeros(7)
        expected = law.compute(_Model.inertia, np.zeros(7), q0, np.zeros(7), q_ref, qd_ref,
                               qdd_ref)
        np.testing.assert_allclose(sent[k], expected, atol=1e-9)
    assert np.abs(sent).max() > 0.01  # the sine needs torque: the check is not vacuous
    np.testing.assert_allclose(record.extra["tau_command"], sent[n_approach:], atol=1e-12)
    # The torque-rate check's tau_desired is tau_J_d as the robot reports it: here (the
    # double applies each command at once) the command of the tick before.
    applied = np.vstack([np.zeros((1, 7)), sent[:-1]])  # tau_J_d: zero before the first
    np.testing.assert_allclose(record.extra["tau_desired"], applied[n_approach:], atol=1e-12)


def test_panda_reflex_keeps_the_log_and_sends_no_stop(monkeypatch: pytest.MonkeyPatch) -> None:
    """libfranka 0.9 raises its errors as RuntimeError('libfranka: ...'): a reflex 50
    ticks in is a fault with the 50 states read, and no stop (the robot stopped)."""
    monkeypatch.setattr(_Robot, "raise_after", 50)
    monkeypatch.setattr(_Robot, "error", RuntimeError(
        "libfranka: Move command aborted: motion aborted by reflex! [\"joint_reflex\"]"))
    with pytest.raises(ExecutionFault) as fault:
        _run_panda(monkeypatch, "position")
    assert fault.value.reason.startswith("libfranka: Move command aborted")
    assert fault.value.details["ticks"] == 50
    assert "stop" not in [name for name, _ in _Robot.last.calls]


def test_panda_ctrl_c_twice_stops_and_still_reports(monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C in the callback (libfranka cancels the motion and re-raises it), then again
    during stop: a fault with the log so far; the stop was asked for."""
    monkeypatch.setattr(_Robot, "raise_after", 30)
    monkeypatch.setattr(_Robot, "error", KeyboardInterrupt())
    monkeypatch.setattr(_Robot, "stop_raises", KeyboardInterrupt())
    with pytest.raises(ExecutionFault) as fault:
        _run_panda(monkeypatch, "position")
    assert fault.value.reason.startswith("interrupted (Ctrl-C)")
    assert fault.value.details["ticks"] == 30
    assert [name for name, _ in _Robot.last.calls][-1] == "stop"


# -- which robot, which client ---------------------------------------------------------------

def test_protocol_generations() -> None:
    assert [generation_of(v) for v in (3, 4, 5, 6, 9, 10)] == ["panda"] * 3 + ["fr3"] * 3
    check_generation("h", "panda", 5)
    check_generation("h", "fr3", 10)
    check_generation("h", "fr3", None)  # unknown: the library's own check decides
    with pytest.raises(InputError, match=r"--robot-model fr3 \(pip install -e \"\.\[robot\]"):
        check_generation("h", "panda", 10)
    with pytest.raises(InputError, match=r"--robot-model panda \(pip install -e \"\.\[panda\]"):
        check_generation("h", "fr3", 5)


@pytest.mark.parametrize("protocol", [5, 10])
def test_probe_reads_the_robots_protocol(protocol: int) -> None:
    with fake_robot(protocol) as host:
        assert probe(host, timeout_s=5.0) == protocol


def test_panda_pys_libfranka_refuses_an_fr3_in_one_line() -> None:
    """panda-python itself (no probe) against a protocol-10 robot: its version error
    becomes the one-line refusal naming fr3 and its extra."""
    pytest.importorskip("panda_py")
    with fake_robot(10) as host, pytest.raises(InputError) as refused:
        client_panda_py.connect(host, False, None)
    reason = str(refused.value)
    assert "\n" not in reason and "protocol 10" in reason and "an FR3" in reason
    assert "--robot-model fr3" in reason and ".[robot]" in reason


def test_pylibfranka_refuses_a_panda_in_one_line() -> None:
    """pylibfranka itself (no probe) against a protocol-5 robot: one line naming panda."""
    pylibfranka_client = pytest.importorskip("cutctl.fci.client_pylibfranka")
    with fake_robot(5) as host, pytest.raises(InputError) as refused:
        pylibfranka_client.connect(host, False, None)
    reason = str(refused.value)
    assert "\n" not in reason and "protocol 5" in reason and "Panda" in reason
    assert "--robot-model panda" in reason and ".[panda]" in reason


def _execute(tmp_path: Path, host: str, model: str,
             flags: tuple[str, ...] = ("--no-realtime", "--yes")) -> tuple[int, Path]:
    out = tmp_path / "run"
    code = main(["execute", str(short_trajectory(tmp_path / "short.npz")), "--out", str(out),
                 "--robot", host, "--robot-model", model, *flags, "--no-plots", "--quiet"])
    return code, out


def _one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cutctl: error: "), captured.err
    assert "Traceback" not in captured.err + captured.out
    return lines[0]


@pytest.mark.parametrize("flags", [("--no-realtime", "--yes"), ()])
def test_panda_model_at_franky_sim_is_refused(franky_sim_host: str, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str],
                                              flags: tuple[str, ...]) -> None:
    """``--robot-model panda`` at franky-sim (an FR3): exit 2, one line naming the
    mismatch and the model and extra to use, nothing written; with or without --yes
    (the mismatch comes before the confirmation check)."""
    pytest.importorskip("panda_py")
    code, out = _execute(tmp_path, franky_sim_host, "panda", flags)
    line = _one_line_error(capsys)
    assert code == 2
    assert "FCI protocol 10" in line and "an FR3" in line and "--robot-model fr3" in line
    assert not (out / "report.json").exists() and not (out / "log.npz").exists()


def test_fr3_model_at_a_panda_is_refused(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("pylibfranka")
    with fake_robot(5) as host:
        code, out = _execute(tmp_path, host, "fr3")
    line = _one_line_error(capsys)
    assert code == 2 and "a Panda/FER" in line and "--robot-model panda" in line
    assert not (out / "report.json").exists()


@pytest.mark.parametrize(("model", "module", "extra"), [("panda", "panda_py", "panda"),
                                                        ("fr3", "pylibfranka", "robot")])
def test_model_whose_client_is_missing_is_refused(
        model: str, module: str, extra: str, tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(sys.modules, module, None)  # import fails as if not installed

    def no_connection(*args: object, **kwargs: object) -> None:
        raise AssertionError("connected although the client is missing")

    monkeypatch.setattr(executor, "probe", no_connection)
    code, out = _execute(tmp_path, "192.0.2.7", model)
    line = _one_line_error(capsys)
    assert code == 2 and f"--robot-model {model} needs" in line
    assert f'pip install -e ".[{extra}]"' in line
    assert not (out / "report.json").exists()


# -- the fault paths, end to end through ``cutctl execute`` ----------------------------------

def _execute_fake_panda(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, *,
                        raise_after: int, error: BaseException,
                        stop_raises: BaseException | None = None,
                        offset: float = 0.0) -> tuple[int, dict[str, Any], dict[str, Any]]:
    """``cutctl execute --robot-model panda`` on the recording Panda, standing ``offset``
    rad away on joint 1 (a longer approach), raising ``error`` after ``raise_after``
    ticks of the session."""
    import json

    fake = _fake_panda_py()
    monkeypatch.setattr(client_panda_py, "import_panda_py", lambda: fake)
    monkeypatch.setattr(executor, "probe", lambda *a, **k: 5)
    monkeypatch.setattr(connection, "probe", lambda *a, **k: 5)  # the command line's check
    monkeypatch.setattr(_Robot, "raise_after", raise_after)
    monkeypatch.setattr(_Robot, "error", error)
    monkeypatch.setattr(_Robot, "stop_raises", stop_raises)
    real_init = _Robot.__init__

    def init(self: _Robot, host: str, config: str) -> None:
        real_init(self, host, config)
        self.q[0] += offset

    monkeypatch.setattr(_Robot, "__init__", init)
    code, out = _execute(tmp_path, "192.0.2.9", "panda")
    report = json.loads((out / "report.json").read_text())
    with np.load(out / "log.npz", allow_pickle=False) as archive:
        log = {key: archive[key] for key in archive.files}
    return code, report, log


def test_reflex_during_the_approach_keeps_the_measured_approach(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A reflex 40 ticks into the approach (before any excision sample): exit 3, a
    failed report naming the approach, and the 40 measured approach states in the log."""
    code, report, log = _execute_fake_panda(
        tmp_path, monkeypatch, raise_after=40, offset=0.05, error=RuntimeError(
            "libfranka: Move command aborted: motion aborted by reflex! "
            "[\"joint_velocity_violation\"]"))
    assert code == 3 and report["status"] == "failed"
    assert "during the approach (40 of" in report["error"]
    assert log["approach_q"].shape == (40, 7) and log["approach_t"].shape == (40,)
    assert abs(log["approach_q"][0, 0] - (load_panda_model().q_home[0] + 0.05)) < 1e-12
    assert "q_ref" in log  # the plan is kept beside it


def test_realtime_exception_mid_excision_keeps_log_and_report(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """libfranka's real-time error once the session runs: a fault (exit 3) with the
    partial log and the failed report, not a refusal."""
    code, report, log = _execute_fake_panda(
        tmp_path, monkeypatch, raise_after=300, error=RuntimeError(
            "libfranka: unable to set realtime scheduling: Operation not permitted"))
    approach = report["execution"]["fci"]["approach"]["ticks"]
    assert code == 3 and report["status"] == "failed"
    assert report["error"].startswith("libfranka: unable to set realtime")
    assert "--no-realtime" not in report["error"] and "into the excision" in report["error"]
    assert len(log["q"]) == 300 - approach and len(log["t"]) == len(log["q"])


def test_second_ctrl_c_during_the_stop_still_reports_exit_3(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    code, report, log = _execute_fake_panda(tmp_path, monkeypatch, raise_after=250,
                                            error=KeyboardInterrupt(),
                                            stop_raises=KeyboardInterrupt())
    approach = report["execution"]["fci"]["approach"]["ticks"]
    assert code == 3 and report["error"].startswith("interrupted (Ctrl-C)")
    assert len(log["q"]) == 250 - approach
    assert report["execution"]["fci"]["client"]["package"] == "panda-python"


def test_ctrl_c_while_the_failed_record_is_made_still_reports(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A real SIGINT (a second Ctrl-C) while the partial log is being turned into the
    record (blade poses, wrench) is held: exit 3 with the failed report, not an
    interrupted run without one."""
    import os
    import signal

    real = executor.wrench_at_mount_in_blade

    def interrupted_wrench(*args: Any) -> Any:
        os.kill(os.getpid(), signal.SIGINT)
        return real(*args)

    monkeypatch.setattr(executor, "wrench_at_mount_in_blade", interrupted_wrench)
    code, report, _ = _execute_fake_panda(tmp_path, monkeypatch, raise_after=250,
                                            error=KeyboardInterrupt())
    assert code == 3 and report["error"].startswith("interrupted (Ctrl-C)")
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored

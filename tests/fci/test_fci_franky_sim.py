"""End to end over the FCI against franky-sim (a MuJoCo FR3 speaking the libfranka
protocol): ``cutctl execute --robot HOST --robot-model fr3 --no-realtime --yes``.

franky-sim paces itself at 1 kHz of wall time, so these use a 3 s plan (a 0.5 s
free-space move from the home blade pose) except one run of the shipped example per
control mode. franky-sim's FR3 has the Panda's joint origins, so the blade pose from
the measured q is the executed pose. (It reports a zero external wrench.)
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cutctl.cli import main
from cutctl.execute import pipeline
from cutctl.execute.outputs import LOG_KEYS
from cutctl.robot.limits import FR3_JOINT_LIMITS
from cutctl.robot.panda import load_panda_model
from cutctl.spatial import quaternion_to_matrix
from cutctl.trajectory import load_trajectory

from .conftest import short_trajectory, start_franky_sim

# No pylibfranka wheel for CPython 3.13 (the dev extra leaves it out there).
pylibfranka = pytest.importorskip("pylibfranka")

EXAMPLE = Path(__file__).resolve().parents[2] / "trajectories" / "example.npz"
ROBOT_FLAGS = ("--robot-model", "fr3", "--no-realtime", "--yes", "--no-plots", "--quiet")


def _execute(trajectory: Path, host: str, out: Path, *extra: str) -> tuple[int, dict[str, Any]]:
    code = main(["execute", str(trajectory), "--out", str(out), "--robot", host,
                 *ROBOT_FLAGS, *extra])
    return code, json.loads((out / "report.json").read_text())


def _log(out: Path) -> dict[str, np.ndarray]:
    with np.load(out / "log.npz", allow_pickle=False) as archive:
        return {key: archive[key] for key in archive.files}


def _robot_q(host: str) -> np.ndarray:
    robot = pylibfranka.Robot(host, pylibfranka.RealtimeConfig.kIgnore)
    try:
        return np.asarray(robot.read_once().q)
    finally:
        del robot


def _assert_robot_run(code: int, report: dict[str, Any], log: dict[str, np.ndarray],
                      control: str) -> dict[str, Any]:
    assert code == 0, report["error"]
    assert report["status"] == "ok" and report["executor"] == "fci"
    assert report["robot_model"] == "fr3"
    fci = report["execution"]["fci"]
    assert fci["control"] == control and fci["libfranka_errors"] == []
    # franky-sim reports 1.0 on every tick: this checks that the rate is read and reported.
    assert fci["command_success_rate"]["min"] >= 0.99
    assert report["limits"]["ok"], report["limits"]["violations"]
    assert set(LOG_KEYS) - {"phase"} <= set(log)
    m = len(log["t"])
    for key, width in (("q", 7), ("qd", 7), ("tau", 7), ("pose_sim", 7), ("force", 3),
                       ("torque", 3)):
        assert log[key].shape == (m, width) and np.all(np.isfinite(log[key])), key
    # pose_sim is the blade pose of the measured q through the IK's Pinocchio model.
    panda = load_panda_model()
    for k in np.linspace(0, m - 1, 5).astype(int):
        position, rotation = panda.blade_pose_phantom(log["q"][k])
        np.testing.assert_allclose(log["pose_sim"][k, :3], position, atol=1e-9)
        np.testing.assert_allclose(quaternion_to_matrix(log["pose_sim"][k, 3:]), rotation,
                                   atol=1e-9)
    # Within the FR3's limits, position-dependent velocity included.
    lower, upper = FR3_JOINT_LIMITS.velocity_bounds(log["q"])
    assert np.all(log["q"] > FR3_JOINT_LIMITS.q_min) and np.all(log["q"] < FR3_JOINT_LIMITS.q_max)
    assert np.all(log["qd"] <= upper) and np.all(log["qd"] >= lower)
    return fci


@pytest.mark.parametrize("control", ["torque"])  # position: the example (wall-time budget)
def test_short_run_tracks_the_reference(franky_sim_host: str, tmp_path: Path,
                                        control: str) -> None:
    code, report = _execute(short_trajectory(tmp_path / "short.npz"), franky_sim_host,
                            tmp_path / "run", "--control", control)
    log = _log(tmp_path / "run")
    fci = _assert_robot_run(code, report, log, control)
    _assert_tracking(report, log, control, max_mm=2.0)
    assert fci["approach"]["max_joint_error_rad"] < 0.05
    if control == "torque":
        assert fci["torque_command"]["saturated_ticks"] == 0


@pytest.mark.parametrize("control", ["position", "torque"])
def test_example_executes_over_the_fci(franky_sim_host: str, tmp_path: Path,
                                       control: str) -> None:
    code, report = _execute(EXAMPLE, franky_sim_host, tmp_path / "run", "--control", control)
    log = _log(tmp_path / "run")
    _assert_robot_run(code, report, log, control)
    assert len(log["t"]) == report["plan"]["samples"]
    # Torque mode: franky-sim's joints have armature (0.195 kg m^2) and Coulomb friction
    # (1.14 N m) that the Model the law uses leaves out; their error peaks where the wrist
    # starts to turn, so the example is held to 2 mm in RMS and 3 mm at worst.
    _assert_tracking(report, log, control, max_mm=3.0, rms_mm=2.0)


def _assert_tracking(report: dict[str, Any], log: dict[str, np.ndarray], control: str,
                     max_mm: float, rms_mm: float | None = None) -> None:
    error = report["execution"]["position_error_mm"]
    if control == "torque":  # cutctl's joint impedance law
        assert error["max"] < max_mm
        assert rms_mm is None or error["rms"] < rms_mm
        return
    # Position mode: franky-sim's joint "impedance" damps the measured velocity, not the
    # error's, tau = Kp (q_d - q) - Kv qd, so it lags a moving reference by Kv / Kp =
    # 0.1 s: the blade error is that lag times the blade speed. A delay of cutctl's stream
    # (lost or late ticks) would add to it.
    speed = np.linalg.norm(np.gradient(log["pose_cmd"][:, :3], log["t"], axis=0), axis=1)
    moving = speed > 5e-3
    lag = np.linalg.norm(log["pose_sim"][:, :3] - log["pose_cmd"][:, :3], axis=1)
    assert 0.07 < np.median(lag[moving] / speed[moving]) < 0.13
    assert lag[-1] < max_mm * 1e-3  # settled at the end of the plan (its end dwell)


def _bumped_ik(amplitude: float) -> Any:
    """The real IK, with a smooth 0.6 s bump on joint 7 (peak 15 rad/s^2: under the Panda's
    20 rad/s^2, over the FR3's 10 rad/s^2; jerk ~215 rad/s^3, under both)."""
    real = pipeline.track_pose_trajectory

    def bumped(*args: Any, **kwargs: Any) -> Any:
        ik = real(*args, **kwargs)
        q_ref = ik.q_ref.copy()
        dt = 1e-3
        tau = np.arange(0.0, 0.6 + dt / 2, dt)
        start = 500
        q_ref[start:start + len(tau), 6] += amplitude * np.sin(np.pi * tau / 0.6) ** 4
        qd = np.gradient(q_ref, dt, axis=0)
        return dataclasses.replace(ik, q_ref=q_ref, qd_ref=qd,
                                   qdd_ref=np.gradient(qd, dt, axis=0))
    return bumped


def test_plan_breaking_an_fr3_limit_only_is_refused_before_motion(
        franky_sim_host: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(pipeline, "track_pose_trajectory", _bumped_ik(0.1368))
    trajectory = short_trajectory(tmp_path / "short.npz")
    panda_ok = pipeline.execute_trajectory(load_trajectory(trajectory), dry_run=True)
    assert panda_ok.ok, panda_ok.report["error"]  # no Panda limit broken
    q_before = _robot_q(franky_sim_host)
    code, report = _execute(trajectory, franky_sim_host, tmp_path / "run")
    assert code == 3 and report["status"] == "failed"
    assert "joint 7 acceleration" in report["error"] and "q_ref" in report["error"]
    assert "q" not in _log_keys(tmp_path / "run")  # nothing executed, nothing measured
    np.testing.assert_allclose(_robot_q(franky_sim_host), q_before, atol=1e-4)


def _log_keys(out: Path) -> set[str]:
    if not (out / "log.npz").exists():
        return set()
    with np.load(out / "log.npz", allow_pickle=False) as archive:
        return set(archive.files)


def test_run_without_no_realtime_is_refused_naming_the_flag(franky_sim_host: str,
                                                            tmp_path: Path) -> None:
    if Path("/sys/kernel/realtime").exists():  # a PREEMPT_RT kernel: libfranka accepts
        return
    code = main(["execute", str(short_trajectory(tmp_path / "short.npz")), "--out",
                 str(tmp_path / "run"), "--robot", franky_sim_host, "--robot-model", "fr3",
                 "--yes", "--no-plots", "--quiet"])
    report = json.loads((tmp_path / "run" / "report.json").read_text())
    assert code == 3 and "--no-realtime" in report["error"]
    assert "\n" not in report["error"]


class _AtTick:
    """Counts the position commands of a session and acts once, ``after`` ticks into the
    excision (the approach's length is taken from the executor's own plan)."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch, after: int, action: Any) -> None:
        from cutctl.fci import executor

        self.ticks = 0
        self.approach: int | None = None
        real_plan, real_command = executor.plan_approach, pylibfranka.JointPositions

        def plan(*args: Any, **kwargs: Any) -> Any:
            approach = real_plan(*args, **kwargs)
            self.approach = len(approach) - 1
            return approach

        def command(q: Any) -> Any:
            if self.approach is not None and self.ticks == self.approach + after:
                action()
            self.ticks += 1
            return real_command(q)

        monkeypatch.setattr(executor, "plan_approach", plan)
        monkeypatch.setattr(pylibfranka, "JointPositions", command)


def _terminal_and_yes(monkeypatch: pytest.MonkeyPatch) -> None:
    """Run as if at a terminal whose operator types yes (the prompt path, not --yes)."""
    from cutctl.fci import cli

    class _Terminal:
        def isatty(self) -> bool:
            return True

    monkeypatch.setattr("sys.stdin", _Terminal())
    monkeypatch.setattr(cli, "prompt_confirmation", lambda summary: True)


def test_killing_the_simulator_mid_run_fails_with_a_partial_log(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A private franky-sim, killed (SIGKILL) 500 ticks into the excision: libfranka notices
    the silence (its 1 s receive timeout), exit 3, libfranka's error in the report, the
    log up to the fault."""
    _terminal_and_yes(monkeypatch)
    with start_franky_sim() as (host, process):
        _AtTick(monkeypatch, 500, lambda: os.kill(process.pid, signal.SIGKILL))
        out = tmp_path / "run"
        code = main(["execute", str(short_trajectory(tmp_path / "short.npz")), "--out",
                     str(out), "--robot", host, "--robot-model", "fr3", "--no-realtime",
                     "--no-plots", "--quiet"])
        process.wait(10.0)
    report = json.loads((out / "report.json").read_text())
    assert code == 3 and report["status"] == "failed"
    assert report["error"].startswith("libfranka:") and "into the excision" in report["error"]
    assert report["error_details"]["libfranka_error"]
    log = _log(out)
    m = len(log["t"])
    assert 500 <= m < report["plan"]["samples"]
    assert all(len(log[key]) == m for key in ("q", "qd", "tau", "pose_sim", "q_ref", "pose_cmd"))


def test_ctrl_c_mid_run_stops_the_motion_and_keeps_the_log(
        franky_sim_host: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C (KeyboardInterrupt in the control loop) 300 ticks into the excision: the
    motion is stopped (Robot.stop), exit 3, a failed report, the log so far; the robot
    is idle again afterwards."""
    _terminal_and_yes(monkeypatch)

    def interrupt() -> None:
        raise KeyboardInterrupt

    _AtTick(monkeypatch, 300, interrupt)
    out = tmp_path / "run"
    code = main(["execute", str(short_trajectory(tmp_path / "short.npz")), "--out", str(out),
                 "--robot", franky_sim_host, "--robot-model", "fr3", "--no-realtime",
                 "--no-plots", "--quiet"])
    report = json.loads((out / "report.json").read_text())
    assert code == 3 and report["error"].startswith("interrupted (Ctrl-C)")
    # The log keeps every state read: that of the interrupted tick too (its command was
    # never sent). Position mode follows the robot's time, so each lost cycle before the
    # interruption puts its sample one further than the count of commands.
    lost = report["execution"]["fci"]["lost_cycles"]
    assert 301 <= len(_log(out)["t"]) <= 301 + lost
    robot = pylibfranka.Robot(franky_sim_host, pylibfranka.RealtimeConfig.kIgnore)
    try:
        assert robot.read_once().robot_mode == pylibfranka.RobotMode.Idle
    finally:
        del robot


def test_check_uses_the_chosen_robot_models_limits(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    """``cutctl check --robot-model fr3`` refuses what the robot would refuse (no robot)."""
    monkeypatch.setattr(pipeline, "track_pose_trajectory", _bumped_ik(0.1368))
    trajectory = short_trajectory(tmp_path / "short.npz")
    args = ["check", str(trajectory), "--quiet", "--no-plots"]
    assert main([*args, "--out", str(tmp_path / "panda")]) == 0
    assert main([*args, "--out", str(tmp_path / "fr3"), "--robot-model", "fr3"]) == 3
    report = json.loads((tmp_path / "fr3" / "report.json").read_text())
    assert report["robot_model"] == "fr3" and "joint 7 acceleration" in report["error"]

"""``cutctl bo --robot`` and ``cutctl sweep --robot`` against franky-sim, ``--unattended``:
a 2-iteration BO killed mid-trial and resumed, a sweep of 2 trials, and a trial aborted by
Ctrl-C mid-motion (journaled as aborted, never given to the GP).

A short nominal excision (two 24 mm strokes: a 9.4 s plan) keeps each trial to about a
minute of franky-sim's wall time. franky-sim reports a zero external wrench, so the
``franka`` force has no regimes to fit and every completed trial fails at its features
(``--allow-estimate``): what these tests check is the trial machinery on a robot, the
force itself is the force sources' tests' business.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cutctl.files import load_npz
from cutctl.optimise.bo import gp_training_data
from cutctl.optimise.journal import JOURNAL_NAME, ROLE_ABORTED, ROLE_TRIAL, load_journal
from cutctl.skill.nominal import NominalExcision, nominal_excision
from cutctl.trajectory import save_trajectory

ROBOT = ("--robot-model", "fr3", "--no-realtime", "--yes", "--unattended")
WAIT_S = 900.0  # [s] a trial is ~1 min on a loaded machine


@pytest.fixture(scope="module")
def short_nominal(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("nominal") / "short.npz"
    nominal = NominalExcision(semi_major=0.012, semi_minor=0.004, stroke_duration=2.2,
                              speed_blend_duration=0.4, entry_ramp_duration=0.4,
                              exit_ramp_duration=0.4, transfer_duration=1.0)
    save_trajectory(path, nominal_excision(nominal).trajectory)
    return path


def _command(kind: str, host: str, out: Path, nominal: Path, *extra: str) -> list[str]:
    head = ["bo", "--objective", "max:Smoothness", "--allow-estimate"] if kind == "bo" \
        else ["sweep", "--rho", "1:10:2", "--seeds", "1"]
    return [sys.executable, "-m", "cutctl.cli", *head, "--robot", host, *ROBOT,
            "--nominal", str(nominal), "--out", str(out), "--no-plots", *extra]


def _start(command: list[str]) -> subprocess.Popen[str]:
    return subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=dict(os.environ))


def _wait_for(condition: object, what: str, process: subprocess.Popen[str]) -> None:
    deadline = time.monotonic() + WAIT_S
    while not condition():  # type: ignore[operator]
        if process.poll() is not None:
            raise AssertionError(f"exited {process.returncode} before {what}:\n"
                                 + (process.stdout.read() if process.stdout else ""))
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.2)


def _udp_inodes() -> set[str]:
    """Inodes of the machine's UDP sockets (Linux: /proc/net/udp and udp6)."""
    inodes: set[str] = set()
    for table in ("/proc/net/udp", "/proc/net/udp6"):
        try:
            rows = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        inodes.update(row.split()[9] for row in rows if len(row.split()) > 9)
    return inodes


def _receives_robot_state(pid: int) -> bool:
    """Whether process ``pid`` holds a UDP socket: libfranka's, over which the robot
    streams its state once connected (the motion follows within a second)."""
    udp = _udp_inodes()
    try:
        links = [os.readlink(f"/proc/{pid}/fd/{fd}") for fd in os.listdir(f"/proc/{pid}/fd")]
    except OSError:
        return False
    return any(link.startswith("socket:[") and link[8:-1] in udp for link in links)


def _wait_until_moving(process: subprocess.Popen[str]) -> None:
    """Until the trial's process has received the robot's state for 2 s (connected,
    configured, in its approach), or, where /proc cannot tell, 15 s after the trial's
    plan was written (past the plan and IK, into the motion)."""
    if not Path(f"/proc/{process.pid}/fd").is_dir():
        time.sleep(15.0)
        return
    _wait_for(lambda: _receives_robot_state(process.pid), "the robot's state stream", process)
    time.sleep(1.0)
    _wait_for(lambda: _receives_robot_state(process.pid), "the robot's state stream", process)
    time.sleep(1.0)


def _records(out: Path) -> list[object]:
    path = out / JOURNAL_NAME
    return load_journal(path)[1] if path.is_file() else []


def _trial_dirs(out: Path) -> list[Path]:
    trials = out / "trials"
    return sorted(p for p in trials.iterdir() if p.is_dir()) if trials.is_dir() else []


def _assert_full_run_directory(directory: Path) -> None:
    report = json.loads((directory / "report.json").read_text())
    assert report["executor"] == "fci" and report["robot_model"] == "fr3"
    assert report["execution"]["fci"]["host"]
    log = load_npz(directory / "log.npz")
    assert {"q", "q_ref", "pose_sim", "force", "in_tissue"} <= set(log)
    assert (directory / "traj.npz").is_file()
    assert list(directory.glob("*.png"))  # the figures of every execute


def test_bo_killed_mid_trial_resumes(franky_sim_host: str, short_nominal: Path,
                                     tmp_path: Path) -> None:
    out = tmp_path / "bo"
    command = _command("bo", franky_sim_host, out, short_nominal, "--iterations", "2")
    process = _start(command)
    try:
        _wait_for(lambda: len(_records(out)) == 1, "the first evaluation", process)
        _wait_for(lambda: sum((d / "traj.npz").is_file() for d in _trial_dirs(out)) == 2,
                  "the second trial", process)
        time.sleep(5.0)  # into the second trial's execution
        os.kill(process.pid, signal.SIGKILL)  # a crash: nothing is cleaned up
        process.wait(30)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    first = _records(out)
    assert len(first) == 1
    resumed = subprocess.run([*command, "--resume"], capture_output=True, text=True,
                             timeout=WAIT_S, env=dict(os.environ))
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    records = _records(out)
    assert len(records) == 2 and records[0] == first[0]  # nothing repeated, nothing lost
    assert [r.rho for r in records] == [1.0, 10.0]  # type: ignore[attr-defined]
    assert all(r.role == ROLE_TRIAL for r in records)  # type: ignore[attr-defined]
    # The killed attempt's directory is kept aside, the rerun has its own, complete one.
    names = [d.name for d in _trial_dirs(out)]
    assert len(names) == 3 and sum("_attempt-" in n for n in names) == 1, names
    for directory in _trial_dirs(out):
        if "_attempt-" not in directory.name:
            _assert_full_run_directory(directory)
    assert (out / "bo_result.json").is_file()


def test_sweep_of_two_trials(franky_sim_host: str, short_nominal: Path,
                             tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    result = subprocess.run(_command("sweep", franky_sim_host, out, short_nominal),
                            capture_output=True, text=True, timeout=WAIT_S,
                            env=dict(os.environ))
    assert result.returncode == 0, result.stdout + result.stderr
    records = _records(out)
    assert sorted(r.rho for r in records) == [1.0, 10.0]  # type: ignore[attr-defined]
    directories = _trial_dirs(out)
    assert len(directories) == 2
    for directory in directories:
        _assert_full_run_directory(directory)
    assert (out / "sweep.csv").is_file()


def test_ctrl_c_mid_motion_is_an_aborted_trial_outside_the_gp(
        franky_sim_host: str, short_nominal: Path, tmp_path: Path) -> None:
    out = tmp_path / "bo"
    command = _command("bo", franky_sim_host, out, short_nominal, "--iterations", "1")
    process = _start(command)
    try:
        _wait_for(lambda: any((d / "traj.npz").is_file() for d in _trial_dirs(out)),
                  "the first trial", process)
        _wait_until_moving(process)  # past the plan and IK, into the motion
        os.kill(process.pid, signal.SIGINT)
        output, _ = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 130, output
    (aborted,) = _records(out)
    assert aborted.role == ROLE_ABORTED and not aborted.ok  # type: ignore[attr-defined]
    assert "interrupted" in aborted.reason  # type: ignore[attr-defined]
    (directory,) = _trial_dirs(out)
    report = json.loads((directory / "report.json").read_text())
    assert report["status"] == "failed" and report["error_details"]["stage"] == "motion"
    assert report["error_details"]["ticks"] > 0  # stopped during the motion (approach or cut)
    assert (directory / "log.npz").is_file()  # what was computed and measured is kept
    resumed = subprocess.run([*command, "--resume"], capture_output=True, text=True,
                             timeout=WAIT_S, env=dict(os.environ))
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    records = _records(out)
    assert [r.role for r in records] == [ROLE_ABORTED, ROLE_TRIAL]  # type: ignore[attr-defined]
    # The aborted trial said nothing about rho: the same rho again, with the next seed;
    # the GP sees only the trial.
    assert records[1].rho == 1.0 and records[1].seed != records[0].seed  # type: ignore[attr-defined]
    x, _ = gp_training_data(records)  # type: ignore[arg-type]
    np.testing.assert_array_equal(x, [1.0])

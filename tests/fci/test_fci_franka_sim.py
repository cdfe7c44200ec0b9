"""End to end against franka-sim 1.1.7, an FR3 that aborts motions as the robot's reflexes
do (``enforce_motion_limits``, ``enforce_comm_constraints``; ``tools/franka_sim_server.py``).

The shipped example in both control modes must run clean there: exit 0, the blade within
2 mm of the command, franka-sim's own command success rate reported (franky-sim hard-codes
1.0). The tests-only command that breaks joint 1's velocity limit must be stopped by the
robot's reflex: exit 3, a failed report naming the reflex, the log until then. Skipped
without ``CUTCTL_FRANKA_SIM_HOST``. franka-sim runs in real time: these take ~20 s each.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import pylibfranka
import pytest

from cutctl.cli import main

EXAMPLE = Path(__file__).resolve().parents[2] / "trajectories" / "example.npz"
ROBOT_FLAGS = ("--robot-model", "fr3", "--no-realtime", "--yes", "--no-plots", "--quiet")
BLADE_TOLERANCE_MM = 2.0


def _wait_at_rest(host: str, timeout_s: float = 10.0) -> None:
    """franka-sim recovers from a reflex by itself, the arm still moving for a moment:
    the next run starts once it is at rest (the executor refuses a moving robot). Its idle
    hold never quite rests: joint 7 chatters at +-0.08 rad/s (its servo's D h / J = 200 x
    1 ms / 0.076 = 2.6 > 2 on that joint), hence 0.1 rad/s."""
    robot = pylibfranka.Robot(host, pylibfranka.RealtimeConfig.kIgnore)
    try:
        deadline = time.monotonic() + timeout_s
        while np.max(np.abs(robot.read_once().dq)) > 0.1 and time.monotonic() < deadline:
            time.sleep(0.1)
    finally:
        del robot


def _execute(host: str, out: Path, control: str, *extra: str) -> tuple[int, dict[str, Any]]:
    _wait_at_rest(host)
    code = main(["execute", str(EXAMPLE), "--out", str(out), "--robot", host,
                 "--control", control, *ROBOT_FLAGS, *extra])
    return code, json.loads((out / "report.json").read_text())


@pytest.mark.parametrize("control", ["torque", "position"])
def test_example_runs_clean_with_the_limits_enforced(franka_sim_host: str, tmp_path: Path,
                                                     control: str) -> None:
    code, report = _execute(franka_sim_host, tmp_path / "run", control)
    assert code == 0, report.get("error")
    assert report["status"] == "ok" and report["limits"]["ok"]
    execution = report["execution"]
    assert execution["position_error_mm"]["max"] < BLADE_TOLERANCE_MM
    fci = execution["fci"]
    assert fci["control"] == control and fci["libfranka_errors"] == []
    rate = fci["command_success_rate"]
    assert 0.0 < rate["min"] <= rate["mean"] <= 1.0  # franka-sim's own, per tick
    with np.load(tmp_path / "run" / "log.npz", allow_pickle=False) as log:
        assert len(log["q"]) == execution["samples"] and np.all(np.isfinite(log["q"]))
    if control == "torque":
        law = fci["torque_command"]["law"]
        assert fci["torque_command"]["rate_limit_base"] == "tau_J_d"
        assert fci["torque_command"]["saturated_ticks"] == 0
        assert min(law["delay_margin_ms"]) > 2.5  # two ticks and the hold
        assert law["coupled_first_unstable_delay_ticks"] > 2
        # The command-rate check binds the commands the law sent, and holds.
        assert report["limits"]["max_ratio"]["torque_rate"] <= 1.0


@pytest.mark.parametrize("control", ["torque", "position"])
def test_a_command_past_the_velocity_limit_is_stopped_by_the_reflex(
        franka_sim_host: str, tmp_path: Path, control: str) -> None:
    code, report = _execute(franka_sim_host, tmp_path / "run", control,
                            "--test-break-velocity-limit")
    assert code == 3
    assert report["status"] == "failed"
    assert "reflex" in report["error"] and "velocity" in report["error"], report["error"]
    assert "into the excision" in report["error"]  # after 0.2 s of it, not before
    with np.load(tmp_path / "run" / "log.npz", allow_pickle=False) as log:
        q = log["q"]
    assert 200 <= len(q) < report["plan"]["samples"]  # the log until the reflex
    assert np.all(np.isfinite(q))

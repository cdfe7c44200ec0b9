"""``cutctl register --robot HOST --unattended`` against franky-sim: the test moves the arm
(a joint position motion over pylibfranka, cutctl's FCI executor) to the marks of a known
phantom placement between captures, and the written scene must place the phantom within
2 mm and 0.5 deg of it."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pylibfranka

from cutctl.fci.executor import FciExecutor, FciSettings
from cutctl.fci.registration import parse_mark
from cutctl.robot.config import load_scene_config
from cutctl.robot.execution import JointReference
from cutctl.robot.limits import joint_limits_for
from cutctl.robot.panda import load_panda_model
from cutctl.robot.reach import static_ik

TRUE_ORIGIN = np.array([0.53, 0.03, 0.25])  # [m] the phantom frame's origin, robot base
TRUE_YAW_DEG = 8.0  # [deg]
# The apices and two points 30 mm either side of the axis (the roll about the axis is set by
# the off-axis marks: 30 mm keeps a 0.5 mm placement error under 1 deg of tilt).
MARKS = ("A", "B", "0,30", "0,-30")
MOVE_ATTEMPTS = 10
SETTLE_POLLS = 25
MOVE_TOLERANCE_M = 5e-4  # [m] tip placement by the test
STEP_TIMEOUT_S = 60.0  # [s] per prompt of the command (a loaded machine)


def _rz(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _targets() -> dict[str, np.ndarray]:
    """Joint configurations putting the blade tip on each mark of the true placement."""
    panda = load_panda_model()
    yaw = np.radians(TRUE_YAW_DEG)
    rotation = _rz(yaw) @ panda.blade_pose_world(panda.q_home).rotation
    q = panda.q_home
    targets = {}
    for name in MARKS:
        tip = _rz(yaw) @ parse_mark(name)[1] + TRUE_ORIGIN
        result = static_ik(panda, tip, rotation, q)
        assert result.position_error < 1e-6 and result.orientation_error < 1e-5, name
        q = result.q
        targets[name] = q
    return targets


def _measured_q(host: str) -> np.ndarray:
    robot = pylibfranka.Robot(host, pylibfranka.RealtimeConfig.kIgnore)
    try:
        return np.asarray(robot.read_once().q)
    finally:
        del robot


def _settled_q(host: str) -> np.ndarray:
    """The measured q once the arm has stopped: franky-sim keeps converging to the last
    command for a second or so after a motion ends (7 mrad of lag at its end)."""
    previous = _measured_q(host)
    for _ in range(SETTLE_POLLS):
        time.sleep(0.2)
        current = _measured_q(host)
        if np.max(np.abs(current - previous)) < 2e-5:
            return current
        previous = current
    return previous


def _move_to(host: str, q: np.ndarray) -> None:
    """Put the blade tip where ``q`` puts it, to 0.5 mm: jerk-limited joint motions (the
    executor's approach, position control), each followed by a correction of the command
    from the measured tip once the arm has settled. franky-sim's joint 7 stops short by
    up to 7 mrad (0.7 mm at the tip, not repeatably), so the correction moves joints 1-6
    only, by the least-squares step of the tip's position Jacobian (joint 7's column left
    out): as an operator's hand is corrected by eye."""
    # franky-sim is an FR3: the FR3's limits, and so its client (pylibfranka).
    panda = replace(load_panda_model(), limits=joint_limits_for("fr3"))
    data = panda.model.createData()
    goal = panda.blade_pose_world(q).translation
    command = q.copy()
    for _ in range(MOVE_ATTEMPTS):
        hold = np.tile(command, (2, 1))
        reference = JointReference(t=np.array([0.0, 1e-3]), q=hold, qd=np.zeros((2, 7)),
                                   qdd=np.zeros((2, 7)))
        FciExecutor(host, panda, FciSettings(realtime=False)).run(reference)
        reached = _settled_q(host)
        error = goal - panda.blade_pose_world(reached, data).translation
        if np.linalg.norm(error) < MOVE_TOLERANCE_M:
            return
        jacobian = pin.computeFrameJacobian(panda.model, data, reached, panda.blade_frame_id,
                                            pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3, :6]
        command[:6] += np.linalg.lstsq(jacobian, error, rcond=None)[0]
    raise AssertionError(f"franky-sim did not reach {goal} m within "
                         f"{MOVE_TOLERANCE_M * 1e3:g} mm")


def _read_until(stream: object, marker: str, seen: list[str]) -> str:
    for line in stream:  # type: ignore[attr-defined]
        seen.append(line)
        if marker in line:
            return line
    raise AssertionError(f"register ended before {marker!r}:\n" + "".join(seen))


def test_register_finds_a_known_placement(franky_sim_host: str, tmp_path: Path) -> None:
    targets = _targets()
    output = tmp_path / "scene.toml"
    command = [sys.executable, "-m", "cutctl.cli", "register", "--robot", franky_sim_host,
               "--robot-model", "fr3",  # franky-sim is an FR3 (a Panda client is refused)
               "-o", str(output), "--no-realtime", "--unattended"]
    for name in MARKS:
        command += ["--mark", name]
    process = subprocess.Popen(command, stdin=subprocess.PIPE, stderr=subprocess.PIPE,
                               stdout=subprocess.PIPE, text=True, env=dict(os.environ))
    seen: list[str] = []
    try:
        assert process.stdin is not None and process.stderr is not None
        for name in MARKS:
            label = parse_mark(name)[0]
            _read_until(process.stderr, f"ready for mark {label}", seen)
            _move_to(franky_sim_host, targets[name])
            process.stdin.write("\n")
            process.stdin.flush()
            _read_until(process.stderr, f"captured {label}", seen)
        out, err = process.communicate(timeout=STEP_TIMEOUT_S)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 0, "".join(seen) + err
    scene = load_scene_config(output)
    assert np.linalg.norm(scene.phantom_position - TRUE_ORIGIN) < 2e-3
    assert abs(np.degrees(scene.phantom_yaw) - TRUE_YAW_DEG) < 0.5
    text = output.read_text()
    assert "[registration]" in text and "points_robot" in text
    assert "residual" in out
    print(out.strip())  # the figures (pytest -s)


def _register(tmp_path: Path, *extra: str, stdin: str = "") -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "cutctl.cli", "register", "-o",
                           str(tmp_path / "scene.toml"), *extra], input=stdin, text=True,
                          capture_output=True, timeout=STEP_TIMEOUT_S, env=dict(os.environ))


def test_register_refusals_write_nothing(tmp_path: Path) -> None:
    # No terminal and no --unattended; a collinear design; an abort; an unreachable host.
    cases = [((), "", 2, "no terminal"),
             (("--mark", "A", "--mark", "B", "--mark", "O", "--unattended"), "", 2, "collinear"),
             (("--unattended",), "q\n", 2, "aborted at mark A"),
             (("--unattended",), "", 2, "aborted at mark A"),
             (("--points", "2", "--unattended"), "", 2, "--points must be 3"),
             (("--unattended",), "\n", 3, "cannot reach robot")]
    for extra, stdin, code, message in cases:
        host = "127.0.0.1" if code != 3 else "127.254.254.254"
        result = _register(tmp_path, "--robot", host, *extra, stdin=stdin)
        assert result.returncode == code, (extra, result.stderr)
        assert message in result.stderr and "Traceback" not in result.stderr, result.stderr
        assert not (tmp_path / "scene.toml").exists()

"""franky-sim for the fci tests: a MuJoCo FR3 speaking the libfranka protocol on loopback.

``franky_sim_host`` (session) is the address of a running simulator: the one named by
``CUTCTL_FRANKY_SIM_HOST`` (``.ci/run`` starts one before the tests), or else one this
fixture starts, waits for ("Connect to the server using '127.x.y.z'"), and stops by its
process id after the session. franky-sim binds the first free 127.x.y.z address, so it
never shares another simulator's. ``start_franky_sim`` starts a private one (the test that
kills it mid-run).
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from cutctl.robot.panda import load_panda_model
from cutctl.spatial import matrix_to_quaternion
from cutctl.trajectory import Trajectory, save_trajectory

ANNOUNCEMENT = re.compile(r"Connect to the server using '([0-9.]+)'")
START_TIMEOUT_S = 120.0  # [s] import of MuJoCo and pinocchio on a loaded machine


def _franky_sim_command() -> list[str]:
    exe = shutil.which("franky-sim")
    if exe is not None:
        return [exe, "-s", "mujoco"]
    return [sys.executable, "-m", "franky_sim.run_server", "-s", "mujoco"]


@contextlib.contextmanager
def start_franky_sim() -> Iterator[tuple[str, subprocess.Popen[str]]]:
    """Start franky-sim, wait for its address, yield (host, process), stop it by pid."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    process = subprocess.Popen(_franky_sim_command(), stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True, env=env,
                               start_new_session=True)
    found: list[str] = []
    seen: list[str] = []
    announced = threading.Event()

    def read() -> None:  # keeps draining stdout so the simulator never blocks on it
        assert process.stdout is not None
        for line in process.stdout:
            seen.append(line)
            match = ANNOUNCEMENT.search(line)
            if match and not found:
                found.append(match.group(1))
                announced.set()
        announced.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        announced.wait(START_TIMEOUT_S)
        if not found:
            raise RuntimeError("franky-sim did not announce its address:\n" + "".join(seen))
        yield found[0], process
    finally:
        if process.poll() is None:
            os.kill(process.pid, signal.SIGINT)  # its own clean shutdown first
            try:
                process.wait(10.0)
            except subprocess.TimeoutExpired:
                os.kill(process.pid, signal.SIGKILL)
                process.wait(10.0)


@pytest.fixture(scope="session")
def franky_sim_host() -> Iterator[str]:
    """Address of a running franky-sim (CI's, or one started for this session)."""
    given = os.environ.get("CUTCTL_FRANKY_SIM_HOST")
    if given:
        yield given
        return
    with start_franky_sim() as (host, _):
        yield host


def short_trajectory(path: Path, duration_s: float = 0.5) -> Path:
    """A short free-space blade motion from the home blade pose (10 mm along x, 10 mm down)."""
    panda = load_panda_model()
    position, rotation = panda.blade_pose_phantom(panda.q_home)
    t = np.linspace(0.0, duration_s, 51)
    path_xyz = position + np.outer(t / duration_s, [0.010, 0.0, -0.010])
    quaternion = np.tile(matrix_to_quaternion(rotation), (len(t), 1))
    save_trajectory(path, Trajectory(t=t, position=path_xyz, quaternion=quaternion))
    return path


@pytest.fixture(scope="session")
def franka_sim_host() -> str:
    """Address of a running franka-sim 1.1.7 with its limits enforced (``.ci/run`` starts
    one with ``tools/franka_sim_server.py`` in its own venv); the tests that need it are
    skipped without ``CUTCTL_FRANKA_SIM_HOST`` (its pins conflict with this venv's, so it
    is not started from here)."""
    given = os.environ.get("CUTCTL_FRANKA_SIM_HOST")
    if not given:
        pytest.skip("CUTCTL_FRANKA_SIM_HOST is not set (franka-sim: tools/franka_sim_server.py)")
    return given

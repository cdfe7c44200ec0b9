"""A real force source on franky-sim: the RDT double streams, cutctl executes a cut.

The double (tests/ft/rdt_double.py, the Net F/T's RDT wire format on loopback) streams
Fx = 3 N + 1 N sin(2 pi 0.5 t) (Fy..Tz fixed) at 1 kHz and drops every 50th record;
``cutctl execute --robot SIM --ft netft:127.0.0.1:PORT,cpf=1000000,cpt=1000000`` runs a
short cut 3 mm deep (the phantom's top at z = 0: ``in_tissue`` from the measured q).
Checked: the logged raw wrench is what the double sent for the logged sequence; the
logged force is that wrench minus the tare, rotated into the blade frame by the mount of
the calibration file; the bias command went out once; the lost records are counted; the
force oscillates at 0.5 Hz with 1 N amplitude; ``cutctl features`` reads the log; a
sensor killed mid-excision stops the robot (exit 3 within 3 s, failed report, partial
log). franky-sim runs slower than real time on a loaded machine while the double keeps
wall time, so the oscillation is fitted against the samples' receive times.
"""

from __future__ import annotations

import json
import math
import os
import signal
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cutctl.cli import main
from cutctl.fci import force as fci_force
from cutctl.ft.toolload import SensorMount, ToolLoad, ToolLoadFit, save_ft_calibration
from cutctl.robot.panda import load_panda_model
from cutctl.spatial import matrix_to_quaternion
from cutctl.trajectory import Trajectory, save_trajectory
from tests.ft.double_process import rdt_double

from .conftest import short_trajectory

ROBOT_FLAGS = ("--robot-model", "fr3", "--no-realtime", "--yes", "--no-plots", "--quiet")
CPF = 1_000_000.0


def cut_trajectory(path: Path) -> Path:
    """2.5 s along the phantom's x at the home orientation, 3 mm deep after 0.3 s."""
    panda = load_panda_model()
    _, rotation = panda.blade_pose_phantom(panda.q_home)
    t = np.linspace(0.0, 2.5, 251)
    depth = -0.003 + 0.0035 * np.clip(1.0 - t / 0.3, 0.0, 1.0) ** 2
    position = np.column_stack([-0.0225 + 0.008 * t, np.zeros_like(t), depth])
    save_trajectory(path, Trajectory(t=t, position=position,
                                     quaternion=np.tile(matrix_to_quaternion(rotation),
                                                        (len(t), 1))))
    return path


def _rotation_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _load(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as archive:
        return {key: archive[key] for key in archive.files}


def _sinusoid(t: np.ndarray, y: np.ndarray, hz: float) -> tuple[float, float]:
    """Least-squares y = c + a sin + b cos at ``hz``: (amplitude, rms residual)."""
    w = 2 * math.pi * hz * t
    basis = np.column_stack([np.ones_like(t), np.sin(w), np.cos(w)])
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    return float(math.hypot(coef[1], coef[2])), float(np.sqrt(np.mean((basis @ coef - y) ** 2)))


def test_netft_force_is_the_streamed_profile_through_tare_and_frames(
        franky_sim_host: str, tmp_path: Path) -> None:
    trajectory = cut_trajectory(tmp_path / "cut.npz")
    mount = SensorMount(_rotation_z(math.pi / 2), np.array([0.0, 0.0, 0.05]))
    calibration = tmp_path / "ft.toml"
    save_ft_calibration(calibration, ToolLoadFit(ToolLoad(0.0, np.zeros(3), np.zeros(3),
                                                          np.zeros(3)), 0.0, 0.0, 1.0, 4),
                        mount, "test")
    record = tmp_path / "sent.npz"
    out = tmp_path / "run"
    with rdt_double("--drop-every", "50", "--record", str(record)) as double:
        spec = f"netft:127.0.0.1:{double.port},cpf=1000000,cpt=1000000"
        code = main(["execute", str(trajectory), "--out", str(out), "--robot", franky_sim_host,
                     *ROBOT_FLAGS, "--ft", spec, "--ft-calibration", str(calibration)])
    report: dict[str, Any] = json.loads((out / "report.json").read_text())
    assert code == 0, report["error"]
    sent, log = _load(record), _load(out / "log.npz")
    ft = report["execution"]["ft"]
    assert report["force"]["source"] == "netft" and ft["source"] == "netft"
    assert ft["coarse"] is False and report["force"]["coarse"] is False
    # The bias: one RDT 0x0042, sent at the hover pose.
    assert ft["bias_commands_sent"] == 1 and list(sent["commands"]).count(0x42) == 1
    # Lost records: the double dropped every 50th; pynetft counts the gaps.
    dropped = len(sent["dropped"])
    assert dropped > 20 and abs(ft["lost"] - dropped) <= 0.05 * dropped + 2, (ft, dropped)
    # Each tick's raw wrench is the record the double sent with the logged sequence.
    sequence = log["ft_sequence"]
    index = np.searchsorted(sent["sequence"], sequence)
    assert np.array_equal(sent["sequence"][index], sequence)
    counts = sent["counts"][index].astype(float)
    np.testing.assert_allclose(log["ft_raw"], counts / CPF, atol=1e-9)
    # Tare, then the mount's frame: f_B = R_BS (f - tare_f), m_B = R_BS (m - tare_m) + p x f_B.
    tare = np.asarray(ft["tare"]["wrench_sensor_frame"])
    assert ft["tare"]["done"] and ft["tare"]["ticks"] > 100
    force = (log["ft_raw"][:, :3] - tare[:3]) @ mount.rotation.T
    torque = (log["ft_raw"][:, 3:] - tare[3:]) @ mount.rotation.T + np.cross(mount.offset, force)
    np.testing.assert_allclose(log["force"], force, atol=1e-9)
    np.testing.assert_allclose(log["torque"], torque, atol=1e-9)
    # The streamed Fx (sensor x = blade y here) oscillates at 0.5 Hz with 1 N amplitude.
    receive_s = (log["ft_receive_ns"] - log["ft_receive_ns"][0]) / 1e9
    assert receive_s[-1] > 2.0
    amplitude, residual = _sinusoid(receive_s, log["force"] @ mount.rotation[:, 0], 0.5)
    assert abs(amplitude - 1.0) < 0.2 and residual < 0.05, (amplitude, residual)
    # The fixed components were biased away by the box and are steady.
    assert np.ptp(log["force"] @ mount.rotation[:, 1]) < 1e-6
    # Sample age at every tick: non-negative, under the stall limit.
    assert np.all(log["ft_age_s"] >= 0) and np.all(log["ft_age_s"] < ft["stall_limit_s"])
    assert log["in_tissue"].sum() > 500
    assert main(["features", str(out / "log.npz"), "-o", str(tmp_path / "features.json")]) == 0


def test_bota_dummy_sensor_on_franky_sim(franky_sim_host: str, tmp_path: Path) -> None:
    """bota-driver's dummy sensor (~270 Hz, slower than the ticks) through the same run."""
    config = tmp_path / "bota.json"
    config.write_text(json.dumps({"driver_config": {
        "product_name": "BFT-DUMMY-DUMMY-DUMMY", "serial_number": "SN0",
        "communication_interface_name": "Bota_Dummy", "communication_interface_params": {},
        "sensor_operation_params": {"app_mode": 2, "app_submode": 7},
        "driver_operation_params": {"runtime_verbosity": False}}}))
    out = tmp_path / "run"
    code = main(["execute", str(short_trajectory(tmp_path / "short.npz", 1.0)), "--out",
                 str(out), "--robot", franky_sim_host, *ROBOT_FLAGS, "--ft", f"bota:{config}"])
    report = json.loads((out / "report.json").read_text())
    assert code == 0, report["error"]
    ft = report["execution"]["ft"]
    assert ft["source"] == "bota" and not ft["coarse"] and ft["bias_commands_sent"] == 0
    assert ft["tare"]["done"] and ft["tare"]["ticks"] > 100
    log = _load(out / "log.npz")
    # The log's force is the raw wrench minus the tare (no mount given: the blade axes).
    tare = np.asarray(ft["tare"]["wrench_sensor_frame"])
    np.testing.assert_allclose(log["force"], log["ft_raw"][:, :3] - tare[:3], atol=1e-9)
    steps = np.diff(log["ft_sequence"])
    assert np.all(steps >= 0) and steps.sum() > 0  # new frames arrive, in order
    assert np.all(log["ft_age_s"] >= 0) and np.all(log["ft_age_s"] < ft["stall_limit_s"])


def test_a_sensor_killed_mid_cut_stops_the_robot(franky_sim_host: str, tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    trajectory = cut_trajectory(tmp_path / "cut.npz")
    out = tmp_path / "run"
    runs: list[fci_force.ForceRun] = []
    allocate = fci_force.ForceRun.allocate

    def watched(self: fci_force.ForceRun, ticks: int, hover_start: int) -> fci_force.ForceRun:
        runs.append(self)
        return allocate(self, ticks, hover_start)

    monkeypatch.setattr(fci_force.ForceRun, "allocate", watched)
    killed: list[float] = []
    with rdt_double() as double:
        def kill_mid_cut() -> None:  # 1 s of ticks into the excision (franky-sim's pace)
            while not runs or runs[0].log is None:
                time.sleep(0.01)
            run = runs[0]
            assert run.log is not None
            target = run.hover_start + run.hold_ticks + 1000
            while np.count_nonzero(run.log.tick_ns) < target:
                time.sleep(0.01)
            os.kill(double.process.pid, signal.SIGKILL)
            killed.append(time.monotonic())

        killer = threading.Thread(target=kill_mid_cut, daemon=True)
        killer.start()
        spec = f"netft:127.0.0.1:{double.port},cpf=1000000,cpt=1000000"
        code = main(["execute", str(trajectory), "--out", str(out), "--robot", franky_sim_host,
                     *ROBOT_FLAGS, "--ft", spec])
        ended = time.monotonic()
    report = json.loads((out / "report.json").read_text())
    assert killed, f"the run ended before the sensor was killed: {report['error']}"
    assert code == 3 and ended - killed[0] < 3.0, ended - killed[0]
    assert report["status"] == "failed" and "force sensor" in report["error"]
    log = _load(out / "log.npz")
    m = len(log["t"])
    # Partial: killed 1000 ticks into the excision, stopped within the stall limit's ticks.
    assert 1000 <= m <= 1000 + 400, m
    for key in ("q", "force", "ft_raw", "ft_sequence", "ft_receive_ns", "ft_age_s"):
        assert len(log[key]) == m, key
    # The sensor's last sample is at most the stall limit (plus a tick) older than the stop.
    assert log["ft_age_s"][-1] <= report["execution"]["ft"]["stall_limit_s"] + 0.01


def test_ft_calibrate_visits_the_poses_and_writes_the_file(franky_sim_host: str,
                                                          tmp_path: Path) -> None:
    """The double streams a constant wrench (no weight that follows the pose): the fit
    finds no mass and the constant as the offsets, and execute reads the file back."""
    from cutctl.ft.toolload import load_ft_calibration

    output = tmp_path / "ft.toml"
    with rdt_double("--amplitude-n", "0") as double:
        spec = f"netft:127.0.0.1:{double.port},cpf=1000000,cpt=1000000"
        code = main(["ft-calibrate", "--robot", franky_sim_host, *ROBOT_FLAGS[:4], "--ft", spec,
                     "-o", str(output), "--poses", "4", "--mount-rpy-deg", "0", "0", "90"])
    assert code == 0
    load, mount = load_ft_calibration(output)
    assert abs(load.mass) < 1e-6
    np.testing.assert_allclose(load.force_offset, [3.0, 0.5, -1.5], atol=1e-6)
    np.testing.assert_allclose(load.torque_offset, [0.02, -0.03, 0.01], atol=1e-6)
    np.testing.assert_allclose(mount.rotation, _rotation_z(math.pi / 2), atol=1e-12)
    assert "poses = 4" in output.read_text()


def test_ft_calibrate_refuses_the_robot_estimate(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["ft-calibrate", "--robot", "192.0.2.1", "--yes", "--ft", "franka",
                 "-o", str(tmp_path / "ft.toml")])
    assert code == 2 and "force sensor" in capsys.readouterr().err
    assert not (tmp_path / "ft.toml").exists()

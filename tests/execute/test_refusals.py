"""Refused runs that can be inspected: the IK log, the diagnosis, consequences apart.

The forward-pitched excision of issue 10: a wider ellipse (60 x 20 mm) cut with the
blade pitched +30 deg (the handle leaning forward; the shipped nominal has -40 deg).
In the default scene the arm runs fully stretched on the first arc and the IK diverges.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from cutctl.cli import main
from cutctl.execute.outputs import IK_LOG_KEYS, MARGIN_LOG_KEYS
from cutctl.robot.reach import elbow_geometry
from cutctl.skill.generate import generate_trajectory
from cutctl.skill.nominal import NominalExcision, nominal_excision
from cutctl.trajectory import Trajectory, save_trajectory

FORWARD_PITCH = NominalExcision(semi_major=0.030, semi_minor=0.010, pitch=math.radians(30.0))


def forward_pitched_trajectory() -> Trajectory:
    """rho = 5, seed 0 on the forward-pitched nominal (what the issue's user tried)."""
    return generate_trajectory(5.0, seed=0, nominal=nominal_excision(FORWARD_PITCH))


@pytest.fixture(scope="module")
def forward_pitched_refusal(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("forward")
    save_trajectory(root / "traj.npz", forward_pitched_trajectory())
    out = root / "run"
    assert main(["execute", str(root / "traj.npz"), "--out", str(out), "--quiet",
                 "--tissue", "none"]) == 3
    return out


def test_forward_pitched_is_refused_as_fully_extended(forward_pitched_refusal: Path) -> None:
    report = json.loads((forward_pitched_refusal / "report.json").read_text())
    assert report["status"] == "failed"
    assert report["error"].startswith("blade position error")
    assert "IK tolerance" in report["error"] and "arm fully extended" in report["error"]
    diagnosis = report["diagnosis"]
    assert diagnosis["cause"] == "fully_extended" and diagnosis["joint"] == 4
    assert diagnosis["margin"] < diagnosis["threshold"]
    assert diagnosis["time_s"] <= report["error_details"]["time_s"] + 1e-9
    # Consequences are not causes: whatever broke a limit after the divergence began is
    # listed apart, and nothing before it.
    limits = report["limits"]
    onset = report["error_details"]["divergence_onset_s"]
    consequences = limits["consequences"]
    assert consequences["violations"], "the divergence broke acceleration limits"
    assert all(v["time_s"] >= onset for v in consequences["violations"])
    assert all(v["time_s"] < onset for v in limits["violations"])
    # Margins along the path: the reach margin reaches zero, sigma_min collapses.
    margins = report["margins"]
    assert margins["reach_margin_mm"]["min"] < 0.1
    assert margins["manipulability_sigma_min_m"]["min"] < 0.01


def test_forward_pitched_refusal_log_can_be_inspected(forward_pitched_refusal: Path) -> None:
    with np.load(forward_pitched_refusal / "log.npz", allow_pickle=False) as archive:
        log = {key: archive[key] for key in archive.files}
    assert set(log) == set(IK_LOG_KEYS) | set(MARGIN_LOG_KEYS)  # no simulated keys
    m = len(log["t"])
    for key in ("q_ref", "qd_ref", "pose_cmd", "pose_ik"):
        assert log[key].shape == (m, 7) and np.all(np.isfinite(log[key])), key
    report = json.loads((forward_pitched_refusal / "report.json").read_text())
    k = int(np.searchsorted(log["t"], report["error_details"]["time_s"]))
    # The log shows what the report says: the IK error crosses 1 mm there ...
    error = np.linalg.norm(log["pose_ik"][:, :3] - log["pose_cmd"][:, :3], axis=1)
    assert error[k] > 1e-3 > error[k - 5]
    # ... with joint 4 at the elbow's straight angle (reach margin ~ 0).
    from cutctl.robot.panda import load_panda_model

    geometry = elbow_geometry(load_panda_model())
    assert abs(log["q_ref"][k, 3] - geometry.q4_extended) < 0.05
    assert log["reach_margin"][k] < 2e-3
    for name in ("tracking_error.png", "joints.png", "margins.png", "blade_pose.png"):
        assert (forward_pitched_refusal / name).stat().st_size > 10_000
    assert not (forward_pitched_refusal / "force.png").exists()


def test_refusal_before_the_ik_writes_no_log(tmp_path: Path) -> None:
    nominal = nominal_excision().trajectory
    position = nominal.position.copy()
    position[:, 2] = np.minimum(position[:, 2], 0.0) * 4.0  # through the phantom
    save_trajectory(tmp_path / "deep.npz", Trajectory(t=nominal.t, position=position,
                                                      quaternion=nominal.quaternion))
    out = tmp_path / "run"
    out.mkdir()
    (out / "joints.png").write_bytes(b"stale")
    assert main(["execute", str(tmp_path / "deep.npz"), "--out", str(out), "--quiet"]) == 3
    assert not (out / "log.npz").exists() and not (out / "joints.png").exists()


def test_reference_limit_refusal_writes_the_ik_log(monkeypatch: pytest.MonkeyPatch,
                                                   tmp_path: Path) -> None:
    """A q_ref that breaks a Franka limit (chatter) is refused with its IK log and plots."""
    import cutctl.execute.pipeline as execute_module
    from cutctl.execute.outputs import refusal_marks, write_outputs
    from cutctl.execute.pipeline import ExecuteOptions, execute_trajectory

    real_track = execute_module.track_pose_trajectory

    def chattering_track(*args, **kwargs):  # type: ignore[no-untyped-def]
        result = real_track(*args, **kwargs)
        n = len(result.q_ref)
        result.q_ref[:, 0] += 1.5e-3 * np.where(np.arange(n) % 2 == 0, 1.0, -1.0) * np.hanning(n)
        return result

    monkeypatch.setattr(execute_module, "track_pose_trajectory", chattering_track)
    result = execute_trajectory(nominal_excision().trajectory, ExecuteOptions(tissue="none"))
    assert not result.ok and "q_ref" in result.report["error"]
    assert "diagnosis" not in result.report  # a limit on q_ref is its own first cause
    marks = refusal_marks(result.report)
    assert marks is not None
    first = min(v["time_s"] for v in result.report["error_details"]["violations"])
    assert marks["time_s"] == pytest.approx(first)
    write_outputs(result, tmp_path)
    with np.load(tmp_path / "log.npz", allow_pickle=False) as archive:
        assert set(archive.files) == set(IK_LOG_KEYS) | set(MARGIN_LOG_KEYS)
    assert (tmp_path / "joints.png").stat().st_size > 10_000

"""Regression tests of faithful execution: limits never left, accuracy, refusals.

These run whole simulated excisions (about 1.5 s each on this machine).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cutctl.cli import main
from cutctl.execute.outputs import LOG_KEYS
from cutctl.execute.pipeline import ExecuteOptions, ExecutionResult, execute_trajectory
from cutctl.robot.limits import PANDA_JOINT_LIMITS as LIMITS
from cutctl.skill.nominal import nominal_excision
from cutctl.spatial import euler_to_quaternion, quaternion_to_euler
from cutctl.trajectory import Trajectory, save_trajectory

EXAMPLE = Path(__file__).resolve().parents[2] / "trajectories" / "example.npz"


def assert_inside_joint_limits(q: np.ndarray) -> None:
    """No sample of any joint past a Franka position limit."""
    below = q < LIMITS.q_min
    above = q > LIMITS.q_max
    assert not below.any() and not above.any(), (
        f"joint limit left at samples {np.argwhere(below | above)[:5].tolist()}")


def assert_within_velocity_limits(qd: np.ndarray) -> None:
    assert np.all(np.abs(qd) <= LIMITS.qd_max), "joint velocity limit exceeded"


@pytest.fixture(scope="module")
def example_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, Path]:
    out = tmp_path_factory.mktemp("example")
    code = main(["execute", str(EXAMPLE), "--out", str(out), "--quiet"])
    return code, out


def test_example_executes_faithfully(example_run: tuple[int, Path]) -> None:
    code, out = example_run
    assert code == 0
    report = json.loads((out / "report.json").read_text())
    assert report["status"] == "ok" and report["error"] is None
    # DESIGN.md report schema.
    for section, keys in {"ik": ("backend", "position_error_mm", "orientation_error_deg",
                                 "solve_us"),
                          "execution": ("position_error_mm", "orientation_error_deg"),
                          "limits": ("ok", "violations", "max_ratio"),
                          "force": ("peak_N", "mean_N"),
                          "timing": ("sim_s", "wall_s", "realtime_factor")}.items():
        for key in keys:
            assert key in report[section], f"report.{section}.{key} missing"
    assert set(report["limits"]["max_ratio"]) == {"position", "velocity", "acceleration",
                                                  "jerk", "torque", "torque_rate"}
    assert report["limits"]["ok"] and not report["limits"]["violations"]
    assert max(report["limits"]["max_ratio"].values()) < 1.0
    # Accuracy targets: IK <= 0.05 mm / 0.05 deg; execution in the default lab realism
    # (friction, delay, model error: issue 12) under the 1 mm IK tolerance, free space
    # and in the tissue. (The ideal realism's micrometre tracking: tests/sim.)
    assert report["ik"]["position_error_mm"]["max"] <= 0.05
    assert report["ik"]["orientation_error_deg"]["max"] <= 0.05
    assert report["realism"]["name"] == "lab"
    assert report["execution"]["free_space"]["position_error_mm"]["max"] < 1.0
    assert report["execution"]["in_tissue"]["position_error_mm"]["max"] < 1.0
    # The blade cut the tissue with physical forces (DESIGN: a few N, peaks < 10 N).
    assert 0.5 < report["force"]["cutting_direction"]["mean_N"] < 6.0
    assert report["force"]["peak_N"] < 10.0
    for name in ("blade_pose.png", "tracking_error.png", "joints.png", "force.png"):
        assert (out / name).stat().st_size > 10_000


def test_example_log_contract_and_limits(example_run: tuple[int, Path]) -> None:
    _, out = example_run
    with np.load(out / "log.npz", allow_pickle=False) as archive:
        log = {key: archive[key] for key in archive.files}
    assert set(LOG_KEYS) <= set(log)
    m = len(log["t"])
    np.testing.assert_allclose(np.diff(log["t"]), 1e-3, atol=1e-12)  # 1 kHz
    for key, width in (("q", 7), ("qd", 7), ("q_ref", 7), ("qd_ref", 7), ("tau", 7),
                       ("pose_cmd", 7), ("pose_ik", 7), ("pose_sim", 7), ("force", 3),
                       ("torque", 3)):
        assert log[key].shape == (m, width), key
        assert np.all(np.isfinite(log[key])), key
    assert log["in_tissue"].dtype == bool and log["in_tissue"].any()
    for key in ("pose_cmd", "pose_ik", "pose_sim"):
        np.testing.assert_allclose(np.linalg.norm(log[key][:, 3:], axis=1), 1.0, atol=1e-9)
    assert_inside_joint_limits(log["q_ref"])
    assert_inside_joint_limits(log["q"])
    assert_within_velocity_limits(log["qd_ref"])
    assert_within_velocity_limits(log["qd"])
    assert np.all(np.abs(log["tau"]) <= LIMITS.tau_max)
    # The blade ends where the plan ends (to the lab plant's static error under the
    # model's gravity, a fraction of a millimetre); the robot starts at home.
    assert np.linalg.norm(log["pose_sim"][-1, :3] - log["pose_cmd"][-1, :3]) < 1e-3


def _perturbed(depth_amplitude: float, frequency_hz: float, pitch_offset_deg: float,
               phase: float) -> Trajectory:
    """The nominal with depth oscillations and a pitch change on the stroke bodies."""
    nominal = nominal_excision()
    traj = nominal.trajectory
    t = traj.t
    window = np.zeros(len(t))
    for body in nominal.bodies:
        idx = np.arange(body.start, body.stop)
        u = (t[idx] - t[idx[0]]) / (t[idx[-1]] - t[idx[0]])
        fade = np.clip(np.minimum(u, 1.0 - u) / 0.1, 0.0, 1.0)  # 10% fades at each end
        window[idx] = 0.5 - 0.5 * np.cos(np.pi * fade)
    position = traj.position.copy()
    position[:, 2] += window * depth_amplitude * np.sin(2 * np.pi * frequency_hz * t + phase)
    roll, pitch, yaw = quaternion_to_euler(traj.quaternion)
    pitch = pitch + window * np.radians(pitch_offset_deg)
    return Trajectory(t=t, position=position, quaternion=euler_to_quaternion(roll, pitch, yaw))


def _assert_run_within_limits(result: ExecutionResult) -> None:
    assert result.ok, result.report["error"]
    assert result.report["limits"]["ok"]
    assert_inside_joint_limits(result.log["q_ref"])
    assert_inside_joint_limits(result.log["q"])
    assert_within_velocity_limits(result.log["qd_ref"])


@pytest.mark.parametrize(("amplitude_mm", "frequency_hz", "pitch_deg", "phase"), [
    (2.0, 1.0, 10.0, 0.0),
    (2.0, 3.0, -10.0, 1.0),
    (1.0, 2.0, 0.0, 2.0),
    (2.0, 2.0, -10.0, 3.0),
    (1.5, 3.0, 10.0, 4.0),
])
def test_perturbed_family_stays_inside_limits(amplitude_mm: float, frequency_hz: float,
                                              pitch_deg: float, phase: float) -> None:
    trajectory = _perturbed(amplitude_mm * 1e-3, frequency_hz, pitch_deg, phase)
    result = execute_trajectory(trajectory)
    _assert_run_within_limits(result)
    assert result.report["ik"]["position_error_mm"]["max"] <= 0.05
    # The blade follows the perturbation: its depth swings by the commanded amount, to
    # the lab realism's tracking error (friction, delay, model error: ~0.3 mm, under
    # half the smallest 1 mm swing).
    z_sim = result.log["pose_sim"][:, 2]
    z_cmd = result.log["pose_cmd"][:, 2]
    assert np.abs(z_sim - z_cmd).max() < 0.5e-3


def test_both_ik_backends_agree_on_the_example() -> None:
    from cutctl.trajectory import load_trajectory

    trajectory = load_trajectory(EXAMPLE)
    runs = {name: execute_trajectory(trajectory, ExecuteOptions(ik_backend=name, tissue="none"))
            for name in ("pinocchio", "mink")}
    for result in runs.values():
        _assert_run_within_limits(result)
        assert result.report["ik"]["position_error_mm"]["max"] <= 0.05
        assert result.report["ik"]["orientation_error_deg"]["max"] <= 0.05
    pose_a, pose_b = runs["pinocchio"].log["pose_ik"], runs["mink"].log["pose_ik"]
    assert np.linalg.norm(pose_a[:, :3] - pose_b[:, :3], axis=1).max() < 1e-4
    assert np.abs(runs["pinocchio"].log["q_ref"] - runs["mink"].log["q_ref"]).max() < 0.05


def test_unreachable_trajectory_is_refused_with_exit_3(tmp_path: Path) -> None:
    nominal = nominal_excision().trajectory
    position = nominal.position.copy()
    position[:, 0] += 1.5  # [m] the whole excision 1.5 m away along the phantom's x
    path = tmp_path / "far.npz"
    save_trajectory(path, Trajectory(t=nominal.t, position=position,
                                     quaternion=nominal.quaternion))
    out = tmp_path / "run"
    assert main(["execute", str(path), "--out", str(out), "--quiet", "--no-plots"]) == 3
    report = json.loads((out / "report.json").read_text())
    assert report["status"] == "failed"
    assert "IK tolerance" in report["error"] and "t = " in report["error"]
    assert report["error_details"]["axis"] in ("position", "orientation")
    with np.load(out / "log.npz", allow_pickle=False) as archive:  # the IK part, inspectable
        assert {"t", "q_ref", "pose_ik"} <= set(archive.files)
        assert not {"q", "pose_sim", "force"} & set(archive.files)


def test_cut_through_the_phantom_is_refused(tmp_path: Path) -> None:
    nominal = nominal_excision().trajectory
    position = nominal.position.copy()
    position[:, 2] = np.minimum(position[:, 2], 0.0) * 4.0  # 3 mm -> 12 mm deep
    path = tmp_path / "deep.npz"
    save_trajectory(path, Trajectory(t=nominal.t, position=position,
                                     quaternion=nominal.quaternion))
    out = tmp_path / "run"
    assert main(["execute", str(path), "--out", str(out), "--quiet", "--no-plots"]) == 3
    report = json.loads((out / "report.json").read_text())
    assert report["status"] == "failed" and "phantom" in report["error"]
    assert report["error_details"]["axis"] == "z"


@pytest.mark.parametrize("content", [b"", b"not an npz", None])
def test_bad_file_exit_2_and_nothing_written(tmp_path: Path, content: bytes | None,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "bad.npz"
    if content is None:
        np.savez(path, t=np.array([0.0, 1.0]), position=np.zeros((2, 3)))  # no quaternion
    else:
        path.write_bytes(content)
    out = tmp_path / "run"
    assert main(["execute", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("cutctl: error: ")
    assert "Traceback" not in err[0]
    assert not out.exists()


def test_reference_chatter_is_caught_by_the_limit_check(monkeypatch: pytest.MonkeyPatch) -> None:
    """Sample-to-sample chatter in q_ref must be refused even if central differences hide it."""
    import cutctl.execute.pipeline as execute_module

    real_track = execute_module.track_pose_trajectory

    def chattering_track(*args, **kwargs):  # type: ignore[no-untyped-def]
        result = real_track(*args, **kwargs)
        n = len(result.q_ref)
        chatter = 1.5e-3 * np.where(np.arange(n) % 2 == 0, 1.0, -1.0) * np.hanning(n)
        result.q_ref[:, 0] += chatter  # +-1.5 mrad at 500 Hz: 3 rad/s between commands
        return result

    monkeypatch.setattr(execute_module, "track_pose_trajectory", chattering_track)
    result = execute_trajectory(nominal_excision().trajectory, ExecuteOptions(tissue="none"))
    assert not result.ok
    assert "joint 1" in result.report["error"] and "q_ref" in result.report["error"]


def test_spline_overshoot_through_the_floor_is_refused_on_the_plan() -> None:
    t = np.array([0.0, 1.0, 2.0, 3.0])
    depth = np.array([0.0, 9.4e-3, 9.4e-3, 0.0])  # samples inside the 9.5 mm bound ...
    position = np.stack([np.linspace(-0.02, 0.02, 4), np.zeros(4), -depth], axis=1)
    quaternion = euler_to_quaternion(np.zeros(4), np.full(4, -0.698), np.zeros(4))
    result = execute_trajectory(Trajectory(t=t, position=position, quaternion=quaternion))
    assert not result.ok  # ... but the C2 spline through them dips deeper
    assert result.report["error_details"]["time_base"] == "plan"
    assert "phantom" in result.report["error"]


def test_timing_refusal_is_a_failed_report(monkeypatch: pytest.MonkeyPatch) -> None:
    import cutctl.execute.pipeline as execute_module
    from cutctl.errors import LimitViolation

    def refuse(*args, **kwargs):  # type: ignore[no-untyped-def]
        raise LimitViolation("the cut would last over an hour under these limits")

    monkeypatch.setattr(execute_module, "time_excision", refuse)
    result = execute_trajectory(nominal_excision().trajectory)
    assert not result.ok and result.report["status"] == "failed"
    assert "hour" in result.report["error"] and result.log == {}


@pytest.mark.parametrize(("t_end", "fragment"), [(1e7, "longer than"), (700.0, "longer than")])
def test_planning_refusals_write_a_report(tmp_path: Path, t_end: float, fragment: str) -> None:
    nominal = nominal_excision().trajectory
    path = tmp_path / "odd.npz"
    save_trajectory(path, Trajectory(t=np.array([0.0, t_end]), position=nominal.position[:2],
                                     quaternion=nominal.quaternion[:2]))
    out = tmp_path / "run"
    out.mkdir()
    (out / "log.npz").write_bytes(b"stale log of an earlier run")
    assert main(["execute", str(path), "--out", str(out), "--quiet", "--no-plots"]) == 3
    report = json.loads((out / "report.json").read_text())
    assert report["status"] == "failed" and fragment in report["error"]
    assert not (out / "log.npz").exists()  # no stale log beside the new report


def test_unwritable_output_directory_is_bad_input(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["execute", str(EXAMPLE), "--out", str(blocker / "sub"), "--quiet"]) == 2


def test_refusal_names_the_joint_at_its_limit() -> None:
    """A full turn of the blade in yaw runs joint 7 into its limit: the report says so."""
    t = np.linspace(0.0, 8.0, 801)
    position = np.tile([-0.02, 0.0, 0.02], (len(t), 1))  # in the air above the phantom
    quaternion = euler_to_quaternion(0 * t, np.full(len(t), -0.698), np.linspace(0, 2 * np.pi,
                                                                                 len(t)))
    result = execute_trajectory(Trajectory(t=t, position=position, quaternion=quaternion),
                                ExecuteOptions(tissue="none"))
    assert not result.ok
    details = result.report["error_details"]
    assert details["axis"] == "position" and 7 in details["joints_at_limits"]
    assert "joint(s) 7" in result.report["error"]
    assert_inside_joint_limits(result.log["q_ref"])  # the IK itself never left the limits

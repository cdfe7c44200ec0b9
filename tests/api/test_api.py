"""The Python API (cutctl.api, top-level names) and cutctl.testing.

One generated excision goes generate -> check -> execute -> features, and the Run's
report and log are the files written; the forward-pitched excision of issue 10 (the
arm runs fully stretched) is refused by check with its reach diagnosis and fails
assert_executable with it; bad input is an InputError (a ValueError) whose message is
the command line's.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import cutctl
from cutctl.cli import main
from cutctl.paths import TRAJECTORIES_DIR
from cutctl.testing import assert_executable, trajectory_files
from tests.execute.test_refusals import forward_pitched_trajectory


def test_import_is_lazy_in_a_fresh_interpreter() -> None:
    """import cutctl loads neither numpy, MuJoCo, Pinocchio nor the API itself."""
    code = ("import sys, cutctl; heavy = [m for m in ('numpy', 'mujoco', 'pinocchio', "
            "'cutctl.api', 'scipy') if m in sys.modules]; print(heavy); "
            "print(callable(cutctl.generate), 'mujoco' in sys.modules)")
    lines = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True).stdout.split("\n")
    assert lines[0] == "[]"
    assert lines[1] == "True False"  # the API's names load without MuJoCo either


def test_every_public_name_resolves() -> None:
    for name in cutctl.__all__:
        assert getattr(cutctl, name) is not None
    with pytest.raises(AttributeError):
        cutctl.no_such_name  # noqa: B018


def test_bad_rho_is_an_input_error_with_the_cli_message(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert issubclass(cutctl.InputError, ValueError)
    with pytest.raises(cutctl.InputError) as raised:
        cutctl.generate(rho=42)
    assert main(["generate", "--rho", "42", "-o", str(tmp_path / "t.npz")]) == 2
    assert capsys.readouterr().err.strip() == f"cutctl: error: {raised.value}"
    assert not (tmp_path / "t.npz").exists()
    with pytest.raises(ValueError, match="seed"):
        cutctl.generate(rho=3.0, seed=-1)


def test_unknown_or_bad_options_are_input_errors() -> None:
    example = TRAJECTORIES_DIR / "example.npz"
    with pytest.raises(cutctl.InputError, match="unknown execute option 'realsim'"):
        cutctl.execute(example, realsim="lab")
    with pytest.raises(cutctl.InputError, match="realism must be one of ideal, lab"):
        cutctl.execute(example, realism="perfect")
    with pytest.raises(cutctl.InputError, match="robot_model"):
        cutctl.check(example, robot_model="fr4")
    with pytest.raises(cutctl.InputError, match="no such file"):
        cutctl.check(example, scene="missing.toml")


@pytest.fixture(scope="module")
def chain(tmp_path_factory: pytest.TempPathFactory) -> dict:
    root = tmp_path_factory.mktemp("chain")
    traj = cutctl.generate(rho=3.0, seed=1)
    traj.save(root / "traj.npz")
    chk = cutctl.check(root / "traj.npz", robot_model="fr3", out=root / "check")
    run = cutctl.execute(root / "traj.npz", out=root / "run", realism="lab", plots=False)
    return {"root": root, "traj": traj, "check": chk, "run": run}


def test_generate_round_trips_through_save_and_load(chain: dict) -> None:
    traj, loaded = chain["traj"], cutctl.load_trajectory(chain["root"] / "traj.npz")
    assert isinstance(loaded, cutctl.Trajectory)
    assert loaded.rho == 3.0 and loaded.seed == 1
    for key in ("t", "position", "quaternion"):
        np.testing.assert_array_equal(getattr(loaded, key), getattr(traj, key))


def test_check_result_is_the_report_written(chain: dict) -> None:
    chk = chain["check"]
    assert chk.ok and chk.status == "ok" and chk.reason is None and chk.diagnosis is None
    assert chk.report == json.loads((chk.out / "report.json").read_text())
    assert chk.report["robot_model"] == "fr3" and chk.report["check"]["dry_run"] is True
    assert chk.log == {} and not (chk.out / "log.npz").exists()  # passed: no log
    ratios = chk.limit_ratios
    assert set(ratios) >= {"position", "velocity", "acceleration", "jerk"}
    assert all(0.0 <= v < 1.0 for v in ratios.values())
    assert chk.joint_margin_rad == chk.margins["joint_limit_margin_rad"]["min"] > 0.0
    chk.raise_for_status()  # ok: nothing raised


def test_run_report_and_log_are_the_files(chain: dict) -> None:
    run = chain["run"]
    assert run.status == "ok" and run.ok
    assert run.report == json.loads((run.out / "report.json").read_text())
    with np.load(run.out / "log.npz", allow_pickle=False) as archive:
        assert list(archive.keys()) == list(run.log)
        for key in archive:
            np.testing.assert_array_equal(archive[key], run.log[key])
    assert run.report["realism"]["name"] == "lab"
    # The executed blade follows the plan: the IK reference is the same in both.
    n = len(run.log["t"])
    assert run.log["q"].shape == (n, 7) and np.all(np.isfinite(run.log["q"]))
    assert run.report["execution"]["position_error_mm"]["max"] < 5.0


def test_features_of_a_run_equal_those_of_its_log(chain: dict) -> None:
    run = chain["run"]
    of_run, of_file = cutctl.features(run), cutctl.features(run.out / "log.npz")
    assert set(of_run.raw) == {"Amplitude", "Consistency", "Smoothness", "Energy",
                               "Confidence"}
    for name, value in of_run.raw.items():
        assert np.isfinite(value) and value == pytest.approx(of_file.raw[name], rel=1e-12)
        assert np.isfinite(of_run.z[name])
    assert 0.0 < of_run.raw["Smoothness"] <= 1.0  # a mean of two probabilities
    with pytest.raises(cutctl.InputError, match="seed"):
        cutctl.features(run, seed=-1)


@pytest.fixture(scope="module")
def forward(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("forward") / "traj.npz"
    forward_pitched_trajectory().save(path)
    return path


def test_unreachable_trajectory_is_refused_by_check_with_its_diagnosis(forward: Path) -> None:
    chk = cutctl.check(forward)
    assert not chk.ok and chk.status == "failed"
    assert chk.diagnosis is not None and chk.diagnosis["cause"] == "fully_extended"
    assert "IK tolerance" in (chk.reason or "")
    assert chk.report["error_details"]["axis"] == "position"
    assert set(chk.log) >= {"t", "q_ref", "pose_ik", "reach_margin"}  # inspectable
    assert float(np.min(chk.log["reach_margin"])) < 2e-3  # [m] under the 2 mm threshold
    with pytest.raises(cutctl.RunFailed, match="fully_extended") as raised:
        chk.raise_for_status()
    assert raised.value.report is chk.report


def test_assert_executable_fails_with_the_reach_diagnosis(forward: Path) -> None:
    with pytest.raises(AssertionError) as raised:
        assert_executable(forward, robot_model="panda")
    text = str(raised.value)
    assert "fully_extended" in text and "joint 4" in text and "t = " in text
    assert "margin" in text and str(forward) in text


def test_execute_of_a_refused_trajectory_returns_a_failed_run(forward: Path,
                                                              tmp_path: Path) -> None:
    run = cutctl.execute(forward, out=tmp_path / "run", plots=False, tissue="none")
    assert run.status == "failed" and run.diagnosis["cause"] == "fully_extended"
    assert run.report == json.loads((tmp_path / "run" / "report.json").read_text())
    assert "q" not in run.log and "q_ref" in run.log  # the IK part only
    with pytest.raises(cutctl.ExecutionRefused):
        run.raise_for_status()


def test_assert_executable_passes_and_enforces_the_joint_margin(chain: dict) -> None:
    path = chain["root"] / "traj.npz"
    result = assert_executable(path, robot_model="panda", min_joint_margin_rad=0.0)
    margin = result.joint_margin_rad
    assert margin is not None and margin > 0.0
    assert_executable(path, min_joint_margin_rad=0.99 * margin)
    with pytest.raises(AssertionError, match=r"rad from a position limit of joint \d") as raised:
        assert_executable(path, min_joint_margin_rad=1.01 * margin)
    assert f"{margin:.4f} rad" in str(raised.value)


def test_trajectory_files_lists_a_folder_for_parametrize(tmp_path: Path) -> None:
    files = trajectory_files(TRAJECTORIES_DIR / "demos")
    assert files and files == sorted(files) and all(p.suffix == ".npz" for p in files)
    with pytest.raises(cutctl.InputError, match=r"no \*\.npz"):
        trajectory_files(tmp_path)
    with pytest.raises(cutctl.InputError, match="not a directory"):
        trajectory_files(tmp_path / "missing")

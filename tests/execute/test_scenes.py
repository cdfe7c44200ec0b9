"""Scenes (--scene), the dry run (cutctl check) and the placement search (cutctl place).

The forward-pitched excision (tests/execute/test_refusals.py) is out of reach in the
default scene; ``place`` must find a placement in which ``execute --scene`` runs it
within every limit. ``check`` must accept or refuse exactly what ``execute`` does.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cutctl.cli import main
from cutctl.execute.pipeline import ExecuteOptions, check_trajectory, execute_trajectory
from cutctl.robot.config import load_scene_config
from cutctl.robot.limits import PANDA_JOINT_LIMITS as LIMITS
from cutctl.robot.panda import load_panda_model
from cutctl.robot.reach import load_panda_in_scene
from cutctl.robot.scene import build_scene
from cutctl.skill.nominal import nominal_excision
from cutctl.trajectory import Trajectory, save_trajectory
from tests.execute.test_execute import EXAMPLE, _perturbed
from tests.execute.test_refusals import forward_pitched_trajectory

SCENE_SECTIONS = ("status", "error", "trajectory", "plan", "ik", "limits", "margins", "scene")


def _scene_file(path: Path, position: str, yaw_deg: float | None = None) -> Path:
    yaw = "" if yaw_deg is None else f"yaw_deg = {yaw_deg}\n"
    path.write_text(f"[phantom]\nposition = {position}\n{yaw}size = [0.12, 0.08, 0.01]\n"
                    "[table]\nheight = 0.24\n")
    return path


@pytest.fixture(scope="module")
def forward_pitched_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("fwd") / "traj.npz"
    save_trajectory(path, forward_pitched_trajectory())
    return path


def test_place_finds_a_scene_where_execute_runs_the_forward_pitched(
        forward_pitched_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scene = tmp_path / "scene.toml"
    # A coarse grid over the default region and yaw range (27 candidates, one full check).
    assert main(["place", str(forward_pitched_file), "-o", str(scene), "--grid", "3x3x3",
                 "--checks", "1"]) == 0
    printed = capsys.readouterr().out
    assert "wrote" in printed and "ok" in printed
    config = load_scene_config(scene)
    assert not config.home_solved  # the solved home is written into the file
    out = tmp_path / "run"
    assert main(["execute", str(forward_pitched_file), "--scene", str(scene), "--out",
                 str(out), "--quiet", "--no-plots"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["status"] == "ok" and report["limits"]["ok"]
    assert max(report["limits"]["max_ratio"].values()) < 1.0
    assert report["ik"]["position_error_mm"]["max"] <= 0.05
    assert report["margins"]["combined"]["min"] > 1.0
    assert report["scene"]["file"] == str(scene)
    with np.load(out / "log.npz", allow_pickle=False) as archive:
        q = archive["q"]
        assert np.all((q >= LIMITS.q_min) & (q <= LIMITS.q_max))
        assert archive["in_tissue"].any()  # it did cut the (turned) phantom


def test_place_exits_3_when_no_placement_works(forward_pitched_file: Path,
                                              tmp_path: Path) -> None:
    scene = tmp_path / "scene.toml"
    assert main(["place", str(forward_pitched_file), "-o", str(scene), "--region",
                 "0.69:0.70,0.29:0.30", "--yaw-range", "0:0", "--grid", "2x2x1"]) == 3
    assert not scene.exists()


@pytest.mark.parametrize("command", ["execute", "check"])
def test_scene_through_the_base_is_refused(command: str, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    scene = _scene_file(tmp_path / "base.toml", "[0.05, 0.0, 0.25]")
    out = tmp_path / "run"
    assert main([command, str(EXAMPLE), "--scene", str(scene), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("cutctl: error: ")
    assert str(scene) in err[0] and "phantom.position" in err[0] and "base" in err[0]
    assert not out.exists()


def test_malformed_scene_is_exit_2_naming_file_and_key(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    scene = tmp_path / "bad.toml"
    scene.write_text("[phantom]\nposition = [0.5, 0.0, 0.25]\nsize = [0.12, 0.08, 0.01]\n"
                     "yaw_deg = 'forty'\n[table]\nheight = 0.24\n")
    assert main(["check", str(EXAMPLE), "--scene", str(scene), "--out",
                 str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert str(scene) in err and "phantom.yaw_deg" in err and "Traceback" not in err


def test_check_has_the_sections_and_exit_codes_of_execute(forward_pitched_file: Path,
                                                         tmp_path: Path) -> None:
    out = tmp_path / "ok"
    assert main(["check", str(EXAMPLE), "--out", str(out), "--quiet"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert set(SCENE_SECTIONS) <= set(report) and report["status"] == "ok"
    assert report["check"]["simulated"] is False and "execution" not in report
    assert not (out / "log.npz").exists()  # an accepted dry run writes its report only
    out = tmp_path / "refused"
    assert main(["check", str(forward_pitched_file), "--out", str(out), "--quiet"]) == 3
    report = json.loads((out / "report.json").read_text())
    assert report["status"] == "failed" and report["diagnosis"]["cause"] == "fully_extended"
    with np.load(out / "log.npz", allow_pickle=False) as archive:
        assert "q_ref" in archive.files and "q" not in archive.files
    assert (out / "margins.png").exists() and (out / "joints.png").exists()


def _family() -> list[Trajectory]:
    """The perturbed family of test_execute, plus one refused in the default scene."""
    family = [_perturbed(a * 1e-3, f, p, ph) for a, f, p, ph in (
        (2.0, 1.0, 10.0, 0.0), (2.0, 3.0, -10.0, 1.0), (1.0, 2.0, 0.0, 2.0),
        (2.0, 2.0, -10.0, 3.0), (1.5, 3.0, 10.0, 4.0))]
    nominal = nominal_excision().trajectory
    far = nominal.position.copy()
    far[:, 0] += 0.4  # [m] out of reach
    family.append(Trajectory(t=nominal.t, position=far, quaternion=nominal.quaternion))
    return family


@pytest.mark.parametrize("index", range(6))
def test_check_and_execute_agree_on_the_perturbed_family(index: int) -> None:
    trajectory = _family()[index]
    options = ExecuteOptions(tissue="none")
    dry = execute_trajectory(trajectory, options, dry_run=True)
    run = execute_trajectory(trajectory, options)
    assert dry.ok == run.ok, (dry.report["error"], run.report["error"])
    assert dry.ok == (index < 5)
    # The dry run is the same computation up to the executor: same reference.
    np.testing.assert_array_equal(dry.log["q_ref"], run.log["q_ref"])
    assert "q" not in dry.log


def test_yawed_scene_cuts_the_same_excision_in_the_phantom_frame(tmp_path: Path) -> None:
    """The example in a phantom turned by 25 deg: same phantom-frame path, same cut."""
    from cutctl.trajectory import load_trajectory

    trajectory = load_trajectory(EXAMPLE)
    panda = load_panda_in_scene(_scene_file(tmp_path / "yaw.toml", "[0.5, 0.05, 0.25]", 25.0))
    options = ExecuteOptions()
    turned = execute_trajectory(trajectory, options, panda=panda,
                                scene=build_scene(config=panda.scene))
    straight = execute_trajectory(trajectory, options)
    for result in (turned, straight):
        assert result.ok, result.report["error"]
    # Phantom-frame poses agree: the plan is the same but for its start, the blade at the
    # home (solved here, 4-digit angles in robots/scene.toml: 17 um apart); the arm differs.
    np.testing.assert_allclose(turned.log["pose_cmd"], straight.log["pose_cmd"], atol=5e-5)
    assert np.abs(turned.log["q_ref"] - straight.log["q_ref"]).max() > 0.1
    assert np.abs(turned.log["pose_sim"][:, :3] - turned.log["pose_cmd"][:, :3]).max() < 2e-3
    # The tissue saw the blade in the phantom frame: the same contact and similar forces.
    contact = np.mean(turned.log["in_tissue"] == straight.log["in_tissue"])
    assert contact > 0.99
    mean_turned = turned.report["force"]["cutting_direction"]["mean_N"]
    mean_straight = straight.report["force"]["cutting_direction"]["mean_N"]
    assert mean_turned == pytest.approx(mean_straight, rel=0.1)


def test_trials_carry_the_scene_file_into_settings_and_digests(tmp_path: Path) -> None:
    from cutctl.optimise.provenance import input_digests
    from cutctl.optimise.trial import TrialSettings

    scene = _scene_file(tmp_path / "s.toml", "[0.5, 0.0, 0.25]")
    default, placed = TrialSettings(), TrialSettings(scene=str(scene))
    assert "scene" not in default.to_json() and placed.to_json()["scene"] == str(scene)
    before = input_digests(placed)["robot_config_sha256"]
    assert before != input_digests(default)["robot_config_sha256"]
    _scene_file(scene, "[0.52, 0.0, 0.25]")
    assert input_digests(placed)["robot_config_sha256"] != before


def test_place_parses_negative_ranges() -> None:
    from cutctl.cli import build_parser
    from cutctl.execute.place import _pair, parse_grid, parse_region

    argv = ["place", "t.npz", "-o", "s.toml", "--yaw-range", "-30:-10", "--region",
            "-0.1:0.2,-0.3:0.3", "--grid", "2x3x4"]
    args = build_parser(argv).parse_args(argv)
    assert _pair(args.yaw_range, "--yaw-range") == (-30.0, -10.0)
    assert parse_region(args.region) == ((-0.1, 0.2), (-0.3, 0.3))
    assert parse_grid(args.grid) == (2, 3, 4)
    from cutctl.errors import InputError

    for bad in ("0.3:0.1,0:1", "0:1", "a:b,0:1"):
        with pytest.raises(InputError, match="--region"):
            parse_region(bad)


def test_a_dry_run_given_the_placement_equals_one_given_its_scene(tmp_path: Path) -> None:
    """check_trajectory(panda placed on a config) (no MuJoCo scene: what ``check`` does) plans,
    solves and checks exactly as with the scene of that placement, for a turned phantom
    whose file gives no home (solved by both, and reported as solved)."""
    config = load_scene_config(_scene_file(tmp_path / "turned.toml", "[0.5, 0.05, 0.25]",
                                           yaw_deg=20.0))
    assert not np.all(np.isfinite(config.q_home))  # no home in the file
    with np.load(EXAMPLE) as archive:  # the first 2 s: approach, descent, into the cut
        example = Trajectory(t=archive["t"][:201], position=archive["position"][:201],
                             quaternion=archive["quaternion"][:201], rho=None, seed=None)
    by_placement = check_trajectory(example, ExecuteOptions(),
                                    panda=load_panda_model().with_scene(config))
    by_scene = execute_trajectory(example, ExecuteOptions(), scene=build_scene(config=config),
                                  dry_run=True)
    assert by_placement.ok and by_scene.ok
    assert by_placement.report["scene"]["home_solved"] is True
    for section in SCENE_SECTIONS:
        if section in ("plan", "ik"):  # timings and solve times aside
            for key in by_scene.report[section]:
                if key not in ("solve_us",):
                    assert by_placement.report[section][key] == by_scene.report[section][key]
        else:
            assert by_placement.report[section] == by_scene.report[section], section
    assert by_placement.log.keys() == by_scene.log.keys()
    for key, value in by_scene.log.items():
        assert np.array_equal(by_placement.log[key], value), key

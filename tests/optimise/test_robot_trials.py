"""Robot trials without a robot: the BO roles (aborted trials out of the GP, rejected
candidates out of the domain), the forwarded flags, the refusals, the prompt and the
classification of a trial's report (cutctl.optimise.robot)."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest

from cutctl.cli import build_parser, main
from cutctl.errors import ExecutionRefused
from cutctl.optimise.bo import (
    EXCLUSION_RADIUS,
    BOSettings,
    Evaluation,
    gp_training_data,
    propose_next,
    run_bo,
)
from cutctl.optimise.journal import (
    ROLE_ABORTED,
    ROLE_REJECTED,
    ROLE_TRIAL,
    JournalRecord,
    load_journal,
)
from cutctl.optimise.robot import RobotTrial, forwarded_robot_argv
from cutctl.optimise.trial import TrialSettings


def _bump(rho: float) -> float:
    return float(np.exp(-0.5 * ((rho - 6.0) / 1.5) ** 2))


def test_aborted_trials_are_journaled_and_never_given_to_the_gp(tmp_path: Path) -> None:
    calls: list[float] = []

    def evaluate(rho: float, seed: int) -> Evaluation:
        calls.append(rho)
        if len(calls) == 2:  # the second trial is stopped mid-motion
            return Evaluation.failure("aborted: interrupted", ROLE_ABORTED)
        return Evaluation.success(_bump(rho))

    settings = BOSettings(iterations=4)
    result = run_bo(evaluate, settings, tmp_path / "j.jsonl")
    roles = [r.role for r in result.records]
    assert roles == [ROLE_TRIAL, ROLE_ABORTED, ROLE_TRIAL, ROLE_TRIAL, ROLE_TRIAL]
    assert sum(r.is_trial for r in result.records) == settings.iterations
    x, y = gp_training_data(result.records)
    trials = [r for r in result.records if r.is_trial]
    assert x.tolist() == [r.rho for r in trials] and y.tolist() == [r.value for r in trials]
    # The aborted trial left no trace in the search: the next proposal is the one made
    # without it, i.e. the same rho again (with the next seed).
    assert result.records[2].rho == pytest.approx(result.records[1].rho, abs=1e-12)
    assert result.records[2].seed != result.records[1].seed
    # Journaled with its role; a reload gives the same records.
    _, records, _ = load_journal(tmp_path / "j.jsonl")
    assert [r.role for r in records] == roles
    line = (tmp_path / "j.jsonl").read_text().splitlines()[2]
    assert json.loads(line)["role"] == ROLE_ABORTED


def test_rejected_candidates_leave_the_domain(tmp_path: Path) -> None:
    rejected_below = 2.0  # every plan with rho < 2 "fails check"

    def screen(rho: float, seed: int) -> str | None:
        return "check: joint 4 at its limit" if rho < rejected_below else None

    def evaluate(rho: float, seed: int) -> Evaluation:
        assert rho >= rejected_below  # never a candidate whose plan failed
        return Evaluation.success(-abs(rho - 1.5))  # best towards the refused region

    settings = BOSettings(iterations=4)
    result = run_bo(evaluate, settings, tmp_path / "j.jsonl", screen=screen)
    trials = [r for r in result.records if r.is_trial]
    rejected = [r for r in result.records if r.role == ROLE_REJECTED]
    assert len(trials) == 4 and rejected
    assert all(not r.ok and r.reason.startswith("check:") for r in rejected)  # type: ignore[union-attr]
    # No trial lies within the exclusion radius of a rejected candidate, and no rejected
    # candidate was proposed twice.
    for trial in trials:
        assert all(abs(trial.rho - r.rho) > EXCLUSION_RADIUS for r in rejected)
    assert len({round(r.rho, 9) for r in rejected}) == len(rejected)
    # The first trial: rho = 1 was rejected, then the smallest rho left in the domain.
    assert result.records[0].role == ROLE_REJECTED and result.records[0].rho == 1.0
    # Resuming proposes exactly what the uninterrupted run did.
    resumed = run_bo(evaluate, BOSettings(iterations=4), tmp_path / "j.jsonl", resume=True,
                     screen=screen)
    assert resumed.evaluated_now == 0 and resumed.records == result.records


def test_a_fully_rejected_domain_stops_the_run(tmp_path: Path) -> None:
    with pytest.raises(ExecutionRefused, match="rejected"):
        run_bo(lambda rho, seed: Evaluation.success(1.0), BOSettings(iterations=2),
               tmp_path / "j.jsonl", screen=lambda rho, seed: "check: refused")
    _, records, _ = load_journal(tmp_path / "j.jsonl")
    assert records and all(r.role == ROLE_REJECTED for r in records)


def test_proposals_ignore_aborted_records() -> None:
    settings = BOSettings()
    trials = [JournalRecord(0, 1.0, 1, "ok", None, 0.2), JournalRecord(1, 10.0, 2, "ok", None, 0.5)]
    aborted = JournalRecord(2, 4.0, 3, "failed", "aborted: fault", None, role=ROLE_ABORTED)
    assert propose_next([*trials, aborted], settings) == propose_next(trials, settings)


def _parse(command: str, *extra: str) -> object:
    argv = [command, *extra]
    return build_parser(argv).parse_args(argv)


def test_robot_flags_are_forwarded_to_execute_as_given() -> None:
    args = _parse("bo", "--objective", "max:Smoothness", "--robot", "10.0.0.2",
                  "--robot-model", "fr3", "--control", "torque", "--no-realtime", "--yes",
                  "--allow-estimate")
    argv = forwarded_robot_argv(args)  # type: ignore[arg-type]
    assert argv[:2] == ["--robot", "10.0.0.2"]
    assert "--unattended" not in argv and "--allow-estimate" not in argv
    execute = _parse("execute", "t.npz", *argv)
    for dest in ("robot", "robot_model", "control", "yes", "no_realtime"):
        assert getattr(execute, dest) == getattr(args, dest), dest
    assert forwarded_robot_argv(_parse("sweep")) == []  # type: ignore[arg-type]


@pytest.mark.parametrize(("argv", "message"), [
    (["bo", "--objective", "max:Smoothness", "--robot", "h", "--yes", "--unattended"],
     "--allow-estimate"),
    (["sweep", "--robot", "h", "--yes", "--unattended", "--workers", "2"], "one trial at a time"),
    (["sweep", "--robot", "h", "--yes"], "needs a terminal"),
    (["sweep", "--unattended"], "apply to a robot run"),
    (["bo", "--objective", "max:Smoothness", "--allow-estimate"], "apply to a robot run"),
])
def test_robot_runs_refused_before_anything_is_written(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str],
        message: str) -> None:
    out = tmp_path / "out"
    assert main([*argv, "--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def _trial(tmp_path: Path, answers: str = "", unattended: bool = False) -> RobotTrial:
    return RobotTrial(out=tmp_path, robot_argv=("--robot", "h"), unattended=unattended,
                      precheck=False, stdin=io.StringIO(answers), stderr=io.StringIO())


def test_prompt_skip_and_stop(tmp_path: Path) -> None:
    trial = _trial(tmp_path, "s\nq\n")
    skipped = trial(2.0, 7, TrialSettings())
    assert not skipped.ok and skipped.role == ROLE_ABORTED and "skipped" in (skipped.reason or "")
    prompt = trial.stderr.getvalue()  # type: ignore[attr-defined]
    assert "place a fresh phantom (or move to site 1)" in prompt and "s skips, q stops" in prompt
    with pytest.raises(KeyboardInterrupt):
        trial(2.0, 8, TrialSettings())
    with pytest.raises(KeyboardInterrupt):  # end of input: stop too
        _trial(tmp_path, "")(2.0, 9, TrialSettings())
    assert not (tmp_path / "trials").exists()  # nothing ran


def _report(directory: Path, status: str, error: str | None, stage: str | None) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    details = None if stage is None else {"stage": stage}
    (directory / "report.json").write_text(json.dumps(
        {"status": status, "error": error, "error_details": details}))
    return directory


def test_outcomes_from_the_report(tmp_path: Path) -> None:
    trial = _trial(tmp_path, unattended=True)
    fault = trial._outcome(3.0, 1, _report(tmp_path / "a", "failed",
                                           "libfranka: reflex (t = 2.1 s)", "motion"), 0.0)
    assert fault.role == ROLE_ABORTED and fault.reason.startswith("aborted: libfranka")  # type: ignore[union-attr]
    refused = trial._outcome(3.0, 1, _report(tmp_path / "b", "failed",
                                             "the joint reference q_ref would break", None), 0.0)
    assert refused.role == ROLE_TRIAL and not refused.ok  # the GP sees it, as in simulation
    not_confirmed = trial._outcome(3.0, 1, _report(tmp_path / "c", "failed",
                                                   "motion not confirmed", "confirm"), 0.0)
    assert not_confirmed.role == ROLE_ABORTED
    with pytest.raises(ExecutionRefused, match="not journaled"):
        trial._outcome(3.0, 1, _report(tmp_path / "d", "failed", "cannot reach robot h",
                                       "connect"), 0.0)
    assert not trial.stop_requested
    interrupted = trial._outcome(3.0, 1, _report(tmp_path / "e", "failed",
                                                 "interrupted (Ctrl-C): motion stopped",
                                                 "motion"), 0.0)
    assert interrupted.role == ROLE_ABORTED and trial.stop_requested
    with pytest.raises(KeyboardInterrupt):  # journaled first, then the run stops
        trial(3.0, 2, TrialSettings())


def test_a_crashed_attempt_is_kept_aside(tmp_path: Path) -> None:
    trial = _trial(tmp_path, unattended=True)
    first = trial._new_directory(2.5, 4)
    (first / "traj.npz").write_bytes(b"x")
    second = trial._new_directory(2.5, 4)
    assert second == first and not any(second.iterdir())
    kept = first.with_name(first.name + "_attempt-1")
    assert (kept / "traj.npz").read_bytes() == b"x"
    assert trial._site() == 2  # one trial directory so far (the attempt is not counted)


def test_screen_runs_the_pre_motion_checks(tmp_path: Path) -> None:
    # A 2 mm thin phantom: the 3 mm deep cut goes through it, and check refuses the plan
    # before the IK; the default 10 mm phantom passes.
    scene = tmp_path / "thin.toml"
    scene.write_text("[phantom]\nposition = [0.55, 0.0, 0.25]\nsize = [0.12, 0.08, 0.002]\n"
                     "[table]\nheight = 0.248\n"
                     "[home]\nq = [0.0, -0.4003, 0.0, -2.2957, 0.0, 1.8954, 0.7854]\n")
    trial = _trial(tmp_path, unattended=True)
    reason = trial.screen(5.0, 3, TrialSettings(scene=str(scene)))
    assert reason is not None and reason.startswith("check:") and "phantom" in reason
    saved = json.loads((tmp_path / "trials" / "rho5.0000_seed3_check" / "report.json")
                       .read_text())
    assert saved["status"] == "failed"
    assert trial._site() == 1  # a rejected candidate is not a trial site
    assert trial.screen(5.0, 3, TrialSettings()) is None

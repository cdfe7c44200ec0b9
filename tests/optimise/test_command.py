"""`cutctl bo` / `cutctl sweep` through cutctl.cli.main: bad arguments, end-to-end runs."""

from __future__ import annotations

import functools
import json
import re
import sys
from pathlib import Path

import pytest

from cutctl import api
from cutctl.cli import main
from cutctl.optimise import sweep, trial
from cutctl.optimise.journal import load_journal
from cutctl.optimise.synthetic import SyntheticChain
from cutctl.optimise.trial import TrialResult, TrialSettings, objective_evaluator
from cutctl.skill.model import default_model_path

from .helpers import fake_reference


@pytest.mark.parametrize("argv, message", [
    (["bo", "--objective", "Sharpness"], "unknown feature"),
    (["bo", "--objective", "maximise:Smoothness"], "unknown objective"),
    (["bo", "--objective", "expert:Z"], "expert"),
    (["bo", "--objective", "Smoothness", "--iterations", "0"], "iterations"),
    (["bo", "--objective", "Smoothness", "--seed", "-3"], "seed"),
    (["bo", "--objective", "match:Smoothness"], "needs a target"),
    (["bo", "--objective", "Smoothness", "--iterations", "x"], "invalid int"),
    (["bo", "--objective", "Smoothness", "--noise", "0"], "--noise"),
    (["bo", "--objective", "Smoothness", "--noise", "-0.1"], "--noise"),
    (["bo", "--objective", "Smoothness", "--noise", "nan"], "--noise"),
    (["bo", "--objective", "Smoothness", "--model", "missing.json"], "no such file"),
    (["bo"], "--objective"),
    (["sweep", "--rho", "1:10:0"], "empty range"),
    (["sweep", "--rho", "0.5:10:5"], r"\[1, 10\]"),
    (["sweep", "--rho", "1:12:5"], r"\[1, 10\]"),
    (["sweep", "--rho", "10:1:5"], "above"),
    (["sweep", "--seeds", "0"], "seeds"),
    (["sweep", "--workers", "0"], "workers"),
    (["sweep", "--nominal", "missing.npz"], "no such file"),
])
def test_bad_arguments_exit_2_and_write_nothing(tmp_path: Path, capsys: pytest.CaptureFixture,
                                                monkeypatch: pytest.MonkeyPatch,
                                                argv: list[str], message: str) -> None:
    monkeypatch.setattr("cutctl.optimise.objectives._load_reference", fake_reference)
    out = tmp_path / "out"
    code = main([*argv, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("cutctl: error: ")
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert re.search(message, err), err
    assert not out.exists()


def test_bo_end_to_end_with_a_synthetic_chain(tmp_path: Path, capsys: pytest.CaptureFixture,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(api, "_require_chain", lambda: None)
    monkeypatch.setattr("cutctl.optimise.objectives._load_reference", fake_reference)
    monkeypatch.setattr(trial, "objective_evaluator", lambda objective, settings:
                        objective_evaluator(objective, settings, trial_fn=SyntheticChain(0.0)))
    out = tmp_path / "bo"
    assert main(["bo", "--objective", "Smoothness", "--iterations", "4", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "best observed: rho = " in text and "[4/4]" in text
    result = json.loads((out / "bo_result.json").read_text())
    assert result["objective"]["spec"] == "max:Smoothness"
    assert result["n_evaluations"] == 4
    assert result["settings"]["iterations"] == 4 and result["settings"]["epsilon"] == 2.0
    # Noise-free synthetic Smoothness rises with rho: the best sample is at rho = 10.
    assert result["best"]["rho"] == 10.0
    assert (out / "bo_posterior.png").stat().st_size > 0
    # Rerunning without --resume is refused; --resume with more iterations extends it.
    assert main(["bo", "--objective", "Smoothness", "--out", str(out)]) == 2
    assert main(["bo", "--objective", "Smoothness", "--iterations", "5", "--out", str(out),
                 "--resume"]) == 0
    assert len(load_journal(out / "journal.jsonl")[1]) == 5
    assert main(["bo", "--objective", "min:Energy", "--iterations", "5", "--out", str(out),
                 "--resume"]) == 2
    # Expert objective: the contour figure as well.
    out_e = tmp_path / "bo_expert"
    assert main(["bo", "--objective", "expert:A", "--iterations", "3", "--out", str(out_e)]) == 0
    assert (out_e / "bo_expert_contour.png").stat().st_size > 0
    expert = json.loads((out_e / "bo_result.json").read_text())
    assert expert["best"]["value"] in (0.0, 1.0, 2.0, 3.0)


def test_sweep_end_to_end_with_a_synthetic_chain(tmp_path: Path, capsys: pytest.CaptureFixture,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(api, "_require_chain", lambda: None)
    monkeypatch.setattr(api, "_plot_reference", fake_reference)
    monkeypatch.setattr(sweep, "run_sweep", functools.partial(
        sweep.run_sweep, trial_fn=SyntheticChain(fail_seeds=frozenset({1}))))
    out = tmp_path / "sw"
    assert main(["sweep", "--rho", "1:10:4", "--seeds", "2", "--workers", "1", "--out", str(out),
                 "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "8 trials (4 failed)" in text
    assert "Smoothness" in text and "+0.74" in text and "n.s." in text
    for name in ("sweep.csv", "correlations.json", "sweep_features.png", "journal.jsonl"):
        assert (out / name).stat().st_size > 0
    assert len((out / "sweep.csv").read_text().splitlines()) == 9


def test_ray_missing_is_a_clear_input_error(tmp_path: Path, capsys: pytest.CaptureFixture,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    out = tmp_path / "out"
    assert main(["sweep", "--ray", "local", "--out", str(out)]) == 2
    assert "pip install 'cutctl[ray]'" in capsys.readouterr().err
    assert not out.exists()



def test_bo_reports_the_best_sample_and_the_recommended_rho(
        tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(api, "_require_chain", lambda: None)
    monkeypatch.setattr(trial, "objective_evaluator", lambda objective, settings:
                        objective_evaluator(objective, settings, trial_fn=SyntheticChain()))
    labels: list[str] = []

    def capture(fig, path, **kwargs):  # the figure's legend, instead of a PNG
        labels.extend(t.get_text() for ax in fig.axes if ax.get_legend()
                      for t in ax.get_legend().get_texts())
        Path(path).write_bytes(b"")

    monkeypatch.setattr("cutctl.optimise.plots.save_figure", capture)
    out = tmp_path / "bo"
    assert main(["bo", "--objective", "Smoothness", "--iterations", "5", "--noise", "0.3",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    result = json.loads((out / "bo_result.json").read_text())
    assert result["settings"]["noise_variance"] == 0.3
    best, rec = result["best"], result["recommended"]
    assert best["value"] == max(e["value"] for e in result["evaluations"] if e["value"] is not None)
    assert {"posterior_mean", "posterior_std"} <= set(best)
    assert 1.0 <= rec["rho"] <= 10.0 and rec["posterior_std"] >= 0.0
    assert "argmax of the GP posterior mean" in rec["method"]
    assert re.search(rf"best observed: rho = {best['rho']:.4f} \(evaluation \d\)", text)
    assert f"recommended:   rho = {rec['rho']:.4f}" in text and "noise variance 0.3" in text
    assert any(label.startswith("best observed: rho = ") for label in labels)
    assert any(label.startswith(f"recommended: rho = {rec['rho']:.2f}") for label in labels)
    # The noise is part of the run: resuming with another one is refused.
    assert main(["bo", "--objective", "Smoothness", "--iterations", "6", "--noise", "0.1",
                 "--out", str(out), "--resume"]) == 2
    assert "noise_variance" in capsys.readouterr().err



class DyingChain:
    """SyntheticChain that is killed (KeyboardInterrupt) once ``budget`` trials have run."""

    def __init__(self, budget: int | None) -> None:
        self.budget = budget
        self.calls = 0

    def __call__(self, rho: float, seed: int, settings: TrialSettings) -> TrialResult:
        if self.budget is not None and self.calls >= self.budget:
            raise KeyboardInterrupt
        self.calls += 1
        return SyntheticChain()(rho, seed, settings)


def _model_copy(path: Path) -> Path:
    path.write_bytes(default_model_path().read_bytes())
    return path


def _edit_model(path: Path) -> None:
    text = path.read_text()
    assert '"c_x": 0.' in text
    path.write_text(text.replace('"c_x": 0.', '"c_x": 1.', 1))


@pytest.mark.parametrize("kind", ["bo", "sweep"])
def test_resume_after_the_model_file_changed_is_refused(
        tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch,
        kind: str) -> None:
    monkeypatch.setattr(api, "_require_chain", lambda: None)
    chain = DyingChain(budget=2)
    monkeypatch.setattr(trial, "objective_evaluator", lambda objective, settings:
                        objective_evaluator(objective, settings, trial_fn=chain))
    monkeypatch.setattr(sweep, "run_sweep", functools.partial(sweep.run_sweep, trial_fn=chain))
    model, out = _model_copy(tmp_path / "model.json"), tmp_path / "run"
    argv = (["bo", "--objective", "Smoothness", "--iterations", "4"] if kind == "bo" else
            ["sweep", "--rho", "1:10:3", "--seeds", "2", "--workers", "1", "--no-progress",
             "--no-plots"]) + ["--model", str(model), "--out", str(out)]
    assert main(argv) == 130  # killed after two trials
    assert len(load_journal(out / "journal.jsonl")[1]) == 2
    capsys.readouterr()
    _edit_model(model)
    chain.budget = None
    assert main([*argv, "--resume"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cutctl: error: ") and len(err.strip().splitlines()) == 1
    assert "inputs.behaviour_model_sha256" in err and "different run" in err
    assert len(load_journal(out / "journal.jsonl")[1]) == 2  # nothing added
    assert chain.calls == 2
    # The same inputs resume: the edit undone, the run completes without repeating a trial.
    model.write_bytes(default_model_path().read_bytes())
    assert main([*argv, "--resume"]) == 0
    assert chain.calls == (4 if kind == "bo" else 6)

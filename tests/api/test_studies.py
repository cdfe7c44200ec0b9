"""cutctl.bo and cutctl.sweep on a synthetic chain (cutctl.optimise.synthetic: features
as known functions of rho, no simulation): the Study is the journal's records and the
files written; bad input is an InputError before anything is written."""

from __future__ import annotations

import functools
from pathlib import Path

import pytest

import cutctl
from cutctl import api
from cutctl.optimise import sweep, trial
from cutctl.optimise.journal import load_journal
from cutctl.optimise.synthetic import SyntheticChain
from tests.optimise.helpers import fake_reference


@pytest.fixture
def synthetic(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(api, "_require_chain", lambda: None)
    monkeypatch.setattr(api, "_plot_reference", fake_reference)
    monkeypatch.setattr("cutctl.optimise.objectives._load_reference", fake_reference)
    evaluator = trial.objective_evaluator
    monkeypatch.setattr(trial, "objective_evaluator", lambda objective, settings:
                        evaluator(objective, settings, trial_fn=SyntheticChain(0.0)))
    monkeypatch.setattr(sweep, "run_sweep", functools.partial(
        sweep.run_sweep, trial_fn=SyntheticChain(0.0)))


def test_bo_returns_the_journaled_study(tmp_path: Path, synthetic: None) -> None:
    seen: list[int] = []
    study = cutctl.bo(objective="Smoothness", iterations=4, out=tmp_path / "bo",
                      plots=False, on_record=lambda record, total: seen.append(total))
    assert seen == [4, 4, 4, 4]
    assert study.result is not None and study.bo_settings is not None
    assert study.records[0].rho == 1.0  # the paper's first sample
    journaled = load_journal(tmp_path / "bo" / "journal.jsonl")[1]
    assert [(r.rho, r.value) for r in journaled] == [(r.rho, r.value) for r in study.records]
    # The synthetic Smoothness rises with rho: the best observed is the largest rho seen.
    best = study.result.best
    assert best is not None and best.rho == max(r.rho for r in study.records)
    assert tmp_path / "bo" / "bo_result.json" in study.files


def test_sweep_over_a_list_of_rho(tmp_path: Path, synthetic: None) -> None:
    study = cutctl.sweep(rho=[1.0, 5.5, 10.0], seeds=2, out=tmp_path / "sw", workers=1,
                         plots=False)
    assert sorted((r.rho, r.seed) for r in study.records) == [
        (rho, seed) for rho in (1.0, 5.5, 10.0) for seed in (0, 1)]
    assert study.correlations["Smoothness"]["r"] > 0.9  # rises with rho by construction
    assert (tmp_path / "sw" / "sweep.csv").is_file()


@pytest.mark.parametrize(("call", "message"), [
    (lambda out: cutctl.bo(objective="Smoothnes", out=out), "Smoothnes"),
    (lambda out: cutctl.bo(objective="Smoothness", epsilon=float("nan"), out=out), "epsilon"),
    (lambda out: cutctl.bo(objective="Smoothness", out=out, tissue="jelly"), "tissue"),
    (lambda out: cutctl.sweep(rho=[1.0, 42.0], out=out), "rho must be in"),
    (lambda out: cutctl.sweep(rho="1:10:3", seeds=0, out=out), "seeds"),
    (lambda out: cutctl.sweep(rho="1:10:3", model="missing.json", out=out), "no such file"),
])
def test_bad_study_input_is_an_input_error_and_writes_nothing(tmp_path: Path, call,
                                                              message: str) -> None:
    out = tmp_path / "out"
    with pytest.raises(cutctl.InputError, match=message):
        call(out)
    assert not out.exists()

"""Sweeps: rho grid parsing, pool/serial/Ray agreement, failures, CSV, correlations."""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import pearsonr

from cutctl.errors import InputError
from cutctl.optimise.journal import JournalRecord, load_journal
from cutctl.optimise.objectives import FEATURE_NAMES
from cutctl.optimise.outputs import write_sweep_outputs
from cutctl.optimise.sweep import (
    correlations,
    csv_columns,
    make_tasks,
    parse_rho_grid,
    run_sweep,
    run_trials,
)
from cutctl.optimise.synthetic import SyntheticChain, synthetic_features
from cutctl.optimise.trial import TrialResult, TrialSettings

from .helpers import fake_reference

CHAIN = SyntheticChain(fail_seeds=frozenset({2}))


def signature(records: list[JournalRecord]) -> list[tuple]:
    return [(r.index, r.rho, r.seed, r.status, r.reason, dict(r.raw), dict(r.z))
            for r in records]


def test_parse_rho_grid() -> None:
    np.testing.assert_allclose(parse_rho_grid("1:10:19"), np.linspace(1, 10, 19))
    assert parse_rho_grid("1:10:19")[1] == 1.5
    np.testing.assert_array_equal(parse_rho_grid("2:8:3"), [2.0, 5.0, 8.0])
    np.testing.assert_array_equal(parse_rho_grid("4.5"), [4.5])
    np.testing.assert_array_equal(parse_rho_grid("3:3:1"), [3.0])
    for bad, message in [("1:10:0", "empty"), ("0:10:5", r"\[1, 10\]"), ("1:11:5", r"\[1, 10\]"),
                         ("5:2:3", "above"), ("1:10", "START:STOP:COUNT"), ("a:b:c", "START"),
                         ("2:3:1", "count of 1"), ("nan:3:3", "finite")]:
        with pytest.raises(InputError, match=message):
            parse_rho_grid(bad)


def test_tasks_cover_the_grid() -> None:
    tasks = make_tasks([1.0, 2.0], 3)
    assert [(t.index, t.rho, t.seed) for t in tasks] == [
        (0, 1.0, 0), (1, 1.0, 1), (2, 1.0, 2), (3, 2.0, 0), (4, 2.0, 1), (5, 2.0, 2)]
    with pytest.raises(InputError, match="seeds"):
        make_tasks([1.0], 0)


def realism_as_reason(rho: float, seed: int, settings: TrialSettings) -> TrialResult:
    """A trial that reports which settings it ran with (picklable: top level)."""
    return TrialResult(rho, seed, "failed", settings.realism)


def test_run_trials_runs_each_job_with_its_own_settings() -> None:
    """Jobs of different settings in one pool (as calibrate's batches): every result is
    its own job's, serial or pooled, and each job comes back exactly once."""
    tasks = make_tasks([1.0, 2.0, 3.0], 2)
    jobs = [(task, TrialSettings(realism="ideal" if task.index % 3 else "lab"))
            for task in tasks]
    for workers in (1, 2):
        results = dict(run_trials(jobs, realism_as_reason, workers))
        assert sorted(results) == list(range(len(jobs)))
        for position, (task, settings) in enumerate(jobs):
            assert (results[position].rho, results[position].seed) == (task.rho, task.seed)
            assert results[position].reason == settings.realism


def test_pool_equals_serial_and_failed_trials_go_on(tmp_path: Path) -> None:
    rhos = parse_rho_grid("1:10:4")
    serial = run_sweep(rhos, 3, tmp_path / "s.jsonl", backend="serial", trial_fn=CHAIN,
                       progress=False)
    pool = run_sweep(rhos, 3, tmp_path / "p.jsonl", backend="pool", workers=2,
                     trial_fn=CHAIN, progress=False)
    assert signature(pool) == signature(serial)
    assert len(pool) == 12
    failed = [r for r in pool if not r.ok]
    assert [r.seed for r in failed] == [2, 2, 2, 2]
    assert all(r.reason == "synthetic refusal (seed 2)" for r in failed)
    expected_raw, _ = synthetic_features(float(rhos[1]), 1)
    assert pool[4].raw == expected_raw
    assert len(load_journal(tmp_path / "p.jsonl")[1]) == 12


def exploding_trial(rho: float, seed: int, settings: TrialSettings) -> TrialResult:
    if seed == 1:
        raise RuntimeError("solver blew up\nsecond line")
    return SyntheticChain()(rho, seed, settings)


def input_error_trial(rho: float, seed: int, settings: TrialSettings) -> TrialResult:
    raise InputError("--model m.json: no such file")


def test_unexpected_exception_is_a_failed_trial_but_input_error_stops(tmp_path: Path) -> None:
    records = run_sweep([1.0, 2.0], 2, tmp_path / "a.jsonl", backend="pool", workers=2,
                        trial_fn=exploding_trial, progress=False)
    assert [r.status for r in records] == ["ok", "failed", "ok", "failed"]
    assert records[1].reason == "error: RuntimeError: solver blew up"
    with pytest.raises(InputError, match="no such file"):
        run_sweep([1.0], 1, tmp_path / "b.jsonl", backend="pool", workers=2,
                  trial_fn=input_error_trial, progress=False)


class KillAfter:
    """Picklable-free serial trial function that dies after n calls."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.calls: list[tuple[float, int]] = []

    def __call__(self, rho: float, seed: int, settings: TrialSettings) -> TrialResult:
        if len(self.calls) >= self.n:
            raise KeyboardInterrupt
        self.calls.append((rho, seed))
        return SyntheticChain()(rho, seed, settings)

    def __repr__(self) -> str:
        return "KillAfter"


def test_sweep_resume_repeats_nothing(tmp_path: Path) -> None:
    path = tmp_path / "j.jsonl"
    first = KillAfter(4)
    with pytest.raises(KeyboardInterrupt):
        run_sweep([1.0, 5.0, 9.0], 3, path, backend="serial", trial_fn=first, progress=False)
    second = KillAfter(100)
    records = run_sweep([1.0, 5.0, 9.0], 3, path, backend="serial", trial_fn=second,
                        resume=True, progress=False)
    assert len(first.calls) + len(second.calls) == 9
    assert set(first.calls).isdisjoint(second.calls)
    assert [r.index for r in records] == list(range(9))
    with pytest.raises(InputError, match="rho"):
        run_sweep([1.0, 5.0], 3, path, backend="serial", trial_fn=second, resume=True,
                  progress=False)


def test_outputs_csv_and_correlations(tmp_path: Path) -> None:
    rhos = parse_rho_grid("1:10:10")
    records = run_sweep(rhos, 4, tmp_path / "journal.jsonl", backend="serial", trial_fn=CHAIN,
                        progress=False)
    table, written = write_sweep_outputs(tmp_path, records, fake_reference(), plot=True)
    assert {p.name for p in written} == {"sweep.csv", "correlations.json", "sweep_features.png"}
    with open(tmp_path / "sweep.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == csv_columns()
    assert len(rows) == 40
    assert rows[2]["status"] == "failed" and rows[2]["Smoothness"] == ""
    assert rows[2]["reason"] == "synthetic refusal (seed 2)"
    assert float(rows[1]["Smoothness"]) == records[1].raw["Smoothness"]
    assert float(rows[1]["Smoothness_z"]) == records[1].z["Smoothness"]
    saved = json.loads((tmp_path / "correlations.json").read_text())
    assert saved["n_trials"] == 40 and saved["n_failed"] == 10
    ok = [r for r in records if r.ok]
    for name in FEATURE_NAMES:
        expected = pearsonr([r.rho for r in ok], [r.raw[name] for r in ok])
        assert table[name]["n"] == 30
        assert table[name]["r"] == pytest.approx(expected.statistic, rel=1e-12)
        assert table[name]["p"] == pytest.approx(expected.pvalue, rel=1e-9)
        assert saved["features"][name]["r"] == pytest.approx(expected.statistic)
    # The synthetic chain's slopes: strong positive correlations, none for Amplitude.
    assert table["Smoothness"]["r"] > 0.8 and table["Consistency"]["r"] > 0.8
    assert table["Smoothness"]["significant"] and table["Confidence"]["significant"]
    assert abs(table["Amplitude"]["r"]) < 0.4
    assert saved["features"]["Smoothness"]["paper_r"] == 0.74
    assert saved["features"]["Amplitude"]["paper_r"] is None


def test_too_few_trials_give_no_correlation() -> None:
    records = [JournalRecord(i, 1.0 + i, 0, "ok", raw={n: float(i) for n in FEATURE_NAMES})
               for i in range(2)]
    assert all(v["r"] is None for v in correlations(records).values())
    constant = [JournalRecord(i, 1.0 + i, 0, "ok", raw={n: 1.0 for n in FEATURE_NAMES})
                for i in range(5)]
    assert all(v["r"] is None for v in correlations(constant).values())


@pytest.fixture(scope="module")
def local_ray() -> Iterator[object]:
    ray = pytest.importorskip("ray")
    # Workers import this test module by name (for the trial functions defined here).
    paths = [str(Path(__file__).resolve().parents[1]), os.environ.get("PYTHONPATH", "")]
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": os.pathsep.join(p for p in paths if p)}})
    try:
        yield ray
    finally:
        ray.shutdown()


def test_ray_gives_the_same_results_as_the_pool(tmp_path: Path, local_ray: object) -> None:
    rhos = parse_rho_grid("1:10:5")
    pool = run_sweep(rhos, 3, tmp_path / "p.jsonl", backend="pool", workers=2, trial_fn=CHAIN,
                     progress=False)
    on_ray = run_sweep(rhos, 3, tmp_path / "r.jsonl", backend="ray", trial_fn=CHAIN,
                       progress=False)
    assert signature(on_ray) == signature(pool)
    assert sum(not r.ok for r in on_ray) == 5
    assert all(math.isfinite(r.raw["Smoothness"]) for r in on_ray if r.ok)
    with pytest.raises(InputError, match="no such file"):
        run_sweep([1.0], 1, tmp_path / "e.jsonl", backend="ray", trial_fn=input_error_trial,
                  progress=False)

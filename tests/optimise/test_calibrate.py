"""`cutctl calibrate`: the force-level fit on synthetic data (round trip), the force
linearity the candidate screening relies on, the TOML writing, and refused configurations."""

from __future__ import annotations

import dataclasses
import functools
import re
from pathlib import Path

import numpy as np
import pytest

from cutctl.cli import main
from cutctl.errors import ConfigError, InputError
from cutctl.forces.model_fit import fit_profiles
from cutctl.forces.settings import default_settings
from cutctl.optimise.calibrate import (
    HEADER_BEGIN,
    Population,
    ToughnessStep,
    fit_toughness,
    rescale_force_level,
    set_toml_values,
    spread_objective,
    with_header,
    write_config_atomic,
)
from cutctl.sim.tissue.config import DEFAULT_TISSUE_PATH, load_tissue_config

SAMPLES = 120  # 4 s at 30 Hz, the analysis window


def synthetic_profiles(toughness: float, seed: int, scale: float = 10.0) -> list[np.ndarray]:
    """Normalised 30 Hz cut profiles of a synthetic phantom: a friction offset that does
    not scale with the toughness, plus a fracture part proportional to it, modulated by
    a sawing-like rise and fall and a little noise (the seed's)."""
    rng = np.random.default_rng(seed)
    t = np.arange(SAMPLES) / 30.0
    cuts = []
    for _ in range(2):
        fracture = toughness * 0.003 * (1.0 + 0.5 * np.sin(2 * np.pi * 1.2 * t
                                                           + rng.uniform(0, 6.3)))
        friction = 0.6 + 0.05 * rng.standard_normal(SAMPLES)
        cuts.append((friction + fracture + 0.05 * rng.standard_normal(SAMPLES)) / scale)
    return cuts


FAST = dataclasses.replace(default_settings(), n_restarts=2)  # the arithmetic, not the restarts


def model_features(profiles: list[np.ndarray], seed: int) -> dict[str, float]:
    """Amplitude, Consistency, Smoothness, Energy of normalised profiles (no z-scores)."""
    return fit_profiles(profiles, FAST, seed)[2]


@functools.lru_cache(maxsize=64)
def median_amplitude(toughness: float) -> float:
    """The synthetic chain's median Amplitude over 3 'trials' (seeds)."""
    return float(np.median([model_features(synthetic_profiles(toughness, s), s)["Amplitude"]
                            for s in range(3)]))


def test_force_level_fit_recovers_a_known_toughness() -> None:
    # Round trip: the target is the median Amplitude the synthetic chain gives at a known
    # toughness; starting from another one, the secant fit finds it again. Friction does
    # not scale with the toughness, so the proportional first guess alone misses.
    known, start = 1150.0, 800.0
    target = median_amplitude(known)
    start_step = ToughnessStep(start, median_amplitude(start))
    proportional = start * target / start_step.amplitude
    assert abs(median_amplitude(proportional) / target - 1.0) > 0.03
    fit = fit_toughness(median_amplitude, target, start_step, proportional, tolerance=0.005,
                        max_steps=4)
    assert fit.converged
    assert fit.toughness == pytest.approx(known, rel=0.02)
    assert fit.steps[0] == start_step


def test_force_level_fit_refuses_to_leave_its_bounds() -> None:
    with pytest.raises(InputError, match="force-level fit"):
        fit_toughness(lambda r: 0.1, 0.3, ToughnessStep(800.0, 0.1), -5.0)


def test_features_are_linear_in_the_force_level() -> None:
    # What the candidate screening relies on: multiplying every force by k multiplies
    # Amplitude, Consistency and Energy by k and leaves Smoothness unchanged.
    profiles = synthetic_profiles(900.0, 4)
    base = model_features(profiles, 1)
    for factor in (0.7, 1.45):
        scaled = model_features([p * factor for p in profiles], 1)
        predicted = rescale_force_level({k: np.array([v]) for k, v in base.items()}, factor)
        for name in ("Amplitude", "Consistency", "Energy", "Smoothness"):
            assert scaled[name] == pytest.approx(float(predicted[name][0]), rel=1e-3, abs=1e-4)
        assert scaled["Amplitude"] == pytest.approx(factor * base["Amplitude"], rel=1e-3)


def test_spread_objective_is_zero_on_the_humans_themselves() -> None:
    rng = np.random.default_rng(0)
    values = {k: rng.normal(size=18) for k in ("Amplitude", "Consistency", "Smoothness",
                                                "Energy")}
    human = Population.of(values)
    j, terms = spread_objective(human, human)
    assert j == 0.0 and set(terms) == {"level:Consistency", "level:Smoothness", "level:Energy",
                                       "spread:Amplitude", "spread:Consistency",
                                       "spread:Smoothness", "spread:Energy"}
    wider = Population.of({k: 2.0 * v for k, v in values.items()})
    j_wider, terms_wider = spread_objective(wider, human)
    assert terms_wider["spread:Energy"] == pytest.approx(np.log(2.0) ** 2)
    assert j_wider > 0.0


def test_toml_values_are_replaced_in_their_tables_and_the_header_once(tmp_path: Path) -> None:
    text = DEFAULT_TISSUE_PATH.read_text()
    values = {("cutting", "fracture_toughness"): 1234.5,
              ("heterogeneity", "toughness_cv"): 0.123}
    written = with_header(set_toml_values(text, values), ["first fit"])
    rewritten = with_header(set_toml_values(written, values), ["second fit"])
    assert rewritten.count(HEADER_BEGIN) == 1 and "second fit" in rewritten
    assert "first fit" not in rewritten
    path = tmp_path / "tissue.toml"
    path.write_text(rewritten)
    config = load_tissue_config(path)
    assert config.cutting.fracture_toughness == 1234.5
    assert config.heterogeneity.toughness_cv == 0.123
    shipped = load_tissue_config()
    assert config.cutting.friction_coefficient == shipped.cutting.friction_coefficient
    assert config.heterogeneity.field_cell == shipped.heterogeneity.field_cell
    # Comments survive; a key that is not in its table is refused.
    assert re.search(r"^fracture_toughness = 1234\.5 +#", rewritten, re.M)
    with pytest.raises(ConfigError, match=r"heterogeneity\.fracture_toughness"):
        set_toml_values(text, {("heterogeneity", "fracture_toughness"): 1.0})


def test_a_calibrated_file_is_written_whole_or_not_at_all(tmp_path: Path) -> None:
    text = DEFAULT_TISSUE_PATH.read_text()
    path = tmp_path / "work" / "tissue.toml"  # the folder is made
    write_config_atomic(path, with_header(text, ["first"]))
    assert path.read_text() == with_header(text, ["first"])
    assert load_tissue_config(path) == load_tissue_config()
    invalid = text.replace("toughness_cv = ", "toughness_cv = -1.0 # ", 1)
    with pytest.raises(ConfigError) as caught:
        write_config_atomic(path, invalid)
    message = str(caught.value)  # names the file meant, not the temporary one
    assert message.startswith(f"tissue config {path}: ") and "toughness_cv" in message
    assert "\n" not in message and ".tmp" not in message
    assert path.read_text() == with_header(text, ["first"])  # the old file is untouched
    assert sorted(p.name for p in path.parent.iterdir()) == ["tissue.toml"]  # no temporary
    with pytest.raises(ConfigError, match=r"not valid TOML"):
        write_config_atomic(tmp_path / "new.toml", "[heterogeneity\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["work"]


def broken_tissue(tmp_path: Path) -> Path:
    path = tmp_path / "bad_tissue.toml"
    path.write_text(DEFAULT_TISSUE_PATH.read_text().replace("toughness_cv = ", "# ", 1))
    return path


@pytest.mark.parametrize("argv", [
    ["calibrate", "-o", "{out}/tissue.toml"],
    ["sweep", "--out", "{out}"],
    ["bo", "--objective", "Smoothness", "--out", "{out}"],
    ["execute", "{traj}", "--out", "{out}"],
])
def test_a_bad_tissue_config_is_refused_with_one_line(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture,
                                                      argv: list[str]) -> None:
    from cutctl.paths import TRAJECTORIES_DIR

    bad = broken_tissue(tmp_path)
    out = tmp_path / "out"
    traj = next(iter(sorted(Path(TRAJECTORIES_DIR).rglob("*.npz"))))
    args = [a.format(out=out, traj=traj) for a in argv] + ["--tissue-config", str(bad)]
    code = main(args)
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert str(bad) in err and "heterogeneity.toughness_cv" in err
    assert not out.exists()


@pytest.mark.parametrize("argv, message", [
    (["--seeds", "0"], "seeds"),
    (["--rho", "1:10:2"], "at least 3"),
    (["--cv", "x"], "--cv"),
    (["--stick-slip", "1.5"], "--stick-slip"),
    (["--tolerance", "0"], "--tolerance"),
])
def test_bad_calibrate_arguments_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture,
                                        argv: list[str], message: str) -> None:
    out = tmp_path / "tissue.toml"
    code = main(["calibrate", "-o", str(out), *argv])
    err = capsys.readouterr().err
    assert code == 2 and re.search(message, err) and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_batches_journal_as_sweeps_and_resume(tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """Each batch's journal is the one `cutctl sweep` writes for its trials: run_sweep
    resumes it (same header) with nothing left to run, and a rerun of the batches runs
    nothing again; each trial ran with its own batch's tissue file."""
    from cutctl.optimise import trial as trial_module
    from cutctl.optimise.calibrate import Batch, CalibrationSettings, run_batches
    from cutctl.optimise.sweep import run_sweep
    from cutctl.optimise.trial import TrialResult, TrialSettings

    calls: list[tuple[float, int, str]] = []

    def fake_trial(rho: float, seed: int, settings: TrialSettings) -> TrialResult:
        calls.append((rho, seed, settings.execute_options["tissue_config"]))
        return TrialResult(rho, seed, "failed", "not executed in this test")

    monkeypatch.setattr(trial_module, "run_trial", fake_trial)
    settings = CalibrationSettings(rhos=(1.0, 2.0), seeds=2, workers=1)
    files = [tmp_path / "a.toml", tmp_path / "b.toml"]
    for file in files:
        file.write_text(DEFAULT_TISSUE_PATH.read_text())
    batches = [Batch(file.stem, file, settings.rhos, settings.seeds) for file in files]
    results = run_batches(batches, settings, tmp_path, log=lambda line: None)
    assert sorted(calls) == sorted((r, s, str(f)) for f in files for r in (1.0, 2.0)
                                   for s in (0, 1))
    assert [len(results[b.name]) for b in batches] == [4, 4]
    calls.clear()
    assert run_batches(batches, settings, tmp_path, log=lambda line: None) == results
    trial = TrialSettings(realism="lab", execute_options={"tissue_config": str(files[0])})
    resumed = run_sweep(settings.rhos, settings.seeds, tmp_path / "a.jsonl", trial,
                        backend="serial", trial_fn=fake_trial, resume=True, progress=False)
    assert resumed == results["a"] and calls == []


def test_rescaled_confidence_is_the_feature_models_confidence() -> None:
    """Confidence after a rescale is the force model's own z(S) + z(C) of the rescaled
    features: at k = 1 the humans' Confidence comes back; at k ≠ 1 it moves with z(C)."""
    from cutctl.forces.reference import human_reference

    ref = human_reference()
    values = {k: np.asarray(v, dtype=float) for k, v in ref.features.items()}
    np.testing.assert_allclose(rescale_force_level(values, 1.0)["Confidence"],
                               values["Confidence"], rtol=1e-12, atol=1e-12)
    scaled = rescale_force_level(values, 1.3)
    shift = 0.3 * values["Consistency"] / ref.std["Consistency"]
    np.testing.assert_allclose(scaled["Confidence"] - values["Confidence"], shift,
                               rtol=1e-9, atol=1e-12)


def test_unwritable_output_places_are_refused_before_any_sweep(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    from cutctl.cli import main

    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    for argv in (["-o", str(blocker / "tissue.toml")],
                 ["-o", str(tmp_path / "tissue.toml"), "--work", str(blocker / "work")]):
        assert main(["calibrate", *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "cannot write there" in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_coverage_objective_is_zero_on_the_humans_and_grows_with_an_offset() -> None:
    from cutctl.forces.reference import human_reference
    from cutctl.optimise.calibrate import candidate_grid, coverage_objective

    ref = human_reference()
    humans = {k: np.asarray(v, dtype=float) for k, v in ref.features.items()}
    j, terms = coverage_objective(humans)
    assert j == pytest.approx(0.0, abs=1e-12) and terms["max"] == pytest.approx(0.0, abs=1e-12)
    # Every robot trial one human std above a human along Energy: every d_h is 1 at most,
    # and exactly 1 for a human whose nearest trial is its own shifted copy.
    shifted = dict(humans, Energy=humans["Energy"] + ref.std["Energy"])
    j_shift, terms_shift = coverage_objective(shifted)
    assert 0.0 < j_shift <= 1.0 + 1e-12 and terms_shift["max"] <= 1.0 + 1e-12
    # The candidate grid spans the issue-20 mechanisms when asked to.
    from cutctl.optimise.calibrate import CalibrationSettings

    base = load_tissue_config().heterogeneity
    grid = candidate_grid(CalibrationSettings(rhos=(1.0, 5.0, 10.0), cv=(0.25,),
                                              stick_slip_amplitude=(0.2,),
                                              between_trial_cv=(0.36, 0.44),
                                              relaxation_time=(0.2, 0.5)), base)
    assert len(grid) == 4
    assert {(c.heterogeneity.between_trial_cv, c.heterogeneity.relaxation_time)
            for c in grid} == {(0.36, 0.2), (0.36, 0.5), (0.44, 0.2), (0.44, 0.5)}

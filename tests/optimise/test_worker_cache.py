"""Sweep workers build the robot model and scene once and reuse them for every trial."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

import cutctl.execute.pipeline as pipeline
import cutctl.forces.reference as reference
import cutctl.robot.scene as scene_module
from cutctl.optimise import trial
from cutctl.optimise.trial import TrialSettings, prepare_worker, run_trial


def test_trials_reuse_the_prepared_model_and_scene(monkeypatch: pytest.MonkeyPatch) -> None:
    """After the pool initializer, trials of any realism get the same (cached) Panda and
    scene objects and nothing compiles a scene again."""
    monkeypatch.setattr(reference, "reference_for", lambda settings: None)  # seconds of HMM
    prepare_worker(TrialSettings())
    panda, scene = trial._scene(None)

    def no_build(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("a trial compiled the MuJoCo scene again")

    received: list[tuple[Any, Any]] = []

    def fake_execute(trajectory: Any, options: Any, panda: Any = None, scene: Any = None,
                     **kwargs: Any) -> pipeline.ExecutionResult:
        received.append((panda, scene))
        return pipeline.ExecutionResult(False, {"error": "not executed in this test"}, {})

    monkeypatch.setattr(scene_module, "build_scene", no_build)
    monkeypatch.setattr(pipeline, "execute_trajectory", fake_execute)
    for seed, realism in enumerate(("lab", "ideal", "lab")):
        result = run_trial(2.0 + seed, seed, TrialSettings(realism=realism))
        assert result.reason == "not executed in this test"
    assert len(received) == 3
    assert all(p is panda and s is scene for p, s in received)


def test_each_trial_gets_its_own_settings_through_the_cache(tmp_path: Path,
                                                            monkeypatch: pytest.MonkeyPatch
                                                            ) -> None:
    """What the cache does not key (realism, tissue file, seed) reaches each execution
    from its own trial's settings; another scene file is another scene."""
    from cutctl.paths import ROBOTS_DIR

    other_scene = tmp_path / "scene.toml"
    other_scene.write_text((ROBOTS_DIR / "scene.toml").read_text())
    received: list[tuple[Any, Any]] = []

    def fake_execute(trajectory: Any, options: Any, panda: Any = None, scene: Any = None,
                     **kwargs: Any) -> pipeline.ExecutionResult:
        received.append((options, scene))
        return pipeline.ExecutionResult(False, {"error": "not executed in this test"}, {})

    monkeypatch.setattr(pipeline, "execute_trajectory", fake_execute)
    cases = [TrialSettings(realism="lab", execute_options={"tissue_config": "a.toml"}),
             TrialSettings(realism="ideal", execute_options={"tissue_config": "b.toml"}),
             TrialSettings(realism="lab", scene=str(other_scene))]
    for seed, settings in enumerate(cases):
        run_trial(3.0, seed, settings)
    assert [(o.realism, o.tissue_config, o.noise_seed) for o, _ in received] == [
        ("lab", "a.toml", 0), ("ideal", "b.toml", 1), ("lab", None, 2)]
    assert received[0][1] is received[1][1] is trial._scene(None)[1]
    assert received[2][1] is not received[0][1]
    assert received[2][1] is trial._scene(str(other_scene))[1]

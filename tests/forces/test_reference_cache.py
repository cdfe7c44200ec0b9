"""The disk cache of the human reference's fits: exact round trip, keys, bad entries."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cutctl.forces import reference, reference_cache
from cutctl.forces.feature_names import FEATURE_NAMES, MODEL_FEATURES
from cutctl.forces.settings import default_settings
from cutctl.paths import HUMAN_EXCISIONS_PATH

SETTINGS = {"n_restarts": 10, "tol": 1e-4}


@pytest.fixture()
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("CUTCTL_CACHE_DIR", str(tmp_path))
    return tmp_path


def _model_features(ref: reference.HumanReference) -> dict[str, list[float]]:
    return {name: ref.features[name].tolist() for name in MODEL_FEATURES}


def test_entries_round_trip_bit_for_bit(cache: Path) -> None:
    human = reference.human_reference()
    key = reference_cache.entry_key(HUMAN_EXCISIONS_PATH, SETTINGS)
    reference_cache.store(key, _model_features(human), human.fits)
    loaded = reference_cache.load(key, MODEL_FEATURES, len(human.fits))
    assert loaded is not None
    features, fits = loaded
    assert features == _model_features(human)  # exact: JSON floats round-trip
    for read, fitted in zip(fits, human.fits, strict=True):
        assert json.dumps(reference_cache._fit_to_json(read)) == \
            json.dumps(reference_cache._fit_to_json(fitted))
        np.testing.assert_array_equal(read.Q, fitted.Q)
        assert read.restart_log_likelihoods == fitted.restart_log_likelihoods


def test_the_reference_is_read_from_the_cache_not_refitted(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    settings = default_settings()
    reference._reference.cache_clear()
    human = reference.reference_for(settings)  # fitted, or read, here: the entry is stored
    folder = reference_cache.cache_dir()
    assert folder is not None and len(list(folder.glob("human-reference-*.json"))) >= 1
    monkeypatch.setattr(reference, "fit_profiles", _never)
    try:
        reference._reference.cache_clear()
        loaded = reference.reference_for(settings)  # from disk: no fit
        for name in FEATURE_NAMES:
            np.testing.assert_array_equal(loaded.features[name], human.features[name])
            np.testing.assert_array_equal(loaded.z[name], human.z[name])
        assert loaded.mean == human.mean and loaded.std == human.std
        assert [f.to_json() for f in loaded.fits] == [f.to_json() for f in human.fits]
        monkeypatch.setenv("CUTCTL_CACHE_DIR", str(tmp_path))  # an empty cache: it must fit
        reference._reference.cache_clear()
        with pytest.raises(AssertionError, match="refitted"):
            reference.reference_for(settings)
    finally:
        reference._reference.cache_clear()


def _never(*args: object, **kwargs: object) -> None:
    raise AssertionError("refitted")


def test_keys_change_with_settings_data_and_code(tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    base = reference_cache.entry_key(HUMAN_EXCISIONS_PATH, SETTINGS)
    assert base == reference_cache.entry_key(HUMAN_EXCISIONS_PATH, dict(SETTINGS))
    assert base != reference_cache.entry_key(HUMAN_EXCISIONS_PATH, {**SETTINGS, "tol": 1e-3})
    other = tmp_path / "data.npz"
    other.write_bytes(Path(HUMAN_EXCISIONS_PATH).read_bytes() + b"\0")
    assert base != reference_cache.entry_key(other, SETTINGS)
    reference_cache.code_digest.cache_clear()
    monkeypatch.setattr(reference_cache.metadata, "version", lambda name: "0.0-other")
    try:
        assert base != reference_cache.entry_key(HUMAN_EXCISIONS_PATH, SETTINGS)
    finally:
        monkeypatch.undo()
        reference_cache.code_digest.cache_clear()
    assert base == reference_cache.entry_key(HUMAN_EXCISIONS_PATH, SETTINGS)


@pytest.mark.parametrize("content", ["", "{not json", '{"key": "another"}', '[1, 2]',
                                     '{"key": "K", "features": {}, "fits": []}'])
def test_bad_entries_are_ignored(cache: Path, content: str) -> None:
    (cache / "human-reference-K.json").write_text(content)
    assert reference_cache.load("K", MODEL_FEATURES, 18) is None


def test_off_and_unwritable_caches_are_skipped(tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    human = reference.human_reference()
    monkeypatch.setenv("CUTCTL_CACHE_DIR", "off")
    assert reference_cache.cache_dir() is None
    reference_cache.store("K", _model_features(human), human.fits)  # nothing, no error
    assert reference_cache.load("K", MODEL_FEATURES, 18) is None
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("CUTCTL_CACHE_DIR", str(blocker / "cache"))
    reference_cache.store("K", _model_features(human), human.fits)  # OSError swallowed
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]  # nothing else made
    assert blocker.read_text() == "not a folder"

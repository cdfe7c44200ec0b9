"""Objectives: parser, signs, match targets, 1-NN expert regression."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cutctl.errors import InputError
from cutctl.files import load_npz
from cutctl.optimise.objectives import (
    FEATURE_NAMES,
    ExpertObjective,
    FeatureObjective,
    Features,
    MatchObjective,
    parse_objective,
)
from cutctl.paths import HUMAN_EXCISIONS_PATH

from .helpers import fake_reference

REF = fake_reference()


def feats(raw: dict[str, float] | None = None, z: dict[str, float] | None = None) -> Features:
    base = {name: 0.0 for name in FEATURE_NAMES}
    return Features({**base, **(raw or {})}, {**base, **(z or {})})


def test_feature_objectives_and_signs() -> None:
    f = feats({"Smoothness": 0.83, "Energy": 0.2}, {"Smoothness": 1.5})
    assert parse_objective("Smoothness").score(f) == 0.83
    assert parse_objective("max:smoothness").score(f) == 0.83
    assert parse_objective("min:Energy").score(f) == -0.2
    assert parse_objective("Smoothness_z").score(f) == 1.5
    assert parse_objective("MAX:Smoothness_Z").score(f) == 1.5
    obj = parse_objective("Smoothness")
    assert isinstance(obj, FeatureObjective) and obj.spec == "max:Smoothness"


def test_specs_parse_back_to_the_same_objective() -> None:
    names = ["Smoothness", "min:Energy_z", "match:Consistency:SA", "match:Amplitude=0.4",
             "match:Smoothness_z:surgeons", "match:Energy:trainees", "expert:c"]
    f = feats({n: 0.37 for n in FEATURE_NAMES}, {n: -0.21 for n in FEATURE_NAMES})
    for name in names:
        obj = parse_objective(name, reference=REF)
        again = parse_objective(obj.spec, reference=REF)
        assert again.spec == obj.spec
        assert again.score(f) == obj.score(f)


def test_match_targets() -> None:
    subjects = [str(s) for s in REF.subjects]
    sa = subjects.index("SA")
    obj = parse_objective("match:Consistency:SA", reference=REF)
    assert isinstance(obj, MatchObjective)
    assert obj.target == REF.features["Consistency"][sa]
    obj_z = parse_objective("match:Consistency_z:sa", reference=REF)
    assert isinstance(obj_z, MatchObjective) and obj_z.target == REF.z["Consistency"][sa]
    surgeons = parse_objective("match:Energy:surgeons", reference=REF)
    assert isinstance(surgeons, MatchObjective)
    assert surgeons.target == pytest.approx(np.mean(REF.features["Energy"][REF.is_surgeon]))
    trainees = parse_objective("match:Energy:trainees", reference=REF)
    assert isinstance(trainees, MatchObjective)
    assert trainees.target == pytest.approx(np.mean(REF.features["Energy"][~REF.is_surgeon]))
    assert parse_objective("match:Amplitude=0.4").score(feats({"Amplitude": 0.4})) == 0.0
    with_target = parse_objective("match:Amplitude", target=0.25)
    assert isinstance(with_target, MatchObjective) and with_target.target == 0.25


@settings(max_examples=50, deadline=None)
@given(target=st.floats(-5, 5), values=st.lists(st.floats(-5, 5), min_size=2, max_size=20))
def test_match_objective_peaks_at_the_target(target: float, values: list[float]) -> None:
    obj = parse_objective(f"match:Smoothness={target!r}")
    grid = np.array(sorted([*values, target]))
    scores = np.array([obj.score(feats({"Smoothness": v})) for v in grid])
    assert scores.max() == 0.0
    assert grid[int(np.argmax(scores))] == target
    # Decreasing with distance on each side.
    left, right = grid <= target, grid >= target
    assert np.all(np.diff(scores[left]) >= 0) and np.all(np.diff(scores[right]) <= 0)


def test_expert_objective_uses_the_real_scores() -> None:
    data = load_npz(HUMAN_EXCISIONS_PATH)
    for row, name in enumerate(data["expert_names"]):
        obj = parse_objective(f"expert:{name}", reference=REF)
        assert isinstance(obj, ExpertObjective)
        np.testing.assert_array_equal(obj.scores, data["expert_scores"][row])
        assert obj.points.shape == (15, 2)


def test_expert_1nn_returns_the_humans_score_at_their_features() -> None:
    data = load_npz(HUMAN_EXCISIONS_PATH)
    for row, name in enumerate(data["expert_names"]):
        obj = parse_objective(f"expert:{name}", reference=REF)
        for i in range(15):
            f = feats(z={"Amplitude": float(REF.z["Amplitude"][i]),
                         "Consistency": float(REF.z["Consistency"][i])})
            assert obj.score(f) == data["expert_scores"][row, i]
            assert obj.nearest_subject(f) == str(data["subjects"][i])


def test_expert_1nn_uses_z_scores_against_a_brute_force_search() -> None:
    obj = parse_objective("expert:B", reference=REF)
    assert isinstance(obj, ExpertObjective)
    rng = np.random.default_rng(5)
    queries = rng.normal(0, 1.5, size=(200, 2))
    za, zc = REF.z["Amplitude"][:15], REF.z["Consistency"][:15]
    for qa, qc in queries:
        # raw values that disagree with the z values: only z may be used
        f = feats(raw={"Amplitude": 100.0, "Consistency": -100.0},
                  z={"Amplitude": qa, "Consistency": qc})
        nearest = int(np.argmin((za - qa) ** 2 + (zc - qc) ** 2))
        assert obj.score(f) == REF.expert_scores[1, nearest]


def test_unknown_names_are_refused_with_the_valid_ones() -> None:
    with pytest.raises(InputError, match="Amplitude, Consistency, Smoothness, Energy"):
        parse_objective("Sharpness")
    with pytest.raises(InputError, match="valid forms"):
        parse_objective("maximise:Smoothness")
    with pytest.raises(InputError, match="valid: A, B, C, D"):
        parse_objective("expert:E", reference=REF)
    with pytest.raises(InputError, match="SA, SB"):
        parse_objective("match:Smoothness:ZZ", reference=REF)
    with pytest.raises(InputError, match="needs a target"):
        parse_objective("match:Smoothness")
    with pytest.raises(InputError, match="twice"):
        parse_objective("match:Smoothness=0.3", target=0.4)
    with pytest.raises(InputError, match="not a number"):
        parse_objective("match:Smoothness=abc")
    with pytest.raises(InputError, match="--target"):
        parse_objective("Smoothness", target=1.0)


@pytest.mark.skipif(importlib.util.find_spec("cutctl.forces.reference") is None,
                    reason="cutctl.forces.reference not built yet")
def test_real_human_reference_expert_objective() -> None:
    from cutctl.forces.reference import human_reference

    ref = human_reference()
    obj = parse_objective("expert:A")
    assert isinstance(obj, ExpertObjective)
    for i in range(15):
        f = feats(z={"Amplitude": float(ref.z["Amplitude"][i]),
                     "Consistency": float(ref.z["Consistency"][i])})
        assert obj.score(f) == ref.expert_scores[0, i]


def test_subject_match_is_the_z_distance_over_the_four_model_features() -> None:
    from cutctl.optimise.objectives import SubjectObjective

    z = {name: np.asarray(REF.z[name], dtype=float) for name in FEATURE_NAMES}
    subjects = [str(s) for s in REF.subjects]
    index = subjects.index("SA")
    obj = parse_objective("match:sa", reference=REF)
    assert isinstance(obj, SubjectObjective) and obj.spec == "match:SA"
    at_target = feats(z={name: float(z[name][index]) for name in FEATURE_NAMES})
    assert obj.score(at_target) == pytest.approx(0.0, abs=1e-12)
    # 3-4-0-0 away along Amplitude and Energy: distance 5; Confidence does not count.
    moved = dict(at_target.z)
    moved["Amplitude"] += 3.0
    moved["Energy"] -= 4.0
    moved["Confidence"] += 100.0
    assert obj.score(feats(z=moved)) == pytest.approx(-5.0, rel=1e-12)
    assert parse_objective(obj.spec, reference=REF).spec == obj.spec
    surgeon = np.asarray(REF.is_surgeon, dtype=bool)
    group = parse_objective("match:Surgeons", reference=REF)
    mean = {name: float(np.mean(z[name][surgeon])) for name in FEATURE_NAMES}
    assert group.spec == "match:surgeons"
    assert group.score(feats(z=mean)) == pytest.approx(0.0, abs=1e-12)
    trainees = parse_objective("match:trainees", reference=REF)
    rest = {name: float(np.mean(z[name][~surgeon])) for name in FEATURE_NAMES}
    assert trainees.score(feats(z=rest)) == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(InputError, match="unknown subject"):
        parse_objective("match:ZZ", reference=REF)
    with pytest.raises(InputError, match="--target"):
        parse_objective("match:SA", target=0.3, reference=REF)

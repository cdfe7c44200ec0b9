"""``learn``: round trip on demonstrations with a known ground truth, and bad input."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from cutctl.cli import main
from cutctl.errors import InputError, NotEnoughDataError, TrajectoryFileError
from cutctl.paths import TRAJECTORIES_DIR
from cutctl.skill.learn import learn, learn_from_trajectories
from cutctl.skill.model import Coupling, LinearTerm, default_model_path, load_model
from cutctl.skill.synthetic import (
    SHIPPED_LABELS,
    SHIPPED_TRUTH,
    DemoTruth,
    _ar_poles,
    make_demonstration,
    make_demonstration_set,
)
from cutctl.trajectory import Trajectory, load_trajectory, save_trajectory

# A ground truth unlike the shipped set's: other couplings, a label trend in the poles
# (frequency falling from 3 Hz to 1.5 Hz; the shipped poles do not depend on the label)
# and the coarser 0.01 mm position noise of earlier sets, which learn must cope with at
# these higher frequencies.
_P1, _P10 = _ar_poles(3.0, 0.95), _ar_poles(1.5, 0.85)
OTHER_TRUTH = DemoTruth(
    coupling=Coupling(c_x=0.35, c_y=0.08, c_beta=-30.0),
    a1=LinearTerm.through((1.0, _P1[0]), (10.0, _P10[0])),
    a2=LinearTerm.through((1.0, _P1[1]), (10.0, _P10[1])),
    log_sigma=LinearTerm.through((1.0, math.log(0.15e-3)), (10.0, math.log(0.05e-3))),
    position_noise=1e-5,
)
LABELS = [float(v) for v in range(1, 11)] * 2


@pytest.fixture(scope="module")
def other_demos(tmp_path_factory: pytest.TempPathFactory) -> Path:
    directory = tmp_path_factory.mktemp("demos_other")
    for i, label in enumerate(LABELS):
        demo, _ = make_demonstration(label, 700 + i, OTHER_TRUTH)
        save_trajectory(directory / f"d{i:02d}.npz", demo)
    return directory


def test_round_trip_recovers_coupling_and_label_trend(other_demos: Path) -> None:
    model = learn(other_demos).model
    truth = OTHER_TRUTH
    assert model.coupling.c_x == pytest.approx(truth.coupling.c_x, rel=0.10)
    assert model.coupling.c_y == pytest.approx(truth.coupling.c_y, rel=0.10)
    assert model.coupling.c_beta == pytest.approx(truth.coupling.c_beta, rel=0.10)
    # Sign and size of the label -> AR trend (the 0.6 Hz split biases the low-frequency
    # end a little: see the synthetic module).
    for name in ("a1", "a2", "log_sigma"):
        learnt, true = getattr(model, name).slope, getattr(truth, name).slope
        assert np.sign(learnt) == np.sign(true), name
        assert learnt == pytest.approx(true, rel=0.5), name
    assert model.log_sigma.slope == pytest.approx(truth.log_sigma.slope, rel=0.2)
    assert model.a1(1.0) == pytest.approx(truth.a1(1.0), abs=0.1)
    assert model.a2(1.0) == pytest.approx(truth.a2(1.0), abs=0.1)
    # The pole frequency falls with the label (3 Hz -> 1.5 Hz in the truth).
    f1, f10 = model.ar(1.0).frequency(0.05), model.ar(10.0).frequency(0.05)
    assert f1 == pytest.approx(3.0, rel=0.1)
    assert f10 < f1 - 0.75
    # σ at the ends within 15 %.
    assert math.exp(model.log_sigma(1.0)) == pytest.approx(0.15e-3, rel=0.15)
    assert math.exp(model.log_sigma(10.0)) == pytest.approx(0.05e-3, rel=0.15)
    # c: the split leaves no offset.
    assert abs(model.c(5.0)) < 0.01 * math.exp(model.log_sigma(5.0)) * 10


def test_shipped_set_recovers_its_ground_truth() -> None:
    # Shipped truth (cutctl.skill.synthetic): poles at 1.0 Hz, radius 0.99 at every label,
    # stationary std 1.0 mm at label 1 falling to 0.05 mm at label 10. The 0.6 Hz split and
    # the noise move the fitted poles up and inwards a little, more at the small labels.
    model = load_model()
    truth = SHIPPED_TRUTH
    assert model.coupling.c_x == pytest.approx(0.2, rel=0.05)
    assert model.coupling.c_y == pytest.approx(0.13, rel=0.05)
    assert model.coupling.c_beta == pytest.approx(math.radians(-1.2) * 1e3, rel=0.05)
    spacing = model.basis.spacing
    for label, f_tol, r_tol in ((1.0, 0.1, 0.02), (10.0, 0.15, 0.05)):
        learnt, true = model.ar(label), truth.model().ar(label)
        assert learnt.frequency(spacing) == pytest.approx(true.frequency(spacing), rel=f_tol)
        assert learnt.pole_radius() == pytest.approx(true.pole_radius(), abs=r_tol)
        assert learnt.pole_radius() < 1.0
    # The label sets the size of the sawing, not its frequency.
    assert abs(model.ar(10.0).frequency(spacing) - model.ar(1.0).frequency(spacing)) < 0.15
    assert model.log_sigma.slope == pytest.approx(truth.log_sigma.slope, rel=0.3)
    assert model.ar(1.0).stationary_std() == pytest.approx(1.0e-3, rel=0.2)
    assert model.ar(1.0).stationary_std() > 10 * model.ar(10.0).stationary_std()


def test_shipped_model_is_what_learn_gives_on_the_shipped_demos() -> None:
    learnt = learn(TRAJECTORIES_DIR / "demos").model
    shipped = load_model(default_model_path())
    for name in ("c", "a1", "a2", "log_sigma"):
        a, b = getattr(learnt, name), getattr(shipped, name)
        assert (a.intercept, a.slope) == pytest.approx((b.intercept, b.slope), rel=1e-9)
    for name in ("c_x", "c_y", "c_beta"):
        assert getattr(learnt.coupling, name) == pytest.approx(getattr(shipped.coupling, name),
                                                               rel=1e-9)


def test_shipped_demos_are_reproducible() -> None:
    regenerated = make_demonstration_set(SHIPPED_LABELS[:2])
    for demo in regenerated:
        assert demo.label is not None
        shipped = load_trajectory(TRAJECTORIES_DIR / "demos" / f"demo_{round(demo.label):02d}.npz",
                                  require_label=True)
        # Bit-for-bit only on the numpy that made them; 1e-12 covers BLAS and libm rounding.
        np.testing.assert_allclose(shipped.position, demo.position, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(shipped.quaternion, demo.quaternion, rtol=0.0, atol=1e-12)
        assert shipped.label == demo.label


def test_demos_stay_in_the_tissue_during_the_stroke_body() -> None:
    for label in (1.0, 2.0):
        for seed in range(5):
            demo, z_saw = make_demonstration(label, seed)
            assert np.all(np.abs(z_saw) < 0.002)
            body = (demo.t > 0.5) & (demo.t < 3.9)
            depth = -demo.position[body, 2]
            assert depth.min() > 0.95e-3 and depth.max() < 5.05e-3
    # Label 1 saws with large regular strokes, label 10 barely at all.
    _, big = make_demonstration(1.0, 0)
    _, small = make_demonstration(10.0, 0)
    assert np.max(np.abs(big)) > 1.4e-3
    assert np.max(np.abs(small)) < 0.3e-3


def _write(path: Path, **arrays: np.ndarray) -> Path:
    np.savez(path, **arrays)
    return path


def _good_arrays() -> dict[str, np.ndarray]:
    demo, _ = make_demonstration(3.0, 1)
    return {"t": demo.t, "position": demo.position, "quaternion": demo.quaternion,
            "label": np.float64(3.0)}


@pytest.mark.parametrize("mutation,key", [
    (lambda a: a.pop("label"), "label"),
    (lambda a: a.update(label=np.float64(12.0)), "label"),
    (lambda a: a.update(position=a["position"].astype(np.float32)), "position"),
    (lambda a: a.update(quaternion=a["quaternion"] * 1.1), "quaternion"),
    (lambda a: a.update(t=a["t"] ** 1.1), "t"),  # not uniformly sampled
    (lambda a: a.update(position=a["position"] + [0.0, 0.0, 0.02]), "position"),  # in air
    (lambda a: a.update(label=np.array([3.0])), "label"),
])
def test_bad_demonstration_refused_naming_file_and_key(tmp_path: Path, mutation, key: str
                                                        ) -> None:
    good = _good_arrays()
    _write(tmp_path / "good.npz", **good)
    bad = _good_arrays()
    mutation(bad)
    path = _write(tmp_path / "zz_bad.npz", **bad)
    with pytest.raises(TrajectoryFileError) as info:
        learn(tmp_path)
    assert str(path) in str(info.value)
    assert f"'{key}'" in str(info.value)


def test_pickled_file_refused(tmp_path: Path) -> None:
    _write(tmp_path / "a.npz", **_good_arrays())
    arrays = _good_arrays()
    arrays["t"] = np.array([object()] * 3, dtype=object)
    np.savez(tmp_path / "b.npz", **arrays)
    with pytest.raises(InputError, match=r"b\.npz"):
        learn(tmp_path)


def test_not_enough_demonstrations(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not a directory"):
        learn(tmp_path / "missing")
    _write(tmp_path / "one.npz", **_good_arrays())
    with pytest.raises(NotEnoughDataError, match="at least 2"):
        learn(tmp_path)
    _write(tmp_path / "two.npz", **_good_arrays())  # same label twice
    with pytest.raises(NotEnoughDataError, match="distinct labels"):
        learn(tmp_path)


def test_learn_from_trajectories_needs_labels() -> None:
    demo, _ = make_demonstration(3.0, 1)
    unlabelled = Trajectory(t=demo.t, position=demo.position, quaternion=demo.quaternion)
    with pytest.raises(TrajectoryFileError, match="'label'"):
        learn_from_trajectories([("a", unlabelled), ("b", unlabelled)])
    with pytest.raises(NotEnoughDataError, match="at least 2 demonstrations"):
        learn_from_trajectories([("a", demo)])


def test_cli_learn_writes_model_and_nothing_on_error(tmp_path: Path, other_demos: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "model.json"
    assert main(["learn", str(other_demos), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "c_x" in text and "label map" in text
    model = load_model(out)
    assert model.coupling.c_x == pytest.approx(0.35, rel=0.1)
    assert len(model.fit["demonstrations"]) == len(LABELS)
    # A bad directory: exit 2, one-line error, no file.
    bad_out = tmp_path / "bad.json"
    assert main(["learn", str(tmp_path / "nowhere"), "-o", str(bad_out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cutctl: error:") and len(err.strip().splitlines()) == 1
    assert not bad_out.exists()

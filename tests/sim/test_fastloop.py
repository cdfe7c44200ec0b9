"""The compiled loop (cutctl/sim/_fastloop.c) against the Python loop it transcribes.

The tolerances are rounding amplified by the closed loop: the viscoelastic phantom's
stiff support (85 N at 3 mm) turns a last-bit difference of one product into ~1e-10
rad/s over a second. They still catch small slips: the Coulomb friction term made
1e-4 larger in the C tick alone fails the three cutting cases (checked by hand).

Both loops run the same reference from the same state: the example excision's joint
reference up to 1.3 s into the phantom, every realism and tissue model the C tick
supports, a turned phantom too. They must agree to rounding in every logged array
and leave the tissue model in the same state (kerf map, pending marks, stick–slip).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from cutctl.execute.pipeline import execute_trajectory
from cutctl.paths import TRAJECTORIES_DIR
from cutctl.robot.execution import ExecutionRecord, JointReference
from cutctl.robot.scene import build_scene
from cutctl.sim import fastloop
from cutctl.sim.executor import realism_profile
from cutctl.sim.loop import plant_for, simulate
from cutctl.sim.tissue.config import load_tissue_model
from cutctl.sim.tissue.cutting import CuttingModel
from cutctl.sim.tissue.drive import excision
from cutctl.trajectory import load_trajectory

TICKS = 4500  # the blade enters the phantom at tick 3173 of the example


class _Capture:
    """An executor that keeps the reference and runs nothing."""

    name = "capture"

    def __init__(self) -> None:
        self.reference: JointReference | None = None

    def run(self, reference: JointReference, progress: bool = False) -> ExecutionRecord:
        self.reference = reference
        raise KeyboardInterrupt  # stop the pipeline here


@pytest.fixture(scope="module")
def scene():  # type: ignore[no-untyped-def]
    return build_scene()


@pytest.fixture(scope="module")
def reference(scene) -> JointReference:  # type: ignore[no-untyped-def]
    capture = _Capture()
    with pytest.raises(KeyboardInterrupt):
        execute_trajectory(load_trajectory(TRAJECTORIES_DIR / "example.npz"), scene=scene,
                           executor=capture)
    full = capture.reference
    assert full is not None
    return JointReference(full.t[:TICKS], full.q[:TICKS], full.qd[:TICKS], full.qdd[:TICKS])


def _both(scene, reference, kind: str, realism: str, seed: int = 5):  # type: ignore[no-untyped-def]
    runs = []
    for compiled in (False, True):
        tissue = load_tissue_model(kind, heterogeneous=realism != "ideal", seed=seed)
        record = simulate(scene, reference, tissue, realism=realism_profile(realism),
                          noise_seed=seed, compiled=compiled)
        runs.append((record, tissue))
    return runs


def _assert_same_record(python: ExecutionRecord, compiled: ExecutionRecord) -> None:
    np.testing.assert_allclose(compiled.q, python.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(compiled.qd, python.qd, rtol=0, atol=1e-9)
    np.testing.assert_allclose(compiled.tau, python.tau, rtol=1e-10, atol=1e-8)
    np.testing.assert_allclose(compiled.pose_sim, python.pose_sim, rtol=0, atol=1e-12)
    np.testing.assert_allclose(compiled.force, python.force, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(compiled.torque, python.torque, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(compiled.extra["tissue_force"], python.extra["tissue_force"],
                               rtol=1e-8, atol=1e-8)
    np.testing.assert_array_equal(compiled.in_tissue, python.in_tissue)
    np.testing.assert_allclose(compiled.tau_initial, python.tau_initial, rtol=0, atol=1e-12)
    assert set(compiled.part_ns) == set(python.part_ns)
    for part, values in compiled.part_ns.items():
        assert values.shape == (len(python.t),) and (values >= 0).all(), part


def _assert_same_cutting_state(python: CuttingModel, compiled: CuttingModel) -> None:
    np.testing.assert_allclose(compiled.kerf.as_array(), python.kerf.as_array(), rtol=0,
                               atol=1e-12)
    assert compiled.kerf.pending_count == python.kerf.pending_count
    assert compiled.kerf.oldest == pytest.approx(python.kerf.oldest, abs=1e-12)
    assert compiled._cycle == python._cycle
    assert compiled._load == pytest.approx(python._load, abs=1e-9)
    a, b = python.diagnostics(), compiled.diagnostics()
    for name in a.__dataclass_fields__:
        assert getattr(b, name) == pytest.approx(getattr(a, name), rel=1e-6, abs=1e-9), name


def test_the_compiled_loop_is_built() -> None:
    """The package's build compiles it (setup.py); CI's install must not lose it."""
    assert fastloop.available()


@pytest.mark.parametrize("realism", ["ideal", "lab"])
def test_cutting_runs_agree_to_rounding(scene, reference, realism: str) -> None:  # type: ignore[no-untyped-def]
    (python, python_tissue), (compiled, compiled_tissue) = _both(scene, reference, "cutting",
                                                                 realism)
    assert python.in_tissue.sum() > 1000  # the comparison covers the cut
    _assert_same_record(python, compiled)
    _assert_same_cutting_state(python_tissue, compiled_tissue)
    if realism == "lab":  # the heterogeneous phantom's stick-slip ran its cycles
        assert python_tissue._cycle >= 3


def test_turned_phantom_agrees(reference) -> None:  # type: ignore[no-untyped-def]
    base = build_scene()
    turned = build_scene(config=replace(base.config, phantom_yaw=0.04))
    assert turned.config.rotated
    (python, python_tissue), (compiled, compiled_tissue) = _both(turned, reference, "cutting",
                                                                 "lab")
    assert python.in_tissue.sum() > 1000
    _assert_same_record(python, compiled)
    _assert_same_cutting_state(python_tissue, compiled_tissue)


@pytest.mark.parametrize("kind", ["viscoelastic", "none"])
def test_other_tissue_models_agree(scene, reference, kind: str) -> None:  # type: ignore[no-untyped-def]
    (python, _), (compiled, _) = _both(scene, reference, kind, "lab")
    _assert_same_record(python, compiled)
    if kind == "viscoelastic":
        assert np.abs(python.extra["tissue_force"]).max() > 0.1


def test_unsupported_tissue_runs_in_python_or_is_refused(scene, reference) -> None:  # type: ignore[no-untyped-def]
    class Subclassed(CuttingModel):
        """A subclass may change the law: the C transcription must not stand in for it."""

    base = load_tissue_model("cutting")
    assert isinstance(base, CuttingModel)
    model = Subclassed(base.params, base.phantom, base.blade)
    assert not fastloop.supports(scene.model, model)
    short = JointReference(reference.t[:50], reference.q[:50], reference.qd[:50],
                           reference.qdd[:50])
    assert simulate(scene, short, model).q.shape == (50, 7)  # the Python loop ran
    with pytest.raises(RuntimeError, match="compiled loop"):
        simulate(scene, short, model, compiled=True)


def test_mirror_round_trip_keeps_a_mid_cut_state() -> None:
    """Copying a cutting model's state into the C mirror and back changes nothing."""
    model = load_tissue_model("cutting", heterogeneous=True, seed=2)
    assert isinstance(model, CuttingModel)
    motion = excision(sawing=None)
    for k in range(1500):  # into the cut: marks pending, kerf committed, cycles run
        model.wrench(motion.state(k), 0.001)
    assert model.kerf.pending_count > 0 and model.kerf.as_array().max() > 0
    before = (model.kerf.as_array().copy(), list(model.kerf._pending), model.kerf.oldest,
              model._cycle, model._load, model._delta, model._frac_n, model._diag)
    mirror = fastloop.CuttingMirror(model, 10)
    mirror.write_back()
    after = (model.kerf.as_array(), list(model.kerf._pending), model.kerf.oldest,
             model._cycle, model._load, model._delta, model._frac_n, model._diag)
    np.testing.assert_array_equal(after[0], before[0])
    assert after[1:] == before[1:]
    # The queue's last mark is still the one a tick in the same cell deepens.
    last = model.kerf._last
    assert last is not None and last is model.kerf._pending[-1]


def test_without_mujocos_library_the_python_loop_runs(scene, reference,  # type: ignore[no-untyped-def]
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """Where MuJoCo's shared library cannot be found (another platform's file name, a
    stripped build), the compiled loop stands down instead of failing the run."""
    monkeypatch.setattr(fastloop, "_mujoco_reachable", lambda: False)
    assert not fastloop.available()
    short = JointReference(reference.t[:50], reference.q[:50], reference.qd[:50],
                           reference.qdd[:50])
    record = simulate(scene, short, load_tissue_model("cutting"))
    assert record.report["loop"] == "python" and record.q.shape == (50, 7)
    monkeypatch.undo()
    assert fastloop.available()  # found again once MuJoCo's library is


def test_the_controllers_minimal_pass_is_mj_step1s_values(scene, reference,  # type: ignore[no-untyped-def]
                                                          monkeypatch: pytest.MonkeyPatch
                                                          ) -> None:
    """Lab (the controller has a model of its own): the C tick's pass over it (kinematics,
    composite inertia, M, velocities, passive and bias forces: mj_step1's functions, in its
    order) gives bit for bit what mj_step1 on that model gives."""
    assert fastloop._control_functions() is not None
    plant = plant_for(scene, realism_profile("lab"))
    assert plant.separate and fastloop.minimal_pass_suffices(plant.controller_model)
    runs = []
    for minimal in (False, True):
        monkeypatch.setattr(fastloop, "MINIMAL_CONTROL", minimal)
        tissue = load_tissue_model("cutting", heterogeneous=True, seed=4)
        runs.append(simulate(scene, reference, tissue, realism=realism_profile("lab"),
                             noise_seed=4, compiled=True))
    full, minimal_run = runs
    assert minimal_run.in_tissue.sum() > 1000
    for name in ("q", "qd", "tau", "pose_sim", "force", "torque"):
        np.testing.assert_array_equal(getattr(minimal_run, name), getattr(full, name), name)

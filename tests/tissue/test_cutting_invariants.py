"""Invariants of the cutting model over random kinematic states and motions (hypothesis)."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from cutctl.sim.tissue.base import BladeState
from cutctl.sim.tissue.config import TissueConfig
from cutctl.sim.tissue.cutting import CuttingModel
from cutctl.sim.tissue.drive import Sawing, drive, excision, straight_cut
from tests.tissue.helpers import (
    drive_with_storage,
    energy_defect,
    make_cutting,
    random_smooth_motion,
)

finite = st.floats(allow_nan=False, allow_infinity=False)


def edge_touches_slab(config: TissueConfig, position: np.ndarray, rotation: np.ndarray) -> bool:
    """Independent check: does any sampled point of the edge lie in the (closed) slab?"""
    s = np.linspace(0.0, config.blade.edge_length, 4001)
    points = position + s[:, None] * rotation[:, 2]
    ph = config.phantom
    inside = ((np.abs(points[:, 0]) <= 0.5 * ph.length + 1e-9)
              & (np.abs(points[:, 1]) <= 0.5 * ph.width + 1e-9)
              & (points[:, 2] <= 1e-9) & (points[:, 2] >= -ph.thickness - 1e-9))
    return bool(inside.any())


@pytest.fixture(scope="module")
def cut_model(config: TissueConfig) -> CuttingModel:
    """A model with history: a sawing cut has left a kerf behind."""
    model = make_cutting(config)
    drive(model, straight_cut(0.01, duration=2.0, sawing=Sawing(frequency=2.0)))
    model.kerf.flush()
    return model


@settings(max_examples=300, deadline=None)
@given(position=st.tuples(st.floats(-0.09, 0.09), st.floats(-0.07, 0.07),
                          st.floats(-0.04, 0.03)),
       quat=st.tuples(*[st.floats(-1, 1)] * 4),
       velocity=st.tuples(*[st.floats(-0.5, 0.5)] * 3),
       angular=st.tuples(*[st.floats(-10, 10)] * 3),
       dt=st.sampled_from([0.0, 1e-4, 1e-3, 1e-2]),
       time=st.floats(0.0, 100.0))
def test_random_states_give_finite_force_and_zero_outside(
        config: TissueConfig, cut_model: CuttingModel, position: tuple[float, ...],
        quat: tuple[float, ...], velocity: tuple[float, ...], angular: tuple[float, ...],
        dt: float, time: float) -> None:
    q = np.asarray(quat)
    if np.linalg.norm(q) < 1e-3:
        return
    rotation = Rotation.from_quat(q / np.linalg.norm(q)).as_matrix()
    p = np.asarray(position)
    state = BladeState(time, p, rotation, np.asarray(velocity), np.asarray(angular))
    # A copy of the cut model per example: wrench() advances the material's state, and an
    # example must see the same state when hypothesis replays it.
    for model in (make_cutting(config), copy.deepcopy(cut_model)):
        w = model.wrench(state, dt)
        assert np.isfinite(w.force).all() and np.isfinite(w.torque).all()
        assert np.linalg.norm(w.force) < 200.0  # bounded: R L_max ~ 20 N plus the walls
        if not edge_touches_slab(config, p, rotation):
            assert not w.in_tissue
            assert not w.force.any() and not w.torque.any()
        # The torque is that of a force applied on the edge: perpendicular to it.
        assert abs(np.dot(w.torque, w.force)) <= 1e-12 * (1.0 + np.linalg.norm(w.force) ** 2)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_random_motions_never_gain_energy(config: TissueConfig, seed: int) -> None:
    # Random smooth motions that enter, cut, saw, twist and leave, from the virgin
    # phantom: the cumulative work of the tissue on the blade is never positive
    # (the Maxwell spring and the kerf walls store at most what they received).
    dt = 0.001
    motion = random_smooth_motion(seed, dt)
    result, stored = drive_with_storage(make_cutting(config), motion)
    work = np.cumsum(result.power) * dt
    assert np.isfinite(work).all()
    assert work.max() <= 1e-12
    # Stronger: at every tick the work done on the blade is paid from the stored
    # energy S (Maxwell spring of the in-plane resistance, kerf walls), S >= 0.
    assert stored.min() >= 0.0
    assert energy_defect(result, stored).max() <= 1e-15
    assert (work + stored).max() <= 1e-15


def test_sawing_excision_is_continuous_finite_and_passive(config: TissueConfig) -> None:
    # The project's nominal two-arc excision with +-2 mm, 3 Hz sawing.
    model = make_cutting(config)
    jumps = {}
    for dt in (0.001, 0.0005):
        result = drive(model, excision(sawing=Sawing(frequency=3.0), dt=dt))
        force = result.force
        assert np.isfinite(force).all() and np.isfinite(result.torque).all()
        assert result.in_tissue.any() and not result.in_tissue.all()
        assert np.linalg.norm(force, axis=1).max() < 10.0  # the calibration ceiling
        assert result.power.max() <= 1e-12
        jumps[dt] = np.linalg.norm(np.diff(force, axis=0), axis=1).max()
    assert jumps[0.001] < 1.0  # [N per tick]
    assert jumps[0.0005] < 0.6 * jumps[0.001]  # O(dt): continuous in time

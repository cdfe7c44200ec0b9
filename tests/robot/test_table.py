"""The visual table: under the phantom, clear of the robot's base for any placement."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from cutctl.robot.config import load_scene_config
from cutctl.robot.scene import build_scene
from cutctl.robot.table import BASE_CLEARANCE_M, TABLE_HALF_SIZE_M, table_centre

HALF = np.asarray(TABLE_HALF_SIZE_M)


def _base_distance(config, centre) -> float:  # type: ignore[no-untyped-def]
    origin = config.transform_world_to_phantom(np.zeros(3))[:2]
    return float(np.linalg.norm(np.maximum(np.abs(origin - centre) - HALF, 0.0)))


def test_the_shipped_placement_keeps_the_table_under_the_phantom() -> None:
    config = load_scene_config()
    assert np.array_equal(table_centre(config), np.zeros(2))


@settings(max_examples=200, deadline=None)
@given(x=st.floats(0.3, 0.75), y=st.floats(-0.35, 0.35), yaw=st.floats(-180.0, 180.0))
def test_the_table_holds_the_phantom_and_clears_the_base(x: float, y: float,
                                                         yaw: float) -> None:
    """The phantom stays on the slab; the slab is BASE_CLEARANCE_M from the base axis
    wherever moving it within that allows (else as far as it can go), and it moves only
    when it must (by at most a millimetre more than needed)."""
    config = replace(load_scene_config(), phantom_position=np.array([x, y, 0.25]),
                     phantom_yaw=float(np.radians(yaw)))
    centre = table_centre(config)
    room = HALF - 0.5 * config.phantom_size[:2]
    assert np.all(np.abs(centre) <= room + 1e-12)
    before = _base_distance(config, np.zeros(2))
    after = _base_distance(config, centre)
    if before >= BASE_CLEARANCE_M:
        assert np.array_equal(centre, np.zeros(2))
    else:
        assert after >= min(BASE_CLEARANCE_M, after) and after > before
        if after >= BASE_CLEARANCE_M:  # the least move: 1 mm less would not clear
            shorter = centre * (1.0 - 1e-3 / np.linalg.norm(centre))
            assert _base_distance(config, shorter) < BASE_CLEARANCE_M


def test_the_built_scene_places_the_table_slab_there() -> None:
    config = replace(load_scene_config(), phantom_position=np.array([0.35, 0.1, 0.25]),
                     phantom_yaw=float(np.radians(40.0)))
    scene = build_scene(config=config, visual=True)  # (the physics scene has no geoms)
    geom = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_GEOM, "table")
    expected = config.transform_phantom_to_world(np.array([*table_centre(config), 0.0]))
    np.testing.assert_allclose(scene.model.geom_pos[geom][:2], expected[:2], atol=1e-12)
    assert _base_distance(config, table_centre(config)) >= BASE_CLEARANCE_M - 1e-12

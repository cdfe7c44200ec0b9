"""The lab table under the phantom, as drawn (no contacts): its size and where it stands.

The slab is centred under the phantom unless that puts it within ``BASE_CLEARANCE_M`` of
the robot's base axis, in which case it moves away from the base (:func:`table_centre`),
keeping the phantom on it. Used by the scene builder (:mod:`cutctl.robot.scene`) and the
visual dressing (:mod:`cutctl.robot.scene_visual`).
"""

from __future__ import annotations

import numpy as np

from cutctl.robot.config import SceneConfig
from cutctl.spatial import FloatArray

TABLE_HALF_SIZE_M = (0.3, 0.4)  # [m] the table slab's half length (x) and width (y), phantom axes
# [m] least distance from the robot's base axis (world z) to the table slab: the Panda's
# link0 reaches ~0.14 m behind and ~0.11 m beside its axis at the table's height.
BASE_CLEARANCE_M = 0.2


def table_centre(config: SceneConfig) -> FloatArray:
    """(2,) the table slab's centre in the phantom frame's xy [m]: under the phantom,
    moved away from the robot's base until the slab is ``BASE_CLEARANCE_M`` from the
    base's axis (a placement near the robot, or turned, would otherwise put the slab
    through the base in the video; the table is drawn only: it has no contacts).

    With o = the base axis's point in the phantom frame (R^T (0 - p), its xy) and u the
    unit xy direction from o to the phantom's centre, the centre is c = s u for the least
    s on a 1 mm grid with dist(o, slab(c)) >= ``BASE_CLEARANCE_M``, where dist to a box
    of half sizes h is |max(|o - c| - h, 0)|, and s no larger than keeps the phantom on
    the slab (|c| <= h - the phantom's half size, per axis). 0 where the slab is clear.
    """
    half = np.asarray(TABLE_HALF_SIZE_M)
    origin = np.asarray(config.transform_world_to_phantom(np.zeros(3)), dtype=np.float64)[:2]
    room = np.maximum(half - 0.5 * np.asarray(config.phantom_size[:2], dtype=np.float64), 0.0)

    def distance(centre: FloatArray) -> float:
        return float(np.linalg.norm(np.maximum(np.abs(origin - centre) - half, 0.0)))

    norm = float(np.linalg.norm(origin))
    if norm == 0.0 or distance(np.zeros(2)) >= BASE_CLEARANCE_M:
        return np.zeros(2)
    away = -origin / norm
    with np.errstate(divide="ignore"):
        limit = float(np.min(np.where(np.abs(away) > 0, room / np.abs(away), np.inf)))
    for step in np.arange(1, int(limit * 1000) + 1):
        centre = away * (step * 1e-3)
        if distance(centre) >= BASE_CLEARANCE_M:
            return centre
    return away * limit

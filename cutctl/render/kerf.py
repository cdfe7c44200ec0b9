"""The kerf: the line the blade has opened on the phantom's top face, up to a given sample.

The kerf is the blade's path in the tissue projected onto the surface: the tip
positions ``pose[:, :2]`` (phantom frame) of every in-tissue run, at z = 0. Each run
is thinned to points at least ``spacing`` apart along the path (and keeps its last
point), so a replay draws about a hundred thin flat boxes (cheap for a software
rasteriser, unlike capsules), not thousands. At sample i the kerf holds every run's
points up to i, plus the tip's own surface point while it is in the tissue, so the
line grows smoothly with the blade.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from cutctl.robot.config import SceneConfig
from cutctl.skill.sections import true_runs
from cutctl.spatial import FloatArray

KERF_SPACING_M = 0.0008  # [m] thinning of the kerf polyline
KERF_HALF_WIDTH_M = 0.0004  # [m] drawn half-width of the kerf line
KERF_LIFT_M = 0.0001  # [m] above the surface (no z-fighting with the phantom's top)
KERF_RGBA = np.array([0.45, 0.02, 0.04, 1.0], dtype=np.float32)


@dataclass(frozen=True)
class KerfPath:
    """The thinned kerf polyline of every in-tissue run.

    Attributes:
        points: One (K, 3) array of surface points per run, phantom frame [m].
        samples: One (K,) array of the log index of each point per run.
        surface: (M, 3) the tip's surface point at every sample, phantom frame [m].
        in_tissue: (M,) bool.
    """

    points: list[FloatArray]
    samples: list[NDArray[np.int64]]
    surface: FloatArray
    in_tissue: NDArray[np.bool_]

    def polylines_at(self, index: int) -> list[FloatArray]:
        """The kerf as opened at log sample ``index``: one (k, 3) polyline per run begun."""
        lines = []
        for points, samples in zip(self.points, self.samples, strict=True):
            count = int(np.searchsorted(samples, index, side="right"))
            if count == 0:
                continue
            line = points[:count]
            if count < len(samples) and self.in_tissue[index]:
                line = np.vstack([line, self.surface[index][None, :]])
            lines.append(line)
        return lines

    def world_polylines_at(self, index: int, config: SceneConfig) -> list[FloatArray]:
        """:meth:`polylines_at` in the world frame of ``config`` [m], ``KERF_LIFT_M`` up."""
        lift = np.array([0.0, 0.0, KERF_LIFT_M])
        return [np.asarray(config.transform_phantom_to_world(line + lift))
                for line in self.polylines_at(index)]


def kerf_path(position: FloatArray, in_tissue: NDArray[np.bool_],
              spacing: float = KERF_SPACING_M) -> KerfPath:
    """Build the kerf from blade tip positions (M, 3) [m, phantom frame] and the in-tissue flags."""
    surface = np.column_stack([position[:, 0], position[:, 1], np.zeros(len(position))])
    points, samples = [], []
    xs, ys = position[:, 0].tolist(), position[:, 1].tolist()  # floats: ~25x numpy's per-point
    for start, stop in true_runs(in_tissue):
        keep = [start]
        last_x, last_y = xs[start], ys[start]
        for i in range(start + 1, stop):
            if math.hypot(xs[i] - last_x, ys[i] - last_y) >= spacing:
                keep.append(i)
                last_x, last_y = xs[i], ys[i]
        if keep[-1] != stop - 1:
            keep.append(stop - 1)
        idx = np.asarray(keep, dtype=np.int64)
        points.append(surface[idx])
        samples.append(idx)
    return KerfPath(points=points, samples=samples, surface=surface,
                    in_tissue=np.asarray(in_tissue, dtype=bool))


def init_user_geom(geom: mujoco.MjvGeom, geom_type: mujoco.mjtGeom,
                   rgba: NDArray[np.float32]) -> None:
    """``mjv_initGeom`` plus the bookkeeping fields it leaves as they were in the buffer.

    A user geom belongs to no model object (objtype unknown, ids -1), is decoration,
    casts no shadow and has no texture or material.
    """
    mujoco.mjv_initGeom(geom, geom_type, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba)
    geom.category = mujoco.mjtCatBit.mjCAT_DECOR
    geom.objtype = mujoco.mjtObj.mjOBJ_UNKNOWN
    geom.objid = -1
    geom.dataid = -1
    geom.matid = -1
    geom.texid = -1
    geom.segid = -1
    geom.castshadow = 0
    geom.transparent = 0
    geom.emission = 0.2
    geom.specular = 0.3
    geom.shininess = 0.3
    geom.reflectance = 0.0
    geom.label = ""


def segment_boxes(points_world: FloatArray, half_width: float, half_height: float
                  ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Thin flat boxes along a polyline, vectorised: (centres, rotations, half-sizes).

    Segment a -> b is a box centred at (a + b)/2 with x along b - a (half-length
    |b - a|/2 + ``half_width``, so consecutive boxes overlap at the joints), z along
    the world's z made orthogonal to x, y = z × x.

    Returns:
        (n, 3) centres [m], (n, 9) row-major rotations, (n, 3) half-sizes [m] for the
        n segments of non-zero length.
    """
    points = np.asarray(points_world, dtype=float)
    along = np.diff(points, axis=0)
    length = np.linalg.norm(along, axis=1)
    keep = length > 1e-9
    along, length = along[keep], length[keep]
    centre = 0.5 * (points[:-1] + points[1:])[keep]
    x_axis = along / length[:, None]
    z_axis = np.array([0.0, 0.0, 1.0]) - x_axis[:, 2:3] * x_axis
    z_norm = np.linalg.norm(z_axis, axis=1)
    vertical = z_norm < 1e-9
    z_axis[vertical] = [1.0, 0.0, 0.0]
    z_norm[vertical] = 1.0
    z_axis /= z_norm[:, None]
    y_axis = np.cross(z_axis, x_axis)
    rotation = np.stack([x_axis, y_axis, z_axis], axis=2).reshape(-1, 9)
    size = np.column_stack([0.5 * length + half_width, np.full(len(length), half_width),
                            np.full(len(length), half_height)])
    return centre, rotation, size


def add_box_polyline(scene: mujoco.MjvScene, points_world: FloatArray, half_width: float,
                     rgba: NDArray[np.float32], half_height: float = 0.0001) -> int:
    """Append a polyline of thin flat boxes (:func:`segment_boxes`) to a scene's geoms.

    Boxes (12 triangles) rather than capsules: far cheaper for a software rasteriser.
    Stops silently when the scene's ``maxgeom`` is reached.

    Returns:
        How many boxes were added.
    """
    centres, rotations, sizes = segment_boxes(points_world, half_width, half_height)
    count = min(len(centres), scene.maxgeom - scene.ngeom)
    for k in range(count):
        geom = scene.geoms[scene.ngeom]
        init_user_geom(geom, mujoco.mjtGeom.mjGEOM_BOX, rgba)
        geom.size = sizes[k]
        geom.pos = centres[k]
        geom.mat = rotations[k].reshape(3, 3)
        scene.ngeom += 1
    return max(count, 0)

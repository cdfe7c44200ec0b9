"""The keyframe strip: five moments of an excision side by side in one PNG.

Moments, from the log's ``in_tissue`` runs (the cuts; the nominal excision has two,
one per arc of the ellipse, as :mod:`cutctl.forces.cuts` finds them):
entry (first in-tissue sample of the first cut), mid-arc 1 (the middle sample of the
first cut), transfer (half-way between the first cut's end and the second's start),
mid-arc 2 and exit (last in-tissue sample of the last cut). With one cut only:
entry, 25 %, 50 %, 75 %, exit of it; with none (a refused run): the same fractions
of the ``cut`` phase, or of the whole log. Each tile is the ``blade`` close-up with
the kerf opened so far, the force arrow and a label (moment, time, |F|).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cutctl.errors import RenderError
from cutctl.phases import CUT
from cutctl.png import save_png
from cutctl.render.kerf import kerf_path
from cutctl.render.renderer import FrameOverlay, RunRenderer
from cutctl.render.replay import Replay, replay_from_log
from cutctl.robot.config import SceneConfig, load_scene_config
from cutctl.robot.scene import Scene, build_scene
from cutctl.skill.sections import true_runs

KEYFRAMES_FILE = "keyframes.png"
TILE_SIZE = (480, 360)  # [px] width, height of one tile
CAMERA = "blade"
MIN_CUT_SAMPLES = 50  # in-tissue runs shorter than this (50 ms at 1 kHz) are not cuts
# The blade close-up shows no sky: its scene is built without the sky's texture (the
# same pixels, tested; 0.53 -> 0.39 s to prepare the renderer, the texture's shaders).
SKYBOX = False


def keyframe_samples(replay: Replay) -> list[tuple[str, int]]:
    """The five (label, log index) moments of the strip (see the module docstring)."""
    runs = [r for r in true_runs(replay.in_tissue) if len(r) >= MIN_CUT_SAMPLES]
    if len(runs) >= 2:
        (a0, a1), (b0, b1) = runs[0], runs[-1]
        return [("entry", a0), ("mid-arc 1", (a0 + a1 - 1) // 2),
                ("transfer", (a1 + b0) // 2), ("mid-arc 2", (b0 + b1 - 1) // 2),
                ("exit", b1 - 1)]
    if runs:
        start, stop = runs[0]
        names = ("entry", "25 %", "50 %", "75 %", "exit")
    else:
        cut = (np.flatnonzero(replay.phase == CUT) if replay.phase is not None
               else np.array([], dtype=np.int64))
        start, stop = (int(cut[0]), int(cut[-1]) + 1) if len(cut) else (0, len(replay.t))
        names = ("start", "25 %", "50 %", "75 %", "end")
    picks = np.round(start + np.array([0.0, 0.25, 0.5, 0.75, 1.0]) * (stop - 1 - start))
    return list(zip(names, picks.astype(int).tolist(), strict=True))


def _renderer(scene: Scene, tile_size: tuple[int, int], camera: str) -> RunRenderer:
    """A renderer of ``scene`` at the tile size, without shadows: its ``MjrContext`` has
    an offscreen buffer of one tile and no shadow map (:class:`RunRenderer`; ``scene``'s
    model is left unchanged)."""
    width, height = tile_size
    return RunRenderer(width, height, camera, scene=scene, shadows=False)


def render_keyframes(replay: Replay, tile_size: tuple[int, int] = TILE_SIZE,
                     camera: str = CAMERA, scene: Scene | None = None,
                     renderer: RunRenderer | None = None) -> NDArray[np.uint8]:
    """The strip as an (H, 5 W, 3) image.

    Args:
        renderer: One made ahead (:func:`prepare_renderer`, its size and camera those
            of ``tile_size`` and ``camera``), left open; used only if it draws the
            replay's scene (:func:`scene_geometry`), else a new one is made.
    """
    if renderer is not None and scene_geometry(renderer.scene.config) != scene_geometry(
            replay.scene_config):
        renderer = None  # prepared for another placement: the strip shows the run's
    if renderer is None:
        scene = scene or build_scene(config=replay.scene_config, visual=True, skybox=SKYBOX)
        with _renderer(scene, tile_size, camera) as fresh:
            return _strip(replay, fresh, tile_size[0])
    return _strip(replay, renderer, tile_size[0])


def _strip(replay: Replay, renderer: RunRenderer, width: int) -> NDArray[np.uint8]:
    """The five tiles side by side, separated by white columns."""
    kerf = kerf_path(replay.pose[:, :3], replay.in_tissue)
    tiles = []
    for label, index in keyframe_samples(replay):
        overlay = FrameOverlay(
            kerf_lines=renderer.kerf_world(kerf, index),
            force_blade=None if replay.force is None else replay.force[index],
            hud_labels=f"{label}\n|F|",
            hud_values=f"t = {replay.t[index]:.2f} s\n{replay.force_magnitude(index):.2f} N")
        tiles.append(renderer.render(replay.q[index], overlay).copy())
    strip = np.concatenate(tiles, axis=1)
    strip[:, width::width] = 255  # thin white separators
    return np.asarray(strip, dtype=np.uint8)


def scene_geometry(config: SceneConfig | None) -> tuple[float, ...]:
    """What :func:`cutctl.robot.scene.build_scene` draws of a placement (None: the
    ``robots/scene.toml`` one): phantom position [m], size [m], yaw [rad], table height [m]."""
    config = config or load_scene_config()
    return (*config.phantom_position.tolist(), *config.phantom_size.tolist(),
            float(config.phantom_yaw), float(config.table_height))


def prepare_renderer(config: SceneConfig, tile_size: tuple[int, int] = TILE_SIZE,
                     camera: str = CAMERA) -> RunRenderer:
    """The strip's renderer made before the run's log exists, its shaders compiled.

    The scene is built for ``config``, the placement the run's report records losslessly
    (``phantom_yaw_rad``), so that :func:`render_keyframes` uses it for the run's
    replay. One frame is drawn at the home pose with a kerf segment, a force arrow and
    the HUD: llvmpipe compiles the shaders of each on first use (the first tile cost
    0.06 s against 0.013 s for the next). CPU of a fresh process (``MUJOCO_GL=disable``
    as in ``cutctl execute``, medians of 20, 2 cores): 0.36 s in all, of it the EGL
    context 0.11 s, the ``MjrContext`` 0.155 s (its texture mipmaps' shaders; no shadow
    map, one-tile buffer), the warm-up frame 0.05 s, the scene 0.026 s.

    Raises:
        RenderError: No OpenGL context can be made here.
    """
    renderer = _renderer(build_scene(config=config, visual=True, skybox=SKYBOX), tile_size,
                         camera)
    try:
        segment = config.transform_phantom_to_world(np.array([[0.0, 0.0, 0.0],
                                                             [0.01, 0.0, 0.0]]))
        q_home = (np.zeros(7) if config.q_home is None
                  else np.asarray(config.q_home, dtype=np.float64))
        renderer.render(q_home, FrameOverlay(kerf_lines=[segment],
                                             force_blade=np.array([1.0, 0.0, 0.0]),
                                             hud_labels="warm-up\n|F|",
                                             hud_values="t = 0.00 s\n1.00 N"))
    except BaseException:
        renderer.close()
        raise
    return renderer


def write_keyframes(replay: Replay, path: Path, scene: Scene | None = None,
                    renderer: RunRenderer | None = None) -> float:
    """Render the strip and write it as a PNG atomically; returns the wall time [s]
    (``renderer``: as :func:`render_keyframes`)."""
    start = time.perf_counter()
    strip = render_keyframes(replay, scene=scene, renderer=renderer)
    save_png(path, strip, level=2)  # 9.7 ms, 164 KB here (Pillow's encoder: 29.5 ms, 190 KB)
    return time.perf_counter() - start


def keyframes_output(log: Mapping[str, np.ndarray], report: dict[str, Any],
                     out_dir: Path) -> list[Path]:
    """The keyframe strip of an ``execute`` output (the hook of :mod:`cutctl.execute.outputs`).

    Writes ``out_dir/keyframes.png`` and records its cost in
    ``report["timing"]["stages"]["keyframes_s"]``. Without OpenGL it prints one line on
    stderr and writes nothing, so the run's other outputs are unaffected.

    Returns:
        The paths written (empty when it could not render).
    """
    path = Path(out_dir) / KEYFRAMES_FILE
    try:
        replay = replay_from_log(log, report, path="log")
        seconds = write_keyframes(replay, path)
    except RenderError as exc:
        warn_no_strip(exc)
        return []
    timing = report.setdefault("timing", {})
    if isinstance(timing, dict):
        timing.setdefault("stages", {})["keyframes_s"] = seconds
    return [path]


def warn_no_strip(exc: RenderError) -> None:
    """The one line on stderr of a run whose strip could not be rendered (no OpenGL)."""
    print(f"cutctl: warning: no keyframe strip: {exc}", file=sys.stderr)

"""Render a run to an MP4 (H.264) through imageio-ffmpeg, atomically.

Frames are piped raw (RGB24) to the ffmpeg binary that ships in the imageio-ffmpeg
wheel (``imageio_ffmpeg.write_frames``), encoded with libx264 (``-preset ultrafast``,
the cheapest on CPU; CRF 23, yuv420p so that every player reads it, ``+faststart``).
ffmpeg runs as its own process, so encoding overlaps rendering on a second core, and
frames are fed to it from a thread, so the pipe write overlaps the next frame's
render. The file is written under a temporary name beside the target and renamed
when complete (:func:`cutctl.files.atomic_path`); a failure leaves no file behind.
"""

from __future__ import annotations

import queue
import re
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cutctl.errors import InputError, RenderError
from cutctl.files import atomic_path
from cutctl.render.hud import frame_overlay
from cutctl.render.kerf import kerf_path
from cutctl.render.renderer import RunRenderer
from cutctl.render.replay import Replay
from cutctl.robot.scene import Scene, build_scene

MAX_SIZE_PX = 3840
MAX_FPS = 240.0
X264_PRESET = "ultrafast"  # 0.56-0.67 of veryfast's CPU (render_bench.py, 5); files stay small
X264_CRF = 23


@dataclass(frozen=True)
class VideoStats:
    """Figures of one rendering.

    Attributes:
        frames: Frames written.
        duration_s: Log time covered [s].
        wall_s: Wall time of rendering and encoding [s].
        render_ms_per_frame: Median time to render one frame (GL + read-back) [ms].
        realtime_factor: duration_s / wall_s (>= 1: faster than real time).
        bytes: Size of the MP4 [B].
        backend: OpenGL backend used.
    """

    frames: int
    duration_s: float
    wall_s: float
    render_ms_per_frame: float
    realtime_factor: float
    bytes: int
    backend: str


def parse_size(text: str) -> tuple[int, int]:
    """``WIDTHxHEIGHT`` -> (width, height) [px]; even values 16..3840 (H.264 yuv420p).

    Raises:
        InputError: Malformed or out of range (names ``--size``).
    """
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if match is None:
        raise InputError(f"--size {text!r}: expected WIDTHxHEIGHT, e.g. 1280x720")
    width, height = int(match.group(1)), int(match.group(2))
    for name, value in (("width", width), ("height", height)):
        if not 16 <= value <= MAX_SIZE_PX or value % 2:
            raise InputError(f"--size {text}: {name} {value} must be even and within "
                             f"16..{MAX_SIZE_PX} px")
    return width, height


def parse_fps(text: str | float) -> float:
    """Frame rate [1/s], finite and within (0, 240].

    Raises:
        InputError: Not a number or out of range (names ``--fps``).
    """
    try:
        fps = float(text)
    except (TypeError, ValueError):
        raise InputError(f"--fps {text!r}: not a number") from None
    if not np.isfinite(fps) or not 0.0 < fps <= MAX_FPS:
        raise InputError(f"--fps {text}: must be within (0, {MAX_FPS:g}]")
    return fps


class _FrameSender:
    """Feeds frames to ffmpeg from a thread, so that rendering frame k + 1 overlaps
    writing frame k into the pipe (the write releases the GIL); a bounded queue keeps
    at most ``depth`` frames in memory. An error of the writer is raised by the next
    ``put`` or by ``finish``."""

    def __init__(self, writer: Any, depth: int = 3) -> None:
        self._writer = writer
        self._queue: queue.Queue[np.ndarray | None] = queue.Queue(maxsize=depth)
        self._error: BaseException | None = None
        writer.send(None)  # start ffmpeg
        self._thread = threading.Thread(target=self._run, name="ffmpeg-writer", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            frame = self._queue.get()
            if frame is None:
                return
            if self._error is None:
                try:
                    self._writer.send(frame)
                except BaseException as exc:  # reported to the rendering thread
                    self._error = exc

    def _raise(self) -> None:
        if self._error is not None:
            raise RuntimeError(str(self._error)) from self._error

    def put(self, frame: np.ndarray) -> None:
        self._raise()
        self._queue.put(frame)

    def finish(self) -> None:
        """Wait until every frame is written."""
        self.stop()
        self._raise()

    def stop(self) -> None:
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()


def render_video(replay: Replay, output: Path, fps: float = 30.0,
                 size: tuple[int, int] = (1280, 720), camera: str = "overview",
                 scene: Scene | None = None) -> VideoStats:
    """Render a replay to ``output`` (MP4, H.264), one frame per 1/fps of log time.

    Raises:
        RenderError: No OpenGL here, or ffmpeg failed (nothing is left at ``output``).
    """
    import imageio_ffmpeg

    start = time.perf_counter()
    width, height = size
    kerf = kerf_path(replay.pose[:, :3], replay.in_tissue)
    samples = replay.frame_samples(fps)
    render_times = []
    scene = scene or build_scene(config=replay.scene_config, visual=True)
    with RunRenderer(width, height, camera, scene=scene) as renderer, \
            atomic_path(output) as tmp:
        writer = imageio_ffmpeg.write_frames(
            str(tmp), (width, height), fps=fps, codec="libx264", pix_fmt_in="rgb24",
            pix_fmt_out="yuv420p", macro_block_size=2, ffmpeg_log_level="error",
            output_params=["-preset", X264_PRESET, "-crf", str(X264_CRF),
                           "-movflags", "+faststart"])
        sender = _FrameSender(writer)
        try:
            for index in samples:
                tick = time.perf_counter()
                frame = renderer.render(replay.q[index],
                                        frame_overlay(replay, int(index), kerf, renderer,
                                                      camera))
                render_times.append(time.perf_counter() - tick)
                sender.put(np.ascontiguousarray(frame))  # a copy: the buffer is reused
            sender.finish()
        except (OSError, RuntimeError) as exc:
            raise RenderError(f"ffmpeg failed writing {output}: {exc}") from exc
        finally:
            sender.stop()
            writer.close()
        backend = renderer.backend
    wall = time.perf_counter() - start
    return VideoStats(frames=len(samples), duration_s=replay.duration, wall_s=wall,
                      render_ms_per_frame=float(np.median(render_times) * 1e3),
                      realtime_factor=replay.duration / wall if wall > 0 else float("inf"),
                      bytes=Path(output).stat().st_size, backend=backend)

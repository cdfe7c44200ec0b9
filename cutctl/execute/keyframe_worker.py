"""The keyframe strip rendered by a forked child whose renderer is ready before the log exists.

``cutctl execute`` forks the child (:class:`KeyframeWorker`, on the life cycle of
:class:`cutctl.execute.worker.Worker`) right after it has read the scene file (mujoco
is loaded then; the parent has made no OpenGL context and never makes one before the
fork; this module itself imports the standard library only). The child builds the
visual scene of the run's placement and the strip's renderer
(:func:`cutctl.render.keyframes.prepare_renderer`: the tile-size offscreen buffer, the
``blade`` camera, no sky texture) and draws one warm-up frame, while the parent imports
the rest of the chain, plans, runs the IK and simulates (~0.8 s). The preparation
depends only on the scene and is most of the strip's cost: the EGL context 0.05-0.12 s,
the first ``mujoco.MjrContext`` 0.155 s of CPU (llvmpipe JIT-compiles its shaders; the
context is the tile's size, with no shadow map: :class:`cutctl.render.renderer.RunRenderer`),
the first tile 0.05 s against 0.013 s for the next ones (the draw shaders): ~0.36 s of
CPU in all. When the log exists the parent sends the
:class:`~cutctl.render.replay.Replay` of ``replay_from_log(log, report, path="log")``;
the child renders the five tiles and writes the PNG while the figure worker
(:mod:`cutctl.execute.figure_worker`) draws the figures. Measured on this 2-core machine
(example trajectory, in alternation): the strip cost ~0.75 s after the log existed when
drawn in-process, 1.20-1.35 s beside the former matplotlib figure workers; now
0.12-0.18 s from the request to the PNG (encoded by :mod:`cutctl.png`: the child needs
no Pillow). The preparation takes ~0.5 s of wall time (niced), while the pipeline runs.

The strip is the one :func:`cutctl.render.keyframes.write_keyframes` draws in-process
(the same pixels: tests/execute/test_keyframe_worker.py); a replay of another placement
than the one prepared (it should not happen) gets a renderer made for it, so the strip
always shows the run's scene. A :class:`~cutctl.errors.RenderError` in the child (no
OpenGL here) is raised by :meth:`KeyframeWorker.collect`: the caller's one-line warning
and no strip.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from cutctl.errors import RenderError, WorkerDied
from cutctl.execute.worker import PREPARATION_NICENESS, Worker, WorkerAnswer

if TYPE_CHECKING:
    from cutctl.render.replay import Replay
    from cutctl.robot.config import SceneConfig


def _prepare(config: SceneConfig) -> Any:
    """In the child, at once: the strip's renderer, shaders compiled (the strip's PNG
    encoder, :mod:`cutctl.png`, needs no Pillow)."""
    from cutctl.render.keyframes import prepare_renderer

    return prepare_renderer(config)


def _write_strip(renderer: Any, payload: tuple[Replay, str]) -> str:
    """In the child, on request: the strip of the replay, written at the path."""
    from cutctl.render.keyframes import write_keyframes

    replay, path = payload
    write_keyframes(replay, Path(path), renderer=renderer)
    return path


def _release(renderer: Any) -> None:
    renderer.close()


def gl_driver_loaded() -> bool:
    """Whether this process has loaded an OpenGL driver (Mesa's ``*_dri.so`` or
    ``libgallium``, OSMesa, NVIDIA's): a first context loads it and starts its threads.

    A fork has none of those threads, and its own first ``MjrContext`` then never
    returns (measured: an in-process strip, then a forked worker, hangs). ``cutctl
    execute`` makes no context before the fork; a caller that has rendered gets a
    spawned child instead (:class:`KeyframeWorker`). False where ``/proc`` is absent.
    """
    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as maps:
            return any(name in line for line in maps
                       for name in ("_dri.so", "libgallium", "libOSMesa", "nvidia"))
    except OSError:
        return False


class KeyframeWorker:
    """A forked child preparing, then rendering, the keyframe strip of one run
    (:class:`cutctl.execute.worker.Worker`).

    Args:
        config: The run's scene placement (``Scene.config`` of the scene it executes in).
        start_method: ``"fork"`` (the default: ready at once, mujoco already loaded) or
            ``"spawn"`` (a fresh interpreter: ~0.5 s more imports in the child); None:
            ``"spawn"`` if this process has an OpenGL driver loaded
            (:func:`gl_driver_loaded`), else ``"fork"``.
    """

    def __init__(self, config: SceneConfig,
                 start_method: Literal["fork", "spawn"] | None = None) -> None:
        spawn = start_method == "spawn" or (start_method is None and gl_driver_loaded())
        self._worker = Worker("keyframe worker", _prepare, _write_strip, _release, (config,),
                              niceness=PREPARATION_NICENESS,
                              start_method="spawn" if spawn else "fork")

    @property
    def process(self) -> Any:
        """The child's process (:attr:`Worker.process`)."""
        return self._worker.process

    def submit(self, replay: Replay, path: Path) -> None:
        """Ask for the strip of ``replay`` at ``path`` (sent from a thread: returns at once)."""
        self._worker.submit((replay, str(path)))

    def collect(self, timeout_s: float | None = None) -> WorkerAnswer:
        """Wait for the child's answer (its ``result``: the strip's path, a ``Path``), or
        raise its exception again here.

        Raises:
            RenderError: No OpenGL in the child, no answer within ``timeout_s`` [s] (the
                child is stopped), or the child died: the caller warns and writes no
                strip.
            RuntimeError: No request was submitted.
        """
        try:
            answer = self._worker.collect(timeout_s)
        except (TimeoutError, WorkerDied) as exc:  # hung or dead: no strip, one warning
            raise RenderError(str(exc)) from exc
        return replace(answer, result=Path(answer.result))

    def close(self) -> None:
        """Stop the child unless it has answered (:meth:`Worker.close`)."""
        self._worker.close()

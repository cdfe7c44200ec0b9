"""The keyframe strip rendered by a forked child whose renderer is ready before the log exists.

``cutctl execute`` forks the child (:class:`KeyframeWorker`) right after it has read the
scene file (mujoco is loaded then; the parent has made no OpenGL context and never
makes one before the fork; this module itself imports the standard library only). The
child builds the visual scene of the run's placement and the strip's renderer
(:func:`cutctl.render.keyframes.prepare_renderer`: the tile-size offscreen buffer, the
``blade`` camera) and draws one warm-up frame, while the parent imports the rest of the
chain, plans, runs the IK and simulates (~0.8 s). The preparation depends only on the
scene and is most of the strip's cost: the EGL context 0.05-0.12 s, the first
``mujoco.MjrContext`` 0.30 s (llvmpipe JIT-compiles the shaders of the texture
mipmaps), the first tile 0.06 s against 0.013 s for the next ones (the draw shaders).
When the log exists the parent sends the :class:`~cutctl.render.replay.Replay` of
``replay_from_log(log, report, path="log")`` (from a thread: a child still preparing
does not hold the parent up) and draws the five figures itself
(:func:`cutctl.execute.outputs.write_outputs`); the child renders the five tiles and
writes the PNG. Measured on this 2-core machine (example trajectory, in alternation):
the strip cost ~0.75 s after the log existed when drawn in-process, 1.20-1.35 s beside
the former figure workers; now 0.20-0.21 s from the request to the PNG (kerf 0.05, five
tiles 0.07, PNG 0.07), beside the figures, which take longer: the parent waits ~1 ms
for it. The preparation takes 0.68-0.71 s, while the pipeline runs.

The strip is the one :func:`cutctl.render.keyframes.write_keyframes` draws in-process
(the same pixels: tests/execute/test_keyframe_worker.py); a replay of another placement
than the one prepared (it should not happen) gets a renderer made for it, so the strip
always shows the run's scene.

The parent waits for the answer (:meth:`KeyframeWorker.collect`: the path, the
request-to-written wall time and the preparation's) before it writes report.json:
nothing outlives the command. An exception in the child is raised again in the parent
(its traceback attached as a note): a :class:`~cutctl.errors.RenderError` (no OpenGL
here) is the caller's one-line warning and no strip; a child that dies is a
``RuntimeError``. The child exits by itself when the parent's end of its pipe closes
(the parent ended early, e.g. on bad input); it is a daemon, so the interpreter's exit
terminates it if it still runs. Ctrl-C is the parent's to handle: the child ignores
SIGINT. :meth:`KeyframeWorker.close` before the answer (a run failed or interrupted)
terminates it: SIGTERM unwinds the strip being written through its atomic write, so
nothing is written into the run's folder after ``close`` returns.
"""

from __future__ import annotations

import multiprocessing
import signal
import threading
import time
import traceback
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

if TYPE_CHECKING:
    from cutctl.render.replay import Replay
    from cutctl.robot.config import SceneConfig


@dataclass(frozen=True)
class StripAnswer:
    """What the child reports of the strip it wrote.

    Attributes:
        path: The PNG written.
        seconds: Wall time from the request to the file written [s] (``time.monotonic``,
            CLOCK_MONOTONIC: one clock for both processes).
        ahead_seconds: Wall time of the child's preparation before the request [s].
    """

    path: Path
    seconds: float
    ahead_seconds: float


def _reply(connection: Connection, message: tuple[Any, ...]) -> None:
    """Send ``message`` to the parent, unless it stopped listening (it was interrupted
    or failed, and has its own error to report)."""
    try:
        connection.send(message)
    except (BrokenPipeError, ConnectionResetError):
        pass


def _on_terminate(signum: int, frame: Any) -> None:
    """SIGTERM (the parent's :meth:`KeyframeWorker.close` before it collected): unwind,
    so that a strip being written is abandoned through its atomic write (no temporary
    file left) and nothing is written into the run's folder after ``close`` returns."""
    raise SystemExit(0)


def _serve(connection: Connection, parent_end: Connection, config: SceneConfig) -> None:
    """The child: prepare the renderer, wait for the request, write the strip, reply."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _on_terminate)
    parent_end.close()  # so that the parent's exit is an EOF here
    start = time.monotonic()
    renderer = None
    failure: tuple[BaseException, str] | None = None
    try:
        from cutctl.render.keyframes import prepare_renderer

        renderer = prepare_renderer(config)
        import PIL.PngImagePlugin  # noqa: F401  (the strip's encoder, loaded ahead: ~0.03 s)
    except SystemExit:
        raise
    except BaseException as exc:  # reported on the request
        failure = (exc, traceback.format_exc())
    ahead = time.monotonic() - start
    try:
        try:
            request = connection.recv()
        except (EOFError, OSError):
            return  # the parent ended without asking
        try:
            if failure is not None:
                raise failure[0]
            replay, path, sent = request
            from cutctl.render.keyframes import write_keyframes

            write_keyframes(replay, Path(path), renderer=renderer)
            _reply(connection, ("ok", (str(path), time.monotonic() - sent, ahead), ""))
        except SystemExit:
            raise
        except BaseException as exc:  # raised again in the parent
            text = failure[1] if failure is not None else traceback.format_exc()
            try:
                _reply(connection, ("error", exc, text))
            except Exception:  # an exception that does not pickle
                _reply(connection, ("error", None, text))
    finally:
        if renderer is not None:
            renderer.close()
        connection.close()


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
    """A forked child preparing, then rendering, the keyframe strip of one run.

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
        context = (multiprocessing.get_context("spawn") if spawn
                   else multiprocessing.get_context("fork"))
        self._connection, theirs = context.Pipe()
        self._process = context.Process(target=_serve,
                                        args=(theirs, self._connection, config),
                                        name="cutctl-keyframes", daemon=True)
        self._process.start()
        theirs.close()
        self._sender: threading.Thread | None = None
        self._collected = False

    def _send(self, request: tuple[Any, ...]) -> None:
        try:
            self._connection.send(request)
        except (OSError, ValueError):  # the child died (collect: EOF), or close() closed it
            pass

    def submit(self, replay: Replay, path: Path) -> None:
        """Ask for the strip of ``replay`` at ``path`` (sent from a thread: returns at once)."""
        if self._sender is not None:
            raise RuntimeError("KeyframeWorker.submit twice")
        request = (replay, str(path), time.monotonic())
        self._sender = threading.Thread(target=self._send, args=(request,),
                                        name="cutctl-keyframes-request", daemon=True)
        self._sender.start()

    def collect(self) -> StripAnswer:
        """Wait for the child's answer, or raise its exception again here.

        Raises:
            RenderError: No OpenGL in the child (the caller warns, writes no strip).
            RuntimeError: The child died, or no request was submitted.
        """
        if self._sender is None:
            raise RuntimeError("KeyframeWorker.collect before submit")
        self._sender.join()
        try:
            answer = self._connection.recv()
        except (EOFError, OSError):
            answer = ("died", None, "")
        finally:
            self._connection.close()
        self._collected = True
        self._process.join()
        status, payload, text = answer
        if status == "died":
            raise RuntimeError(f"the keyframe worker ended (exit code "
                               f"{self._process.exitcode}) before writing the strip")
        if status == "error":
            if isinstance(payload, BaseException):
                payload.add_note(f"in the keyframe worker:\n{text}")
                raise payload
            raise RuntimeError(f"the keyframe worker failed:\n{text}")
        path, seconds, ahead = payload
        return StripAnswer(Path(path), float(seconds), float(ahead))

    def close(self) -> None:
        """Stop the child: at once unless :meth:`collect` has its answer (a run that
        ends before its outputs or without a log, or the parent failed or was
        interrupted meanwhile); after :meth:`collect`, nothing is left to stop."""
        if not self._collected and self._process.is_alive():
            self._process.terminate()
        self._process.join()
        if self._sender is not None:
            self._sender.join()  # the child's end is closed: its send has returned
        self._connection.close()

"""The execution's figures (and optionally the keyframe strip) drawn in forked child
processes, started before the execution and so warm by the time the log exists.

``cutctl execute`` calls :func:`start_output_workers` once the simulation chain is
imported and before it plans (the children inherit numpy, scipy, mujoco, pinocchio
and cutctl already loaded; this module itself imports the standard library only). A
child imports matplotlib and PIL and loads the fonts, text layout, mathtext parser and
PNG encoder (:func:`cutctl.report.plots.warm_up`), and lays out its empty figures
(:func:`cutctl.report.plots.figures_ahead`), while the parent plans, runs the IK and
simulates; a child that renders the keyframe strip also makes its OpenGL context
and the renderer of the default scene (:func:`cutctl.render.keyframes.warm_renderer`).
Once the log exists the parent hands each child its part: the figures' samples (every
``stride``-th, the samples the figures draw: ~1/20 of the log through the pipe) and,
for the strip, the full-rate arrays it reads; whatever no child draws, the parent draws
meanwhile (:func:`cutctl.execute.outputs.write_outputs`).

:data:`WORKER_JOBS` is one child with the five figures, the parent rendering the strip:
on this 2-core machine the figures (~1.5 s of CPU) then overlap the strip (~0.6 s), and
the child's matplotlib import (~0.4 s) overlaps the IK and simulation. A second child
(figures split in two halves, the strip in one of them with its renderer made ahead)
shortens the outputs further on an idle machine but costs one more matplotlib import
and OpenGL start-up, ~1 s of CPU: measured slower whenever the machine is shared.

The figures are those :func:`cutctl.report.plots.plot_execution` draws in-process,
from the same samples (it is called with the decimated log and ``stride=1``), and the
strip is :func:`cutctl.render.keyframes.keyframes_output`'s: the same pixels.

The parent waits for every child (:meth:`OutputWorker.collect`) before it writes
report.json: nothing outlives the command. An exception in a child is raised again in
the parent (its traceback attached as a note); a child that dies is a ``RuntimeError``
naming its exit code. A child exits by itself when the parent's end of its pipe
closes (the parent ended early, e.g. on bad input), and is a daemon, so the
interpreter's exit terminates it if it still runs.
"""

from __future__ import annotations

import multiprocessing
import signal
import traceback
from collections.abc import Mapping
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

# The children's parts: (files of cutctl.report.plots.PLOT_FILES, keyframe strip?).
# CPU time of each figure drawn warm on the example (shared machine): blade_pose 0.6 s,
# tracking_error 0.42, joints 0.37, force 0.33, margins 0.33.
WORKER_JOBS: tuple[tuple[tuple[str, ...], bool], ...] = (
    (("blade_pose.png", "tracking_error.png", "joints.png", "force.png", "margins.png"),
     False),
)


def _warm(figures: tuple[str, ...], keyframes: bool) -> tuple[Any, Any]:
    """Import and warm what this child draws: (its empty figures made ahead, its
    keyframe renderer), each None if it draws none."""
    ahead = renderer = None
    if figures:
        from cutctl.report.plots import figures_ahead, warm_up

        warm_up()
        ahead = figures_ahead(figures)
    if keyframes:
        from cutctl.render.keyframes import warm_renderer

        renderer = warm_renderer()
    return ahead, renderer


def _reply(connection: Connection, message: tuple[Any, ...]) -> None:
    """Send ``message`` to the parent, unless it stopped listening (it was interrupted
    or failed, and has its own error to report)."""
    try:
        connection.send(message)
    except (BrokenPipeError, ConnectionResetError):
        pass


def _serve(connection: Connection, parent_end: Connection, figures: tuple[str, ...],
           keyframes: bool) -> None:
    """Child: warm up, then draw one request and report back."""
    # Ctrl-C is the parent's to handle (it ends the run; this child then sees an EOF or
    # is terminated at the parent's exit), not a traceback from here as well.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent_end.close()  # so that the parent's exit is an EOF here
    ahead = renderer = None
    failure: BaseException | None = None
    failure_text = ""
    try:
        ahead, renderer = _warm(figures, keyframes)
    except BaseException as exc:  # reported on the request
        failure, failure_text = exc, traceback.format_exc()
    try:
        request = connection.recv()
    except (EOFError, OSError):
        return  # the parent ended without asking
    try:
        if failure is not None:
            raise failure
        plot_log, keyframe_log, report, out_dir, refusal = request
        paths: list[Path] = []
        keyframes_s = None
        if figures:
            from cutctl.report.plots import plot_execution

            paths += plot_execution(plot_log, Path(out_dir), stride=1, refusal=refusal,
                                    figures=figures, ahead=ahead)
        if keyframes:
            from cutctl.render.keyframes import keyframes_output

            paths += keyframes_output(keyframe_log, report, Path(out_dir), renderer=renderer)
            keyframes_s = report.get("timing", {}).get("stages", {}).get("keyframes_s")
        _reply(connection, ("ok", [str(p) for p in paths], keyframes_s))
    except BaseException as exc:  # raised again in the parent
        text = failure_text or traceback.format_exc()
        try:
            _reply(connection, ("error", exc, text))
        except Exception:  # an exception that does not pickle
            _reply(connection, ("error", None, text))
    finally:
        if renderer is not None:
            renderer.close()
        connection.close()


class OutputWorker:
    """A forked child that draws some of the figures and/or the keyframe strip.

    Args:
        figures: Files of :data:`cutctl.report.plots.PLOT_FILES` it draws.
        keyframes: Whether it renders the keyframe strip.
    """

    def __init__(self, figures: tuple[str, ...], keyframes: bool) -> None:
        self.figures = figures
        self.keyframes = keyframes
        context = multiprocessing.get_context("fork")
        self._connection, child_end = context.Pipe()
        self._process = context.Process(
            target=_serve, args=(child_end, self._connection, figures, keyframes),
            name="cutctl-outputs", daemon=True)
        self._process.start()
        child_end.close()
        self._submitted = False
        self._collected = False

    def submit(self, log: Mapping[str, Any], report: Mapping[str, Any], out_dir: Path,
               refusal: Mapping[str, Any] | None, stride: int) -> None:
        """Send this child its part of ``log`` (see the module docstring)."""
        from cutctl.render.keyframes import KEYFRAME_LOG_KEYS
        from cutctl.report.plots import PLOT_LOG_KEYS

        plot_log = ({k: log[k][::stride] for k in PLOT_LOG_KEYS if k in log}
                    if self.figures else None)
        keyframe_log = ({k: log[k] for k in KEYFRAME_LOG_KEYS if k in log}
                        if self.keyframes else None)
        self._connection.send((plot_log, keyframe_log, dict(report), str(out_dir),
                               None if refusal is None else dict(refusal)))
        self._submitted = True

    def collect(self) -> tuple[list[Path], float | None]:
        """Wait for the child: (the paths it wrote, the strip's ``keyframes_s`` or None),
        or its exception raised again here."""
        if not self._submitted:
            raise RuntimeError("OutputWorker.collect before submit")
        try:
            status, payload, extra = self._connection.recv()
        except EOFError:
            self._process.join()
            raise RuntimeError(f"an output worker exited with code {self._process.exitcode}"
                               " before writing its files") from None
        finally:
            self._connection.close()
        self._collected = True
        self._process.join()
        if status == "ok":
            return [Path(p) for p in payload], extra
        if isinstance(payload, BaseException):
            payload.add_note(f"in the output worker:\n{extra}")
            raise payload
        raise RuntimeError(f"an output worker failed:\n{extra}")

    def close(self) -> None:
        """Stop the child: at once unless :meth:`collect` has its answer (a run that
        ends before its outputs or without a log, or the parent failed or was
        interrupted while it drew); after :meth:`collect`, nothing is left to stop."""
        self._connection.close()
        if not self._collected and self._process.is_alive():
            self._process.terminate()
        self._process.join()


def start_output_workers() -> list[OutputWorker]:
    """The children of :data:`WORKER_JOBS`, started now."""
    return [OutputWorker(figures, keyframes) for figures, keyframes in WORKER_JOBS]

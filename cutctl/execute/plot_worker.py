"""The execution's figures drawn by forked processes, warm by the time the log exists.

``cutctl execute`` calls :func:`start_output_workers` as soon as it has read the
trajectory (numpy is loaded then; this module itself imports the standard
library only). The child imports matplotlib and PIL and loads the fonts, text layout,
mathtext parser and PNG encoder (:func:`cutctl.report.plots.warm_up`) while the parent
imports the rest of the chain, plans, runs the IK and simulates. Once warm it forks
once per further group of figures (:data:`FIGURE_GROUPS`): those processes start with
matplotlib already loaded (copy-on-write, no second import), and each lays out its own
empty figures ahead (:func:`cutctl.report.plots.figures_ahead`). When the log exists
the parent sends each process the figures' samples (every ``stride``-th, the samples
the figures draw: ~1/20 of the log through a pipe) and renders the keyframe strip
itself meanwhile (:func:`cutctl.execute.outputs.write_outputs`).

On this 2-core machine the figures take ~1.4 s of CPU and the strip ~0.5 s once the log
exists: two figure groups and the strip run on both cores instead of the figures
alone on one. A second worker *started from the parent* (a second matplotlib import,
~0.5 s of CPU while the IK and simulation run) measured no faster; forking it from the
warm child costs milliseconds.

The figures are those :func:`cutctl.report.plots.plot_execution` draws in-process,
from the same samples (it is called with the decimated log and ``stride=1``): the same
pixels (tests/execute/test_plot_worker.py).

The parent waits for every process (:meth:`OutputWorker.collect`) before it writes
report.json: nothing outlives the command. An exception in a process is raised again
in the parent (its traceback attached as a note); one that dies is a ``RuntimeError``.
Each exits by itself when the parent's end of its pipe closes (the parent ended early,
e.g. on bad input); the child is a daemon, so the interpreter's exit terminates it if
it still runs, and it waits for the processes it forked before it exits. Ctrl-C is the
parent's to handle: the workers ignore SIGINT.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import traceback
from collections.abc import Mapping, Sequence
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

# The groups of figures (files of cutctl.report.plots.PLOT_FILES), one process each.
# CPU time of each figure drawn warm on the example: blade_pose 0.6 s, tracking_error
# 0.42, joints 0.37, force 0.33, margins 0.33 (shared machine, load ~1.5).
FIGURE_GROUPS: tuple[tuple[str, ...], ...] = (
    ("blade_pose.png", "joints.png"),
    ("tracking_error.png", "force.png", "margins.png"),
)


def _reply(connection: Connection, message: tuple[Any, ...]) -> None:
    """Send ``message`` to the parent, unless it stopped listening (it was interrupted
    or failed, and has its own error to report)."""
    try:
        connection.send(message)
    except (BrokenPipeError, ConnectionResetError):
        pass


def _answer(connection: Connection, figures: tuple[str, ...],
            failure: tuple[BaseException, str] | None) -> None:
    """Lay out ``figures`` ahead, wait for the request, draw them and reply."""
    ahead = None
    if failure is None:
        try:
            from cutctl.report.plots import figures_ahead

            ahead = figures_ahead(figures)
        except BaseException as exc:  # reported on the request
            failure = (exc, traceback.format_exc())
    try:
        request = connection.recv()
    except (EOFError, OSError):
        return  # the parent ended without asking
    try:
        if failure is not None:
            raise failure[0]
        plot_log, out_dir, refusal = request
        from cutctl.report.plots import plot_execution

        paths = plot_execution(plot_log, Path(out_dir), stride=1, refusal=refusal,
                               figures=figures, ahead=ahead)
        _reply(connection, ("ok", [str(p) for p in paths], ""))
    except BaseException as exc:  # raised again in the parent
        text = failure[1] if failure is not None else traceback.format_exc()
        try:
            _reply(connection, ("error", exc, text))
        except Exception:  # an exception that does not pickle
            _reply(connection, ("error", None, text))
    finally:
        connection.close()


_FORKED: list[int] = []  # in the child: the processes it forked (one per further group)


def _on_terminate(signum: int, frame: Any) -> None:
    """SIGTERM (the parent's :meth:`OutputWorker.close` before it collected): stop the
    processes this one forked and wait for them, then unwind, so that a figure being
    written is abandoned through its atomic write (no temporary file left) and nothing
    is written into the run's folder after ``close`` returns."""
    for pid in _FORKED:
        try:
            os.kill(pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
    for pid in _FORKED:
        try:
            os.waitpid(pid, 0)
        except ChildProcessError:
            pass
    _FORKED.clear()
    raise SystemExit(0)


def _serve(connections: list[Connection], parent_ends: list[Connection],
           groups: tuple[tuple[str, ...], ...]) -> None:
    """The child: warm up, fork one process per further group, answer the first."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _on_terminate)
    for end in parent_ends:
        end.close()  # so that the parent's exit is an EOF here
    failure: tuple[BaseException, str] | None = None
    try:
        from cutctl.report.plots import warm_up

        warm_up()
    except BaseException as exc:  # reported on the request
        failure = (exc, traceback.format_exc())
    forked: list[int] = []
    for index in range(1, len(groups)):
        pid = os.fork()
        if pid == 0:  # a process of group `index`, matplotlib warm
            _FORKED.clear()  # it forks none: SIGTERM just unwinds it
            for other, connection in enumerate(connections):
                if other != index:
                    connection.close()
            try:
                _answer(connections[index], groups[index], failure)
            finally:
                os._exit(0)
        forked.append(pid)
        _FORKED.append(pid)
        connections[index].close()
    try:
        _answer(connections[0], groups[0], failure)
    finally:
        # Answered; its forks may still be drawing: a SIGTERM now still stops them
        # (the handler stays until they are waited for).
        for pid in forked:
            try:
                os.waitpid(pid, 0)
            except ChildProcessError:  # already waited for by _on_terminate
                pass
        _FORKED.clear()


class OutputWorker:
    """A forked child (and the processes it forks) drawing groups of the figures.

    Args:
        groups: Files of :data:`cutctl.report.plots.PLOT_FILES`, one group per process.
    """

    def __init__(self, groups: Sequence[tuple[str, ...]] = FIGURE_GROUPS) -> None:
        self.groups = tuple(tuple(group) for group in groups)
        self.figures = tuple(name for group in self.groups for name in group)
        context = multiprocessing.get_context("fork")
        pipes = [context.Pipe() for _ in self.groups]
        self._connections = [ours for ours, _ in pipes]
        theirs = [end for _, end in pipes]
        self._process = context.Process(target=_serve,
                                        args=(theirs, self._connections, self.groups),
                                        name="cutctl-plots", daemon=True)
        self._process.start()
        for end in theirs:
            end.close()
        self._submitted = False
        self._collected = False

    def submit(self, log: Mapping[str, Any], out_dir: Path,
               refusal: Mapping[str, Any] | None, stride: int) -> None:
        """Send every process the figures' samples: every ``stride``-th of each array."""
        from cutctl.report.plots import PLOT_LOG_KEYS

        plot_log = {k: log[k][::stride] for k in PLOT_LOG_KEYS if k in log}
        request = (plot_log, str(out_dir), None if refusal is None else dict(refusal))
        for connection in self._connections:
            connection.send(request)
        self._submitted = True

    def collect(self) -> list[Path]:
        """Wait for every process: the paths they wrote, in :attr:`figures` order, or
        the first exception raised again here."""
        if not self._submitted:
            raise RuntimeError("OutputWorker.collect before submit")
        answers = []
        try:
            for connection in self._connections:
                try:
                    answers.append(connection.recv())
                except EOFError:
                    answers.append(("died", None, ""))
        finally:
            for connection in self._connections:
                connection.close()
        self._collected = True
        self._process.join()
        paths: list[Path] = []
        for status, payload, text in answers:
            if status == "died":
                raise RuntimeError(f"a figure worker ended (the child's exit code "
                                   f"{self._process.exitcode}) before writing its figures")
            if status == "error":
                if isinstance(payload, BaseException):
                    payload.add_note(f"in the figure worker:\n{text}")
                    raise payload
                raise RuntimeError(f"a figure worker failed:\n{text}")
            paths.extend(Path(p) for p in payload)
        return paths

    def close(self) -> None:
        """Stop the child: at once unless :meth:`collect` has its answers (a run that
        ends before its outputs or without a log, or the parent failed or was
        interrupted while it drew); after :meth:`collect`, nothing is left to stop.
        The processes it forked then see their pipe closed and exit."""
        for connection in self._connections:
            connection.close()
        if not self._collected and self._process.is_alive():
            self._process.terminate()
        self._process.join()


def start_output_workers() -> list[OutputWorker]:
    """The figure worker of :data:`FIGURE_GROUPS`, started now."""
    return [OutputWorker(FIGURE_GROUPS)]

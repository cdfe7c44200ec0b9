"""The five execution figures drawn by two forked children, warm by the time the log exists.

``cutctl execute`` forks the children (:class:`FigureWorker`, each on the life cycle of
:class:`cutctl.execute.worker.Worker`) beside the keyframe strip's
(:mod:`cutctl.execute.keyframe_worker`), right after it has read the scene file. Each
child imports matplotlib and loads the fonts, the text layout and the figures' axes
(:func:`cutctl.report.plots.warm_up`) while the parent plans, runs the IK and
simulates. When the log exists the parent sends both the figures' samples (every
``PLOT_STRIDE``-th of each array the figures read: ~1/20 of the log), the refusal to
mark and the format; each child draws its share of the figures (:data:`SHARES`;
:func:`cutctl.report.plots.plot_execution`, each PNG encoded on a thread) while the
other renders the strip, and the parent only waits. matplotlib needs ~1 s of CPU for
the five figures: split in two they end in about half of that on two cores
(tools/bench_figures.py). Drawn in the parent instead, the figures would pay
matplotlib's import and first figure after the log existed.

The figures are those :func:`~cutctl.report.plots.plot_execution` draws in-process from
the same samples (it is called with the decimated log and ``stride=1``): the same
pixels (tests/execute/test_figure_worker.py). This module imports the standard library
only.
"""

from __future__ import annotations

import os
import sys
import threading
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from cutctl.execute.worker import PREPARATION_NICENESS, Worker

# The figures each child draws: about half the axes and artists each (6 + 2 axes;
# 2 + 2 + 3 axes, the joints' 28 curves), so that on two cores both end together.
SHARES = (("blade_pose", "force"), ("tracking_error", "joints", "margins"))


def _prepare(names: tuple[str, ...]) -> bool:
    """In the child, at once: matplotlib imported, the fonts and the plotter warmed up,
    at :data:`PREPARATION_NICENESS` while the parent runs the pipeline; the drawing
    itself then runs at the parent's priority (:func:`_at_preparation_priority`)."""
    from cutctl.report.plots import warm_up

    _at_preparation_priority(lambda: warm_up(names))  # its share's figures laid out
    return True


def _at_preparation_priority(function: Callable[[], None]) -> None:
    """Run ``function`` niced by :data:`PREPARATION_NICENESS` more than the caller, the
    caller's priority kept.

    On Linux a nice value belongs to a thread (``setpriority(PRIO_PROCESS, tid)``), so
    ``function`` runs on a thread of its own niced so, and this one waits: the child's
    preparation yields to the parent's pipeline, and its drawing, once the log exists
    and the parent only waits, does not (an unprivileged process cannot lower its nice
    value again; niced, the drawing starved behind a loaded machine's other processes
    past the parent's answer timeout). Elsewhere ``function`` runs here, un-niced.
    """
    errors: list[BaseException] = []

    def run() -> None:
        try:
            thread_id = threading.get_native_id()
            niceness = os.getpriority(os.PRIO_PROCESS, thread_id) + PREPARATION_NICENESS
            os.setpriority(os.PRIO_PROCESS, thread_id, min(niceness, 19))
            function()
        except BaseException as exc:  # raised again by the caller's thread
            errors.append(exc)

    if not sys.platform.startswith("linux"):
        function()
        return
    thread = threading.Thread(target=run, name="cutctl-figure-preparation", daemon=True)
    thread.start()
    thread.join()
    if errors:
        raise errors[0]


def _draw(state: bool, payload: tuple[dict[str, Any], str, dict[str, Any] | None, str,
                                      tuple[str, ...]]) -> list[str]:
    """In the child, on request: its share of the figures of the decimated log, written."""
    from cutctl.report.plots import plot_execution

    plot_log, out_dir, refusal, fmt, names = payload
    paths = plot_execution(plot_log, Path(out_dir), stride=1, refusal=refusal, fmt=fmt,
                           names=names)
    return [str(path) for path in paths]


class FigureWorker:
    """Two forked children drawing the execution figures of one run, a share each
    (:data:`SHARES`)."""

    def __init__(self) -> None:
        self._workers = [Worker(name, _prepare, _draw, None, (share,))  # niced to prepare
                         for name, share in zip(("figure worker", "second figure worker"),
                                                SHARES, strict=True)]

    @property
    def processes(self) -> tuple[Any, ...]:
        """The children's processes (:attr:`Worker.process`)."""
        return tuple(worker.process for worker in self._workers)

    def submit(self, log: Mapping[str, Any], out_dir: Path,
               refusal: Mapping[str, Any] | None, fmt: str = "png") -> None:
        """Ask for the figures of ``log`` in ``out_dir`` in format ``fmt``: every
        :data:`~cutctl.report.plots.PLOT_STRIDE`-th sample of the arrays they read is
        sent to each child (returns at once)."""
        from cutctl.report.plots import PLOT_LOG_KEYS, PLOT_STRIDE

        plot_log = {k: log[k][::PLOT_STRIDE] for k in PLOT_LOG_KEYS if k in log}
        marks = None if refusal is None else dict(refusal)
        for worker, share in zip(self._workers, SHARES, strict=True):
            worker.submit((plot_log, str(out_dir), marks, fmt, share))

    def collect(self, timeout_s: float | None = None) -> list[Path]:
        """The paths written, in :data:`~cutctl.report.plots.PLOT_NAMES` order, or a
        child's exception raised again here (a child that dies: ``WorkerDied``; no
        answer within ``timeout_s`` [s] (None: ``ANSWER_TIMEOUT_S``): ``TimeoutError``,
        the child stopped)."""
        from cutctl.report.plots import PLOT_NAMES

        paths = [Path(p) for worker in self._workers for p in worker.collect(timeout_s).result]
        return sorted(paths, key=lambda path: PLOT_NAMES.index(path.stem))

    def close(self) -> None:
        """Stop the children unless they have answered (:meth:`Worker.close`)."""
        for worker in self._workers:
            worker.close()

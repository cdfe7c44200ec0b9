"""The figures drawn by the forked figure worker: the same pixels as in-process, its
errors raised again in the parent, nothing left running (the life cycle itself:
tests/execute/test_keyframe_worker.py, on the same cutctl.execute.worker.Worker)."""

from __future__ import annotations

import os
import sys
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

import cutctl.report.plots
from cutctl.execute.figure_worker import FigureWorker, _at_preparation_priority
from cutctl.execute.worker import PREPARATION_NICENESS
from cutctl.report.plots import PLOT_FILES, plot_execution, plot_files
from tests.report.helpers import synthetic_log

REFUSAL = {"time_s": 0.6, "onset_s": 0.45, "label": "reach limit"}


def _pixels(path: Path) -> np.ndarray:
    with Image.open(path) as image:
        return np.asarray(image)


def test_worker_figures_equal_the_in_process_figures(tmp_path: Path) -> None:
    """From the decimated log it is sent, with a refusal marked."""
    log = synthetic_log()
    (tmp_path / "worker").mkdir()
    worker = FigureWorker()
    worker.submit(log, tmp_path / "worker", REFUSAL)
    paths = worker.collect()
    worker.close()
    assert not any(p.is_alive() for p in worker.processes)
    assert [p.name for p in paths] == list(PLOT_FILES)
    here = plot_execution(log, tmp_path / "here", refusal=REFUSAL)
    for theirs, ours in zip(paths, here, strict=True):
        np.testing.assert_array_equal(_pixels(theirs), _pixels(ours))


def test_worker_writes_the_format_asked_for(tmp_path: Path) -> None:
    worker = FigureWorker()
    worker.submit(synthetic_log(), tmp_path, None, "svg")
    paths = worker.collect()
    worker.close()
    assert [p.name for p in paths] == list(plot_files("svg"))
    assert all(p.read_bytes().lstrip().startswith(b"<?xml") for p in paths)


def test_an_exception_in_the_worker_is_raised_in_the_parent(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(*args: Any, **kwargs: Any) -> list[Path]:
        raise KeyError("pose_cmd")

    monkeypatch.setattr(cutctl.report.plots, "plot_execution", broken)
    worker = FigureWorker()
    worker.submit(synthetic_log(), tmp_path, None)
    with pytest.raises(KeyError, match="pose_cmd") as caught:
        worker.collect()
    assert any("in the figure worker" in note for note in caught.value.__notes__)
    worker.close()
    assert not any(p.is_alive() for p in worker.processes) and list(tmp_path.iterdir()) == []


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="per-thread nice: Linux")
def test_only_the_preparation_is_niced() -> None:
    """The warm-up runs PREPARATION_NICENESS nicer than the child, the drawing at the
    child's (the parent's) priority: niced, it starved behind a loaded machine."""
    seen: list[int] = []
    before = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    _at_preparation_priority(
        lambda: seen.append(os.getpriority(os.PRIO_PROCESS, threading.get_native_id())))
    assert seen == [min(before + PREPARATION_NICENESS, 19)]
    assert os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) == before

    def fails() -> None:
        raise KeyError("warm-up")

    with pytest.raises(KeyError, match="warm-up"):
        _at_preparation_priority(fails)

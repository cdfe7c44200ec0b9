"""The figures drawn by the forked figure worker: the same pixels as in-process, its
errors raised again in the parent, nothing left running (the life cycle itself:
tests/execute/test_keyframe_worker.py, on the same cutctl.execute.worker.Worker)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

import cutctl.report.plots
from cutctl.execute.figure_worker import FigureWorker
from cutctl.report.plots import PLOT_FILES, PLOT_STRIDE, plot_execution
from tests.report.helpers import synthetic_log

REFUSAL = {"time_s": 0.6, "onset_s": 0.45, "label": "reach limit"}


def _pixels(path: Path) -> np.ndarray:
    with Image.open(path) as image:
        return np.asarray(image)


@pytest.mark.parametrize("figures", [None, ("tracking_error.png", "joints.png")])
def test_worker_figures_equal_the_in_process_figures(tmp_path: Path,
                                                     figures: tuple[str, ...] | None) -> None:
    """From the decimated log it is sent, with a refusal marked."""
    log = synthetic_log()
    (tmp_path / "worker").mkdir()
    worker = FigureWorker(figures)
    worker.submit(log, tmp_path / "worker", REFUSAL, stride=PLOT_STRIDE)
    paths = worker.collect()
    worker.close()
    assert not worker.process.is_alive()
    expected = list(figures or PLOT_FILES)
    assert [p.name for p in paths] == expected
    here = plot_execution(log, tmp_path / "here", refusal=REFUSAL, figures=expected)
    for theirs, ours in zip(paths, here, strict=True):
        np.testing.assert_array_equal(_pixels(theirs), _pixels(ours))


def test_an_exception_in_the_worker_is_raised_in_the_parent(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(*args: Any, **kwargs: Any) -> list[Path]:
        raise KeyError("pose_cmd")

    monkeypatch.setattr(cutctl.report.plots, "plot_execution", broken)
    worker = FigureWorker()
    worker.submit(synthetic_log(), tmp_path, None, stride=PLOT_STRIDE)
    with pytest.raises(KeyError, match="pose_cmd") as caught:
        worker.collect()
    assert any("in the figure worker" in note for note in caught.value.__notes__)
    worker.close()
    assert not worker.process.is_alive() and list(tmp_path.iterdir()) == []

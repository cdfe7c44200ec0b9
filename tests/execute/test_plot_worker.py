"""Figures drawn by a forked output worker: the same pixels as in-process, errors raised
again in the parent, and nothing left running."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from PIL import Image

import cutctl.render.keyframes
from cutctl.execute.outputs import write_outputs
from cutctl.execute.plot_worker import OutputWorker
from cutctl.report.plots import PLOT_FILES, PLOT_STRIDE, plot_execution
from cutctl.spatial import euler_to_quaternion


def _log(n: int = 900) -> dict[str, np.ndarray]:
    """A synthetic log at 1 kHz with every key the figures read."""
    t = np.arange(n) * 1e-3
    phase = 2 * np.pi * t / t[-1]
    position = np.stack([0.02 * np.sin(phase), 0.01 * np.cos(phase), 0.001 * t], axis=1)
    angles = np.stack([0.1 * np.sin(phase), 0.05 * t, 0.3 * np.cos(phase)]).astype(np.float64)
    quaternion = euler_to_quaternion(angles[0], angles[1], angles[2])
    pose_cmd = np.concatenate([position, quaternion], axis=1)
    offsets = np.array([1e-5, -2e-5, 3e-5, 0.0, 0.0, 0.0, 0.0])
    q_ref = 0.5 * np.sin(np.outer(phase, np.arange(1, 8) * 0.3))
    return {"t": t, "pose_cmd": pose_cmd, "pose_ik": pose_cmd + offsets,
            "pose_sim": pose_cmd + 3 * offsets, "q_ref": q_ref,
            "qd_ref": np.gradient(q_ref, t, axis=0), "q": q_ref + 1e-4,
            "qd": np.gradient(q_ref, t, axis=0) * 1.01,
            "force": np.stack([-np.sin(phase), 0.2 * np.cos(phase), 0.1 + 0 * t], axis=1),
            "torque": 0.01 * np.stack([np.cos(phase), np.sin(phase), t], axis=1),
            "in_tissue": (t > 0.2) & (t < 0.7), "sigma_min": 0.1 + 0.01 * np.sin(phase),
            "reach_margin": 0.05 + 0 * t, "joint_limit_margin": 0.3 + 0.1 * np.cos(phase),
            "phase": np.ones(n, dtype=np.int8)}


REFUSAL = {"time_s": 0.6, "onset_s": 0.45, "label": "reach limit"}


def _pixels(path: Path) -> np.ndarray:
    with Image.open(path) as image:
        return np.asarray(image)


def test_worker_figures_equal_the_in_process_figures(tmp_path: Path) -> None:
    """With a refusal marked (write_outputs' test below has none)."""
    log, refusal = _log(), REFUSAL
    (tmp_path / "worker").mkdir()
    (tmp_path / "here").mkdir()
    figures = ("tracking_error.png", "joints.png")  # log axes; the refusal's own legend
    worker = OutputWorker([figures[:1], figures[1:]])  # the second drawn by a fork
    worker.submit(log, tmp_path / "worker", refusal, stride=PLOT_STRIDE)
    paths = worker.collect()
    worker.close()
    assert [p.name for p in paths] == list(figures)
    here = plot_execution(log, tmp_path / "here", refusal=refusal, figures=figures)
    for ours, theirs in zip(here, paths, strict=True):
        np.testing.assert_array_equal(_pixels(ours), _pixels(theirs))


def test_worker_draws_only_its_figures(tmp_path: Path) -> None:
    worker = OutputWorker([("joints.png", "force.png")])
    worker.submit(_log(), tmp_path, None, stride=PLOT_STRIDE)
    paths = worker.collect()
    assert [p.name for p in paths] == ["joints.png", "force.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["force.png", "joints.png"]


def test_an_exception_in_the_worker_is_raised_in_the_parent(tmp_path: Path) -> None:
    log = _log()
    del log["pose_cmd"]  # the tracking errors need it
    worker = OutputWorker([("joints.png",), ("tracking_error.png",)])
    worker.submit(log, tmp_path, None, stride=PLOT_STRIDE)
    with pytest.raises(KeyError, match="pose_cmd") as caught:
        worker.collect()
    assert any("in the figure worker" in note for note in caught.value.__notes__)
    worker.close()
    assert not worker._process.is_alive()


def test_an_unused_worker_is_stopped_and_collect_needs_a_submit() -> None:
    worker = OutputWorker([PLOT_FILES[:2], PLOT_FILES[2:]])
    with pytest.raises(RuntimeError, match="before submit"):
        worker.collect()
    worker.close()
    assert not worker._process.is_alive()
    assert worker._process.exitcode is not None


def test_write_outputs_with_a_worker_writes_what_it_writes_without(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The same files, in the same order, with the same pixels; the figures no worker
    draws and the strip (stubbed here: no renderer needed) drawn by the parent."""
    strips: list[Path] = []

    def fake_strip(log, report, out_dir):  # type: ignore[no-untyped-def]
        path = Path(out_dir) / "keyframes.png"
        Image.fromarray(np.zeros((4, 4, 3), np.uint8)).save(path)
        strips.append(path)
        return [path]

    monkeypatch.setattr(cutctl.render.keyframes, "keyframes_output", fake_strip)
    result = SimpleNamespace(log=_log(), report={"status": "ok"})
    without = write_outputs(result, tmp_path / "without")  # type: ignore[arg-type]
    worker = OutputWorker([("blade_pose.png",), ("margins.png",)])
    with_worker = write_outputs(result, tmp_path / "with",  # type: ignore[arg-type]
                                workers=[worker])
    assert [p.name for p in with_worker] == [p.name for p in without]
    assert len(strips) == 2
    assert not worker._process.is_alive()
    for ours, theirs in zip(without, with_worker, strict=True):
        if ours.suffix == ".png":
            np.testing.assert_array_equal(_pixels(ours), _pixels(theirs))


@pytest.mark.parametrize("groups", [(PLOT_FILES[:2], PLOT_FILES[2:]),
                                    ((), PLOT_FILES)])
def test_closing_before_collect_stops_every_process_and_leaves_nothing(
        tmp_path: Path, groups: tuple[tuple[str, ...], ...]) -> None:
    """A run that fails or is interrupted after it asked for the figures (close without
    collect): the child and the process it forked stop before close returns, and no figure
    or temporary file is written into the folder afterwards; also when the child has
    drawn its own group and only waits for its fork (the second case: none vs all five)."""
    import os
    import time

    worker = OutputWorker(list(groups))  # the second group: a fork of the child
    worker.submit(_log(), tmp_path, None, stride=PLOT_STRIDE)
    time.sleep(1.2)  # both warm (~0.6 s) and drawing by now
    child = worker._process.pid
    worker.close()
    assert child is not None
    with pytest.raises(ProcessLookupError):
        os.kill(child, 0)
    left = sorted(p.name for p in tmp_path.iterdir())
    time.sleep(3.0)  # a process left running would have written by now (~1 s a group)
    assert sorted(p.name for p in tmp_path.iterdir()) == left
    assert not [name for name in left if "tmp" in name]

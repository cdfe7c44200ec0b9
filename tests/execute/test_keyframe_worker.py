"""The keyframe strip rendered by a forked worker prepared ahead: the same pixels as
in-process, the run's scene always, no OpenGL a warning, errors raised again in the
parent, and nothing left running or written after a close.

The in-process reference strips are drawn in a forked helper: a process that has made
an OpenGL context cannot fork a working renderer (cutctl.execute.keyframe_worker
.gl_driver_loaded), and these tests fork workers from this one (after tests that
rendered here, the workers and helpers are spawned)."""

from __future__ import annotations

import multiprocessing
import os
import time
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from PIL import Image

import cutctl.render.keyframes
import cutctl.render.renderer
import cutctl.report.plots
from cutctl.errors import RenderError
from cutctl.execute.keyframe_worker import KeyframeWorker, gl_driver_loaded
from cutctl.execute.outputs import write_outputs
from cutctl.files import atomic_path
from cutctl.render.keyframes import scene_geometry
from cutctl.render.replay import replay_from_log
from cutctl.robot.config import load_scene_config
from tests.report.helpers import synthetic_log


def _log(n: int = 900) -> dict[str, np.ndarray]:
    """A synthetic log about the scene's home pose (tests.report.helpers)."""
    return synthetic_log(n, q_centre=load_scene_config().q_home)


def _pixels(path: Path) -> np.ndarray:
    with Image.open(path) as image:
        return np.asarray(image)


def _in_a_fork(function: Any, *args: Any) -> None:
    """Run ``function(*args)`` in a forked process (its OpenGL stays there); spawned if
    this one has made a context already (tests run after tests/render, say)."""
    method = "spawn" if gl_driver_loaded() else "fork"
    process = multiprocessing.get_context(method).Process(target=function, args=args)
    process.start()
    process.join()
    assert process.exitcode == 0


def _section(config: Any) -> dict[str, Any]:
    """report.json's ``scene`` for a placement (cutctl.execute.pipeline's)."""
    return {"file": config.source, "phantom_position_m": config.phantom_position.tolist(),
            "phantom_yaw_deg": float(np.degrees(config.phantom_yaw)),
            "phantom_yaw_rad": float(config.phantom_yaw)}


YAWED = replace(load_scene_config(), phantom_yaw=float(np.radians(-24.0)))  # an ulp moves


def test_the_prepared_placement_is_the_one_the_replay_reads_back() -> None:
    """The worker prepares the run's scene, the one the strip of the run's replay is
    drawn in (else it would rebuild): report.json records the yaw in radians, exactly;
    through its degrees alone (a report of an older run) this yaw moves by an ulp."""
    replay = replay_from_log(_log(), {"scene": _section(YAWED)}, path="log")
    assert scene_geometry(replay.scene_config) == scene_geometry(YAWED)
    old = {k: v for k, v in _section(YAWED).items() if k != "phantom_yaw_rad"}
    older = replay_from_log(_log(), {"scene": old}, path="log")
    assert scene_geometry(older.scene_config) != scene_geometry(YAWED)
    assert np.allclose(scene_geometry(older.scene_config), scene_geometry(YAWED),
                       rtol=0, atol=1e-15)


@pytest.mark.parametrize(("prepared", "recorded"), [
    (YAWED, YAWED),  # the usual case: the run's scene, its yaw through report.json's degrees
    (replace(load_scene_config(), phantom_position=np.array([0.45, 0.1, 0.05])), None),
])
def test_the_strip_equals_the_in_process_strip_of_the_runs_scene(
        tmp_path: Path, prepared: Any, recorded: Any) -> None:
    """Second case: the worker prepared another placement than the replay's (it must
    rebuild: the strip shows the run's scene, not the prepared one)."""
    report = {"status": "ok"} if recorded is None else {"scene": _section(recorded)}
    replay = replay_from_log(_log(), report, path="log")
    worker = KeyframeWorker(prepared)
    worker.submit(replay, tmp_path / "worker.png")
    answer = worker.collect()
    worker.close()
    assert answer.result == tmp_path / "worker.png" and answer.ahead_seconds > 0
    _in_a_fork(cutctl.render.keyframes.write_keyframes, replay, tmp_path / "here.png")
    np.testing.assert_array_equal(_pixels(answer.result), _pixels(tmp_path / "here.png"))
    if recorded is None:  # the prepared scene's strip would differ: the test can fail
        _in_a_fork(cutctl.render.keyframes.write_keyframes,
                   replace(replay, scene_config=prepared), tmp_path / "other.png")
        assert not np.array_equal(_pixels(answer.result), _pixels(tmp_path / "other.png"))


def test_write_outputs_with_a_worker_writes_what_it_writes_without(
        tmp_path: Path) -> None:
    """The same files in the same order, the same strip, and both timings recorded."""
    result = SimpleNamespace(log=_log(), report={"status": "ok"})
    worker = KeyframeWorker(load_scene_config())
    with_worker = write_outputs(result, tmp_path / "with",  # type: ignore[arg-type]
                                keyframes=worker)
    assert not worker.process.is_alive()
    stages = result.report["timing"]["stages"]
    assert stages["keyframes_s"] > 0 and stages["keyframes_ahead_s"] > 0
    _in_a_fork(write_outputs, result, tmp_path / "without")
    without = sorted((tmp_path / "without").iterdir())
    assert sorted(with_worker) == sorted(p.parent.parent / "with" / p.name for p in without)
    assert [p.name for p in with_worker][-2:] == ["keyframes.png", "report.json"]
    for ours in without:
        if ours.suffix == ".png":
            np.testing.assert_array_equal(_pixels(ours), _pixels(tmp_path / "with" / ours.name))


def test_no_gl_in_the_child_is_one_warning_and_no_strip(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    def no_gl(width: int, height: int) -> None:
        raise RenderError("no OpenGL context for rendering (egl: none; osmesa: none)")

    monkeypatch.setattr(cutctl.render.renderer, "make_gl_context", no_gl)  # before the fork
    monkeypatch.setattr(cutctl.report.plots, "plot_execution", lambda *a, **k: [])  # speed
    worker = KeyframeWorker(load_scene_config(), start_method="fork")
    result = SimpleNamespace(log=_log(), report={"status": "ok"})
    written = write_outputs(result, tmp_path, keyframes=worker)  # type: ignore[arg-type]
    assert [p.name for p in written] == ["log.npz", "report.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.npz", "report.json"]
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["cutctl: warning: no keyframe strip: no OpenGL context for rendering "
                   "(egl: none; osmesa: none)"]
    assert "keyframes_s" not in result.report.get("timing", {}).get("stages", {})
    assert not worker.process.is_alive()


def _no_renderer(config: Any) -> None:
    return None


def test_an_exception_in_the_worker_is_raised_in_the_parent(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(replay: Any, path: Path, renderer: Any = None) -> float:
        raise KeyError("pose_cmd")

    monkeypatch.setattr(cutctl.render.keyframes, "prepare_renderer", _no_renderer)
    monkeypatch.setattr(cutctl.render.keyframes, "write_keyframes", broken)
    worker = KeyframeWorker(load_scene_config(), start_method="fork")
    worker.submit(replay_from_log(_log(), {}), tmp_path / "k.png")
    with pytest.raises(KeyError, match="pose_cmd") as caught:
        worker.collect()
    assert any("in the keyframe worker" in note for note in caught.value.__notes__)
    worker.close()
    assert not worker.process.is_alive()


def test_a_dying_worker_is_a_render_error(tmp_path: Path,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    """A child that dies (a driver crash) is the caller's one-line no-strip warning, as
    no OpenGL is, not an exception that would stop the run's outputs."""
    def dies(replay: Any, path: Path, renderer: Any = None) -> float:
        os._exit(3)

    monkeypatch.setattr(cutctl.render.keyframes, "prepare_renderer", _no_renderer)
    monkeypatch.setattr(cutctl.render.keyframes, "write_keyframes", dies)
    worker = KeyframeWorker(load_scene_config(), start_method="fork")
    worker.submit(replay_from_log(_log(), {}), tmp_path / "k.png")
    with pytest.raises(RenderError, match="exit code 3"):
        worker.collect()
    worker.close()
    assert list(tmp_path.iterdir()) == []


def test_outputs_survive_dying_workers(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    """Both workers die: the log, the figures (drawn here instead) and report.json are
    written, a strip of an earlier run is removed, and each death is one warning line."""
    import cutctl.execute.figure_worker
    from cutctl.execute.figure_worker import FigureWorker
    from cutctl.report.plots import PLOT_FILES

    def dies(*args: Any, **kwargs: Any) -> Any:
        os._exit(3)

    monkeypatch.setattr(cutctl.render.keyframes, "prepare_renderer", _no_renderer)
    monkeypatch.setattr(cutctl.render.keyframes, "write_keyframes", dies)
    monkeypatch.setattr(cutctl.execute.figure_worker, "_draw", dies)
    (tmp_path / "keyframes.png").write_bytes(b"an earlier run's")
    keyframes = KeyframeWorker(load_scene_config(), start_method="fork")
    figures = FigureWorker()
    result = SimpleNamespace(log=_log(), report={"status": "ok"})
    write_outputs(result, tmp_path, keyframes=keyframes,  # type: ignore[arg-type]
                  figures=figures)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["log.npz", "report.json", *PLOT_FILES])
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all("exit code 3" in line for line in err)
    assert not keyframes.process.is_alive() and not any(p.is_alive() for p in figures.processes)


def test_an_unused_worker_is_stopped_and_collect_needs_a_submit() -> None:
    worker = KeyframeWorker(load_scene_config())
    with pytest.raises(RuntimeError, match="collect before submit"):
        worker.collect()
    worker.close()
    assert not worker.process.is_alive()
    assert worker.process.exitcode is not None


def test_closing_before_collect_stops_the_child_and_leaves_nothing(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A run that fails or is interrupted after it asked for the strip (close without
    collect): the child stops before close returns, its strip abandoned through its
    atomic write (a child killed outright would leave the temporary file), and nothing
    is written into the folder afterwards."""
    def slow(replay: Any, path: Path, renderer: Any = None) -> float:
        with atomic_path(path) as tmp:
            tmp.write_bytes(b"half a strip")
            time.sleep(3.0)
        return 3.0

    monkeypatch.setattr(cutctl.render.keyframes, "prepare_renderer", _no_renderer)
    monkeypatch.setattr(cutctl.render.keyframes, "write_keyframes", slow)
    worker = KeyframeWorker(load_scene_config(), start_method="fork")
    worker.submit(replay_from_log(_log(), {}), tmp_path / "keyframes.png")
    deadline = time.monotonic() + 20.0
    # Until the child is inside the write (its bytes there: before them, atomic_path
    # has made the file but not yet entered the try that removes it).
    while (not any(p.stat().st_size for p in tmp_path.iterdir())
           and time.monotonic() < deadline):
        time.sleep(0.02)
    assert list(tmp_path.iterdir()), "the child never started writing"
    child = worker.process.pid
    worker.close()
    assert child is not None
    with pytest.raises(ProcessLookupError):
        os.kill(child, 0)
    assert list(tmp_path.iterdir()) == []
    time.sleep(3.5)  # a child left running would have written by now
    assert list(tmp_path.iterdir()) == []


def test_execute_closes_the_worker_on_bad_input_after_the_fork(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """--out is checked after the worker is forked (plots on); then a Ctrl-C in the
    execution: no process left, nothing written (--out made, as checked writable)."""
    from cutctl.cli import main
    from cutctl.paths import TRAJECTORIES_DIR

    started: list[KeyframeWorker] = []
    original = KeyframeWorker.__init__

    def counted(self: KeyframeWorker, *args: Any, **kwargs: Any) -> None:
        original(self, *args, **kwargs)
        started.append(self)

    monkeypatch.setattr(KeyframeWorker, "__init__", counted)
    blocker = tmp_path / "file"
    blocker.write_text("")
    example = str(TRAJECTORIES_DIR / "example.npz")
    assert main(["execute", example, "--out", str(blocker), "--quiet"]) == 2
    import cutctl.execute.pipeline

    def interrupted(*args: Any, **kwargs: Any) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(cutctl.execute.pipeline, "execute_trajectory", interrupted)
    assert main(["execute", example, "--out", str(tmp_path / "run"), "--quiet"]) == 130
    assert len(started) == 2 and not any(w.process.is_alive() for w in started)
    assert multiprocessing.active_children() == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "run"]
    assert list((tmp_path / "run").iterdir()) == []  # made writable, then nothing


def test_a_strip_that_never_comes_is_a_render_error(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """No answer within the timeout: the child is stopped and the caller gets the
    RenderError it turns into its one warning line (no strip, the run goes on)."""
    import cutctl.execute.worker
    from cutctl.errors import RenderError

    def hangs(replay: Any, path: Path, renderer: Any = None) -> float:
        time.sleep(60.0)
        return 60.0

    monkeypatch.setattr(cutctl.render.keyframes, "prepare_renderer", _no_renderer)
    monkeypatch.setattr(cutctl.render.keyframes, "write_keyframes", hangs)
    monkeypatch.setattr(cutctl.execute.worker, "ANSWER_TIMEOUT_S", 1.0)
    worker = KeyframeWorker(load_scene_config(), start_method="fork")
    worker.submit(replay_from_log(_log(), {}), tmp_path / "k.png")
    with pytest.raises(RenderError, match="did not answer within 1 s"):
        worker.collect()
    assert not worker.process.is_alive() and list(tmp_path.iterdir()) == []


def test_a_worker_killed_mid_write_leaves_no_temporary(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A strip worker stopped while it wrote (its temporary, named as atomic_path names
    it, left behind; no answer): write_outputs warns, writes no strip and removes the
    temporary."""
    monkeypatch.setattr(cutctl.report.plots, "plot_execution", lambda *a, **k: [])  # speed

    class KilledMidWrite:
        def submit(self, replay: Any, path: Path) -> None:
            (path.parent / f".{path.name}.k9x2ab7q.tmp{path.suffix}").write_bytes(b"half")

        def collect(self) -> None:
            raise RenderError("the keyframe worker did not answer within 60 s and was "
                              "stopped")

        def close(self) -> None:
            pass

    result = SimpleNamespace(log=_log(), report={"status": "ok"})
    write_outputs(result, tmp_path, keyframes=KilledMidWrite())  # type: ignore[arg-type]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.npz", "report.json"]

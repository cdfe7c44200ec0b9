"""Rendering a run: MP4 frames, kerf, keyframes, refusals, and physics untouched by visuals."""

from __future__ import annotations

import dataclasses
import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from cutctl.cli import main
from cutctl.errors import InputError, RenderError
from cutctl.execute.outputs import write_outputs
from cutctl.execute.pipeline import ExecuteOptions, ExecutionResult, execute_trajectory
from cutctl.files import save_npz_atomic
from cutctl.paths import TRAJECTORIES_DIR
from cutctl.render.hud import frame_overlay
from cutctl.render.kerf import kerf_path, segment_boxes
from cutctl.render.keyframes import KEYFRAMES_FILE, keyframe_samples
from cutctl.render.renderer import RunRenderer
from cutctl.render.replay import Replay, load_replay
from cutctl.render.video import parse_fps, parse_size
from cutctl.robot.scene import build_scene
from cutctl.trajectory import Trajectory, load_trajectory

CUT_S = 1.0  # [s] of the example's cut kept: a short run with tissue contact


def _short_trajectory() -> Trajectory:
    trajectory = load_trajectory(TRAJECTORIES_DIR / "example.npz")
    n = int(np.searchsorted(trajectory.t, CUT_S))
    return dataclasses.replace(trajectory, t=trajectory.t[:n],
                               position=trajectory.position[:n],
                               quaternion=trajectory.quaternion[:n])


@pytest.fixture(scope="module")
def short_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[ExecutionResult, Path]:
    """A short simulated excision written as an execute output (with its keyframes)."""
    result = execute_trajectory(_short_trajectory(), ExecuteOptions())
    assert result.ok
    out = tmp_path_factory.mktemp("run")
    write_outputs(result, out)
    return result, out


def _kerf_pixels(frame: np.ndarray) -> int:
    """Pixels of the kerf's dark red (the skin, steel, arrow and floor are not)."""
    rgb = frame.astype(int)
    return int(np.sum((rgb[..., 0] - rgb[..., 1] > 50) & (rgb[..., 1] < 70)
                      & (rgb[..., 0] > 50)))


def _changed_pixels(frame: np.ndarray, reference: np.ndarray, threshold: int = 40) -> int:
    """Pixels whose luminance differs by more than ``threshold`` (H.264 noise is below)."""
    weights = np.array([0.299, 0.587, 0.114])
    return int(np.sum(np.abs(frame.astype(float) @ weights - reference.astype(float) @ weights)
                      > threshold))


def test_physics_log_is_identical_with_and_without_visual_geoms(
        short_run: tuple[ExecutionResult, Path]) -> None:
    plain, _ = short_run
    visual_scene = build_scene(visual=True)
    assert build_scene().model.ngeom == 0 and visual_scene.model.ngeom > 15
    dressed = execute_trajectory(_short_trajectory(), ExecuteOptions(), scene=visual_scene)
    assert dressed.ok and plain.log["in_tissue"].any()
    assert sorted(dressed.log) == sorted(plain.log)
    for key, value in plain.log.items():
        assert np.array_equal(value, dressed.log[key]), key


def test_visual_geoms_add_no_mass_and_no_contacts() -> None:
    plain, dressed = build_scene().model, build_scene(visual=True).model
    for field in ("body_mass", "body_inertia", "body_ipos", "body_iquat", "dof_armature",
                  "dof_damping", "jnt_range", "actuator_ctrlrange"):
        assert np.array_equal(getattr(plain, field), getattr(dressed, field)), field
    assert plain.nbody == dressed.nbody and plain.nsensor == dressed.nsensor
    assert not np.any(dressed.geom_contype) and not np.any(dressed.geom_conaffinity)
    assert {dressed.camera(i).name for i in range(dressed.ncam)} == {"overview", "blade", "top"}
    assert dressed.nmesh >= 11  # 8 links, hand, finger, the No. 10 blade


def test_render_video_frames_size_motion_and_kerf(short_run: tuple[ExecutionResult, Path],
                                                  tmp_path: Path) -> None:
    import imageio_ffmpeg

    _, run_dir = short_run
    replay = load_replay(run_dir)
    output = tmp_path / "cut.mp4"
    fps, (width, height) = 6.0, (480, 360)
    assert main(["render", str(run_dir), "-o", str(output), "--fps", "6", "--size",
                 "480x360", "--camera", "blade", "--quiet"]) == 0
    reader = imageio_ffmpeg.read_frames(str(output))
    meta = next(reader)
    assert tuple(meta["size"]) == (width, height)
    frames = [np.frombuffer(f, dtype=np.uint8).reshape(height, width, 3) for f in reader]
    assert len(frames) == round(replay.duration * fps)
    samples = replay.frame_samples(fps)
    assert np.mean(np.abs(frames[0].astype(int) - frames[len(frames) // 2])) > 1.0
    # The kerf: each decoded frame against the same frame rendered without the kerf.
    first_in = int(np.argmax(replay.in_tissue))
    last_in = len(replay.t) - 1 - int(np.argmax(replay.in_tissue[::-1]))
    before = [k for k, i in enumerate(samples) if i < first_in]
    after = [k for k, i in enumerate(samples) if i > last_in]
    assert before and after
    kerf = kerf_path(replay.pose[:, :3], replay.in_tissue)
    scene = build_scene(config=replay.scene_config, visual=True)
    with RunRenderer(width, height, "blade", scene=scene) as renderer:
        def without_kerf(k: int) -> np.ndarray:
            overlay = frame_overlay(replay, int(samples[k]), kerf, renderer, "blade")
            return renderer.render(replay.q[samples[k]],
                                   dataclasses.replace(overlay, kerf_lines=[])).copy()

        assert _changed_pixels(frames[before[-1]], without_kerf(before[-1])) <= 3
        assert _changed_pixels(frames[after[0]], without_kerf(after[0])) >= 15
        assert _changed_pixels(frames[-1], without_kerf(len(frames) - 1)) >= 15


def test_keyframe_strip_in_execute_outputs(short_run: tuple[ExecutionResult, Path],
                                           tmp_path: Path) -> None:
    from PIL import Image

    result, run_dir = short_run
    strip = np.asarray(Image.open(run_dir / KEYFRAMES_FILE).convert("RGB"))
    assert strip.shape[1] == 5 * (strip.shape[1] // 5) and strip.shape[1] > strip.shape[0]
    tiles = np.split(strip, 5, axis=1)
    assert _kerf_pixels(tiles[0]) < _kerf_pixels(tiles[-1])  # entry: none; exit: the cut
    assert np.std(tiles[2]) > 10.0  # a picture, not a blank tile
    assert "keyframes_s" in json.loads((run_dir / "report.json").read_text())["timing"][
        "stages"]
    write_outputs(result, tmp_path, plots=False)
    assert not (tmp_path / KEYFRAMES_FILE).exists()


def test_keyframes_without_the_sky_texture_are_the_same_pixels(
        short_run: tuple[ExecutionResult, Path]) -> None:
    """The strip's scene leaves out the sky's texture (keyframes.SKYBOX): the blade
    close-up shows no sky, so the strip is the same with it."""
    from cutctl.render import keyframes

    _, run_dir = short_run
    replay = load_replay(run_dir)
    assert keyframes.SKYBOX is False
    with_sky = build_scene(config=replay.scene_config, visual=True, skybox=True)
    without = build_scene(config=replay.scene_config, visual=True, skybox=False)
    assert with_sky.model.ntex == without.model.ntex + 1
    np.testing.assert_array_equal(keyframes.render_keyframes(replay, scene=with_sky),
                                  keyframes.render_keyframes(replay, scene=without))


@pytest.mark.parametrize("args, fragment", [
    (["--size", "12x"], "--size"), (["--size", "641x480"], "--size"),
    (["--size", "abc"], "--size"), (["--fps", "0"], "--fps"), (["--fps", "-3"], "--fps"),
    (["--fps", "nan"], "--fps"), (["--fps", "x"], "--fps"),
])
def test_bad_size_or_fps_is_refused_nothing_written(short_run: tuple[ExecutionResult, Path],
                                                    tmp_path: Path, args: list[str],
                                                    fragment: str,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    _, run_dir = short_run
    output = tmp_path / "out.mp4"
    assert main(["render", str(run_dir), "-o", str(output), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and fragment in err[0]
    assert list(tmp_path.iterdir()) == []


def test_unwritable_output_is_refused_before_rendering(short_run: tuple[ExecutionResult, Path],
                                                       tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    _, run_dir = short_run
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["render", str(run_dir), "-o", str(blocker / "sub" / "x.mp4")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "-o" in err[0] and "cannot write there" in err[0]
    assert sorted(tmp_path.iterdir()) == [blocker]


@pytest.mark.parametrize("content", [None, b"not a zip archive"])
def test_missing_or_unreadable_log_is_refused(tmp_path: Path, content: bytes | None,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    if content is not None:
        (run_dir / "log.npz").write_bytes(content)
    before = sorted(run_dir.iterdir())
    assert main(["render", str(run_dir)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "log.npz" in err[0]
    assert sorted(run_dir.iterdir()) == before


def test_no_gl_is_one_line_and_nothing_written(short_run: tuple[ExecutionResult, Path],
                                               tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    import cutctl.render.renderer as renderer

    def no_gl(width: int, height: int) -> None:
        raise RenderError("no OpenGL context for rendering (egl: none; osmesa: none)")

    monkeypatch.setattr(renderer, "make_gl_context", no_gl)
    import cutctl.report.plots

    monkeypatch.setattr(cutctl.report.plots, "plot_execution", lambda *a, **k: [])  # speed
    result, run_dir = short_run
    assert main(["render", str(run_dir), "-o", str(tmp_path / "x.mp4")]) == 2
    assert "OpenGL" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
    out = tmp_path / "run"
    write_outputs(result, out)  # the keyframes are skipped, everything else written
    assert (out / "log.npz").is_file() and (out / "report.json").is_file()
    assert not (out / KEYFRAMES_FILE).exists()


def test_view_without_display_exits_2_with_a_hint(short_run: tuple[ExecutionResult, Path],
                                                  monkeypatch: pytest.MonkeyPatch,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", str(short_run[1])]) == 2
    assert "cutctl render" in capsys.readouterr().err



def _replay(in_tissue: np.ndarray, position: np.ndarray | None = None) -> Replay:
    m = len(in_tissue)
    pose = np.zeros((m, 7))
    pose[:, 3] = 1.0
    if position is not None:
        pose[:, :3] = position
    t = np.arange(m, dtype=np.float64) * 1e-3  # [s] at 1 kHz
    return Replay(t=t, q=np.zeros((m, 7)), pose=pose, pose_cmd=None, force=None,
                  in_tissue=in_tissue, phase=np.full(m, 3), rho=None, seed=None, measured=True)


def test_keyframes_are_entry_mid_arcs_transfer_exit() -> None:
    in_tissue = np.zeros(1000, dtype=bool)
    in_tissue[100:400] = True
    in_tissue[600:901] = True
    in_tissue[950:960] = True  # too short to be a cut
    moments = dict(keyframe_samples(_replay(in_tissue)))
    assert moments == {"entry": 100, "mid-arc 1": 249, "transfer": 500, "mid-arc 2": 750,
                       "exit": 900}


def test_kerf_grows_with_the_blade_and_follows_its_path() -> None:
    rng = np.random.default_rng(3)
    m = 600
    position = np.cumsum(rng.normal(0.0, 2e-4, size=(m, 3)), axis=0)
    in_tissue = np.zeros(m, dtype=bool)
    in_tissue[50:250] = True
    in_tissue[300:550] = True
    kerf = kerf_path(position, in_tissue)
    lengths = [sum(len(line) for line in kerf.polylines_at(i)) for i in range(m)]
    assert lengths[49] == 0 and lengths[-1] > 0
    assert all(b >= a - 1 for a, b in itertools.pairwise(lengths))
    for line in kerf.polylines_at(m - 1):
        assert np.all(line[:, 2] == 0.0)  # on the surface
        inside = position[in_tissue, :2]
        gap = np.min(np.linalg.norm(line[:, None, :2] - inside[None], axis=2), axis=1)
        assert np.all(gap < 1e-12)  # every kerf point is a point of the blade's path


def test_segment_boxes_span_their_segments() -> None:
    rng = np.random.default_rng(7)
    points = rng.normal(0.0, 0.01, size=(20, 3))
    half_width = 4e-4
    centres, rotations, sizes = segment_boxes(points, half_width, 1e-4)
    for k in range(len(centres)):
        rotation = rotations[k].reshape(3, 3)
        assert np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-12)
        assert np.isclose(np.linalg.det(rotation), 1.0)
        reach = (sizes[k, 0] - half_width) * rotation[:, 0]
        assert np.allclose(centres[k] - reach, points[k]) and np.allclose(
            centres[k] + reach, points[k + 1])


def test_size_and_fps_parsing() -> None:
    assert parse_size("1280x720") == (1280, 720) and parse_size(" 64X48 ") == (64, 48)
    assert parse_fps("29.97") == pytest.approx(29.97)
    for bad in ("1280", "1280x", "0x0", "1281x720", "99999x720"):
        with pytest.raises(InputError, match="--size"):
            parse_size(bad)
    for bad_fps in ("inf", "1e9", ""):
        with pytest.raises(InputError, match="--fps"):
            parse_fps(bad_fps)


def test_view_clock_pauses_jumps_and_clamps(monkeypatch: pytest.MonkeyPatch) -> None:
    import cutctl.render.view as view

    now = [100.0]
    monkeypatch.setattr(view.time, "perf_counter", lambda: now[0])
    clock = view._Clock(0.0, 10.0, speed=2.0)
    now[0] += 1.0
    assert clock.now() == pytest.approx(2.0)  # twice real time
    clock.key(view.KEY_SPACE)  # pause
    now[0] += 5.0
    assert clock.now() == pytest.approx(2.0)
    clock.key(view.KEY_RIGHT)  # scrub while paused
    assert clock.now() == pytest.approx(3.0)
    clock.key(view.KEY_SPACE)  # resume
    now[0] += 1.0
    assert clock.now() == pytest.approx(5.0)
    for _ in range(10):
        clock.key(view.KEY_LEFT)
    assert clock.now() == pytest.approx(0.0)  # clamped at the start
    now[0] += 100.0
    assert clock.now() == pytest.approx(10.0)  # and at the end


def test_gl_backend_order_egl_then_osmesa_only_if_present(
        monkeypatch: pytest.MonkeyPatch) -> None:
    import cutctl.render.gl as gl

    present = {"EGL", "OSMesa"}
    monkeypatch.setattr(gl.ctypes.util, "find_library",
                        lambda name: f"lib{name}.so" if name in present else None)
    for name in ("DISPLAY", "WAYLAND_DISPLAY", "MUJOCO_GL"):
        monkeypatch.delenv(name, raising=False)
    assert gl.backend_order() == ["egl", "osmesa"]
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    assert gl.backend_order() == ["osmesa", "egl"]
    monkeypatch.delenv("MUJOCO_GL")
    present.discard("EGL")
    assert gl.backend_order() == ["osmesa"]
    present.clear()
    with pytest.raises(RenderError, match="no OpenGL context") as error:
        gl.make_gl_context(16, 16)
    assert "\n" not in str(error.value)


def test_force_arrow_is_the_blade_force_in_the_world() -> None:
    import mujoco

    from cutctl.render.renderer import ARROW_M_PER_N, ARROW_SURFACE_LIFT_M, add_force_arrow

    scene = build_scene(visual=True)
    data = mujoco.MjData(scene.model)
    vscene = mujoco.MjvScene(scene.model, maxgeom=10)
    rng = np.random.default_rng(5)
    for _ in range(5):
        data.qpos[:7] = np.array([0.0, -0.4, 0.0, -2.3, 0.0, 1.9, 0.785]) + rng.normal(0, 0.1, 7)
        mujoco.mj_kinematics(scene.model, data)
        force = rng.normal(0.0, 3.0, 3)  # [N], blade frame
        vscene.ngeom = 0
        assert add_force_arrow(vscene, scene, data, force)
        geom = vscene.geoms[0]
        rotation = data.site_xmat[scene.blade_site_id].reshape(3, 3)
        expected = rotation @ force
        assert np.allclose(geom.mat.reshape(3, 3)[:, 2], expected / np.linalg.norm(expected),
                           atol=1e-5)
        assert geom.size[2] == pytest.approx(ARROW_M_PER_N * np.linalg.norm(force), rel=1e-5)
        tip = data.site_xpos[scene.blade_site_id]
        surface = scene.config.phantom_position[2] + ARROW_SURFACE_LIFT_M
        assert np.allclose(geom.pos[:2], tip[:2], atol=1e-6)
        assert geom.pos[2] == pytest.approx(max(tip[2], surface), abs=1e-6)
    vscene.ngeom = 0
    assert not add_force_arrow(vscene, scene, data, np.zeros(3)) and vscene.ngeom == 0


def test_refused_run_replays_its_reference(short_run: tuple[ExecutionResult, Path],
                                           tmp_path: Path) -> None:
    import imageio_ffmpeg

    result, _ = short_run
    run_dir = tmp_path / "refused"
    run_dir.mkdir()
    ik_keys = ("t", "q_ref", "qd_ref", "pose_cmd", "pose_ik", "phase")
    save_npz_atomic(run_dir / "log.npz", {k: result.log[k] for k in ik_keys})
    replay = load_replay(run_dir)
    assert not replay.measured and np.array_equal(replay.q, result.log["q_ref"])
    output = tmp_path / "refused.mp4"
    assert main(["render", str(run_dir), "-o", str(output), "--fps", "2", "--size", "64x48",
                 "--quiet"]) == 0
    reader = imageio_ffmpeg.read_frames(str(output))
    next(reader)
    assert sum(1 for _ in reader) == round(replay.duration * 2)


def test_execute_video_without_gl_exits_2_before_running(tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch,
                                                         capsys: pytest.CaptureFixture[str]
                                                         ) -> None:
    import cutctl.render.gl as gl

    def no_gl(width: int, height: int) -> None:
        raise RenderError("no OpenGL context for rendering (egl: none)")

    monkeypatch.setattr(gl, "make_gl_context", no_gl)
    out = tmp_path / "run"
    code = main(["execute", str(TRAJECTORIES_DIR / "example.npz"), "--out", str(out),
                 "--video", "--quiet"])
    assert code == 2 and "OpenGL" in capsys.readouterr().err
    assert not out.exists()  # refused before --out is created

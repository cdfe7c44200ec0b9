#!/usr/bin/env python3
"""Benchmark of rendering (issue 11's figures): video speed and size, keyframes, physics.

Prints (no assertions; the machine is shared, so the load average is printed beside
every figure, and a one-box MuJoCo scene with default settings (shadows on) is timed
in the same process as the reference of what this machine's software OpenGL does at
that moment):

1. offscreen frame cost [ms/frame, median wall and CPU incl. llvmpipe's threads] of
   the bare reference scene and of the render model (robot, scalpel, phantom, kerf,
   force arrow, HUD) at 1280x720 and 640x480, from the overview and blade cameras,
   and their ratio to the reference;
2. ``cutctl render`` of a run directory (default: a fresh execute of the shipped
   example) at 1280x720, 30 fps: frames, wall time, real-time factor (log time /
   wall time; >= 1 is the target), CPU of rendering and of ffmpeg (children), size
   of the MP4 [MB] (target < 10 MB);
3. the keyframe strip of the same run: wall time [s] (it is on by default in every
   execute output) against the execute's own wall time;
4. the physics: the example executed with the plain scene and with the visual scene
   (in turn, ``--repeats`` times): the logs compared bit for bit, and the loop's wall
   time per tick and mj_step's share (report ``timing.loop_us_per_tick``) of each;
5. the settings the render model chose: the 1280x720 overview frame cost with the key
   light's shadows and with 4x MSAA against neither, and ffmpeg's CPU per frame with
   x264 ``veryfast`` against ``ultrafast`` (the same 60 rendered frames encoded twice).

Usage: MUJOCO_GL=egl python tools/render_bench.py [--run DIR] [--repeats 2]
       [--skip frames,video,keyframes,physics,settings]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np


def _load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load {one:.2f} {five:.2f} {fifteen:.2f}"


def _bare_scene_ms(width: int, height: int, frames: int = 20) -> tuple[float, float]:
    import mujoco

    from cutctl.render.gl import make_gl_context

    xml = (f'<mujoco><visual><global offwidth="{width}" offheight="{height}"/>'
           '<quality offsamples="0"/></visual><worldbody><light pos="0 0 2"/>'
           '<geom type="box" size=".1 .1 .1" pos="0 0 .1"/></worldbody></mujoco>')
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    context, _ = make_gl_context(width, height)
    mjr = mujoco.MjrContext(model, 150)
    mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, mjr)
    scene = mujoco.MjvScene(model, maxgeom=100)
    camera, option = mujoco.MjvCamera(), mujoco.MjvOption()
    mujoco.mjv_defaultFreeCamera(model, camera)
    rect = mujoco.MjrRect(0, 0, width, height)
    pixels = np.empty((height, width, 3), dtype=np.uint8)
    walls, cpu0 = [], time.process_time()
    for _ in range(frames):
        start = time.perf_counter()
        mujoco.mjv_updateScene(model, data, option, None, camera,
                               mujoco.mjtCatBit.mjCAT_ALL, scene)
        mujoco.mjr_render(rect, scene, mjr)
        mujoco.mjr_readPixels(pixels, None, rect, mjr)
        walls.append(time.perf_counter() - start)
    cpu = (time.process_time() - cpu0) / frames
    mjr.free()
    context.free()
    return statistics.median(walls) * 1e3, cpu * 1e3


def _scene_ms(replay, width: int, height: int, camera: str,  # type: ignore[no-untyped-def]
              frames: int = 20, shadows: bool = False, msaa: int = 0) -> tuple[float, float]:
    from cutctl.render.hud import frame_overlay
    from cutctl.render.kerf import kerf_path
    from cutctl.render.renderer import RunRenderer
    from cutctl.robot.scene import build_scene

    kerf = kerf_path(replay.pose[:, :3], replay.in_tissue)
    samples = np.linspace(0, len(replay.t) - 1, frames).astype(int)
    scene = build_scene(visual=True)
    scene.model.vis.quality.offsamples = msaa  # read when the MjrContext is made
    with RunRenderer(width, height, camera, scene=scene, shadows=shadows) as renderer:
        renderer.render(replay.q[0])
        walls, cpu0 = [], time.process_time()
        for index in samples:
            start = time.perf_counter()
            renderer.render(replay.q[index],
                            frame_overlay(replay, int(index), kerf, renderer, camera))
            walls.append(time.perf_counter() - start)
        cpu = (time.process_time() - cpu0) / frames
    return statistics.median(walls) * 1e3, cpu * 1e3


def frames_section(replay) -> None:  # type: ignore[no-untyped-def]
    print("1. offscreen frame cost [ms/frame: median wall, CPU]")
    for width, height in ((1280, 720), (640, 480)):
        bare_wall, bare_cpu = _bare_scene_ms(width, height)
        print(f"   {width}x{height} default-settings one-box scene: wall {bare_wall:6.1f}  CPU "
              f"{bare_cpu:6.1f}   ({_load()})")
        for camera in ("overview", "blade"):
            wall, cpu = _scene_ms(replay, width, height, camera)
            print(f"   {width}x{height} {camera:8s} render model: wall {wall:6.1f}  CPU "
                  f"{cpu:6.1f}  ratio to bare (wall) {wall / bare_wall:4.2f}   ({_load()})")


def video_section(run_dir: Path, out_dir: Path) -> None:
    from cutctl.render.replay import load_replay
    from cutctl.render.video import render_video

    print("2. cutctl render, 1280x720, 30 fps, overview camera")
    replay = load_replay(run_dir)
    children0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu0 = time.process_time()
    stats = render_video(replay, out_dir / "bench.mp4")
    cpu = time.process_time() - cpu0
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    ffmpeg_cpu = (children.ru_utime + children.ru_stime
                  - children0.ru_utime - children0.ru_stime)
    print(f"   {stats.frames} frames, {stats.duration_s:.2f} s of log: wall {stats.wall_s:.1f} s,"
          f" real-time factor {stats.realtime_factor:.2f} (target >= 1), "
          f"{stats.render_ms_per_frame:.1f} ms/frame GL; CPU render "
          f"{cpu / stats.frames * 1e3:.1f} ms/frame, ffmpeg {ffmpeg_cpu / stats.frames * 1e3:.1f}"
          f" ms/frame; MP4 {stats.bytes / 1e6:.2f} MB (target < 10 MB)   ({_load()})")


def keyframes_section(run_dir: Path, out_dir: Path) -> None:
    import json

    from cutctl.render.keyframes import write_keyframes
    from cutctl.render.replay import load_replay

    replay = load_replay(run_dir)
    seconds = write_keyframes(replay, out_dir / "keyframes.png")
    report = json.loads((run_dir / "report.json").read_text())
    execute_s = report.get("timing", {}).get("command_wall_s")
    print(f"3. keyframe strip: {seconds:.2f} s"
          + (f" (the execute itself: {execute_s:.1f} s)" if execute_s else "")
          + f"   ({_load()})")


def physics_section(repeats: int) -> None:
    from cutctl.execute.pipeline import ExecuteOptions, execute_trajectory
    from cutctl.paths import TRAJECTORIES_DIR
    from cutctl.robot.scene import build_scene
    from cutctl.trajectory import load_trajectory

    print("4. physics with the plain scene vs the visual scene (same example, in turn)")
    trajectory = load_trajectory(TRAJECTORIES_DIR / "example.npz")
    scenes = {"plain": build_scene(), "visual": build_scene(visual=True)}
    print(f"   geoms: plain {scenes['plain'].model.ngeom}, visual "
          f"{scenes['visual'].model.ngeom} (meshes {scenes['visual'].model.nmesh})")
    logs: dict[str, dict[str, np.ndarray]] = {}
    per_tick: dict[str, list[float]] = {"plain": [], "visual": []}
    step: dict[str, list[float]] = {"plain": [], "visual": []}
    for _ in range(repeats):
        for name, scene in scenes.items():
            result = execute_trajectory(trajectory, ExecuteOptions(), scene=scene)
            timing = result.report["timing"]
            per_tick[name].append(timing["wall_s"] / len(result.log["t"]) * 1e6)
            step[name].append(timing.get("loop_us_per_tick", {}).get("mj_step", float("nan")))
            logs[name] = result.log
    identical = all(np.array_equal(logs["plain"][k], logs["visual"][k]) for k in logs["plain"])
    for name in scenes:
        print(f"   {name:6s}: loop {statistics.median(per_tick[name]):6.1f} us/tick, mj_step "
              f"{statistics.median(step[name]):5.2f} us/tick (median of {repeats})")
    ratio = statistics.median(per_tick["visual"]) / statistics.median(per_tick["plain"])
    print(f"   loop ratio visual/plain {ratio:.3f}; logs bit-identical: {identical}   "
          f"({_load()})")


def _ffmpeg_cpu_ms(frames: list[np.ndarray], preset: str) -> float:
    """ffmpeg's CPU per frame [ms] (children rusage) encoding ``frames`` with ``preset``."""
    import imageio_ffmpeg

    from cutctl.render.video import X264_CRF

    height, width = frames[0].shape[:2]
    with tempfile.TemporaryDirectory() as tmp:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        writer = imageio_ffmpeg.write_frames(
            str(Path(tmp) / "x.mp4"), (width, height), fps=30, codec="libx264",
            pix_fmt_in="rgb24", pix_fmt_out="yuv420p", macro_block_size=2,
            ffmpeg_log_level="error", output_params=["-preset", preset, "-crf", str(X264_CRF)])
        writer.send(None)
        for frame in frames:
            writer.send(frame)
        writer.close()
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    return cpu / len(frames) * 1e3


def settings_section(replay) -> None:  # type: ignore[no-untyped-def]
    from cutctl.render.hud import frame_overlay
    from cutctl.render.kerf import kerf_path
    from cutctl.render.renderer import RunRenderer
    from cutctl.render.video import X264_PRESET

    print("5. render settings, 1280x720 overview [ms/frame: median wall, CPU]")
    plain_wall, plain_cpu = _scene_ms(replay, 1280, 720, "overview")
    for name, options in (("shadows", {"shadows": True}), ("4x MSAA", {"msaa": 4})):
        wall, cpu = _scene_ms(replay, 1280, 720, "overview", **options)
        print(f"   {name:8s}: wall {wall:6.1f}  CPU {cpu:6.1f}  vs none {plain_wall:6.1f} "
              f"{plain_cpu:6.1f}: ratio (wall) {wall / plain_wall:4.2f}   ({_load()})")
    kerf = kerf_path(replay.pose[:, :3], replay.in_tissue)
    with RunRenderer(1280, 720, "overview") as renderer:
        frames = [np.ascontiguousarray(renderer.render(
            replay.q[i], frame_overlay(replay, int(i), kerf, renderer, "overview")))
            for i in np.linspace(0, len(replay.t) - 1, 60).astype(int)]
    fast = _ffmpeg_cpu_ms(frames, X264_PRESET)
    slow = _ffmpeg_cpu_ms(frames, "veryfast")
    print(f"   x264 CPU: {X264_PRESET} {fast:.1f} ms/frame, veryfast {slow:.1f} ms/frame: "
          f"ratio {fast / slow:.2f}   ({_load()})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, default=None, help="a run directory to render")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--skip", default="", help="comma-separated sections to skip")
    args = parser.parse_args()
    skip = set(filter(None, args.skip.split(",")))
    with tempfile.TemporaryDirectory() as tmp:
        out_dir = Path(tmp)
        run_dir = args.run
        if run_dir is None:
            from cutctl.cli import main as cutctl

            run_dir = out_dir / "run"
            cutctl(["execute", "trajectories/example.npz", "--out", str(run_dir), "--quiet"])
        from cutctl.render.replay import load_replay

        print(f"run {run_dir}   ({_load()}, {os.cpu_count()} CPUs)")
        if "frames" not in skip:
            frames_section(load_replay(run_dir))
        if "video" not in skip:
            video_section(run_dir, out_dir)
        if "keyframes" not in skip:
            keyframes_section(run_dir, out_dir)
        if "physics" not in skip:
            physics_section(args.repeats)
        if "settings" not in skip:
            settings_section(load_replay(run_dir))


if __name__ == "__main__":
    main()

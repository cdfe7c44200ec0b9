"""``cutctl render RUN_DIR`` (an MP4 of a run) and ``cutctl view RUN_DIR`` (a live replay)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cutctl.errors import InputError

DEFAULT_VIDEO_NAME = "excision.mp4"


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``render`` and ``view`` sub-commands."""
    from cutctl.robot.scene_visual import CAMERA_NAMES

    parser = subparsers.add_parser(
        "render", help="render an execution (log.npz) to an MP4 video",
        description="Replay RUN_DIR/log.npz at video rate (one frame per 1/fps of log "
                    "time, the robot at the logged joint angles) and write an H.264 MP4: "
                    "robot, scalpel, phantom, the kerf as the blade opens it, the measured "
                    "force as an arrow at the blade, and a HUD (time, phase, rho and seed, "
                    "|F|, tracking error). Headless: EGL, else OSMesa.")
    parser.add_argument("run_dir", type=Path, metavar="RUN_DIR",
                        help="an execute output directory (log.npz, report.json)")
    parser.add_argument("-o", "--output", type=Path, default=None, metavar="FILE.mp4",
                        help=f"output video (default: RUN_DIR/{DEFAULT_VIDEO_NAME})")
    parser.add_argument("--fps", default="30", help="frames per second of log time (30)")
    parser.add_argument("--size", default="1280x720", metavar="WxH",
                        help="frame size in pixels, even numbers (1280x720)")
    parser.add_argument("--camera", default="overview", choices=CAMERA_NAMES,
                        help="named camera of the scene (overview)")
    parser.add_argument("--quiet", action="store_true", help="no summary line")
    parser.set_defaults(func=run_render)

    viewer = subparsers.add_parser(
        "view", help="replay an execution in the interactive MuJoCo viewer",
        description="Replay RUN_DIR/log.npz in real time in MuJoCo's passive viewer, with "
                    "the kerf and force arrow (space: pause; left/right arrows: step 1 s "
                    "back/forward; close the window to quit). Needs a display; headless, "
                    "use `cutctl render`.")
    viewer.add_argument("run_dir", type=Path, metavar="RUN_DIR")
    viewer.add_argument("--speed", type=float, default=1.0,
                        help="replay speed relative to real time (1)")
    viewer.add_argument("--loop", action="store_true", help="start again at the end")
    viewer.set_defaults(func=run_view)


def run_render(args: argparse.Namespace) -> int:
    """Handler of ``cutctl render``; every input is checked before anything is written."""
    from cutctl.render.replay import load_replay
    from cutctl.render.video import parse_fps, parse_size

    size = parse_size(args.size)
    fps = parse_fps(args.fps)
    output = args.output if args.output is not None else args.run_dir / DEFAULT_VIDEO_NAME
    if output.suffix.lower() != ".mp4":
        raise InputError(f"-o {output}: the output must be an .mp4 file")
    if output.exists() and output.is_dir():
        raise InputError(f"-o {output}: is a directory")
    replay = load_replay(args.run_dir)
    from cutctl.files import require_writable_dir
    from cutctl.render.video import render_video

    require_writable_dir(output.parent, f"-o {output}")  # fails now, before any rendering

    stats = render_video(replay, output, fps=fps, size=size, camera=args.camera)
    if not args.quiet:
        print(f"{output}: {stats.frames} frames, {stats.duration_s:.2f} s of log at {fps:g} "
              f"fps, {size[0]}x{size[1]}, {stats.bytes / 1e6:.2f} MB; rendered in "
              f"{stats.wall_s:.1f} s ({stats.realtime_factor:.2f}x real time, "
              f"{stats.render_ms_per_frame:.1f} ms/frame GL, {stats.backend})")
    return 0


def run_view(args: argparse.Namespace) -> int:
    """Handler of ``cutctl view``: needs a display (exit 2 with a hint otherwise)."""
    from cutctl.render.gl import has_display
    from cutctl.render.replay import load_replay

    if not args.speed > 0:
        raise InputError(f"--speed must be positive, got {args.speed:g}")
    replay = load_replay(args.run_dir)
    if not has_display():
        raise InputError("view needs a display (no DISPLAY or WAYLAND_DISPLAY here); "
                         f"use `cutctl render {args.run_dir}` to write a video instead")
    from cutctl.errors import RenderError
    from cutctl.render.view import display_reachable, view_replay

    if not display_reachable():  # the viewer would exit the process on its own
        raise RenderError("cannot open a window on this display (GLFW failed to start); use "
                          f"`cutctl render {args.run_dir}` to write a video instead")
    try:
        view_replay(replay, speed=args.speed, loop=args.loop)
    except (RuntimeError, OSError, ImportError) as exc:  # GLFW cannot open a window
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise RenderError(f"cannot open the viewer window ({reason}); use "
                          f"`cutctl render {args.run_dir}` to write a video instead") from exc
    print("viewer closed", file=sys.stderr)
    return 0


def require_gl() -> None:
    """Fail early (before a simulation) when no OpenGL context can be made here.

    Raises:
        RenderError: No EGL, OSMesa or display (exit 2, one line).
    """
    from cutctl.render.gl import make_gl_context

    context, _ = make_gl_context(16, 16)
    context.free()


def render_after_execute(out_dir: Path, quiet: bool = False) -> Path | None:
    """``execute --video``: render ``out_dir/excision.mp4`` with the defaults of ``render``.

    A failure to render prints one line on stderr and leaves the run's outputs as they
    are; returns the video's path, or None.
    """
    from cutctl.errors import CutctlError
    from cutctl.render.replay import load_replay
    from cutctl.render.video import render_video

    output = out_dir / DEFAULT_VIDEO_NAME
    try:
        stats = render_video(load_replay(out_dir), output)
    except CutctlError as exc:
        print(f"cutctl: warning: no video: {exc}", file=sys.stderr)
        return None
    if not quiet:
        print(f"video {output}: {stats.frames} frames, {stats.bytes / 1e6:.2f} MB, "
              f"{stats.realtime_factor:.2f}x real time")
    return output

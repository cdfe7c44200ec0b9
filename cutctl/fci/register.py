"""``cutctl register --robot HOST -o scene.toml``: the phantom's pose found by touch.

    cutctl register --robot HOST -o scene.toml [--mark A --mark B --mark C ... | --points N]
                    [--scene BASE] [--no-realtime] [--unattended]

The operator guides the blade tip (Desk's free-drive, or the pilot's buttons) to each
marked point in turn (:mod:`cutctl.fci.registration`: A the entry apex, B the far apex, C
the upper arc's vertex by default; ``--points 4`` adds D, the lower vertex; ``--mark`` names
them, or gives ``X,Y`` in mm). At each prompt, Enter captures (:mod:`cutctl.fci.capture`:
q averaged over 0.2 s at rest through cutctl's kinematics; a capture that moved is asked
again), ``q`` aborts and nothing is written. ``--unattended`` (scripts, simulators) prints
``register: ready for mark NAME`` on stderr and captures at each line read from stdin
(``q`` or the end of the input aborts; a capture that moved is refused).

The fit (rigid and level, residuals, tilt) and its refusals are those of
:func:`cutctl.fci.registration.register_points`. The scene written keeps the phantom's
size from ``--scene BASE`` (default ``robots/scene.toml``), puts the table under the
phantom's bottom face, and a home configuration solved for the new placement; its
``[registration]`` table holds the marks, the raw touched points (robot frame), the
design points (phantom frame), the residuals and the tilt. Written atomically; read
back by every ``--scene`` reader before it is reported.

Exit codes (DESIGN): 2 for what the operator gave (too few, collinear or mirrored marks,
a tilt or residual over its limit, a moving capture, an abort, a placement out of
reach): nothing is written and nothing moved; 3 when the robot cannot be reached or
stops answering (as every ``--robot`` command).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np

from cutctl.errors import InputError

ROBOT_MODELS = ("panda", "fr3")  # cutctl.robot.limits.ROBOT_MODELS
NAMED_ORDER = ("A", "B", "C", "D", "O")


def register(subparsers: Any) -> None:
    """Add the ``register`` sub-command."""
    parser = subparsers.add_parser(
        "register", help="find the phantom's pose by touching marked points with the blade",
        description="Touch the blade tip to 3 or more marks on the phantom (entry apex A, "
                    "far apex B, upper vertex C, ...), fit the phantom frame to them "
                    "(Kabsch, residual <= 1 mm, tilt <= 2 deg) and write a scene TOML.")
    parser.add_argument("--robot", metavar="HOST", required=True,
                        help="the Franka's FCI address (or a simulator's)")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="SCENE",
                        help="scene TOML to write (robots/scene.toml format)")
    parser.add_argument("--mark", action="append", default=None, metavar="NAME|X,Y",
                        help="a mark to touch, in order (repeat; default A B C): A the entry "
                             "apex (-22.5, 0) mm, B the far apex (+22.5, 0), C the upper "
                             "arc's vertex (0, +7.5), D the lower's (0, -7.5), O the centre, "
                             "or X,Y in mm on the phantom's surface")
    parser.add_argument("--points", type=int, default=None, metavar="N",
                        help="touch the first N of A B C D O (3..5) instead of --mark")
    parser.add_argument("--scene", type=Path, default=None, metavar="BASE",
                        help="scene whose phantom size the output keeps (default "
                             "robots/scene.toml)")
    parser.add_argument("--robot-model", choices=ROBOT_MODELS, default="panda",
                        help="recorded in the scene's [registration] (the kinematics are "
                             "the same)")
    parser.add_argument("--no-realtime", action="store_true",
                        help="let libfranka connect without real-time scheduling "
                             "(simulators)")
    parser.add_argument("--unattended", action="store_true",
                        help="no prompts: capture at each line read from stdin (scripts, "
                             "simulators)")
    parser.set_defaults(func=run_register)


def _marks(args: argparse.Namespace) -> tuple[list[str], np.ndarray]:
    from cutctl.fci.registration import DEFAULT_MARKS, parse_mark

    if args.points is not None and args.mark is not None:
        raise InputError("--points and --mark: give one of them")
    if args.points is not None:
        if not 3 <= args.points <= len(NAMED_ORDER):
            raise InputError(f"--points must be 3..{len(NAMED_ORDER)}, got {args.points} "
                             "(more: --mark X,Y)")
        texts = list(NAMED_ORDER[:args.points])
    else:
        texts = list(args.mark or DEFAULT_MARKS)
    parsed = [parse_mark(text) for text in texts]
    names = [name for name, _ in parsed]
    if len(set(names)) != len(names):
        raise InputError(f"--mark: a mark is named twice ({', '.join(names)})")
    if len(names) < 3:
        raise InputError(f"register needs at least 3 marks, got {len(names)}")
    return names, np.array([point for _, point in parsed])


def _describe(name: str, point: np.ndarray) -> str:
    from cutctl.fci.registration import MARK_DESCRIPTIONS

    where = f"x {point[0] * 1e3:+.1f} mm, y {point[1] * 1e3:+.1f} mm"
    return f"{name}: {MARK_DESCRIPTIONS.get(name, 'marked point')} at {where}"


Capture = Callable[[], Any]


def capture_marks(names: list[str], design: np.ndarray, capture: Capture,
                  unattended: bool, stdin: IO[str], stderr: IO[str]) -> list[Any]:
    """Prompt for each mark and capture it (module docstring).

    Args:
        names: Mark names, in touching order.
        design: (n, 3) their phantom-frame points [m] (for the prompt).
        capture: Takes one capture (:func:`cutctl.fci.capture.capture_tip` bound).
        unattended: Machine prompts and no retry of a moving capture.
        stdin: Where the operator's lines come from.
        stderr: Where the prompts go.

    Raises:
        InputError: aborted (``q`` or end of input), or, unattended, a moving capture.
    """
    captures: list[Any] = []
    for name, point in zip(names, design, strict=True):
        while True:
            if unattended:
                print(f"register: ready for mark {name}", file=stderr, flush=True)
            else:
                print(f"Touch the blade tip to mark {_describe(name, point)} and hold "
                      "still; Enter captures, q aborts: ", end="", file=stderr, flush=True)
            line = stdin.readline()
            if not line or line.strip().lower() == "q":
                raise InputError(f"register: aborted at mark {name}; nothing written")
            try:
                result = capture()
            except InputError as exc:  # the arm moved
                if unattended:
                    raise
                print(f"  {exc}; again.", file=stderr, flush=True)
                continue
            tip = result.tip * 1e3
            print(f"register: captured {name} at ({tip[0]:.2f}, {tip[1]:.2f}, {tip[2]:.2f}) "
                  f"mm ({result.samples} states, spread {result.spread * 1e3:.3f} mm)",
                  file=stderr, flush=True)
            captures.append(result)
            break
    return captures


def scene_text(base: Any, registration: Any, captures: list[Any], host: str,
               robot_model: str) -> tuple[str, Any]:
    """The scene TOML of a registration, and its :class:`SceneConfig`.

    Raises:
        ConfigError: the registered placement is impossible (base, reach) or no home
            reaches it.
    """
    from dataclasses import replace

    from cutctl.robot.reach import resolve_scene_config

    origin = registration.scene.origin
    config = replace(base.scene, phantom_position=origin.copy(),
                     phantom_yaw=float(registration.scene.yaw),
                     table_height=float(origin[2] - base.scene.phantom_size[2]),
                     q_home=np.full(7, np.nan), home_solved=True, source="registered scene")
    config = resolve_scene_config(base, config)

    def rows(points: np.ndarray) -> str:
        return "[" + ", ".join("[" + ", ".join(f"{v:.6f}" for v in p) + "]"
                               for p in points) + "]"

    summary = registration.to_json()
    text = (f"# Written by `cutctl register --robot {host}`: {len(captures)} touched marks, "
            f"rigid residual {summary['rigid']['residual_rms_mm']:.3f} mm RMS, level-scene "
            f"residual {summary['scene']['residual_rms_mm']:.3f} mm RMS, tilt "
            f"{summary['rigid']['tilt_deg']:.2f} deg (dropped: a scene turns about z only).\n"
            + config.to_toml()
            + "\n[registration]\n"
            + f"host = \"{host}\"\n"
            + f"robot_model = \"{robot_model}\"\n"
            + f"captured_utc = \"{time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}\"\n"
            + "marks = [" + ", ".join(f"\"{n}\"" for n in registration.names) + "]\n"
            + f"points_phantom = {rows(registration.design)}   # [m] design, phantom frame\n"
            + f"points_robot = {rows(registration.captured)}   # [m] touched tip, robot base\n"
            + "q = " + rows(np.array([c.q for c in captures])) + "   # [rad] mean q per mark\n"
            + f"residual_rms_mm = {summary['scene']['residual_rms_mm']:.4f}   # level scene\n"
            + f"rigid_residual_rms_mm = {summary['rigid']['residual_rms_mm']:.4f}\n"
            + f"tilt_deg = {summary['rigid']['tilt_deg']:.4f}\n")
    return text, config


def run_register(args: argparse.Namespace) -> int:
    """Handler of ``cutctl register``."""
    names, design = _marks(args)
    from cutctl.fci.registration import kabsch

    kabsch(design, design)  # a collinear design is refused before anything connects
    if not args.unattended and not sys.stdin.isatty():
        raise InputError("register: no terminal to prompt at: pass --unattended (captures "
                         "at each line read from stdin)")
    from cutctl.files import require_writable_dir

    output: Path = args.output
    if output.exists() and output.is_dir():
        raise InputError(f"-o {output}: is a directory")
    require_writable_dir(output.parent if str(output.parent) else Path("."), f"-o {output}")
    from cutctl.execute.check import load_placed_panda
    from cutctl.fci.capture import capture_tip
    from cutctl.fci.client import client_connector
    from cutctl.fci.registration import register_points

    client_connector(args.robot_model)  # its client installed, or one line naming the extra
    base = load_placed_panda(args.scene)

    def capture() -> Any:
        return capture_tip(args.robot, base, realtime=not args.no_realtime,
                           robot_model=args.robot_model)

    captures = capture_marks(names, design, capture, args.unattended, sys.stdin, sys.stderr)
    captured = np.array([c.tip for c in captures])
    registration = register_points(names, design, captured)
    text, config = scene_text(base, registration, captures, args.robot, args.robot_model)
    from cutctl.files import atomic_path
    from cutctl.robot.config import load_scene_config

    with atomic_path(output) as temporary:
        temporary.write_text(text)
        load_scene_config(temporary)  # what every --scene reader will see, before the rename
    summary = registration.to_json()
    print(f"wrote {output}: phantom at ({config.phantom_position[0]:.4f}, "
          f"{config.phantom_position[1]:.4f}, {config.phantom_position[2]:.4f}) m, yaw "
          f"{np.degrees(config.phantom_yaw):.2f} deg; residual "
          f"{summary['scene']['residual_rms_mm']:.3f} mm RMS (rigid "
          f"{summary['rigid']['residual_rms_mm']:.3f} mm), tilt "
          f"{summary['rigid']['tilt_deg']:.2f} deg")
    return 0

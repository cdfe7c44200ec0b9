"""``cutctl check TRAJ [--scene FILE] [--robot-model panda|fr3]``: a dry run before motion.

Everything ``execute`` does before motion: the plan (ruckig timing and the depth
checks), the differential IK, the IK tolerance, the reach margins and the Franka
limits (the Panda's, or the FR3's with ``--robot-model fr3``) of the joint reference,
exactly as
``execute`` makes them (:func:`cutctl.execute.pipeline.run_checks`, through
:func:`cutctl.api.check`), without simulating or moving anything. It writes report.json with
the sections ``execute`` writes up to that point (``plan``, ``ik``, ``limits``,
``margins``, ``scene``, and ``diagnosis`` when refused) and the same exit codes: 0 the
trajectory passes every check, 2 bad input, 3 refused. A refusal also writes the IK
log and its plots (as ``execute`` does); an accepted check writes the log and plots
only with ``--plots``, so that it stays a sub-second dry run before a long sweep or a
real robot.

Scenes: ``--scene FILE`` (also on ``execute``, ``bo``, ``sweep``) replaces
``robots/scene.toml``; :func:`load_placed_panda` reads, validates and places it (the dry
run needs no MuJoCo scene), :func:`load_scene_file` also builds its MuJoCo scene.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cutctl.errors import InputError

if TYPE_CHECKING:
    from cutctl.robot.panda import PandaModel
    from cutctl.robot.scene import Scene


IK_BACKENDS = ("pinocchio", "mink")  # cutctl.ik.BACKEND_NAMES (not imported: start-up time)


def _require_scene_file(path: Path | str | None) -> None:
    if path is not None and not Path(path).is_file():
        raise InputError(f"--scene {path}: no such file")


def load_placed_panda(path: Path | str | None) -> PandaModel:
    """The Pinocchio model placed by the scene file ``path`` (None: ``robots/scene.toml``);
    its ``scene`` is the run's placement. A file without ``[home] q`` gets a home solved
    by static IK for its placement.

    Raises:
        ConfigError: the file is missing or malformed (naming file and key), or the
            phantom goes through the robot's base or lies out of its reach.
    """
    from cutctl.robot.reach import load_panda_in_scene

    _require_scene_file(path)
    return load_panda_in_scene(path)


def load_scene_file(path: Path | str | None) -> tuple[PandaModel, Scene]:
    """The Pinocchio model (:func:`load_placed_panda`) and the MuJoCo scene placed by the
    scene file ``path``.

    Raises:
        ConfigError: as :func:`load_placed_panda`.
    """
    from cutctl.robot.scene import build_scene

    panda = load_placed_panda(path)
    return panda, build_scene(config=panda.scene)


def add_scene_argument(parser: argparse.ArgumentParser, help_text: str | None = None) -> None:
    """``--scene FILE`` (a robots/scene.toml replacement)."""
    parser.add_argument("--scene", type=Path, default=None, metavar="FILE",
                        help=help_text or "scene TOML in the robots/scene.toml format: the "
                             "phantom's position and yaw on the table (home solved when "
                             "absent; cutctl place writes one)")


def add_planning_arguments(parser: argparse.ArgumentParser) -> None:
    """``--ik``, ``--cut-speed``, ``--ik-tolerance-mm``: how ``execute`` and ``check`` plan."""
    parser.add_argument("--ik", choices=IK_BACKENDS, default="pinocchio",
                        help="differential IK backend (default: pinocchio)")
    parser.add_argument("--cut-speed", type=float, default=None, metavar="M_PER_S",
                        help="task limit on the blade speed during the cut [m/s]")
    parser.add_argument("--ik-tolerance-mm", type=float, default=1.0,
                        help="refuse if the IK blade error exceeds this [mm] (default 1)")


def planning_options(args: argparse.Namespace) -> dict[str, Any]:
    """The ``ExecuteOptions`` fields of :func:`add_planning_arguments`' flags, checked.

    Raises:
        InputError: a non-positive ``--cut-speed`` or ``--ik-tolerance-mm``.
    """
    from cutctl.motion import TaskLimits

    if args.cut_speed is not None and not args.cut_speed > 0:
        raise InputError(f"--cut-speed must be positive, got {args.cut_speed:g}")
    if not args.ik_tolerance_mm > 0:
        raise InputError(f"--ik-tolerance-mm must be positive, got {args.ik_tolerance_mm:g}")
    limits = TaskLimits()
    if args.cut_speed is not None:
        limits = dataclasses.replace(limits, cut_speed=args.cut_speed)
    return {"ik_backend": args.ik, "task_limits": limits,
            "ik_position_tolerance_m": args.ik_tolerance_mm * 1e-3}


def margins_summary(report: dict[str, Any]) -> str:
    """Lines on the reach margins and the diagnosis of a report, for the terminal."""
    lines = []
    margins = report.get("margins")
    if margins:
        sigma, reach = margins["manipulability_sigma_min_m"], margins["reach_margin_mm"]
        joint = margins["joint_limit_margin_rad"]
        lines.append(f"margins: sigma_min {sigma['min']:.4f} m/rad (t = {sigma['time_s']:.2f} s)"
                     f", reach {reach['min']:.1f} mm (t = {reach['time_s']:.2f} s), joint limit "
                     f"{joint['min']:.3f} rad (joint {joint['joint']}, t = "
                     f"{joint['time_s']:.2f} s); combined {margins['combined']['min']:.2f}")
    diagnosis = report.get("diagnosis")
    if diagnosis:
        lines.append(f"cause: {diagnosis['cause']} — {diagnosis['message']}")
    consequences = (report.get("limits") or {}).get("consequences")
    if consequences and consequences["violations"]:
        lines.append(f"consequences: {len(consequences['violations'])} limit(s) broken after "
                     f"the IK diverged at t = {consequences['after_s']:.3f} s (not causes)")
    return "\n".join(lines)


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``check`` sub-command."""
    parser = subparsers.add_parser(
        "check", help="dry run: plan, IK and every check made before motion",
        description="Plan the trajectory, track it with differential IK and make every check "
                    "execute makes before motion (IK tolerance, reach margins, Franka limits "
                    "of the joint reference), without simulating. Writes report.json (and "
                    "the IK log with plots when refused). Exit 0 ok, 2 bad input, 3 refused.")
    parser.add_argument("trajectory", type=Path, help="traj.npz (DESIGN.md format)")
    parser.add_argument("--out", type=Path, default=Path("check"),
                        help="output directory (default: check)")
    add_scene_argument(parser)
    add_planning_arguments(parser)
    parser.add_argument("--robot-model", choices=("panda", "fr3"), default="panda",
                        help="whose joint limits the checks use (default: panda; the FR3's "
                             "velocity limits depend on the joint position), as execute "
                             "--robot-model: check with the arm you will run on")
    parser.add_argument("--plots", action="store_true",
                        help="also write the IK log and plots when the check passes")
    parser.add_argument("--no-plots", action="store_true", help="never draw plots")
    from cutctl.plotting import add_figures_argument

    add_figures_argument(parser)
    parser.add_argument("--quiet", action="store_true", help="no summary")
    parser.set_defaults(func=run_check)


def run_check(args: argparse.Namespace) -> int:
    """Handler of ``cutctl check``: :func:`cutctl.api.check` with the flags; prints the
    summary and returns the exit code (0 ok, 3 refused)."""
    from cutctl.api import check

    result = check(args.trajectory, robot_model=args.robot_model, scene=args.scene,
                   out=args.out, plots=not args.no_plots, always_log=args.plots,
                   figures=args.figures,
                   **planning_options(args))
    if not args.quiet:
        from cutctl.report.summary import summarise_execution

        print(summarise_execution(result.report))
        extra = margins_summary(result.report)
        if extra:
            print(extra)
        print(f"check {'passed' if result.ok else 'refused'} in "
              f"{result.report['timing']['command_wall_s']:.2f} s; report in {args.out}/")
    return 0 if result.ok else 3

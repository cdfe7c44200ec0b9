"""``cutctl execute traj.npz --out DIR``: faithful execution (simulated or on a Franka)."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from cutctl.errors import InputError

TISSUE_KINDS = ("cutting", "viscoelastic", "none")
REALISM_NAMES = ("ideal", "lab")  # cutctl.sim.realism (not imported: start-up time)


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``execute`` sub-command."""
    parser = subparsers.add_parser(
        "execute", help="execute a blade trajectory (simulation, or a Franka with --robot)",
        description="Time the trajectory with ruckig, track it with differential IK, check "
                    "the Franka limits, simulate it in MuJoCo under torque control with the "
                    "blade in the tissue phantom (or run it on a Franka with --robot), and "
                    "write log.npz, report.json and plots.")
    parser.add_argument("trajectory", type=Path, help="traj.npz (DESIGN.md format)")
    parser.add_argument("--out", type=Path, default=Path("run"), help="output directory")
    from cutctl.execute.check import add_planning_arguments, add_scene_argument

    add_planning_arguments(parser)
    parser.add_argument("--tissue", choices=TISSUE_KINDS, default="cutting",
                        help="tissue model (default: cutting)")
    add_scene_argument(parser)
    parser.add_argument("--realism", choices=REALISM_NAMES, default="lab",
                        help="lab: identified Panda with friction, one tick of command delay, "
                             "noisy sensors (robots/realism.toml); ideal: the controller's "
                             "own model, no delay, no noise (default: lab)")
    parser.add_argument("--noise-seed", type=int, default=0, metavar="N",
                        help="seed of the lab sensors' noise and bias (default 0)")
    parser.add_argument("--tissue-config", type=Path, default=None, metavar="FILE",
                        help="tissue configuration in place of robots/tissue.toml (e.g. "
                             "written by cutctl calibrate)")
    parser.add_argument("--no-plots", action="store_true",
                        help="skip the PNG plots and the keyframe strip")
    parser.add_argument("--video", action="store_true",
                        help="also render DIR/excision.mp4 once the run ends (cutctl render)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    from cutctl.fci.cli import add_robot_arguments

    add_robot_arguments(parser)
    parser.set_defaults(func=run_execute)


def run_execute(args: argparse.Namespace) -> int:
    """Handler of ``cutctl execute``; returns the exit code (0 ok, 3 refused/failed)."""
    start = time.perf_counter()
    # mujoco binds an OpenGL platform when first imported (below) and, unless told, loads
    # GLFW for it; the simulation needs no GL, and the keyframe strip and --video make
    # their own context from the backend modules (cutctl.render.gl). A set MUJOCO_GL wins.
    os.environ.setdefault("MUJOCO_GL", "disable")
    from cutctl.fci.cli import check_robot_arguments

    check_robot_arguments(args)  # no terminal and no --yes: exit 2 before connecting
    from cutctl.trajectory import load_trajectory

    trajectory = load_trajectory(args.trajectory)
    # The strip's and the figures' children (keyframe_worker, figure_worker), forked
    # once the scene is read.
    keyframes = figures = None
    try:  # bad input or a refusal from here on: stop the children first
        if args.noise_seed < 0:
            raise InputError(f"--noise-seed must be non-negative, got {args.noise_seed}")
        if args.tissue_config is not None:  # refuse a bad file now (exit 2, naming the key)
            from cutctl.sim.tissue.config import load_tissue_config

            load_tissue_config(args.tissue_config)
        from cutctl.execute.check import (
            load_placed_panda,
            load_scene_file,
            margins_summary,
            planning_options,
        )

        planning = planning_options(args)

        # A bad scene file: exit 2, nothing written. On a robot no MuJoCo scene is built.
        scene = None
        if args.robot is None:
            panda, scene = load_scene_file(args.scene)
        else:
            panda = load_placed_panda(args.scene)
        if scene is not None and not args.no_plots:  # on a robot, no CPU beside the FCI
            from cutctl.execute.figure_worker import FigureWorker
            from cutctl.execute.keyframe_worker import KeyframeWorker

            keyframes = KeyframeWorker(scene.config)  # no GL context here before the fork
            figures = FigureWorker()
        if args.out.exists() and not args.out.is_dir():
            raise InputError(f"--out {args.out}: exists and is not a directory")
        from cutctl.files import require_writable_dir

        require_writable_dir(args.out, f"--out {args.out}")  # fail now, not after the simulation
        if args.video:  # no OpenGL here: exit 2 now, not after the simulation
            from cutctl.render.command import require_gl

            require_gl()

        from cutctl.execute.outputs import write_outputs
        from cutctl.execute.pipeline import ExecuteOptions, execute_trajectory
        from cutctl.report.summary import summarise_execution

        options = ExecuteOptions(**planning, tissue=args.tissue,
                                 progress=not args.quiet and sys.stderr.isatty(),
                                 realism=args.realism, noise_seed=args.noise_seed,
                                 tissue_config=(None if args.tissue_config is None
                                                else str(args.tissue_config)),
                                 robot_model=args.robot_model)
        executor = None
        if args.robot is not None:  # a Franka over the FCI instead of the simulation
            from cutctl.fci.cli import make_robot_executor

            # The robot's law has its own gains (cutctl.fci.control: a delay margin for
            # the FCI), not the simulation's.
            executor, panda = make_robot_executor(args, panda)
        result = execute_trajectory(trajectory, options, panda=panda, scene=scene,
                                    placement=panda.scene, executor=executor)
        result.report["trajectory"]["path"] = str(args.trajectory)
    except BaseException:
        for worker in (figures, keyframes):
            if worker is not None:
                worker.close()
        raise
    plots_start = time.perf_counter()
    write_outputs(result, args.out, plots=not args.no_plots, keyframes=keyframes,
                  figures=figures)
    total = time.perf_counter() - start
    timing = result.report.setdefault("timing", {})
    timing.setdefault("stages", {})["outputs_s"] = time.perf_counter() - plots_start
    timing["command_wall_s"] = total
    if "sim_s" in timing:
        timing["total_realtime_factor"] = timing["sim_s"] / total
    # Rewrite the report with the command's own wall time (atomic, so still never partial).
    from cutctl.files import save_json_atomic

    save_json_atomic(args.out / "report.json", result.report)
    if args.video and "q_ref" in result.log:
        from cutctl.render.command import render_after_execute

        render_after_execute(args.out, quiet=args.quiet)
    if not args.quiet:
        print(summarise_execution(result.report))
        margins = margins_summary(result.report)
        if margins:
            print(margins)
        print(f"outputs in {args.out}/")
    return 0 if result.ok else 3

"""``cutctl execute traj.npz --out DIR``: faithful execution (simulated or on a Franka)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from cutctl.execute.executor import Executor
    from cutctl.execute.pipeline import ExecuteOptions
    from cutctl.robot.panda import PandaModel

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
                        help="skip the figures and the keyframe strip")
    from cutctl.plotting import add_figures_argument

    add_figures_argument(parser)
    parser.add_argument("--video", action="store_true",
                        help="also render DIR/excision.mp4 once the run ends (cutctl render)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    from cutctl.fci.cli import add_robot_arguments

    add_robot_arguments(parser)
    parser.set_defaults(func=run_execute)


def run_execute(args: argparse.Namespace) -> int:
    """Handler of ``cutctl execute``: :func:`cutctl.api.execute` with the flags; prints the
    summary and returns the exit code (0 ok, 3 refused/failed)."""
    from cutctl.fci.cli import check_robot_arguments

    check_robot_arguments(args)  # no terminal and no --yes: exit 2 before connecting
    from cutctl.api import RobotFactory, execute
    from cutctl.execute.check import margins_summary, planning_options

    robot: RobotFactory | None = None
    if args.robot is not None:  # a Franka over the FCI instead of the simulation
        from cutctl.fci.cli import make_robot_executor

        def robot(panda: PandaModel, options: ExecuteOptions) -> tuple[Executor, PandaModel]:
            # The robot's law has its own gains (cutctl.fci.control: a delay margin for
            # the FCI), not the simulation's.
            return make_robot_executor(args, panda)

    run = execute(args.trajectory, args.out, realism=args.realism, scene=args.scene,
                  plots=not args.no_plots, figures=args.figures, video=args.video,
                  quiet=args.quiet, robot=robot,
                  tissue=args.tissue, noise_seed=args.noise_seed,
                  tissue_config=(None if args.tissue_config is None
                                 else str(args.tissue_config)),
                  robot_model=args.robot_model, **planning_options(args))
    if not args.quiet:
        from cutctl.report.summary import summarise_execution

        print(summarise_execution(run.report))
        margins = margins_summary(run.report)
        if margins:
            print(margins)
        print(f"outputs in {args.out}/")
    return 0 if run.ok else 3

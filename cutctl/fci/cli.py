"""The ``--robot`` flags of ``cutctl execute`` and the executor they build.

``--robot HOST`` runs the checked excision on a Franka over the FCI instead of the
simulation; ``--robot-model panda|fr3`` chooses the limits every check uses,
``--control position|torque`` the control mode, ``--yes`` confirms motion without the
prompt and ``--no-realtime`` lets libfranka run without real-time scheduling
(simulators, non-RT kernels). Without ``--yes`` the operator must type ``yes`` at a
terminal; without a terminal the command is refused (exit 2) before connecting.
Heavy imports happen inside the functions (command-line start-up time).
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING, Any

from cutctl.errors import InputError

if TYPE_CHECKING:
    from cutctl.fci.executor import FciExecutor
    from cutctl.robot.panda import PandaModel

ROBOT_MODELS = ("panda", "fr3")  # cutctl.robot.limits.ROBOT_MODELS (not imported: start-up)
CONTROL_MODES = ("position", "torque")  # cutctl.fci.executor.CONTROL_MODES


def add_robot_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--robot``, ``--robot-model``, ``--control``, ``--yes``, ``--no-realtime``."""
    group = parser.add_argument_group(
        "real robot", "run on a Franka over the FCI (pip install -e \".[robot]\"); README "
                      "\"On a real robot\"")
    group.add_argument("--robot", metavar="HOST", default=None,
                       help="execute on the Franka at HOST (its FCI address) instead of "
                            "simulating")
    group.add_argument("--robot-model", choices=ROBOT_MODELS, default="panda",
                       help="whose joint limits every check uses (default: panda)")
    group.add_argument("--control", choices=CONTROL_MODES, default="position",
                       help="position: q_ref to the robot's joint impedance; torque: "
                            "cutctl's joint impedance law (default: position)")
    group.add_argument("--yes", action="store_true",
                       help="confirm robot motion without the interactive prompt")
    group.add_argument("--no-realtime", action="store_true",
                       help="let libfranka run without real-time scheduling (simulators, "
                            "kernels without PREEMPT_RT)")
    # Tests only (tests/fci against franka-sim): a command that breaks a velocity limit.
    group.add_argument("--test-break-velocity-limit", action="store_true",
                       help=argparse.SUPPRESS)


def check_robot_arguments(args: argparse.Namespace, stdin: Any = None) -> None:
    """Refuse, before anything connects, what cannot be confirmed or run.

    Raises:
        InputError: robot flags without ``--robot``; no ``--yes`` and no terminal to ask
            at; pylibfranka missing (exit 2).
    """
    if args.robot is None:
        if args.yes or args.no_realtime or args.control != "position":
            raise InputError("--yes, --no-realtime and --control apply to a robot run: "
                             "give --robot HOST")
        return
    stdin = sys.stdin if stdin is None else stdin
    if not args.yes and not stdin.isatty():
        raise InputError("--robot: robot motion needs confirmation, and there is no "
                         "terminal to ask at: pass --yes (emergency stop in hand, "
                         "workspace clear)")
    from cutctl.fci.connection import import_pylibfranka

    import_pylibfranka()


def prompt_confirmation(summary: str) -> bool:
    """Print ``summary`` and ask the operator to type ``yes``."""
    print(summary, file=sys.stderr)
    try:
        answer = input("Type 'yes' to move the robot: ")
    except EOFError:
        return False
    return answer.strip().lower() == "yes"


def make_robot_executor(args: argparse.Namespace, panda: PandaModel | None,
                        bandwidth_hz: float | None = None,
                        damping_ratio: float | None = None) -> tuple[FciExecutor, PandaModel]:
    """The ``fci`` executor for ``args`` and the model with the chosen limits.

    Args:
        args: Parsed flags (``--robot`` given).
        panda: The model placed by the scene (None: the default scene).
        bandwidth_hz: Torque-mode bandwidth (None: the simulation's default).
        damping_ratio: Torque-mode damping ratio (None: the simulation's default).
    """
    from dataclasses import replace

    from cutctl.fci.control import ImpedanceLawGains
    from cutctl.fci.executor import FciExecutor, FciSettings
    from cutctl.robot.limits import joint_limits_for
    from cutctl.robot.panda import load_panda_model

    panda = panda or load_panda_model()
    panda = replace(panda, limits=joint_limits_for(args.robot_model))
    gains = ImpedanceLawGains()
    gains = replace(gains, bandwidth_hz=bandwidth_hz or gains.bandwidth_hz,
                    damping_ratio=damping_ratio or gains.damping_ratio)
    breaking = getattr(args, "test_break_velocity_limit", False)  # tests only
    settings = FciSettings(control=args.control, realtime=not args.no_realtime, gains=gains,
                           break_velocity_limit=breaking)
    confirm = None if args.yes else prompt_confirmation
    return FciExecutor(args.robot, panda, settings, confirm), panda

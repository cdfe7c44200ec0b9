"""The ``--robot`` flags of ``cutctl execute`` and the executor they build.

``--robot HOST`` runs the checked excision on a Franka over the FCI instead of the
simulation; ``--robot-model panda|fr3`` chooses the limits every check uses and the
FCI client (:mod:`cutctl.fci.client`: panda-python for a Panda, pylibfranka for an FR3),
``--control position|torque`` the control mode, ``--yes`` confirms motion without the
prompt and ``--no-realtime`` lets libfranka run without real-time scheduling
(simulators, non-RT kernels). Without ``--yes`` the operator must type ``yes`` at a
terminal; without a terminal the command is refused (exit 2) before connecting.
``--ft SPEC`` names the force source (:mod:`cutctl.ft.spec`: ``netft:HOST[:PORT][,cpf=N,
cpt=N]``, ``bota:CONFIG.json``, ``franka``, the default: the robot's coarse estimate) and
``--ft-calibration FILE`` the tool load and sensor mounting ``cutctl ft-calibrate`` wrote.
Heavy imports happen inside the functions (command-line start-up time).
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING, Any

from cutctl.errors import InputError

if TYPE_CHECKING:
    from cutctl.fci.executor import FciExecutor
    from cutctl.ft.setup import ForceSetup
    from cutctl.robot.panda import PandaModel

ROBOT_MODELS = ("panda", "fr3")  # cutctl.robot.limits.ROBOT_MODELS (not imported: start-up)
CONTROL_MODES = ("position", "torque")  # cutctl.fci.executor.CONTROL_MODES
PRECHECK_TIMEOUT_S = 1.0  # [s] the generation check's probe (the executor's own waits 3 s)


def add_robot_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--robot``, ``--robot-model``, ``--control``, ``--yes``, ``--no-realtime``."""
    group = parser.add_argument_group(
        "real robot", "run on a Franka over the FCI: a Panda/FER through panda-python "
                      "(pip install -e \".[panda]\"), an FR3 through pylibfranka (pip "
                      "install -e \".[robot]\"); README \"On a real robot\"")
    group.add_argument("--robot", metavar="HOST", default=None,
                       help="execute on the Franka at HOST (its FCI address) instead of "
                            "simulating")
    group.add_argument("--robot-model", choices=ROBOT_MODELS, default="panda",
                       help="the robot: whose joint limits every check uses and which "
                            "FCI client drives it (panda: panda-python, libfranka 0.9.2; "
                            "fr3: pylibfranka; default: panda)")
    group.add_argument("--control", choices=CONTROL_MODES, default="position",
                       help="position: q_ref to the robot's joint impedance; torque: "
                            "cutctl's joint impedance law (default: position)")
    group.add_argument("--yes", action="store_true",
                       help="confirm robot motion without the interactive prompt")
    group.add_argument("--no-realtime", action="store_true",
                       help="let libfranka run without real-time scheduling (simulators, "
                            "kernels without PREEMPT_RT)")
    group.add_argument("--ft", metavar="SPEC", default=None,
                       help="force source: netft:HOST[:PORT][,cpf=N,cpt=N] (ATI Net F/T), "
                            "bota:CONFIG.json (Bota Systems), franka (the robot's own "
                            "estimate, coarse; the default) (pip install -e \".[ft]\")")
    group.add_argument("--ft-calibration", metavar="FILE", default=None,
                       help="the tool's mass, centre of mass and the sensor's mounting from "
                            "cutctl ft-calibrate (default: the tare at the hover pose only)")
    # Tests only (tests/fci against franka-sim): a command that breaks a velocity limit.
    group.add_argument("--test-break-velocity-limit", action="store_true",
                       help=argparse.SUPPRESS)


def force_setup(args: argparse.Namespace) -> ForceSetup | None:
    """The ``--ft``/``--ft-calibration`` of ``args`` (None: neither given).

    Raises:
        InputError: a malformed SPEC, a calibration without a sensor, a bad file (exit 2).
    """
    spec_text = getattr(args, "ft", None)
    calibration = getattr(args, "ft_calibration", None)
    if spec_text is None:
        if calibration is not None:
            raise InputError("--ft-calibration applies to a force sensor: give --ft SPEC")
        return None
    from pathlib import Path

    from cutctl.ft.setup import ForceSetup
    from cutctl.ft.spec import parse_ft_spec
    from cutctl.ft.toolload import load_ft_calibration

    spec = parse_ft_spec(spec_text)
    if calibration is None:
        return ForceSetup(spec)
    if spec.coarse:
        raise InputError("--ft-calibration applies to a force sensor, not --ft franka")
    load, mount = load_ft_calibration(calibration)
    return ForceSetup(spec, load, mount, Path(calibration))


def check_robot_arguments(args: argparse.Namespace, stdin: Any = None) -> None:
    """Refuse, before the run plans anything, what cannot be confirmed or run.

    Raises:
        InputError: robot flags without ``--robot``; the model's client missing
            (panda-python for ``panda``, pylibfranka for ``fr3``); a robot of the other
            generation (:func:`check_robot_generation`); no ``--yes`` and no terminal to
            ask at (exit 2).
    """
    if args.robot is None:
        if args.yes or args.no_realtime or args.control != "position":
            raise InputError("--yes, --no-realtime and --control apply to a robot run: "
                             "give --robot HOST")
        if getattr(args, "ft", None) or getattr(args, "ft_calibration", None):
            raise InputError("--ft and --ft-calibration apply to a robot run: give --robot "
                             "HOST (the simulation has its own sensor)")
        return
    setup = force_setup(args)  # a bad SPEC or file: exit 2 before connecting
    if setup is not None and setup.spec.kind == "netft":
        from cutctl.ft.netft import import_pynetft

        import_pynetft()
    elif setup is not None and setup.spec.kind == "bota":
        from cutctl.ft.bota import import_bota_driver

        import_bota_driver()
    from cutctl.fci.client import client_connector

    client_connector(args.robot_model)  # its client installed, or one line naming the extra
    check_robot_generation(args.robot, args.robot_model)
    stdin = sys.stdin if stdin is None else stdin
    if not args.yes and not stdin.isatty():
        raise InputError("--robot: robot motion needs confirmation, and there is no "
                         "terminal to ask at: pass --yes (emergency stop in hand, "
                         "workspace clear)")


def check_robot_generation(host: str, robot_model: str) -> None:
    """Refuse a robot of the other generation than ``robot_model`` before the run plans
    anything (a probe moves nothing: the robot refuses its Connect). A host that does
    not answer within 1 s is left to the executor, which refuses it with the run's
    report.

    Raises:
        InputError: the robot's FCI protocol is the other generation's (exit 2).
    """
    from cutctl.errors import ExecutionRefused
    from cutctl.fci import connection
    from cutctl.fci.client import check_generation

    try:
        protocol = connection.probe(host, timeout_s=PRECHECK_TIMEOUT_S)
    except ExecutionRefused:
        return
    check_generation(host, robot_model, protocol)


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
    return FciExecutor(args.robot, panda, settings, confirm, force=force_setup(args)), panda

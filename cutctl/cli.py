"""The ``cutctl`` command line.

Each sub-command lives next to the code it drives, in a ``command.py`` module
that exposes ``register(subparsers)``; this file only lists them (``COMMANDS``),
imports the one module the command line asks for, and maps errors to exit codes
(DESIGN.md): 0 success, 2 bad input or usage (``cutctl: error: ...``, no
traceback), 3 not executable safely.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from cutctl.errors import CutctlError, ExecutionRefused, InputError

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_REFUSED = 3

# Every sub-command: name -> (module that registers it, one-line help). Only the module
# of the command being run is imported (start-up cost); the others appear in --help by
# name and help line alone. A module's ``register(subparsers)`` adds its commands.
COMMANDS: dict[str, tuple[str, str]] = {
    "learn": ("cutctl.skill.command", "learn the behaviour model T from demonstrations"),
    "generate": ("cutctl.skill.command", "generate a blade trajectory for a given rho"),
    "plot-behaviour": ("cutctl.skill.command", "plot a behaviour model's coupling and samples"),
    "execute": ("cutctl.execute.command", "execute a blade trajectory (simulation or a Franka)"),
    "check": ("cutctl.execute.check", "dry run: plan, IK and every check made before motion"),
    "place": ("cutctl.execute.place", "find where the phantom should stand for a trajectory"),
    "ft-calibrate": ("cutctl.fci.ft_calibrate", "identify the tool's weight on the F/T sensor"),
    "register": ("cutctl.fci.register", "find the phantom's pose by touching marks with the blade"),
    "features": ("cutctl.forces.command", "force features of an execution log (model F)"),
    "bo": ("cutctl.optimise.command", "Bayesian optimisation of rho for a force objective"),
    "sweep": ("cutctl.optimise.command", "execute and score a grid of rho x seeds"),
    "calibrate": ("cutctl.optimise.calibrate", "fit the lab phantom to the human reference forces"),
    "render": ("cutctl.render.command", "render an execution to an MP4 (robot, kerf, force, HUD)"),
    "view": ("cutctl.render.command", "replay an execution in the interactive MuJoCo viewer"),
}


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors raise instead of exiting with a usage dump."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise InputError(message)


def _requested_command(argv: Sequence[str]) -> str | None:
    """The sub-command named on the command line (first token naming one), if any."""
    for token in argv:
        if token in COMMANDS:
            return token
        if not token.startswith("-"):
            return None
    return None


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """Build the top-level parser.

    Args:
        argv: The arguments about to be parsed. The module of the sub-command they
            name is imported and registers its full parser; every other command is
            listed by name and help line only. None registers every command fully.
    """
    parser = _Parser(prog="cutctl", description=(
        "Robotic elliptical skin excisions with human-like tool-tissue interactions on a "
        "simulated or real Franka Panda: learn and generate behaviours, execute them "
        "faithfully, characterise the forces, optimise the technique. Exit codes: 0 ok, "
        "2 bad input, 3 not executable safely."))
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND",
                                       parser_class=_Parser)
    wanted = None if argv is None else _requested_command(argv)
    modules = ({module for module, _ in COMMANDS.values()} if argv is None
               else {COMMANDS[wanted][0]} if wanted else set())
    for module_name in sorted(modules):
        importlib.import_module(module_name).register(subparsers)
    registered = set(subparsers.choices)
    for name, (_, help_line) in COMMANDS.items():
        if name not in registered:
            subparsers.add_parser(name, help=help_line, add_help=False)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``cutctl`` console script; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        parser = build_parser(argv)
        args = parser.parse_args(argv)
        if getattr(args, "func", None) is None:
            parser.print_help()
            return EXIT_BAD_INPUT
        return int(args.func(args))
    except ExecutionRefused as exc:
        print(f"cutctl: refused: {exc.reason}", file=sys.stderr)
        return EXIT_REFUSED
    except CutctlError as exc:
        # InputError and its kin, and solver failures on the user's data (e.g. an HMM
        # that cannot be fitted to a degenerate profile): the input is what is wrong.
        print(f"cutctl: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("cutctl: interrupted", file=sys.stderr)
        return 130


def console_main() -> None:
    """The ``cutctl`` console script: :func:`main`, then a fast exit.

    Once the command has returned, its files are written and closed (atomically) and
    nothing else is left to do, yet the interpreter's own finalisation (tearing down
    every module, collecting MuJoCo's, Pinocchio's and numpy's objects) takes ~0.15 s
    more. So: do what finalisation does first (``threading._shutdown``: the threading
    exit hooks, e.g. concurrent.futures', and the join of non-daemon threads), run the
    exit handlers (``atexit``: logging, multiprocessing, Ray, ...), flush stdout and
    stderr and the C library's stdio buffers, then end the process with the exit code.
    Ctrl-C meanwhile exits 130.
    """
    import atexit
    import os
    import threading

    code = main()
    try:
        threading._shutdown()  # type: ignore[attr-defined]  # (CPython: MuJoCo, the C loop)
        atexit._run_exitfuncs()
        sys.stdout.flush()
        sys.stderr.flush()
        import ctypes

        ctypes.CDLL(None).fflush(None)  # C stdio too (MuJoCo's, libfranka's messages)
    except KeyboardInterrupt:
        sys.exit(130)
    except BaseException:  # a normal exit reports it: fall back to one
        sys.exit(code)
    os._exit(code)


if __name__ == "__main__":
    console_main()

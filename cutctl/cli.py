"""The ``cutctl`` command line.

Each sub-command lives next to the code it drives, in a ``command.py`` module
that exposes ``register(subparsers)``; this file only wires them together and
maps errors to exit codes (DESIGN.md): 0 success, 2 bad input or usage
(``cutctl: error: ...``, no traceback), 3 not executable safely.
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

# (module, registered commands) in the order of the data flow.
COMMAND_MODULES = (
    "cutctl.skill.command",  # learn, generate, plot-behaviour
    "cutctl.execute.command",  # execute
    "cutctl.forces.command",  # features
    "cutctl.optimise.command",  # bo, sweep
)


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors raise instead of exiting with a usage dump."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise InputError(message)


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level parser with every available sub-command."""
    parser = _Parser(prog="cutctl", description=(
        "Robotic elliptical skin excisions with human-like tool-tissue interactions on a "
        "simulated Franka Panda: learn and generate behaviours, execute them faithfully, "
        "characterise the forces, optimise the technique. Exit codes: 0 ok, 2 bad input, "
        "3 not executable safely."))
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND",
                                       parser_class=_Parser)
    for module_name in COMMAND_MODULES:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name == module_name:
                continue  # sub-command not built yet
            raise
        module.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``cutctl`` console script; returns the exit code."""
    parser = build_parser()
    try:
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


if __name__ == "__main__":
    sys.exit(main())

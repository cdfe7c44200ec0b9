"""``cutctl features``: force features of an execution log, or of the human trials.

    cutctl features run/log.npz [-o features.json] [--plot DIR] [--seed N] [--config TOML]
    cutctl features --human [-o human_features.json] [--plot DIR] [--config TOML]

Prints a table (raw and z-scored features, and where they fall among the 18
human trials) and writes JSON atomically: by default ``features.json`` next to
the log, or ``human_features.json`` in the current directory. ``--plot DIR``
writes the figures (PNG). Everything is computed before anything is written,
so a bad log (exit 2) leaves no output behind.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cutctl.errors import InputError

if TYPE_CHECKING:
    from cutctl.forces.settings import ForceModelSettings

# The force model (scipy.signal, hmmlearn) is imported when the command runs, not
# when the cutctl parser is built, so other sub-commands do not pay for it.


def register(subparsers: Any) -> None:
    """Add the ``features`` sub-command."""
    parser = subparsers.add_parser(
        "features", help="force features of an execution log (or of the human trials)",
        description=__doc__.splitlines()[0])
    parser.add_argument("log", nargs="?", type=Path, help="execution log (log.npz)")
    parser.add_argument("--human", action="store_true",
                        help="features of the 18 human reference trials instead of a log")
    parser.add_argument("-o", "--output", type=Path, metavar="JSON",
                        help="output file (default: features.json next to the log, "
                             "human_features.json with --human)")
    parser.add_argument("--plot", type=Path, metavar="DIR", help="write the figures into DIR")
    from cutctl.plotting import add_figures_argument

    add_figures_argument(parser)
    parser.add_argument("--seed", type=int, default=0,
                        help="seed of the HMM restarts, an integer >= 0 (log only; default 0)")
    parser.add_argument("--config", type=Path, metavar="TOML",
                        help="force-model settings (default robots/force_model.toml)")
    parser.set_defaults(func=handler)


def handler(args: argparse.Namespace) -> int:
    """Run ``cutctl features``; returns the exit code."""
    if args.human and args.log is not None:
        raise InputError("features: give either a log file or --human, not both")
    if not args.human and args.log is None:
        raise InputError("features: give a log file (log.npz) or --human")
    if args.seed < 0:
        raise InputError(f"features: --seed must be an integer >= 0, got {args.seed}")
    from cutctl.forces.settings import default_settings, load_settings

    settings = load_settings(args.config) if args.config is not None else default_settings()
    if args.human:
        return _human(args, settings)
    return _robot(args, settings)


def _robot(args: argparse.Namespace, settings: ForceModelSettings) -> int:
    from cutctl.api import features
    from cutctl.forces.reference import reference_for
    from cutctl.forces.tables import reference_summary, robot_table

    log_path: Path = args.log
    output = _output_path(args.output, log_path.parent / "features.json")
    result = features(log_path, seed=args.seed, settings=settings)
    reference = reference_for(settings)
    document = {"source": str(log_path), **result.to_json(),
                "reference": reference_summary(reference)}
    print(robot_table(result, reference, str(log_path)))
    _write(output, document)
    print(f"wrote {output}")
    if args.plot is not None:
        from cutctl.forces.plots import plot_features_among_humans, plot_regimes
        from cutctl.plotting import figure_name

        try:
            written = [
                plot_regimes(result.profiles, result.hmm, settings,
                             args.plot / figure_name("force_regimes", args.figures),
                             title=f"{log_path}: force profiles and HMM regimes"),
                plot_features_among_humans(
                    reference, args.plot / figure_name("features_among_humans", args.figures),
                                           robot=result, robot_label="robot"),
            ]
        except OSError as exc:
            raise InputError(f"features: cannot write figures into {args.plot}: {exc}") from exc
        for path in written:
            print(f"wrote {path}")
    return 0


def _human(args: argparse.Namespace, settings: ForceModelSettings) -> int:
    from cutctl.forces.reference import load_human_data, reference_for
    from cutctl.forces.tables import human_document, human_table

    output = _output_path(args.output, Path("human_features.json"))
    reference = reference_for(settings)
    print(human_table(reference))
    _write(output, human_document(reference, settings))
    print(f"wrote {output}")
    if args.plot is not None:
        from cutctl.forces.plots import plot_features_among_humans, plot_human_regimes
        from cutctl.plotting import figure_name

        try:
            written = [
                plot_human_regimes(reference, load_human_data().profiles, settings,
                                   args.plot / figure_name("human_regimes", args.figures)),
                plot_features_among_humans(
                    reference, args.plot / figure_name("human_features", args.figures)),
            ]
        except OSError as exc:
            raise InputError(f"features: cannot write figures into {args.plot}: {exc}") from exc
        for path in written:
            print(f"wrote {path}")
    return 0


def _output_path(requested: Path | None, default: Path) -> Path:
    path = requested if requested is not None else default
    if path.is_dir():
        raise InputError(f"features: output {path} is a directory")
    return path


def _write(path: Path, document: dict[str, Any]) -> None:
    from cutctl.files import save_json_atomic

    try:
        save_json_atomic(path, document)
    except OSError as exc:
        raise InputError(f"features: cannot write {path}: {exc}") from exc

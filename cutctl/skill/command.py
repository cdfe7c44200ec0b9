"""Sub-commands of model T: ``learn``, ``generate`` and ``plot-behaviour``.

    cutctl learn DIR -o model.json
    cutctl generate --rho R [--seed S] [--model M] [--nominal N] -o traj.npz
    cutctl plot-behaviour [--model M] [--demos DIR] [--demo FILE] --out DIR
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from cutctl.errors import InputError


def register(subparsers: Any) -> None:
    """Add the model-T sub-commands to the ``cutctl`` parser."""
    learn = subparsers.add_parser(
        "learn", help="fit behaviour model T on a directory of labelled demonstrations",
        description="Fit behaviour model T (coupling, Gaussian-basis encoding of the depth "
                    "behaviour, AR(2) per demonstration, label -> AR map) on every *.npz "
                    "demonstration of DIR and write it as JSON.")
    learn.add_argument("directory", type=Path, metavar="DIR",
                       help="directory of demonstrations (traj.npz with a 'label')")
    learn.add_argument("-o", "--output", type=Path, required=True, metavar="MODEL_JSON",
                       help="model file to write")
    learn.set_defaults(func=_learn)

    generate = subparsers.add_parser(
        "generate", help="generate a blade trajectory with behaviour rho from model T",
        description="Sample a human-like depth behaviour for rho from model T, couple it into "
                    "the nominal excision and write traj.npz.")
    generate.add_argument("--rho", type=float, required=True,
                          help="behaviour in [1, 10] (1 = pronounced sawing, 10 = smooth)")
    generate.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    generate.add_argument("--model", type=Path, default=None,
                          help="behaviour model JSON (default: the shipped model)")
    generate.add_argument("--nominal", type=Path, default=None,
                          help="nominal traj.npz (default: the built-in nominal excision)")
    generate.add_argument("-o", "--output", type=Path, required=True, metavar="TRAJ_NPZ",
                          help="trajectory file to write")
    generate.set_defaults(func=_generate)

    plot = subparsers.add_parser(
        "plot-behaviour", help="figures of model T against the demonstrations",
        description="Figure 2 analogue (measured vs model x, y and pitch behaviour of one "
                    "demonstration) and figure 3 analogue (z of generated behaviours for "
                    "rho = 1, 5.5, 10 over the demonstrations).")
    plot.add_argument("--model", type=Path, default=None,
                      help="behaviour model JSON (default: the shipped model)")
    plot.add_argument("--demos", type=Path, default=None,
                      help="demonstration directory (default: trajectories/demos)")
    plot.add_argument("--demo", type=Path, default=None,
                      help="demonstration shown in figure 2 (default: the lowest label)")
    plot.add_argument("--samples", type=int, default=5,
                      help="generated samples per rho in figure 3 (default 5)")
    plot.add_argument("--out", type=Path, required=True, metavar="DIR",
                      help="output directory for the figures")
    from cutctl.plotting import add_figures_argument

    add_figures_argument(plot)
    plot.set_defaults(func=_plot)


def _learn(args: argparse.Namespace) -> int:
    from cutctl.skill.learn import learn, summary_table
    from cutctl.skill.model import save_model

    result = learn(args.directory)
    print(summary_table(result))
    save_model(args.output, result.model)
    print(f"\nwrote {args.output}")
    return 0


def _generate(args: argparse.Namespace) -> int:
    from cutctl.api import generate

    trajectory = generate(args.rho, seed=args.seed, model=args.model, nominal=args.nominal)
    trajectory.save(args.output)
    depth = -trajectory.position[:, 2]
    print(f"wrote {args.output}: rho = {trajectory.rho:g}, seed {trajectory.seed}, "
          f"{len(trajectory)} samples, "
          f"{trajectory.duration:.2f} s, max depth {depth.max() * 1e3:.2f} mm")
    return 0


def _plot(args: argparse.Namespace) -> int:
    from cutctl.paths import TRAJECTORIES_DIR
    from cutctl.skill.model import load_model
    from cutctl.skill.plots import plot_behaviour_figures

    if args.samples < 1:
        raise InputError(f"--samples must be at least 1, got {args.samples}")
    model = load_model(args.model)
    demos = args.demos if args.demos is not None else TRAJECTORIES_DIR / "demos"
    paths = plot_behaviour_figures(model, demos, args.out, demo=args.demo,
                                   samples=args.samples, fmt=args.figures)
    for path in paths:
        print(f"wrote {path}")
    return 0

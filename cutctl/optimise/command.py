"""``cutctl bo`` and ``cutctl sweep``.

    cutctl bo --objective NAME [--target V] [--iterations 6] [--seed 0]
              [--epsilon 2] [--noise 1e-6] [TRIAL OPTIONS] [--out DIR] [--resume]
    cutctl sweep --rho 1:10:19 --seeds 5 [--workers N | --ray ADDRESS|local]
                 [TRIAL OPTIONS] [--out DIR] [--resume]

    TRIAL OPTIONS: --model FILE --nominal FILE --ik pinocchio|mink
                   --tissue cutting|viscoelastic|none --tissue-config FILE

Every argument is checked before anything is written; a bad one is an
InputError (exit 2).
"""

from __future__ import annotations

import argparse
import importlib.util
import math
from pathlib import Path
from typing import Any

from cutctl.errors import InputError
from cutctl.optimise.bo import BOResult, BOSettings, run_bo
from cutctl.optimise.gp import NOISE_VARIANCE
from cutctl.optimise.journal import JOURNAL_NAME, JournalRecord
from cutctl.optimise.objectives import FEATURE_NAMES, VALID_FORMS, parse_objective
from cutctl.optimise.provenance import input_digests
from cutctl.optimise.trial import TrialSettings, objective_evaluator
from cutctl.plotting import add_figures_argument

IK_BACKENDS = ("pinocchio", "mink")  # as cutctl execute --ik
TISSUE_KINDS = ("cutting", "viscoelastic", "none")  # as cutctl execute --tissue
REALISM_NAMES = ("ideal", "lab")  # as cutctl execute --realism
CHAIN_MODULES = ("cutctl.skill.generate", "cutctl.execute.pipeline", "cutctl.forces.features")


def register(subparsers: Any) -> None:
    """Add the ``bo`` and ``sweep`` sub-commands."""
    bo = subparsers.add_parser(
        "bo", help="Bayesian optimisation of rho for an objective on the excision forces",
        description="Bayesian optimisation of the behaviour parameter rho in [1, 10] "
                    "(GP Matérn 2.5, length scale 1; Expected Improvement, epsilon 2; "
                    "first sample rho = 1).")
    bo.add_argument("--objective", required=True, metavar="NAME",
                    help=f"objective: {', '.join(VALID_FORMS)}; FEATURE is one of "
                         f"{', '.join(FEATURE_NAMES)} (append _z for the z-score)")
    bo.add_argument("--target", type=float, default=None,
                    help="target value of a match:FEATURE objective")
    bo.add_argument("--iterations", type=int, default=6,
                    help="total number of evaluations, the first at rho = 1 (default 6)")
    bo.add_argument("--seed", type=int, default=0, help="base seed of the trial seeds")
    bo.add_argument("--epsilon", type=float, default=2.0,
                    help="EI exploration margin in normalised objective units (default 2)")
    bo.add_argument("--noise", type=float, default=NOISE_VARIANCE, metavar="VAR",
                    help="GP observation noise variance in normalised objective units, "
                         "i.e. as a fraction of the observed values' variance (default "
                         f"{NOISE_VARIANCE:g}: the paper's near-noiseless GP, which "
                         "interpolates the samples; the features are noisy across seeds, "
                         "and e.g. 0.3 lets the posterior mean average them)")
    _add_trial_arguments(bo)
    bo.add_argument("--out", default="bo_out", help="output directory (default bo_out)")
    bo.add_argument("--resume", action="store_true",
                    help="continue the run journaled in --out without repeating evaluations")
    bo.add_argument("--no-plots", action="store_true", help="skip the figures")
    add_figures_argument(bo)
    bo.set_defaults(func=bo_command)

    sweep = subparsers.add_parser(
        "sweep", help="run trials over a rho grid and seeds; correlate rho with the features",
        description="Trials over rho x seeds in parallel; Pearson r of rho against each "
                    "force feature, next to the paper's.")
    sweep.add_argument("--rho", default="1:10:19", metavar="START:STOP:COUNT",
                       help="rho grid, inclusive (default 1:10:19)")
    sweep.add_argument("--seeds", type=int, default=5,
                       help="seeds 0..K-1 per rho (default 5)")
    sweep.add_argument("--workers", type=int, default=None,
                       help="parallel workers (default: os.cpu_count(); 1 = in-process)")
    sweep.add_argument("--ray", default=None, metavar="ADDRESS|local",
                       help="run on Ray: 'local' starts one with --workers CPUs, "
                            "otherwise the address of a running cluster")
    _add_trial_arguments(sweep)
    sweep.add_argument("--out", default="sweep_out", help="output directory (default sweep_out)")
    sweep.add_argument("--resume", action="store_true",
                       help="skip trials already in the journal in --out")
    sweep.add_argument("--no-plots", action="store_true", help="skip the figure")
    add_figures_argument(sweep)
    sweep.add_argument("--no-progress", action="store_true", help="no progress bar")
    sweep.set_defaults(func=sweep_command)


def _add_trial_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", default=None, metavar="FILE",
                        help="behaviour model (default: the generator's default)")
    parser.add_argument("--nominal", default=None, metavar="FILE",
                        help="nominal traj.npz (default: the generator's nominal excision)")
    parser.add_argument("--ik", choices=IK_BACKENDS, default=None,
                        help="differential IK backend of the executions (default: pinocchio)")
    parser.add_argument("--tissue", choices=TISSUE_KINDS, default=None,
                        help="tissue model of the executions (default: cutting)")
    parser.add_argument("--tissue-config", default=None, metavar="FILE",
                        help="tissue configuration in place of robots/tissue.toml (e.g. "
                             "written by cutctl calibrate)")
    from cutctl.execute.check import add_scene_argument

    add_scene_argument(parser)
    parser.add_argument("--realism", choices=REALISM_NAMES, default="lab",
                        help="realism of the simulated executions: lab (identified Panda "
                             "with friction and delay, noisy sensors seeded by each trial's "
                             "seed) or ideal (default: lab)")


def _trial_settings(args: argparse.Namespace) -> TrialSettings:
    for option in ("model", "nominal"):
        value = getattr(args, option)
        if value is not None and not Path(value).is_file():
            raise InputError(f"--{option} {value}: no such file")
    options: dict[str, Any] = {}
    if args.ik is not None:
        options["ik_backend"] = args.ik
    if args.tissue is not None:
        options["tissue"] = args.tissue
    if getattr(args, "tissue_config", None) is not None:  # refuse a bad file now (exit 2)
        from cutctl.sim.tissue.config import load_tissue_config

        load_tissue_config(Path(args.tissue_config))
        options["tissue_config"] = str(Path(args.tissue_config).resolve())
    if args.scene is not None:  # refuse a bad scene now (exit 2), not in every trial
        from cutctl.execute.check import load_placed_panda

        load_placed_panda(args.scene)  # the file and the placement (each trial builds its scene)
    return TrialSettings(model=args.model, nominal=args.nominal, execute_options=options,
                         scene=None if args.scene is None else str(Path(args.scene).resolve()),
                         realism=args.realism)


def _require_chain() -> None:
    missing = [m for m in CHAIN_MODULES if importlib.util.find_spec(m) is None]
    if missing:
        raise InputError(f"the simulation chain is not available ({', '.join(missing)} "
                         "missing)")


def _journal_path(out: str, resume: bool) -> Path:
    if Path(out).exists() and not Path(out).is_dir():
        raise InputError(f"--out {out}: not a directory")
    path = Path(out) / JOURNAL_NAME
    if path.exists() and not resume:
        raise InputError(f"{path} already exists: add --resume to continue that run, "
                         "or choose another --out")
    return path


def bo_command(args: argparse.Namespace) -> int:
    """Handler of ``cutctl bo``."""
    objective = parse_objective(args.objective, target=args.target)
    if not math.isfinite(args.epsilon):
        raise InputError(f"--epsilon {args.epsilon} is not finite")
    if not (math.isfinite(args.noise) and args.noise > 0.0):
        raise InputError(f"--noise must be a finite variance > 0, got {args.noise}")
    settings = BOSettings(iterations=args.iterations, seed=args.seed, epsilon=args.epsilon,
                          noise_variance=args.noise)
    trial_settings = _trial_settings(args)
    journal = _journal_path(args.out, args.resume)
    _require_chain()
    evaluate = objective_evaluator(objective, trial_settings)

    def report(record: JournalRecord, total: int) -> None:
        value = "-" if record.value is None else f"{record.value:.5g}"
        tail = "" if record.ok else f" ({record.reason})"
        print(f"[{record.index + 1}/{total}] rho = {record.rho:.4f}  seed = {record.seed}  "
              f"{objective.spec} = {value}  {record.status}{tail}  "
              f"[{record.wall_s:.1f} s]", flush=True)

    config = {"objective": objective.describe(), "trial": trial_settings.to_json(),
              "inputs": input_digests(trial_settings)}
    result = run_bo(evaluate, settings, journal, config=config, resume=args.resume,
                    on_record=report)
    from cutctl.optimise.outputs import write_bo_outputs

    written = write_bo_outputs(args.out, result, settings, objective,
                               extra={"trial": trial_settings.to_json(),
                                      "realism": trial_settings.realism,
                                      "journal": str(journal)},
                               plot=not args.no_plots, figure_format=args.figures)
    print(_bo_summary(result, objective.spec, args.resume, settings))
    for path in written:
        print(f"wrote {path}")
    return 0


def _bo_summary(result: BOResult, spec: str, resumed: bool, settings: BOSettings) -> str:
    records = result.records
    failed = sum(not r.ok for r in records)
    lines = [f"bo: {spec}: {len(records)} evaluations ({failed} failed"
             + (f", {len(records) - result.evaluated_now} from the journal" if resumed else "")
             + ")"]
    lines.append(f"  {'#':>3} {'rho':>8} {'value':>12}  status")
    for r in records:
        value = "-" if r.value is None else f"{r.value:.5g}"
        lines.append(f"  {r.index + 1:>3} {r.rho:>8.4f} {value:>12}  {r.status}"
                     + ("" if r.ok else f" ({r.reason})"))
    lines.append(f"GP: Matern 2.5, length scale {settings.length_scale:g}, noise variance "
                 f"{settings.noise_variance:g} (normalised units)")
    best, at_best = result.best, result.best_posterior
    if best is None or best.value is None:
        lines.append("best observed: none (every evaluation failed)")
    else:
        there = ("" if at_best is None else
                 f" (posterior mean there {at_best.mean:.5g}, sd {at_best.std:.3g})")
        lines.append(f"best observed: rho = {best.rho:.4f} (evaluation {best.index + 1}), "
                     f"{spec} = {best.value:.5g}{there}")
    rec = result.recommended
    if rec is not None:
        lines.append(f"recommended:   rho = {rec.rho:.4f} (argmax of the posterior mean on "
                     f"[{settings.rho_min:g}, {settings.rho_max:g}]), posterior mean "
                     f"{rec.mean:.5g}, sd {rec.std:.3g}")
    return "\n".join(lines)


def sweep_command(args: argparse.Namespace) -> int:
    """Handler of ``cutctl sweep``."""
    from cutctl.optimise.sweep import (
        correlation_table_text,
        import_ray,
        make_tasks,
        parse_rho_grid,
        run_sweep,
    )

    rhos = parse_rho_grid(args.rho)
    make_tasks(rhos, args.seeds)  # validates --seeds
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    backend = "pool"
    if args.ray is not None:
        if not args.ray.strip():
            raise InputError("--ray needs 'local' or a cluster address")
        import_ray()
        backend = "ray"
    trial_settings = _trial_settings(args)
    journal = _journal_path(args.out, args.resume)
    _require_chain()
    records = run_sweep(rhos, args.seeds, journal, trial_settings, backend=backend,
                        workers=args.workers, ray_address=(args.ray or "local").strip(),
                        resume=args.resume, progress=not args.no_progress)
    from cutctl.optimise.outputs import write_sweep_outputs

    reference = None if args.no_plots else _plot_reference()
    table, written = write_sweep_outputs(args.out, records, reference,
                                         plot=not args.no_plots, figure_format=args.figures)
    failed = [r for r in records if not r.ok]
    print(f"sweep: {len(records)} trials ({len(failed)} failed) over {len(rhos)} rho "
          f"values x {args.seeds} seeds")
    for r in failed[:10]:
        print(f"  failed: rho = {r.rho:.3f} seed = {r.seed}: {r.reason}")
    if len(failed) > 10:
        print(f"  ... and {len(failed) - 10} more (see sweep.csv)")
    print(correlation_table_text(table))
    for path in written:
        print(f"wrote {path}")
    return 0


def _plot_reference() -> Any:
    """The human reference drawn in the sweep figure."""
    from cutctl.forces.reference import human_reference

    return human_reference()

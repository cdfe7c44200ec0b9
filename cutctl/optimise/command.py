"""``cutctl bo`` and ``cutctl sweep``.

    cutctl bo --objective NAME [--target V] [--iterations 6] [--seed 0]
              [--epsilon 2] [--noise 1e-6] [TRIAL OPTIONS] [--out DIR] [--resume]
    cutctl sweep --rho 1:10:19 --seeds 5 [--workers N | --ray ADDRESS|local]
                 [TRIAL OPTIONS] [--out DIR] [--resume]

    TRIAL OPTIONS: --model FILE --nominal FILE --ik pinocchio|mink
                   --tissue cutting|viscoelastic|none --tissue-config FILE
                   [--robot HOST ROBOT FLAGS of execute] [--unattended]
                   [--allow-estimate (bo)]

With ``--robot`` every trial is ``cutctl execute --robot`` on the Franka, one at a
time, after a prompt (:mod:`cutctl.optimise.robot`).

Thin layers over :func:`cutctl.api.bo` and :func:`cutctl.api.sweep`: every argument
is checked there before anything is written; a bad one is an InputError (exit 2).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cutctl.optimise.bo import BOResult, BOSettings
from cutctl.optimise.gp import NOISE_VARIANCE
from cutctl.optimise.journal import JournalRecord
from cutctl.optimise.objectives import FEATURE_NAMES, VALID_FORMS, parse_objective

if TYPE_CHECKING:
    from collections.abc import Callable

    from cutctl.optimise.robot import RobotTrial
    from cutctl.optimise.trial import TrialSettings

IK_BACKENDS = ("pinocchio", "mink")  # as cutctl execute --ik
TISSUE_KINDS = ("cutting", "viscoelastic", "none")  # as cutctl execute --tissue
REALISM_NAMES = ("ideal", "lab")  # as cutctl execute --realism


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
    from cutctl.optimise.robot import add_robot_trial_arguments

    add_robot_trial_arguments(bo, estimate_flag=True)
    bo.add_argument("--out", default="bo_out", help="output directory (default bo_out)")
    bo.add_argument("--resume", action="store_true",
                    help="continue the run journaled in --out without repeating evaluations")
    bo.add_argument("--no-plots", action="store_true", help="skip the figures")
    from cutctl.plotting import add_figures_argument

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
    add_robot_trial_arguments(sweep, estimate_flag=False)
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


def _trial_options(args: argparse.Namespace) -> dict[str, Any]:
    """The :func:`cutctl.api.trial_settings` keywords of the trial flags."""
    return {"model": args.model, "nominal": args.nominal, "ik_backend": args.ik,
            "tissue": args.tissue, "tissue_config": getattr(args, "tissue_config", None),
            "scene": args.scene, "realism": args.realism}


def _robot_factory(args: argparse.Namespace,
                   precheck: bool) -> Callable[[TrialSettings], RobotTrial] | None:
    """The robot trial of ``--robot``, made from the checked trial settings (None:
    simulated trials)."""
    if args.robot is None:
        return None

    def make(settings: TrialSettings) -> RobotTrial:
        from cutctl.optimise.robot import RobotTrial, forwarded_robot_argv

        return RobotTrial(out=Path(args.out), robot_argv=tuple(forwarded_robot_argv(args)),
                          robot_model=args.robot_model, unattended=args.unattended,
                          precheck=precheck, settings=settings)

    return make


def bo_command(args: argparse.Namespace) -> int:
    """Handler of ``cutctl bo``: :func:`cutctl.api.bo` with the flags; prints each
    evaluation and the summary. With ``--robot`` each trial runs on the Franka."""
    from cutctl import api
    from cutctl.optimise.robot import check_robot_trial_arguments

    check_robot_trial_arguments(args, "bo")
    objective = parse_objective(args.objective, target=args.target)

    def report(record: JournalRecord, total: int) -> None:
        value = "-" if record.value is None else f"{record.value:.5g}"
        tail = "" if record.ok else f" ({record.reason})"
        print(f"[{record.index + 1}/{total}] rho = {record.rho:.4f}  seed = {record.seed}  "
              f"{objective.spec} = {value}  {record.status}{tail}  "
              f"[{record.wall_s:.1f} s]", flush=True)

    study = api.bo(args.objective, args.iterations, args.out, target=args.target,
                   seed=args.seed, epsilon=args.epsilon, noise=args.noise,
                   resume=args.resume, plots=not args.no_plots, figures=args.figures,
                   on_record=report,
                   robot_trial=_robot_factory(args, precheck=False),  # BO screens candidates
                   **_trial_options(args))
    assert study.result is not None and study.bo_settings is not None
    print(_bo_summary(study.result, objective.spec, args.resume, study.bo_settings))
    for path in study.files:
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
    """Handler of ``cutctl sweep``: :func:`cutctl.api.sweep` with the flags; prints the
    failures and the correlation table. With ``--robot`` the trials run on the Franka,
    one at a time, in this process."""
    from cutctl import api
    from cutctl.optimise.robot import check_robot_trial_arguments
    from cutctl.optimise.sweep import correlation_table_text, parse_rho_grid

    check_robot_trial_arguments(args, "sweep")
    study = api.sweep(args.rho, args.seeds, args.out, workers=args.workers, ray=args.ray,
                      resume=args.resume, plots=not args.no_plots, figures=args.figures,
                      progress=not args.no_progress,
                      robot_trial=_robot_factory(args, precheck=True),
                      **_trial_options(args))
    records = study.records
    failed = [r for r in records if not r.ok]
    print(f"sweep: {len(records)} trials ({len(failed)} failed) over "
          f"{len(parse_rho_grid(args.rho))} rho values x {args.seeds} seeds")
    for r in failed[:10]:
        print(f"  failed: rho = {r.rho:.3f} seed = {r.seed}: {r.reason}")
    if len(failed) > 10:
        print(f"  ... and {len(failed) - 10} more (see sweep.csv)")
    print(correlation_table_text(study.correlations))
    for path in study.files:
        print(f"wrote {path}")
    return 0

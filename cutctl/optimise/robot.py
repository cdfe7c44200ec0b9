"""Trials on a Franka: ``cutctl bo --robot HOST ...`` and ``cutctl sweep --robot HOST ...``.

A robot trial is ``cutctl execute --robot`` itself: :class:`RobotTrial` generates the
trial's trajectory (rho, seed), writes it to ``OUT/trials/rhoR_seedS/traj.npz``, and runs
the ``execute`` command's own handler on it with the robot flags forwarded exactly as
given to ``bo``/``sweep`` (every flag :func:`cutctl.fci.cli.add_robot_arguments` adds:
``--robot``, ``--robot-model``, ``--control``, ``--yes``, ``--no-realtime``, the force
source ...), plus ``--scene`` and ``--ik``, and ``--out`` the trial's directory. So every
trial keeps its full run directory (log.npz, report.json, figures) and there is one
implementation of a robot run. The features are then computed from that log.

Trials run one at a time. Before each, unless ``--unattended`` (simulators), the
operator is asked: "place a fresh phantom (or move to site k) and press Enter; s skips,
q stops" (k: the trial's number in ``OUT/trials``). ``s`` records the trial as aborted
(failed, never given to the GP); ``q`` (or the end of the input) stops the run as Ctrl-C
does: the journal keeps every completed trial and ``--resume`` continues.

The outcome of a trial, from its report:

- ``ok``: the features of its log (a log too short or an HMM that fails: a failed trial);
- refused before motion by the plan, the IK or the limits: a failed trial (the GP sees
  it, as in simulation);
- stopped mid-motion (a reflex, a lost connection, a dead force sensor, Ctrl-C:
  ``error_details.stage == "motion"``) or not confirmed at the ``yes`` prompt: *aborted*.
  After a Ctrl-C the aborted trial is journaled, then the run stops (exit 130);
- the robot unreachable or not ready (stages ``connect``, ``read_state``,
  ``configure``): the run stops with that refusal (exit 3), the trial not journaled.

:meth:`RobotTrial.screen` runs the pre-motion checks (``cutctl check``: the dry run of
:func:`cutctl.execute.pipeline.execute_trajectory`) on a candidate's trajectory; BO
uses it to reject candidates before the prompt (:mod:`cutctl.optimise.bo`), a sweep
before each trial (a rejected sweep trial is failed; nothing moved).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from cutctl.errors import ExecutionRefused, InputError, NotEnoughDataError, SolverError
from cutctl.optimise.journal import ROLE_ABORTED, ROLE_REJECTED, STATUS_FAILED, STATUS_OK
from cutctl.optimise.trial import TrialResult, TrialSettings

TRIALS_DIR = "trials"  # OUT/trials/<trial>/: each trial's run directory
CHECK_SUFFIX = "_check"  # OUT/trials/rhoR_seedS_check/report.json: a rejected candidate's
ATTEMPT_SUFFIX = "_attempt-"  # an unjournaled (crashed) attempt's directory, set aside
NOT_READY_STAGES = ("connect", "read_state", "configure")  # the robot, not the trial
ABORTED_STAGES = ("motion", "confirm")  # stopped mid-motion, or not confirmed
PROMPT = ("place a fresh phantom (or move to site {site}) and press Enter; s skips, "
          "q stops: ")


def add_robot_trial_arguments(parser: argparse.ArgumentParser, estimate_flag: bool) -> None:
    """The robot flags of ``execute`` (forwarded to every trial) and ``--unattended``;
    ``--allow-estimate`` too when ``estimate_flag`` (``bo``)."""
    from cutctl.fci.cli import add_robot_arguments

    before = set(map(id, parser._actions))
    add_robot_arguments(parser)
    forwarded = tuple(a for a in parser._actions if id(a) not in before)
    group = parser.add_argument_group("robot trials")
    group.add_argument("--unattended", action="store_true",
                       help="with --robot: no prompt before each trial (simulators)")
    if estimate_flag:
        group.add_argument("--allow-estimate", action="store_true",
                           help="with --robot: accept the Franka's own external-wrench "
                                "estimate (the franka force source: coarse, offsets of "
                                "1-2 N) as the cutting force")
    parser.set_defaults(robot_forwarded=forwarded)


def forwarded_robot_argv(args: argparse.Namespace) -> list[str]:
    """The ``execute`` flags reproducing the robot arguments given (non-defaults only)."""
    argv: list[str] = []
    for action in getattr(args, "robot_forwarded", ()):
        option = next((o for o in action.option_strings if o.startswith("--")),
                      action.option_strings[0])
        value = getattr(args, action.dest)
        if action.nargs == 0:  # a switch (store_true / store_const)
            if value != action.default:
                argv.append(option)
        elif value is None or value == action.default:
            continue
        elif isinstance(value, list | tuple):
            for item in value:
                argv += [option, str(item)]
        else:
            argv += [option, str(value)]
    return argv


def uses_robot_estimate(args: argparse.Namespace) -> bool:
    """True when the force would be the Franka's own estimate (no ``--ft``, or ``franka``)."""
    spec = getattr(args, "ft", None)
    return spec is None or str(spec).split(":", 1)[0].split(",", 1)[0].strip() == "franka"


def check_robot_trial_arguments(args: argparse.Namespace, command: str,
                                stdin: Any = None) -> None:
    """Refuse, before anything connects or is written, what a robot run cannot do.

    Raises:
        InputError: robot-only flags without ``--robot``; no terminal for the prompts
            without ``--unattended``; ``bo`` on the robot's estimate without
            ``--allow-estimate``; parallel sweeps on a robot; the checks of
            ``execute --robot`` (:func:`cutctl.fci.cli.check_robot_arguments`).
    """
    from cutctl.fci.cli import check_robot_arguments

    if args.robot is None:
        if args.unattended or getattr(args, "allow_estimate", False):
            raise InputError("--unattended and --allow-estimate apply to a robot run: give "
                             "--robot HOST")
        check_robot_arguments(args)
        return
    stdin = sys.stdin if stdin is None else stdin
    if not args.unattended and not stdin.isatty():
        raise InputError(f"{command} --robot: the prompt before each trial needs a terminal: "
                         "pass --unattended (simulators)")
    if command == "bo" and uses_robot_estimate(args) and not args.allow_estimate:
        raise InputError("bo --robot: the force would be the Franka's own estimate (franka "
                         "source: coarse, offsets of 1-2 N, the size of the cutting force): "
                         "give a sensor with --ft, or pass --allow-estimate")
    if command == "sweep" and ((args.workers or 1) > 1 or args.ray is not None):
        raise InputError("sweep --robot runs one trial at a time: drop --workers/--ray")
    check_robot_arguments(args, stdin)


@dataclass
class RobotTrial:
    """One trial on the robot (module docstring); a ``TrialFunction``.

    Attributes:
        out: The run's output directory (trials go to ``out/trials``).
        robot_argv: The ``execute`` robot flags (:func:`forwarded_robot_argv`).
        robot_model: ``--robot-model`` (the checks' limits).
        unattended: No prompt before a trial.
        precheck: Run :meth:`screen` inside each trial (sweeps; BO screens first itself).
        settings: The trial settings :meth:`screen` uses when given none (BO's).
        stdin: Where the operator's answers come from.
        stderr: Where the prompts go.
        stop_requested: Set by an interrupted trial: the next call stops the run.
    """

    out: Path
    robot_argv: tuple[str, ...]
    robot_model: str = "panda"
    unattended: bool = False
    precheck: bool = True
    settings: TrialSettings = field(default_factory=TrialSettings)
    stdin: IO[str] = field(default_factory=lambda: sys.stdin)
    stderr: IO[str] = field(default_factory=lambda: sys.stderr)
    stop_requested: bool = False

    def __repr__(self) -> str:
        """Stable description (the sweep journal's header names it); ``--yes`` left out."""
        flags = " ".join(a for a in self.robot_argv if a != "--yes")
        return f"cutctl.optimise.robot.RobotTrial({flags})"

    def describe(self) -> dict[str, Any]:
        """What a resumed run must share (journal header): the forwarded flags."""
        return {"robot_argv": [a for a in self.robot_argv if a != "--yes"],
                "robot_model": self.robot_model}

    # -- the parts of a trial ------------------------------------------------------------

    def _trajectory(self, rho: float, seed: int, settings: TrialSettings) -> Any:
        from cutctl.optimise.trial import _model, _nominal
        from cutctl.skill.generate import generate_trajectory

        return generate_trajectory(float(rho), seed=int(seed), model=_model(settings.model),
                                   nominal=_nominal(settings.nominal))

    def _check(self, trajectory: Any, settings: TrialSettings) -> dict[str, Any]:
        """The pre-motion report of ``trajectory`` (``cutctl check``'s dry run)."""
        from cutctl.execute.check import load_placed_panda
        from cutctl.execute.pipeline import ExecuteOptions, check_trajectory

        options = ExecuteOptions(robot_model=self.robot_model,
                                 **_ik_option(settings))
        panda = load_placed_panda(settings.scene)
        result = check_trajectory(trajectory, options, panda=panda)  # panda: the placement
        return result.report

    def screen(self, rho: float, seed: int, settings: TrialSettings | None = None) -> str | None:
        """None when the candidate's plan passes every pre-motion check, else the reason
        (prefixed ``check:``); its check report goes to its trial directory."""
        self._stop_if_requested()
        settings = settings or self.settings
        report = self._check(self._trajectory(rho, seed, settings), settings)
        if report.get("status") == STATUS_OK:
            return None
        from cutctl.files import save_json_atomic

        save_json_atomic(self._new_directory(rho, seed, CHECK_SUFFIX) / "report.json", report)
        return f"check: {report.get('error') or 'refused'}"

    def _new_directory(self, rho: float, seed: int, suffix: str = "") -> Path:
        """A fresh directory ``rhoR_seedS[SUFFIX]`` for the trial; an earlier one (an
        attempt that crashed before it was journaled) is kept aside as ``..._attempt-N``."""
        base = self.out / TRIALS_DIR / f"rho{rho:.4f}_seed{seed}{suffix}"
        if base.exists():
            n = 1
            while base.with_name(f"{base.name}{ATTEMPT_SUFFIX}{n}").exists():
                n += 1
            base.rename(base.with_name(f"{base.name}{ATTEMPT_SUFFIX}{n}"))
        base.mkdir(parents=True)
        return base

    def _site(self) -> int:
        """1 + the trial directories so far (neither checks nor set-aside attempts)."""
        trials = self.out / TRIALS_DIR
        if not trials.is_dir():
            return 1
        return 1 + sum(1 for p in trials.iterdir() if p.is_dir()
                       and not p.name.endswith(CHECK_SUFFIX) and ATTEMPT_SUFFIX not in p.name)

    def _stop_if_requested(self) -> None:
        if self.stop_requested:
            raise KeyboardInterrupt

    def _ask(self, rho: float, seed: int) -> str:
        """``""`` (go) or ``"s"`` (skip); ``q`` or the end of the input stops the run."""
        if self.unattended:
            return ""
        site = self._site()
        print(f"trial {site}: rho = {rho:.4f}, seed = {seed}: " + PROMPT.format(site=site),
              end="", file=self.stderr, flush=True)
        line = self.stdin.readline()
        answer = line.strip().lower()
        if not line or answer == "q":
            print("stopped by the operator; --resume continues", file=self.stderr)
            raise KeyboardInterrupt
        return "s" if answer == "s" else ""

    def __call__(self, rho: float, seed: int, settings: TrialSettings) -> TrialResult:
        """Run one trial (module docstring)."""
        self._stop_if_requested()
        start = time.perf_counter()
        if self.precheck:
            rejection = self.screen(rho, seed, settings)
            if rejection is not None:
                return _result(rho, seed, STATUS_FAILED, rejection, start, ROLE_REJECTED)
        if self._ask(rho, seed) == "s":
            return _result(rho, seed, STATUS_FAILED, "skipped by the operator", start,
                           ROLE_ABORTED)
        trajectory = self._trajectory(rho, seed, settings)
        directory = self._new_directory(rho, seed)
        from cutctl.trajectory import save_trajectory

        save_trajectory(directory / "traj.npz", trajectory)
        self._execute(directory, settings)
        return self._outcome(rho, seed, directory, start)

    def _execute(self, directory: Path, settings: TrialSettings) -> int:
        """``cutctl execute`` on the trial's trajectory, by the command's own handler."""
        from cutctl.cli import build_parser

        argv = ["execute", str(directory / "traj.npz"), "--out", str(directory),
                *self.robot_argv, "--quiet"]
        if settings.scene is not None:
            argv += ["--scene", settings.scene]
        if "ik_backend" in settings.execute_options:
            argv += ["--ik", str(settings.execute_options["ik_backend"])]
        args = build_parser(argv).parse_args(argv)
        return int(args.func(args))

    def _outcome(self, rho: float, seed: int, directory: Path, start: float) -> TrialResult:
        from cutctl.files import load_json, load_npz

        report_path = directory / "report.json"
        if not report_path.is_file():
            return _result(rho, seed, STATUS_FAILED, "execute wrote no report", start,
                           ROLE_ABORTED)
        report = load_json(report_path, "report")
        if report.get("status") == STATUS_OK:
            from cutctl.forces.features import features_from_log

            try:
                features = features_from_log(load_npz(directory / "log.npz", "log"),
                                             seed=int(seed))
            except (NotEnoughDataError, SolverError) as exc:
                return _result(rho, seed, STATUS_FAILED, str(exc), start)
            raw = {k: float(v) for k, v in features.raw.items()}
            z = {k: float(v) for k, v in features.z.items()}
            return TrialResult(float(rho), int(seed), STATUS_OK, None, raw, z,
                               time.perf_counter() - start)
        reason = str(report.get("error") or "failed").splitlines()[0]
        details = report.get("error_details") or {}
        stage = details.get("stage") if isinstance(details, dict) else None
        if stage in NOT_READY_STAGES:
            raise ExecutionRefused(f"{reason} (trial rho = {rho:.4f}, seed = {seed} not "
                                   "journaled; --resume repeats it)", {"stage": stage})
        if stage in ABORTED_STAGES:
            if reason.startswith("interrupted"):
                self.stop_requested = True  # journal this one, then stop (Ctrl-C)
            return _result(rho, seed, STATUS_FAILED, f"aborted: {reason}", start, ROLE_ABORTED)
        return _result(rho, seed, STATUS_FAILED, reason, start)


def _ik_option(settings: TrialSettings) -> dict[str, Any]:
    backend = settings.execute_options.get("ik_backend")
    return {} if backend is None else {"ik_backend": backend}


def _result(rho: float, seed: int, status: str, reason: str, start: float,
            role: str | None = None) -> TrialResult:
    from cutctl.optimise.journal import ROLE_TRIAL

    return TrialResult(float(rho), int(seed), status, reason, {}, {},
                       time.perf_counter() - start, role or ROLE_TRIAL)

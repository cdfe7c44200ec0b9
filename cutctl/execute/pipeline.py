"""Faithful execution of a blade trajectory, as stages: plan -> IK -> checks -> executor
-> report.

Each stage is a function with a typed result, and the data flows forward only:

- :func:`prepare_run` -> :class:`RunSetup`: the placed model (limits of the robot
  model), the placement, the MuJoCo scene if anything needs one;
- :func:`plan_stage` -> :class:`PlanStage`: duration and depth checks, the ruckig
  timing at 1 kHz, the commanded poses;
- :func:`ik_stage` -> :class:`IKStage`: the differential IK, the reached poses and
  their errors;
- :func:`check_stage` -> :class:`CheckStage`: reach margins, IK tolerance (with the
  cause of a divergence), the Franka limits of q_ref;
- :func:`executor_stage` -> :class:`ExecutorStage`: the executor
  (:mod:`cutctl.execute.executor`: the MuJoCo simulation by default, or a Franka over
  the FCI) runs the checked reference;
- :func:`execution_report` -> :class:`ExecutionResult`: the limits of what was
  executed, report.json and log.npz.

:func:`run_checks` composes stages 0-3 (everything before motion),
:func:`check_trajectory` is the dry run (``cutctl check``), :func:`execute_trajectory`
the whole pipeline without file output (``cutctl.execute.outputs`` writes it); the
optimiser and :mod:`cutctl.api` call them. Every check is made before anything moves.
Nothing here raises for an unsafe trajectory: the result has ``ok = False`` and a
report with ``"status": "failed"`` and the reason (time, joint or axis).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from cutctl.errors import ExecutionFault, ExecutionRefused, LimitViolation, UnreachableError
from cutctl.execute.executor import Executor
from cutctl.ik import IKSettings, make_backend, track_pose_trajectory
from cutctl.ik.track import IKTrackingResult
from cutctl.motion import TaskLimits, TimedTrajectory, time_excision
from cutctl.report.errors import PoseErrors, error_stats, pose_errors
from cutctl.robot.checks import LimitCheck, check_joint_motion, check_torques
from cutctl.robot.execution import ExecutionRecord, JointReference
from cutctl.robot.limits import CONTROL_PERIOD_S, JointLimits, joint_limits_for
from cutctl.robot.panda import PandaModel, load_panda_model
from cutctl.sim.gains import ImpedanceGains
from cutctl.spatial import FloatArray, matrix_to_quaternion, quaternion_to_matrix
from cutctl.stats import median, percentile
from cutctl.trajectory import Trajectory

if TYPE_CHECKING:
    from cutctl.robot.config import SceneConfig
    from cutctl.robot.reach import MarginProfile
    from cutctl.robot.scene import Scene


@dataclass(frozen=True)
class ExecuteOptions:
    """How to execute a trajectory.

    Attributes:
        ik_backend: "pinocchio" (QP on daqp) or "mink".
        tissue: Tissue model kind: "cutting", "viscoelastic" or "none".
        task_limits: Cut and approach limits for the timing (None: defaults).
        ik_settings: IK gains and margins (None: defaults).
        gains: Joint impedance bandwidth and damping.
        ik_position_tolerance_m: Refuse if the IK blade position error exceeds it [m].
        ik_orientation_tolerance_rad: Refuse if the IK orientation error exceeds it [rad].
        progress: Show a progress bar while simulating.
        realism: Realism profile of the simulation, "lab" or "ideal"
            (:mod:`cutctl.sim.realism`).
        noise_seed: Seed of the simulated sensors' noise and bias (a trial's seed).
        tissue_config: Tissue configuration file (None: ``robots/tissue.toml``).
        robot_model: Whose joint limits every check uses: "panda" or "fr3" (same
            kinematics; the FR3 has its own limits, DESIGN.md).
    """

    ik_backend: str = "pinocchio"
    tissue: str = "cutting"
    task_limits: TaskLimits | None = None
    ik_settings: IKSettings | None = None
    gains: ImpedanceGains = field(default_factory=ImpedanceGains)
    ik_position_tolerance_m: float = 1e-3  # [m]
    ik_orientation_tolerance_rad: float = float(np.radians(1.0))  # [rad]
    progress: bool = False
    robot_model: str = "panda"
    realism: str = "lab"
    noise_seed: int = 0
    tissue_config: str | None = None


@dataclass
class ExecutionResult:
    """Outcome of :func:`execute_trajectory`.

    Attributes:
        ok: True if executed within every limit and tolerance.
        report: The report.json content.
        log: The log.npz arrays (empty if refused before simulating).
        timed: The timed trajectory (None if planning failed).
    """

    ok: bool
    report: dict[str, Any]
    log: dict[str, np.ndarray]
    timed: TimedTrajectory | None = None


def _pose_array(position: FloatArray, rotation_or_quat: FloatArray) -> FloatArray:
    quat = (rotation_or_quat if rotation_or_quat.shape[-1] == 4
            else matrix_to_quaternion(rotation_or_quat))
    return np.concatenate([position, quat], axis=1)


def _continuous(quat: FloatArray, reference: FloatArray) -> FloatArray:
    """Flip quaternion signs to the hemisphere of ``reference`` (sample by sample)."""
    sign = np.where(np.sum(quat * reference, axis=1) < 0.0, -1.0, 1.0)
    return quat * sign[:, None]


def _stats_us(values_us: FloatArray) -> dict[str, float]:
    if values_us.size == 0:
        return {"median": 0.0, "p99": 0.0, "max": 0.0}
    return {"median": median(values_us), "p99": percentile(values_us, 99),
            "max": float(values_us.max())}


def _refusal_report(base: dict[str, Any], error: ExecutionRefused) -> dict[str, Any]:
    report = dict(base)
    report["status"] = "failed"
    report["error"] = error.reason
    report["error_details"] = error.details
    return report


def plan_motion(trajectory: Trajectory, panda: PandaModel,
                limits: TaskLimits | None) -> TimedTrajectory:
    """Time the whole motion from the blade pose at home, at the control rate."""
    start_position, start_rotation = panda.blade_pose_phantom(panda.q_home)
    return time_excision(trajectory, start_position, matrix_to_quaternion(start_rotation),
                         limits=limits or TaskLimits(), rate_hz=1.0 / CONTROL_PERIOD_S)


def _joints_at_limits(q: FloatArray, limits: JointLimits, within: float = 0.12) -> list[int]:
    """1-based joints within ``within`` [rad] of a position limit at configuration ``q``.

    The IK keeps a 0.05 rad margin and slows joints down as they approach it, so a
    joint that blocks the task sits 0.05-0.1 rad from its limit.
    """
    near = (q - limits.q_min < within) | (limits.q_max - q < within)
    return [int(j) + 1 for j in np.flatnonzero(near)]


DIVERGENCE_FRACTION = 0.05  # [-] the IK error "leaves its usual level" above this x tolerance


def _check_ik_errors(t: FloatArray, position_error: FloatArray, orientation_error: FloatArray,
                     q_ref: FloatArray, qd_ref: FloatArray, panda: PandaModel,
                     options: ExecuteOptions) -> None:
    """Refuse at the first sample where the IK blade error leaves the tolerance.

    The message names the time, the axis (position or orientation), the error there
    and its maximum, and the cause (:func:`cutctl.robot.reach.diagnose_unreachable`)
    over the divergence: from the last sample before it whose error was under
    ``DIVERGENCE_FRACTION`` of the tolerance to it. ``details["divergence_onset_s"]``
    is the earlier of that sample and the start of the approach to the cause (its
    margin under twice the threshold): limits broken from then on are consequences.
    """
    from cutctl.robot.reach import diagnose_unreachable

    velocity_scale = (options.ik_settings.velocity_scale if options.ik_settings is not None
                      else 1.0)
    for axis, error, tolerance, scale, unit in (
            ("position", position_error, options.ik_position_tolerance_m, 1e3, "mm"),
            ("orientation", orientation_error, options.ik_orientation_tolerance_rad,
             float(np.degrees(1.0)), "deg")):
        over = error > tolerance
        if not over.any():
            continue
        k = int(np.argmax(over))
        calm = np.flatnonzero(error[:k] <= DIVERGENCE_FRACTION * tolerance)
        onset = int(calm[-1]) + 1 if calm.size else 0
        blocked = _joints_at_limits(q_ref[k], panda.limits)
        diagnosis = diagnose_unreachable(panda, t, q_ref, qd_ref, onset, k, velocity_scale)
        raise UnreachableError(
            f"blade {axis} error {error[k] * scale:.3f} {unit} exceeds the IK tolerance "
            f"{tolerance * scale:.3f} {unit} at t = {t[k]:.3f} s (max {error.max() * scale:.3f}"
            f" {unit}; {diagnosis.message})",
            {"axis": axis, "time_s": float(t[k]), f"error_{unit}": float(error[k] * scale),
             f"max_error_{unit}": float(error.max() * scale), "joints_at_limits": blocked,
             "divergence_onset_s": min(float(t[onset]), diagnosis.since_s or np.inf),
             "diagnosis": diagnosis.to_json()})


def _split_consequences(t: FloatArray, q_ref: FloatArray, full: LimitCheck, onset_s: float,
                        limits: JointLimits) -> dict[str, Any]:
    """The ``limits`` block of an IK refusal: what the reference did before the divergence.

    ``violations`` and ``max_ratio`` cover the samples before ``onset_s`` (the IK still
    tracking); whatever broke a limit from then on followed from the divergence and is
    listed under ``consequences`` (with the whole reference's ratios), not as a cause.
    """
    before = int(np.searchsorted(t, onset_s))
    tracked = (check_joint_motion(t[:before], q_ref[:before], source="q_ref", limits=limits)
               if before >= 4 else LimitCheck())
    block = tracked.to_json()
    block["until_s"] = float(onset_s)
    block["consequences"] = {
        "after_s": float(onset_s),
        "note": "limits broken after the IK diverged: consequences of the refusal's cause",
        "violations": [v.to_json() for v in full.violations if v.time_s >= onset_s],
        "max_ratio": {k: float(v) for k, v in full.max_ratio.items()}}
    return block


FLOOR_CLEARANCE_M = 0.0005  # [m] closest the blade tip may come to the phantom's floor


MAX_DURATION_S = 600.0  # [s] longest trajectory one run executes (an excision takes ~10 s)


def check_blade_depth(t: FloatArray, position: FloatArray, placement: SceneConfig,
                      what: str) -> None:
    """Refuse a blade path that would go through the phantom into its platform.

    Args:
        t: (N,) times [s].
        position: (N, 3) blade tip positions in the phantom frame [m].
        placement: The scene placement (phantom thickness).
        what: Which time base ``t`` is, for the message ("trajectory", "plan").

    Raises:
        LimitViolation: naming the first time and the depth.
    """
    floor = -float(placement.phantom_size[2]) + FLOOR_CLEARANCE_M  # [m] phantom frame
    z = position[:, 2]
    if np.any(z < floor):
        k = int(np.argmax(z < floor))
        raise LimitViolation(
            f"blade tip {-z[k] * 1e3:.2f} mm deep at t = {t[k]:.3f} s ({what} time) goes "
            f"through the {placement.phantom_size[2] * 1e3:.0f} mm phantom "
            f"(deepest allowed {-floor * 1e3:.1f} mm)",
            {"axis": "z", "time_s": float(t[k]), "depth_mm": float(-z[k] * 1e3),
             "time_base": what})


def check_duration(trajectory: Trajectory) -> None:
    """Refuse trajectories longer than :data:`MAX_DURATION_S` before planning them."""
    if trajectory.duration > MAX_DURATION_S:
        raise LimitViolation(
            f"trajectory lasts {trajectory.duration:.1f} s, longer than the "
            f"{MAX_DURATION_S:.0f} s one run executes", {"axis": "time",
                                                        "duration_s": trajectory.duration})


def _raise_on_violation(check: LimitCheck, what: str) -> None:
    if not check.ok:
        first = min(check.violations, key=lambda v: v.time_s)
        raise LimitViolation(f"{what} would break a Franka limit: {first.describe()}",
                             {"violations": [v.to_json() for v in check.violations]})


@dataclass(frozen=True)
class RunSetup:
    """Stage 0: the model, placement and MuJoCo scene a run uses.

    Attributes:
        panda: The Pinocchio model, placed (``panda.scene is config``, its home solved)
            and with the limits of ``options.robot_model``.
        config: The placement: the scene's, or the model's own.
        scene: The MuJoCo scene (None when nothing of the run needs MuJoCo).
    """

    panda: PandaModel
    config: SceneConfig
    scene: Scene | None


@dataclass(frozen=True)
class PlanStage:
    """Stage 1: the duration and depth checks and the ruckig timing.

    Attributes:
        timed: The timed trajectory at the control rate (phantom frame).
        pose_cmd: (M, 7) commanded blade poses, position [m] then quaternion (w, x, y, z).
        seconds: Wall time of the stage [s].
    """

    timed: TimedTrajectory
    pose_cmd: FloatArray
    seconds: float

    def report_sections(self) -> dict[str, Any]:
        """The report's ``plan``."""
        return {"plan": {"duration_s": float(self.timed.t[-1]), "samples": len(self.timed.t),
                         "time_scaling": self.timed.scaling.to_json()}}


@dataclass(frozen=True)
class IKStage:
    """Stage 2: the differential IK over the whole timed trajectory.

    Attributes:
        track: The IK's joint reference q_ref(t), qd_ref, qdd_ref [rad, rad/s, rad/s^2]
            (world frame poses inside).
        pose_ik: (M, 7) blade poses reached by the IK kinematics, phantom frame, the
            quaternions in the hemisphere of ``pose_cmd``'s.
        errors: Distance of ``pose_ik`` from ``pose_cmd`` per sample: position [m],
            orientation [rad].
        seconds: Wall time of the stage [s].
    """

    track: IKTrackingResult
    pose_ik: FloatArray
    errors: PoseErrors
    seconds: float

    def report_sections(self, options: ExecuteOptions) -> dict[str, Any]:
        """The report's ``ik``: backend, error statistics, solve times, tolerance."""
        return {"ik": {"backend": options.ik_backend, **error_stats(self.errors),
                       "solve_us": _stats_us(np.asarray(self.track.solve_us, dtype=float)),
                       "kernel": self.track.kernel,  # the step that ran: "c" or "python"
                       "tolerance": {"position_mm": options.ik_position_tolerance_m * 1e3,
                                     "orientation_deg": float(np.degrees(
                                         options.ik_orientation_tolerance_rad))}}}

    def log(self, plan: PlanStage) -> dict[str, np.ndarray]:
        """The IK part of log.npz (DESIGN.md): t, q_ref, qd_ref, pose_cmd, pose_ik, phase."""
        return {"t": plan.timed.t, "q_ref": self.track.q_ref, "qd_ref": self.track.qd_ref,
                "pose_cmd": plan.pose_cmd, "pose_ik": self.pose_ik,
                "phase": plan.timed.phase}


@dataclass(frozen=True)
class CheckStage:
    """Stage 3: every check on the joint reference before motion.

    Attributes:
        margins: Reach margins along q_ref (:func:`cutctl.robot.reach.margin_profile`).
        scene: The report's ``scene`` section (which placement was used).
        reference_check: The Franka limits of q_ref over the whole reference.
        limits: The report's ``limits`` (after an IK refusal: only what came before the
            divergence, the rest under ``consequences``).
        diagnosis: The cause of an IK refusal (``Diagnosis.to_json``), else None.
        refusal: Why the reference is refused (IK tolerance, a limit), or None.
        margins_seconds: Wall time of the margins [s].
    """

    margins: MarginProfile
    scene: dict[str, Any]
    reference_check: LimitCheck
    limits: dict[str, Any]
    diagnosis: dict[str, Any] | None
    refusal: ExecutionRefused | None
    margins_seconds: float

    def report_sections(self) -> dict[str, Any]:
        """The report's ``margins``, ``scene``, ``limits`` (and ``diagnosis``), in order."""
        sections: dict[str, Any] = {"margins": self.margins.summary(), "scene": self.scene,
                                    "limits": self.limits}
        if self.diagnosis is not None:
            sections["diagnosis"] = self.diagnosis
        return sections


@dataclass
class ExecutorStage:
    """Stage 4: the executor's run of the checked reference.

    Attributes:
        executor: The executor's name ("simulation", a robot's).
        record: What it measured: the whole run, or the part before a stop (None when
            it stopped before the first tick or refused to start).
        refusal: Why it stopped (fault, lost connection, ...), or None.
    """

    executor: str
    record: ExecutionRecord | None
    refusal: ExecutionRefused | None


@dataclass
class CheckedRun:
    """Stages 0-3 composed (:func:`run_checks`): everything made before motion.

    Attributes:
        setup: Model, placement and scene.
        report: The report so far (``status`` "failed" once refused).
        log: The IK log with the margins (empty when refused before the IK).
        plan: Stage 1 (None when refused before or during it).
        ik: Stage 2 (None when refused before it).
        checks: Stage 3 (None when refused before it).
        refusal: The refusal, or None when every check passed.
        stage_s: Wall times of the stages so far [s].
        wall_start: ``time.perf_counter()`` at the start of the run [s].
    """

    setup: RunSetup
    report: dict[str, Any]
    log: dict[str, np.ndarray]
    plan: PlanStage | None = None
    ik: IKStage | None = None
    checks: CheckStage | None = None
    refusal: ExecutionRefused | None = None
    stage_s: dict[str, float] = field(default_factory=dict)
    wall_start: float = 0.0

    @property
    def ok(self) -> bool:
        """True when every check before motion passed."""
        return self.refusal is None

    def result(self) -> ExecutionResult:
        """This as an :class:`ExecutionResult` (a dry run's, or a refusal's)."""
        report = self.report if self.refusal is None else _refusal_report(self.report,
                                                                          self.refusal)
        return ExecutionResult(self.ok, report, self.log,
                               None if self.plan is None else self.plan.timed)


def prepare_run(options: ExecuteOptions, panda: PandaModel | None = None,
                scene: Scene | None = None, needs_scene: bool = False) -> RunSetup:
    """Stage 0: place the model and, if ``needs_scene`` or the mink IK, build a scene.

    The placement is the scene's if one is given, else ``panda.scene``; a placement
    read without a home gets one solved by static IK. The limits are those of
    ``options.robot_model`` (the FR3: the same model, its own limits).
    """
    panda = panda or load_panda_model()
    config = scene.config if scene is not None else panda.scene
    if panda.scene is not config:  # the scene places the phantom and the home
        panda = panda.with_scene(config)
    if not np.all(np.isfinite(panda.q_home)):  # a scene read without a home: solve one
        from cutctl.robot.reach import resolve_scene_config

        panda = panda.with_scene(resolve_scene_config(panda, config))
        config = panda.scene  # the placement with its home (the report says it was solved)
    if scene is None and (options.ik_backend == "mink" or needs_scene):
        from cutctl.robot.scene import build_scene

        scene = build_scene(config=config)
    if panda.limits.robot_model != options.robot_model:
        panda = replace(panda, limits=joint_limits_for(options.robot_model))
    return RunSetup(panda, config, scene)


def plan_stage(trajectory: Trajectory, setup: RunSetup, options: ExecuteOptions) -> PlanStage:
    """Stage 1: the duration and depth checks, the timing, and the same depth check on
    the plan (the spline through the samples can overshoot between them).

    Raises:
        LimitViolation: too long, or the blade goes through the phantom.
    """
    start = time.perf_counter()
    check_duration(trajectory)
    check_blade_depth(trajectory.t, trajectory.position, setup.config, "trajectory")
    timed = plan_motion(trajectory, setup.panda, options.task_limits)
    check_blade_depth(timed.t, timed.position, setup.config, "plan")
    return PlanStage(timed, _pose_array(timed.position, timed.quaternion),
                     time.perf_counter() - start)


def ik_stage(plan: PlanStage, setup: RunSetup, options: ExecuteOptions) -> IKStage:
    """Stage 2: differential IK over the timed trajectory, in the world frame.

    Phantom to world: p_w = R p + o, R_w = R R_p (R = Rz(yaw)); the reached poses are
    brought back to the phantom frame for the log and the errors.
    """
    start = time.perf_counter()
    config, panda, timed = setup.config, setup.panda, plan.timed
    rotations = config.rotate_phantom_to_world(quaternion_to_matrix(timed.quaternion))
    backend = make_backend(options.ik_backend, panda=panda, scene=setup.scene,
                           settings=options.ik_settings)
    track = track_pose_trajectory(backend, config.transform_phantom_to_world(timed.position),
                                  rotations,
                                  config.rotate_phantom_to_world(timed.linear_velocity),
                                  config.rotate_phantom_to_world(timed.angular_velocity),
                                  panda.q_home, CONTROL_PERIOD_S, panda=panda)
    seconds = time.perf_counter() - start
    quat_ik = track.pose_ik[:, 3:]
    if config.rotated:
        quat_ik = matrix_to_quaternion(config.rotate_world_to_phantom(
            quaternion_to_matrix(quat_ik)))
    pose_ik = _pose_array(config.transform_world_to_phantom(track.pose_ik[:, :3]), quat_ik)
    pose_ik[:, 3:] = _continuous(pose_ik[:, 3:], plan.pose_cmd[:, 3:])
    return IKStage(track, pose_ik, pose_errors(plan.pose_cmd, pose_ik), seconds)


def check_stage(plan: PlanStage, ik: IKStage, setup: RunSetup,
                options: ExecuteOptions) -> CheckStage:
    """Stage 3: reach margins, the IK tolerance and the Franka limits of q_ref.

    The limits are checked on the commanded samples themselves, by backward differences
    as a real Franka sees consecutive commands (the central differences in qd_ref and
    qdd_ref, the controller's feedforward, are blind to sample-to-sample chatter). The
    IK tolerance is checked first: a divergence is the cause, and limits broken after
    it are its consequences (:func:`_split_consequences`).
    """
    from cutctl.robot.reach import margin_profile

    t, q_ref, panda = plan.timed.t, ik.track.q_ref, setup.panda
    start = time.perf_counter()
    margins = margin_profile(panda, t, q_ref)  # every 10 ms; interpolated into the log
    margins_seconds = time.perf_counter() - start
    reference_check = check_joint_motion(t, q_ref, source="q_ref", limits=panda.limits)
    limits = reference_check.to_json()
    diagnosis = None
    refusal: ExecutionRefused | None = None
    try:
        _check_ik_errors(t, ik.errors.position, ik.errors.orientation, q_ref,
                         ik.track.qd_ref, panda, options)
        _raise_on_violation(reference_check, "the joint reference q_ref")
    except UnreachableError as unreachable:
        diagnosis = unreachable.details["diagnosis"]
        limits = _split_consequences(t, q_ref, reference_check,
                                     unreachable.details["divergence_onset_s"], panda.limits)
        refusal = unreachable
    except ExecutionRefused as refused:
        refusal = refused
    return CheckStage(margins, _scene_section(setup.config), reference_check, limits,
                      diagnosis, refusal, margins_seconds)


def executor_stage(plan: PlanStage, ik: IKStage, setup: RunSetup, options: ExecuteOptions,
                   executor: Executor | None = None) -> ExecutorStage:
    """Stage 4: run the checked reference on ``executor`` (default: the MuJoCo simulation
    with ``options``' tissue, gains, realism and noise seed, on ``setup.scene``).

    A stop part-way (:class:`ExecutionFault`) keeps what was measured until then.
    """
    if executor is None:
        from cutctl.sim.executor import SimExecutor

        assert setup.scene is not None  # prepare_run builds one for the default executor
        executor = SimExecutor(setup.scene, tissue=options.tissue, gains=options.gains,
                               realism=options.realism, noise_seed=options.noise_seed,
                               tissue_config=options.tissue_config)
    track = ik.track
    reference = JointReference(plan.timed.t, track.q_ref, track.qd_ref, track.qdd_ref)
    try:
        record = executor.run(reference, progress=options.progress)
    except ExecutionRefused as refused:
        partial = refused.record if isinstance(refused, ExecutionFault) else None
        kept = partial if isinstance(partial, ExecutionRecord) and len(partial.t) > 0 else None
        return ExecutorStage(executor.name, kept, refused)
    return ExecutorStage(executor.name, record, None)


def run_checks(trajectory: Trajectory, options: ExecuteOptions | None = None,
               panda: PandaModel | None = None, scene: Scene | None = None,
               needs_scene: bool = False) -> CheckedRun:
    """Stages 0-3 composed: plan, IK and every check made before motion.

    Never raises for an unsafe trajectory: the refusal is in the result (and its
    report, ``"status": "failed"``).
    """
    options = options or ExecuteOptions()
    wall_start = time.perf_counter()
    setup = prepare_run(options, panda, scene, needs_scene)
    report: dict[str, Any] = {
        "status": "ok", "error": None, "robot_model": options.robot_model,
        "trajectory": {"samples": len(trajectory), "duration_s": trajectory.duration,
                       "rho": trajectory.rho, "seed": trajectory.seed},
    }
    run = CheckedRun(setup, report, {}, wall_start=wall_start)
    try:
        run.plan = plan_stage(trajectory, setup, options)
    except ExecutionRefused as refused:  # no log, no timing: nothing was computed
        run.refusal = refused
        return run
    run.stage_s["plan_s"] = run.plan.seconds
    report.update(run.plan.report_sections())
    run.ik = ik_stage(run.plan, setup, options)
    run.stage_s["ik_s"] = run.ik.seconds
    report.update(run.ik.report_sections(options))
    run.log.update(run.ik.log(run.plan))
    run.checks = check_stage(run.plan, run.ik, setup, options)
    run.log.update(run.checks.margins.resampled(run.plan.timed.t))
    run.stage_s["margins_s"] = run.checks.margins_seconds
    report.update(run.checks.report_sections())
    run.refusal = run.checks.refusal
    if run.refusal is not None:
        run.stage_s["total_s"] = time.perf_counter() - wall_start
        report["timing"] = {"stages": run.stage_s}
    return run


def check_trajectory(trajectory: Trajectory, options: ExecuteOptions | None = None,
                     panda: PandaModel | None = None,
                     scene: Scene | None = None) -> ExecutionResult:
    """A dry run (``cutctl check``): stages 0-3, nothing simulated or moved.

    Returns:
        The result: ok when nothing was refused; the log holds the IK part and the
        margins (none when refused before the IK).
    """
    run = run_checks(trajectory, options, panda, scene)
    if run.ok:
        run.stage_s["total_s"] = time.perf_counter() - run.wall_start
        run.report["executor"] = "none (dry run: nothing simulated or moved)"
        run.report["timing"] = {"stages": run.stage_s}
    return run.result()


def execute_trajectory(trajectory: Trajectory, options: ExecuteOptions | None = None,
                       panda: PandaModel | None = None,
                       scene: Scene | None = None,
                       executor: Executor | None = None,
                       dry_run: bool = False) -> ExecutionResult:
    """Plan, solve IK for, check and execute ``trajectory`` (phantom frame): the stages
    :func:`run_checks` (plan, IK, checks), :func:`executor_stage` and
    :func:`execution_report`.

    Args:
        trajectory: Blade pose trajectory in the phantom frame.
        options: Execution options.
        panda: Pinocchio model (default: the cached Panda); without ``scene`` its
            ``scene`` is the run's placement.
        scene: MuJoCo scene; its placement is the run's. Without one, a scene is built
            for the placement only if something here needs MuJoCo: the default executor
            or the mink IK (an executor given here, a dry run and the Pinocchio IK do
            not).
        executor: Who executes the checked reference (default: the MuJoCo simulation
            with ``options.tissue`` and ``options.gains``).
        dry_run: Stop after every check made before motion (:func:`check_trajectory`).

    Returns:
        The result; ``ok`` is False (and ``report["status"] == "failed"``) when the
        trajectory was refused (IK tolerance or a joint limit on the reference) or
        when the executed robot broke a limit.
    """
    options = options or ExecuteOptions()
    if dry_run:
        return check_trajectory(trajectory, options, panda, scene)
    run = run_checks(trajectory, options, panda, scene, needs_scene=executor is None)
    if not run.ok:
        return run.result()
    assert run.plan is not None and run.ik is not None and run.checks is not None
    stage = executor_stage(run.plan, run.ik, run.setup, options, executor)
    return execution_report(run, stage)


def execution_report(run: CheckedRun, stage: ExecutorStage) -> ExecutionResult:
    """Stage 5: the report and log of an executed run (stages 0-4).

    The executed robot's limits (velocity from the measured q, qd; torques and their
    rate) are merged with the reference's; a broken one or a saturated torque makes
    the run "failed" naming the first.
    """
    assert run.plan is not None and run.checks is not None
    report, log, stage_s = run.report, run.log, run.stage_s
    t, pose_cmd, panda = run.plan.timed.t, run.plan.pose_cmd, run.setup.panda
    record = stage.record
    if stage.refusal is not None:
        stage_s["total_s"] = time.perf_counter() - run.wall_start
        report["timing"] = {"stages": stage_s}
        report["executor"] = stage.executor
        if record is None and isinstance(stage.refusal, ExecutionFault) and isinstance(
                stage.refusal.record, ExecutionRecord):  # a robot's approach, as measured
            log.update(_approach_log(stage.refusal.record))
        if record is not None:  # stopped mid-run
            m = len(record.t)
            log.update({key: value[:m] for key, value in log.items()})
            report.update(_execution_sections(record, pose_cmd[:m]))
            log.update(_record_log(record))
        return ExecutionResult(False, _refusal_report(report, stage.refusal), log,
                               run.plan.timed)
    assert record is not None
    stage_s["sim_s"] = record.wall_s  # the executor's own run (simulated or real)
    report["executor"] = stage.executor
    if "realism" in record.report:  # the simulation's profile, seed and drawn sensor bias
        report["realism"] = record.report.pop("realism")
    if "tissue" in record.report:  # the tissue configuration file, its digest, the phantom
        report["tissue"] = record.report.pop("tissue")
    report.update(_execution_sections(record, pose_cmd))
    sim_check = check_joint_motion(t, record.q, record.qd,
                                   source=f"{stage.executor} execution",
                                   limits=panda.limits, derivatives=("velocity",))
    torque_check = check_torques(t, record.tau, record.tau_initial, limits=panda.limits,
                                 rate_of=record.extra.get("tau_desired"),
                                 rate_binds=record.report.get("torque_rate_binds", True),
                                 rate_dt=record.extra.get("robot_dt"))
    limits = run.checks.reference_check.merge(torque_check).merge(sim_check)
    report["limits"] = limits.to_json()
    report["limits"]["simulated"] = sim_check.to_json()
    log.update(_record_log(record))
    ok = limits.ok and not record.torque_saturated
    if not ok:
        violations = limits.violations
        report["status"] = "failed"
        report["error"] = (f"the {stage.executor} execution broke a Franka limit: "
                           + (min(violations, key=lambda v: v.time_s).describe() if violations
                              else "commanded torque saturated"))
    stage_s["total_s"] = time.perf_counter() - run.wall_start
    sim_duration = float(t[-1] - t[0]) + CONTROL_PERIOD_S
    report["timing"] = {
        "sim_s": sim_duration, "wall_s": record.wall_s,
        "realtime_factor": sim_duration / record.wall_s if record.wall_s > 0 else 0.0,
        "stages": stage_s,
        "loop_us_per_tick": {part: median(ns) / 1e3
                             for part, ns in record.part_ns.items()},
    }
    return ExecutionResult(ok, report, log, run.plan.timed)


def _record_log(record: ExecutionRecord) -> dict[str, np.ndarray]:
    """The executed part of log.npz: q, qd, tau, pose_sim, force, torque, in_tissue, and
    a robot run's measured approach and F/T sensor keys."""
    return {"q": record.q, "qd": record.qd, "tau": record.tau, "pose_sim": record.pose_sim,
            "force": record.force, "torque": record.torque, "in_tissue": record.in_tissue,
            **_ft_log(record), **_approach_log(record)}


def _approach_log(record: ExecutionRecord) -> dict[str, np.ndarray]:
    """A robot run's approach to the start, as measured (``outputs.APPROACH_LOG_KEYS``)."""
    return {key: value for key, value in record.extra.items() if key.startswith("approach_")}


def _scene_section(config: SceneConfig) -> dict[str, Any]:
    """The report's ``scene``: which placement the run used."""
    return {"file": config.source, "phantom_position_m": config.phantom_position.tolist(),
            "phantom_yaw_deg": float(np.degrees(config.phantom_yaw)),
            "phantom_yaw_rad": float(config.phantom_yaw),  # lossless, for the replay
            "home_solved": config.home_solved}


def _ft_log(record: ExecutionRecord) -> dict[str, np.ndarray]:
    """A robot run's F/T sensor keys (``ft_*``: ``outputs.FT_LOG_KEYS``), where it had a
    sensor."""
    return {key: value for key, value in record.extra.items() if key.startswith("ft_")}


def _execution_sections(record: ExecutionRecord, pose_cmd: FloatArray) -> dict[str, Any]:
    pose_sim = record.pose_sim.copy()
    pose_sim[:, 3:] = _continuous(pose_sim[:, 3:], pose_cmd[:, 3:])
    record.pose_sim = pose_sim
    errors = pose_errors(pose_cmd, pose_sim)
    in_tissue = record.in_tissue
    cutting = -record.force[:, 0]
    magnitude = np.linalg.norm(record.force, axis=1)
    execution = error_stats(errors)
    execution["free_space"] = error_stats(errors, ~in_tissue)
    execution["in_tissue"] = error_stats(errors, in_tissue)
    execution.update({k: v for k, v in record.report.items() if k != "tissue_model"})
    force = {
        "peak_N": float(magnitude.max()) if magnitude.size else 0.0,
        "mean_N": float(magnitude[in_tissue].mean()) if in_tissue.any() else 0.0,
        "cutting_direction": {
            "peak_N": float(cutting.max()) if cutting.size else 0.0,
            "mean_N": float(cutting[in_tissue].mean()) if in_tissue.any() else 0.0},
        "in_tissue_s": float(in_tissue.sum() * CONTROL_PERIOD_S),
        "tissue_model": record.report.get("tissue_model"),
    }
    if "ft" in record.report:  # a robot run: which force source (cutctl.fci.force)
        force["source"] = record.report["ft"].get("source")
        force["coarse"] = record.report["ft"].get("coarse")
    return {"execution": execution, "force": force}

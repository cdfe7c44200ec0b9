"""Faithful execution of a blade trajectory: plan -> IK -> checks -> executor -> report.

``execute_trajectory`` is the whole ``cutctl execute`` pipeline without file
output (``cutctl.execute.outputs`` writes it); the optimiser calls it directly.
Every check is made before anything moves; the joint reference then goes to an
executor (:mod:`cutctl.execute.executor`): the MuJoCo simulation by default, or a
Franka over the FCI. It never raises for an unsafe trajectory: the result has
``ok = False`` and a report with ``"status": "failed"`` and the reason (time,
joint or axis).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from cutctl.errors import ExecutionFault, ExecutionRefused, LimitViolation, UnreachableError
from cutctl.execute.executor import Executor
from cutctl.ik import IKSettings, make_backend, track_pose_trajectory
from cutctl.motion import TaskLimits, TimedTrajectory, time_excision
from cutctl.report.errors import error_stats, pose_errors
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


def execute_trajectory(trajectory: Trajectory, options: ExecuteOptions | None = None,
                       panda: PandaModel | None = None,
                       scene: Scene | None = None,
                       executor: Executor | None = None,
                       dry_run: bool = False,
                       placement: SceneConfig | None = None) -> ExecutionResult:
    """Plan, solve IK for, check and execute ``trajectory`` (phantom frame).

    Args:
        trajectory: Blade pose trajectory in the phantom frame.
        options: Execution options.
        panda: Pinocchio model (default: the cached Panda).
        scene: MuJoCo scene; its placement is the run's. Without one, the run's
            placement is ``placement`` (default: ``panda.scene``), and a scene is built
            for it only if something here needs MuJoCo: the default executor or the mink
            IK (an executor given here, a dry run and the Pinocchio IK do not).
        executor: Who executes the checked reference (default: the MuJoCo simulation
            with ``options.tissue`` and ``options.gains``).
        dry_run: Stop after every check made before motion (``cutctl check``): the
            result is ok when nothing was refused, and has no simulated log keys.
        placement: The scene placement when no ``scene`` is given.

    Returns:
        The result; ``ok`` is False (and ``report["status"] == "failed"``) when the
        trajectory was refused (IK tolerance or a joint limit on the reference) or
        when the simulated robot broke a limit.
    """
    options = options or ExecuteOptions()
    wall_start = time.perf_counter()
    panda = panda or load_panda_model()
    config = (scene.config if scene is not None
              else placement if placement is not None else panda.scene)
    if panda.scene is not config:  # the scene places the phantom and the home
        panda = panda.with_scene(config)
    if not np.all(np.isfinite(panda.q_home)):  # a scene read without a home: solve one
        from cutctl.robot.reach import resolve_scene_config

        panda = panda.with_scene(resolve_scene_config(panda, config))
        config = panda.scene  # the placement with its home (the report says it was solved)
    if scene is None and (options.ik_backend == "mink" or (executor is None and not dry_run)):
        from cutctl.robot.scene import build_scene

        scene = build_scene(config=config)
    if panda.limits.robot_model != options.robot_model:  # the FR3: same model, own limits
        panda = replace(panda, limits=joint_limits_for(options.robot_model))
    stage_s: dict[str, float] = {}
    report: dict[str, Any] = {
        "status": "ok", "error": None, "robot_model": options.robot_model,
        "trajectory": {"samples": len(trajectory), "duration_s": trajectory.duration,
                       "rho": trajectory.rho, "seed": trajectory.seed},
    }
    log: dict[str, np.ndarray] = {}

    # 1. Duration and workspace checks, timing, and the same depth check on the plan
    #    (the spline through the samples can overshoot between them).
    t0 = time.perf_counter()
    try:
        check_duration(trajectory)
        check_blade_depth(trajectory.t, trajectory.position, config, "trajectory")
        timed = plan_motion(trajectory, panda, options.task_limits)
        check_blade_depth(timed.t, timed.position, config, "plan")
    except ExecutionRefused as refused:
        return ExecutionResult(False, _refusal_report(report, refused), log, None)
    stage_s["plan_s"] = time.perf_counter() - t0
    report["plan"] = {"duration_s": float(timed.t[-1]), "samples": len(timed.t),
                      "time_scaling": timed.scaling.to_json()}
    t = timed.t
    pose_cmd = _pose_array(timed.position, timed.quaternion)

    # 2. Differential IK over the whole timed trajectory (world frame).
    t0 = time.perf_counter()
    # phantom -> world: p_w = R p + o, R_w = R R_p (R = Rz(yaw))
    rotations = config.rotate_phantom_to_world(quaternion_to_matrix(timed.quaternion))
    backend = make_backend(options.ik_backend, panda=panda, scene=scene,
                           settings=options.ik_settings)
    ik = track_pose_trajectory(backend, config.transform_phantom_to_world(timed.position),
                               rotations,
                               config.rotate_phantom_to_world(timed.linear_velocity),
                               config.rotate_phantom_to_world(timed.angular_velocity),
                               panda.q_home, CONTROL_PERIOD_S, panda=panda)
    stage_s["ik_s"] = time.perf_counter() - t0
    quat_ik = ik.pose_ik[:, 3:]
    if config.rotated:
        quat_ik = matrix_to_quaternion(config.rotate_world_to_phantom(
            quaternion_to_matrix(quat_ik)))
    pose_ik = _pose_array(config.transform_world_to_phantom(ik.pose_ik[:, :3]), quat_ik)
    pose_ik[:, 3:] = _continuous(pose_ik[:, 3:], pose_cmd[:, 3:])
    ik_errors = pose_errors(pose_cmd, pose_ik)
    report["ik"] = {"backend": options.ik_backend, **error_stats(ik_errors),
                    "solve_us": _stats_us(np.asarray(ik.solve_us, dtype=float)),
                    "kernel": ik.kernel,  # the step that ran: "c" or "python"
                    "tolerance": {"position_mm": options.ik_position_tolerance_m * 1e3,
                                  "orientation_deg": float(np.degrees(
                                      options.ik_orientation_tolerance_rad))}}
    log.update(t=t, q_ref=ik.q_ref, qd_ref=ik.qd_ref, pose_cmd=pose_cmd, pose_ik=pose_ik,
               phase=timed.phase)
    # Reach margins along the reference (every 10 ms; interpolated into the log).
    t0 = time.perf_counter()
    from cutctl.robot.reach import margin_profile

    margins = margin_profile(panda, t, ik.q_ref)
    report["margins"] = margins.summary()
    log.update(margins.resampled(t))
    stage_s["margins_s"] = time.perf_counter() - t0
    report["scene"] = _scene_section(config)
    # Limits on the commanded samples themselves, by backward differences as a real
    # Franka sees consecutive commands (the central differences in qd_ref/qdd_ref, the
    # controller's feedforward, are blind to sample-to-sample chatter).
    reference_check = check_joint_motion(t, ik.q_ref, source="q_ref", limits=panda.limits)
    report["limits"] = reference_check.to_json()
    try:
        try:
            _check_ik_errors(t, ik_errors.position, ik_errors.orientation, ik.q_ref,
                             ik.qd_ref, panda, options)
        except UnreachableError as unreachable:
            # The first cause is the IK's; limits broken after it diverged followed from it.
            report["diagnosis"] = unreachable.details["diagnosis"]
            report["limits"] = _split_consequences(
                t, ik.q_ref, reference_check, unreachable.details["divergence_onset_s"],
                panda.limits)
            raise
        _raise_on_violation(reference_check, "the joint reference q_ref")
    except ExecutionRefused as refused:
        stage_s["total_s"] = time.perf_counter() - wall_start
        report["timing"] = {"stages": stage_s}
        return ExecutionResult(False, _refusal_report(report, refused), log, timed)
    if dry_run:
        stage_s["total_s"] = time.perf_counter() - wall_start
        report["executor"] = "none (dry run: nothing simulated or moved)"
        report["timing"] = {"stages": stage_s}
        return ExecutionResult(True, report, log, timed)

    # 3. Execution: simulation under torque control with the blade in the tissue, or a
    #    real robot.
    if executor is None:
        from cutctl.sim.executor import SimExecutor

        assert scene is not None  # built above for the default executor
        executor = SimExecutor(scene, tissue=options.tissue, gains=options.gains,
                               realism=options.realism, noise_seed=options.noise_seed,
                               tissue_config=options.tissue_config)
    reference = JointReference(t, ik.q_ref, ik.qd_ref, ik.qdd_ref)
    try:
        record = executor.run(reference, progress=options.progress)
    except ExecutionRefused as refused:
        stage_s["total_s"] = time.perf_counter() - wall_start
        report["timing"] = {"stages": stage_s}
        report["executor"] = executor.name
        partial = refused.record if isinstance(refused, ExecutionFault) else None
        if isinstance(partial, ExecutionRecord) and len(partial.t) > 0:  # stopped mid-run
            m = len(partial.t)
            log.update({key: value[:m] for key, value in log.items()})
            report.update(_execution_sections(partial, pose_cmd[:m]))
            log.update(q=partial.q, qd=partial.qd, tau=partial.tau, pose_sim=partial.pose_sim,
                       force=partial.force, torque=partial.torque,
                       in_tissue=partial.in_tissue)
        return ExecutionResult(False, _refusal_report(report, refused), log, timed)
    stage_s["sim_s"] = record.wall_s  # the executor's own run (simulated or real)
    report["executor"] = executor.name
    if "realism" in record.report:  # the simulation's profile, seed and drawn sensor bias
        report["realism"] = record.report.pop("realism")
    if "tissue" in record.report:  # the tissue configuration file, its digest, the phantom
        report["tissue"] = record.report.pop("tissue")
    report.update(_execution_sections(record, pose_cmd))
    sim_check = check_joint_motion(t, record.q, record.qd, source=f"{executor.name} execution",
                                   limits=panda.limits, derivatives=("velocity",))
    torque_check = check_torques(t, record.tau, record.tau_initial, limits=panda.limits,
                                 rate_of=record.extra.get("tau_desired"),
                                 rate_binds=record.report.get("torque_rate_binds", True),
                                 rate_dt=record.extra.get("robot_dt"))
    limits = reference_check.merge(torque_check).merge(sim_check)
    report["limits"] = limits.to_json()
    report["limits"]["simulated"] = sim_check.to_json()
    log.update(q=record.q, qd=record.qd, tau=record.tau, pose_sim=record.pose_sim,
               force=record.force, torque=record.torque, in_tissue=record.in_tissue)
    ok = limits.ok and not record.torque_saturated
    if not ok:
        violations = limits.violations
        report["status"] = "failed"
        report["error"] = (f"the {executor.name} execution broke a Franka limit: "
                           + (min(violations, key=lambda v: v.time_s).describe() if violations
                              else "commanded torque saturated"))
    stage_s["total_s"] = time.perf_counter() - wall_start
    sim_duration = float(t[-1] - t[0]) + CONTROL_PERIOD_S
    report["timing"] = {
        "sim_s": sim_duration, "wall_s": record.wall_s,
        "realtime_factor": sim_duration / record.wall_s if record.wall_s > 0 else 0.0,
        "stages": stage_s,
        "loop_us_per_tick": {part: median(ns) / 1e3
                             for part, ns in record.part_ns.items()},
    }
    return ExecutionResult(ok, report, log, timed)


def _scene_section(config: SceneConfig) -> dict[str, Any]:
    """The report's ``scene``: which placement the run used."""
    return {"file": config.source, "phantom_position_m": config.phantom_position.tolist(),
            "phantom_yaw_deg": float(np.degrees(config.phantom_yaw)),
            "phantom_yaw_rad": float(config.phantom_yaw),  # lossless, for the replay
            "home_solved": config.home_solved}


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
    return {"execution": execution, "force": force}

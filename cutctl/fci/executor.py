"""The ``fci`` executor: a checked joint reference run on a Franka at its 1 kHz cycle.

One run, in this order (nothing moves before step 5):

1. probe and connect (:mod:`cutctl.fci.connection`): a silent host is refused within
   3 s, libfranka's real-time refusal names ``--no-realtime``;
2. read the robot's state: it must be idle and free of errors;
3. plan the approach from the measured q to the reference's start
   (:mod:`cutctl.fci.approach`) and check it against the robot model's limits;
4. ask for confirmation (``confirm``; the command line prompts or takes ``--yes``),
   then set the collision thresholds and the scalpel payload (:mod:`cutctl.fci.payload`);
5. one control session of approach + excision at the robot's cycle:
   ``readOnce`` -> command -> ``writeOnce``, with ``motion_finished`` on the last sample.
   ``position``: the reference q_ref goes to the robot's joint impedance controller;
   ``torque``: cutctl's joint impedance law (:mod:`cutctl.fci.control`) with libfranka's
   ``Model`` for M(q) and the Coriolis torque; the robot compensates gravity.

Sample k of the log is the state read at tick k (before its command, as in the
simulation). Per tick only the state is copied into preallocated arrays; the blade
pose (the same Pinocchio model as the IK, at the measured q) and the external wrench
in the blade frame are computed after the motion. The garbage collector is paused
during the session (a collection can take milliseconds).

Faults. A libfranka control or network exception (a reflex, a lost connection: libfranka
notices a robot that stops sending within its 1 s UDP timeout) or Ctrl-C stops the
motion at once (Ctrl-C: ``Robot.stop``; after a fault the robot has already stopped
itself). The state measured until then is kept: :class:`cutctl.errors.ExecutionFault`
carries it, with libfranka's error on one line, and the pipeline writes a failed
report with the partial log (exit 3). That holds for a real-time exception raised once
the session has started, and for a second Ctrl-C while the robot is being stopped.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cutctl.errors import ExecutionFault, ExecutionRefused, InputError
from cutctl.fci.approach import ApproachSettings, check_approach, plan_approach
from cutctl.fci.connection import (
    CONNECT_TIMEOUT_S,
    connect,
    import_pylibfranka,
    libfranka_message,
    one_line,
    realtime_refusal,
)
from cutctl.fci.control import ImpedanceLawGains, TorqueImpedanceLaw, margin_report
from cutctl.fci.payload import (
    CollisionThresholds,
    flange_to_stiffness,
    scalpel_payload,
    wrench_at_mount_in_blade,
)
from cutctl.robot.execution import ExecutionRecord, JointReference
from cutctl.robot.panda import PandaModel
from cutctl.spatial import FloatArray, matrix_to_quaternion
from cutctl.stats import median, percentile

CONTROL_MODES = ("position", "torque")
# Joint stiffness of the robot's internal joint impedance controller in position mode
# [N m/rad] (libfranka's example default, examples_common.cpp).
JOINT_IMPEDANCE = (3000.0, 3000.0, 3000.0, 2500.0, 2500.0, 2000.0, 2000.0)
TICK_PARTS = ("control", "model", "write", "wait")
# [rad/s] the largest joint speed of a robot "at rest" before motion: above a held joint's
# chatter (franka-sim's idle hold keeps joint 7 at +-0.08 rad/s), far below the motion a
# reflex leaves behind (franka-sim: 2.4 rad/s on joint 1 right after the abort).
REST_SPEED = 0.2


@dataclass(frozen=True)
class FciSettings:
    """How to run on the robot.

    Attributes:
        control: "position" (robot's joint impedance) or "torque" (cutctl's law).
        realtime: Enforce real-time scheduling (False: ``--no-realtime``).
        gains: Bandwidth and damping of the torque-mode law.
        approach: Fractions of the limits for the approach to the start.
        collision: Collision thresholds set before motion.
        connect_timeout_s: A host that does not accept the connection by then is refused.
        break_velocity_limit: Tests only (hidden ``--test-break-velocity-limit``): 0.2 s
            into the excision the command takes joint 1 to 1.2 x its velocity limit
            (:func:`_break_velocity_limit`), for the robot to stop as its reflexes do.
    """

    control: str = "position"
    realtime: bool = True
    gains: ImpedanceLawGains = field(default_factory=ImpedanceLawGains)
    approach: ApproachSettings = field(default_factory=ApproachSettings)
    collision: CollisionThresholds = field(default_factory=CollisionThresholds)
    connect_timeout_s: float = CONNECT_TIMEOUT_S  # [s]
    break_velocity_limit: bool = False

    def __post_init__(self) -> None:
        if self.control not in CONTROL_MODES:
            raise InputError(f"--control must be one of {', '.join(CONTROL_MODES)}, "
                             f"got {self.control!r}")


def _stats_us(ns: np.ndarray) -> dict[str, float]:
    if ns.size == 0:
        return {"median": 0.0, "p99": 0.0, "max": 0.0}
    us = ns / 1e3
    return {"median": median(us), "p99": percentile(us, 99),
            "max": float(us.max())}


@dataclass
class _Session:
    """Preallocated buffers of one control session (approach + excision), M ticks."""

    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    tau_desired: np.ndarray  # tau_J_d read back from the robot (torque mode) [N m]
    tau_command: np.ndarray  # the torque cutctl sent at each tick (torque mode) [N m]
    wrench: np.ndarray
    success_rate: np.ndarray
    robot_dt: np.ndarray
    part_ns: dict[str, np.ndarray]
    ticks: int = 0  # samples filled

    @classmethod
    def allocate(cls, m: int) -> _Session:
        return cls(np.zeros((m, 7)), np.zeros((m, 7)), np.zeros((m, 7)), np.zeros((m, 7)),
                   np.zeros((m, 7)), np.zeros((m, 6)),
                   np.zeros(m), np.zeros(m),
                   {part: np.zeros(m, dtype=np.int64) for part in TICK_PARTS})


@dataclass
class FciExecutor:
    """Executes a checked reference on a Franka over the FCI (see the module docstring).

    Attributes:
        host: The robot's FCI address.
        panda: The Pinocchio model with the chosen robot model's limits (blade pose,
            payload, checks).
        settings: Control mode, real time, gains, approach, thresholds.
        confirm: Asked with a one-paragraph summary after the approach is planned and
            before anything moves; motion only if it returns True.
    """

    host: str
    panda: PandaModel
    settings: FciSettings = field(default_factory=FciSettings)
    confirm: Callable[[str], bool] | None = None
    name: str = "fci"

    def run(self, reference: JointReference, progress: bool = False) -> ExecutionRecord:
        """Approach the start, execute ``reference``, and return what the robot measured.

        Raises:
            ExecutionRefused: refused before any motion (connection, real time, robot
                state, approach limits, not confirmed).
            ExecutionFault: stopped mid-motion; ``record`` holds the log until then.
        """
        franka = import_pylibfranka()
        settings = self.settings
        robot = connect(self.host, settings.realtime, settings.connect_timeout_s)
        try:
            return self._run_connected(franka, robot, reference)
        finally:
            del robot  # closes the connection

    def _run_connected(self, franka: Any, robot: Any,
                       reference: JointReference) -> ExecutionRecord:
        settings, limits = self.settings, self.panda.limits
        try:
            state = robot.read_once()
        except Exception as exc:  # pylibfranka raises its own (non-Python) hierarchy
            raise ExecutionRefused(f"cannot read the state of robot {self.host}: "
                                   f"{one_line(exc)}; nothing moved",
                                   {"stage": "read_state"}) from exc
        errors = str(state.current_errors)
        if state.robot_mode not in (franka.RobotMode.Idle,) or errors not in ("[]", ""):
            raise ExecutionRefused(
                f"robot {self.host} is not ready (mode {state.robot_mode.name}, errors "
                f"{errors}): release the brakes, clear errors in Desk and unlock the "
                f"emergency stop; nothing moved", {"stage": "read_state",
                                                   "robot_mode": state.robot_mode.name,
                                                   "errors": errors})
        q_now = np.asarray(state.q, dtype=np.float64)
        speed = float(np.max(np.abs(np.asarray(state.dq, dtype=np.float64))))
        if speed > REST_SPEED:  # the approach is planned from rest: a moving start jumps
            raise ExecutionRefused(
                f"robot {self.host} is moving ({speed:.3f} rad/s on a joint, over "
                f"{REST_SPEED:g}): wait until it is at rest; nothing moved",
                {"stage": "read_state", "max_joint_speed": speed})
        approach = plan_approach(q_now, reference.q[0], limits, settings.approach)
        check_approach(approach, limits)
        payload = scalpel_payload(self.panda)
        summary = (
            f"Robot {self.host} ({limits.robot_model}, {settings.control} control): approach "
            f"{approach.t[-1]:.1f} s from the current configuration (largest joint travel "
            f"{np.max(np.abs(reference.q[0] - q_now)):.3f} rad), then the excision "
            f"{reference.t[-1] - reference.t[0]:.1f} s. Payload {payload.mass * 1e3:.0f} g; "
            f"collision thresholds {settings.collision.upper_torque[0]:g} N m / "
            f"{settings.collision.upper_force[0]:g} N. Emergency stop in hand, workspace "
            f"clear?")
        if self.confirm is not None and not self.confirm(summary):
            raise ExecutionRefused("motion not confirmed by the operator; nothing moved",
                                   {"stage": "confirm"})
        try:
            c = settings.collision
            robot.set_collision_behavior(list(c.lower_torque), list(c.upper_torque),
                                         list(c.lower_force), list(c.upper_force))
            robot.set_load(*payload.set_load_arguments())
            if settings.control == "position":
                robot.set_joint_impedance(list(JOINT_IMPEDANCE))
            model = robot.load_model() if settings.control == "torque" else None
            # The gains and their delay margins at the start configuration (report).
            margins = (margin_report(settings.gains, np.reshape(model.mass(state), (7, 7)))
                       if model is not None else None)
        except Exception as exc:
            raise ExecutionRefused(f"robot {self.host} refused its configuration: "
                                   f"{one_line(exc)}; nothing moved",
                                   {"stage": "configure"}) from exc
        stiffness_frame = flange_to_stiffness(list(state.F_T_EE), list(state.EE_T_K))

        n_approach = len(approach) - 1  # the approach's last sample is the reference's first
        q_cmd = np.vstack([approach.q[:-1], reference.q])
        qd_cmd = np.vstack([approach.qd[:-1], reference.qd])
        qdd_cmd = np.vstack([approach.qdd[:-1], reference.qdd])
        if settings.break_velocity_limit:  # tests only: a command the robot must stop
            _break_velocity_limit(q_cmd, qd_cmd, qdd_cmd, n_approach + 200, limits)
        session = _Session.allocate(len(q_cmd))
        fault: tuple[str, dict[str, Any]] | None = None
        # After one of these the robot has aborted the motion itself (a reflex) or cannot
        # be told anything (a lost connection): no stop command, which could block.
        franka_errors = (franka.ControlException, franka.NetworkException,
                         franka.CommandException, franka.FrankaException)
        wall_start = time.perf_counter()
        gc_was_enabled = gc.isenabled()
        gc.disable()
        try:
            if settings.control == "position":
                self._position_session(franka, robot, q_cmd, session)
            else:
                law = TorqueImpedanceLaw(settings.gains, limits)
                self._torque_session(franka, robot, model, law, q_cmd, qd_cmd, qdd_cmd,
                                     session)
        except KeyboardInterrupt:
            _stop(robot)
            fault = ("interrupted (Ctrl-C): motion stopped", {"libfranka_error": None})
        except franka.RealtimeException as exc:
            if session.ticks == 0:  # at the session's start: nothing moved
                raise realtime_refusal(exc) from exc
            # Mid-motion: the robot stops itself once commands stop arriving; the log
            # until then is kept like any other fault's.
            fault = (libfranka_message(exc), {"libfranka_error": one_line(exc),
                                              "exception": type(exc).__name__})
        except Exception as exc:  # libfranka ControlException, NetworkException, ...
            if not isinstance(exc, franka_errors):  # not libfranka's: stop the motion now
                _stop(robot)
            fault = (libfranka_message(exc) if isinstance(exc, franka_errors)
                     else f"stopped on an error: {type(exc).__name__}: {one_line(exc)}",
                     {"libfranka_error": one_line(exc), "exception": type(exc).__name__})
        finally:
            if gc_was_enabled:
                gc.enable()
        session_wall_s = time.perf_counter() - wall_start

        record = self._record(session, reference, n_approach, stiffness_frame)
        torque_report = ({"saturated_ticks": law.saturated_ticks,
                          "rate_limited_ticks": law.rate_limited_ticks,
                          "rate_limit_base": "tau_J_d", "law": margins}
                         if settings.control == "torque" else None)
        record.torque_saturated = bool(torque_report and torque_report["saturated_ticks"])
        record.report["fci"] = self._report(session, approach, n_approach, payload,
                                            torque_report, fault)
        record.report["fci"]["session_wall_s"] = session_wall_s
        if fault is not None:
            reason, details = fault
            k = session.ticks
            where = (f"t = {(k - n_approach) * 1e-3:.3f} s into the excision"
                     if k > n_approach else f"during the approach ({k} of {n_approach} ticks)")
            details.update({"stage": "motion", "ticks": k, "fci": record.report["fci"]})
            raise ExecutionFault(f"{reason} ({where})", details,
                                 record if len(record.t) else None)
        return record

    # -- the two control sessions: the hot loops ---------------------------------------

    @staticmethod
    def _position_session(franka: Any, robot: Any, q_cmd: FloatArray,
                          session: _Session) -> None:
        commands = q_cmd.tolist()
        last = len(commands) - 1
        control = robot.start_joint_position_control(franka.ControllerMode.JointImpedance)
        # No tau_J_d here: in position mode the robot's controller makes the torques and
        # nothing reads it back (session.tau_desired stays zero).
        log_q, log_qd, log_tau, log_wrench = session.q, session.qd, session.tau, session.wrench
        log_rate, log_dt = session.success_rate, session.robot_dt
        part_control, _, part_write, part_wait = (session.part_ns[p] for p in TICK_PARTS)
        joint_positions = franka.JointPositions
        clock = time.perf_counter_ns
        t_written = clock()
        k = -1
        while k < last:
            state, period = control.readOnce()
            t0 = clock()
            # The sample is the robot's time: after a lost cycle (period 2 ms) the robot
            # has extrapolated its reference, so the command skips ahead with it (one
            # sample behind would be a step back: a velocity discontinuity). The skipped
            # samples hold this state.
            robot_dt = period.to_sec()  # [s]
            steps = max(1, round(robot_dt * 1e3)) if k >= 0 else 1
            previous, k = k, min(last, k + steps)
            if k - previous > 1:
                gap = slice(previous + 1, k)
                log_q[gap], log_qd[gap], log_tau[gap] = state.q, state.dq, state.tau_J
                log_wrench[gap] = state.O_F_ext_hat_K
                log_rate[gap] = state.control_command_success_rate
            log_q[k] = state.q
            log_qd[k] = state.dq
            log_tau[k] = state.tau_J
            log_wrench[k] = state.O_F_ext_hat_K
            log_rate[k] = state.control_command_success_rate
            log_dt[k] = robot_dt
            command = joint_positions(commands[k])
            if k == last:
                command.motion_finished = True
            t1 = clock()
            control.writeOnce(command)
            t2 = clock()
            part_wait[k] = t0 - t_written
            part_control[k] = t1 - t0
            part_write[k] = t2 - t1
            t_written = t2
            session.ticks = k + 1

    @staticmethod
    def _torque_session(franka: Any, robot: Any, model: Any, law: TorqueImpedanceLaw,
                        q_cmd: FloatArray, qd_cmd: FloatArray, qdd_cmd: FloatArray,
                        session: _Session) -> None:
        last = len(q_cmd) - 1
        control = robot.start_torque_control()
        log_q, log_qd, log_tau, log_wrench = session.q, session.qd, session.tau, session.wrench
        log_tau_d, log_command = session.tau_desired, session.tau_command
        log_rate, log_dt = session.success_rate, session.robot_dt
        part_control, part_model, part_write, part_wait = (session.part_ns[p]
                                                           for p in TICK_PARTS)
        torques = franka.Torques
        mass_matrix = np.zeros((7, 7))
        mass_flat = mass_matrix.reshape(49)  # libfranka's mass is column-major (symmetric)
        coriolis = np.zeros(7)
        clock = time.perf_counter_ns
        t_written = clock()
        for k in range(last + 1):
            state, period = control.readOnce()
            t0 = clock()
            log_q[k] = state.q
            log_qd[k] = state.dq
            log_tau[k] = state.tau_J
            log_tau_d[k] = state.tau_J_d
            log_wrench[k] = state.O_F_ext_hat_K
            log_rate[k] = state.control_command_success_rate
            log_dt[k] = period.to_sec()
            tm0 = clock()
            mass_flat[:] = model.mass(state)
            coriolis[:] = model.coriolis(state)
            tm1 = clock()
            tau = law.compute(mass_matrix, coriolis, log_q[k], log_qd[k], q_cmd[k], qd_cmd[k],
                              qdd_cmd[k], log_tau_d[k])  # rate limit from tau_J_d
            log_command[k] = tau
            command = torques(tau.tolist())
            if k == last:
                command.motion_finished = True
            t1 = clock()
            control.writeOnce(command)
            t2 = clock()
            part_wait[k] = t0 - t_written
            part_model[k] = tm1 - tm0
            part_control[k] = t1 - t0 - (tm1 - tm0)
            part_write[k] = t2 - t1
            t_written = t2
            session.ticks = k + 1

    # -- after the motion ----------------------------------------------------------------

    def _record(self, session: _Session, reference: JointReference, n_approach: int,
                stiffness_frame: FloatArray) -> ExecutionRecord:
        """The excision part of the session as the pipeline's record (pose, wrench)."""
        end = max(session.ticks, n_approach)
        excision = slice(n_approach, end)
        q = session.q[excision].copy()
        m = len(q)
        pose = np.empty((m, 7))
        data = self.panda.model.createData()
        for k in range(m):
            position, rotation = self.panda.blade_pose_phantom(q[k], data)
            pose[k, :3] = position
            pose[k, 3:] = matrix_to_quaternion(rotation)
        force, torque = wrench_at_mount_in_blade(self.panda, q, session.wrench[excision],
                                                 stiffness_frame)
        before = session.tau[n_approach - 1] if n_approach > 0 else session.tau[0]
        extra = {"command_success_rate": session.success_rate[excision].copy()}
        torque_mode = self.settings.control == "torque"
        if torque_mode:
            # The FCI's torque-rate condition, as the robot judges it: the torques it
            # applied (tau_J_d read back at each state), each step over the robot's own
            # period before it (a lost cycle: 2 ms). The law limits each command's step
            # from that same tau_J_d (libfranka's limitRate), so a command that arrived
            # late or never is not a step the robot saw; what the check catches is a
            # step the robot did apply over the limit (a stale tau_J_d in the state, a
            # limiter bypassed). cutctl's own commands are kept as tau_command.
            extra["tau_desired"] = session.tau_desired[excision].copy()
            extra["tau_command"] = session.tau_command[excision].copy()
            extra["robot_dt"] = session.robot_dt[excision].copy()
        # (position mode: the robot's own controller makes the torques; their rate is
        # reported from the measured tau_J, not held against cutctl's command.)
        return ExecutionRecord(
            t=reference.t[:m].copy(), q=q, qd=session.qd[excision].copy(),
            tau=session.tau[excision].copy(), pose_sim=pose, force=force, torque=torque,
            # No tissue sensor on the robot: the blade is "in the tissue" when its
            # measured tip is below the phantom's top surface (phantom z < 0).
            in_tissue=pose[:, 2] < 0.0, tau_initial=before.copy(),
            wall_s=float(sum(ns[excision].sum() for ns in session.part_ns.values()) / 1e9),
            part_ns={part: ns[excision].copy() for part, ns in session.part_ns.items()
                     if part != "wait"},
            extra=extra, report={"torque_rate_binds": torque_mode})

    def _report(self, session: _Session, approach: JointReference, n_approach: int,
                payload: Any, torque_report: dict[str, Any] | None,
                fault: tuple[str, dict[str, Any]] | None) -> dict[str, Any]:
        """The report's ``execution.fci`` section: the robot's own figures."""
        ticks = session.ticks
        rate = session.success_rate[:ticks]
        excision_rate = session.success_rate[n_approach:ticks]
        parts = session.part_ns
        own_ns = parts["control"][:ticks] + parts["model"][:ticks] + parts["write"][:ticks]
        robot_dt = session.robot_dt[1:ticks]
        approach_end = min(ticks, n_approach + 1)
        approach_error = (np.abs(session.q[:approach_end] - approach.q[:approach_end]).max()
                          if approach_end > 0 else 0.0)
        return {
            "host": self.host, "robot_model": self.panda.limits.robot_model,
            "control": self.settings.control, "realtime": self.settings.realtime,
            "ticks": int(ticks),
            "command_success_rate": {
                "min": float(excision_rate.min()) if excision_rate.size else None,
                "mean": float(excision_rate.mean()) if excision_rate.size else None,
                "min_whole_session": float(rate.min()) if rate.size else None},
            "libfranka_errors": [] if fault is None else [fault[0]],
            "lost_cycles": int(np.sum(np.maximum(0, np.round(robot_dt * 1e3) - 1))),
            "tick_us": {"own": _stats_us(own_ns),
                        "control": _stats_us(parts["control"][:ticks]),
                        "model": _stats_us(parts["model"][:ticks]),
                        "write": _stats_us(parts["write"][:ticks]),
                        "note": "own = state copy + law + command (control) + libfranka's "
                                "Model, M(q) and Coriolis (model, torque mode) + writeOnce "
                                "(write); the rest of the 1 ms cycle waits in readOnce"},
            "approach": {"duration_s": float(approach.t[-1]), "ticks": int(n_approach),
                         "max_joint_error_rad": float(approach_error)},
            "payload": {"mass_kg": payload.mass, "com_flange_m": payload.com_flange.tolist()},
            "collision_thresholds": self.settings.collision.to_json(),
            "torque_command": torque_report,
        }


def _break_velocity_limit(q: FloatArray, qd: FloatArray, qdd: FloatArray, start: int,
                          limits: Any, dt: float = 1e-3) -> None:
    """Tests only: from tick ``start`` joint 1 accelerates to 1.2 x its velocity limit.

    The acceleration rises at 2000 rad/s^3 to 8 rad/s^2 (inside the FR3's 5000 and 10),
    so the first limit the command breaks is the velocity's (position mode: the
    commanded q_c's; torque mode: the measured dq once the law follows), after
    1.2 qd_max / 8 s and ~0.6 rad of travel, towards the middle of the range.
    """
    m = len(q) - start
    if m <= 0:
        return
    t = np.arange(1, m + 1) * dt
    direction = -1.0 if q[start, 0] > 0.0 else 1.0
    top = 1.2 * float(limits.qd_max[0])  # [rad/s]
    acceleration = 8.0 * np.minimum(1.0, t / 0.004)  # [rad/s^2]
    velocity = np.minimum(np.cumsum(acceleration) * dt, top)
    acceleration = np.where(velocity < top, acceleration, 0.0)
    q[start:, 0] += direction * np.cumsum(velocity) * dt
    qd[start:, 0] += direction * velocity
    qdd[start:, 0] += direction * acceleration


def _stop(robot: Any) -> None:
    """``robot.stop()`` after Ctrl-C or a non-libfranka error, never raising.

    The connection may be gone (a libfranka error: the first error is the one to report)
    or the operator may press Ctrl-C again while it stops: the robot stops either way,
    since no command follows, and the failed report with the partial log must still be
    written.
    """
    try:
        robot.stop()
    except (Exception, KeyboardInterrupt):
        pass

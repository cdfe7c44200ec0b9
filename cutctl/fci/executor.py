"""The ``fci`` executor: a checked joint reference run on a Franka at its 1 kHz cycle.

One run, in this order (nothing moves before step 5):

1. probe (:mod:`cutctl.fci.connection`): a silent host is refused within 3 s; the
   robot's FCI protocol is read and held against ``--robot-model`` (a robot of the other
   generation is refused in one line, exit 2), then that model's client connects
   (:mod:`cutctl.fci.client`: panda-python for a Panda, pylibfranka for an FR3);
   libfranka's real-time refusal names ``--no-realtime``;
2. read the robot's state: it must be idle and free of errors;
3. plan the approach from the measured q to the reference's start
   (:mod:`cutctl.fci.approach`) and check it against the robot model's limits;
4. ask for confirmation (``confirm``; the command line prompts or takes ``--yes``),
   then set the collision thresholds and the scalpel payload (:mod:`cutctl.fci.payload`);
5. one control session of approach + excision at the robot's cycle, the loop owned by
   the client (``readOnce``/``writeOnce`` for pylibfranka, libfranka 0.9's callback for
   panda-python), which calls this executor's tick once a cycle.
   ``position``: the reference q_ref goes to the robot's joint impedance controller;
   ``torque``: cutctl's joint impedance law (:mod:`cutctl.fci.control`) with libfranka's
   ``Model`` for M(q) and the Coriolis torque; the robot compensates gravity.

Sample k of the log is the state read at tick k (before its command, as in the
simulation). Per tick the position tick keeps the library's state and period objects
(two list stores) and returns q_ref[k]; the torque tick adds the two Model calls and
the law. The state fields are copied into arrays, the blade pose (the same Pinocchio
model as the IK, at the measured q) and the external wrench in the blade frame are
computed after the motion. No garbage collection runs in the session: the heap is
collected and frozen before it, automatic collection disabled during it.

Faults. A libfranka control or network exception (a reflex, a lost connection: libfranka
notices a robot that stops sending within its 1 s UDP timeout) or Ctrl-C stops the
motion at once (Ctrl-C: ``stop``; after a fault the robot has already stopped itself).
The state measured until then is kept: :class:`cutctl.errors.ExecutionFault` carries
it, with libfranka's error on one line, and the pipeline writes a failed report with
the partial log (exit 3). That holds for a real-time exception raised once the session
has started (only one at the session's start is a refusal: nothing moved), and for more
Ctrl-C presses after the first: from the fault until the record and report are made,
SIGINT is noted, not raised.
"""

from __future__ import annotations

import contextlib
import gc
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cutctl.errors import ExecutionFault, ExecutionRefused, InputError
from cutctl.fci.approach import ApproachSettings, check_approach, plan_approach
from cutctl.fci.client import ClientInfo, FciClient, Tick, check_generation, client_connector
from cutctl.fci.connection import (
    CONNECT_TIMEOUT_S,
    libfranka_message,
    one_line,
    probe,
    realtime_refusal,
)
from cutctl.fci.control import ImpedanceLawGains, TorqueImpedanceLaw, margin_report
from cutctl.fci.force import ForceRun, franka_estimate_report, start_force_run
from cutctl.fci.payload import (
    CollisionThresholds,
    flange_to_stiffness,
    scalpel_payload,
    wrench_at_mount_in_blade,
)
from cutctl.ft.setup import ForceSetup
from cutctl.robot.execution import ExecutionRecord, JointReference
from cutctl.robot.limits import CONTROL_PERIOD_S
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
    """Median, p99, p99.9 and maximum of per-tick times [us] (from [ns])."""
    if ns.size == 0:
        return {"median": 0.0, "p99": 0.0, "p99.9": 0.0, "max": 0.0}
    us = ns / 1e3
    return {"median": median(us), "p99": percentile(us, 99),
            "p99.9": percentile(us, 99.9), "max": float(us.max())}


@dataclass
class _Session:
    """Buffers of one control session (approach + excision), M ticks.

    Per tick only the library's state and period objects are kept (``states``,
    ``periods``: two list stores, no conversion); :meth:`unpack` copies their fields into
    the arrays after the motion. Both libraries hand the callback/loop a fresh copy of
    the state each cycle.
    """

    states: list[Any]
    periods: list[Any]
    tau_command: np.ndarray  # the torque cutctl sent at each tick (torque mode) [N m]
    part_ns: dict[str, np.ndarray]
    ticks: int = 0  # samples filled
    ft: ForceRun | None = None  # the F/T sensor's per-tick log (None: O_F_ext_hat_K only)
    q: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))
    qd: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))
    tau: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))
    tau_desired: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))  # tau_J_d
    wrench: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    success_rate: np.ndarray = field(default_factory=lambda: np.zeros(0))
    robot_dt: np.ndarray = field(default_factory=lambda: np.zeros(0))  # [s]

    @classmethod
    def allocate(cls, m: int) -> _Session:
        return cls([None] * m, [None] * m, np.zeros((m, 7)),
                   {part: np.zeros(m, dtype=np.int64) for part in TICK_PARTS})

    def unpack(self) -> None:
        """The state fields of ticks [0, ticks) as arrays (padded to M with zeros)."""
        m, n = len(self.states), self.ticks
        states = self.states[:n]

        def field_of(name: str, width: int) -> np.ndarray:
            out = np.zeros((m, width))
            if n:
                out[:n] = np.array([getattr(state, name) for state in states], dtype=float)
            return out

        self.q, self.qd = field_of("q", 7), field_of("dq", 7)
        self.tau, self.tau_desired = field_of("tau_J", 7), field_of("tau_J_d", 7)
        self.wrench = field_of("O_F_ext_hat_K", 6)
        self.success_rate = np.zeros(m)
        self.robot_dt = np.zeros(m)
        for k in range(n):
            self.success_rate[k] = states[k].control_command_success_rate
            period = self.periods[k]  # None: a sample skipped over a lost cycle
            self.robot_dt[k] = 0.0 if period is None else period.to_sec()


# -- the per-tick functions the client's 1 kHz loop calls -----------------------------------

def _position_tick(session: _Session, q_cmd: FloatArray) -> Tick:
    """Tick: keep the state (and the F/T sensor's latest sample), return the sample k and
    q_ref[k] [rad] (times into ``part_ns``).

    The sample is the robot's time: after a lost cycle (period 2 ms) the robot has
    extrapolated its reference, so the command skips ahead with it (one sample behind
    would be a step back: a velocity discontinuity, which the robot aborts). The skipped
    samples hold this state (their period None: no lost cycle counted twice).
    """
    commands = q_cmd.tolist()
    last = len(commands) - 1
    states, periods = session.states, session.periods
    ft_tick = session.ft.tick if session.ft is not None else None
    part_control, _, _, part_wait = (session.part_ns[p] for p in TICK_PARTS)
    clock = time.perf_counter_ns
    last_end = clock()
    k = -1

    def tick(state: Any, period: Any) -> tuple[int, list[float]]:
        nonlocal last_end, k
        t0 = clock()
        previous = k
        k = min(last, k + max(1, round(period.to_sec() * 1e3))) if k >= 0 else 0
        for skipped in range(previous + 1, k):
            states[skipped] = state
            if ft_tick is not None:
                ft_tick(skipped)
        states[k] = state
        periods[k] = period
        session.ticks = k + 1
        if ft_tick is not None:
            ft_tick(k)  # the F/T sensor's latest sample; raises on a dead sensor
        command = commands[k]
        t1 = clock()
        part_wait[k] = t0 - last_end
        part_control[k] = t1 - t0
        last_end = t1
        return k, command

    return tick


def _torque_tick(session: _Session, model: Any, law: TorqueImpedanceLaw, q_cmd: FloatArray,
                 qd_cmd: FloatArray, qdd_cmd: FloatArray) -> Tick:
    """Tick: keep the state (and the F/T sensor's latest sample), M(q) and c(q, qd) from
    libfranka's Model, the law's torque [N m], its step from the robot's ``tau_J_d``
    limited as libfranka's ``limitRate`` does; returns the sample k (one per cycle) and
    the torque (times into ``part_ns``)."""
    states, periods, log_command = session.states, session.periods, session.tau_command
    ft_tick = session.ft.tick if session.ft is not None else None
    part_control, part_model, _, part_wait = (session.part_ns[p] for p in TICK_PARTS)
    mass_matrix = np.zeros((7, 7))
    mass_flat = mass_matrix.reshape(49)  # libfranka's mass is column-major (symmetric)
    coriolis = np.zeros(7)
    q = np.zeros(7)
    qd = np.zeros(7)
    tau_applied = np.zeros(7)  # tau_J_d: the robot's last applied command [N m]
    mass, coriolis_of = model.mass, model.coriolis
    clock = time.perf_counter_ns
    last_end = clock()
    k = -1

    def tick(state: Any, period: Any) -> tuple[int, list[float]]:
        nonlocal last_end, k
        t0 = clock()
        k += 1
        states[k] = state
        periods[k] = period
        session.ticks = k + 1
        if ft_tick is not None:
            ft_tick(k)  # the F/T sensor's latest sample; raises on a dead sensor
        q[:] = state.q
        qd[:] = state.dq
        tau_applied[:] = state.tau_J_d
        tm0 = clock()
        mass_flat[:] = mass(state)
        coriolis[:] = coriolis_of(state)
        tm1 = clock()
        # ---- the torque law: its one call site (cutctl.fci.control) ----
        tau = law.compute(mass_matrix, coriolis, q, qd, q_cmd[k], qd_cmd[k], qdd_cmd[k],
                          tau_applied)  # rate limit from tau_J_d
        # ----
        log_command[k] = tau
        command = tau.tolist()
        t1 = clock()
        part_wait[k] = t0 - last_end
        part_model[k] = tm1 - tm0
        part_control[k] = t1 - t0 - (tm1 - tm0)
        last_end = t1
        return k, command

    return tick


@contextlib.contextmanager
def _collector_paused() -> Iterator[None]:
    """No garbage collection in the 1 kHz loop: collect now, freeze what exists (never
    scanned again), disable automatic collections; undone afterwards. A collection of
    the pipeline's heap takes milliseconds, several control cycles."""
    was_enabled = gc.isenabled()
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        yield
    finally:
        gc.unfreeze()
        if was_enabled:
            gc.enable()


@contextlib.contextmanager
def _sigint_deferred() -> Iterator[None]:
    """After a fault or Ctrl-C: further Ctrl-C presses are noted, not raised, until the
    stop, the partial log and the failed report are made (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, lambda signum, frame: None)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _fault(client: FciClient, exc: BaseException,
           ticks: int) -> tuple[str, dict[str, Any]]:
    """The one-line reason and details of what ended a session early; stops the motion
    unless the robot has stopped itself.

    Raises:
        ExecutionRefused: libfranka's real-time refusal at the session's start (nothing
            moved).
    """
    if isinstance(exc, KeyboardInterrupt):
        _stop(client)
        return "interrupted (Ctrl-C): motion stopped", {"libfranka_error": None}
    details = {"libfranka_error": one_line(exc), "exception": type(exc).__name__}
    if client.is_realtime_error(exc):
        if ticks == 0:
            raise realtime_refusal(exc) from exc
        # Mid-motion: the robot stops itself once commands stop arriving; the log until
        # then is kept like any other fault's.
        return libfranka_message(exc), details
    if client.robot_stopped_itself(exc):  # a reflex, a lost connection
        return libfranka_message(exc), details
    _stop(client)  # an error in cutctl's own tick: stop the motion now
    return f"stopped on an error: {type(exc).__name__}: {one_line(exc)}", details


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
    force: ForceSetup | None = None  # --ft (None or franka: the robot's own estimate)

    def run(self, reference: JointReference, progress: bool = False) -> ExecutionRecord:
        """Approach the start, execute ``reference``, and return what the robot measured.

        Raises:
            InputError: the robot is of the other generation than ``--robot-model``, or
                that model's client is not installed (exit 2; nothing moved).
            ExecutionRefused: refused before any motion (connection, real time, robot
                state, approach limits, not confirmed).
            ExecutionFault: stopped mid-motion; ``record`` holds the log until then.
        """
        settings = self.settings
        robot_model = self.panda.limits.robot_model
        connect = client_connector(robot_model)  # imports the client: InputError if absent
        protocol = probe(self.host, timeout_s=settings.connect_timeout_s)
        check_generation(self.host, robot_model, protocol)
        client = connect(self.host, settings.realtime, protocol)
        try:
            force = start_force_run(self.force)  # streaming before anything moves, or refused
            try:
                return self._run_connected(client, reference, force)
            finally:
                if force is not None:
                    force.close()
        finally:
            client.close()

    def _run_connected(self, client: FciClient, reference: JointReference,
                       force: ForceRun | None = None) -> ExecutionRecord:
        settings, limits = self.settings, self.panda.limits
        try:
            state = client.read_state()
        except Exception as exc:  # the libraries raise their own (non-Python) hierarchies
            raise ExecutionRefused(f"cannot read the state of robot {self.host}: "
                                   f"{one_line(exc)}; nothing moved",
                                   {"stage": "read_state"}) from exc
        errors = str(state.current_errors)
        mode = client.mode_name(state)
        if mode != "Idle" or errors not in ("[]", ""):
            raise ExecutionRefused(
                f"robot {self.host} is not ready (mode {mode}, errors "
                f"{errors}): release the brakes, clear errors in Desk and unlock the "
                f"emergency stop; nothing moved", {"stage": "read_state",
                                                   "robot_mode": mode, "errors": errors})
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
            f"Robot {self.host} ({limits.robot_model} through {client.info.package}, "
            f"{settings.control} control): approach "
            f"{approach.t[-1]:.1f} s from the current configuration (largest joint travel "
            f"{np.max(np.abs(reference.q[0] - q_now)):.3f} rad), then the excision "
            f"{reference.t[-1] - reference.t[0]:.1f} s. Payload {payload.mass * 1e3:.0f} g; "
            f"collision thresholds {settings.collision.upper_torque[0]:g} N m / "
            f"{settings.collision.upper_force[0]:g} N. Emergency stop in hand, workspace "
            f"clear?")
        if self.confirm is not None and not self.confirm(summary):
            raise ExecutionRefused("motion not confirmed by the operator; nothing moved",
                                   {"stage": "confirm"})
        torque_mode = settings.control == "torque"
        try:
            client.configure(settings.collision, payload.set_load_arguments(),
                             None if torque_mode else list(JOINT_IMPEDANCE))
            model = client.load_model() if torque_mode else None
            # The gains and their delay margins at the start configuration (report).
            margins = (margin_report(settings.gains, np.reshape(model.mass(state), (7, 7)))
                       if model is not None else None)
        except Exception as exc:
            raise ExecutionRefused(f"robot {self.host} refused its configuration: "
                                   f"{one_line(exc)}; nothing moved",
                                   {"stage": "configure"}) from exc
        stiffness_frame = flange_to_stiffness(list(state.F_T_EE), list(state.EE_T_K))

        n_approach = len(approach) - 1  # the approach's last sample is the reference's first
        # With an F/T sensor, a hold at the reference's start (the hover pose, at rest and in
        # air) for its bias and tare; lead = the ticks before the excision.
        hold = force.hold_ticks if force is not None else 0
        q_cmd = np.vstack([approach.q[:-1], np.repeat(reference.q[:1], hold, 0), reference.q])
        qd_cmd = np.vstack([approach.qd[:-1], np.zeros((hold, 7)), reference.qd])
        qdd_cmd = np.vstack([approach.qdd[:-1], np.zeros((hold, 7)), reference.qdd])
        if settings.break_velocity_limit:  # tests only: a command the robot must stop
            _break_velocity_limit(q_cmd, qd_cmd, qdd_cmd, n_approach + hold + 200, limits)
        session = _Session.allocate(len(q_cmd))
        if force is not None:
            session.ft = force.allocate(len(q_cmd), n_approach)
        law = TorqueImpedanceLaw(settings.gains, limits) if torque_mode else None
        tick = (_torque_tick(session, model, law, q_cmd, qd_cmd, qdd_cmd)
                if law is not None else _position_tick(session, q_cmd))
        wall_start = time.perf_counter()
        raised: BaseException | None = None
        try:
            with _collector_paused():
                client.run(settings.control, len(q_cmd), tick, session.part_ns["write"])
        except (KeyboardInterrupt, Exception) as exc:  # sorted below, SIGINT deferred
            raised = exc
        session_wall_s = time.perf_counter() - wall_start
        with _sigint_deferred() if raised is not None else contextlib.nullcontext():
            fault = None if raised is None else _fault(client, raised, session.ticks)
            return self._finish(session, reference, approach, n_approach, hold, payload,
                                stiffness_frame, law, margins, fault, client.info,
                                session_wall_s)

    def _finish(self, session: _Session, reference: JointReference, approach: JointReference,
                n_approach: int, hold: int, payload: Any, stiffness_frame: FloatArray,
                law: TorqueImpedanceLaw | None, margins: dict[str, Any] | None,
                fault: tuple[str, dict[str, Any]] | None,
                info: ClientInfo, session_wall_s: float) -> ExecutionRecord:
        """The record and report of a session; ExecutionFault (with them) after a fault.
        ``hold``: the ticks held at the hover pose for the F/T sensor's tare."""
        session.unpack()
        lead = n_approach + hold  # the ticks before the excision
        record = self._record(session, reference, lead, stiffness_frame)
        torque_report = ({"saturated_ticks": law.saturated_ticks,
                          "rate_limited_ticks": law.rate_limited_ticks,
                          "rate_limit_base": "tau_J_d", "law": margins}
                         if law is not None else None)
        record.torque_saturated = bool(torque_report and torque_report["saturated_ticks"])
        record.report["fci"] = self._report(session, approach, n_approach, payload,
                                            torque_report, fault, info)
        record.report["fci"]["session_wall_s"] = session_wall_s
        if fault is not None:
            reason, details = fault
            k = session.ticks
            where = (f"t = {(k - lead) * 1e-3:.3f} s into the excision" if k > lead
                     else f"during the approach ({k} of {n_approach} ticks)" if k <= n_approach
                     else f"at the hover pose, taring ({k - n_approach} of {hold} ticks)")
            details.update({"stage": "motion", "ticks": k, "fci": record.report["fci"]})
            raise ExecutionFault(f"{reason} ({where})", details, record)
        return record

    # -- after the motion ----------------------------------------------------------------

    def _record(self, session: _Session, reference: JointReference, n_approach: int,
                stiffness_frame: FloatArray) -> ExecutionRecord:
        """The excision part of the session as the pipeline's record (pose, wrench)."""
        end = max(session.ticks, n_approach)
        excision = slice(n_approach, end)
        q = session.q[excision].copy()
        m = len(q)
        pose = np.empty((m, 7))
        rotations = np.empty((m, 3, 3))
        data = self.panda.model.createData()
        for k in range(m):
            position, rotations[k] = self.panda.blade_pose_phantom(q[k], data)
            pose[k, :3] = position
            pose[k, 3:] = matrix_to_quaternion(rotations[k])
        if session.ft is None:  # the robot's estimate (with an F/T sensor: below)
            force, torque = wrench_at_mount_in_blade(self.panda, q, session.wrench[excision],
                                                     stiffness_frame)
        before = session.tau[n_approach - 1] if n_approach > 0 else session.tau[0]
        extra = {"command_success_rate": session.success_rate[excision].copy()}
        # The approach as measured (robot time from its first sample): kept in the log,
        # so that a fault before the excision still leaves what the robot did.
        approach = slice(0, min(session.ticks, n_approach))
        extra["approach_t"] = np.arange(approach.stop) * CONTROL_PERIOD_S
        extra["approach_q"] = session.q[approach].copy()
        extra["approach_qd"] = session.qd[approach].copy()
        extra["approach_tau"] = session.tau[approach].copy()
        torque_mode = self.settings.control == "torque"
        report: dict[str, Any] = {"torque_rate_binds": torque_mode,
                                  "ft": franka_estimate_report(self.force)}
        if session.ft is not None:  # the F/T sensor's wrench replaces the estimate
            force, torque, ft_extra, report["ft"] = session.ft.finish(
                self.panda, session.q[:end], excision, session.ticks, rotations)
            extra.update(ft_extra)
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
            extra=extra, report=report)

    def _report(self, session: _Session, approach: JointReference, n_approach: int,
                payload: Any, torque_report: dict[str, Any] | None,
                fault: tuple[str, dict[str, Any]] | None, info: ClientInfo) -> dict[str, Any]:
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
            "client": info.to_json(),
            "control": self.settings.control, "realtime": self.settings.realtime,
            "gc_paused": True, "ticks": int(ticks),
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
                        "note": "own = the tick (control: state kept + law + command; "
                                "model: libfranka's Model, M(q) and Coriolis, torque mode) "
                                "+ writeOnce (write; pylibfranka only: libfranka 0.9 "
                                "writes after the callback returns); the rest of the "
                                "1 ms cycle waits for the robot's next state"},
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


def _stop(client: FciClient) -> None:
    """``stop()`` after Ctrl-C or a non-libfranka error, never raising.

    The connection may be gone (a libfranka error: the first error is the one to report)
    or the operator may press Ctrl-C again while it stops: the robot stops either way,
    since no command follows, and the failed report with the partial log must still be
    written.
    """
    try:
        client.stop()
    except (Exception, KeyboardInterrupt):
        pass

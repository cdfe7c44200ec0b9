"""The FR3's client: Franka's pylibfranka (libfranka 0.21, FCI protocol 10).

libfranka >= 0.14 gives the control session to the caller (``ActiveControl``): the
client's loop is ``readOnce`` (blocks until the robot's next state, 1 ms) -> the
executor's tick -> ``writeOnce``, with ``motion_finished`` on the last command. No rate
limiter or low-pass filter sits between the command and the robot (the reference is
already checked against the limits; the torque law limits its own rate). pylibfranka
raises its own exception classes (``ControlException`` for a reflex,
``NetworkException`` for a lost connection, ...), none of them a Python RuntimeError.
"""

from __future__ import annotations

import re
import time
from types import ModuleType
from typing import Any

from cutctl.errors import ExecutionRefused, InputError
from cutctl.fci.client import ClientInfo, LibfrankaRobot, Tick, mismatch_refusal
from cutctl.fci.connection import one_line, realtime_refusal

EXTRA = "robot"


def import_pylibfranka() -> ModuleType:
    """The pylibfranka module, or a one-line usage error saying how to install it.

    Raises:
        InputError: pylibfranka is not installed (exit 2).
    """
    try:
        import pylibfranka
    except ImportError as exc:
        raise InputError("--robot-model fr3 needs pylibfranka (Franka's Python bindings of "
                         f"libfranka >= 0.10, for an FR3): pip install -e \".[{EXTRA}]\"; "
                         f"a Panda/FER takes --robot-model panda") from exc
    return pylibfranka


def client_info(franka: ModuleType) -> ClientInfo:
    """pylibfranka's version and its libfranka's (the same number)."""
    version = str(getattr(franka, "__version__", "unknown"))
    return ClientInfo(robot_model="fr3", package="pylibfranka", version=version,
                      libfranka=version, protocol=10, extra=EXTRA)


class PylibfrankaClient(LibfrankaRobot):
    """An FR3 connected through pylibfranka (:class:`cutctl.fci.client.FciClient`).

    Args:
        franka: The pylibfranka module (a test may pass a double of it).
        robot: A connected ``franka.Robot``.
    """

    def __init__(self, franka: Any, robot: Any) -> None:
        self.franka, self.robot = franka, robot
        self.info = client_info(franka)
        self._own_errors = (franka.ControlException, franka.NetworkException,
                            franka.CommandException, franka.FrankaException)

    def run(self, control: str, ticks: int, tick: Tick, write_ns: Any) -> None:
        franka = self.franka
        if control == "position":
            session = self.robot.start_joint_position_control(
                franka.ControllerMode.JointImpedance)
            command_type = franka.JointPositions
        else:
            session = self.robot.start_torque_control()
            command_type = franka.Torques
        read, write, clock = session.readOnce, session.writeOnce, time.perf_counter_ns
        last = ticks - 1
        try:
            k = -1
            while k < last:
                state, period = read()
                k, values = tick(state, period)
                command = command_type(values)
                if k >= last:
                    command.motion_finished = True
                t0 = clock()
                write(command)
                write_ns[k] = clock() - t0
        finally:
            # An exception's traceback keeps this frame: drop the ActiveControl here, so
            # it never outlives the Robot it belongs to (its destructor would use it).
            session = read = write = None

    def robot_stopped_itself(self, exc: BaseException) -> bool:
        return isinstance(exc, self._own_errors)

    def is_realtime_error(self, exc: BaseException) -> bool:
        return isinstance(exc, self.franka.RealtimeException)



def connect(host: str, realtime: bool, protocol: int | None) -> PylibfrankaClient:
    """Connect pylibfranka to the FR3 at ``host`` (already probed: it answers).

    Args:
        host: The robot's FCI address.
        realtime: Enforce real-time scheduling (False: ``--no-realtime``).
        protocol: The FCI protocol the probe read (for the refusal's words).

    Raises:
        InputError: the robot speaks another protocol (libfranka's version check).
        ExecutionRefused: real-time refusal, or libfranka refused the connection.
    """
    franka = import_pylibfranka()
    config = franka.RealtimeConfig.kEnforce if realtime else franka.RealtimeConfig.kIgnore
    try:
        return PylibfrankaClient(franka, franka.Robot(host, config))
    except franka.RealtimeException as exc:
        raise realtime_refusal(exc) from exc
    except (franka.NetworkException, franka.FrankaException, RuntimeError) as exc:
        message = one_line(exc)
        if "incompatible library version" in message.lower():
            found = re.search(r"server version: (\d+)", message)  # libfranka's words
            robot_protocol = int(found.group(1)) if found else protocol
            raise mismatch_refusal(host, client_info(franka), robot_protocol,
                                   message) from exc
        raise ExecutionRefused(f"libfranka could not connect to {host}: {message}; "
                               f"nothing moved", {"stage": "connect", "host": host,
                                                  "libfranka_error": message}) from exc

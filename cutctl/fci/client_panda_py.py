"""The Panda's client: panda-python (module ``panda_py``; libfranka 0.9.2, FCI protocol 5).

A Panda/FER accepts only libfranka < 0.10, whose control session is a callback: its
``Robot.control_joint_position(callback, mode, limit_rate, cutoff_frequency)`` and
``Robot.control(callback, ...)`` (torques) run the 1 kHz loop inside libfranka and call
``callback(state, period)`` once a cycle, in the calling thread, until it returns a
command with ``motion_finished``. panda-python's ``panda_py.libfranka`` binds exactly
that API (and ``read_once``, ``set_*``, ``load_model``, ``stop`` as libfranka names them);
its ``Panda`` class and C++ controllers are not used: cutctl's own tick (the executor's,
the torque law of :mod:`cutctl.fci.control`) runs in the callback, as with pylibfranka.
libfranka 0.9's rate limiter and 100 Hz low-pass filter default on; they are switched
off (``limit_rate=False``, ``cutoff_frequency=1000``, libfranka's ``kMaxCutoffFrequency``)
so that the robot receives what cutctl checked and sent, as libfranka 0.21's
``ActiveControl`` does. An exception raised in the callback (Ctrl-C, an error in the
tick) cancels the motion inside libfranka and reaches Python unchanged. libfranka's
own errors reach Python as ``RuntimeError`` with libfranka's message; the version check
raises panda-python's ``IncompatibleVersionError`` (a RuntimeError carrying the robot's
protocol).
"""

from __future__ import annotations

import contextlib
import re
from importlib import metadata
from types import ModuleType
from typing import Any

from cutctl.errors import ExecutionRefused, InputError
from cutctl.fci.client import ClientInfo, LibfrankaRobot, Tick, mismatch_refusal
from cutctl.fci.connection import one_line, realtime_refusal

EXTRA = "panda"
PROTOCOL = 5  # the FCI protocol of libfranka 0.9
MAX_CUTOFF_FREQUENCY = 1000.0  # [Hz] libfranka's kMaxCutoffFrequency: no low-pass filter


def import_panda_py() -> ModuleType:
    """The ``panda_py`` module, or a one-line usage error saying how to install it.

    Raises:
        InputError: panda-python is not installed (exit 2).
    """
    try:
        import panda_py
        import panda_py.libfranka
    except ImportError as exc:
        raise InputError("--robot-model panda needs panda-python (libfranka 0.9.2, the last "
                         f"to speak a Panda/FER's FCI): pip install -e \".[{EXTRA}]\"; an "
                         f"FR3 takes --robot-model fr3") from exc
    return panda_py


def bundled_libfranka() -> str:
    """The version of the libfranka shared library panda-python's wheel bundles."""
    with contextlib.suppress(metadata.PackageNotFoundError):
        for file in metadata.files("panda-python") or ():
            match = re.search(r"libfranka[^/]*\.so\.(\d+\.\d+\.\d+)$", str(file))
            if match:
                return match.group(1)
    return "unknown"


def client_info(panda_py: ModuleType) -> ClientInfo:
    return ClientInfo(robot_model="panda", package="panda-python",
                      version=str(getattr(panda_py, "__version__", "unknown")),
                      libfranka=bundled_libfranka(), protocol=PROTOCOL, extra=EXTRA)


def _is_libfranka_error(exc: BaseException) -> bool:
    return type(exc) is RuntimeError and one_line(exc).startswith("libfranka")


class PandaPyClient(LibfrankaRobot):
    """A Panda connected through panda-python (:class:`cutctl.fci.client.FciClient`).

    Args:
        panda_py: The ``panda_py`` module (a test may pass a double of it).
        robot: A connected ``panda_py.libfranka.Robot``.
    """

    def __init__(self, panda_py: Any, robot: Any) -> None:
        self.libfranka, self.robot = panda_py.libfranka, robot
        self.info = client_info(panda_py)

    def run(self, control: str, ticks: int, tick: Tick, write_ns: Any) -> None:
        lib = self.libfranka
        command_type = lib.JointPositions if control == "position" else lib.Torques
        last = ticks - 1

        def callback(state: Any, period: Any) -> Any:
            k, values = tick(state, period)
            command = command_type(values)
            if k >= last:
                command.motion_finished = True
            return command

        if control == "position":
            self.robot.control_joint_position(callback, lib.ControllerMode.JointImpedance,
                                              limit_rate=False,
                                              cutoff_frequency=MAX_CUTOFF_FREQUENCY)
        else:
            self.robot.control(callback, limit_rate=False,
                               cutoff_frequency=MAX_CUTOFF_FREQUENCY)

    def robot_stopped_itself(self, exc: BaseException) -> bool:
        return _is_libfranka_error(exc) and not self.is_realtime_error(exc)

    def is_realtime_error(self, exc: BaseException) -> bool:
        return _is_libfranka_error(exc) and "realtime" in one_line(exc).lower().replace(
            "real-time", "realtime")



def connect(host: str, realtime: bool, protocol: int | None) -> PandaPyClient:
    """Connect panda-python's libfranka 0.9.2 to the Panda at ``host`` (already probed).

    Args:
        host: The robot's FCI address.
        realtime: Enforce real-time scheduling (False: ``--no-realtime``).
        protocol: The FCI protocol the probe read (for the refusal's words).

    Raises:
        InputError: the robot speaks another protocol: panda-python's
            ``IncompatibleVersionError``, or libfranka 0.9 cannot parse the robot's
            answer at all ("incorrect object size": a newer robot).
        ExecutionRefused: real-time refusal, or libfranka refused the connection.
    """
    panda_py = import_panda_py()
    lib = panda_py.libfranka
    config = lib.RealtimeConfig.kEnforce if realtime else lib.RealtimeConfig.kIgnore
    incompatible = getattr(panda_py, "IncompatibleVersionError", ())
    try:
        return PandaPyClient(panda_py, lib.Robot(host, config))
    except RuntimeError as exc:
        message = one_line(exc)
        info = client_info(panda_py)
        if incompatible and isinstance(exc, incompatible):
            raise mismatch_refusal(host, info, getattr(exc, "server_version", protocol),
                                   message) from exc
        if "incorrect object size" in message:
            raise mismatch_refusal(host, info, protocol, message) from exc
        if "realtime" in message.lower().replace("real-time", "realtime"):
            raise realtime_refusal(exc) from exc
        raise ExecutionRefused(f"libfranka could not connect to {host}: {message}; "
                               f"nothing moved", {"stage": "connect", "host": host,
                                                  "libfranka_error": message}) from exc

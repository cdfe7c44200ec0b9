"""One FCI client per robot generation, behind one interface the executor drives.

A Franka speaks one version of the FCI protocol, fixed by its system image, and a
libfranka speaks exactly one: an FR3 speaks protocol >= 6 (libfranka >= 0.10; Franka's
Python bindings ``pylibfranka`` bundle 0.21, protocol 10), a Panda/FER at most 5
(libfranka < 0.10; ``panda-python`` bundles 0.9.2, protocol 5). ``--robot-model`` picks
the client (:data:`CLIENTS`):

    panda -> panda-python  (pip install -e ".[panda]",  cutctl.fci.client_panda_py)
    fr3   -> pylibfranka   (pip install -e ".[robot]",  cutctl.fci.client_pylibfranka)

A client (:class:`FciClient`) is connected to one robot and owns the 1 kHz loop: the
executor hands it ``tick(state, period)``, which logs the state at its reference sample
k and returns k and the command's seven values (joint positions [rad] or torques [N m]);
the client wraps them in its library's command type, marks the last sample's
``motion_finished`` and writes it. Both bindings wrap libfranka's one ``Robot`` API, so
what a client does outside the loop (read, configure, model, stop) is written once
(:class:`LibfrankaRobot`). The
executor keeps everything else (checks, confirmation, session arrays, report), so the
two robots get the same run. The FCI protocol version the robot announces (read by the
probe, :func:`cutctl.fci.connection.probe`) is held against the client's before its
library connects (:func:`check_generation`): the wrong model is refused in one line
naming the model and extra to use (exit 2), and nothing moves.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from cutctl.errors import InputError

# tick(state, period) -> (k, the command's seven values): the executor's per-tick function,
# which names the reference sample k each command is (the robot's time: over a lost cycle
# it can skip ahead); the session ends with the command of the last sample.
Tick = Callable[[Any, Any], tuple[int, list[float]]]
PANDA_MAX_PROTOCOL = 5  # the last FCI protocol of a Panda/FER (system 4.2, libfranka 0.9)


@dataclass(frozen=True)
class ClientInfo:
    """What a client is, for refusals and the report.

    Attributes:
        robot_model: The robot generation it drives ("panda" or "fr3").
        package: Its Python distribution ("panda-python", "pylibfranka").
        version: That distribution's version.
        libfranka: The libfranka version it bundles.
        protocol: The FCI protocol version that libfranka speaks.
        extra: cutctl's extra that installs it.
    """

    robot_model: str
    package: str
    version: str
    libfranka: str
    protocol: int
    extra: str

    def to_json(self) -> dict[str, Any]:
        return {"package": self.package, "version": self.version,
                "libfranka": self.libfranka, "protocol": self.protocol}


# The client of each model: (module, distribution, extra, what it drives).
CLIENTS = {
    "panda": ("cutctl.fci.client_panda_py", "panda-python", "panda",
              "a Panda/FER (libfranka < 0.10)"),
    "fr3": ("cutctl.fci.client_pylibfranka", "pylibfranka", "robot",
            "an FR3 (libfranka >= 0.10)"),
}


class FciClient(Protocol):
    """A connected robot, driven through one libfranka binding."""

    info: ClientInfo

    def read_state(self) -> Any:
        """The robot's state now (outside a control session)."""

    def mode_name(self, state: Any) -> str:
        """The state's robot mode, in libfranka's spelling without the ``k`` ("Idle")."""

    def configure(self, collision: Any, load: tuple[float, list[float], list[float]],
                  joint_impedance: list[float] | None) -> None:
        """Set the collision thresholds, the payload and (position mode) the joint
        impedance of the robot's controller."""

    def load_model(self) -> Any:
        """libfranka's ``Model`` (``mass(state)`` column-major, ``coriolis(state)``)."""

    def run(self, control: str, ticks: int, tick: Tick, write_ns: Any) -> None:
        """One control session of ``ticks`` ticks at the robot's cycle.

        Args:
            control: "position" (``JointPositions`` to the joint impedance controller)
                or "torque" (``Torques``; the robot adds gravity).
            ticks: Reference samples; the command of the last (k = ticks - 1) is
                ``motion_finished``.
            tick: The executor's per-tick function.
            write_ns: int64 array [ns] for the time of each write (at its sample k),
                where the client makes the write itself (left at zero where libfranka
                writes after the callback returns).

        Raises:
            Whatever the library or ``tick`` raises; the executor sorts it
            (:meth:`robot_stopped_itself`).
        """

    def robot_stopped_itself(self, exc: BaseException) -> bool:
        """Whether ``exc`` is libfranka's own (a reflex, a lost connection): the robot has
        aborted the motion, so no stop command follows (it could block)."""

    def is_realtime_error(self, exc: BaseException) -> bool:
        """Whether ``exc`` is libfranka's real-time scheduling error."""

    def stop(self) -> None:
        """Stop the motion (Ctrl-C, an error in cutctl's own tick)."""

    def close(self) -> None:
        """Drop the connection."""


class LibfrankaRobot:
    """What both clients do outside the 1 kHz loop: libfranka's ``Robot`` calls, the same
    in pylibfranka and panda-python's ``libfranka`` (``robot``: a connected Robot)."""

    robot: Any

    def read_state(self) -> Any:
        return self.robot.read_once()

    def mode_name(self, state: Any) -> str:
        return str(state.robot_mode.name).removeprefix("k")

    def configure(self, collision: Any, load: tuple[float, list[float], list[float]],
                  joint_impedance: list[float] | None) -> None:
        self.robot.set_collision_behavior(list(collision.lower_torque),
                                          list(collision.upper_torque),
                                          list(collision.lower_force),
                                          list(collision.upper_force))
        self.robot.set_load(*load)
        if joint_impedance is not None:
            self.robot.set_joint_impedance(joint_impedance)

    def load_model(self) -> Any:
        return self.robot.load_model()

    def stop(self) -> None:
        self.robot.stop()

    def close(self) -> None:
        self.robot = None  # the last reference: libfranka closes the connection


def client_connector(robot_model: str) -> Callable[[str, bool, int | None], FciClient]:
    """The ``connect(host, realtime, protocol)`` of ``robot_model``'s client, its library
    imported (:data:`CLIENTS`).

    Raises:
        InputError: the client is not installed (exit 2), naming the extra.
    """
    module = importlib.import_module(CLIENTS[robot_model][0])
    (module.import_panda_py if robot_model == "panda" else module.import_pylibfranka)()
    connect: Callable[[str, bool, int | None], FciClient] = module.connect
    return connect


def generation_of(protocol: int) -> str:
    """The robot generation behind an FCI protocol version ("panda" <= 5 < "fr3")."""
    return "panda" if protocol <= PANDA_MAX_PROTOCOL else "fr3"


def use_instead(robot_model: str) -> str:
    """'--robot-model M (pip install -e ".[EXTRA]")' for the client of ``robot_model``."""
    return f"--robot-model {robot_model} (pip install -e \".[{CLIENTS[robot_model][2]}]\")"


def check_generation(host: str, robot_model: str, protocol: int | None) -> None:
    """Refuse a robot of the other generation than ``robot_model`` (exit 2).

    Args:
        host: The robot's address.
        robot_model: The model chosen (``--robot-model``).
        protocol: The FCI protocol version the robot announced (None: not read; the
            library's own check then decides).

    Raises:
        InputError: one line naming what was found and the model and extra to use.
    """
    if protocol is None or generation_of(protocol) == robot_model:
        return
    found = generation_of(protocol)
    raise InputError(
        f"robot {host} speaks FCI protocol {protocol}: {CLIENTS[found][3]}; "
        f"--robot-model {robot_model} drives {CLIENTS[robot_model][3]} through "
        f"{CLIENTS[robot_model][1]}: use {use_instead(found)}; nothing moved")


def mismatch_refusal(host: str, info: ClientInfo, robot_protocol: int | None,
                     message: str) -> InputError:
    """The one-line refusal (exit 2) for a robot whose protocol the client's libfranka
    rejected (``message``: libfranka's words on one line)."""
    if robot_protocol is not None and generation_of(robot_protocol) != info.robot_model:
        try:
            check_generation(host, info.robot_model, robot_protocol)
        except InputError as refusal:
            return refusal
    client = (f"{info.package} {info.version} (libfranka {info.libfranka}, protocol "
              f"{info.protocol}) for --robot-model {info.robot_model}")
    if robot_protocol is None:  # libfranka 0.9 cannot even parse a newer robot's answer
        other = "fr3" if info.robot_model == "panda" else "panda"
        return InputError(f"robot {host} answers in another FCI protocol than {client} "
                          f"understands ({message}): if it is {CLIENTS[other][3]}, "
                          f"use {use_instead(other)}; nothing moved")
    return InputError(f"robot {host} speaks FCI protocol {robot_protocol}, not that of "
                      f"{client} ({message}): install the {info.package} build for the "
                      f"robot's system version, or update the robot's system image; "
                      f"nothing moved")

"""Reaching a Franka: the optional pylibfranka import, a bounded connect, clear refusals.

libfranka's own TCP connect waits up to 60 s for a host that does not answer, holding
the Python interpreter all that time, so the FCI command port (1337) is probed first
with a plain socket and a short timeout: a silent host is refused within
``timeout_s`` and nothing moves. Without real-time scheduling (a PREEMPT_RT kernel)
libfranka refuses to start (``RealtimeConfig.kEnforce``); ``--no-realtime``
(``RealtimeConfig.kIgnore``) serves simulators and non-RT kernels, and the refusal
says so in one line.
"""

from __future__ import annotations

import socket
import struct
import time
from types import ModuleType
from typing import Any

from cutctl.errors import ExecutionRefused, InputError

FCI_COMMAND_PORT = 1337  # libfranka's TCP command port (the UDP state stream follows it)
CONNECT_TIMEOUT_S = 3.0  # [s] a host that does not accept the TCP connection by then is refused


def import_pylibfranka() -> ModuleType:
    """The pylibfranka module, or a one-line usage error saying how to install it.

    Raises:
        InputError: pylibfranka is not installed (exit 2).
    """
    try:
        import pylibfranka
    except ImportError as exc:
        raise InputError("--robot needs pylibfranka (Franka's Python bindings of libfranka): "
                         "pip install -e \".[robot]\"") from exc
    return pylibfranka


def one_line(exc: BaseException) -> str:
    """An exception's message on one line (libfranka's messages can span several)."""
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


def libfranka_message(exc: BaseException) -> str:
    """libfranka's error on one line, prefixed ``libfranka:`` once."""
    text = one_line(exc)
    return text if text.startswith("libfranka") else f"libfranka: {text}"


def realtime_refusal(exc: BaseException) -> ExecutionRefused:
    """The refusal for libfranka's real-time check, naming ``--no-realtime``."""
    return ExecutionRefused(
        f"libfranka refuses to control the robot without real-time scheduling "
        f"({one_line(exc)}): run on a PREEMPT_RT kernel, or pass --no-realtime for a "
        f"simulator or a kernel without real-time scheduling",
        {"stage": "connect", "libfranka_error": one_line(exc)})


def _connect_request(udp_port: int) -> bytes:
    """libfranka's Connect request: header (command 0 = kConnect, id, total size 16 bytes),
    then (library version, UDP port), little-endian. Version 0 matches no robot, so a
    Franka answers with a refusal and no session starts; any answer is a live FCI."""
    return struct.pack("<III", 0, 0, 16) + struct.pack("<HH", 0, udp_port)


def probe(host: str, port: int = FCI_COMMAND_PORT, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """Check within ``timeout_s`` that ``host:port`` accepts a connection and answers.

    A TCP connect alone is not enough (a proxy or firewall may accept it and stay
    silent, and then libfranka waits 60 s): a Connect request is sent and any answer,
    or the server closing the connection, counts as alive.

    Raises:
        ExecutionRefused: the host refused, did not answer in time, or does not resolve.
    """
    deadline = time.monotonic() + timeout_s
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as tcp, \
                socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as udp:
            udp.bind(("", 0))
            tcp.sendall(_connect_request(udp.getsockname()[1]))
            answer = b""
            while len(answer) < 12:  # the answer's header
                tcp.settimeout(max(0.01, deadline - time.monotonic()))
                chunk = tcp.recv(12 - len(answer))
                if not chunk:
                    break
                answer += chunk
    except TimeoutError as exc:
        raise ExecutionRefused(
            f"robot {host} does not answer on the FCI port {port} within {timeout_s:g} s: "
            f"check the cable, the address and that FCI is enabled in Desk; nothing moved",
            {"stage": "connect", "host": host, "timeout_s": timeout_s}) from exc
    except OSError as exc:
        raise ExecutionRefused(
            f"cannot reach robot {host} on the FCI port {port} ({exc.strerror or exc}); "
            f"nothing moved", {"stage": "connect", "host": host}) from exc
    command, _, size = struct.unpack("<III", answer) if len(answer) == 12 else (-1, 0, 0)
    if command != 0 or not 12 < size <= 64:  # not a Connect response
        raise ExecutionRefused(
            f"{host}:{port} does not answer as a Franka's FCI "
            f"({'closed the connection' if not answer else f'answered {answer[:12]!r}'}): "
            f"check the address and that FCI is enabled in Desk; nothing moved",
            {"stage": "connect", "host": host})


def connect(host: str, realtime: bool, timeout_s: float = CONNECT_TIMEOUT_S) -> Any:
    """A connected ``pylibfranka.Robot`` (probed first, so a silent host fails fast).

    Args:
        host: The robot's FCI address (or a simulator's).
        realtime: Enforce real-time scheduling (False: ``--no-realtime``).
        timeout_s: Probe timeout [s].

    Raises:
        ExecutionRefused: unreachable host, real-time refusal, or libfranka refused the
            connection (FCI not enabled, version mismatch); nothing has moved.
    """
    franka = import_pylibfranka()
    config = franka.RealtimeConfig.kEnforce if realtime else franka.RealtimeConfig.kIgnore
    probe(host, timeout_s=timeout_s)
    try:
        return franka.Robot(host, config)
    except franka.RealtimeException as exc:
        raise realtime_refusal(exc) from exc
    except (franka.NetworkException, franka.FrankaException, RuntimeError) as exc:
        raise ExecutionRefused(f"libfranka could not connect to {host}: {one_line(exc)}; "
                               f"nothing moved", {"stage": "connect", "host": host,
                                                  "libfranka_error": one_line(exc)}) from exc

"""Reaching a Franka: a bounded probe that reads the robot's FCI protocol, clear refusals.

libfranka's own TCP connect waits up to 60 s for a host that does not answer, holding
the Python interpreter all that time, so the FCI command port (1337) is probed first
with a plain socket and a short timeout: a silent host is refused within
``timeout_s`` and nothing moves. Without real-time scheduling (a PREEMPT_RT kernel)
libfranka refuses to start (``RealtimeConfig.kEnforce``); ``--no-realtime``
(``RealtimeConfig.kIgnore``) serves simulators and non-RT kernels, and the refusal
says so in one line. The probe's Connect request carries library version 0, which no
robot accepts: the answer (status, the robot's own protocol version; the same packed
layout in libfranka 0.9 and 0.21) tells which generation of robot is there before any
libfranka connects (:func:`cutctl.fci.client.check_generation`).
"""

from __future__ import annotations

import socket
import struct
import time

from cutctl.errors import ExecutionRefused

FCI_COMMAND_PORT = 1337  # libfranka's TCP command port (the UDP state stream follows it)
CONNECT_TIMEOUT_S = 3.0  # [s] a host that does not accept the TCP connection by then is refused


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


def probe(host: str, port: int = FCI_COMMAND_PORT,
          timeout_s: float = CONNECT_TIMEOUT_S) -> int | None:
    """Check within ``timeout_s`` that ``host:port`` answers as a Franka's FCI.

    A TCP connect alone is not enough (a proxy or firewall may accept it and stay
    silent, and then libfranka waits 60 s): a Connect request is sent and the answer's
    header must be a Connect response. Its body is ``status`` (uint8) and the robot's
    protocol ``version`` (uint16), little-endian (:func:`_protocol_of`).

    Returns:
        The FCI protocol version the robot speaks (None: the answer had no body).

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
            wanted = 12  # the answer's header, then its body up to the version
            while len(answer) < wanted:
                tcp.settimeout(max(0.01, deadline - time.monotonic()))
                chunk = tcp.recv(wanted - len(answer))
                if not chunk:
                    break
                answer += chunk
                if len(answer) == 12:
                    wanted = min(20, struct.unpack("<III", answer)[2])
    except TimeoutError as exc:
        raise ExecutionRefused(
            f"robot {host} does not answer on the FCI port {port} within {timeout_s:g} s: "
            f"check the cable, the address and that FCI is enabled in Desk; nothing moved",
            {"stage": "connect", "host": host, "timeout_s": timeout_s}) from exc
    except OSError as exc:
        raise ExecutionRefused(
            f"cannot reach robot {host} on the FCI port {port} ({exc.strerror or exc}); "
            f"nothing moved", {"stage": "connect", "host": host}) from exc
    command, _, size = struct.unpack("<III", answer[:12]) if len(answer) >= 12 else (-1, 0, 0)
    if command != 0 or not 12 < size <= 64:  # not a Connect response
        raise ExecutionRefused(
            f"{host}:{port} does not answer as a Franka's FCI "
            f"({'closed the connection' if not answer else f'answered {answer[:12]!r}'}): "
            f"check the address and that FCI is enabled in Desk; nothing moved",
            {"stage": "connect", "host": host})
    return _protocol_of(answer)


def _protocol_of(answer: bytes) -> int | None:
    """The robot's protocol version in a Connect response, or None if it has none.

    A Franka sends the packed body (15 bytes in all: status at byte 12, version at 13);
    franky-sim sends the naturally aligned struct (status, one pad byte, version at 14,
    padded to 20 bytes). A value outside 1..99 is no version."""
    offset = 13 if len(answer) == 15 else 14 if len(answer) >= 16 else None
    if offset is None:
        return None
    version = int(struct.unpack("<H", answer[offset:offset + 2])[0])
    return version if 1 <= version <= 99 else None

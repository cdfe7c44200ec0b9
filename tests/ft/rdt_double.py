"""A test double of an ATI Net F/T box's RDT interface (UDP), on loopback.

Wire format (ATI manual 9610-05, section 12, "Raw Data Transfer"): a request is 8 bytes
big-endian ``>HHI`` = (header 0x1234, command, sample count); the box answers each
streaming request with records of 36 bytes ``>III6i`` = (rdt_sequence, ft_sequence,
status, Fx, Fy, Fz, Tx, Ty, Tz), the wrench in counts (counts per newton ``cpf``, per
newton metre ``cpt``). Commands: 0x0000 stop, 0x0002 start real-time streaming (count 0:
without end), 0x0042 set the software bias (the box then subtracts the wrench it measured
at that moment from every later record, as the real one does).

The double streams a known profile at ``rate_hz`` to whoever asked, every record's
counts computed from the time since streaming started:

    Fx(t) = offset_N + amplitude_N sin(2 pi f t)   (Fy, Fz, Tx, Ty, Tz: fixed, see below)

It drops every ``drop_every``-th record (its rdt_sequence is used, nothing sent), so
a client can count the loss; with ``die_after_s`` it stops answering (a dead sensor).
Everything sent is kept (rdt_sequence, time, counts before and after bias) and, with
``--record FILE``, written as an .npz when the double stops (SIGTERM, SIGINT, the end).

    python -m tests.ft.rdt_double [--host 127.0.0.1] [--port 0] [--rate-hz 1000]
        [--drop-every 50] [--die-after-s S] [--record FILE]

prints ``RDT double on HOST:PORT`` once it listens (port 0: a free one), and ``bias at
T s`` on each bias command (a test can time a kill after it: the robot is then at the
hover pose, about to start the excision).
"""

from __future__ import annotations

import argparse
import math
import signal
import socket
import struct
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HEADER = 0x1234
CMD_STOP = 0x0000
CMD_START = 0x0002
CMD_BIAS = 0x0042
REQUEST = struct.Struct(">HHI")
RECORD = struct.Struct(">III6i")
# The fixed part of the profile [N, N, N m, N m, N m] (Fy..Tz): distinct, so a wrong axis
# or frame shows.
FIXED = (0.5, -1.5, 0.02, -0.03, 0.01)


@dataclass
class Profile:
    """Fx = offset + amplitude sin(2 pi frequency t); Fy..Tz fixed."""

    offset_n: float = 3.0  # [N]
    amplitude_n: float = 1.0  # [N]
    frequency_hz: float = 0.5  # [Hz]
    fixed: tuple[float, ...] = FIXED

    def wrench(self, t: float) -> tuple[float, ...]:
        """(Fx, Fy, Fz, Tx, Ty, Tz) [N, N m] at ``t`` [s]."""
        fx = self.offset_n + self.amplitude_n * math.sin(2 * math.pi * self.frequency_hz * t)
        return (fx, *self.fixed)


@dataclass
class RdtDouble:
    """The double: bind, serve requests, stream (see the module docstring)."""

    host: str = "127.0.0.1"
    port: int = 0
    rate_hz: float = 1000.0
    cpf: float = 1_000_000.0  # counts per N
    cpt: float = 1_000_000.0  # counts per N m
    drop_every: int = 0  # 0: drop nothing
    die_after_s: float | None = None
    profile: Profile = field(default_factory=Profile)
    sent_sequence: list[int] = field(default_factory=list)
    sent_time: list[float] = field(default_factory=list)
    sent_counts: list[tuple[int, ...]] = field(default_factory=list)  # after the bias
    dropped: list[int] = field(default_factory=list)
    bias_requests: list[float] = field(default_factory=list)  # seconds since streaming start
    commands: list[int] = field(default_factory=list)
    announce: bool = False  # print "bias at T s" when a bias command arrives

    def __post_init__(self) -> None:
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._socket.bind((self.host, self.port))
        self.port = self._socket.getsockname()[1]
        self._socket.settimeout(0.001)
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._bias = (0,) * 6

    def raw_counts(self, t: float) -> tuple[int, ...]:
        """The profile at ``t`` in counts, before any bias."""
        w = self.profile.wrench(t)
        return tuple(round(v * (self.cpf if i < 3 else self.cpt)) for i, v in enumerate(w))

    def stop(self) -> None:
        """Stop serving (the loop returns)."""
        self._stop.set()

    def serve(self) -> None:
        """Answer requests and stream until :meth:`stop` (or ``die_after_s``)."""
        client: tuple[str, int] | None = None
        start = 0.0
        rdt_seq = 0
        period = 1.0 / self.rate_hz
        next_send = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            timeout = max(0.0, min(0.001, next_send - now)) if client else 0.05
            self._socket.settimeout(timeout or 1e-6)
            try:
                data, address = self._socket.recvfrom(64)
            except (TimeoutError, BlockingIOError):
                data, address = b"", None
            if len(data) == REQUEST.size and address is not None:
                header, command, _count = REQUEST.unpack(data)
                if header == HEADER:
                    self.commands.append(command)
                    if command == CMD_START:
                        if client is None:
                            start = time.monotonic()
                            next_send = start
                        client = address
                    elif command == CMD_STOP:
                        client = None
                    elif command == CMD_BIAS:
                        t = time.monotonic() - start
                        with self._lock:
                            self._bias = self.raw_counts(t)
                        self.bias_requests.append(t)
                        if self.announce:
                            print(f"bias at {t:.3f} s", flush=True)
            if client is None:
                continue
            now = time.monotonic()
            if self.die_after_s is not None and now - start > self.die_after_s:
                return  # dead: no more records, no more answers
            while next_send <= now:
                t = next_send - start
                rdt_seq += 1
                next_send += period
                if self.drop_every and rdt_seq % self.drop_every == 0:
                    self.dropped.append(rdt_seq)
                    continue
                raw = self.raw_counts(t)
                counts = tuple(r - b for r, b in zip(raw, self._bias, strict=True))
                packet = RECORD.pack(rdt_seq, rdt_seq, 0, *counts)
                try:
                    self._socket.sendto(packet, client)
                except OSError:
                    client = None
                    break
                self.sent_sequence.append(rdt_seq)
                self.sent_time.append(t)
                self.sent_counts.append(counts)

    def save(self, path: Path) -> None:
        """What was sent, as an .npz (sequence, time [s], counts (K, 6), dropped, bias)."""
        np.savez(path, sequence=np.asarray(self.sent_sequence, dtype=np.int64),
                 time=np.asarray(self.sent_time, dtype=np.float64),
                 counts=np.asarray(self.sent_counts, dtype=np.int64).reshape(-1, 6),
                 dropped=np.asarray(self.dropped, dtype=np.int64),
                 bias_requests=np.asarray(self.bias_requests, dtype=np.float64),
                 commands=np.asarray(self.commands, dtype=np.int64),
                 cpf=np.float64(self.cpf), cpt=np.float64(self.cpt))

    def close(self) -> None:
        """Release the socket."""
        self._socket.close()


def main(argv: list[str] | None = None) -> int:
    """Command-line entry (``python -m tests.ft.rdt_double``)."""
    parser = argparse.ArgumentParser(prog="python -m tests.ft.rdt_double",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=0)
    parser.add_argument("--rate-hz", type=float, default=1000.0)
    parser.add_argument("--cpf", type=float, default=1_000_000.0)
    parser.add_argument("--cpt", type=float, default=1_000_000.0)
    parser.add_argument("--drop-every", type=int, default=0)
    parser.add_argument("--die-after-s", type=float, default=None)
    parser.add_argument("--offset-n", type=float, default=3.0)
    parser.add_argument("--amplitude-n", type=float, default=1.0)
    parser.add_argument("--frequency-hz", type=float, default=0.5)
    parser.add_argument("--record", type=Path, default=None)
    args = parser.parse_args(argv)
    double = RdtDouble(args.host, args.port, args.rate_hz, args.cpf, args.cpt,
                       args.drop_every, args.die_after_s,
                       Profile(args.offset_n, args.amplitude_n, args.frequency_hz),
                       announce=True)

    def on_signal(_signum: int, _frame: object) -> None:
        double.stop()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    print(f"RDT double on {args.host}:{double.port}", flush=True)
    try:
        double.serve()
    finally:
        if args.record is not None:
            double.save(args.record)
        double.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())

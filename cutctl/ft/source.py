"""A force source read in its own thread, and the per-tick log of its latest sample.

:class:`ForceSource` runs a reader thread (one per driver: :mod:`cutctl.ft.netft`,
:mod:`cutctl.ft.bota`) that publishes each new sample as one tuple, replaced whole:

    latest = (sequence, receive_ns, (Fx, Fy, Fz, Tx, Ty, Tz))

sequence the sensor's own counter (RDT's rdt_sequence; Bota: cutctl's count of new
frames), receive_ns the ``time.monotonic_ns`` clock when the sample arrived, the wrench
in the sensor frame [N, N m]. Assigning a tuple to an attribute is atomic under the
GIL, so the 1 kHz tick reads it without a lock.

:class:`SampleLog` is what the executor's tick calls, once per tick: it copies that
tuple into preallocated arrays (wrench, sequence, receive time, tick time) and raises
:class:`cutctl.errors.ForceSensorError` when the sample is older than ``stall_s`` or the
reader has failed, so the executor stops the robot (a dead sensor: no new sample for
``stall_s`` = 0.4 s, inside the 0.5 s the robot must be stopped by; shorter trips on
a loaded machine), judged only at ticks that follow the previous one within 50 ms (after
a longer gap the whole process was not running, the reader thread included). At tick
``bias_tick`` it asks the reader thread to bias the sensor (the tick never waits on the
driver). The sample age per tick is tick_ns - receive_ns.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cutctl.errors import ExecutionRefused, ForceSensorError
from cutctl.ft.spec import FtSpec
from cutctl.stats import median, percentile

STALL_S = 0.4  # [s] no new sample for this long: the sensor is dead, the robot stops
FIRST_SAMPLE_TIMEOUT_S = 2.0  # [s] a source that sends nothing by then is refused
NO_SAMPLE = (-1, 0, (0.0,) * 6)
# [ns] a tick after a longer gap of the loop itself (this process not scheduled) does not
# judge the sensor's age: the reader thread, stalled with it, gets the next tick's chance.
LIVE_GAP_NS = 50_000_000


class ForceSource:
    """Base of the streaming sources: the reader thread, bias requests, the latest sample.

    Subclasses implement :meth:`_open` (connect, before the thread), :meth:`_read_loop`
    (the thread's body: publish with :meth:`_publish` until ``self._stopping``),
    :meth:`_bias` (in the reader thread; True if a bias was sent) and :meth:`_close`, and may extend
    :meth:`report`.
    """

    coarse = False

    def __init__(self, spec: FtSpec) -> None:
        self.spec = spec
        self.latest: tuple[int, int, tuple[float, ...]] = NO_SAMPLE
        self.failure: str | None = None  # set by the reader thread when the driver fails
        self.bias_requested = threading.Event()
        self.bias_sent = 0
        self.received = 0  # samples published
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def name(self) -> str:
        """The source kind (``netft``, ``bota``)."""
        return self.spec.kind

    def start(self, timeout_s: float = FIRST_SAMPLE_TIMEOUT_S) -> None:
        """Connect, start the reader thread and wait for a first sample.

        Raises:
            ExecutionRefused: the sensor cannot be reached or sends nothing in time
                (nothing has moved).
        """
        try:
            self._open()
        except ForceSensorError as exc:
            raise ExecutionRefused(f"force sensor {self.spec.text}: {exc}; nothing moved",
                                   {"stage": "force_sensor"}) from exc
        self._thread = threading.Thread(target=self._guarded_loop, name=f"ft-{self.name}",
                                        daemon=True)
        self._thread.start()
        deadline = time.monotonic() + timeout_s
        while self.latest[0] < 0 and self.failure is None and time.monotonic() < deadline:
            time.sleep(0.005)
        if self.latest[0] < 0:
            self.close()
            why = self.failure or f"no sample within {timeout_s:g} s"
            raise ExecutionRefused(f"force sensor {self.spec.text}: {why}; nothing moved",
                                   {"stage": "force_sensor"})

    def request_bias(self) -> None:
        """Ask the reader thread to bias (zero) the sensor; returns at once."""
        self.bias_requested.set()

    def close(self) -> None:
        """Stop the reader thread and release the driver (never raises)."""
        self._stopping.set()
        if self._thread is not None:  # the reader returns within one read's timeout
            self._thread.join(0.5)
        try:
            self._close()
        except Exception:
            pass
        if self._thread is not None:
            self._thread.join(1.0)

    def report(self) -> dict[str, Any]:
        """The source's own figures for the report (extended by the drivers)."""
        return {"source": self.name, "spec": self.spec.text, "coarse": self.coarse,
                "samples_received": self.received, "bias_commands_sent": self.bias_sent,
                "failure": self.failure}

    def _publish(self, sequence: int, receive_ns: int, wrench: tuple[float, ...]) -> None:
        self.latest = (sequence, receive_ns, wrench)
        self.received += 1
        if self.bias_requested.is_set():
            self.bias_requested.clear()
            if self._bias():
                self.bias_sent += 1

    def _guarded_loop(self) -> None:
        try:
            self._read_loop()
        except Exception as exc:  # a driver error ends the stream: the tick stops the robot
            if not self._stopping.is_set():
                self.failure = f"{type(exc).__name__}: {' '.join(str(exc).split())}"

    # -- per driver ---------------------------------------------------------------------

    def _open(self) -> None:
        raise NotImplementedError

    def _read_loop(self) -> None:
        raise NotImplementedError

    def _bias(self) -> bool:
        """Bias the sensor now; False where the driver cannot while streaming."""
        raise NotImplementedError

    def _close(self) -> None:
        raise NotImplementedError


@dataclass
class SampleLog:
    """The latest sample of ``source`` at each of ``ticks`` ticks (see the module docstring).

    Attributes:
        source: The running source.
        ticks: Preallocated length.
        bias_tick: Tick at which the sensor is biased (None: never).
        stall_s: Largest sample age before the run is stopped [s].
    """

    source: ForceSource
    ticks: int
    bias_tick: int | None = None
    stall_s: float = STALL_S
    wrench: np.ndarray = field(init=False)  # (M, 6) sensor frame [N, N m]
    sequence: np.ndarray = field(init=False)  # (M,) int64
    receive_ns: np.ndarray = field(init=False)  # (M,) int64, time.monotonic_ns
    tick_ns: np.ndarray = field(init=False)  # (M,) int64, time.monotonic_ns

    def __post_init__(self) -> None:
        self.wrench = np.zeros((self.ticks, 6))
        self.sequence = np.full(self.ticks, -1, dtype=np.int64)
        self.receive_ns = np.zeros(self.ticks, dtype=np.int64)
        self.tick_ns = np.zeros(self.ticks, dtype=np.int64)
        self._stall_ns = int(self.stall_s * 1e9)
        self._bias_tick = -1 if self.bias_tick is None else self.bias_tick
        self._previous_ns = 0

    def record(self, k: int) -> None:
        """Tick k: copy the latest sample; stop the run on a stale or failed sensor.

        Raises:
            ForceSensorError: no new sample for ``stall_s``, or the reader failed.
        """
        sequence, receive_ns, wrench = self.source.latest
        now = time.monotonic_ns()
        self.wrench[k] = wrench
        self.sequence[k] = sequence
        self.receive_ns[k] = receive_ns
        self.tick_ns[k] = now
        previous, self._previous_ns = self._previous_ns, now
        if self.source.failure is not None or (
                now - receive_ns > self._stall_ns and now - previous < LIVE_GAP_NS):
            self._fail(now - receive_ns)
        if k == self._bias_tick:
            self.source.request_bias()

    def _fail(self, age_ns: int) -> None:
        why = self.source.failure or "stalled"
        raise ForceSensorError(f"force sensor {self.source.spec.text} {why}: last sample "
                               f"{age_ns / 1e9:.3f} s old (limit {self.stall_s:g} s)")

    def timing(self, filled: int) -> dict[str, Any]:
        """Sample age per tick and sequence gaps over the first ``filled`` ticks."""
        age_ms = (self.tick_ns[:filled] - self.receive_ns[:filled]) / 1e6
        sequence = self.sequence[:filled]
        steps = np.diff(sequence)
        return {
            "sample_age_ms": ({"median": median(age_ms), "p99": percentile(age_ms, 99),
                               "max": float(age_ms.max())} if filled else None),
            "ticks_with_a_new_sample": int(np.sum(steps > 0)) + (1 if filled else 0),
            "ticks_repeating_a_sample": int(np.sum(steps == 0)),
            "sequence_gaps_seen_by_ticks": int(np.sum(np.maximum(steps - 1, 0))),
            "stall_limit_s": self.stall_s,
        }

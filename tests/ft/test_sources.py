"""The streaming sources on their own: Net F/T against the RDT double, Bota's dummy
sensor, and the per-tick log's stall detection."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from cutctl.errors import ExecutionRefused, ForceSensorError
from cutctl.ft.bota import BotaSource
from cutctl.ft.netft import NetFtSource
from cutctl.ft.source import ForceSource, SampleLog
from cutctl.ft.spec import parse_ft_spec

from .rdt_double import RdtDouble


@pytest.fixture
def double() -> Iterator[RdtDouble]:
    """An in-process double (its own thread), every 20th record dropped."""
    server = RdtDouble(drop_every=20, rate_hz=500.0)
    thread = threading.Thread(target=server.serve, daemon=True)
    thread.start()
    yield server
    server.stop()
    thread.join(2.0)
    server.close()


def _wait(predicate: object, timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():  # type: ignore[operator]
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.01)


def test_netft_streams_biases_and_counts_lost(double: RdtDouble) -> None:
    source = NetFtSource(parse_ft_spec(f"netft:127.0.0.1:{double.port},cpf=1000000,"
                                       f"cpt=1000000"))
    source.start()
    try:
        sequence, receive_ns, wrench = source.latest
        assert sequence > 0 and 0 <= time.monotonic_ns() - receive_ns < 1e9
        # The published wrench is one the double sent (in N, N m), the fixed Fy..Tz exactly.
        np.testing.assert_allclose(wrench[1:], (0.5, -1.5, 0.02, -0.03, 0.01), atol=1e-6)
        assert 2.0 - 1e-6 <= wrench[0] <= 4.0 + 1e-6
        source.request_bias()
        _wait(lambda: double.bias_requests)
        _wait(lambda: abs(source.latest[2][1]) < 1e-6)  # the box now subtracts its bias
        _wait(lambda: len(double.dropped) > 10)
        time.sleep(0.2)
        report = source.report()
    finally:
        source.close()
    assert report["bias_commands_sent"] == 1 and report["units"] == ["N", "N-m"]
    assert 0.8 * len(double.dropped) - 2 <= report["lost"] <= len(double.dropped)
    assert report["out_of_order"] == 0 and report["calibration"] == "spec"


def test_a_silent_netft_box_is_refused_before_motion() -> None:
    server = RdtDouble()  # bound, never served: nothing answers
    try:
        source = NetFtSource(parse_ft_spec(f"netft:127.0.0.1:{server.port},cpf=1,cpt=1"))
        started = time.monotonic()
        with pytest.raises(ExecutionRefused, match="nothing moved"):
            source.start(timeout_s=1.0)
        assert time.monotonic() - started < 5.0
    finally:
        server.close()


def test_sample_log_stops_on_a_stalled_sensor(double: RdtDouble) -> None:
    source = NetFtSource(parse_ft_spec(f"netft:127.0.0.1:{double.port},cpf=1e6,cpt=1e6"))
    source.start()
    log = SampleLog(source, 100_000, bias_tick=None)  # STALL_S: 0.4 s
    try:
        for k in range(20):
            log.record(k)
            time.sleep(0.001)
        assert np.all(log.sequence[:20] > 0)
        ages = log.tick_ns[:20] - log.receive_ns[:20]
        assert np.all(ages >= 0) and np.all(ages < log.stall_s * 1e9)
        double.stop()  # the sensor dies
        died = time.monotonic()
        with pytest.raises(ForceSensorError, match="force sensor"):
            for k in range(20, 100_000):
                log.record(k)
                time.sleep(0.001)
        assert time.monotonic() - died < 0.5  # stall limit + a tick, inside the 0.5 s
    finally:
        source.close()


def test_bota_dummy_sensor_streams(tmp_path: Path) -> None:
    config = tmp_path / "bota.json"
    config.write_text(json.dumps({"driver_config": {
        "product_name": "BFT-DUMMY-DUMMY-DUMMY", "serial_number": "SN0",
        "communication_interface_name": "Bota_Dummy", "communication_interface_params": {},
        "sensor_operation_params": {"app_mode": 2, "app_submode": 7},
        "driver_operation_params": {"runtime_verbosity": False}}}))
    source = BotaSource(parse_ft_spec(f"bota:{config}"))
    source.start()
    try:
        first = source.latest[0]
        time.sleep(1.0)
        sequence, receive_ns, wrench = source.latest
        report = source.report()
    finally:
        source.close()
    # ~270 Hz (the dummy's 3704 us step): > 50 new frames in 1 s even on a loaded machine.
    assert sequence - first > 50 and report["expected_timestep_us"] > 0
    assert len(wrench) == 6 and np.all(np.isfinite(wrench)) and receive_ns > 0
    assert report["source"] == "bota" and report["coarse"] is False


def test_a_bad_bota_configuration_is_refused(tmp_path: Path) -> None:
    config = tmp_path / "bota.json"
    config.write_text("{}")
    with pytest.raises(ExecutionRefused, match="bota-driver"):
        BotaSource(parse_ft_spec(f"bota:{config}")).start()


class _Frozen(ForceSource):
    """A source whose one sample never changes (a dead sensor), no driver."""

    def __init__(self, age_s: float) -> None:
        super().__init__(parse_ft_spec("netft:192.0.2.1"))
        self.latest = (7, time.monotonic_ns() - int(age_s * 1e9), (1.0,) * 6)


def test_a_stale_sample_after_a_gap_of_the_loop_itself_gets_one_more_tick() -> None:
    log = SampleLog(_Frozen(age_s=1.0), 10)
    log.record(0)  # the first tick (no previous one): not judged
    time.sleep(0.06)  # the loop itself stalled > 50 ms (this process not scheduled)
    log.record(1)  # not judged either: the reader gets its chance
    with pytest.raises(ForceSensorError, match=r"stalled: last sample 1\.0"):
        log.record(2)  # a live tick right after: the sample is still 1 s old
    assert list(log.sequence[:3]) == [7, 7, 7]

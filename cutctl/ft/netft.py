"""An ATI Net F/T box over RDT (UDP) through pynetft (``pip install -e ".[ft]"``).

pynetft's native client receives the RDT stream in its own thread (requests ``>HHI`` =
(0x1234, command, count), records ``>III6i`` = rdt_sequence, ft_sequence, status, six
wrench counts; ATI 9610-05 section 12) and converts counts with the counts per unit:
``cpf``/``cpt`` from the SPEC (``calibration_override``, in N and N m), or else the box's
own ``/netftapi2.xml`` (cfgcpf, cfgcpt and its force and torque units, read over HTTP).
cutctl's reader thread takes pynetft's samples (``Client.samples``, at most 1 kHz:
``sample_rate_limit_hz``) and publishes (rdt_sequence, received_at_ns, wrench in N and
N m); pynetft stamps ``received_at_ns`` on the monotonic clock. Bias is RDT command
0x0042 (``Client.bias``). pynetft reconnects after a silence (its default policy) and
cutctl's reader waits through it: whether the sensor is dead is the tick's decision
alone (:class:`cutctl.ft.source.SampleLog`, by the age of the latest sample), since a
process that was not scheduled for a while (a loaded machine) looks like a silent box
to pynetft's own timer while the records wait in the socket. Lost (sequence gaps) and
out-of-order counts come from ``Client.health``.

The public ``Sample`` costs its conversion from the native record (two enum names,
tuples; ~70 us of GIL per record measured on a loaded 2-core machine), paid in the
reader thread, never in the tick; reading the native records directly (a private API)
gained ~1 ms of median sample age there (tools/ft_bench.py), not worth depending on it.
"""

from __future__ import annotations

from typing import Any

from cutctl.errors import ForceSensorError
from cutctl.ft.source import ForceSource
from cutctl.ft.spec import FtSpec

# Unit of pynetft's Sample -> SI factor (N, N m). ATI's units; 1 lbf = 4.4482216152605 N.
FORCE_TO_N = {"N": 1.0, "kN": 1e3, "lbf": 4.4482216152605, "klbf": 4448.2216152605,
              "kgf": 9.80665}
TORQUE_TO_NM = {"N-m": 1.0, "N-mm": 1e-3, "kN-m": 1e3, "lbf-in": 0.1129848290276167,
                "lbf-ft": 1.3558179483314004, "kgf-cm": 0.0980665}
RECEIVE_TIMEOUT_S = 0.4  # [s] pynetft's silence before it reconnects: cutctl's STALL_S
MAX_DELIVERY_HZ = 1000.0  # [Hz] samples handed to Python (the control rate)


def import_pynetft() -> Any:
    """The pynetft module, or a one-line error saying how to install it."""
    try:
        import pynetft
    except ImportError as exc:
        from cutctl.errors import InputError

        raise InputError("--ft netft:... needs pynetft: pip install -e \".[ft]\"") from exc
    return pynetft


class NetFtSource(ForceSource):
    """``netft:HOST[:PORT][,cpf=N,cpt=N][,http=PORT]`` (see the module docstring)."""

    def __init__(self, spec: FtSpec) -> None:
        super().__init__(spec)
        self._netft = import_pynetft()
        self._client: Any = None
        self._force_scale = 1.0
        self._torque_scale = 1.0
        self.units: tuple[str, str] | None = None

    def _open(self) -> None:
        netft, spec = self._netft, self.spec
        calibration = None
        if spec.cpf is not None and spec.cpt is not None:
            calibration = netft.Calibration(spec.cpf, spec.cpt, netft.ForceUnit.NEWTON,
                                            netft.TorqueUnit.NEWTON_METER)
        config = netft.Config(sensor_host=spec.host, rdt_port=spec.port,
                              http_port=spec.http_port, receive_timeout=RECEIVE_TIMEOUT_S,
                              sample_rate_limit_hz=MAX_DELIVERY_HZ,
                              recovery_policy=netft.RecoveryPolicy.RECONNECT,
                              calibration_override=calibration)
        try:
            self._client = netft.Client(config)
            self._client.start()
        except (netft.NetFTError, OSError, ValueError) as exc:
            raise ForceSensorError(f"pynetft could not start: {' '.join(str(exc).split())}"
                                   ) from exc

    def _read_loop(self) -> None:
        while not self._stopping.is_set():
            try:
                self._read_samples()
            except TimeoutError:
                continue  # a silence: the tick's stall check decides, the reader waits on

    def _read_samples(self) -> None:
        force_to_n, torque_to_nm = FORCE_TO_N, TORQUE_TO_NM
        scale_f = scale_t = None
        for sample in self._client.samples(timeout=RECEIVE_TIMEOUT_S):
            if self._stopping.is_set():
                return
            if scale_f is None:  # the units are fixed for a run (the box's or N, N m)
                units = (sample.force_unit.value, sample.torque_unit.value)
                if units[0] not in force_to_n or units[1] not in torque_to_nm:
                    raise ForceSensorError(f"the box reports units {units}: unknown")
                self.units = units
                scale_f, scale_t = force_to_n[units[0]], torque_to_nm[units[1]]
            f, m = sample.force, sample.torque
            self._publish(sample.rdt_sequence, sample.received_at_ns,
                          (f[0] * scale_f, f[1] * scale_f, f[2] * scale_f,
                           m[0] * scale_t, m[1] * scale_t, m[2] * scale_t))
        if not self._stopping.is_set():
            raise ForceSensorError("the RDT stream ended")

    def _bias(self) -> bool:
        self._client.bias()  # RDT 0x0042
        return True

    def _close(self) -> None:
        if self._client is not None:
            self._client.stop()

    def report(self) -> dict[str, Any]:
        """Adds pynetft's health: lost, out-of-order, duplicate counts, receive rate."""
        section = super().report()
        section["units"] = list(self.units) if self.units else None
        section["calibration"] = ("spec" if self.spec.cpf is not None
                                  else "box (/netftapi2.xml)")
        if self._client is not None:
            try:
                health = self._client.health()
            except Exception:
                return section
            section.update({
                "lost": int(health.lost_count),
                "out_of_order": int(health.out_of_order_count),
                "duplicate": int(health.duplicate_count),
                "received_by_driver": int(health.received_count),
                "receive_rate_hz": float(health.receive_rate_hz),
                "fault": health.fault_code.value,
                "last_error": health.last_error or None})
        return section

"""A Bota Systems sensor through bota-driver (``pip install -e ".[ft]"``).

The driver is built from its JSON configuration (``bota:CONFIG.json``; the top-level
``driver_config`` table names the communication interface, e.g. ``Bota_Serial``,
``Bota_Socket``, ``CANopen_over_EtherCAT`` or ``Bota_Dummy``, which streams made-up data
at ~270 Hz without hardware), then configured and activated. The reader thread blocks on
``read_frame_blocking`` and publishes each new frame (a new device ``timestamp``): the
sequence is cutctl's count of frames (the driver has none of its own), the receive time
``time.monotonic_ns`` when the frame was read, the wrench (``force``, ``torque``) in N
and N m. A frame flagged invalid ends the stream (the run stops). No bias command: the
driver's ``tare`` works only while it is inactive (not streaming), so the tare at the
hover pose is cutctl's alone.
"""

from __future__ import annotations

import time
from typing import Any

from cutctl.errors import ForceSensorError, InputError
from cutctl.ft.source import ForceSource
from cutctl.ft.spec import FtSpec


def import_bota_driver() -> Any:
    """The bota_driver module, or a one-line error saying how to install it."""
    try:
        import bota_driver
    except ImportError as exc:
        raise InputError("--ft bota:... needs bota-driver: pip install -e \".[ft]\"") from exc
    return bota_driver


class BotaSource(ForceSource):
    """``bota:CONFIG.json`` (see the module docstring)."""

    def __init__(self, spec: FtSpec) -> None:
        super().__init__(spec)
        self._bota = import_bota_driver()
        self._driver: Any = None
        self.timestep_us: int | None = None
        self.invalid_frames = 0

    def _open(self) -> None:
        try:
            driver = self._bota.BotaDriver(str(self.spec.config))
        except (RuntimeError, ValueError) as exc:
            raise ForceSensorError(f"bota-driver refused {self.spec.config}: "
                                   f"{' '.join(str(exc).split())}") from exc
        if not driver.configure() or not driver.activate():
            raise ForceSensorError(f"bota-driver could not configure and activate the sensor "
                                   f"(state {driver.get_driver_state()})")
        self._driver = driver
        self.timestep_us = int(driver.get_expected_timestep_us())

    def _read_loop(self) -> None:
        driver = self._driver
        clock = time.monotonic_ns
        sequence = 0
        last_stamp = None
        while not self._stopping.is_set():
            frame = driver.read_frame_blocking()
            now = clock()
            if frame.timestamp == last_stamp:
                continue
            last_stamp = frame.timestamp
            if frame.status.invalid:
                self.invalid_frames += 1
                raise ForceSensorError("the sensor sent an invalid frame")
            sequence += 1
            f, m = frame.force, frame.torque
            self._publish(sequence, now, (float(f[0]), float(f[1]), float(f[2]),
                                          float(m[0]), float(m[1]), float(m[2])))

    def _bias(self) -> bool:
        return False  # bota-driver tares only while inactive: cutctl's tare alone

    def _close(self) -> None:
        if self._driver is not None:
            driver, self._driver = self._driver, None
            driver.deactivate()
            driver.shutdown()

    def report(self) -> dict[str, Any]:
        """Adds the driver's expected frame period and the invalid frames."""
        section = super().report()
        section.update({"expected_timestep_us": self.timestep_us,
                        "invalid_frames": self.invalid_frames,
                        "lost": None, "lost_note": "bota-driver reports no sequence",
                        "bias_note": "no bias while streaming (bota-driver tares only "
                                     "inactive): cutctl's tare at the hover pose"})
        return section

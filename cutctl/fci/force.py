"""The F/T sensor of a robot run: started before motion, logged per tick, processed after.

:func:`start_force_run` starts the ``--ft`` source (its reader thread, a first sample,
or a refusal before anything moves). The executor holds the robot at the reference's
start (the hover pose, at rest, in air) for ``TARE_HOLD_S``: the tick at the hold's start
asks the sensor for its bias (Net F/T: RDT 0x0042; Bota: none while streaming), and the
samples from ``TARE_SETTLE_S`` after it to the hold's end are the tare. Every tick
copies the latest sample (:class:`cutctl.ft.source.SampleLog`); a sample older than
``STALL_S`` (0.4 s) stops the robot (exit 3, partial log). After the motion
:meth:`ForceRun.finish` turns the raw wrenches into the log's force/torque at the mount
in blade axes (:func:`cutctl.ft.wrench.external_wrench_in_blade`, blade orientation from
the measured q) and adds the log keys ``ft_raw`` (M, 6) [N, N m, sensor frame], ``ft_sequence`` (M,)
int64, ``ft_receive_ns`` (M,) int64 (monotonic clock) and ``ft_age_s`` (M,) (the sample's
age at its tick), and the report's ``execution.ft`` section.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from cutctl.ft.setup import TARE_HOLD_S, TARE_SETTLE_S, ForceSetup, make_force_source
from cutctl.ft.source import ForceSource, SampleLog
from cutctl.ft.wrench import external_wrench_in_blade
from cutctl.robot.limits import CONTROL_PERIOD_S
from cutctl.robot.panda import PandaModel
from cutctl.spatial import FloatArray

ESTIMATE_NOTE = ("the Franka's own external-wrench estimate O_F_ext_hat_K: coarse "
                 "(pose-dependent offsets of 1-2 N, franka_ros#404); give --ft for a sensor")


def franka_estimate_report(setup: ForceSetup | None) -> dict[str, Any]:
    """``execution.ft`` of a run on the robot's estimate (``--ft franka`` or no --ft)."""
    return {"source": "franka", "spec": setup.spec.text if setup else None, "coarse": True,
            "note": ESTIMATE_NOTE}


@dataclass
class ForceRun:
    """A started source and its setup; :meth:`allocate` gives the session's tick log."""

    setup: ForceSetup
    source: ForceSource
    log: SampleLog | None = None
    hover_start: int = 0  # the hold's first tick

    @property
    def hold_ticks(self) -> int:
        """Ticks held at the hover pose for the bias and tare (0 without a tare)."""
        return round(TARE_HOLD_S / CONTROL_PERIOD_S) if self.setup.tare else 0

    def allocate(self, ticks: int, hover_start: int) -> ForceRun:
        """Preallocate the per-tick log; the bias goes at ``hover_start`` (with a tare)."""
        self.hover_start = hover_start
        self.log = SampleLog(self.source, ticks,
                             bias_tick=hover_start if self.setup.tare else None)
        return self

    def close(self) -> None:
        """Stop the source (the executor calls it whatever happened)."""
        self.source.close()

    @property
    def tick(self) -> Callable[[int], None]:
        """The tick's call: :meth:`cutctl.ft.source.SampleLog.record` (after allocate)."""
        assert self.log is not None
        return self.log.record

    def finish(self, panda: PandaModel, q: FloatArray, excision: slice, ticks: int,
               excision_rotations: FloatArray
               ) -> tuple[FloatArray, FloatArray, dict[str, np.ndarray], dict[str, Any]]:
        """Force, torque, log keys and report section of the excision ticks.

        Args:
            panda: Kinematics (blade orientation from the measured q).
            q: (>= excision.stop, 7) the session's measured q.
            excision: The excision's ticks in the session.
            ticks: Ticks filled (a run stopped early: fewer).
            excision_rotations: (excision ticks, 3, 3) R_PB there (the executor's).
        """
        log = self.log
        assert log is not None
        start = self.hover_start
        stop = max(excision.stop, start)
        rotations = np.empty((stop - start, 3, 3))
        data = panda.model.createData()
        for i, k in enumerate(range(start, excision.start)):  # the hold at the hover pose
            rotations[i] = panda.blade_pose_phantom(q[k], data)[1]
        rotations[excision.start - start:] = excision_rotations
        settle = round(TARE_SETTLE_S / CONTROL_PERIOD_S)
        tare = slice(settle, excision.start - start) if self.setup.tare else slice(0, 0)
        force, torque, offset = external_wrench_in_blade(
            log.wrench[start:stop], rotations, tare, self.setup.load, self.setup.mount)
        cut = slice(excision.start - start, stop - start)
        window = slice(excision.start, stop)
        extra = {"ft_raw": log.wrench[window].copy(),
                 "ft_sequence": log.sequence[window].copy(),
                 "ft_receive_ns": log.receive_ns[window].copy(),
                 "ft_age_s": (log.tick_ns[window] - log.receive_ns[window]) / 1e9}
        report = self.source.report()
        report.update(log.timing(ticks))
        load = self.setup.load
        report.update({
            "tare": {"done": self.setup.tare and tare.stop > tare.start,
                     "ticks": max(0, tare.stop - tare.start),
                     "wrench_sensor_frame": offset.tolist(),
                     "bias_tick": self.hover_start if self.setup.tare else None},
            "tool_load": (None if load is None else
                          {"file": str(self.setup.calibration_file),
                           "mass_kg": load.mass, "com_m": load.com.tolist()}),
            "frame": "blade axes at the scalpel mount (as the simulation's sensor)",
        })
        if load is None:
            report["tool_load_note"] = ("not compensated (no --ft-calibration): the tare at "
                                        "the hover pose removes the tool's weight there only")
        return force[cut], torque[cut], extra, report


def start_force_run(setup: ForceSetup | None) -> ForceRun | None:
    """Start the source of ``setup`` (None for none or ``franka``).

    Raises:
        ExecutionRefused: the sensor cannot be reached or sends nothing (nothing moved).
    """
    if setup is None:
        return None
    source = make_force_source(setup.spec)
    if source is None:
        return None
    source.start()
    return ForceRun(setup, source)

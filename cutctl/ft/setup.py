"""What a robot run is told about its force source: the SPEC, the calibration, the tare.

:func:`make_force_source` builds the streaming source of a SPEC (None for ``franka``,
whose estimate the executor reads from the robot state itself).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from cutctl.ft.source import ForceSource
from cutctl.ft.spec import FtSpec
from cutctl.ft.toolload import SensorMount, ToolLoad

TARE_HOLD_S = 0.5  # [s] held at the hover pose before the excision: bias, settle, average
TARE_SETTLE_S = 0.25  # [s] from the bias command to the start of the tare average


@dataclass(frozen=True)
class ForceSetup:
    """The force source of a robot run.

    Attributes:
        spec: The parsed ``--ft``.
        load: The tool's weight (None: not compensated).
        mount: The sensor's mounting (None: its axes are the blade's, at the mount).
        calibration_file: Where load and mount came from (for the report).
        tare: Hold at the hover pose, bias and tare there (False: ft-calibrate's
            static poses, where the offsets must stay as they are).
    """

    spec: FtSpec
    load: ToolLoad | None = None
    mount: SensorMount | None = None
    calibration_file: Path | None = None
    tare: bool = True


def make_force_source(spec: FtSpec) -> ForceSource | None:
    """The streaming source for ``spec`` (not started), or None for ``franka``."""
    if spec.kind == "netft":
        from cutctl.ft.netft import NetFtSource

        return NetFtSource(spec)
    if spec.kind == "bota":
        from cutctl.ft.bota import BotaSource

        return BotaSource(spec)
    return None

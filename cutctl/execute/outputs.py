"""Write an execution's outputs: ``log.npz``, ``report.json`` and plots, atomically."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from cutctl.files import save_json_atomic, save_npz_atomic
from cutctl.report.plots import PLOT_FILES

if TYPE_CHECKING:
    from cutctl.execute.pipeline import ExecutionResult

LOG_KEYS = ("t", "q", "qd", "q_ref", "qd_ref", "tau", "pose_cmd", "pose_ik", "pose_sim",
            "force", "torque", "in_tissue", "phase")


def write_outputs(result: ExecutionResult, out_dir: Path, plots: bool = True) -> list[Path]:
    """Write the log (if the robot moved), the plots and the report into ``out_dir``.

    Each file is written under a temporary name and renamed, so a reader never
    sees a half-written file; report.json is written last.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    if "q" not in result.log:
        # Refused before simulating: no log, and none of an earlier run left beside the
        # new report to be mistaken for this one's.
        for stale in (out_dir / "log.npz", *(out_dir / name for name in PLOT_FILES)):
            stale.unlink(missing_ok=True)
    else:
        save_npz_atomic(out_dir / "log.npz", {k: result.log[k] for k in LOG_KEYS
                                              if k in result.log})
        written.append(out_dir / "log.npz")
        if plots:
            from cutctl.report.plots import plot_execution

            written.extend(plot_execution(result.log, out_dir))
    save_json_atomic(out_dir / "report.json", result.report)
    written.append(out_dir / "report.json")
    return written

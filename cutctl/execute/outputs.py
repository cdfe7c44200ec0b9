"""Write an execution's outputs: ``log.npz``, ``report.json`` and plots, atomically."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from cutctl.files import save_json_atomic, save_npz_atomic
from cutctl.report.plots import PLOT_FILES

if TYPE_CHECKING:
    from cutctl.execute.pipeline import ExecutionResult
    from cutctl.execute.plot_worker import OutputWorker

LOG_KEYS = ("t", "q", "qd", "q_ref", "qd_ref", "tau", "pose_cmd", "pose_ik", "pose_sim",
            "force", "torque", "in_tissue", "phase")
KEYFRAMES_FILE = "keyframes.png"  # cutctl.render.keyframes' (not imported: start-up time)
# What a run refused after the IK (tolerance or a limit on q_ref) still writes: the IK part.
IK_LOG_KEYS = ("t", "q_ref", "qd_ref", "pose_cmd", "pose_ik", "phase")
# Reach margins along q_ref (cutctl.robot.reach), (M,) each: sigma_min [m/rad],
# reach_margin [m], joint_limit_margin [rad].
MARGIN_LOG_KEYS = ("sigma_min", "reach_margin", "joint_limit_margin")


def refusal_marks(report: dict) -> dict | None:  # type: ignore[type-arg]
    """Where the plots mark a refusal: its time, the divergence onset and the cause."""
    if report.get("status") != "failed":
        return None
    details = report.get("error_details") or {}
    time_s = details.get("time_s")
    if time_s is None:
        violations = details.get("violations") or []
        time_s = min((v["time_s"] for v in violations), default=None)
    if time_s is None:
        return None
    diagnosis = report.get("diagnosis") or {}
    return {"time_s": float(time_s), "onset_s": details.get("divergence_onset_s"),
            "label": diagnosis.get("cause", "refused").replace("_", " ")}


def _draw_rest(result: ExecutionResult, out_dir: Path,
               workers: Sequence[OutputWorker]) -> list[Path]:
    """The figures no worker draws, and the keyframe strip, drawn here."""
    written: list[Path] = []
    by_workers = {name for worker in workers for name in worker.figures}
    figures = [name for name in PLOT_FILES if name not in by_workers]
    if figures:
        from cutctl.report.plots import plot_execution

        written.extend(plot_execution(result.log, out_dir, figures=figures,
                                      refusal=refusal_marks(result.report)))
    from cutctl.render.keyframes import keyframes_output

    written.extend(keyframes_output(result.log, result.report, out_dir))
    return written


def write_outputs(result: ExecutionResult, out_dir: Path, plots: bool = True,
                  workers: Sequence[OutputWorker] = ()) -> list[Path]:
    """Write the log, the plots and the report into ``out_dir``.

    With ``workers`` (:func:`cutctl.execute.plot_worker.start_output_workers`, started
    by the caller before the execution) the figures are drawn by those processes while
    this renders the keyframe strip, and this waits for them before writing the report;
    the files are the same as those drawn here without them. Workers given nothing to
    do (no plots, or no log) are stopped.

    A run refused after its IK (or a dry run) writes the IK part of the log
    (``IK_LOG_KEYS`` and the margins, no simulated keys) and the plots drawn from it,
    with the refusal marked; one refused before the IK writes no log. A file of an
    earlier run that this one does not rewrite is removed, so nothing stale sits beside
    the new report. Each file is written under a temporary name and renamed, so a
    reader never sees a half-written file; report.json is written last.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    try:
        if "q_ref" in result.log and plots and workers:
            from cutctl.report.plots import PLOT_STRIDE

            refusal = refusal_marks(result.report)
            for worker in workers:
                worker.submit(result.log, out_dir, refusal, stride=PLOT_STRIDE)
        if "q_ref" in result.log:
            keys = (*LOG_KEYS, *MARGIN_LOG_KEYS)
            save_npz_atomic(out_dir / "log.npz", {k: result.log[k] for k in keys
                                                  if k in result.log})
            written.append(out_dir / "log.npz")
            if plots:
                written.extend(_draw_rest(result, out_dir, workers))
                if workers:
                    written.extend(path for worker in workers for path in worker.collect())
                    order = {name: i for i, name in enumerate((*PLOT_FILES, KEYFRAMES_FILE))}
                    written.sort(key=lambda p: order.get(p.name, -1))
    finally:
        for worker in workers:
            worker.close()
    for stale in (out_dir / "log.npz", out_dir / KEYFRAMES_FILE,
                  *(out_dir / name for name in PLOT_FILES)):
        if stale not in written:
            stale.unlink(missing_ok=True)
    save_json_atomic(out_dir / "report.json", result.report)
    written.append(out_dir / "report.json")
    return written

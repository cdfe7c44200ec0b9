"""Write an execution's outputs: ``log.npz``, ``report.json`` and plots, atomically.

The figures are PNG, PDF or SVG (``figure_format``, :data:`cutctl.plotting.FIGURE_FORMATS`);
a figure of an earlier run in any format that this run does not rewrite is removed.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cutctl.errors import RenderError, WorkerDied
from cutctl.files import remove_temporaries, save_json_atomic, save_npz_atomic
from cutctl.plotting import FIGURE_FORMATS
from cutctl.report.plots import plot_files

if TYPE_CHECKING:
    from cutctl.execute.figure_worker import FigureWorker
    from cutctl.execute.keyframe_worker import KeyframeWorker
    from cutctl.execute.pipeline import ExecutionResult

LOG_KEYS = ("t", "q", "qd", "q_ref", "qd_ref", "tau", "pose_cmd", "pose_ik", "pose_sim",
            "force", "torque", "in_tissue", "phase")
KEYFRAMES_FILE = "keyframes.png"  # cutctl.render.keyframes' (not imported: start-up time)
# What a run refused after the IK (tolerance or a limit on q_ref) still writes: the IK part.
IK_LOG_KEYS = ("t", "q_ref", "qd_ref", "pose_cmd", "pose_ik", "phase")
# Reach margins along q_ref (cutctl.robot.reach), (M,) each: sigma_min [m/rad],
# reach_margin [m], joint_limit_margin [rad].
MARGIN_LOG_KEYS = ("sigma_min", "reach_margin", "joint_limit_margin")
# A robot run's approach to the start, as measured (cutctl.fci.executor).
APPROACH_LOG_KEYS = ("approach_t", "approach_q", "approach_qd", "approach_tau")
# A robot run with an F/T sensor (--ft, cutctl.fci.force.FT_LOG_KEYS): the raw wrench in
# the sensor frame (M, 6) [N, N m], its sequence (M,) int64, receive time (M,) int64
# [monotonic ns] and age at the tick (M,) [s].
FT_LOG_KEYS = ("ft_raw", "ft_sequence", "ft_receive_ns", "ft_age_s")


def log_arrays(log: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """What log.npz holds of a result's log: ``LOG_KEYS``, the margins, and a robot
    run's measured approach and F/T keys, in that order (none without an IK: a run
    refused before it writes no log)."""
    if "q_ref" not in log:
        return {}
    keys = (*LOG_KEYS, *MARGIN_LOG_KEYS, *APPROACH_LOG_KEYS, *FT_LOG_KEYS)
    return {k: log[k] for k in keys if k in log}
# The execution figures' files in every format (for temporaries and stale files).
ALL_PLOT_FILES = tuple(name for fmt in FIGURE_FORMATS for name in plot_files(fmt))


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


def _keyframes(result: ExecutionResult, out_dir: Path,
               keyframes: KeyframeWorker | None) -> list[Path]:
    """The keyframe strip: the worker's answer, or rendered here without one.

    Without OpenGL (in the worker too) one line on stderr and no strip
    (:func:`cutctl.render.keyframes.keyframes_output`'s warning); the run's other outputs
    are unaffected. Records ``keyframes_s`` (request to written [s]) in the report's
    ``timing.stages``, and with a worker ``keyframes_ahead_s`` (its preparation [s]).
    """
    if keyframes is None:
        from cutctl.render.keyframes import keyframes_output

        return keyframes_output(result.log, result.report, out_dir)
    try:
        answer = keyframes.collect()
    except RenderError as exc:
        from cutctl.render.keyframes import warn_no_strip

        warn_no_strip(exc)
        return []
    timing = result.report.setdefault("timing", {})
    if isinstance(timing, dict):
        stages = timing.setdefault("stages", {})
        stages["keyframes_s"] = answer.seconds
        stages["keyframes_ahead_s"] = answer.ahead_seconds
    return [answer.result]


def write_outputs(result: ExecutionResult, out_dir: Path, plots: bool = True,
                  keyframes: KeyframeWorker | None = None,
                  figures: FigureWorker | None = None,
                  figure_format: str = "png") -> list[Path]:
    """Write the log, the plots and the report into ``out_dir``.

    With ``keyframes`` (:class:`cutctl.execute.keyframe_worker.KeyframeWorker`, forked
    by the caller with the run's scene before the execution) the strip is rendered by
    that process, its renderer ready; with ``figures``
    (:class:`cutctl.execute.figure_worker.FigureWorker`) the five figures are drawn by
    that one, warm; this waits for both before writing the report. ``figure_format``:
    png, pdf or svg (:data:`cutctl.plotting.FIGURE_FORMATS`; the strip stays a PNG). What a worker
    writes is what is drawn here without it. A worker given nothing to do (no plots, or
    no log) is stopped.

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
        if "q_ref" in result.log:
            refusal = refusal_marks(result.report)
            if plots and figures is not None:
                figures.submit(result.log, out_dir, refusal, figure_format)
            save_npz_atomic(out_dir / "log.npz", log_arrays(result.log))
            written.append(out_dir / "log.npz")
            if plots and keyframes is not None:  # after the log: it is kept whatever fails
                from cutctl.render.replay import replay_from_log

                keyframes.submit(replay_from_log(result.log, result.report, path="log"),
                                 out_dir / KEYFRAMES_FILE)
            if plots:
                drawn = None
                if figures is not None:
                    try:
                        drawn = figures.collect()
                    except (TimeoutError, WorkerDied) as exc:  # hung or dead: draw here
                        print(f"cutctl: warning: {exc}; drawing the figures here",
                              file=sys.stderr)
                if drawn is None:
                    from cutctl.report.plots import plot_execution

                    drawn = plot_execution(result.log, out_dir, refusal=refusal,
                                           fmt=figure_format)
                written.extend(drawn)
                written.extend(_keyframes(result, out_dir, keyframes))
    finally:
        for worker in (figures, keyframes):
            if worker is not None:
                worker.close()
        if figures is not None or keyframes is not None:  # a worker killed mid-write
            remove_temporaries(out_dir, (*ALL_PLOT_FILES, KEYFRAMES_FILE))
    for stale in (out_dir / "log.npz", out_dir / KEYFRAMES_FILE,
                  *(out_dir / name for name in ALL_PLOT_FILES)):
        if stale not in written:
            stale.unlink(missing_ok=True)
    save_json_atomic(out_dir / "report.json", result.report)
    written.append(out_dir / "report.json")
    return written

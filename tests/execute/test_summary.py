"""The terminal summary says which tick and IK step ran (compiled or Python)."""

from __future__ import annotations

from cutctl.report.summary import summarise_execution

TIMING = {"sim_s": 14.7, "wall_s": 0.2, "realtime_factor": 73.5, "total_realtime_factor": 9.0,
          "stages": {"total_s": 1.6}}


def _timing_line(report: dict) -> str:  # type: ignore[type-arg]
    return next(line for line in summarise_execution(report).splitlines()
                if line.startswith("timing:"))


def test_the_timing_line_names_the_tick_and_the_ik_step() -> None:
    line = _timing_line({"status": "ok", "timing": TIMING,
                         "execution": {"loop": "c", **_errors()},
                         "ik": {"kernel": "python", **_ik()}})
    assert line.endswith("; tick in c, IK step in python")
    assert "x73.5 real time" in line


def test_reports_without_them_keep_the_plain_line() -> None:
    line = _timing_line({"status": "ok", "timing": TIMING})
    assert line.endswith("(x9.0 real time)")


def _errors() -> dict:  # type: ignore[type-arg]
    error = {"position_error_mm": {"max": 0.1}}
    return {"position_error_mm": {"max": 0.1}, "orientation_error_deg": {"max": 0.01},
            "free_space": error, "in_tissue": error}


def _ik() -> dict:  # type: ignore[type-arg]
    return {"backend": "pinocchio", "position_error_mm": {"max": 1e-5, "rms": 1e-6},
            "orientation_error_deg": {"max": 1e-6}, "solve_us": {"median": 2.4, "p99": 5.0}}

"""A short human-readable summary of an execution report."""

from __future__ import annotations

from typing import Any


def summarise_execution(report: dict[str, Any]) -> str:
    """Multi-line summary of ``report.json`` for the terminal."""
    lines = [f"status: {report['status']}" + (f" — {report['error']}" if report.get("error")
                                              else "")]
    plan = report.get("plan")
    if plan:
        scaling = plan["time_scaling"]
        lines.append(f"plan: {plan['duration_s']:.2f} s at 1 kHz; cut time scaling "
                     f"x{scaling.get('ratio', 1.0):.3f} (min speed ratio "
                     f"{scaling.get('min_speed_ratio', 1.0):.2f})")
    ik = report.get("ik")
    if ik:
        lines.append(f"IK ({ik['backend']}): position error max "
                     f"{ik['position_error_mm']['max']:.4f} mm, rms "
                     f"{ik['position_error_mm']['rms']:.4f} mm; orientation max "
                     f"{ik['orientation_error_deg']['max']:.4f} deg; solve median "
                     f"{ik['solve_us']['median']:.1f} us, p99 {ik['solve_us']['p99']:.1f} us")
    ex = report.get("execution")
    if ex:
        fs, it = ex["free_space"], ex["in_tissue"]
        lines.append(f"execution: position error max {ex['position_error_mm']['max']:.4f} mm "
                     f"(free space {fs['position_error_mm']['max']:.4f} mm, in tissue "
                     f"{it['position_error_mm']['max']:.4f} mm); orientation max "
                     f"{ex['orientation_error_deg']['max']:.4f} deg")
    limits = report.get("limits")
    if limits:
        ratios = ", ".join(f"{k} {v:.2f}" for k, v in limits["max_ratio"].items())
        lines.append(f"limits: {'ok' if limits['ok'] else 'VIOLATED'}; max ratio {ratios}")
        for violation in limits.get("violations", [])[:5]:
            lines.append(f"  violation: {violation['message']}")
    force = report.get("force")
    if force:
        lines.append(f"force: peak {force['peak_N']:.2f} N, mean in tissue {force['mean_N']:.2f} N"
                     f", cutting resistance mean {force['cutting_direction']['mean_N']:.2f} N "
                     f"({force['in_tissue_s']:.1f} s in tissue, model {force['tissue_model']})")
    timing = report.get("timing")
    if timing and "realtime_factor" in timing:
        stages = timing["stages"]
        ran = [f"{what} in {where}" for what, where in (
            ("tick", (report.get("execution") or {}).get("loop")),
            ("IK step", (report.get("ik") or {}).get("kernel"))) if where]
        lines.append(f"timing: {timing['sim_s']:.2f} s simulated in {timing['wall_s']:.2f} s "
                     f"(x{timing['realtime_factor']:.1f} real time); whole run "
                     f"{stages.get('total_s', 0.0):.2f} s "
                     f"(x{timing.get('total_realtime_factor', 0.0):.1f} real time)"
                     + (f"; {', '.join(ran)}" if ran else ""))
    return "\n".join(lines)

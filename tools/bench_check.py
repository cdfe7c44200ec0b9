#!/usr/bin/env python3
"""Benchmark of ``cutctl check`` (the dry run) and ``cutctl place`` (issue 10's figures).

Prints (no assertions; the machine is shared, so every figure is a median of several
runs and the load average is printed with it):

1. the dry run in a warm process on the shipped example: ``execute_trajectory(...,
   dry_run=True)`` wall time and its stages (plan, IK, margins) [s], median of N;
2. the whole process ``python -m cutctl.cli check trajectories/example.npz`` (start-up
   and imports included): wall time of each of N runs and the median;
3. ``cutctl place`` on the forward-pitched excision of issue 10 (60 x 20 mm ellipse,
   blade pitched +30 deg; refused in the default scene), default region and grid, one
   run in its own process: its printed screening and checking times, the best
   placements' margins, and the total wall time.

Usage: python tools/bench_check.py [--repeats 5] [--process-runs 3] [--skip place]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "trajectories" / "example.npz"


def _load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def bench_in_process(repeats: int) -> None:
    from cutctl.execute.pipeline import execute_trajectory
    from cutctl.trajectory import load_trajectory

    trajectory = load_trajectory(EXAMPLE)
    execute_trajectory(trajectory, dry_run=True)  # warm: caches, first-call costs
    walls, cpus, stages = [], [], []
    for _ in range(repeats):
        start, cpu = time.perf_counter(), time.process_time()
        result = execute_trajectory(trajectory, dry_run=True)
        walls.append(time.perf_counter() - start)
        cpus.append(time.process_time() - cpu)
        stages.append(result.report["timing"]["stages"])
        assert result.ok, result.report["error"]
    keys = [k for k in stages[0] if k.endswith("_s")]
    parts = ", ".join(f"{k[:-2]} {statistics.median(s[k] for s in stages):.3f}" for k in keys)
    print(f"1. dry run in a warm process (example, {result.report['plan']['duration_s']:.1f} s "
          f"plan at 1 kHz): median {statistics.median(walls):.3f} s over {repeats} "
          f"[{', '.join(f'{w:.3f}' for w in walls)}], CPU time median "
          f"{statistics.median(cpus):.3f} s (what it takes on an idle core); stages [s]: "
          f"{parts}; load {_load()}")


def bench_process(runs: int) -> None:
    walls, cpus = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(runs):
            start = time.perf_counter()
            process = subprocess.Popen([sys.executable, "-m", "cutctl.cli", "check",
                                        str(EXAMPLE), "--out", str(Path(tmp) / f"c{i}"),
                                        "--quiet"], cwd=tmp)
            _, status, usage = os.wait4(process.pid, 0)
            walls.append(time.perf_counter() - start)
            cpus.append(usage.ru_utime + usage.ru_stime)
            if os.waitstatus_to_exitcode(status) != 0:
                raise SystemExit(f"cutctl check exited {status}")
    print(f"2. whole process `cutctl check example.npz`: wall median "
          f"{statistics.median(walls):.2f} s [{', '.join(f'{w:.2f}' for w in walls)}], CPU "
          f"median {statistics.median(cpus):.2f} s (start-up and imports included); load "
          f"{_load()}")


def bench_place() -> None:
    from cutctl.skill.generate import generate_trajectory
    from cutctl.skill.nominal import NominalExcision, nominal_excision
    from cutctl.trajectory import save_trajectory

    nominal = nominal_excision(NominalExcision(semi_major=0.030, semi_minor=0.010,
                                               pitch=math.radians(30.0)))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "forward.npz"
        save_trajectory(path, generate_trajectory(5.0, seed=0, nominal=nominal))
        start = time.perf_counter()
        log = Path(tmp) / "place.txt"
        with open(log, "w") as handle:
            process = subprocess.Popen([sys.executable, "-m", "cutctl.cli", "place", str(path),
                                        "-o", str(Path(tmp) / "scene.toml")], stdout=handle,
                                       cwd=tmp)
            _, status, usage = os.wait4(process.pid, 0)
        wall = time.perf_counter() - start
        output = log.read_text()
    print(f"3. `cutctl place` on the forward-pitched excision (exit "
          f"{os.waitstatus_to_exitcode(status)}, process wall {wall:.2f} s, CPU "
          f"{usage.ru_utime + usage.ru_stime:.2f} s, load {_load()}):")
    for line in output.splitlines():
        print(f"   {line}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--process-runs", type=int, default=3)
    parser.add_argument("--skip", default="", help="comma list of: inprocess,process,place")
    args = parser.parse_args()
    skip = set(args.skip.split(","))
    if "inprocess" not in skip:
        bench_in_process(args.repeats)
    if "process" not in skip:
        bench_process(args.process_runs)
    if "place" not in skip:
        bench_place()


if __name__ == "__main__":
    main()

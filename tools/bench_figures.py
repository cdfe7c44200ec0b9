#!/usr/bin/env python3
"""Benchmark of the execution figures (issue 21): their CPU, and the whole ``execute``.

Prints (no assertions; the machine is shared, so every figure is a median over
repeats, CPU time rather than wall time where the work is one process's, and the load
average is printed beside it):

1. in one fresh process of the checkout: the CPU [s] of importing the plotter and
   warming it up (:func:`cutctl.report.plots.warm_up`), then of drawing and writing the
   five figures of the example's log (``time.process_time``: every thread of the
   process, so the PNG encoding threads count), the first time and warm (median of
   ``--repeats``), in each format the checkout has;
2. the whole process ``python -m cutctl.cli execute trajectories/example.npz --out DIR``
   run ``--process-runs`` times: wall time and CPU (user + system of the process and its
   children: the figure and keyframe workers, from ``os.wait4``), median, and the
   report's ``timing.stages.outputs_s`` (log written to report written, waiting for the
   workers) median.

``--root DIR`` runs the checkout at DIR instead of the one this file is in (e.g. an
extracted ``git archive`` of an older commit, for "before" figures; the raster plotter's
``plot_execution`` has no format argument, so only PNG is measured there). The log is
the one an ``execute`` of that checkout writes (section 2's first run, or ``--log``).

Usage: python tools/bench_figures.py [--root DIR] [--repeats 5] [--process-runs 5]
       [--log RUN_DIR/log.npz] [--skip figures,process]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHILD = r"""
import json, statistics, sys, tempfile, time
from pathlib import Path
import numpy as np
t0 = time.process_time()
import cutctl.report.plots as plots
plots.warm_up()
warm = time.process_time() - t0
log = dict(np.load(sys.argv[1], allow_pickle=False))
repeats = int(sys.argv[2])
formats = ["png"]
import inspect
if "fmt" in inspect.signature(plots.plot_execution).parameters:
    formats += ["pdf", "svg"]
out = {"import_warm_s": warm, "formats": {}}
for fmt in formats:
    times = []
    for _ in range(repeats + 1):
        with tempfile.TemporaryDirectory() as tmp:
            kwargs = {} if fmt == "png" else {"fmt": fmt}
            start = time.process_time()
            paths = plots.plot_execution(log, Path(tmp), **kwargs)
            times.append(time.process_time() - start)
            size = sum(p.stat().st_size for p in paths)
    out["formats"][fmt] = {"first_s": times[0], "warm_median_s": statistics.median(times[1:]),
                           "files": len(paths), "bytes": size}
print(json.dumps(out))
"""


def _environment(root: Path) -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=str(root), MPLBACKEND="Agg")
    return env


def run_process(root: Path, out_dir: Path) -> tuple[float, float, float | None]:
    """(wall [s], CPU of the process and its children [s], outputs_s) of one execute."""
    start = time.perf_counter()
    process = subprocess.Popen(
        [sys.executable, "-m", "cutctl.cli", "execute", "trajectories/example.npz",
         "--out", str(out_dir), "--quiet"], cwd=root, env=_environment(root),
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(process.pid, 0)
    wall = time.perf_counter() - start
    process.returncode = os.waitstatus_to_exitcode(status)
    if process.returncode != 0:
        raise SystemExit(f"execute failed ({process.returncode}): "
                         f"{process.stderr.read().decode() if process.stderr else ''}")
    report = json.loads((out_dir / "report.json").read_text())
    outputs = report.get("timing", {}).get("stages", {}).get("outputs_s")
    return wall, usage.ru_utime + usage.ru_stime, outputs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, default=Path(__file__).resolve().parents[1])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--process-runs", type=int, default=5)
    parser.add_argument("--log", type=Path, default=None)
    parser.add_argument("--skip", default="")
    args = parser.parse_args()
    skip = set(filter(None, args.skip.split(",")))
    root = args.root.resolve()
    print(f"root {root}; load average {os.getloadavg()[0]:.2f} (1 min), "
          f"{os.cpu_count()} CPUs")
    with tempfile.TemporaryDirectory() as tmp:
        log = args.log
        if "process" not in skip:
            walls, cpus, outputs = [], [], []
            for i in range(args.process_runs):
                wall, cpu, out_s = run_process(root, Path(tmp) / f"run{i}")
                walls.append(wall)
                cpus.append(cpu)
                if out_s is not None:
                    outputs.append(out_s)
            log = log or Path(tmp) / "run0" / "log.npz"
            print(f"whole execute, {args.process_runs} runs: wall median "
                  f"{statistics.median(walls):.3f} s (min {min(walls):.3f}), CPU median "
                  f"{statistics.median(cpus):.3f} s (min {min(cpus):.3f}); outputs_s median "
                  f"{statistics.median(outputs) if outputs else float('nan'):.3f} s; "
                  f"load now {os.getloadavg()[0]:.2f}")
        if "figures" not in skip:
            if log is None:
                run_process(root, Path(tmp) / "run0")
                log = Path(tmp) / "run0" / "log.npz"
            result = subprocess.run([sys.executable, "-c", CHILD, str(log), str(args.repeats)],
                                    cwd=root, env=_environment(root), check=True,
                                    capture_output=True, text=True)
            figures = json.loads(result.stdout.strip().splitlines()[-1])
            print(f"plotter import + warm-up CPU: {figures['import_warm_s']:.3f} s")
            for fmt, row in figures["formats"].items():
                print(f"five figures {fmt}: CPU first {row['first_s']:.3f} s, warm median "
                      f"{row['warm_median_s']:.3f} s ({args.repeats} repeats); "
                      f"{row['files']} files, {row['bytes'] / 1e3:.0f} kB; "
                      f"load {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()

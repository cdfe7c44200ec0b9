#!/usr/bin/env python3
"""Benchmark of ``import cutctl`` and of the first use of each API name (issue 21).

Prints (no assertions; the machine is shared, so each figure is the median of N fresh
interpreters, with the load average):

1. ``import cutctl`` alone: wall time [s] measured inside a fresh interpreter
   (``time.perf_counter`` around the import, interpreter start-up excluded), and the
   heavy modules it loaded (numpy, scipy, mujoco, pinocchio: none expected);
2. the same with ``python -X importtime``: the cumulative microseconds of ``cutctl``;
3. the first access of each public name (``cutctl.generate``, ``cutctl.check``,
   ``cutctl.execute``, ...) after ``import cutctl``: its wall time [s] and whether MuJoCo
   or Pinocchio is loaded by then (the functions import them when called, not when
   named).

Usage: python tools/bench_import.py [--runs 7]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

HEAVY = ("numpy", "scipy", "mujoco", "pinocchio", "matplotlib", "hmmlearn")

PROBE = """
import json, sys, time
start = time.perf_counter()
import cutctl
imported = time.perf_counter() - start
name = sys.argv[1]
start = time.perf_counter()
if name:
    getattr(cutctl, name)
accessed = time.perf_counter() - start
print(json.dumps({"import_s": imported, "access_s": accessed,
                  "heavy": [m for m in HEAVY_NAMES if m in sys.modules]}))
""".replace("HEAVY_NAMES", repr(HEAVY))


def _probe(name: str) -> dict:
    out = subprocess.run([sys.executable, "-c", PROBE, name], capture_output=True, text=True,
                         check=True).stdout
    return json.loads(out)


def _importtime_us() -> int:
    err = subprocess.run([sys.executable, "-X", "importtime", "-c", "import cutctl"],
                         capture_output=True, text=True, check=True).stderr
    for line in err.splitlines():
        parts = [p.strip() for p in line.split("|")]
        if len(parts) == 3 and parts[2] == "cutctl":
            return int(parts[1])
    raise RuntimeError("no cutctl line in -X importtime's output")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7, help="fresh interpreters per figure")
    args = parser.parse_args()
    print(f"python {sys.version.split()[0]}, load average {os.getloadavg()[0]:.2f}, "
          f"{args.runs} runs per figure (median)")
    runs = [_probe("") for _ in range(args.runs)]
    print(f"import cutctl: {statistics.median(r['import_s'] for r in runs):.4f} s "
          f"(min {min(r['import_s'] for r in runs):.4f}, max "
          f"{max(r['import_s'] for r in runs):.4f}); heavy modules loaded: "
          f"{sorted({m for r in runs for m in r['heavy']}) or 'none'}")
    cumulative = [_importtime_us() for _ in range(args.runs)]
    print(f"-X importtime cumulative for cutctl: {statistics.median(cumulative):.0f} us")
    import cutctl

    for name in ("generate", "load_trajectory", "check", "execute", "features", "bo",
                 "sweep", "Trajectory", "CheckResult", "Run", "InputError"):
        if name not in cutctl.__all__:
            continue
        probes = [_probe(name) for _ in range(max(3, args.runs // 2))]
        access = statistics.median(p["access_s"] for p in probes)
        loaded = sorted({m for p in probes for m in p["heavy"]}) or "none"
        print(f"  cutctl.{name:<16} first access {access:.4f} s; loaded then: {loaded}")


if __name__ == "__main__":
    main()

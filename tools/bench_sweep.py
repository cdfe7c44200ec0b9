#!/usr/bin/env python3
"""Throughput of ``cutctl sweep``'s trial runners on the real chain (issue 8, item 6).

Runs the same default trials (``TrialSettings()``: generate(rho, seed) -> execute in
simulation -> force features) through the process pool and through Ray, each with the
same number of workers, in this order on this machine, and prints for each:

* the overall throughput, trials / wall time of the whole run, worker start-up (and, for
  the pool, its initializer: models, scene and the human reference) included;
* the steady throughput, the trials completed after the first one of each worker
  divided by the time from that point to the last completion (workers warm);
* the median wall time of one trial inside a worker.

``--root DIR`` benchmarks the checkout at DIR (e.g. a ``git worktree`` of an older
commit): its package is imported (workers too, through PYTHONPATH).

``--realism ideal`` runs the trials without the lab realism (friction, delay, noise),
as the code before the realism profiles did.

Usage: python tools/bench_sweep.py [--root DIR] [--trials 12] [--workers 2]
       [--backends pool,ray] [--realism ideal|lab]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any


def _bench(backend: str, trials: int, workers: int, realism: str | None) -> dict[str, float]:
    from cutctl.optimise.sweep import _execute, make_tasks
    from cutctl.optimise.trial import TrialSettings, run_trial

    settings = TrialSettings() if realism is None else TrialSettings(realism=realism)

    rhos = [1.0 + 9.0 * k / max(trials - 1, 1) for k in range(trials)]
    tasks = make_tasks(rhos, 1)
    start = time.perf_counter()
    done: list[float] = []
    walls: list[float] = []
    failed = 0
    for _, result in _execute(tasks, settings, run_trial, backend, workers, "local"):
        done.append(time.perf_counter() - start)
        walls.append(float(result.wall_s))
        failed += not result.ok
    total = done[-1]
    warm_from = done[min(workers, len(done)) - 1]
    steady_n = len(done) - min(workers, len(done))
    steady = steady_n / (total - warm_from) if steady_n and total > warm_from else float("nan")
    return {"total_s": total, "overall": len(done) / total, "steady": steady,
            "trial_s": statistics.median(walls), "failed": failed}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, default=Path(__file__).resolve().parents[1])
    parser.add_argument("--trials", type=int, default=12)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--backends", default="pool,ray")
    parser.add_argument("--realism", default=None,
                        help="TrialSettings.realism (default: the default trial's)")
    args = parser.parse_args()
    root = args.root.resolve()
    sys.path.insert(0, str(root))
    os.environ["PYTHONPATH"] = str(root)  # the workers import the same checkout
    # Ray's workers put the driver's working directory first on their path: run from the
    # checkout, or they would import the one the benchmark was started in.
    os.chdir(root)
    import cutctl

    one, five, _ = os.getloadavg()
    print(f"cutctl from {Path(cutctl.__file__).parent}; {args.trials} trials "
          f"(realism {args.realism or 'default'}) on "
          f"{args.workers} workers; load average {one:.2f} (5 min {five:.2f}) on "
          f"{os.cpu_count()} CPUs")
    print(f"  {'backend':<6} {'wall s':>7} {'trials/s overall':>17} {'trials/s steady':>16} "
          f"{'trial s (median)':>17} {'failed':>6}")
    rows: dict[str, dict[str, Any]] = {}
    for backend in [b for b in args.backends.split(",") if b]:
        row = _bench(backend, args.trials, args.workers, args.realism)
        rows[backend] = row
        print(f"  {backend:<6} {row['total_s']:>7.1f} {row['overall']:>17.2f} "
              f"{row['steady']:>16.2f} {row['trial_s']:>17.2f} {row['failed']:>6}")
    if "pool" in rows and "ray" in rows:
        ray, pool = rows["ray"], rows["pool"]
        print(f"  ray / pool throughput: overall {ray['overall'] / pool['overall']:.2f}, "
              f"steady {ray['steady'] / pool['steady']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

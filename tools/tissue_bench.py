"""Time one tissue-model call (``wrench``) on a realistic cut; print median/p99 [µs].

The motion is a straight 3 mm deep cut at 10 mm/s with ±2 mm, 2 Hz sawing (the
blade is in the tissue for most of it), then the nominal elliptical excision
with sawing (both arcs, with the in-air transfer). The blade states are built
beforehand, so only the model is timed (time.perf_counter_ns around each call).
The cutting model runs twice: on the ideal (homogeneous) phantom and on the lab
phantom (toughness field and stick–slip of ``[heterogeneity]``, seed 0).

The machine is shared, so the per-call times carry other processes' load; the
last column, ``CPU us/call``, is the process CPU time of the fastest of the
passes over the whole motion divided by its calls (least disturbed), and the
ratio line compares lab with ideal from the same run.

Usage: python tools/tissue_bench.py [--kind cutting|viscoelastic|none] [--repeat N]
"""

from __future__ import annotations

import argparse
import gc
import time

import numpy as np

from cutctl.sim.tissue.base import TissueModel
from cutctl.sim.tissue.config import TISSUE_KINDS, load_tissue_model
from cutctl.sim.tissue.drive import BladeMotion, Sawing, excision, straight_cut


def time_calls(model: TissueModel, motion: BladeMotion, repeat: int
               ) -> tuple[np.ndarray, np.ndarray, float]:
    """Per-call times [ns] of ``wrench`` along ``motion``, the in-tissue flags, and the
    least CPU time per call over the passes [µs]."""
    states = motion.states()
    dt = float(motion.t[1] - motion.t[0])
    clock = time.perf_counter_ns
    times = np.empty((repeat, len(states)), dtype=np.int64)
    inside = np.zeros(len(states), dtype=bool)
    cpu = []
    gc.disable()
    try:
        for r in range(repeat):
            model.reset()
            start = time.process_time()
            for k, state in enumerate(states):
                t0 = clock()
                w = model.wrench(state, dt)
                times[r, k] = clock() - t0
                inside[k] = w.in_tissue
            cpu.append((time.process_time() - start) / len(states) * 1e6)
    finally:
        gc.enable()
    return times.ravel(), np.tile(inside, repeat), min(cpu)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kind", choices=TISSUE_KINDS, default=None,
                        help="one model (default: all)")
    parser.add_argument("--repeat", type=int, default=5, help="passes over each motion")
    args = parser.parse_args()
    motions = {
        "straight 10 mm/s, sawing 2 Hz": straight_cut(0.010, duration=4.0,
                                                      sawing=Sawing(frequency=2.0)),
        "excision with sawing 2 Hz": excision(sawing=Sawing(frequency=2.0)),
    }
    kinds = [args.kind] if args.kind else list(TISSUE_KINDS)
    variants = []
    for kind in kinds:
        variants.append((kind, kind, False))
        if kind == "cutting":
            variants.append(("cutting lab", kind, True))
    print(f"{'model':<13} {'motion':<31} {'calls':>7} {'in tissue':>9} "
          f"{'median':>8} {'p99':>8} {'mean':>8} {'in-tissue median':>17} "
          f"{'CPU us/call':>12}  [us]")
    cpu_of: dict[tuple[str, str], float] = {}
    for label, kind, heterogeneous in variants:
        model = load_tissue_model(kind, heterogeneous=heterogeneous, seed=0)
        for name, motion in motions.items():
            ns, inside, cpu = time_calls(model, motion, args.repeat)
            cpu_of[(label, name)] = cpu
            us = ns / 1e3
            inner = np.median(us[inside]) if inside.any() else float("nan")
            print(f"{label:<13} {name:<31} {len(us):>7} {inside.mean():>9.0%} "
                  f"{np.median(us):>8.2f} {np.percentile(us, 99):>8.2f} {us.mean():>8.2f} "
                  f"{inner:>17.2f} {cpu:>12.2f}")
    for name in motions:
        if ("cutting", name) in cpu_of and ("cutting lab", name) in cpu_of:
            print(f"lab / ideal CPU time per call, {name}: "
                  f"{cpu_of[('cutting lab', name)] / cpu_of[('cutting', name)]:.3f}")


if __name__ == "__main__":
    main()

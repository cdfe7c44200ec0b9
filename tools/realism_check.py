#!/usr/bin/env python3
"""Lab vs ideal realism on one trajectory: limits, blade error, forces, loop cost.

Executes the trajectory (default: the shipped example) through the whole pipeline
(plan, IK, checks, simulation) in each realism profile, ``--repeats`` times, and
prints per profile (medians over the repeats; the machine is shared):

* whether the execution stayed within every Franka limit, and the largest limit
  ratio (value / limit) of any quantity;
* the blade position error of the execution against the plan, in free space and in
  the tissue (max and RMS [mm]; it must stay under the 1 mm IK tolerance), and the
  orientation error [deg];
* the measured cutting force (mean in the tissue, peak [N]);
* the loop's cost per tick by part [us] (median over the ticks), its wall and CPU
  time per tick, and the real-time factors (simulated time / loop wall or CPU time;
  on a shared machine the CPU time is the loop's own cost).

Usage: python tools/realism_check.py [--trajectory PATH] [--repeats N] [--seed S]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from cutctl.execute.pipeline import ExecuteOptions, execute_trajectory
from cutctl.paths import TRAJECTORIES_DIR
from cutctl.robot.panda import load_panda_model
from cutctl.robot.scene import build_scene
from cutctl.sim.loop import LOOP_PARTS
from cutctl.trajectory import load_trajectory

PROFILES = ("ideal", "lab")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trajectory", type=Path, default=TRAJECTORIES_DIR / "example.npz")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0, help="noise seed of the lab runs")
    args = parser.parse_args()
    trajectory = load_trajectory(args.trajectory)
    panda, scene = load_panda_model(), build_scene()
    execute_trajectory(trajectory, ExecuteOptions(realism="ideal"), panda=panda, scene=scene)
    rows: dict[str, list[dict[str, float]]] = {name: [] for name in PROFILES}
    reports = {}
    for _ in range(args.repeats):
        for name in PROFILES:  # interleaved: both see the same machine load
            result = execute_trajectory(trajectory, ExecuteOptions(realism=name,
                                                                   noise_seed=args.seed),
                                        panda=panda, scene=scene)
            report = result.report
            reports[name] = (result.ok, report)
            ticks = len(result.log["t"])
            timing = report["timing"]
            row = {part: timing["loop_us_per_tick"][part] for part in LOOP_PARTS}
            row["wall_us"] = timing["wall_s"] / ticks * 1e6
            row["cpu_us"] = report["execution"]["loop_cpu_s"] / ticks * 1e6
            row["rtf"] = timing["realtime_factor"]
            rows[name].append(row)
    print(f"{args.trajectory.name}: {args.repeats} run(s) per profile, noise seed {args.seed}")
    for name in PROFILES:
        ok, report = reports[name]
        execution, force, limits = report["execution"], report["force"], report["limits"]
        worst = max(limits["max_ratio"], key=limits["max_ratio"].get)
        med = {key: float(np.median([r[key] for r in rows[name]])) for key in rows[name][0]}
        free = execution["free_space"]["position_error_mm"]
        tissue = execution["in_tissue"]["position_error_mm"]
        print(f"\n[{name}] status {report['status']}, within every limit: {ok and limits['ok']}"
              f" (largest ratio {limits['max_ratio'][worst]:.3f}, {worst})")
        print(f"  blade error [mm]: free space max {free['max']:.4f} rms {free['rms']:.4f}; "
              f"in tissue max {tissue['max']:.4f} rms {tissue['rms']:.4f}; orientation max "
              f"{execution['orientation_error_deg']['max']:.4f} deg")
        print(f"  force [N]: mean in tissue {force['mean_N']:.3f}, peak {force['peak_N']:.3f}")
        parts = ", ".join(f"{part} {med[part]:.2f}" for part in LOOP_PARTS)
        print(f"  loop [us/tick]: {parts}; sum {sum(med[p] for p in LOOP_PARTS):.2f}; "
              f"wall {med['wall_us']:.2f} -> x{med['rtf']:.1f} real time; CPU "
              f"{med['cpu_us']:.2f} -> x{1e3 / med['cpu_us']:.1f}")
    for clock in ("wall", "cpu"):
        ideal = float(np.median([r[f"{clock}_us"] for r in rows["ideal"]]))
        lab = float(np.median([r[f"{clock}_us"] for r in rows["lab"]]))
        print(f"lab / ideal loop {clock} time per tick: {lab / ideal:.2f}")


if __name__ == "__main__":
    main()

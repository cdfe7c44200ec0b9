#!/usr/bin/env python3
"""Benchmark of ``cutctl execute`` on the shipped example trajectory.

Prints (no assertions; quote medians, the machine is shared):

* IK time per step of both backends, median and p99 [us], and their ratio,
  measured in the same process on the same timed trajectory, with their accuracy;
* the simulation loop's cost per tick split by part: timing (the offline ruckig
  plan, amortised per tick), control, tissue, mj_step, logging [us];
* the loop's real-time factor, and that of the whole execute (planning, IK,
  simulation, outputs with plots), interpreter start-up and imports excluded.

Usage: python tools/bench_execute.py [--repeats N] [--trajectory PATH]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from cutctl.execute.outputs import write_outputs
from cutctl.execute.pipeline import ExecuteOptions, execute_trajectory, plan_motion
from cutctl.ik import make_backend, track_pose_trajectory
from cutctl.paths import TRAJECTORIES_DIR
from cutctl.report.errors import pose_errors
from cutctl.robot.limits import CONTROL_PERIOD_S
from cutctl.robot.panda import load_panda_model
from cutctl.robot.scene import build_scene
from cutctl.sim.loop import LOOP_PARTS
from cutctl.spatial import quaternion_to_matrix
from cutctl.trajectory import load_trajectory


def bench_ik(trajectory_path: Path, repeats: int) -> None:
    panda, scene = load_panda_model(), build_scene()
    timed = plan_motion(load_trajectory(trajectory_path), panda, None)
    origin = scene.config.phantom_position
    rotations = quaternion_to_matrix(timed.quaternion)
    pose_cmd = np.concatenate([timed.position, timed.quaternion], axis=1)
    print(f"IK over the timed example: {len(timed.t)} steps at 1 kHz, {repeats} repeat(s)")
    print(f"  {'backend':<18} {'median us':>10} {'p99 us':>9} {'max mm':>9} {'max deg':>9}")
    medians: dict[str, float] = {}
    for name, solver in (("pinocchio", "daqp"), ("pinocchio", "osqp"), ("mink", "daqp")):
        from cutctl.ik import IKSettings

        settings = IKSettings(solver=solver)
        times: list[np.ndarray] = []
        for _ in range(repeats):
            backend = make_backend(name, panda=panda, scene=scene, settings=settings)
            result = track_pose_trajectory(backend, timed.position + origin, rotations,
                                           timed.linear_velocity, timed.angular_velocity,
                                           panda.q_home, CONTROL_PERIOD_S)
            times.append(np.asarray(result.solve_us, dtype=float))
        solve = np.concatenate(times)
        reached = np.concatenate([result.pose_ik[:, :3] - origin,
                                  result.pose_ik[:, 3:]], axis=1)
        errors = pose_errors(pose_cmd, reached)
        label = f"{name}-{solver}"
        medians[label] = float(np.median(solve))
        print(f"  {label:<18} {np.median(solve):>10.1f} {np.percentile(solve, 99):>9.1f} "
              f"{errors.position.max() * 1e3:>9.5f} {np.degrees(errors.orientation.max()):>9.5f}")
    print(f"  ratio mink-daqp / pinocchio-daqp (median): "
          f"{medians['mink-daqp'] / medians['pinocchio-daqp']:.2f}")
    print(f"  ratio pinocchio-osqp / pinocchio-daqp (median): "
          f"{medians['pinocchio-osqp'] / medians['pinocchio-daqp']:.2f}")


def bench_execute(trajectory_path: Path, repeats: int) -> None:
    trajectory = load_trajectory(trajectory_path)
    panda, scene = load_panda_model(), build_scene()
    execute_trajectory(trajectory, panda=panda, scene=scene)  # warm-up (caches, JIT of numpy)
    rows: list[dict[str, float]] = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            result = execute_trajectory(trajectory, ExecuteOptions(), panda=panda, scene=scene)
            write_outputs(result, Path(tmp), plots=True)
            total = time.perf_counter() - start
        timing = result.report["timing"]
        ticks = len(result.log["t"])
        row = {part: timing["loop_us_per_tick"][part] for part in LOOP_PARTS}
        row["timing"] = timing["stages"]["plan_s"] / ticks * 1e6
        row["rtf_loop"] = timing["realtime_factor"]
        row["rtf_total"] = timing["sim_s"] / total
        row["total_s"] = total
        row["plan_s"] = timing["stages"]["plan_s"]
        row["ik_s"] = timing["stages"]["ik_s"]
        row["sim_s"] = timing["stages"]["sim_s"]
        row["outputs_s"] = total - timing["stages"]["total_s"]
        rows.append(row)
    med = {key: float(np.median([r[key] for r in rows])) for key in rows[0]}
    sim_s = result.report["timing"]["sim_s"]
    print(f"\nexecute of the example: {sim_s:.2f} s simulated, {repeats} run(s), medians")
    print("  loop cost per tick [us]: " + ", ".join(
        f"{part} {med[part]:.2f}" for part in ("timing", *LOOP_PARTS))
          + f"; sum {sum(med[p] for p in ('timing', *LOOP_PARTS)):.2f}")
    print(f"  stages [s]: plan {med['plan_s']:.3f}, IK {med['ik_s']:.3f}, "
          f"simulation {med['sim_s']:.3f}, outputs+plots {med['outputs_s']:.3f}, "
          f"total {med['total_s']:.3f}")
    print(f"  real-time factor: simulation loop x{med['rtf_loop']:.1f} (target >= 20), "
          f"whole execute x{med['rtf_total']:.1f} (target >= 5)")
    report = result.report
    print(f"  accuracy: IK max {report['ik']['position_error_mm']['max']:.5f} mm / "
          f"{report['ik']['orientation_error_deg']['max']:.5f} deg; execution free space max "
          f"{report['execution']['free_space']['position_error_mm']['max']:.4f} mm, in tissue "
          f"max {report['execution']['in_tissue']['position_error_mm']['max']:.4f} mm")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--trajectory", type=Path, default=TRAJECTORIES_DIR / "example.npz")
    args = parser.parse_args()
    bench_ik(args.trajectory, args.repeats)
    bench_execute(args.trajectory, args.repeats)


if __name__ == "__main__":
    main()

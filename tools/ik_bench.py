"""Benchmark of the differential IK backends (cutctl.ik): time per step and accuracy.

For each trajectory and backend (pinocchio + daqp, pinocchio + OSQP, mink + daqp),
runs :func:`cutctl.ik.track_pose_trajectory` at 1 kHz and prints the time of one
``backend.step`` (median and 99th percentile, perf_counter_ns around each call, µs),
the mink / pinocchio-daqp ratio of medians measured in the same run, the tracking
accuracy (max and rms blade position error in mm, orientation error in degrees) and,
for information, how hard the joint reference works the robot (max |qd|/qd_max,
|qdd|/qdd_max, and the smallest distance of q to a Franka position limit).

Trajectories:
* ``arc``: the synthetic excision-like arc of the IK tests (:mod:`cutctl.ik.synthetic`:
  45 x 15 mm ellipse, 3 mm deep, pitch −40°, 12 mm/s, ±2 mm at 3 Hz), from the
  configuration that puts the blade on its start pose (static IK from q_home);
* ``example.npz`` (or the traj.npz files given): timed by ruckig
  (:func:`cutctl.motion.time_excision`) from the blade pose at q_home, as
  ``cutctl execute`` does, and tracked from q_home.

Usage: python tools/ik_bench.py [traj.npz ...] [--repeat N]
(--repeat: best median of N runs per backend, against other load on the machine).
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cutctl.errors import InputError
from cutctl.ik import (
    IKSettings,
    IKTrackingResult,
    make_backend,
    track_pose_trajectory,
)
from cutctl.ik.synthetic import excision_arc
from cutctl.paths import TRAJECTORIES_DIR
from cutctl.robot.limits import CONTROL_PERIOD_S
from cutctl.robot.panda import PandaModel, load_panda_model
from cutctl.robot.reach import static_ik
from cutctl.robot.scene import Scene, build_scene
from cutctl.spatial import FloatArray, matrix_to_quaternion, quaternion_to_matrix
from cutctl.trajectory import load_trajectory

VARIANTS = (("pinocchio", "daqp"), ("pinocchio", "osqp"), ("mink", "daqp"))


@dataclass(frozen=True)
class Case:
    """A world-frame pose trajectory at the control rate and its start configuration."""

    name: str
    positions: FloatArray
    rotations: FloatArray
    linear_velocities: FloatArray
    angular_velocities: FloatArray
    q0: FloatArray


def _arc_case(panda: PandaModel) -> Case:
    arc = excision_arc(origin=panda.scene.phantom_position, dt=CONTROL_PERIOD_S)
    q0 = static_ik(panda, arc.positions[0], arc.rotations[0], panda.q_home).q
    return Case("arc (synthetic)", arc.positions, arc.rotations, arc.linear_velocities,
                arc.angular_velocities, q0)


def _file_case(panda: PandaModel, path: Path) -> Case:
    from cutctl.motion import TaskLimits, time_excision

    trajectory = load_trajectory(path)
    start_position, start_rotation = panda.blade_pose_phantom(panda.q_home)
    timed = time_excision(trajectory, start_position, matrix_to_quaternion(start_rotation),
                          limits=TaskLimits(), rate_hz=1.0 / CONTROL_PERIOD_S)
    return Case(f"{path.name} (ruckig, from home)",
                timed.position + panda.scene.phantom_position,
                quaternion_to_matrix(timed.quaternion), np.asarray(timed.linear_velocity),
                np.asarray(timed.angular_velocity), panda.q_home)


def _run(case: Case, panda: PandaModel, scene: Scene, name: str, solver: str,
         repeat: int) -> IKTrackingResult:
    best: IKTrackingResult | None = None
    for _ in range(repeat):
        backend = make_backend(name, panda, scene, IKSettings(solver=solver))
        result = track_pose_trajectory(backend, case.positions, case.rotations,
                                       case.linear_velocities, case.angular_velocities,
                                       case.q0, CONTROL_PERIOD_S, panda)
        if best is None or np.median(result.solve_us) < np.median(best.solve_us):
            best = result
    assert best is not None
    return best


def _print_case(case: Case, panda: PandaModel, scene: Scene, repeat: int) -> None:
    print(f"\n{case.name}: {len(case.positions)} samples at 1 kHz")
    print(f"  {'backend':<16} {'median us':>9} {'p99 us':>8} {'pos max mm':>11} "
          f"{'pos rms mm':>11} {'ori max deg':>12} {'ori rms deg':>12} "
          f"{'qd/max':>7} {'qdd/max':>8} {'q gap rad':>9}")
    medians: dict[str, float] = {}
    for name, solver in VARIANTS:
        result = _run(case, panda, scene, name, solver, repeat)
        label = f"{name}-{solver}"
        medians[label] = float(np.median(result.solve_us))
        position_mm = result.position_error * 1e3
        orientation_deg = np.degrees(result.orientation_error)
        gap = np.minimum(result.q_ref - panda.limits.q_min, panda.limits.q_max - result.q_ref)
        print(f"  {label:<16} {medians[label]:9.1f} {np.percentile(result.solve_us, 99):8.1f} "
              f"{position_mm.max():11.2e} {np.sqrt(np.mean(position_mm**2)):11.2e} "
              f"{orientation_deg.max():12.2e} {np.sqrt(np.mean(orientation_deg**2)):12.2e} "
              f"{(np.abs(result.qd_ref) / panda.limits.qd_max).max():7.2f} "
              f"{(np.abs(result.qdd_ref) / panda.limits.qdd_max).max():8.2f} "
              f"{gap.min():9.3f}")
    print(f"  ratio of medians: mink / pinocchio-daqp = "
          f"{medians['mink-daqp'] / medians['pinocchio-daqp']:.1f}, "
          f"pinocchio-osqp / pinocchio-daqp = "
          f"{medians['pinocchio-osqp'] / medians['pinocchio-daqp']:.1f}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trajectories", nargs="*", type=Path,
                        help="traj.npz files (default: trajectories/example.npz if present)")
    parser.add_argument("--repeat", type=int, default=1,
                        help="runs per backend, the best median is kept (default 1)")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        print("ik_bench: error: --repeat must be >= 1", file=sys.stderr)
        return 2
    panda = load_panda_model()
    scene = build_scene()
    paths = args.trajectories or [p for p in [TRAJECTORIES_DIR / "example.npz"] if p.is_file()]
    try:
        cases = [_arc_case(panda)] + [_file_case(panda, path) for path in paths]
    except InputError as exc:
        print(f"ik_bench: error: {exc}", file=sys.stderr)
        return 2
    load = os.getloadavg()
    print(f"IK step time and accuracy; {os.cpu_count()} CPUs, load average "
          f"{load[0]:.2f} (other work on the machine inflates the times)")
    for case in cases:
        _print_case(case, panda, scene, args.repeat)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

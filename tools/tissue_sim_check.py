"""Run the tissue model inside the real closed loop (IK -> MuJoCo torque control, 1 kHz).

A straight 3 mm deep cut along +x at 10 mm/s (blade pitched -40°), smooth and
with ±2 mm sawing at 2 Hz, preceded by a 2 s approach from the home pose. The
joint reference comes from the Pinocchio differential IK; the loop
(cutctl.sim.loop.simulate) applies the tissue wrench to the scalpel and logs
the mount force/torque sensor. Prints, over the in-tissue samples: the cutting
force the sensor reads (-F_x in the blade frame) and the model's own force
along travel (mean, peak), the largest per-tick change of the sensed force,
the blade's position and velocity tracking errors in tissue (commanded vs
simulated), and the cost of the tissue model inside the loop. A stable
coupling reads like the kinematic figures of tools/tissue_calibration.py with
small, smooth differences; a large velocity error points at the reference or
the controller (the tissue force follows the blade's real velocity).

Usage: python tools/tissue_sim_check.py [--kind cutting|viscoelastic] [--speed M_PER_S]
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from cutctl.ik import make_backend, track_pose_trajectory
from cutctl.robot.execution import JointReference
from cutctl.robot.panda import load_panda_model
from cutctl.robot.scene import build_scene
from cutctl.sim.loop import simulate
from cutctl.sim.tissue.config import load_tissue_model
from cutctl.sim.tissue.drive import Sawing, motion_from_poses, straight_cut
from cutctl.skill.blends import smoothstep7

APPROACH_S = 4.0  # [s]
DT = 0.001  # [s]


def run(kind: str, speed: float, sawing: Sawing | None) -> str:
    """One closed-loop cut; returns a line of figures."""
    scene = build_scene()
    panda = load_panda_model()
    origin = np.asarray(scene.config.phantom_position, dtype=np.float64)
    cut = straight_cut(speed, depth=0.003, duration=4.0, sawing=sawing, dt=DT)
    q0 = panda.q_home
    home = panda.blade_pose_world(q0)
    start_position = cut.position[0] + origin
    n = round(APPROACH_S / DT)
    s = smoothstep7(np.arange(n) / n)
    approach_position = home.translation + s[:, None] * (start_position - home.translation)
    slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([home.rotation, cut.rotation[0]])))
    approach_rotation = slerp(s).as_matrix()
    t = np.arange(n + len(cut), dtype=np.float64) * DT
    position = np.concatenate([approach_position, cut.position + origin])
    rotation = np.concatenate([approach_rotation, cut.rotation])
    world = motion_from_poses(t, position, rotation)
    ik = track_pose_trajectory(make_backend("pinocchio", panda), world.position, world.rotation,
                               world.linear_velocity, world.angular_velocity, q0, DT, panda)
    reference = JointReference(t, ik.q_ref, ik.qd_ref, ik.qdd_ref)
    record = simulate(scene, reference, load_tissue_model(kind))
    inside = record.in_tissue
    if not inside.any():
        return "the blade never entered the tissue"
    sensed = -record.force[:, 0]  # cutting force at the mount, blade x [N]
    travel = -record.tissue_force[:, 0]  # model force along +x travel [N]
    jump = np.abs(np.diff(record.force, axis=0)).max(axis=1)
    tip_error = np.linalg.norm(record.pose_sim[:, :3] - (position - origin), axis=1)
    velocity_sim = np.gradient(record.pose_sim[:, :3], DT, axis=0)
    velocity_error = np.linalg.norm(velocity_sim - world.linear_velocity, axis=1)
    tissue_us = record.part_ns["tissue"] / 1e3
    realtime = t[-1] / record.wall_s
    return (f"sensed -Fx mean {sensed[inside].mean():5.2f} peak {sensed[inside].max():5.2f} N | "
            f"model travel mean {travel[inside].mean():5.2f} peak {travel.max():5.2f} N | "
            f"max dF/tick {jump[inside[1:]].max():6.3f} N | "
            f"tip error in tissue max {tip_error[inside].max() * 1e3:5.2f} mm, "
            f"velocity error max {velocity_error[inside].max() * 1e3:5.1f} mm/s | "
            f"tissue {np.median(tissue_us):4.1f} us median | {realtime:4.1f}x real time")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kind", default="cutting", choices=("cutting", "viscoelastic"))
    parser.add_argument("--speed", type=float, default=0.010, help="cut speed [m/s]")
    args = parser.parse_args()
    for label, sawing in (("smooth", None), ("sawing 2 Hz", Sawing(frequency=2.0))):
        print(f"{args.kind} {args.speed * 1e3:.0f} mm/s {label:<12} "
              f"{run(args.kind, args.speed, sawing)}")


if __name__ == "__main__":
    main()

"""Plot the ruckig timing of one excision: ds/dt, tip speed and angular speed vs limits.

Usage: python tools/motion_plot.py [traj.npz] --out timing.png [--cut-speed 0.01]

Without a trajectory, times the synthetic excision-like one (±2 mm sawing at 3 Hz).
The start pose is a stand-in for the home pose (25 cm above and beside the phantom).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

from cutctl.errors import InputError
from cutctl.motion import CUT, PHASE_NAMES, TaskLimits, TimedTrajectory, time_excision
from cutctl.motion.synthetic import excision_like_trajectory
from cutctl.plotting import pyplot, save_figure
from cutctl.spatial import euler_to_quaternion
from cutctl.trajectory import load_trajectory

START_POSITION = np.array([0.10, -0.15, 0.25])  # [m], phantom frame
START_QUATERNION = euler_to_quaternion(0.0, np.radians(-20.0), np.radians(30.0))


def plot_timing(timed: TimedTrajectory, limits: TaskLimits, path: Path) -> None:
    """Three panels against time, phases shaded; saved atomically to ``path``."""
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(11, 8), sharex=True)
    t = timed.t
    speed = np.linalg.norm(timed.linear_velocity, axis=1)
    angular = np.linalg.norm(timed.angular_velocity, axis=1)
    axes[0].plot(t, timed.path_rate, lw=1.0)
    axes[0].set_ylabel("ds/dt (1 = nominal)")
    axes[1].plot(t, 1e3 * speed, lw=1.0, label="tip speed")
    axes[1].axhline(1e3 * limits.cut_speed, color="r", ls="--", lw=0.8, label="cut limit")
    axes[1].set_ylabel("speed [mm/s]")
    axes[2].plot(t, angular, lw=1.0, label="angular speed")
    axes[2].axhline(limits.cut_angular_speed, color="r", ls="--", lw=0.8, label="cut limit")
    axes[2].set_ylabel("angular speed [rad/s]")
    axes[2].set_xlabel("time [s]")
    change = np.flatnonzero(np.diff(timed.phase)) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [len(timed) - 1]])
    for a, b in zip(starts, ends, strict=True):
        phase = int(timed.phase[a])
        if phase == CUT:
            for ax in axes:
                ax.axvspan(t[a], t[b], color="0.9", zorder=0)
        if t[b] - t[a] > 0.04 * t[-1]:  # label the phases wide enough to read
            axes[0].text(0.5 * (t[a] + t[b]), 1.02, PHASE_NAMES[phase], ha="center",
                         fontsize=7, transform=axes[0].get_xaxis_transform())
    for ax in axes[1:]:
        ax.legend(loc="upper right", fontsize=8)
    sc = timed.scaling
    fig.suptitle(f"cut {sc.nominal_cut_duration_s:.2f} s -> {sc.timed_cut_duration_s:.2f} s "
                 f"(ratio {sc.ratio:.3f}, min speed ratio {sc.min_speed_ratio:.3f})")
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trajectory", nargs="?", help="traj.npz (default: synthetic)")
    parser.add_argument("--out", type=Path, required=True, help="figure file (.png, .pdf)")
    parser.add_argument("--cut-speed", type=float, help="cut speed limit [m/s]")
    args = parser.parse_args(argv)
    try:
        trajectory = (load_trajectory(args.trajectory) if args.trajectory
                      else excision_like_trajectory())
        limits = TaskLimits()
        if args.cut_speed is not None:
            limits = dataclasses.replace(limits, cut_speed=args.cut_speed)
    except InputError as exc:
        print(f"motion_plot: error: {exc}", file=sys.stderr)
        return 2
    timed = time_excision(trajectory, START_POSITION, START_QUATERNION, limits)
    plot_timing(timed, limits, args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

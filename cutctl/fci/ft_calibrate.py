"""``cutctl ft-calibrate --robot HOST --ft SPEC -o FILE``: the tool's weight on the sensor.

The robot visits ``--poses`` (4-6) static configurations around the home pose (the wrist
turned and tilted, so gravity meets the sensor from different directions), each through
the ``fci`` executor: a checked jerk-limited approach, then a hold of ``HOLD_S`` at the
pose with the sensor streaming and no bias or tare (the offsets must stay what they are
across the poses). At each pose the last ``AVERAGE_S`` of the hold are averaged: the
sensor's wrench, and q, whose blade orientation (cutctl's kinematics, never ``O_T_EE``)
times the mount's R_BS is the sensor's orientation R_PS. The least-squares fit of
F = R^T m g + F0, T = c x F_g + T0 (:func:`cutctl.ft.toolload.fit_tool_load`) is written
with the mount to ``FILE`` (TOML, atomically), which ``execute --robot ... --ft SPEC
--ft-calibration FILE`` reads. The operator confirms the motion once (or ``--yes``).

The mount (``--mount-rpy-deg``, ``--mount-offset-mm``): the sensor frame's axes in the
blade frame, R_BS = Rz(yaw) Ry(pitch) Rx(roll) [deg], and its origin minus the scalpel
mount's, blade axes [mm]; the default is the blade's own axes at the mount.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from cutctl.errors import InputError

HOLD_S = 1.5  # [s] at each pose
AVERAGE_S = 1.0  # [s] the hold's last part, averaged (the approach's motion has settled)
# Joint offsets from home [rad] (joint index -> offset) of the poses, in order: the hand
# as at home, turned about joint 5 either way, tilted about joint 6 with joint 7 turned,
# and a bent elbow. Inside the Panda's and the FR3's ranges by >= 0.1 rad; the fit's
# torque system has a condition number of ~15 over 4-6 of them.
POSE_OFFSETS: tuple[dict[int, float], ...] = (
    {}, {4: 0.7}, {4: -0.7}, {5: 0.6, 6: 1.0}, {5: -0.6, 6: -1.0}, {3: 0.4, 6: 1.6})


def register(subparsers: Any) -> None:
    """Add ``ft-calibrate``."""
    from cutctl.fci.cli import add_robot_arguments

    parser = subparsers.add_parser(
        "ft-calibrate", help="identify the tool's weight on the F/T sensor (robot poses)",
        description="Move the robot through 4-6 static poses and fit the tool's mass, centre "
                    "of mass and the sensor's offsets (F = R^T m g + F0, T = c x F_g + T0).")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="FILE",
                        help="the calibration TOML (for execute --ft-calibration)")
    parser.add_argument("--poses", type=int, default=5,
                        help=f"static poses, 4..{len(POSE_OFFSETS)} (default: 5)")
    parser.add_argument("--mount-rpy-deg", type=float, nargs=3, default=(0.0, 0.0, 0.0),
                        metavar=("ROLL", "PITCH", "YAW"),
                        help="the sensor axes in the blade frame, Rz Ry Rx [deg]")
    parser.add_argument("--mount-offset-mm", type=float, nargs=3, default=(0.0, 0.0, 0.0),
                        metavar=("X", "Y", "Z"),
                        help="the sensor origin minus the scalpel mount, blade axes [mm]")
    parser.add_argument("--scene", type=Path, default=None,
                        help="scene TOML (its home configuration; default robots/scene.toml)")
    add_robot_arguments(parser)
    parser.set_defaults(func=run)


def _rotation_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rz(yaw) Ry(pitch) Rx(roll), angles [rad]."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch),
                              math.sin(pitch), math.cos(yaw), math.sin(yaw))
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


def run(args: argparse.Namespace) -> int:
    """Visit the poses, fit, write the file (see the module docstring)."""
    from dataclasses import replace

    from cutctl.fci.cli import check_robot_arguments, make_robot_executor
    from cutctl.ft.toolload import SensorMount

    if args.robot is None or args.ft is None:
        raise InputError("ft-calibrate needs --robot HOST and --ft SPEC")
    if args.ft_calibration is not None:
        raise InputError("ft-calibrate writes a calibration (-o FILE); --ft-calibration "
                         "is execute's")
    if not 4 <= args.poses <= len(POSE_OFFSETS):
        raise InputError(f"--poses must be 4..{len(POSE_OFFSETS)}, got {args.poses}")
    check_robot_arguments(args)
    from cutctl.fci.cli import force_setup

    setup = force_setup(args)
    assert setup is not None
    if setup.spec.coarse:
        raise InputError("ft-calibrate needs a force sensor: --ft franka is the robot's own "
                         "estimate (the robot compensates its load itself)")
    from cutctl.files import require_writable_dir

    require_writable_dir(args.output.parent if str(args.output.parent) else Path("."),
                         f"-o {args.output}")
    mount = SensorMount(_rotation_rpy(*np.radians(args.mount_rpy_deg)),
                        np.asarray(args.mount_offset_mm, dtype=np.float64) / 1e3)
    from cutctl.execute.check import load_placed_panda

    panda = load_placed_panda(args.scene)
    executor, panda = make_robot_executor(args, panda)
    executor = replace(executor, force=replace(setup, tare=False, mount=mount))
    rotations, wrenches = _visit_poses(executor, panda, args.poses, mount)
    from cutctl.ft.toolload import fit_tool_load, save_ft_calibration

    fit = fit_tool_load(rotations, wrenches)
    save_ft_calibration(args.output, fit, mount, setup.spec.text)
    load = fit.load
    print(f"tool load: {load.mass * 1e3:.1f} g, centre of mass "
          f"({', '.join(f'{v * 1e3:.1f}' for v in load.com)}) mm in the sensor frame; "
          f"residual {fit.rms_force:.3f} N rms, {fit.rms_torque * 1e3:.2f} N mm rms over "
          f"{fit.poses} poses; written to {args.output}")
    return 0


def _visit_poses(executor: Any, panda: Any, poses: int, mount: Any
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(K, 3, 3) R_PS and (K, 6) mean wrench at each pose (one executor run per pose)."""
    from dataclasses import replace

    from cutctl.robot.execution import JointReference
    from cutctl.robot.limits import CONTROL_PERIOD_S

    ticks = round(HOLD_S / CONTROL_PERIOD_S)
    averaged = round(AVERAGE_S / CONTROL_PERIOD_S)
    rotations = np.empty((poses, 3, 3))
    wrenches = np.empty((poses, 6))
    for i, offsets in enumerate(POSE_OFFSETS[:poses]):
        q = panda.q_home.copy()
        for joint, offset in offsets.items():
            q[joint] += offset
        t = np.arange(ticks, dtype=np.float64) * CONTROL_PERIOD_S
        reference = JointReference(t, np.tile(q, (ticks, 1)),
                                   np.zeros((ticks, 7)), np.zeros((ticks, 7)))
        print(f"pose {i + 1}/{poses}", file=sys.stderr)
        record = executor.run(reference)
        executor = replace(executor, confirm=None)  # confirmed once for the whole round
        raw = record.extra["ft_raw"][-averaged:]
        q_mean = record.q[-averaged:].mean(axis=0)
        rotations[i] = panda.blade_pose_phantom(q_mean)[1] @ mount.rotation
        wrenches[i] = raw.mean(axis=0)
    return rotations, wrenches

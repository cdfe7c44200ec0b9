"""Assertions for users' own pytest suites: are my trajectories still executable?

A repository of trajectories can keep them executable, within the joint limits of
its robot, with a test as short as::

    import pytest
    from cutctl.testing import assert_executable, trajectory_files

    @pytest.mark.parametrize("path", trajectory_files("trajectories/"), ids=str)
    def test_executable_on_our_fr3(path):
        assert_executable(path, robot_model="fr3", scene="lab_scene.toml",
                          min_joint_margin_rad=0.1)

:func:`assert_executable` runs :func:`cutctl.check` (the plan, the differential IK,
the IK tolerance, the reach margins and the Franka limits of the joint reference:
everything ``execute`` checks before motion, sub-second, no simulation) and fails
with an ``AssertionError`` that carries the diagnosis: the cause (``joint_limit |
fully_extended | singular | velocity_saturation | out_of_reach``), its time, joint and
margin, when the trajectory would be refused, or when q_ref comes closer to a joint
position limit than ``min_joint_margin_rad`` [rad] (margin = min over the path and the
7 joints of the distance to q_min or q_max, ``report["margins"]``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from cutctl.api import CheckResult, PathLike, TrajectoryLike, check


def assert_executable(trajectory: TrajectoryLike, robot_model: str = "panda",
                      scene: PathLike | None = None, min_joint_margin_rad: float = 0.0,
                      **option_fields: Any) -> CheckResult:
    """Fail unless ``trajectory`` passes every check before motion with a margin.

    Args:
        trajectory: A Trajectory or a traj.npz path.
        robot_model: Whose limits: "panda" or "fr3".
        scene: Scene TOML placing the phantom (None: ``robots/scene.toml``).
        min_joint_margin_rad: Smallest distance of q_ref to a joint position limit
            accepted [rad] (0: only the limits themselves).
        **option_fields: ExecuteOptions fields (``ik_backend``, ``task_limits``, ...).

    Returns:
        The check's result, for further assertions.

    Raises:
        AssertionError: refused (the reason and diagnosis), or closer to a joint
            limit than asked (joint, time, margin).
        cutctl.InputError: a bad file, scene or option (not a failed assertion).
    """
    name = trajectory if isinstance(trajectory, str | os.PathLike) else "trajectory"
    result = check(trajectory, robot_model=robot_model, scene=scene, **option_fields)
    if not result.ok:
        raise AssertionError(f"{name} is not executable on the {robot_model}: "
                             f"{result.describe()}")
    joint = result.margins.get("joint_limit_margin_rad")
    if joint is not None and joint["min"] < min_joint_margin_rad:
        raise AssertionError(
            f"{name} comes {joint['min']:.4f} rad from a position limit of joint "
            f"{joint['joint']} at t = {joint['time_s']:.3f} s on the {robot_model} "
            f"(asked at least {min_joint_margin_rad:.4f} rad)")
    return result


def trajectory_files(folder: PathLike, pattern: str = "*.npz") -> list[Path]:
    """The trajectory files in ``folder`` (recursively, sorted), for
    ``pytest.mark.parametrize``.

    Raises:
        cutctl.InputError: ``folder`` is not a directory or holds no such file (a test
            parametrised over nothing would pass without checking anything).
    """
    from cutctl.errors import InputError

    root = Path(folder)
    if not root.is_dir():
        raise InputError(f"{root}: not a directory of trajectories")
    files = sorted(p for p in root.rglob(pattern) if p.is_file())
    if not files:
        raise InputError(f"{root}: no {pattern} trajectory files")
    return files

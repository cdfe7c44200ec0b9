"""What goes into an executor and what comes out of it, whichever executor it is.

An executor (the MuJoCo simulation in :mod:`cutctl.sim`, a real Franka over the
FCI in :mod:`cutctl.fci`) takes a joint reference at the 1 kHz control rate and
returns the measured state, one sample per control tick k at t_k = t[k]:

* ``JointReference``: q_ref, qd_ref, qdd_ref (M, 7) [rad, rad/s, rad/s^2] from the
  differential IK (mutually consistent finite differences, :mod:`cutctl.ik.track`);
* ``ExecutionRecord``: measured q, qd [rad, rad/s], joint torques tau [N m] (the
  simulation: the commanded motor torques; a Franka: the measured link-side tau_J),
  the blade pose in the phantom frame from the measured q (position xyz [m], then
  quaternion wxyz), the force/torque at the scalpel mount in the blade frame [N,
  N m] (a wrist F/T sensor in the simulation, the robot's external wrench
  estimate on a Franka), whether the blade was in the tissue, and the
  executor's own figures for the report.

Both are plain data: the pipeline (:mod:`cutctl.execute`) checks and reports
them the same way whoever produced them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cutctl.spatial import FloatArray


@dataclass(frozen=True)
class JointReference:
    """Joint reference at the control rate (from the differential IK).

    Attributes:
        t: (M,) sample times [s], period = control period.
        q: (M, 7) joint positions [rad].
        qd: (M, 7) joint velocities [rad/s].
        qdd: (M, 7) joint accelerations [rad/s^2].
    """

    t: FloatArray  # (M,) [s]
    q: FloatArray  # (M, 7) [rad]
    qd: FloatArray  # (M, 7) [rad/s]
    qdd: FloatArray  # (M, 7) [rad/s^2]

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass
class ExecutionRecord:
    """Everything an executor measured, sample k at t_k (state before the tick's command).

    Attributes:
        t: (M,) [s].
        q: (M, 7) measured joint positions [rad].
        qd: (M, 7) measured joint velocities [rad/s].
        tau: (M, 7) joint torques [N m] (commanded in simulation, measured tau_J on a robot).
        pose_sim: (M, 7) executed blade pose in the phantom frame, xyz [m] + wxyz.
        force: (M, 3) external force at the mount, blade frame [N].
        torque: (M, 3) external torque at the mount, blade frame [N m].
        in_tissue: (M,) bool, blade engaged in the phantom.
        tau_initial: (7,) torque held before the first tick [N m] (for the first rate).
        torque_saturated: A commanded torque was clipped at its limit.
        wall_s: Wall time of the run [s].
        part_ns: Per-tick cost of each part of the loop [ns], name -> (M,) int64.
        extra: Executor-specific arrays (e.g. the tissue model's own wrench).
        report: Executor-specific report section (goes into report.json "executor_details").
    """

    t: FloatArray
    q: FloatArray
    qd: FloatArray
    tau: FloatArray
    pose_sim: FloatArray
    force: FloatArray
    torque: FloatArray
    in_tissue: np.ndarray
    tau_initial: FloatArray
    torque_saturated: bool = False
    wall_s: float = 0.0
    part_ns: dict[str, np.ndarray] = field(default_factory=dict)
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    report: dict[str, Any] = field(default_factory=dict)

    @property
    def tissue_force(self) -> FloatArray:
        """(M, 3) the tissue model's own force [N] (simulation only; zeros elsewhere)."""
        return self.extra.get("tissue_force", np.zeros_like(self.force))

"""cutctl.ik: differential inverse kinematics of the blade, two backends, one interface.

``make_backend("pinocchio" | "mink", panda, scene, settings)`` builds an
:class:`IKBackend`; ``backend.reset(q0)`` then ``backend.step(target_next, dt)`` once per
control tick returns the joint configuration at the next tick.
:func:`track_pose_trajectory` runs a backend over a whole trajectory and returns the
joint references (q, qd, qdd) with their accuracy and timing.
"""

from cutctl.ik.base import (
    BACKEND_NAMES,
    SOLVER_NAMES,
    IKBackend,
    IKSettings,
    PoseTarget,
)
from cutctl.ik.factory import make_backend
from cutctl.ik.track import IKTrackingResult, blade_poses, track_pose_trajectory

__all__ = [
    "BACKEND_NAMES",
    "SOLVER_NAMES",
    "IKBackend",
    "IKSettings",
    "IKTrackingResult",
    "PoseTarget",
    "blade_poses",
    "make_backend",
    "track_pose_trajectory",
]

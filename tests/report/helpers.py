"""A synthetic execution log for the figure and strip tests."""

from __future__ import annotations

import numpy as np

from cutctl.spatial import euler_to_quaternion


def synthetic_log(n: int = 900, q_centre: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """A log at 1 kHz with every key the figures and the keyframe strip read; the
    joints move by 0.5 rad about ``q_centre`` (default 0)."""
    t = np.arange(n) * 1e-3
    phase = 2 * np.pi * t / t[-1]
    position = np.stack([0.02 * np.sin(phase), 0.01 * np.cos(phase), 0.001 * t], axis=1)
    quaternion = euler_to_quaternion(0.1 * np.sin(phase), (0.05 * t).astype(np.float64),
                                     0.3 * np.cos(phase))
    pose_cmd = np.concatenate([position, quaternion], axis=1)
    offsets = np.array([1e-5, -2e-5, 3e-5, 0.0, 0.0, 0.0, 0.0])
    centre = np.zeros(7) if q_centre is None else np.asarray(q_centre, dtype=np.float64)
    q_ref = centre + 0.5 * np.sin(np.outer(phase, np.arange(1, 8) * 0.3))
    return {"t": t, "pose_cmd": pose_cmd, "pose_ik": pose_cmd + offsets,
            "pose_sim": pose_cmd + 3 * offsets, "q_ref": q_ref,
            "qd_ref": np.gradient(q_ref, t, axis=0), "q": q_ref + 1e-4,
            "qd": np.gradient(q_ref, t, axis=0) * 1.01,
            "force": np.stack([-np.sin(phase), 0.2 * np.cos(phase), 0.1 + 0 * t], axis=1),
            "torque": 0.01 * np.stack([np.cos(phase), np.sin(phase), t], axis=1),
            "in_tissue": (t > 0.2) & (t < 0.7), "sigma_min": 0.1 + 0.01 * np.sin(phase),
            "reach_margin": 0.05 + 0 * t, "joint_limit_margin": 0.3 + 0.1 * np.cos(phase),
            "phase": np.ones(n, dtype=np.int8)}

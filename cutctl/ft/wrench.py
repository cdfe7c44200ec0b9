"""Raw sensor wrenches to the log's force/torque: tare, tool weight, blade frame.

For tick k with the sensor reading w_k = (f_k, m_k) in its frame S, the sensor's
orientation R_k = R_PB,k R_BS in the phantom frame (R_PB from cutctl's kinematics at the
measured q), the tool's weight G(R) (:class:`cutctl.ft.toolload.ToolLoad`, zero without
a calibration) and the tare window T (static, at the hover pose, before contact):

    w_ext,k = w_k - G(R_k) - mean_{j in T} (w_j - G(R_j))

in S; then at the scalpel mount M in blade axes, like the simulation's sensor,

    f_B = R_BS f_S,        m_B = R_BS m_S + p x f_B,

p the sensor origin minus the mount's, blade axes. The tare also removes the sensor's
offsets F0, T0 (and whatever bias the box kept), so they are not subtracted again.
"""

from __future__ import annotations

import numpy as np

from cutctl.ft.toolload import SensorMount, ToolLoad
from cutctl.spatial import FloatArray


def external_wrench_in_blade(raw: FloatArray, blade_rotations: FloatArray,
                             tare: slice, load: ToolLoad | None = None,
                             mount: SensorMount | None = None
                             ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The external wrench at the mount in blade axes (see the module docstring).

    Args:
        raw: (M, 6) sensor readings in S [N, N m].
        blade_rotations: (M, 3, 3) R_PB at each tick.
        tare: The ticks of the tare window (indices into raw).
        load: The tool's weight (None: not compensated).
        mount: The sensor's mounting (None: S = the blade axes at the mount).

    Returns:
        force (M, 3) [N], torque (M, 3) [N m] and the tare (6,) subtracted in S.
    """
    mount = mount or SensorMount()
    compensated = np.array(raw, dtype=np.float64)
    if load is not None and load.mass > 0:
        sensor_rotations = blade_rotations @ mount.rotation
        compensated -= load.gravity_wrench(sensor_rotations)
    window = compensated[tare]
    offset = window.mean(axis=0) if len(window) else np.zeros(6)
    compensated -= offset
    force = compensated[:, :3] @ mount.rotation.T
    torque = compensated[:, 3:] @ mount.rotation.T + np.cross(mount.offset, force)
    return force, torque, offset

"""Run a differential-IK backend over a whole blade pose trajectory (world frame).

Sample conventions (M samples, period ``dt``):

* ``q_ref[0] = q0`` (the start configuration); ``q_ref[k + 1] = backend.step(target k+1)``.
* ``qd_ref`` and ``qdd_ref`` are derivatives of ``q_ref`` by second-order finite
  differences (:func:`numpy.gradient`: central differences inside, second-order
  one-sided at the ends): ``qd_ref = d q_ref / dt`` and ``qdd_ref = d qd_ref / dt``, so
  that the three are mutually consistent to O(dt²) at the sample times, as a joint
  impedance controller expects (q_ref, qd_ref and the qdd_ref feedforward at the
  same instant). For M = 1 they are zero; for M = 2 first-order differences are used.
* ``pose_ik`` is the forward kinematics of ``q_ref`` (Pinocchio, blade frame, world):
  position xyz then quaternion wxyz; errors are against the targets (position as a
  Euclidean distance [m], orientation as the angle of the relative rotation [rad]).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from cutctl.errors import InputError
from cutctl.ik.base import IKBackend, PoseTarget, check_configuration
from cutctl.robot.panda import PandaModel, load_panda_model
from cutctl.spatial import FloatArray, matrix_to_quaternion, rotation_angle_between


@dataclass(frozen=True)
class IKTrackingResult:
    """Joint references and accuracy of an IK run over M samples.

    Attributes:
        q_ref: (M, 7) joint positions [rad]; q_ref[0] = q0.
        qd_ref: (M, 7) joint velocities [rad/s] (finite differences of q_ref).
        qdd_ref: (M, 7) joint accelerations [rad/s²] (finite differences of qd_ref).
        pose_ik: (M, 7) blade pose from the kinematics of q_ref, world frame
            (position [m], quaternion wxyz).
        position_error: (M,) distance of the blade tip to its target [m].
        orientation_error: (M,) angle of the blade's rotation error [rad].
        solve_us: (M − 1,) wall time of each ``backend.step`` [µs].
        backend: Backend name.
        solver: QP solver name.
        dt: Sample period [s].
        kernel: The step that ran: "c" (the Pinocchio backend's compiled step) or
            "python".
    """

    q_ref: FloatArray
    qd_ref: FloatArray
    qdd_ref: FloatArray
    pose_ik: FloatArray
    position_error: FloatArray
    orientation_error: FloatArray
    solve_us: FloatArray
    backend: str
    solver: str
    dt: float
    kernel: str = "python"


def _check_array(name: str, value: FloatArray, shape: tuple[int, ...]) -> FloatArray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != shape:
        raise InputError(f"IK tracking: {name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"IK tracking: {name} has non-finite values")
    return np.ascontiguousarray(arr)


def _check_rotations(name: str, rotations: FloatArray, tolerance: float = 1e-6) -> None:
    """Refuse matrices that are not rotations (RᵀR = I, det R = +1, to ``tolerance``)."""
    gram = np.einsum("...ji,...jk->...ik", rotations, rotations)
    orthogonality = np.abs(gram - np.eye(3)).max(axis=(-2, -1))
    determinant = np.linalg.det(rotations)
    bad = np.flatnonzero((orthogonality > tolerance) | (np.abs(determinant - 1.0) > tolerance))
    if bad.size:
        raise InputError(f"IK tracking: {name}[{bad[0]}] is not a rotation matrix")


def differentiate(samples: FloatArray, dt: float) -> FloatArray:
    """d samples / dt along axis 0 by second-order finite differences (zeros if M = 1)."""
    if len(samples) < 2:
        return np.zeros_like(samples)
    return np.gradient(samples, dt, axis=0, edge_order=2 if len(samples) > 2 else 1)


def blade_poses(q: FloatArray, panda: PandaModel | None = None
                ) -> tuple[FloatArray, FloatArray]:
    """Forward kinematics of the blade for (M, 7) configurations: positions (M, 3) [m]
    and rotations (M, 3, 3), world frame."""
    panda = panda or load_panda_model()
    model = panda.model
    data = model.createData()
    positions = np.empty((len(q), 3))
    rotations = np.empty((len(q), 3, 3))
    pose = data.oMf[panda.blade_frame_id]
    position_view, rotation_view = pose.translation, pose.rotation  # live views of oMf
    frames_kinematics = pin.framesForwardKinematics
    for k, qk in enumerate(q):
        frames_kinematics(model, data, qk)
        positions[k] = position_view
        rotations[k] = rotation_view
    return positions, rotations


def track_pose_trajectory(backend: IKBackend, positions: FloatArray, rotations: FloatArray,
                          linear_velocities: FloatArray, angular_velocities: FloatArray,
                          q0: FloatArray, dt: float, panda: PandaModel | None = None
                          ) -> IKTrackingResult:
    """Run ``backend`` over M targets sampled every ``dt`` [s], starting at ``q0``.

    Args:
        backend: An IK backend (it is reset to ``q0`` with target 0).
        positions: (M, 3) blade tip targets [m], world frame.
        rotations: (M, 3, 3) blade orientation targets, world frame.
        linear_velocities: (M, 3) blade tip velocities [m/s], world frame.
        angular_velocities: (M, 3) blade angular velocities [rad/s], world frame.
        q0: (7,) start configuration [rad] (ideally with the blade at target 0).
        dt: Sample period [s].
        panda: Model used for the forward kinematics of the result (default: cached).

    Returns:
        The joint references and their accuracy (see the module docstring).

    Raises:
        InputError: Shapes, non-finite values, non-rotation matrices or dt are wrong.
    """
    positions = np.asarray(positions)
    m = positions.shape[0] if positions.ndim == 2 else 0
    if m < 1:
        raise InputError(f"IK tracking: positions must have shape (M, 3) with M >= 1, "
                         f"got {positions.shape}")
    positions = _check_array("positions", positions, (m, 3))
    rotations = _check_array("rotations", rotations, (m, 3, 3))
    _check_rotations("rotations", rotations)
    linear_velocities = _check_array("linear_velocities", linear_velocities, (m, 3))
    angular_velocities = _check_array("angular_velocities", angular_velocities, (m, 3))
    q_start = check_configuration(q0)
    if not (np.isfinite(dt) and dt > 0.0):
        raise InputError(f"IK tracking: dt must be a positive number of seconds, got {dt!r}")

    q_ref = np.empty((m, 7))
    q_ref[0] = q_start
    solve_ns = np.empty(m - 1, dtype=np.int64)
    backend.reset(q_start, PoseTarget(positions[0], rotations[0], linear_velocities[0],
                                      angular_velocities[0]))
    clock = time.perf_counter_ns
    # The compiled Pinocchio step reads the targets by row and writes q_ref[k] itself
    # (the same steps as step(target k, dt)); other backends take the targets one by one.
    # On the same model it also keeps the blade pose its kinematics computed at each
    # q_ref[k − 1], which is then the forward kinematics of the result (Pinocchio's
    # placement bit for bit, or the compiled chain's within 4e-16 when the stepper runs
    # the whole trajectory in C: step_kernel).
    panda = panda or load_panda_model()
    fk_positions, fk_rotations = np.empty((m, 3)), np.empty((m, 3, 3))
    same_model = backend.shares_kinematics(panda)
    advance = backend.trajectory_stepper(
        positions, rotations, linear_velocities, angular_velocities, q_ref, dt,
        pose_out=(fk_positions, fk_rotations) if same_model else None)
    if advance is not None:
        advance.run_all(solve_ns)
    else:
        step = backend.step
        make_target = PoseTarget._make  # tuple.__new__ on the zipped rows (views)
        rows = zip(positions[1:], rotations[1:], linear_velocities[1:],
                   angular_velocities[1:], strict=True)
        for k, fields in enumerate(rows, start=1):
            target = make_target(fields)
            start = clock()
            q_ref[k] = step(target, dt)
            solve_ns[k - 1] = clock() - start
    solve_us = solve_ns * 1e-3

    if advance is not None and same_model:  # rows 0..M−2 came with the steps
        fk_positions[-1:], fk_rotations[-1:] = blade_poses(q_ref[-1:], panda)
    else:
        fk_positions, fk_rotations = blade_poses(q_ref, panda)
    qd_ref = differentiate(q_ref, dt)
    return IKTrackingResult(
        q_ref=q_ref,
        qd_ref=qd_ref,
        qdd_ref=differentiate(qd_ref, dt),
        pose_ik=np.concatenate([fk_positions, matrix_to_quaternion(fk_rotations)], axis=1),
        position_error=np.linalg.norm(fk_positions - positions, axis=1),
        orientation_error=np.asarray(rotation_angle_between(fk_rotations, rotations)),
        solve_us=solve_us,
        backend=backend.name,
        solver=backend.solver,
        dt=float(dt),
        kernel=backend.kernel,
    )

"""Shared test inputs for the IK tests."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from cutctl.ik.base import IKBackend, PoseTarget, check_configuration
from cutctl.robot.panda import PandaModel, load_panda_model
from cutctl.spatial import FloatArray


def random_start(panda: PandaModel, rng: np.random.Generator, reach: float
                 ) -> tuple[np.ndarray, PoseTarget, PoseTarget]:
    """(q, current target, next target): q within 0.1 rad of home (well conditioned, clear
    of the limits), the targets ``reach`` [m / rad] off the blade pose at q, with small
    random twists; the next target has the same pose and another twist."""
    q = panda.q_home + rng.uniform(-0.1, 0.1, 7)
    pose = panda.blade_pose_world(q)
    current = PoseTarget(pose.translation + reach * rng.normal(size=3),
                         pin.exp3(reach * rng.normal(size=3)) @ pose.rotation,
                         0.01 * rng.normal(size=3), 0.02 * rng.normal(size=3))
    target_next = PoseTarget(current.position, current.rotation,
                             0.01 * rng.normal(size=3), 0.02 * rng.normal(size=3))
    return q, current, target_next


def limit_stream(panda: PandaModel, joint_margin: float, upper: bool, ticks: int = 400,
                 twist: bool = False) -> tuple[np.ndarray, list[PoseTarget], float]:
    """Targets that drive joint 4 at 1 rad/s from 0.25 rad inside its margin-reduced limit
    into it (past it from tick 250): (start q, targets, that limit [rad]). ``twist``: each
    target carries a small constant twist (else static targets)."""
    joint = 3
    q0 = panda.q_home.copy()
    margin_limit = (panda.limits.q_max[joint] - joint_margin if upper
                    else panda.limits.q_min[joint] + joint_margin)
    direction = 1.0 if upper else -1.0
    q0[joint] = margin_limit - direction * 0.25
    targets = []
    for k in range(ticks):
        qk = q0.copy()
        qk[joint] += direction * 1e-3 * k  # [rad]
        pose = panda.blade_pose_world(qk)
        targets.append(PoseTarget(pose.translation, pose.rotation, 0.01 * np.ones(3),
                                  0.02 * np.ones(3)) if twist
                       else PoseTarget.static(pose.translation, pose.rotation))
    return q0, targets, float(margin_limit)


def converge_to_pose(backend: IKBackend, position: FloatArray, rotation: FloatArray,
                    q_init: FloatArray, dt: float = 0.01, max_steps: int = 3000,
                    linear_speed: float = 0.1, angular_speed: float = 0.5,
                    position_tolerance: float = 1e-7, orientation_tolerance: float = 1e-6,
                    panda: PandaModel | None = None) -> tuple[FloatArray, float, float]:
    """Drive ``backend``'s differential step to a fixed pose; the configuration it reaches.

    A test of the backends (their step converges, within their limits), not a static
    IK of the package: that is :func:`cutctl.robot.reach.static_ik`.

    The blade is first led along the straight line / rotation geodesic from its pose at
    ``q_init`` to the goal at bounded speeds (a dead-beat jump to a far pose would let
    the linearisation wander into another branch of the arm), then held at the goal
    until the errors are below the tolerances or ``max_steps`` is spent. The backend's
    joint position and velocity limits hold at every step (``dt`` sets the step size).

    Args:
        backend: An IK backend (it is reset to ``q_init``).
        position: (3,) goal blade tip position [m], world frame.
        rotation: (3, 3) goal blade orientation, world frame.
        q_init: (7,) initial configuration [rad].
        dt: Pseudo time step [s].
        max_steps: Step budget (approach included).
        linear_speed: Blade speed of the approach [m/s].
        angular_speed: Blade angular speed of the approach [rad/s].
        position_tolerance: Stop once the position error is below this [m] ...
        orientation_tolerance: ... and the orientation error below this [rad].
        panda: Model for the approach and the convergence check (default: cached).

    Returns:
        (q, position_error [m], orientation_error [rad]) at the end; the caller decides
        whether the errors are acceptable (an unreachable pose leaves them large).
    """
    panda = panda or load_panda_model()
    data = panda.model.createData()
    goal_position = np.asarray(position, dtype=np.float64).reshape(3)
    goal_rotation = np.asarray(rotation, dtype=np.float64).reshape(3, 3)
    q = check_configuration(q_init, "q_init")
    pin.framesForwardKinematics(panda.model, data, q)
    start_position = data.oMf[panda.blade_frame_id].translation.copy()
    start_rotation = data.oMf[panda.blade_frame_id].rotation.copy()
    rotation_vector = pin.log3(start_rotation.T @ goal_rotation)  # [rad], start frame
    distance = float(np.linalg.norm(goal_position - start_position))
    duration = max(distance / linear_speed, float(np.linalg.norm(rotation_vector)) / angular_speed)
    n_approach = int(np.ceil(duration / dt))

    def target_at(fraction: float) -> PoseTarget:
        return PoseTarget.static(start_position + fraction * (goal_position - start_position),
                                 start_rotation @ pin.exp3(fraction * rotation_vector))

    def errors(qk: FloatArray) -> tuple[float, float]:
        pin.framesForwardKinematics(panda.model, data, qk)
        pose = data.oMf[panda.blade_frame_id]
        return (float(np.linalg.norm(pose.translation - goal_position)),
                float(np.linalg.norm(pin.log3(goal_rotation @ pose.rotation.T))))

    backend.reset(q)
    goal = PoseTarget.static(goal_position, goal_rotation)
    for k in range(min(n_approach, max_steps)):
        q = backend.step(target_at((k + 1) / n_approach) if k + 1 < n_approach else goal, dt)
    position_error, orientation_error = errors(q)
    for _ in range(max_steps - min(n_approach, max_steps)):
        if position_error < position_tolerance and orientation_error < orientation_tolerance:
            break
        q = backend.step(goal, dt)
        position_error, orientation_error = errors(q)
    return q, position_error, orientation_error

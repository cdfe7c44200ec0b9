"""The Pinocchio backend's closed-form step is the minimiser of the box QP of cutctl.ik.base.

The QP is assembled here independently from its definition (Jacobian, pose error, costs,
damping, posture, clipped limit bounds) and solved by daqp; the backend's step must
give the same displacement, whether its unconstrained Cholesky solution lies in the box
(no solver call) or a bound is active (the solver is called).
"""

from __future__ import annotations

import daqp
import numpy as np
import pinocchio as pin
import pytest

from cutctl.ik.base import IKSettings, PoseTarget
from cutctl.ik.pinocchio_qp import PinocchioQPBackend
from cutctl.robot.panda import PandaModel
from tests.ik.helpers import limit_stream, random_start


def reference_step(panda: PandaModel, settings: IKSettings, q: np.ndarray,
                   current: PoseTarget, target_next: PoseTarget, dt: float) -> np.ndarray:
    """Δq [rad] of the displacement QP of cutctl.ik.base, solved by daqp."""
    data = panda.model.createData()
    jac = pin.computeFrameJacobian(panda.model, data, q, panda.blade_frame_id,
                                   pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    pose = data.oMf[panda.blade_frame_id]
    error = np.concatenate([current.position - pose.translation,
                            pin.log3(current.rotation @ pose.rotation.T)])
    twist = np.concatenate([current.linear_velocity + target_next.linear_velocity,
                            current.angular_velocity + target_next.angular_velocity]) / 2
    delta = twist * dt + settings.feedback_gain * error  # [m, rad]
    cost = np.diag([settings.position_cost] * 3 + [settings.orientation_cost] * 3)
    mu = settings.lm_damping * float(np.sum((cost @ delta) ** 2))
    hessian = (jac.T @ cost @ cost @ jac
               + (settings.posture_cost**2 + settings.damping + mu) * np.eye(7))
    gradient = -(jac.T @ cost @ cost @ delta + settings.posture_cost**2
                 * settings.posture_gain * (panda.q_home - q))
    box = settings.velocity_scale * panda.limits.qd_max * dt
    low = np.clip(settings.limit_gain * (panda.limits.q_min + settings.joint_margin - q),
                  -box, box)
    high = np.clip(settings.limit_gain * (panda.limits.q_max - settings.joint_margin - q),
                   -box, box)
    # daqp on v = Δq / dt (H v = −gradient / dt), the scale its tolerances suit.
    solution, _, exitflag, _ = daqp.solve(hessian, gradient / dt, np.zeros((0, 7)),
                                          high / dt, low / dt, np.zeros(7, dtype=np.int32))
    assert exitflag >= 0
    return np.clip(np.asarray(solution) * dt, low, high)


@pytest.mark.parametrize("settings", [IKSettings(), IKSettings(orientation_cost=0.3),
                                      IKSettings(position_cost=3.0, orientation_cost=3.0),
                                      IKSettings(feedback_gain=0.5, posture_cost=1e-2),
                                      IKSettings(lm_damping=5.0, damping=1e-6),
                                      IKSettings(posture_cost=0.0, damping=1e-5)])
@pytest.mark.parametrize("reach", [1e-4, 0.05])
@pytest.mark.parametrize("kernel", [True, False])  # the C step and Python's
def test_step_is_the_box_qp_minimiser(panda: PandaModel, settings: IKSettings,
                                      reach: float, kernel: bool | None) -> None:
    """Random configurations around home, targets and twists: 0.1 mm / 0.1 mrad reaches
    leave the bounds inactive (closed form), 5 cm / 50 mrad ones saturate the velocity box
    (solver); the same Δq either way, from the compiled step and from the Python one."""
    rng = np.random.default_rng(7)
    dt = 1e-3
    backend = PinocchioQPBackend(panda, settings, kernel=kernel)
    assert backend.kernel == ("c" if kernel else "python")
    fallbacks_before = backend.fallbacks
    for _ in range(20):
        # Well-conditioned and clear of the limits; the posture task then asks for a
        # self-motion of g_post (q_home − q) ≤ 1 mrad a tick, inside the velocity box.
        q, current, target_next = random_start(panda, rng, reach)
        backend.reset(q, current)
        step = backend.step(target_next, dt) - q
        expected = reference_step(panda, settings, q, current, target_next, dt)
        np.testing.assert_allclose(step, expected, rtol=0.0, atol=1e-10)
        np.testing.assert_allclose(backend.last_velocity, step / dt, rtol=1e-9, atol=1e-12)
    solver_calls = backend.fallbacks - fallbacks_before
    if reach < 1e-3:
        assert solver_calls == 0  # every minimiser inside the box
    else:
        assert solver_calls > 0  # the box is active


@pytest.mark.parametrize(("upper", "solver"), [(True, "daqp"), (False, "daqp"),
                                               (True, "osqp")])
def test_steps_across_the_limit_band_match_the_box_qp(panda: PandaModel, upper: bool,
                                                      solver: str) -> None:
    """A pose stream that drives joint 4 at 1 rad/s from 0.25 rad inside its range into
    its limit: every step, before, across and inside the band within m/g of the limit
    (where the step's clearance bound no longer vouches for the box ±m), equals the box
    QP's minimiser (by daqp, or OSQP + polish), and the clearance bound never exceeds the
    exact clearance."""
    settings = IKSettings(solver=solver)
    dt = 1e-3
    joint = 3
    q0, targets, margin_limit = limit_stream(panda, settings.joint_margin, upper)
    backend = PinocchioQPBackend(panda, settings)
    backend.reset(q0, targets[0])
    band_steps = 0
    for k in range(1, len(targets)):
        q = backend.q
        step = backend.step(targets[k], dt) - q
        expected = reference_step(panda, settings, q, targets[k - 1], targets[k], dt)
        np.testing.assert_allclose(step, expected, rtol=0.0, atol=1e-10)
        assert backend._clearance_bound() <= backend._exact_clearance() + 1e-15
        band_steps += backend._exact_clearance() < 0.0
    assert band_steps > 50  # the band was entered, and the limit gain held the joint
    assert backend.fallbacks > 0
    assert abs(backend.q[joint] - margin_limit) < 0.05

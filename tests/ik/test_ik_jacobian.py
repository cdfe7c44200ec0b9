"""The blade Jacobian the Pinocchio backend uses (LOCAL_WORLD_ALIGNED) is the derivative
of the blade pose: against central finite differences of FK and against MuJoCo's."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin

from cutctl.robot.panda import PandaModel
from cutctl.robot.scene import Scene

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _random_configurations(panda: PandaModel, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(panda.limits.q_min, panda.limits.q_max, size=(n, 7))


def _blade_pose(panda: PandaModel, data: pin.Data, q: np.ndarray) -> tuple:
    pin.framesForwardKinematics(panda.model, data, q)
    pose = data.oMf[panda.blade_frame_id]
    return pose.translation.copy(), pose.rotation.copy()


def test_jacobian_matches_finite_differences_of_fk(panda: PandaModel) -> None:
    data = panda.model.createData()
    eps = 1e-6  # [rad]
    for q in _random_configurations(panda, 50, seed=1):
        jac = pin.computeFrameJacobian(panda.model, data, q, panda.blade_frame_id, LWA)
        numeric = np.empty((6, 7))
        for i in range(7):
            step = np.zeros(7)
            step[i] = eps
            p_plus, r_plus = _blade_pose(panda, data, q + step)
            p_minus, r_minus = _blade_pose(panda, data, q - step)
            numeric[:3, i] = (p_plus - p_minus) / (2 * eps)  # [m/rad], world axes
            # World-frame angular velocity: R(q + ε) = exp(ω 2ε) R(q − ε).
            numeric[3:, i] = pin.log3(r_plus @ r_minus.T) / (2 * eps)
        np.testing.assert_allclose(jac, numeric, atol=1e-8)


def test_jacobian_matches_mujoco_site_jacobian(panda: PandaModel, scene: Scene) -> None:
    data = panda.model.createData()
    mj_data = mujoco.MjData(scene.model)
    jacp = np.zeros((3, scene.model.nv))
    jacr = np.zeros((3, scene.model.nv))
    for q in _random_configurations(panda, 20, seed=2):
        jac = pin.computeFrameJacobian(panda.model, data, q, panda.blade_frame_id, LWA)
        mj_data.qpos[scene.qpos_adr] = q
        mujoco.mj_kinematics(scene.model, mj_data)
        mujoco.mj_comPos(scene.model, mj_data)
        mujoco.mj_jacSite(scene.model, mj_data, jacp, jacr, scene.blade_site_id)
        np.testing.assert_allclose(jac[:3], jacp[:, scene.dof_adr], atol=1e-12)
        np.testing.assert_allclose(jac[3:], jacr[:, scene.dof_adr], atol=1e-12)

"""Pinocchio and MuJoCo see the same Panda + scalpel: blade pose, Jacobian, dynamics."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from cutctl.robot.panda import load_panda_model
from cutctl.robot.scene import build_scene


@pytest.fixture(scope="module")
def models():  # type: ignore[no-untyped-def]
    return load_panda_model(), build_scene()


def _random_configurations(n: int, seed: int = 0) -> np.ndarray:
    limits = load_panda_model().limits
    return np.random.default_rng(seed).uniform(limits.q_min, limits.q_max, size=(n, 7))


def test_blade_pose_and_jacobian_agree(models) -> None:  # type: ignore[no-untyped-def]
    panda, scene = models
    model, data = scene.model, mujoco.MjData(scene.model)
    pdata = panda.model.createData()
    jacp, jacr = np.zeros((3, 7)), np.zeros((3, 7))
    for q in _random_configurations(200):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_jacSite(model, data, jacp, jacr, scene.blade_site_id)
        pin.computeJointJacobians(panda.model, pdata, q)
        pin.updateFramePlacements(panda.model, pdata)
        pose = pdata.oMf[panda.blade_frame_id]
        jac = pin.getFrameJacobian(panda.model, pdata, panda.blade_frame_id,
                                   pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(data.site_xpos[scene.blade_site_id], pose.translation,
                                   atol=1e-12)
        np.testing.assert_allclose(data.site_xmat[scene.blade_site_id].reshape(3, 3),
                                   pose.rotation, atol=1e-12)
        np.testing.assert_allclose(jacp, jac[:3], atol=1e-10)
        np.testing.assert_allclose(jacr, jac[3:], atol=1e-10)


def test_blade_jacobian_matches_finite_differences(models) -> None:  # type: ignore[no-untyped-def]
    panda, _ = models
    pdata = panda.model.createData()
    eps = 1e-7
    for q in _random_configurations(30, seed=1):
        pin.computeJointJacobians(panda.model, pdata, q)
        pin.updateFramePlacements(panda.model, pdata)
        jac = pin.getFrameJacobian(panda.model, pdata, panda.blade_frame_id,
                                   pin.ReferenceFrame.LOCAL_WORLD_ALIGNED).copy()
        base = panda.blade_pose_world(q)
        numeric = np.zeros((6, 7))
        for j in range(7):
            dq = np.zeros(7)
            dq[j] = eps
            moved = panda.blade_pose_world(q + dq)
            numeric[:3, j] = (moved.translation - base.translation) / eps
            numeric[3:, j] = pin.log3(moved.rotation @ base.rotation.T) / eps
        np.testing.assert_allclose(jac, numeric, atol=1e-5)


def test_dynamics_agree(models) -> None:  # type: ignore[no-untyped-def]
    """Mass matrix and gravity torques: same inertias on both sides (scalpel included)."""
    panda, scene = models
    model, data = scene.model, mujoco.MjData(scene.model)
    pdata = panda.model.createData()
    mass_mj = np.zeros((7, 7))
    for q in _random_configurations(30, seed=2):
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, mass_mj)
        mass_pin = pin.crba(panda.model, pdata, q)
        mass_pin = np.triu(mass_pin) + np.triu(mass_pin, 1).T
        np.testing.assert_allclose(mass_mj, mass_pin, atol=1e-10)
        np.testing.assert_allclose(data.qfrc_bias,
                                   pin.computeGeneralizedGravity(panda.model, pdata, q),
                                   atol=1e-10)


def test_home_blade_above_phantom(models) -> None:  # type: ignore[no-untyped-def]
    panda, scene = models
    position, rotation = panda.blade_pose_phantom(panda.q_home)
    assert position[2] > 0.05  # [m] well above the tissue
    assert np.all(np.abs(position[:2]) < 0.1)
    # Blade at the nominal insertion pitch at home: R = Ry(-40 deg).
    from cutctl.spatial import matrix_to_euler

    roll, pitch, yaw = matrix_to_euler(rotation)
    assert abs(np.degrees(pitch) + 40.0) < 0.01 and abs(roll) < 1e-3 and abs(yaw) < 1e-3
    assert scene.config.phantom_size.tolist() == pytest.approx([0.12, 0.08, 0.01])

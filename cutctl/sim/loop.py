"""The 1 kHz simulation loop: state -> tissue wrench -> torque command -> MuJoCo step.

One tick k (state at t_k = k dt):

1. ``mj_step1``: kinematics, M(q), bias and passive forces at (q_k, qd_k);
2. the blade state (phantom frame) goes to the tissue model, whose wrench is put
   on the scalpel body through ``xfrc_applied`` (world frame, at the body's CoM);
3. the joint impedance controller computes tau_k for (q_ref_k, qd_ref_k, qdd_ref_k);
4. ``mj_step2``: accelerations, sensors (the mount F/T sensor sees the tissue
   wrench), integration to t_{k+1};
5. the sample is logged (preallocated arrays).

The F/T sensor reads the force the hand exerts on the scalpel in the mount (blade
axes) frame. The logged ``force``/``torque`` are the external load on the scalpel
at the mount, with the scalpel's own weight compensated (as a tool-load
compensation on the real sensor would): F_ext = -s_f - m R^T g,
tau_ext = -s_tau - r_com x (m R^T g), in the blade frame. (The scalpel's inertial
load, -m a, stays in that reading; fed forward it is counted once more on top of
M(q), which includes the scalpel: 41 g at < 2 m/s^2, under 0.1 N.)
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from cutctl.robot.execution import ExecutionRecord, JointReference
from cutctl.robot.scene import Scene
from cutctl.sim.controller import ImpedanceGains, JointImpedanceController
from cutctl.sim.tissue.base import BladeState, TissueModel
from cutctl.spatial import FloatArray

LOOP_PARTS = ("control", "tissue", "mj_step", "logging")


def simulate(scene: Scene, reference: JointReference, tissue: TissueModel,
             gains: ImpedanceGains | None = None, progress: bool = False) -> ExecutionRecord:
    """Run the closed loop over the whole reference and log it.

    Args:
        scene: The compiled scene.
        reference: Joint reference at the model's timestep.
        tissue: Tissue model (reset before the run).
        gains: Joint impedance gains.
        progress: Show a progress bar on stderr.
    """
    model = scene.model
    gains = gains or ImpedanceGains()
    data = mujoco.MjData(model)
    dt = model.opt.timestep
    n = len(reference.t)
    q0 = reference.q[0]
    data.qpos[:] = q0
    data.qvel[:] = 0.0
    controller = JointImpedanceController(model, gains)
    tau_initial = controller.gravity_torque(q0)
    tissue.reset()

    log_q = np.empty((n, 7))
    log_qd = np.empty((n, 7))
    log_tau = np.empty((n, 7))
    log_pose = np.empty((n, 7))
    log_force = np.empty((n, 3))
    log_torque = np.empty((n, 3))
    log_tissue = np.empty((n, 3))
    log_in = np.zeros(n, dtype=bool)
    part_ns = {part: np.empty(n, dtype=np.int64) for part in LOOP_PARTS}

    body = scene.scalpel_body_id
    site = scene.blade_site_id
    mount = scene.mount_site_id
    fa, ta = scene.force_sensor_adr, scene.torque_sensor_adr
    phantom_origin = scene.config.phantom_position
    scalpel_weight = scene.scalpel.mass * model.opt.gravity  # (3,) world [N]
    site_xpos, site_xmat, xipos = data.site_xpos, data.site_xmat, data.xipos
    xfrc = data.xfrc_applied
    sensordata = data.sensordata
    velocity6 = np.zeros(6)
    tau = np.zeros(7)
    quat = np.zeros(4)
    jacobian = np.zeros((6, model.nv))  # mount site: rows 0-2 linear, 3-5 angular
    jac_position, jac_rotation = jacobian[:3], jacobian[3:]
    load_world = np.zeros(6)  # measured external wrench at the mount, world frame, last tick
    load_torque = np.zeros(model.nv)
    feed_load = gains.measured_load_feedforward
    obj_site = mujoco.mjtObj.mjOBJ_SITE
    clock = time.perf_counter_ns
    bar = _progress_bar(n, progress)
    wall_start = time.perf_counter()

    for k in range(n):
        t0 = clock()
        log_q[k] = data.qpos
        log_qd[k] = data.qvel
        tq = clock()
        mujoco.mj_step1(model, data)
        tip = site_xpos[site]
        rotation = site_xmat[site].reshape(3, 3)
        mujoco.mj_objectVelocity(model, data, obj_site, site, velocity6, 0)
        t1 = clock()
        tip_phantom = tip - phantom_origin
        wrench = tissue.wrench(BladeState(k * dt, tip_phantom, rotation,
                                          velocity6[3:], velocity6[:3]), dt)
        force = wrench.force
        xfrc[body, :3] = force
        xfrc[body, 3:] = wrench.torque + cross3(tip - xipos[body], force)
        t2 = clock()
        if feed_load:
            mujoco.mj_jacSite(model, data, jac_position, jac_rotation, mount)
            np.dot(load_world, jacobian, out=load_torque)  # J^T W
        controller.compute(data, reference.q[k], reference.qd[k], reference.qdd[k], tau,
                           load_torque)
        data.ctrl[:] = tau
        t3 = clock()
        mujoco.mj_step2(model, data)
        t4 = clock()
        # The sensors were evaluated at t_k inside mj_step2, before integrating.
        mount_rotation = site_xmat[mount].reshape(3, 3)
        weight_local = mount_rotation.T @ scalpel_weight
        log_force[k] = -sensordata[fa:fa + 3] - weight_local
        com_from_mount = mount_rotation.T @ (xipos[body] - site_xpos[mount])
        log_torque[k] = -sensordata[ta:ta + 3] - cross3(com_from_mount, weight_local)
        load_world[:3] = mount_rotation @ log_force[k]
        load_world[3:] = mount_rotation @ log_torque[k]
        log_pose[k, :3] = tip_phantom
        mujoco.mju_mat2Quat(quat, site_xmat[site])
        log_pose[k, 3:] = quat
        log_tau[k] = tau
        log_tissue[k] = force
        log_in[k] = wrench.in_tissue
        t5 = clock()
        part_ns["control"][k] = (t1 - tq) + (t3 - t2)
        part_ns["tissue"][k] = t2 - t1
        part_ns["mj_step"][k] = t4 - t3
        part_ns["logging"][k] = (t5 - t4) + (tq - t0)
        if bar is not None and k % 500 == 0:
            bar.update(min(500, n - k))
    wall_s = time.perf_counter() - wall_start
    if bar is not None:
        bar.close()
    return ExecutionRecord(t=reference.t.copy(), q=log_q, qd=log_qd, tau=log_tau,
                           pose_sim=log_pose, force=log_force, torque=log_torque,
                           in_tissue=log_in, tau_initial=tau_initial,
                           torque_saturated=controller.saturated, wall_s=wall_s,
                           part_ns=part_ns, extra={"tissue_force": log_tissue})


def cross3(a: FloatArray, b: FloatArray) -> FloatArray:
    """a x b for 3-vectors (numpy's ``cross`` costs ~15 us a call; this ~1 us)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0))


def _progress_bar(total: int, enabled: bool):  # type: ignore[no-untyped-def]
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="tick", unit_scale=True, desc="simulating", leave=False)

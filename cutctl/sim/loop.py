"""The 1 kHz simulation loop: state -> torque command -> tissue wrench -> MuJoCo step.

One tick k (state at t_k = k dt):

1. ``mj_step1`` on the plant: kinematics, M(q), bias and passive forces at (q_k, qd_k);
2. the blade state in the phantom frame (position, axes, twist) for the tissue model;
3. the joint impedance controller computes tau_k for the tick's reference from its
   own model at the measured state (the plant's data itself when the models agree,
   ideal; the URDF model's own data when the plant is the identified Panda, lab);
   the fed-forward load is the F/T reading of tick k-1. The motors get tau_k
   (ideal) or tau_{k-1} (lab: one tick of command delay), and the plant's joint
   friction -tau_f(qd_k) goes into ``qfrc_applied`` (lab). The command does not
   depend on this tick's tissue wrench, so it may come first;
4. the tissue model's wrench is put on the scalpel body through ``xfrc_applied``
   (world frame, at the body's CoM);
5. ``mj_step2``: accelerations, sensors (the mount F/T sensor sees the tissue
   wrench), integration to t_{k+1};
6. the F/T reading (+ the run's pre-drawn bias and noise, lab) is logged raw and,
   tool-load compensated, turned into the next tick's fed-forward load.

Logging writes rows of preallocated arrays: ``mj_getState`` puts (q, qd, applied
torque) in one call, the blade pose goes straight into its row; the plan is read
by index (the reference part of the acceleration is precomputed). Nothing per tick
allocates beyond the tick's ``BladeState``, the tissue model's own call and a few
Python floats (and, for a turned phantom, three 3-vectors: tip offset, force, torque).

The F/T sensor reads the force the hand exerts on the scalpel in the mount (blade
axes) frame. The logged ``force``/``torque`` are the external load on the scalpel
at the mount, with the scalpel's own weight compensated (as a tool-load
compensation on the real sensor would): with s the reading, R the mount rotation,
m g the scalpel's weight and c its centre of mass from the mount (blade axes,
constant), F_ext = -s_f - R^T m g, tau_ext = -s_tau - c x (R^T m g), computed for
the whole log after the run. (The scalpel's inertial load, -m a, stays in that
reading; fed forward it is counted once more on top of M(q), which includes the
scalpel: 41 g at < 2 m/s^2, under 0.1 N.) The fed-forward torque is
tau_ff = J_mount^T (-W_ext) with -W_ext = [R s_f + m g; R s_tau + (R c) x m g] of
tick k-1 (``mj_applyFT`` at the mount), minus the measured joint torques' noise (lab).

Two implementations of the tick: this module's Python loop (the reference), and its
transcription in C (:mod:`cutctl.sim.fastloop`, ``cutctl/sim/_fastloop.c``), which
:func:`simulate` runs whenever it is built and supports the tissue model (cutting,
viscoelastic, none): the same operations in the same order, equal to rounding
(``tests/sim/test_fastloop.py``), without the interpreter's ~60 operations and dozen
MuJoCo binding calls a tick. The report's ``loop`` says which one ran.

Per-tick cost: four clock stamps a tick split the wall time into control (steps
1-3), tissue (step 4), mj_step (step 5) and logging (step 6 and the stamps);
``ExecutionRecord.part_ns`` holds each part per tick [ns]; the report's
``loop_cpu_s`` is the loop's process CPU time (on a shared machine the wall time
also counts the other processes' turns).
"""

from __future__ import annotations

import time
from array import array

import mujoco
import numpy as np

from cutctl.robot.execution import ExecutionRecord, JointReference
from cutctl.robot.scene import Scene
from cutctl.sim.controller import ImpedanceGains, JointImpedanceController
from cutctl.sim.plant import FrictionTorque, Plant, build_plant
from cutctl.sim.realism import IDEAL, RealismProfile
from cutctl.sim.sensor import draw_sensor_errors
from cutctl.sim.tissue.base import BladeState, TissueModel
from cutctl.spatial import FloatArray, skew

LOOP_PARTS = ("control", "tissue", "mj_step", "logging")
STATE_LOGGED = (mujoco.mjtState.mjSTATE_QPOS | mujoco.mjtState.mjSTATE_QVEL
                | mujoco.mjtState.mjSTATE_CTRL)


def plant_for(scene: Scene, realism: RealismProfile) -> Plant:
    """The plant ``realism`` asks for in ``scene`` (the scene's own model when ideal)."""
    return build_plant(scene, realism.dynamics, realism.friction, realism.identified_inertia)


def _phantom_rotation(scene: Scene) -> FloatArray | None:
    """R_world_phantom when the phantom is turned in the world, else None."""
    return scene.config.rotation if scene.config.rotated else None


def simulate(scene: Scene, reference: JointReference, tissue: TissueModel,
             gains: ImpedanceGains | None = None, progress: bool = False, *,
             realism: RealismProfile = IDEAL, noise_seed: int = 0,
             plant: Plant | None = None, compiled: bool | None = None) -> ExecutionRecord:
    """Run the closed loop over the whole reference and log it.

    Args:
        scene: The compiled scene (the controller's model).
        reference: Joint reference at the model's timestep.
        tissue: Tissue model (reset before the run).
        gains: Joint impedance gains.
        progress: Show a progress bar on stderr.
        realism: What the plant and sensors add (default ideal: today's behaviour).
        noise_seed: Seed of the run's sensor noise and bias (lab).
        plant: The plant (default: built from ``realism``, cached per scene).
        compiled: Run the ticks in C (:mod:`cutctl.sim.fastloop`): True requires it,
            False runs this module's Python loop, None (default) uses C when it is built
            and supports the tissue model.

    Raises:
        RuntimeError: ``compiled`` is True and the compiled loop cannot run this case.
    """
    gains = gains or ImpedanceGains()
    plant = plant or plant_for(scene, realism)
    model = plant.model
    data = mujoco.MjData(model)
    control_model = plant.controller_model
    control_data = mujoco.MjData(control_model) if plant.separate else data
    dt = model.opt.timestep
    n = len(reference.t)
    q0 = reference.q[0]
    data.qpos[:] = q0
    data.qvel[:] = 0.0
    controller = JointImpedanceController(control_model, gains)
    tau_initial = controller.gravity_torque(q0)
    reference_acceleration = controller.reference_acceleration(reference)
    errors = draw_sensor_errors(realism, n, noise_seed)
    delay = realism.command_delay_ticks > 0
    friction = FrictionTorque(plant.friction) if plant.friction is not None else None
    tissue.reset()

    state_size = mujoco.mj_stateSize(model, STATE_LOGGED)
    log_state = np.empty((n + 1, state_size))  # row k: q_k, qd_k, ctrl of tick k-1
    log_position = np.empty((n, 3))  # blade tip, phantom frame [m]
    log_quat = np.empty((n, 4))  # blade axes, phantom frame, wxyz
    log_sensor = np.empty((n, 6))  # the raw reading with its error, compensated after
    log_tissue = np.empty((n, 4))  # the tissue model's force (phantom frame), in tissue

    body = scene.scalpel_body_id
    site = scene.blade_site_id
    mount = scene.mount_site_id
    fa, ta = scene.force_sensor_adr, scene.torque_sensor_adr
    if ta != fa + 3:
        raise RuntimeError("the force and torque sensors are not adjacent in sensordata")
    phantom_origin = np.asarray(scene.config.phantom_position, dtype=np.float64)
    phantom_rotation = _phantom_rotation(scene)
    # Views into the plant's data (its buffers never move).
    tip = data.site_xpos[site]
    mount_position = data.site_xpos[mount]
    blade_rotation = data.site_xmat[site].reshape(3, 3)
    blade_xmat = data.site_xmat[site]
    mount_rotation = data.site_xmat[mount].reshape(3, 3)
    mount_rotation_t = mount_rotation.T
    com = data.xipos[body]
    xfrc_body = data.xfrc_applied[body]
    sensor = data.sensordata[fa:fa + 6]
    ctrl = data.ctrl
    qfrc_applied = data.qfrc_applied
    # The measured external wrench at the mount, tool load compensated, negated and in
    # world axes: -W_ext = R (s + G R^T m g) = [R s_f + m g; R s_tau + (R c) x m g],
    # G = [I; [c]x] with c the scalpel's CoM from the mount in blade axes (constant).
    weight = scene.scalpel.mass * model.opt.gravity  # (3,) world [N]
    compensation = _compensation_matrix(model, mount, body)
    weight_local = np.zeros(3)
    weight_along_z = not weight[:2].any()
    compensation_z = compensation * weight[2]  # G m g_z
    mount_row_z = mount_rotation[2]
    compensated = np.zeros(6)
    compensated_rows = compensated.reshape(2, 3)
    load_neg = np.zeros(6)
    load_neg_rows = load_neg.reshape(2, 3)
    load_neg_force, load_neg_torque = load_neg[:3], load_neg[3:]
    measured = np.zeros(6)  # the reading with its error (lab)
    feed_load = gains.measured_load_feedforward
    ft_error = errors.ft
    joint_noise = errors.joint_torque
    # The command of tick k goes straight into ctrl, or (delay) into a buffer whose
    # previous content goes into ctrl: the motors apply tau_{k-1}.
    command = np.zeros(model.nu) if delay else ctrl
    previous = tau_initial.copy()
    if not realism.is_ideal:
        tau_initial = _settle(plant, data, control_data, controller, q0, friction,
                              previous if delay else None)
    impedance = controller.state_gains(state_size)  # K q + D qd = state @ impedance
    velocity6 = np.zeros(6)
    angular, linear = velocity6[:3], velocity6[3:]
    blade_position = np.zeros(3)
    blade_frame = np.zeros((3, 3))
    blade_linear, blade_angular = np.zeros(3), np.zeros(3)
    separate = plant.separate
    qvel = data.qvel
    obj_site = mujoco.mjtObj.mjOBJ_SITE
    step1, step2 = mujoco.mj_step1, mujoco.mj_step2
    object_velocity, apply_ft = mujoco.mj_objectVelocity, mujoco.mj_applyFT
    get_state, set_state, mat2quat = mujoco.mj_getState, mujoco.mj_setState, mujoco.mju_mat2Quat
    compute = controller.compute_from_state
    dot, subtract = np.dot, np.subtract
    tissue_wrench = tissue.wrench
    clock = time.perf_counter_ns
    from cutctl.sim import fastloop

    use_c = fastloop.available() and fastloop.supports(model, tissue)
    if compiled and not use_c:
        raise RuntimeError("the compiled loop is not built or does not support this "
                           f"case (tissue {type(tissue).__name__}, nq {model.nq}, "
                           f"nv {model.nv}, nu {model.nu})")
    use_c = use_c if compiled is None else bool(compiled)
    bar = _progress_bar(n, progress)
    wall_start = time.perf_counter()
    cpu_start = time.process_time()
    get_state(model, data, log_state[0], STATE_LOGGED)
    if use_c:
        friction_table = (None if friction is None else np.stack(
            [friction.phi3, friction.half_phi2, friction.minus_half_phi1,
             np.broadcast_to(friction.constant, (model.nv,))]).astype(np.float64))
        stamp_table = np.empty((4, n), dtype=np.int64)
        end = fastloop.run(
            model=model, data=data, control_model=control_model, control_data=control_data,
            separate=separate, state_sig=int(STATE_LOGGED), site=site, body=body,
            mount=mount, force_sensor_adr=fa, dt=dt, stiffness=controller.stiffness,
            damping=controller.damping,
            reference_acceleration=np.ascontiguousarray(reference_acceleration,
                                                        dtype=np.float64),
            joint_noise=joint_noise, ft_error=ft_error, friction=friction_table,
            phantom_origin=phantom_origin, phantom_rotation=phantom_rotation,
            compensation=np.ascontiguousarray(compensation),
            compensation_z=np.ascontiguousarray(compensation_z), weight=weight,
            weight_along_z=weight_along_z, feed_load=feed_load, delay=delay,
            previous=previous, command=command, tissue=tissue, log_state=log_state,
            log_position=log_position, log_quat=log_quat, log_sensor=log_sensor,
            log_tissue=log_tissue, stamps=stamp_table, bar=bar)
    else:  # the reference implementation, tick by tick in Python
        stamps = [array("q", bytes(8 * n)) for _ in range(4)]  # clock [ns] at part starts
        stamp_control, stamp_tissue, stamp_step, stamp_log = stamps
        for k in range(n):
            stamp_control[k] = clock()
            # 1. Kinematics and dynamics at (q_k, qd_k).
            step1(model, data)
            # 2. The blade in the phantom frame for the tissue model.
            object_velocity(model, data, obj_site, site, velocity6, 0)
            if phantom_rotation is None:
                position = subtract(tip, phantom_origin, out=log_position[k])
                blade = BladeState(k * dt, position, blade_rotation, linear, angular)
            else:
                dot(tip - phantom_origin, phantom_rotation, out=blade_position)  # R^T (p - o)
                dot(phantom_rotation.T, blade_rotation, out=blade_frame)
                dot(linear, phantom_rotation, out=blade_linear)
                dot(angular, phantom_rotation, out=blade_angular)
                log_position[k] = blade_position
                blade = BladeState(k * dt, blade_position, blade_frame, blade_linear,
                                   blade_angular)
            # 3. The command (it does not depend on this tick's tissue wrench).
            state = log_state[k]
            if separate:
                set_state(control_model, control_data, state, STATE_LOGGED)
                step1(control_model, control_data)  # the URDF's M, bias, passive at the state
            compute(state, impedance, control_data, reference_acceleration[k], command)
            if feed_load:  # + J_mount^T (-W_ext) of the last reading
                apply_ft(model, data, load_neg_force, load_neg_torque, mount_position, body,
                         command)
                if joint_noise is not None:
                    command -= joint_noise[k]
            if delay:  # the motors get tau_{k-1}; tau_k waits in the other buffer
                ctrl[:] = previous
                previous, command = command, previous
            if friction is not None:
                friction.opposing(qvel, qfrc_applied)
            stamp_tissue[k] = clock()
            # 4. The tissue's wrench on the scalpel (world frame, at its CoM).
            wrench = tissue_wrench(blade, dt)
            fx, fy, fz = wrench.force.tolist()
            log_tissue[k] = (fx, fy, fz, wrench.in_tissue)
            if phantom_rotation is None:
                mx, my, mz = wrench.torque.tolist()
            else:  # to the world frame
                fx, fy, fz = (phantom_rotation @ wrench.force).tolist()
                mx, my, mz = (phantom_rotation @ wrench.torque).tolist()
            # At the CoM: the torque about the tip plus (tip - com) x f, in Python floats.
            tx, ty, tz = tip.tolist()
            cx, cy, cz = com.tolist()
            lx, ly, lz = tx - cx, ty - cy, tz - cz
            xfrc_body[:] = (fx, fy, fz, mx + (ly * fz - lz * fy), my + (lz * fx - lx * fz),
                            mz + (lx * fy - ly * fx))
            stamp_step[k] = clock()
            step2(model, data)  # 5. accelerations, sensors, integration
            stamp_log[k] = clock()
            # 6. The sensors were evaluated at t_k inside mj_step2, before integrating; the
            # kinematics (site frames) are still those of t_k.
            if ft_error is not None:
                subtract(sensor, ft_error[k], out=measured)  # s - e: the error of -W_ext
                reading = measured
            else:
                reading = sensor
            log_sensor[k] = reading
            if feed_load:  # -W_ext = R (s + G R^T m g), force and torque rows at once
                if weight_along_z:  # R^T m g = m g_z (row z of R): one product
                    dot(compensation_z, mount_row_z, out=compensated)
                else:
                    dot(weight, mount_rotation, out=weight_local)  # R^T m g
                    dot(compensation, weight_local, out=compensated)
                compensated += reading
                dot(compensated_rows, mount_rotation_t, out=load_neg_rows)
            if phantom_rotation is None:
                mat2quat(log_quat[k], blade_xmat)
            else:
                mat2quat(log_quat[k], blade_frame.ravel())
            get_state(model, data, log_state[k + 1], STATE_LOGGED)
            if bar is not None and k % 500 == 0:
                bar.update(min(500, n - k))
        end = clock()
        stamp_table = np.stack([np.frombuffer(column, dtype=np.int64) for column in stamps])
    wall_s = time.perf_counter() - wall_start
    cpu_s = time.process_time() - cpu_start
    if bar is not None:
        bar.close()
    nq, nv = model.nq, model.nv
    tau = log_state[1:, nq + nv:nq + nv + model.nu]
    saturated = controller.saturated(tau)
    if saturated:
        np.clip(tau, -controller.tau_max, controller.tau_max, out=tau)  # what the motors gave
    start = stamp_table  # (4, n) clock [ns] at each part's start
    ends = np.append(start[0, 1:], end)  # logging of tick k runs until tick k+1 starts
    part_ns = {"control": start[1] - start[0], "tissue": start[2] - start[1],
               "mj_step": start[3] - start[2], "logging": ends - start[3]}
    log_pose = np.concatenate([log_position, log_quat], axis=1)
    rotation = _blade_rotations(log_quat, phantom_rotation)
    external = _compensated(log_sensor, rotation, weight, compensation)
    drawn = {"noise_seed": int(noise_seed), "ft_bias": errors.ft_bias.tolist()}
    contiguous = np.ascontiguousarray
    return ExecutionRecord(t=reference.t.copy(), q=contiguous(log_state[:n, :nq]),
                           qd=contiguous(log_state[:n, nq:nq + nv]), tau=contiguous(tau),
                           pose_sim=log_pose, force=contiguous(external[:, :3]),
                           torque=contiguous(external[:, 3:]),
                           in_tissue=log_tissue[:, 3] != 0.0,
                           tau_initial=tau_initial, torque_saturated=saturated, wall_s=wall_s,
                           part_ns=part_ns, extra={"tissue_force": contiguous(log_tissue[:, :3])},
                           report={"realism": {**realism.to_json(), **drawn},
                                   "loop_cpu_s": cpu_s, "loop": "c" if use_c else "python"})


def _blade_rotations(quaternion: FloatArray, phantom_rotation: FloatArray | None
                     ) -> FloatArray:
    """(n, 3, 3) R_world_blade (= the mount's axes) from the logged wxyz quaternions."""
    from cutctl.spatial import quaternion_to_matrix

    rotation = quaternion_to_matrix(quaternion)
    if phantom_rotation is not None:
        rotation = np.einsum("ij,njk->nik", phantom_rotation, rotation)
    return rotation


def _compensated(reading: FloatArray, rotation: FloatArray, weight: FloatArray,
                 compensation: FloatArray) -> FloatArray:
    """(n, 6) [F_ext; tau_ext] = -(s + G R^T m g), blade axes, from the raw readings s."""
    weight_local = np.einsum("nji,j->ni", rotation, weight)  # R^T m g
    return -(reading + weight_local @ compensation.T)


SETTLE_S = 0.3  # [s] the robot holds q_ref[0] this long before the run (not ideal)


def _settle(plant: Plant, data: mujoco.MjData, control_data: mujoco.MjData,
            controller: JointImpedanceController, q0: FloatArray,
            friction: FrictionTorque | None, previous: FloatArray | None) -> FloatArray:
    """Hold ``q0`` under the controller for :data:`SETTLE_S` before the run starts.

    A real robot has been holding its start pose under the same controller before
    a motion begins: at t_0 it is at rest in the closed loop's equilibrium, its
    static error (the plant's gravity is not the model's: ~0.2 mrad at 20 Hz) already
    taken up. Without this the run would start with the model's gravity torque on
    the lighter plant and a spurious transient at t_0. No tissue and no measured
    load here (the blade is in free space). ``previous`` is the delay buffer (None:
    no delay), updated in place. Returns the torque the motors apply at the end
    [N m], the run's tau before its first tick.
    """
    model, control_model = plant.model, plant.controller_model
    zero = np.zeros(model.nv)
    hold = controller.reference_acceleration(
        JointReference(np.zeros(1), q0[None, :], zero[None, :], zero[None, :]))[0]
    command = np.zeros(model.nu)
    for _ in range(round(SETTLE_S / model.opt.timestep)):
        mujoco.mj_step1(model, data)
        if plant.separate:
            control_data.qpos[:] = data.qpos
            control_data.qvel[:] = data.qvel
            mujoco.mj_fwdPosition(control_model, control_data)
            mujoco.mj_fwdVelocity(control_model, control_data)
        controller.compute(control_data, hold, command)
        if previous is not None:
            data.ctrl[:] = previous
            previous[:] = command
        else:
            data.ctrl[:] = command
        if friction is not None:
            friction.opposing(data.qvel, data.qfrc_applied)
        mujoco.mj_step2(model, data)
    return np.clip(data.ctrl, -controller.tau_max, controller.tau_max)


def _compensation_matrix(model: mujoco.MjModel, mount: int, body: int) -> FloatArray:
    """(6, 3) G = [I; [c]x]: the weight w (blade axes) at the mount as a wrench there.

    c = R_body_mount^T (com - p_mount) is the scalpel's centre of mass from the mount
    in the mount's (blade) axes.
    """
    rotation = np.zeros(9)
    mujoco.mju_quat2Mat(rotation, model.site_quat[mount])
    c = rotation.reshape(3, 3).T @ (model.body_ipos[body] - model.site_pos[mount])
    return np.vstack([np.eye(3), skew(c)])


def _progress_bar(total: int, enabled: bool):  # type: ignore[no-untyped-def]
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="tick", unit_scale=True, desc="simulating", leave=False)

"""Realism profiles: ideal is the pre-change loop, lab's plant, delay and sensors as configured."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from cutctl.errors import ConfigError
from cutctl.paths import ROBOTS_DIR, panda_urdf_path
from cutctl.robot.execution import JointReference
from cutctl.robot.panda import FINGER_JOINTS, load_panda_model
from cutctl.robot.scene import build_scene
from cutctl.sim.loop import simulate
from cutctl.sim.plant import FrictionTorque, build_plant, load_panda_dynamics
from cutctl.sim.realism import IDEAL, RealismProfile, load_realism
from cutctl.sim.sensor import draw_sensor_errors
from cutctl.sim.tissue.base import TissueWrench

DT = 1e-3
REFERENCE_LOG = Path(__file__).parent / "data" / "ideal_loop_reference.npz"


class RampLoad:
    """The load of the stored pre-change run: a wrench ramped in over 0.15-0.25 s."""

    def reset(self) -> None:
        pass

    def wrench(self, blade, dt):  # type: ignore[no-untyped-def]
        if blade.time < 0.15:
            return TissueWrench.zero()
        s = min(1.0, (blade.time - 0.15) / 0.1)
        return TissueWrench(np.array([-2.0, 0.6, 1.2]) * s,
                            np.array([0.01, -0.02, 0.005]) * s, True)


class NoLoad:
    def reset(self) -> None:
        pass

    def wrench(self, blade, dt):  # type: ignore[no-untyped-def]
        return TissueWrench.zero()


@pytest.fixture(scope="module")
def scene():  # type: ignore[no-untyped-def]
    return build_scene()


@pytest.fixture(scope="module")
def lab() -> RealismProfile:
    return load_realism("lab")


def test_ideal_reproduces_the_pre_change_loop(scene) -> None:  # type: ignore[no-untyped-def]
    """The log of the loop before realism profiles (commit 6ec51f5), 400 ticks under a
    ramped wrench, stored in tests/sim/data: the ideal loop gives it again, equal to
    rounding (the reference acceleration is now summed in another order)."""
    with np.load(REFERENCE_LOG, allow_pickle=False) as stored:
        old = {key: stored[key] for key in stored.files}
    n = len(old["q"])
    reference = JointReference(np.arange(n) * DT, old["q_ref"], old["qd_ref"],
                               old["qdd_ref"])
    record = simulate(scene, reference, RampLoad(), realism=IDEAL)
    np.testing.assert_allclose(record.q, old["q"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(record.qd, old["qd"], rtol=0, atol=1e-10)
    np.testing.assert_allclose(record.tau, old["tau"], rtol=0, atol=1e-8)
    np.testing.assert_allclose(record.pose_sim, old["pose_sim"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(record.force, old["force"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(record.torque, old["torque"], rtol=0, atol=1e-10)
    np.testing.assert_array_equal(record.in_tissue, old["in_tissue"])
    # The gravity torque of the settled start pose, computed on another machine: as tau.
    np.testing.assert_allclose(record.tau_initial, old["tau_initial"], rtol=0, atol=1e-8)
    assert record.report["realism"]["name"] == "ideal"


# Gaz et al. 2019, published friction parameters (supplementary material), per joint.
PHI1 = (0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489)
PHI2 = (5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336)
PHI3 = (0.039533, 0.025882, -0.04607, 0.036194, 0.026226, -0.021047, 0.0035526)


def _published_friction(joint: int, qd: float) -> float:
    a, b, c = PHI1[joint], PHI2[joint], PHI3[joint]
    return a / (1.0 + math.exp(-b * (qd + c))) - a / (1.0 + math.exp(-b * c))


def test_friction_law_against_hand_computed_values() -> None:
    friction = load_panda_dynamics(ROBOTS_DIR / "panda_dynamics.toml").friction
    # Hand values from the published parameters: joint 1 at 0.5 rad/s,
    # 0.54615/(1+exp(-5.1181*0.539533)) - 0.54615/(1+exp(-5.1181*0.039533)) = 0.51368
    # - 0.30061 = 0.21307;
    # joint 7 at -1 rad/s: 0.56489/(1+exp(10.336*0.9964474)) - 0.56489/(1+exp(-0.036720)) =
    # 0.0000190 - 0.28763 = -0.28761.
    assert friction.torque(np.array([0.5, 0, 0, 0, 0, 0, 0]))[0] == pytest.approx(0.21307,
                                                                                 abs=1e-4)
    assert friction.torque(np.array([0, 0, 0, 0, 0, 0, -1.0]))[6] == pytest.approx(
        -0.28761, abs=1e-4)
    buffer = np.zeros(7)
    evaluator = FrictionTorque(friction)
    for qd in (-2.0, -0.3, -0.02, 0.0, 0.01, 0.1, 1.0, 2.5):
        velocity = np.full(7, qd)
        expected = np.array([_published_friction(j, qd) for j in range(7)])
        np.testing.assert_allclose(friction.torque(velocity), expected, rtol=0, atol=1e-12)
        np.testing.assert_allclose(evaluator.opposing(velocity, buffer), -expected,
                                   rtol=0, atol=1e-12)
    np.testing.assert_allclose(friction.torque(np.zeros(7)), 0.0, atol=1e-15)
    # Dissipative: the friction torque has the sign of the velocity.
    velocities = np.linspace(-3.0, 3.0, 601)[:, None] * np.ones(7)
    torques = friction.torque(velocities)
    assert np.all(torques * velocities >= 0.0)


def test_sensor_noise_statistics(lab: RealismProfile) -> None:
    n = 40_000
    errors = draw_sensor_errors(lab, n, seed=7)
    assert errors.ft is not None and errors.joint_torque is not None
    ft = lab.ft_sensor
    assert ft is not None
    std = ft.noise_std
    # Mean = the run's bias (within 5 standard errors), std = the configured noise.
    np.testing.assert_array_less(np.abs(errors.ft.mean(axis=0) - errors.ft_bias),
                                 5 * std / np.sqrt(n))
    np.testing.assert_allclose(errors.ft.std(axis=0), std, rtol=0.03)
    np.testing.assert_allclose(errors.joint_torque.std(axis=0), lab.joint_torque_noise_std,
                               rtol=0.03)
    np.testing.assert_array_less(np.abs(errors.joint_torque.mean(axis=0)),
                                 5 * lab.joint_torque_noise_std / np.sqrt(n))
    # The bias is drawn per run with the configured spread (over many seeds).
    biases = np.array([draw_sensor_errors(lab, 1, seed=s).ft_bias for s in range(600)])
    np.testing.assert_allclose(biases.std(axis=0), ft.bias_std, rtol=0.15)
    # Seeded: the same seed gives the same errors, another seed others.
    again = draw_sensor_errors(lab, n, seed=7)
    np.testing.assert_array_equal(again.ft, errors.ft)
    np.testing.assert_array_equal(again.joint_torque, errors.joint_torque)
    other = draw_sensor_errors(lab, n, seed=8)
    assert not np.allclose(other.ft, errors.ft)
    ideal = draw_sensor_errors(IDEAL, n, seed=7)
    assert ideal.ft is None and ideal.joint_torque is None


def _hold(q: np.ndarray, n: int) -> JointReference:
    return JointReference(np.arange(n) * DT, np.tile(q, (n, 1)), np.zeros((n, 7)),
                          np.zeros((n, 7)))


def test_command_delay_shows_a_step_one_tick_later(scene) -> None:  # type: ignore[no-untyped-def]
    """A step in the reference acceleration at tick 100 steps the commanded torque at
    tick 100; with one tick of delay the motors apply it at tick 101."""
    q_home = load_panda_model().q_home
    n, step = 130, 100
    reference = _hold(q_home, n)
    qdd = reference.qdd.copy()
    qdd[step:, 6] = 2.0  # [rad/s^2] joint 7
    reference = dataclasses.replace(reference, qdd=qdd)
    delayed = RealismProfile("delay only", command_delay_ticks=1)
    now = simulate(scene, reference, NoLoad(), realism=IDEAL)
    late = simulate(scene, reference, NoLoad(), realism=delayed)
    jump_now = now.tau[step, 6] - now.tau[step - 1, 6]
    assert jump_now > 0.005  # [N m] M77 * 2 rad/s^2
    assert abs(late.tau[step, 6] - late.tau[step - 1, 6]) < 1e-6 * jump_now
    assert late.tau[step + 1, 6] - late.tau[step, 6] == pytest.approx(jump_now, rel=1e-6)
    # Before the step both hold still at home (the settled start of a non-ideal run).
    np.testing.assert_allclose(late.q[:step], np.tile(q_home, (step, 1)), atol=1e-9)


def _pinocchio_inverse_dynamics(model: pin.Model, q: np.ndarray, qd: np.ndarray,
                                qdd: np.ndarray) -> np.ndarray:
    return pin.rnea(model, model.createData(), q, qd, qdd)


def test_plant_differs_from_the_controller_model_by_the_identified_parameters(
        scene) -> None:  # type: ignore[no-untyped-def]
    """MuJoCo's lab plant minus the controller model (both with the scalpel) equals
    Pinocchio's identified Panda minus the URDF's (neither with it), torque for torque:
    the plant carries exactly the configured inertias, the hand lumped into link 7."""
    dynamics = load_panda_dynamics(ROBOTS_DIR / "panda_dynamics.toml")
    plant = build_plant(scene, dynamics, friction=True, identified_inertia=True)
    assert plant.separate and plant.friction is not None
    hand_and_fingers = 0.73 + 2 * 0.015  # [kg] the URDF's
    assert plant.model.body_mass.sum() == pytest.approx(
        scene.model.body_mass.sum() - hand_and_fingers, abs=1e-9)
    full = pin.buildModelFromUrdf(str(panda_urdf_path()))
    lock = [full.getJointId(name) for name in FINGER_JOINTS]
    urdf = pin.buildReducedModel(full, lock, pin.neutral(full))
    identified = pin.buildReducedModel(full, lock, pin.neutral(full))
    inertia = dynamics.inertia
    for link in range(7):
        identified.inertias[link + 1] = pin.Inertia(float(inertia.mass[link]),
                                                    inertia.com[link], inertia.tensor(link))
    rng = np.random.default_rng(3)
    datas = {id(m): mujoco.MjData(m) for m in (plant.model, scene.model)}
    for _ in range(5):
        q = load_panda_model().q_home + rng.uniform(-0.5, 0.5, 7)
        qd, qdd = rng.uniform(-1, 1, 7), rng.uniform(-2, 2, 7)
        torques = []
        for model in (plant.model, scene.model):
            data = datas[id(model)]
            data.qpos[:], data.qvel[:], data.qacc[:] = q, qd, qdd
            mujoco.mj_inverse(model, data)
            torques.append(data.qfrc_inverse - data.qfrc_passive)
        expected = (_pinocchio_inverse_dynamics(identified, q, qd, qdd)
                    - _pinocchio_inverse_dynamics(urdf, q, qd, qdd))
        np.testing.assert_allclose(torques[0] - torques[1], expected, rtol=0, atol=1e-9)
    assert np.abs(expected).max() > 0.5  # [N m] the disagreement is not negligible


def test_lab_run_is_stable_and_tracks_under_a_millimetre(scene, lab) -> None:  # type: ignore[no-untyped-def]
    """Friction, delay, model error and sensor noise: still stable, no saturation,
    the blade within a fraction of the 1 mm IK tolerance, reproducible by seed."""
    q_home = load_panda_model().q_home
    n = 800
    t = np.arange(n) * DT
    s = 0.5 * (1.0 - np.cos(np.pi * np.clip(t / 0.6, 0.0, 1.0)))
    sd = np.where(t < 0.6, 0.5 * np.pi / 0.6 * np.sin(np.pi * t / 0.6), 0.0)
    sdd = np.where(t < 0.6, 0.5 * (np.pi / 0.6) ** 2 * np.cos(np.pi * t / 0.6), 0.0)
    delta = np.array([0.2, -0.15, 0.15, 0.2, -0.2, 0.15, 0.3])
    reference = JointReference(t, q_home + s[:, None] * delta, sd[:, None] * delta,
                               sdd[:, None] * delta)
    record = simulate(scene, reference, RampLoad(), realism=lab, noise_seed=5)
    ideal = simulate(scene, reference, RampLoad(), realism=IDEAL)
    assert not record.torque_saturated and np.all(np.isfinite(record.q))
    blade_error = np.linalg.norm(record.pose_sim[:, :3] - ideal.pose_sim[:, :3], axis=1)
    assert blade_error.max() < 1e-3  # [m] vs the micrometre-tracking ideal run
    assert blade_error.max() > 1e-5  # the lab plant is not the ideal one
    again = simulate(scene, reference, RampLoad(), realism=lab, noise_seed=5)
    np.testing.assert_array_equal(again.force, record.force)
    # The logged F/T reading carries the run's bias: at rest before the load it reads
    # the bias (plus noise), not zero.
    bias = np.asarray(record.report["realism"]["ft_bias"])
    difference = record.force[-150:] - ideal.force[-150:]  # both at rest under the load
    np.testing.assert_allclose(difference.mean(axis=0), bias[:3], atol=0.01)
    # With the F/T sensor's errors alone the logged reading is the ideal one plus
    # exactly the drawn bias and noise (the fed-forward noise barely moves the arm);
    # the lab's joint-torque noise shakes the light wrist, and the sensor feels the
    # scalpel's inertia (std ~0.02 N).
    sensor_only = RealismProfile("ft only", ft_sensor=lab.ft_sensor)
    noisy = simulate(scene, reference, RampLoad(), realism=sensor_only, noise_seed=5)
    assert lab.ft_sensor is not None
    errors = draw_sensor_errors(sensor_only, len(t), 5)
    assert errors.ft is not None
    late = slice(5, None)  # after the first ticks' start-up from the settled hold
    np.testing.assert_allclose((noisy.force - ideal.force)[late], errors.ft[late, :3],
                               atol=2e-3)
    np.testing.assert_allclose((noisy.torque - ideal.torque)[late], errors.ft[late, 3:],
                               atol=1e-4)


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "realism.toml"
    path.write_text(text)
    (tmp_path / "panda_dynamics.toml").write_text(
        (ROBOTS_DIR / "panda_dynamics.toml").read_text())
    return path


def test_malformed_realism_file_is_one_line_naming_file_and_key(tmp_path: Path) -> None:
    good = (ROBOTS_DIR / "realism.toml").read_text()
    assert load_realism("lab", _write(tmp_path, good)).name == "lab"
    cases = {
        "command_delay_ticks = 1": ("command_delay_ticks = 2", "lab.command_delay_ticks"),
        "friction = true": ("friction = 1", "lab.friction"),
        "force_noise_std = [0.01, 0.01, 0.02]": ("force_noise_std = [0.01, -0.01, 0.02]",
                                                 "lab.ft_sensor.force_noise_std"),
        "joint_torque_noise_std = [": ("joint_torque_noise_stdev = [",
                                       "lab.joint_torque_noise_std"),
    }
    for old, (new, key) in cases.items():
        assert old in good
        path = _write(tmp_path, good.replace(old, new, 1))
        with pytest.raises(ConfigError) as error:
            load_realism("lab", path)
        message = str(error.value)
        assert str(path) in message and key in message and "\n" not in message
    with pytest.raises(ConfigError, match="no realism profile"):
        load_realism("field", _write(tmp_path, good))
    dynamics = tmp_path / "panda_dynamics.toml"
    dynamics.write_text((ROBOTS_DIR / "panda_dynamics.toml").read_text().replace(
        "phi2 = [5.1181,", "phi2 = [-5.1181,"))
    with pytest.raises(ConfigError, match=r"friction\.phi2"):
        load_panda_dynamics(dynamics)

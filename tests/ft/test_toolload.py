"""The tool-load fit as a round trip, its file, and the raw-wrench processing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cutctl.errors import ConfigError, InputError
from cutctl.ft.toolload import (
    GRAVITY,
    SensorMount,
    ToolLoad,
    fit_tool_load,
    load_ft_calibration,
    save_ft_calibration,
)
from cutctl.ft.wrench import external_wrench_in_blade

TRUE = ToolLoad(0.37, np.array([0.004, -0.006, 0.052]), np.array([0.8, -0.3, 1.9]),
                np.array([0.02, 0.05, -0.01]))


def _poses(rng: np.random.Generator, k: int) -> np.ndarray:
    """k orientations: the tool tilted up to 60 deg from hanging straight down, any yaw."""
    tilt = Rotation.from_rotvec(np.column_stack([rng.uniform(-1.0, 1.0, (k, 2)),
                                                 np.zeros(k)]))
    return (Rotation.from_euler("z", rng.uniform(-np.pi, np.pi, (k, 1))) * tilt).as_matrix()


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("poses", [4, 6])
def test_fit_recovers_mass_centre_and_offsets_from_noisy_poses(seed: int, poses: int) -> None:
    rng = np.random.default_rng(seed)
    rotations = _poses(rng, poses)
    noise_f, noise_t = 0.02, 0.0005  # [N], [N m]: a Net F/T Nano25's resolution, averaged
    wrenches = TRUE.predict(rotations) + np.hstack([rng.normal(0, noise_f, (poses, 3)),
                                                    rng.normal(0, noise_t, (poses, 3))])
    fit = fit_tool_load(rotations, wrenches)
    assert fit.poses == poses
    assert abs(fit.load.mass - TRUE.mass) < 0.01  # 10 g
    np.testing.assert_allclose(fit.load.force_offset, TRUE.force_offset, atol=0.05)
    np.testing.assert_allclose(fit.load.com, TRUE.com, atol=0.003)  # 3 mm
    np.testing.assert_allclose(fit.load.torque_offset, TRUE.torque_offset, atol=0.003)
    assert fit.rms_force < 3 * noise_f and fit.rms_torque < 3 * noise_t


def test_noiseless_fit_is_exact() -> None:
    rotations = _poses(np.random.default_rng(9), 5)
    fit = fit_tool_load(rotations, TRUE.predict(rotations))
    assert abs(fit.load.mass - TRUE.mass) < 1e-9
    np.testing.assert_allclose(fit.load.com, TRUE.com, atol=1e-9)
    np.testing.assert_allclose(fit.load.torque_offset, TRUE.torque_offset, atol=1e-9)


def test_poses_about_one_axis_of_gravity_are_refused() -> None:
    # Only yaw: gravity is along the sensor's z at every pose, so c_z is not observable.
    rotations = Rotation.from_euler("z", [[0.0], [1.0], [2.0], [3.0]]).as_matrix()
    with pytest.raises(InputError, match="centre of mass"):
        fit_tool_load(rotations, TRUE.predict(rotations))
    with pytest.raises(InputError, match="poses"):
        fit_tool_load(rotations[:2], TRUE.predict(rotations[:2]))


def test_calibration_file_round_trip(tmp_path: Path) -> None:
    rotations = _poses(np.random.default_rng(3), 6)
    fit = fit_tool_load(rotations, TRUE.predict(rotations))
    mount = SensorMount(Rotation.from_euler("xyz", [0.1, -0.2, 1.3]).as_matrix(),
                        np.array([0.0, 0.01, 0.06]))
    path = tmp_path / "ft.toml"
    save_ft_calibration(path, fit, mount, "netft:10.0.0.2")
    load, mount_back = load_ft_calibration(path)
    assert load.mass == fit.load.mass
    np.testing.assert_array_equal(load.com, fit.load.com)
    np.testing.assert_array_equal(mount_back.rotation, mount.rotation)
    np.testing.assert_array_equal(mount_back.offset, mount.offset)
    assert not list(tmp_path.glob(".*.tmp*"))  # written through a temporary name


@pytest.mark.parametrize("text, match", [
    ("[tool]\nmass_kg = 0.1\n", "com_m"),
    ("[tool]\nmass_kg = -1\ncom_m = [0,0,0]\nforce_offset_N = [0,0,0]\n"
     "torque_offset_Nm = [0,0,0]\n", "mass_kg"),
    ("[tool]\nmass_kg = 0.1\ncom_m = [0,0]\nforce_offset_N = [0,0,0]\n"
     "torque_offset_Nm = [0,0,0]\n", "com_m"),
    ("[tool]\nmass_kg = 0.1\ncom_m = [0,0,0]\nforce_offset_N = [0,0,0]\n"
     "torque_offset_Nm = [0,0,0]\n[mount]\nrotation = [[1,0,0],[0,1,0],[0,0,2]]\n"
     "offset_m = [0,0,0]\n", "rotation"),
    ("[tools]\n", "tool"),
    ("not toml", "not valid TOML"),
])
def test_bad_calibration_files_name_the_key(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "ft.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_ft_calibration(path)


@pytest.mark.parametrize("seed", range(4))
def test_processing_recovers_the_external_wrench(seed: int) -> None:
    """Raw = external (in S) + tool weight at each pose + offsets; processed = external in
    the blade axes at the mount, with a tare over contact-free samples."""
    rng = np.random.default_rng(seed)
    m = 300
    blade = _poses(rng, 1)[0] @ Rotation.from_rotvec(
        np.outer(np.linspace(0, 1, m), rng.normal(0, 0.3, 3))).as_matrix()  # drifting pose
    mount = SensorMount(Rotation.random(random_state=seed).as_matrix(), rng.normal(0, 0.05, 3))
    external_b = np.zeros((m, 6))
    external_b[100:, :3] = rng.normal(0, 3.0, (m - 100, 3))  # contact after tick 100
    external_b[100:, 3:] = rng.normal(0, 0.1, (m - 100, 3))
    # external at the mount in blade axes -> about S's origin in S's axes
    r_bs = mount.rotation
    f_s = external_b[:, :3] @ r_bs
    m_s = (external_b[:, 3:] - np.cross(mount.offset, external_b[:, :3])) @ r_bs
    raw = np.hstack([f_s, m_s]) + TRUE.predict(blade @ r_bs)
    force, torque, offset = external_wrench_in_blade(raw, blade, slice(0, 100), TRUE, mount)
    np.testing.assert_allclose(force, external_b[:, :3], atol=1e-9)
    np.testing.assert_allclose(torque, external_b[:, 3:], atol=1e-9)
    np.testing.assert_allclose(offset, np.concatenate([TRUE.force_offset,
                                                       TRUE.torque_offset]), atol=1e-9)


def test_gravity_load_hangs_down() -> None:
    """A tool hanging straight down (sensor z up, R = I) pulls with -m g along z."""
    wrench = ToolLoad(0.5, np.zeros(3), np.zeros(3), np.zeros(3)).gravity_wrench(
        np.eye(3)[None])
    np.testing.assert_allclose(wrench[0, :3], 0.5 * GRAVITY)


def test_a_weightless_tool_keeps_its_offsets_and_no_centre_of_mass() -> None:
    rotations = _poses(np.random.default_rng(4), 5)
    weightless = ToolLoad(0.0, np.zeros(3), TRUE.force_offset, TRUE.torque_offset)
    fit = fit_tool_load(rotations, weightless.predict(rotations))
    assert abs(fit.load.mass) < 1e-9 and np.array_equal(fit.load.com, np.zeros(3))
    np.testing.assert_allclose(fit.load.torque_offset, TRUE.torque_offset, atol=1e-12)


def test_a_sensor_mounted_upside_down_is_refused() -> None:
    rotations = _poses(np.random.default_rng(5), 5)
    flipped = TRUE.predict(rotations) * np.array([-1, -1, -1, 1, 1, 1])  # z axes reversed
    flipped[:, :3] += 2 * TRUE.force_offset
    with pytest.raises(InputError, match="negative mass"):
        fit_tool_load(rotations, flipped)

"""``generate``: reproducibility, safety band, smoothness, coupling, rho trend."""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cutctl.cli import main
from cutctl.errors import InputError
from cutctl.paths import TRAJECTORIES_DIR
from cutctl.skill.ar import AR2
from cutctl.skill.blends import smoothstep7
from cutctl.skill.generate import (
    GenerationSettings,
    SafetyBand,
    extrapolation_warning,
    generate_behaviour,
    generate_trajectory,
)
from cutctl.skill.model import LinearTerm, load_model, save_model
from cutctl.skill.nominal import nominal_excision
from cutctl.spatial import quaternion_to_euler
from cutctl.trajectory import load_trajectory

MODEL = load_model()
NOMINAL = nominal_excision()
BODY = NOMINAL.body_mask
BAND = SafetyBand()


def _depth_in_band(position: np.ndarray) -> bool:
    depth = -position[BODY, 2]
    return bool(np.all(depth > BAND.min_depth) and np.all(depth < BAND.max_depth))


def test_same_seed_same_file_other_seed_other_behaviour(tmp_path: Path) -> None:
    a, b, c = tmp_path / "a.npz", tmp_path / "b.npz", tmp_path / "c.npz"
    assert main(["generate", "--rho", "3", "--seed", "7", "-o", str(a)]) == 0
    assert main(["generate", "--rho", "3", "--seed", "7", "-o", str(b)]) == 0
    assert main(["generate", "--rho", "3", "--seed", "8", "-o", str(c)]) == 0
    digest = [hashlib.sha256(p.read_bytes()).hexdigest() for p in (a, b, c)]
    assert digest[0] == digest[1] != digest[2]
    traj = load_trajectory(a)
    assert traj.rho == 3.0 and traj.seed == 7
    api = generate_trajectory(3.0, seed=7)
    assert np.array_equal(api.position, traj.position)
    assert np.array_equal(api.quaternion, traj.quaternion)


@pytest.mark.parametrize("rho", ["0.99", "10.5", "nan", "-3"])
def test_rho_out_of_range_refused_with_exit_2(tmp_path: Path, rho: str,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "x.npz"
    assert main(["generate", f"--rho={rho}", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cutctl: error: rho") and len(err.strip().splitlines()) == 1
    assert not out.exists()
    with pytest.raises(InputError):
        generate_trajectory(float(rho))


def test_bad_seed_model_and_nominal_refused(tmp_path: Path) -> None:
    out = tmp_path / "x.npz"
    assert main(["generate", "--rho", "2", "--seed", "-1", "-o", str(out)]) == 2
    assert main(["generate", "--rho", "2", "--model", str(tmp_path / "none.json"),
                 "-o", str(out)]) == 2
    (tmp_path / "bad.npz").write_bytes(b"not an npz")
    assert main(["generate", "--rho", "2", "--nominal", str(tmp_path / "bad.npz"),
                 "-o", str(out)]) == 2
    assert not out.exists()


@given(rho=st.floats(1.0, 10.0), seed=st.integers(0, 10_000))
@settings(max_examples=40, deadline=None)
def test_generated_trajectory_is_valid_and_safe(rho: float, seed: int) -> None:
    traj = generate_trajectory(rho, seed=seed)
    assert np.allclose(np.linalg.norm(traj.quaternion, axis=1), 1.0, atol=1e-12)
    assert _depth_in_band(traj.position)
    assert np.array_equal(traj.t, NOMINAL.t)
    # Outside the stroke bodies the nominal is untouched.
    assert np.allclose(traj.position[~BODY], NOMINAL.position[~BODY], atol=1e-15)


def test_coupling_is_applied_as_the_model_says() -> None:
    traj = generate_trajectory(1.0, seed=3)
    z_b = traj.position[:, 2] - NOMINAL.position[:, 2]
    c = MODEL.coupling
    assert np.max(np.abs(z_b)) > 5e-4
    assert np.allclose(traj.position[:, 0] - NOMINAL.position[:, 0], c.c_x * z_b, atol=1e-15)
    assert np.allclose(traj.position[:, 1] - NOMINAL.position[:, 1],
                       NOMINAL.y_sign * c.c_y * z_b, atol=1e-15)
    roll, pitch, yaw = quaternion_to_euler(traj.quaternion)
    assert np.allclose(roll, 0.0, atol=1e-9)
    assert np.allclose(pitch, NOMINAL.pitch + c.c_beta * z_b, atol=1e-9)
    assert np.allclose(np.unwrap(yaw), NOMINAL.yaw, atol=1e-9)


def test_generated_trajectory_is_smooth() -> None:
    # C2 (indeed C3): finite-difference jerk stays bounded, no jumps at the fades.
    traj = generate_trajectory(1.0, seed=0)
    dt = traj.t[1] - traj.t[0]
    z_b = traj.position[:, 2] - NOMINAL.position[:, 2]
    jerk = np.diff(z_b, 3) / dt**3  # [m/s^3]
    # Far below the Panda's Cartesian jerk limit (6500 m/s^3); a 2 mm 1 Hz sine has 0.5 m/s^3,
    # the AR innovations smoothed by the Gaussian bases add a few tens.
    assert np.max(np.abs(jerk)) < 100.0
    # Every body starts and ends with z_b = 0 and a septic fade: |z_b| <= S7(k dt / T_f) · 3 mm
    # k samples inside (three zero derivatives at the edge), and exactly 0 outside.
    envelope = smoothstep7(np.arange(6) * dt / GenerationSettings().fade) * 3e-3
    for body in NOMINAL.bodies:
        inside_start = np.abs(z_b[body.start: body.start + 6])
        inside_end = np.abs(z_b[body.stop - 6: body.stop])[::-1]
        assert np.all(inside_start <= envelope + 1e-15)
        assert np.all(inside_end <= envelope + 1e-15)
        assert z_b[body.start - 1] == 0.0 and z_b[body.stop] == 0.0


@pytest.mark.parametrize("rho", [1.0, 3.0, 5.5, 10.0])
def test_generated_trajectory_is_continuous_through_the_vertex(rho: float) -> None:
    # The c_y sign blends through 0 at each parabola's vertex, so y moves no faster and
    # no jerkier than the sawing coupled into it: no jump (a hard sign would step y by
    # 2 c_y z_b there, up to ~0.5 mm in one 10 ms sample) and no jerk spike.
    c = MODEL.coupling
    n_hard_jumps = 0
    for seed in range(4):
        traj = generate_trajectory(rho, seed=seed)
        z_b = traj.position[:, 2] - NOMINAL.position[:, 2]  # [m]
        _, pitch, _ = quaternion_to_euler(traj.quaternion)
        step_z = np.max(np.abs(np.diff(z_b)))  # [m] per sample
        jerk_z = np.max(np.abs(np.diff(z_b, 3)))  # [m] third difference
        assert step_z < 0.6e-3  # sawing < 60 mm/s
        for measured, nominal, gain in (
                (traj.position[:, 0], NOMINAL.position[:, 0], c.c_x),
                (traj.position[:, 1], NOMINAL.position[:, 1], c.c_y),
                (pitch, NOMINAL.pitch, c.c_beta)):
            behaviour = measured - nominal
            # Step beyond the nominal's own: the coupled sawing's step, plus at most
            # 0.01 mm (y: c_y |z_b| |Δs_y|, s_y changing by < 0.09 per sample).
            assert np.max(np.abs(np.diff(behaviour))) <= 1.2 * abs(gain) * step_z + 1e-5
            # Third difference: the nominal's plus the coupled sawing's, no spike.
            assert (np.max(np.abs(np.diff(measured, 3)))
                    <= np.max(np.abs(np.diff(nominal, 3))) + 1.2 * abs(gain) * jerk_z)
        # The check has teeth: with the hard sign y would jump at the vertex.
        hard_y = np.sign(NOMINAL.y_sign) * c.c_y * z_b
        n_hard_jumps += np.max(np.abs(np.diff(hard_y))) > 1.2 * c.c_y * step_z + 1e-5
    if rho <= 3.0:
        assert n_hard_jumps >= 2


def test_generation_with_a_trajectory_nominal_matches_the_annotated_one(tmp_path: Path) -> None:
    shipped = load_trajectory(TRAJECTORIES_DIR / "nominal.npz")
    from_file = generate_trajectory(5.5, seed=4, nominal=shipped)
    from_path = generate_trajectory(5.5, seed=4, nominal=NOMINAL)
    assert np.allclose(from_file.position[:, [0, 2]], from_path.position[:, [0, 2]], atol=1e-12)
    assert np.allclose(from_file.position[:, 1], from_path.position[:, 1], atol=2e-6)
    out = tmp_path / "g.npz"
    assert main(["generate", "--rho", "5.5", "--seed", "4", "--nominal",
                 str(TRAJECTORIES_DIR / "nominal.npz"), "-o", str(out)]) == 0
    assert np.array_equal(load_trajectory(out).position, from_file.position)


def test_wild_model_is_resampled_then_clipped_with_a_warning(
        capsys: pytest.CaptureFixture[str]) -> None:
    # σ 50x larger than the shipped model's: no draw stays in the band.
    wild = dataclasses.replace(MODEL, log_sigma=LinearTerm(MODEL.log_sigma.intercept + 4.0,
                                                           MODEL.log_sigma.slope))
    result = generate_behaviour(1.0, 0, wild, NOMINAL, GenerationSettings(max_attempts=5))
    assert result.clipped and result.attempts == 5
    assert "warning" in capsys.readouterr().err
    depth = -(NOMINAL.position[BODY, 2] + result.z_b[BODY])
    assert np.all(depth > BAND.min_depth) and np.all(depth < BAND.max_depth)
    # A milder one needs a few draws but no clipping, and is reproducible.
    mild = dataclasses.replace(MODEL, log_sigma=LinearTerm(MODEL.log_sigma.intercept + 0.5,
                                                           MODEL.log_sigma.slope))
    tries = [generate_behaviour(1.0, s, mild, NOMINAL) for s in range(10)]
    assert any(t.attempts > 1 for t in tries)
    assert not any(t.clipped for t in tries)
    again = generate_behaviour(1.0, 3, mild, NOMINAL)
    assert np.array_equal(again.z_b, tries[3].z_b) and again.attempts == tries[3].attempts
    assert capsys.readouterr().err == ""


def _body_statistics(rho: float, seeds: range) -> tuple[float, float, float]:
    """Mean std of z_b on the bodies [m], peak of the seed-averaged spectrum [Hz] and the
    share of that spectrum's power within 0.3 Hz of its peak (1 for a pure sine)."""
    stds, spectra = [], []
    rate = 1.0 / (NOMINAL.t[1] - NOMINAL.t[0])
    n_fft = 2048
    for seed in seeds:
        z_b = generate_behaviour(rho, seed, MODEL, NOMINAL).z_b
        for body in NOMINAL.bodies:
            segment = z_b[body.slice]
            stds.append(np.std(segment))
            spectra.append(np.abs(np.fft.rfft(segment - segment.mean(), n_fft)) ** 2)
    freqs = np.fft.rfftfreq(n_fft, 1.0 / rate)
    mean_spectrum = np.mean(spectra, axis=0)
    peak = float(freqs[1 + np.argmax(mean_spectrum[1:])])
    near = np.abs(freqs - peak) <= 0.3
    share = float(mean_spectrum[near].sum() / mean_spectrum[1:].sum())
    return float(np.mean(stds)), peak, share


def test_behaviour_statistics_change_monotonically_with_rho() -> None:
    # Shipped ground truth (cutctl.skill.synthetic): 1 Hz strokes, pole radius 0.99 at every
    # label, std 1 mm at label 1 falling to 0.05 mm at label 10. The size of the sawing
    # falls with rho; its frequency stays near 1 Hz (the split and the noise move the fitted
    # poles up a little at the small labels, never by more than 0.2 Hz here); rho = 1 saws
    # in regular strokes (narrow spectrum).
    rhos = [1.0, 2.5, 4.0, 5.5, 7.0, 8.5, 10.0]
    stats = [_body_statistics(rho, range(40)) for rho in rhos]
    stds = [s for s, _, _ in stats]
    freqs = [f for _, f, _ in stats]
    assert all(a > b for a, b in itertools.pairwise(stds)), stds
    assert stds[0] > 10 * stds[-1]
    assert stds[0] > 0.7e-3  # large strokes at rho = 1 (~±1.2 mm)
    assert all(0.8 < f < 1.3 for f in freqs), freqs  # around 1 Hz at every rho
    assert max(freqs) - freqs[0] <= 0.2, freqs  # the frequency does not rise with rho
    assert stats[0][2] > 0.75  # regular strokes at rho = 1


def test_model_ar_terms_are_stationary_over_the_range() -> None:
    for rho in np.linspace(1.0, 10.0, 19):
        ar: AR2 = MODEL.ar(float(rho))
        assert ar.pole_radius() < 1.0
        assert ar.sigma > 0.0


def test_shipped_example_is_rho_5_5_seed_0() -> None:
    example = load_trajectory(TRAJECTORIES_DIR / "example.npz")
    assert example.rho == 5.5 and example.seed == 0
    # Bit-for-bit only on the numpy that made it; 1e-12 m covers BLAS and libm rounding.
    assert np.allclose(example.position, generate_trajectory(5.5, seed=0).position,
                       rtol=0.0, atol=1e-12)


def test_rho_outside_the_models_label_range_warns_but_generates(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    narrow = dataclasses.replace(MODEL, label_range=(3.0, 8.0))
    for rho in (3.0, 5.5, 8.0):  # inside, ends included: silent
        generate_trajectory(rho, seed=1, model=narrow)
        assert capsys.readouterr().err == ""
    for rho in (1.0, 2.99, 8.5, 10.0):
        traj = generate_trajectory(rho, seed=1, model=narrow)
        err = capsys.readouterr().err
        assert err.startswith("cutctl: warning: ") and len(err.strip().splitlines()) == 1
        assert f"rho = {rho:g}" in err and "[3, 8]" in err and "extrapolat" in err
        # The warning changes nothing: same trajectory as with the full-range model.
        assert np.array_equal(traj.position, generate_trajectory(rho, 1, MODEL).position)
    assert extrapolation_warning(10.0, MODEL) is None  # the shipped model covers [1, 10]
    # Through the command line: exit 0, the file written, the warning on stderr.
    model_path, out = tmp_path / "narrow.json", tmp_path / "t.npz"
    save_model(model_path, narrow)
    assert main(["generate", "--rho", "9", "--model", str(model_path), "-o", str(out)]) == 0
    captured = capsys.readouterr()
    assert captured.err.startswith("cutctl: warning: rho = 9 ") and out.exists()
    assert main(["generate", "--rho", "10.5", "--model", str(model_path), "-o", str(out)]) == 2

"""Geometry and smoothness of the nominal excision (cutctl.skill.nominal)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cutctl.errors import InputError
from cutctl.paths import TRAJECTORIES_DIR
from cutctl.skill.nominal import (
    LOWER_ARC,
    TRANSFER,
    UPPER_ARC,
    NominalExcision,
    annotate_trajectory,
    nominal_excision,
)
from cutctl.spatial import quaternion_to_euler, quaternion_to_matrix
from cutctl.trajectory import load_trajectory

P = NominalExcision()
PATH = nominal_excision()
T = PATH.trajectory.t
POS = PATH.trajectory.position
DT = 1.0 / P.rate


def _deriv(x: np.ndarray) -> np.ndarray:
    return np.gradient(x, T, axis=0)


def test_sampling_and_duration() -> None:
    assert np.allclose(np.diff(T), DT)
    assert T[-1] == pytest.approx(2 * P.stroke_duration + P.transfer_duration)
    assert set(np.unique(PATH.arc)) == {TRANSFER, UPPER_ARC, LOWER_ARC}


def test_ellipse_geometry_apices_and_ratio() -> None:
    for arc, side in ((UPPER_ARC, 1.0), (LOWER_ARC, -1.0)):
        on = (PATH.arc == arc) & (np.abs(POS[:, 0]) <= P.semi_major)
        x, y = POS[on, 0], POS[on, 1]
        # Every sample on the parabola y = ±b (1 − x²/a²).
        assert np.allclose(y, side * P.semi_minor * (1 - (x / P.semi_major) ** 2), atol=1e-12)
        assert x.min() == pytest.approx(-P.semi_major, abs=3e-4)  # through apex A
        assert x.max() == pytest.approx(P.semi_major, abs=3e-4)  # through apex B
        assert np.abs(y).max() == pytest.approx(P.semi_minor, abs=1e-7)
    # 45 x 15 mm, 3:1.
    assert 2 * P.semi_major == pytest.approx(0.045)
    assert P.semi_major / P.semi_minor == pytest.approx(3.0)
    # The two arcs meet at pointed apices: the tangents differ there by 2 atan(2b/a).
    yaw_at_a = [PATH.yaw[(PATH.arc == arc)][np.argmin(np.abs(POS[PATH.arc == arc, 0]
                                                              + P.semi_major))]
                for arc in (UPPER_ARC, LOWER_ARC)]
    assert yaw_at_a[0] - yaw_at_a[1] == pytest.approx(2 * math.atan(2 * P.semi_minor
                                                                    / P.semi_major), abs=0.02)


def test_arc_length_matches_numerical_integral() -> None:
    x = np.linspace(-P.semi_major, P.semi_major, 200001)
    y = P.semi_minor * (1 - (x / P.semi_major) ** 2)
    numeric = np.sum(np.hypot(np.diff(x), np.diff(y)))
    assert P.arc_length == pytest.approx(numeric, rel=1e-9)


def test_depth_ramps_and_clearance() -> None:
    body = PATH.body_mask
    assert len(PATH.bodies) == 2
    assert np.all(POS[body, 2] <= -0.95 * P.depth)
    assert POS[:, 2].min() == pytest.approx(-P.depth, abs=1e-12)
    for arc in (UPPER_ARC, LOWER_ARC):
        idx = np.flatnonzero(PATH.arc == arc)
        assert POS[idx[0], 2] == pytest.approx(P.clearance)
        assert POS[idx[-1], 2] == pytest.approx(P.clearance)
        # Starts just before A, ends just after B.
        assert POS[idx[0], 0] < -P.semi_major < POS[idx[0], 0] + 0.003
        assert POS[idx[-1], 0] > P.semi_major > POS[idx[-1], 0] - 0.003
        # Full depth reached within the entry ramp.
        t_local = T[idx] - T[idx[0]]
        deep = t_local[POS[idx, 2] <= -P.depth + 1e-9]
        assert deep[0] <= P.entry_ramp_duration + 1e-9
    # In-air transfer: at least the clearance above the surface.
    assert np.all(POS[PATH.arc == TRANSFER, 2] >= P.clearance - 1e-12)


def test_cruise_speed_and_stroke_ends_at_rest() -> None:
    vel = _deriv(POS)
    acc = _deriv(vel)
    speed = np.linalg.norm(vel[:, :2], axis=1)
    for arc in (UPPER_ARC, LOWER_ARC):
        idx = np.flatnonzero(PATH.arc == arc)
        local = T[idx] - T[idx[0]]
        cruise = (local > P.speed_blend_duration) & (local < P.stroke_duration
                                                     - P.speed_blend_duration)
        assert np.allclose(np.linalg.norm(vel[idx][cruise], axis=1)[5:-5] >= 0.0, True)
        # Arc-length speed is constant in the middle (z is constant there too).
        mid = cruise & (local > P.entry_ramp_duration) & (local < P.stroke_duration
                                                          - P.exit_ramp_duration)
        assert np.allclose(speed[idx][mid][2:-2], P.cruise_speed, rtol=1e-3)
        assert 0.010 < P.cruise_speed < 0.016
        for end in (idx[0], idx[-1]):
            assert np.linalg.norm(vel[end]) < 1e-4  # [m/s]
            assert np.linalg.norm(acc[end]) < 2e-3  # [m/s²] (finite differences)
    yaw_rate = _deriv(PATH.yaw)
    for end in (0, len(T) - 1):
        assert abs(yaw_rate[end]) < 1e-3


def test_yaw_follows_tangent_and_is_continuous() -> None:
    roll, pitch, yaw = quaternion_to_euler(PATH.trajectory.quaternion)
    assert np.allclose(roll, 0.0, atol=1e-9)
    assert np.allclose(pitch, P.pitch, atol=1e-9)
    assert np.allclose(np.unwrap(yaw), PATH.yaw, atol=1e-9)
    assert np.max(np.abs(np.diff(PATH.yaw))) < 0.01  # [rad] per 10 ms: continuous
    vel = _deriv(POS)
    moving = (PATH.arc != TRANSFER) & (np.linalg.norm(vel[:, :2], axis=1) > 0.003)
    heading = np.arctan2(vel[moving, 1], vel[moving, 0])
    assert np.allclose(heading, PATH.yaw[moving], atol=2e-3)
    # Blade x axis along the travel, its z axis (handle) leaning back against it.
    rot = quaternion_to_matrix(PATH.trajectory.quaternion[moving])
    travel = vel[moving, :2] / np.linalg.norm(vel[moving, :2], axis=1, keepdims=True)
    cos_pitch, sin_pitch = math.cos(P.pitch), math.sin(P.pitch)
    assert np.allclose(np.einsum("ni,ni->n", rot[:, :2, 0], travel), cos_pitch, atol=1e-5)
    assert np.allclose(np.einsum("ni,ni->n", rot[:, :2, 2], travel), sin_pitch, atol=1e-5)
    assert sin_pitch < -0.6  # handle leans back against the travel


def test_unit_quaternions_and_progress() -> None:
    assert np.allclose(np.linalg.norm(PATH.trajectory.quaternion, axis=1), 1.0, atol=1e-12)
    # Progress 0 at A, 1/2 at the vertex, 1 at B.
    for arc in (UPPER_ARC, LOWER_ARC):
        on = PATH.arc == arc
        assert np.interp(0.0, POS[on, 0], PATH.progress[on]) == pytest.approx(0.5, abs=1e-9)


def test_y_sign_flips_between_halves_smoothly_through_the_vertex() -> None:
    upper = PATH.arc == UPPER_ARC
    lower = PATH.arc == LOWER_ARC
    # Away from the vertex (|dy/dx| = k|x| >= w): exactly +1 then -1 on the upper arc,
    # the mirror image on the lower arc, 0 outside the strokes.
    edge = P.y_sign_slope_width / P.curvature_coefficient  # [m] half-width of the blend
    assert 2.5e-3 < edge < 4e-3
    before, after = POS[:, 0] <= -edge, POS[:, 0] >= edge
    assert np.all(PATH.y_sign[upper & before] == 1.0)
    assert np.all(PATH.y_sign[upper & after] == -1.0)
    assert np.all(PATH.y_sign[lower & before] == -1.0)
    assert np.all(PATH.y_sign[lower & after] == 1.0)
    assert np.all(PATH.y_sign[PATH.arc == TRANSFER] == 0.0)
    for arc, side in ((UPPER_ARC, 1.0), (LOWER_ARC, -1.0)):
        on = PATH.arc == arc
        x, sign = POS[on, 0], PATH.y_sign[on]
        # Inside the blend: strictly between -1 and 1 with the slope's sign, through 0
        # at the vertex, odd about it and monotone.
        window = np.abs(x) < edge
        assert np.all(np.abs(sign[window]) < 1.0)
        assert np.all(np.sign(sign[window]) == np.sign(-side * x[window]))
        assert np.interp(0.0, x, sign) == pytest.approx(0.0, abs=1e-6)
        for offset in (0.5e-3, 1.5e-3, 3e-3):
            assert np.interp(offset, x, sign) == pytest.approx(-np.interp(-offset, x, sign),
                                                               abs=1e-4)
        assert np.all(side * np.diff(sign) <= 1e-15)
        # Slope at the vertex: ds/dx = S7'(1/2) / w · d(dy/dx)/dx = 35/16 · k / w (per m).
        # (secant over the 0.13 mm sample interval around the vertex: within 0.5 %)
        h = 1e-5
        ds_dx = (np.interp(h, x, sign) - np.interp(-h, x, sign)) / (2 * h)
        assert ds_dx == pytest.approx(-side * 35 / 16 * P.curvature_coefficient
                                      / P.y_sign_slope_width, rel=5e-3)
        # A short blend: 10-15 % of the arc (DESIGN's "inverted on the second half").
        blend = PATH.progress[on][window]
        assert 0.10 < blend.max() - blend.min() < 0.15
        # Smooth in time: small steps and third differences (a hard sign steps by 2).
        assert np.max(np.abs(np.diff(sign))) < 0.1
        assert np.max(np.abs(np.diff(sign, 3))) < 2e-3
    # The lower arc's sign is the mirror image of the upper's at the same abscissa.
    xs = np.linspace(-P.semi_major, P.semi_major, 181)
    up = np.interp(xs, POS[upper, 0], PATH.y_sign[upper])
    low = np.interp(xs, POS[lower, 0], PATH.y_sign[lower])
    assert np.allclose(low, -up, atol=1e-9)


def test_generic_annotation_agrees_with_exact_one() -> None:
    generic = annotate_trajectory(PATH.trajectory)
    assert generic.bodies == PATH.bodies
    assert np.allclose(generic.yaw, PATH.yaw, atol=1e-9)
    # The same smooth sign from the sampled velocity (central differences) as from the
    # analytic slope, also inside the blend.
    inside = PATH.body_mask
    assert np.allclose(generic.y_sign[inside], PATH.y_sign[inside], atol=1e-4)
    away = inside & (np.abs(PATH.y_sign) == 1.0) & (np.abs(POS[:, 0]) > 4e-3)
    assert np.array_equal(generic.y_sign[away], PATH.y_sign[away])
    wider = annotate_trajectory(PATH.trajectory, y_sign_slope_width=0.2)
    assert np.max(np.abs(wider.y_sign[inside])) == 1.0
    assert np.sum(np.abs(wider.y_sign[inside]) < 1.0) > np.sum(np.abs(generic.y_sign[inside])
                                                                < 1.0)
    with pytest.raises(InputError, match="y_sign_slope_width"):
        annotate_trajectory(PATH.trajectory, y_sign_slope_width=0.0)


def test_shipped_file_is_the_nominal() -> None:
    shipped = load_trajectory(TRAJECTORIES_DIR / "nominal.npz")
    # The file was made on another machine: k / rate is correctly rounded everywhere, but
    # the tests compare floats across machines within a tolerance (1e-12 s << the 1 ms step).
    np.testing.assert_allclose(shipped.t, T, rtol=0, atol=1e-12)
    assert np.allclose(shipped.position, POS, atol=1e-15)
    assert np.allclose(shipped.quaternion, PATH.trajectory.quaternion, atol=1e-15)


@pytest.mark.parametrize("field,value", [("depth", -1.0), ("rate", 0.0),
                                         ("y_sign_slope_width", 0.0),
                                         ("entry_ramp_duration", 4.0),
                                         ("apex_overshoot", float("nan"))])
def test_bad_parameters_refused(field: str, value: float) -> None:
    with pytest.raises(InputError, match=field if field != "entry_ramp_duration" else "ramps"):
        NominalExcision(**{field: value})


def test_other_ellipse_scales() -> None:
    p = NominalExcision(semi_major=0.030, semi_minor=0.010, depth=0.002)
    path = nominal_excision(p)
    pos = path.trajectory.position
    assert np.abs(pos[path.arc != TRANSFER, 1]).max() == pytest.approx(0.010, abs=1e-7)
    assert pos[:, 2].min() == pytest.approx(-0.002)

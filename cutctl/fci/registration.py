"""Registration of the phantom by touch: marked points, a rigid fit, the scene's pose.

The operator touches the blade tip to points marked on the phantom's top surface
(:data:`MARKS`, defined by the nominal excision's geometry in the phantom frame of
DESIGN.md: origin at the top-face centre, z up, x along the ellipse's long axis), with
a = ``NominalExcision.semi_major`` (22.5 mm) and b = ``semi_minor`` (7.5 mm):

======  =====================  =======================================================
mark    phantom frame [m]      what it is
======  =====================  =======================================================
``A``   (−a, 0, 0)             entry point: apex A, where both strokes start
``B``   (+a, 0, 0)             far end of the ellipse's axis: apex B
``C``   (0, +b, 0)             off the axis: vertex of the upper arc (+y, left of A→B
                               seen from above)
``D``   (0, −b, 0)             vertex of the lower arc (optional fourth point)
``O``   (0, 0, 0)              centre of the ellipse (optional)
======  =====================  =======================================================

Any further point can be given in millimetres (``x,y`` on the surface). Each pair
(phantom point p_i, robot-frame tip position q_i) enters two fits:

* **Rigid fit** (Kabsch/Umeyama without scale): R, t minimising Σ‖R p_i + t − q_i‖²,
  with p̄, q̄ the centroids, H = Σ (p_i − p̄)(q_i − q̄)ᵀ = U S Vᵀ,
  R = V diag(1, 1, det(V Uᵀ)) Uᵀ (a proper rotation, also for coplanar marks),
  t = q̄ − R p̄. Its RMS residual measures the touching; its tilt, the angle between
  the phantom's z (R e_z) and the robot's z, how far the surface is from level.
* **Scene fit**: a scene places the phantom by a yaw about z only (DESIGN:
  p_w = Rz(ψ) p + o), so the pose written is the least-squares yaw-and-offset fit:
  with centred planar coordinates p̃, q̃, ψ = atan2(Σ (p̃ × q̃)_z, Σ p̃·q̃),
  o_xy = q̄_xy − Rz(ψ) p̄_xy, o_z = mean(q_z − p_z). Its RMS residual is what a
  trajectory run in that scene inherits at the marks (a tilt shows up here as a depth
  error).

Refusals (:class:`cutctl.errors.InputError`: the captured points, not the robot, are
wrong; exit 2): fewer than 3 points; a collinear design or capture (RMS distance of the
points from their principal line under ``COLLINEAR_MIN_M`` = 1 mm: no rotation about
that line is determined); the phantom's z pointing down (marks touched in mirrored
order); a tilt over ``TILT_MAX_DEG`` = 2° (over the ellipse's half-length of 22.5 mm
that is 0.8 mm of depth, a quarter of the 3 mm cut); either residual over
``RESIDUAL_MAX_M`` = 1 mm. Under 2° the tilt is reported and dropped: the scene is
level.

The roll about the ellipse's axis is set by the off-axis marks alone, b = 7.5 mm from
it: a 0.3 mm touching error there tilts the fit by 2.3°. Touch ``D`` too, or points
farther from the axis (``--mark``), where the reported tilt matters.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cutctl.errors import InputError
from cutctl.spatial import FloatArray

COLLINEAR_MIN_M = 1e-3  # [m] RMS distance of the points from their principal line
TILT_MAX_DEG = 2.0  # [deg] phantom z from the robot's z; over it: refused
RESIDUAL_MAX_M = 1e-3  # [m] RMS residual of either fit; over it: refused
DEFAULT_MARKS = ("A", "B", "C")
MARK_DESCRIPTIONS: Mapping[str, str] = {
    "A": "entry point (apex A, -a on the axis)",
    "B": "far end of the axis (apex B, +a)",
    "C": "off the axis (vertex of the upper arc, +b)",
    "D": "off the axis (vertex of the lower arc, -b)",
    "O": "centre of the ellipse",
}


def design_marks() -> dict[str, FloatArray]:
    """The named marks (module docstring) in the phantom frame [m], from the nominal
    excision's default geometry."""
    from cutctl.skill.nominal import NominalExcision

    nominal = NominalExcision()
    a, b = nominal.semi_major, nominal.semi_minor
    return {"A": np.array([-a, 0.0, 0.0]), "B": np.array([a, 0.0, 0.0]),
            "C": np.array([0.0, b, 0.0]), "D": np.array([0.0, -b, 0.0]),
            "O": np.zeros(3)}


def parse_mark(text: str) -> tuple[str, FloatArray]:
    """A mark named on the command line: ``A``..``O``, or ``x,y`` in mm on the surface.

    Raises:
        InputError: neither a named mark nor two finite numbers.
    """
    marks = design_marks()
    name = text.strip().upper()
    if name in marks:
        return name, marks[name]
    parts = text.split(",")
    try:
        x_mm, y_mm = (float(part) for part in parts)
    except ValueError:
        raise InputError(f"--mark {text!r}: expected one of {', '.join(marks)} or X,Y in "
                         "mm on the phantom's surface") from None
    if not (math.isfinite(x_mm) and math.isfinite(y_mm)):
        raise InputError(f"--mark {text!r}: not finite")
    return f"({x_mm:g},{y_mm:g})mm", np.array([x_mm * 1e-3, y_mm * 1e-3, 0.0])


@dataclass(frozen=True)
class RigidFit:
    """q ≈ R p + t, the rigid fit of the captured points to the design's.

    Attributes:
        rotation: (3, 3) R, phantom axes in the robot frame.
        translation: (3,) t [m].
        residual_rms: RMS of ‖R p_i + t − q_i‖ [m].
        residuals: (n,) per-point distances [m].
    """

    rotation: FloatArray
    translation: FloatArray
    residual_rms: float
    residuals: FloatArray

    @property
    def tilt_deg(self) -> float:
        """Angle between the phantom's z (R e_z) and the robot's z [deg]."""
        return float(np.degrees(np.arccos(np.clip(self.rotation[2, 2], -1.0, 1.0))))


@dataclass(frozen=True)
class SceneFit:
    """q ≈ Rz(yaw) p + o, the scene's placement (yaw about z only).

    Attributes:
        yaw: ψ [rad], in (−π, π].
        origin: (3,) o [m], the phantom frame's origin in the robot frame.
        residual_rms: RMS of ‖Rz(ψ) p_i + o − q_i‖ [m].
        residuals: (n,) per-point distances [m].
    """

    yaw: float
    origin: FloatArray
    residual_rms: float
    residuals: FloatArray


@dataclass(frozen=True)
class Registration:
    """Both fits of one set of touched points (see the module docstring)."""

    names: tuple[str, ...]
    design: FloatArray  # (n, 3) [m] phantom frame
    captured: FloatArray  # (n, 3) [m] robot frame
    rigid: RigidFit
    scene: SceneFit

    def to_json(self) -> dict[str, Any]:
        """JSON-able summary (mm and degrees where the key says so)."""
        return {"marks": list(self.names),
                "points_phantom_m": self.design.tolist(),
                "points_robot_m": self.captured.tolist(),
                "rigid": {"residual_rms_mm": self.rigid.residual_rms * 1e3,
                          "residuals_mm": (self.rigid.residuals * 1e3).tolist(),
                          "tilt_deg": self.rigid.tilt_deg},
                "scene": {"position_m": self.scene.origin.tolist(),
                          "yaw_deg": float(np.degrees(self.scene.yaw)),
                          "residual_rms_mm": self.scene.residual_rms * 1e3,
                          "residuals_mm": (self.scene.residuals * 1e3).tolist()}}


def line_spread(points: FloatArray) -> float:
    """RMS distance of ``points`` (n, 3) from their principal line [m] (σ₂ of the
    centred points, the line's own spread σ₁ removed, over √n; σ₃ included)."""
    centred = points - points.mean(axis=0)
    singular = np.linalg.svd(centred, compute_uv=False)
    return float(np.sqrt(np.sum(singular[1:] ** 2) / len(points)))


def _rms(residuals: FloatArray) -> float:
    return float(np.sqrt(np.mean(residuals ** 2)))


def kabsch(design: FloatArray, captured: FloatArray) -> RigidFit:
    """The rigid fit (no scale) of ``captured`` (n, 3) to ``design`` (n, 3) [m].

    Raises:
        InputError: fewer than 3 pairs or a collinear set (the rotation is undetermined).
    """
    p = np.asarray(design, dtype=np.float64)
    q = np.asarray(captured, dtype=np.float64)
    if p.shape != q.shape or p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"registration needs matching (n, 3) point sets, got {p.shape} "
                         f"and {q.shape}")
    if len(p) < 3:
        raise InputError(f"registration needs at least 3 points, got {len(p)}")
    for what, points in (("marked design", p), ("touched", q)):
        spread = line_spread(points)
        if spread < COLLINEAR_MIN_M:
            raise InputError(f"the {what} points are collinear (RMS {spread * 1e3:.2f} mm "
                             f"from one line, under {COLLINEAR_MIN_M * 1e3:g} mm): the "
                             "rotation about that line is undetermined; touch a mark off "
                             "the axis")
    p_mean, q_mean = p.mean(axis=0), q.mean(axis=0)
    h = (p - p_mean).T @ (q - q_mean)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    rotation = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    translation = q_mean - rotation @ p_mean
    residuals = np.linalg.norm(p @ rotation.T + translation - q, axis=1)
    return RigidFit(rotation, translation, _rms(residuals), residuals)


def fit_yaw(design: FloatArray, captured: FloatArray) -> SceneFit:
    """The least-squares yaw-about-z and offset fit (module docstring) [rad, m]."""
    p = np.asarray(design, dtype=np.float64)
    q = np.asarray(captured, dtype=np.float64)
    p_mean, q_mean = p.mean(axis=0), q.mean(axis=0)
    pc, qc = p[:, :2] - p_mean[:2], q[:, :2] - q_mean[:2]
    cross = float(np.sum(pc[:, 0] * qc[:, 1] - pc[:, 1] * qc[:, 0]))
    dot = float(np.sum(pc * qc))
    yaw = math.atan2(cross, dot)
    c, s = math.cos(yaw), math.sin(yaw)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    origin = q_mean - rz @ p_mean
    origin[2] = float(np.mean(q[:, 2] - p[:, 2]))
    residuals = np.linalg.norm(p @ rz.T + origin - q, axis=1)
    return SceneFit(yaw, origin, _rms(residuals), residuals)


def register_points(names: Sequence[str], design: FloatArray,
                    captured: FloatArray) -> Registration:
    """Fit, then refuse what a scene cannot hold (module docstring).

    Raises:
        InputError: too few or collinear points, z down, tilt over ``TILT_MAX_DEG``, a
            residual over ``RESIDUAL_MAX_M``.
    """
    rigid = kabsch(design, captured)
    scene = fit_yaw(design, captured)
    registration = Registration(tuple(names), np.asarray(design, dtype=np.float64),
                                np.asarray(captured, dtype=np.float64), rigid, scene)
    if rigid.rotation[2, 2] <= 0.0:
        raise InputError(f"the fitted phantom frame's z points down (tilt "
                         f"{rigid.tilt_deg:.1f} deg): the marks were touched in mirrored "
                         "order (C is the upper arc's vertex, left of A->B seen from above)")
    if rigid.tilt_deg > TILT_MAX_DEG:
        raise InputError(f"the phantom's surface is tilted {rigid.tilt_deg:.2f} deg from "
                         f"level (over {TILT_MAX_DEG:g} deg; a scene turns it about z only): "
                         "level the phantom, or touch marks farther from the axis")
    for what, fit_rms, residuals in (("rigid fit", rigid.residual_rms, rigid.residuals),
                                     ("level scene", scene.residual_rms, scene.residuals)):
        if fit_rms > RESIDUAL_MAX_M:
            k = int(np.argmax(residuals))
            raise InputError(f"registration residual {fit_rms * 1e3:.2f} mm RMS ({what}) is "
                             f"over {RESIDUAL_MAX_M * 1e3:g} mm; worst mark {names[k]} "
                             f"{residuals[k] * 1e3:.2f} mm: touch the marks again")
    return registration

"""Reach of the Panda + scalpel: margins along a joint path, why a pose is unreachable, placement.

Three margins, evaluated on a joint configuration q (7,) [rad]:

* **Joint-limit margin** m_q = min_j min(q_j - q_min,j, q_max,j - q_j) [rad]: how far the
  closest joint is from a Franka position limit (the IK keeps 0.05 rad).
* **Reach margin** m_r = d_max - d(q4) [m], d the distance from the shoulder (joint 2's
  origin, on the axes of joints 1-3) to the wrist (joint 6's origin). Joint 3 turns the
  forearm about the upper arm's axis through the shoulder, so d depends on q4 alone: with
  r1 = |shoulder -> elbow| (0.316 m along the upper arm, 0.0825 m across), r2 = |elbow ->
  wrist| (0.384 m, -0.0825 m) and q4* the elbow angle that lines the two up,

      d(q4)² = r1² + r2² + 2 r1 r2 cos(q4 - q4*),   d_max = r1 + r2,
      ∂d/∂q4 = -r1 r2 sin(q4 - q4*) / d.

  For the Panda r1 = 0.3266 m, r2 = 0.3928 m, d_max = 0.7194 m and q4* = -0.467 rad
  (inside the joint's range): m_r ≈ (r1 r2 / 2 d_max)(q4 - q4*)² = 0.089 m/rad² · Δq4²,
  so 2 mm of reach margin is 0.15 rad of elbow bend. At m_r = 0 the arm is fully
  stretched and the elbow singular.
* **Manipulability** σ_min: the smallest singular value of the 6×7 blade Jacobian in
  world-aligned axes with its rotation rows scaled by ``ROTATION_LENGTH`` L = 0.1 m,
  J_s = [J_v; L J_ω] [m/rad] (a rotation of 1 rad weighs as 0.1 m of tip travel, as in
  the ``robots/scene.toml`` survey: 0.048 m at the default placement).

:func:`diagnose_unreachable` names the cause of an IK divergence from these, in this
order: a joint at its position limit (m_q < ``JOINT_LIMIT_WITHIN_RAD``), the arm fully
extended (m_r < ``FULL_EXTENSION_MARGIN_M``), a singular configuration (σ_min <
``SINGULAR_SIGMA_M``), joint-velocity saturation (|qd_j| ≥ 98 % of the IK's velocity box:
the plan is too fast), else "target out of reach".

Placement (``robots/scene.toml`` and ``--scene FILE``): :func:`check_placement` refuses a
phantom through the robot's base (a vertical cylinder of ``BASE_RADIUS_M`` up to
``BASE_HEIGHT_M``) or beyond the Panda's reach, and :func:`solve_home` finds a home
configuration for a placement that gives none (:func:`static_ik`, a damped
least-squares solver with a posture task in the null space and the joint limits).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from cutctl.errors import ConfigError
from cutctl.robot.config import load_scene_config
from cutctl.robot.limits import PANDA_JOINT_LIMITS, JointLimits
from cutctl.robot.panda import PandaModel, load_panda_model
from cutctl.robot.thresholds import (
    FULL_EXTENSION_MARGIN_M,
    JOINT_LIMIT_WITHIN_RAD,
    SINGULAR_SIGMA_M,
)
from cutctl.spatial import FloatArray, euler_to_matrix
from cutctl.stats import median, unique_sorted

if TYPE_CHECKING:
    from cutctl.robot.config import SceneConfig

ROTATION_LENGTH = 0.1  # [m] weight of the Jacobian's rotation rows
VELOCITY_SATURATION = 0.98  # [-] fraction of the velocity box at which a joint saturates
SHOULDER_JOINT = 2  # Pinocchio joint index whose origin is the shoulder
ELBOW_JOINT = 4
WRIST_JOINT = 6
BASE_RADIUS_M = 0.15  # [m] the base (link0, link1) as a vertical cylinder about z ...
BASE_HEIGHT_M = 0.40  # [m] ... from the floor (z = 0) up to this height
HOME_HEIGHT_M = 0.08  # [m] home: blade this far above the entry apex ...
HOME_APEX_X_M = -0.0225  # [m] ... A = (-22.5, 0) mm of the nominal excision ...
HOME_PITCH_RAD = float(np.radians(-40.0))  # [rad] ... at the nominal insertion pitch

CAUSES = ("joint_limit", "fully_extended", "singular", "velocity_saturation", "out_of_reach")


@dataclass(frozen=True)
class ElbowGeometry:
    """The shoulder-elbow-wrist triangle of the arm (see the module docstring).

    Attributes:
        upper: r1, shoulder to elbow (joint 2 to joint 4 origins) [m].
        fore: r2, elbow to wrist (joint 4 to joint 6 origins) [m].
        q4_extended: q4*, the elbow angle of full extension [rad].
        wrist_to_tip: Largest distance from the wrist to the blade tip over q7 [m].
        shoulder: (3,) shoulder position in the world (base) frame [m].
    """

    upper: float
    fore: float
    q4_extended: float
    wrist_to_tip: float
    shoulder: FloatArray

    @property
    def max_distance(self) -> float:
        """d_max = r1 + r2 [m]."""
        return self.upper + self.fore

    @property
    def max_reach(self) -> float:
        """Farthest the blade tip can be from the shoulder [m]."""
        return self.max_distance + self.wrist_to_tip

    def distance(self, q4: FloatArray | float) -> FloatArray:
        """d(q4), shoulder-wrist distance [m] (vectorised)."""
        r1, r2 = self.upper, self.fore
        value = r1 * r1 + r2 * r2 + 2.0 * r1 * r2 * np.cos(np.asarray(q4) - self.q4_extended)
        return np.asarray(np.sqrt(np.maximum(value, 0.0)))

    def distance_derivative(self, q4: FloatArray | float) -> FloatArray:
        """∂d/∂q4 [m/rad]."""
        delta = np.asarray(q4) - self.q4_extended
        return np.asarray(-self.upper * self.fore * np.sin(delta) / self.distance(q4))

    def reach_margin(self, q: FloatArray) -> FloatArray:
        """m_r = d_max - d(q4) [m] for configurations ``q`` (..., 7)."""
        return np.asarray(self.max_distance - self.distance(np.asarray(q)[..., 3]))


_GEOMETRY: dict[int, ElbowGeometry] = {}


def elbow_geometry(panda: PandaModel) -> ElbowGeometry:
    """The arm's :class:`ElbowGeometry`, from the model's kinematics (cached per model)."""
    key = id(panda.model)
    if key in _GEOMETRY:
        return _GEOMETRY[key]
    model = panda.model
    data = model.createData()

    def origins(q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        pin.framesForwardKinematics(model, data, q)
        return (data.oMi[SHOULDER_JOINT].translation.copy(),
                data.oMi[ELBOW_JOINT].translation.copy(),
                data.oMi[WRIST_JOINT].translation.copy(),
                data.oMf[panda.blade_frame_id].translation.copy())

    q = np.zeros(7)
    shoulder, elbow, wrist, _ = origins(q)
    r1 = float(np.linalg.norm(elbow - shoulder))
    r2 = float(np.linalg.norm(wrist - elbow))
    # cos(q4 - q4*) at q4 = 0 and at q4 = -pi/2 give cos q4* and -sin q4*.
    cosines = []
    for q4 in (0.0, -0.5 * np.pi):
        q[3] = q4
        s, _, w, _ = origins(q)
        d = float(np.linalg.norm(w - s))
        cosines.append((d * d - r1 * r1 - r2 * r2) / (2.0 * r1 * r2))
    q4_extended = float(np.arctan2(-cosines[1], cosines[0]))
    tip_distances = []
    for q7 in np.linspace(-np.pi, np.pi, 73):
        q = np.zeros(7)
        q[6] = q7
        _, _, w, tip = origins(q)
        tip_distances.append(float(np.linalg.norm(tip - w)))
    geometry = ElbowGeometry(r1, r2, q4_extended, max(tip_distances), shoulder)
    _GEOMETRY[key] = geometry
    return geometry


def blade_jacobian(panda: PandaModel, q: FloatArray, data: pin.Data | None = None,
                   rotation_length: float = ROTATION_LENGTH) -> FloatArray:
    """J_s = [J_v; L J_ω] (6, 7) of the blade frame, world-aligned axes [m/rad].

    J_v maps qd to the tip velocity [m/s], J_ω to the blade's angular velocity [rad/s],
    both in world axes (Pinocchio ``LOCAL_WORLD_ALIGNED``).
    """
    data = data or panda.model.createData()
    jac = pin.computeFrameJacobian(panda.model, data, np.asarray(q, dtype=np.float64),
                                   panda.blade_frame_id, pin.LOCAL_WORLD_ALIGNED).copy()
    jac[3:] *= rotation_length
    return np.asarray(jac)


def manipulability(panda: PandaModel, q: FloatArray, data: pin.Data | None = None
                   ) -> FloatArray:
    """σ_min of J_s [m/rad] for configurations ``q`` (M, 7) (or one (7,))."""
    q = np.asarray(q, dtype=np.float64)
    single = q.ndim == 1
    qs = q[None, :] if single else q
    data = data or panda.model.createData()
    jacobians = np.stack([blade_jacobian(panda, qk, data) for qk in qs])
    sigma = np.linalg.svd(jacobians, compute_uv=False)[:, -1]
    return np.asarray(sigma[0] if single else sigma)


def joint_limit_margins(q: FloatArray, limits: JointLimits = PANDA_JOINT_LIMITS
                        ) -> tuple[FloatArray, FloatArray]:
    """m_q [rad] and the (1-based) joint that sets it, for configurations ``q`` (M, 7)."""
    q = np.atleast_2d(np.asarray(q, dtype=np.float64))
    per_joint = np.minimum(q - limits.q_min, limits.q_max - q)
    joint = np.argmin(per_joint, axis=1)
    return per_joint[np.arange(len(q)), joint], joint + 1


def combined_margin(joint_margin: FloatArray | float, reach_margin: FloatArray | float,
                    sigma_min: FloatArray | float) -> FloatArray:
    """min(m_q / 0.12 rad, m_r / 2 mm, σ_min / 0.01 m): 1 = at a diagnosis threshold.

    The three margins in units of the threshold at which :func:`diagnose_unreachable`
    blames each one; the placement search maximises its minimum over the path.
    """
    return np.asarray(np.minimum(np.minimum(
        np.asarray(joint_margin) / JOINT_LIMIT_WITHIN_RAD,
        np.asarray(reach_margin) / FULL_EXTENSION_MARGIN_M),
        np.asarray(sigma_min) / SINGULAR_SIGMA_M))


@dataclass(frozen=True)
class MarginProfile:
    """The three margins along a joint path, every ``stride``-th sample.

    Attributes:
        t: (K,) times [s].
        sigma_min: (K,) manipulability σ_min of J_s [m/rad].
        reach_margin: (K,) m_r [m].
        joint_margin: (K,) m_q [rad].
        joint: (K,) the joint (1..7) closest to a limit.
        stride: Samples between evaluations.
    """

    t: FloatArray
    sigma_min: FloatArray
    reach_margin: FloatArray
    joint_margin: FloatArray
    joint: FloatArray
    stride: int

    @property
    def combined(self) -> FloatArray:
        """(K,) :func:`combined_margin` along the path."""
        return combined_margin(self.joint_margin, self.reach_margin, self.sigma_min)

    def resampled(self, t: FloatArray) -> dict[str, FloatArray]:
        """The margins linearly interpolated at times ``t`` (the log's 1 kHz samples)."""
        return {"sigma_min": np.interp(t, self.t, self.sigma_min),
                "reach_margin": np.interp(t, self.t, self.reach_margin),
                "joint_limit_margin": np.interp(t, self.t, self.joint_margin)}

    def summary(self) -> dict[str, Any]:
        """The ``margins`` block of report.json: minimum of each margin and where."""
        if len(self.t) == 0:
            return {}
        ks, kr, kq, kc = (int(np.argmin(v)) for v in (self.sigma_min, self.reach_margin,
                                                       self.joint_margin, self.combined))
        return {
            "manipulability_sigma_min_m": {
                "min": float(self.sigma_min[ks]), "time_s": float(self.t[ks]),
                "median": median(self.sigma_min), "threshold": SINGULAR_SIGMA_M,
                "rotation_length_m": ROTATION_LENGTH},
            "reach_margin_mm": {
                "min": float(self.reach_margin[kr] * 1e3), "time_s": float(self.t[kr]),
                "median": median(self.reach_margin) * 1e3,
                "threshold": FULL_EXTENSION_MARGIN_M * 1e3},
            "joint_limit_margin_rad": {
                "min": float(self.joint_margin[kq]), "time_s": float(self.t[kq]),
                "joint": int(self.joint[kq]), "median": median(self.joint_margin),
                "threshold": JOINT_LIMIT_WITHIN_RAD},
            "combined": {"min": float(self.combined[kc]), "time_s": float(self.t[kc]),
                         "definition": "min(joint/0.12 rad, reach/2 mm, sigma_min/0.01 m)"},
            "stride_s": float(self.t[1] - self.t[0]) if len(self.t) > 1 else 0.0,
        }


def margin_profile(panda: PandaModel, t: FloatArray, q: FloatArray, stride: int = 10
                   ) -> MarginProfile:
    """The margins of the joint path ``q`` (M, 7) at times ``t`` (M,), every ``stride``."""
    index = unique_sorted(np.r_[np.arange(0, len(t), max(stride, 1)), len(t) - 1]
                          ).astype(np.intp)
    qs = np.asarray(q)[index]
    geometry = elbow_geometry(panda)
    joint_margin, joint = joint_limit_margins(qs, panda.limits)
    return MarginProfile(t=np.asarray(t)[index], sigma_min=manipulability(panda, qs),
                         reach_margin=geometry.reach_margin(qs), joint_margin=joint_margin,
                         joint=joint.astype(np.float64), stride=stride)


@dataclass(frozen=True)
class Diagnosis:
    """Why the blade could not follow its target.

    Attributes:
        cause: One of ``CAUSES``.
        time_s: When the margin that names the cause was smallest [s].
        margin: That margin (unit in ``margin_unit``).
        margin_unit: "rad", "mm", "m/rad" or "fraction of qd_max".
        threshold: The threshold it crossed (same unit).
        joint: The joint concerned (1..7), if any.
        message: One human-readable clause.
        since_s: Start of the approach: the last stretch before the failure in which this
            margin stayed under twice its threshold (``APPROACH_FACTOR``) [s]; what
            broke a limit from then on is a consequence of the cause.
    """

    cause: str
    time_s: float
    margin: float
    margin_unit: str
    threshold: float
    joint: int | None
    message: str
    since_s: float | None = None

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict (the report's ``diagnosis``)."""
        return {"cause": self.cause, "time_s": self.time_s, "margin": self.margin,
                "margin_unit": self.margin_unit, "threshold": self.threshold,
                "joint": self.joint, "message": self.message, "since_s": self.since_s}


APPROACH_FACTOR = 2.0  # [-] the approach to a cause: its margin under this x its threshold
APPROACH_LOOKBACK = 2000  # samples searched back for the start of the approach
APPROACH_STRIDE = 5  # samples between evaluations of the approach


def _approach_start(panda: PandaModel, t: FloatArray, q: FloatArray, qd: FloatArray,
                    stop: int, cause: str, joint: int | None, velocity_scale: float) -> float:
    """Start [s] of the last stretch up to ``stop`` with the cause's margin < 2 x threshold."""
    index = np.arange(stop, max(-1, stop - APPROACH_LOOKBACK), -APPROACH_STRIDE)[::-1]
    qs = np.asarray(q)[index]
    if cause == "joint_limit" and joint is not None:
        lim = panda.limits
        margin = np.minimum(qs[:, joint - 1] - lim.q_min[joint - 1],
                            lim.q_max[joint - 1] - qs[:, joint - 1])
        near = margin < APPROACH_FACTOR * JOINT_LIMIT_WITHIN_RAD
    elif cause == "fully_extended":
        near = elbow_geometry(panda).reach_margin(qs) < APPROACH_FACTOR * FULL_EXTENSION_MARGIN_M
    elif cause == "singular":
        near = manipulability(panda, qs) < APPROACH_FACTOR * SINGULAR_SIGMA_M
    elif cause == "velocity_saturation":
        speed = np.abs(np.asarray(qd)[index]) / (velocity_scale * panda.limits.qd_max)
        near = speed.max(axis=1) >= 0.5 * VELOCITY_SATURATION
    else:
        return float(t[stop])
    far = np.flatnonzero(~near)
    first = int(far[-1]) + 1 if far.size else 0
    return float(t[index[min(first, len(index) - 1)]])


def diagnose_unreachable(panda: PandaModel, t: FloatArray, q: FloatArray, qd: FloatArray,
                         start: int, stop: int, velocity_scale: float = 1.0,
                         max_evaluations: int = 200) -> Diagnosis:
    """Name the cause of an IK divergence over the samples ``start..stop`` (inclusive).

    Args:
        panda: The model (limits, kinematics).
        t: (M,) times [s].
        q: (M, 7) joint reference [rad].
        qd: (M, 7) joint velocity reference [rad/s].
        start: First sample of the divergence (the IK error leaving its usual level).
        stop: Sample where the error crossed the tolerance.
        velocity_scale: The IK's velocity box as a fraction of qd_max.
        max_evaluations: Jacobians evaluated at most (evenly spread over the window).

    Returns:
        The first cause that holds, in the order of the module docstring, with the start
        of the approach to it (``since_s``).
    """
    found = _first_cause(panda, t, q, qd, start, stop, velocity_scale, max_evaluations)
    since = _approach_start(panda, t, q, qd, min(stop, len(t) - 1), found.cause, found.joint,
                            velocity_scale)
    return replace(found, since_s=since)


def _first_cause(panda: PandaModel, t: FloatArray, q: FloatArray, qd: FloatArray,
                 start: int, stop: int, velocity_scale: float, max_evaluations: int
                 ) -> Diagnosis:
    start, stop = max(0, min(start, stop)), min(stop, len(t) - 1)
    index = unique_sorted(np.linspace(start, stop, min(stop - start + 1, max_evaluations)
                                      ).round().astype(int)).astype(np.intp)
    qs = np.asarray(q)[index]
    limits = panda.limits
    joint_margin, joint = joint_limit_margins(qs, limits)
    k = int(np.argmin(joint_margin))
    if joint_margin[k] < JOINT_LIMIT_WITHIN_RAD:
        j = int(joint[k])
        qk = qs[k]
        near = np.flatnonzero(np.minimum(qk - limits.q_min, limits.q_max - qk)
                              < JOINT_LIMIT_WITHIN_RAD) + 1
        side = "upper" if limits.q_max[j - 1] - qk[j - 1] < qk[j - 1] - limits.q_min[j - 1] \
            else "lower"
        bound = limits.q_max[j - 1] if side == "upper" else limits.q_min[j - 1]
        return Diagnosis("joint_limit", float(t[index[k]]), float(joint_margin[k]), "rad",
                         JOINT_LIMIT_WITHIN_RAD, j,
                         f"joint(s) {', '.join(map(str, near))} at their limits (joint {j} "
                         f"{joint_margin[k]:.3f} rad from its {side} limit {bound:.3f} rad "
                         f"at t = {t[index[k]]:.3f} s)")
    geometry = elbow_geometry(panda)
    reach = geometry.reach_margin(qs)
    k = int(np.argmin(reach))
    if reach[k] < FULL_EXTENSION_MARGIN_M:
        return Diagnosis("fully_extended", float(t[index[k]]), float(reach[k] * 1e3), "mm",
                         FULL_EXTENSION_MARGIN_M * 1e3, 4,
                         f"arm fully extended: shoulder-wrist distance "
                         f"{geometry.distance(qs[k, 3]):.4f} m, {reach[k] * 1e3:.2f} mm short "
                         f"of its maximum {geometry.max_distance:.4f} m (joint 4 at "
                         f"{qs[k, 3]:.3f} rad, straight at {geometry.q4_extended:.3f} rad) "
                         f"at t = {t[index[k]]:.3f} s")
    sigma = manipulability(panda, qs)
    k = int(np.argmin(sigma))
    if sigma[k] < SINGULAR_SIGMA_M:
        return Diagnosis("singular", float(t[index[k]]), float(sigma[k]), "m/rad",
                         SINGULAR_SIGMA_M, None,
                         f"singular configuration: smallest singular value of the blade "
                         f"Jacobian {sigma[k]:.4f} m/rad (below {SINGULAR_SIGMA_M} m/rad) at "
                         f"t = {t[index[k]]:.3f} s")
    speed = np.abs(np.asarray(qd)[index]) / (velocity_scale * limits.qd_max)
    flat = int(np.argmax(speed))
    k, j = flat // speed.shape[1], flat % speed.shape[1]
    if speed[k, j] >= VELOCITY_SATURATION:
        return Diagnosis("velocity_saturation", float(t[index[k]]), float(speed[k, j]),
                         "fraction of qd_max", VELOCITY_SATURATION, int(j) + 1,
                         f"joint {j + 1} at its velocity limit ({speed[k, j] * 100:.0f} % of "
                         f"{velocity_scale * limits.qd_max[j]:.2f} rad/s) at t = "
                         f"{t[index[k]]:.3f} s: the plan is too fast for the arm here")
    k = len(index) - 1
    return Diagnosis("out_of_reach", float(t[index[k]]), float(reach[k] * 1e3), "mm",
                     FULL_EXTENSION_MARGIN_M * 1e3, None,
                     f"target out of reach (no single cause: joint-limit margin "
                     f"{joint_margin[k]:.3f} rad, reach margin {reach[k] * 1e3:.1f} mm, "
                     f"sigma_min {sigma[k]:.4f} m/rad at t = {t[index[k]]:.3f} s)")


@dataclass(frozen=True)
class StaticIKResult:
    """Outcome of :func:`static_ik`.

    Attributes:
        q: (7,) final configuration [rad].
        position_error: Tip distance to the goal [m].
        orientation_error: Angle of the rotation error [rad].
        iterations: Iterations used.
    """

    q: FloatArray
    position_error: float
    orientation_error: float
    iterations: int

    def reached(self, position_tolerance: float = 1e-4,
                orientation_tolerance: float = float(np.radians(0.1))) -> bool:
        """True when both errors are within the tolerances [m], [rad]."""
        return (self.position_error <= position_tolerance
                and self.orientation_error <= orientation_tolerance)


def static_ik(panda: PandaModel, position: FloatArray, rotation: FloatArray, q0: FloatArray,
              posture: FloatArray | None = None, max_iterations: int = 100,
              position_tolerance: float = 1e-6, orientation_tolerance: float = 1e-5,
              joint_margin: float = 0.05, max_step: float = 0.2,
              data: pin.Data | None = None) -> StaticIKResult:
    """Blade pose -> configuration by damped least squares with the joint limits.

    Each iteration, with e = [p* - p; L log3(R* Rᵀ)] (world, [m]) and J_s (6, 7)::

        Δq = J_sᵀ (J_s J_sᵀ + λ I)⁻¹ e + (I - J_s⁺ J_s) 0.1 (q_posture - q),
        λ = 1e-6 + 1e-3 ‖e‖² / L²                      (Levenberg-Marquardt)

    scaled so that max |Δq_j| ≤ ``max_step``, then q is clipped into the ranges shrunk by
    ``joint_margin``.

    Args:
        panda: The model.
        position: (3,) goal blade tip [m], world.
        rotation: (3, 3) goal blade orientation, world.
        q0: (7,) start [rad].
        posture: (7,) configuration the null space is drawn to (default: ``q0``).
        max_iterations: Iteration budget.
        position_tolerance: Stop when the position error is below this [m] ...
        orientation_tolerance: ... and the orientation error below this [rad].
        joint_margin: Margin kept from each limit [rad].
        max_step: Largest joint step per iteration [rad].
        data: Pinocchio data to reuse.
    """
    model = panda.model
    data = data or model.createData()
    limits = panda.limits
    low, high = limits.q_min + joint_margin, limits.q_max - joint_margin
    q = np.clip(np.asarray(q0, dtype=np.float64).copy(), low, high)
    target_posture = q.copy() if posture is None else np.asarray(posture, dtype=np.float64)
    goal_p = np.asarray(position, dtype=np.float64)
    goal_r = np.asarray(rotation, dtype=np.float64)
    frame = panda.blade_frame_id
    error = np.zeros(6)
    iteration = 0
    for iteration in range(1, max_iterations + 1):  # noqa: B007 (reported)
        pin.framesForwardKinematics(model, data, q)
        pose = data.oMf[frame]
        error[:3] = goal_p - pose.translation
        error[3:] = pin.log3(goal_r @ pose.rotation.T)
        if (np.linalg.norm(error[:3]) < position_tolerance
                and np.linalg.norm(error[3:]) < orientation_tolerance):
            break
        jac = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)
        jac[3:] *= ROTATION_LENGTH
        scaled = error.copy()
        scaled[3:] *= ROTATION_LENGTH
        damping = 1e-6 + 1e-3 * float(scaled @ scaled) / ROTATION_LENGTH**2
        jjt = jac @ jac.T + damping * np.eye(6)
        step = jac.T @ np.linalg.solve(jjt, scaled)
        pinv = jac.T @ np.linalg.inv(jac @ jac.T + 1e-9 * np.eye(6))
        step += (np.eye(7) - pinv @ jac) @ (0.1 * (target_posture - q))
        largest = float(np.abs(step).max())
        if largest > max_step:
            step *= max_step / largest
        q = np.clip(q + step, low, high)
    pin.framesForwardKinematics(model, data, q)
    pose = data.oMf[frame]
    return StaticIKResult(q, float(np.linalg.norm(goal_p - pose.translation)),
                          float(np.linalg.norm(pin.log3(goal_r @ pose.rotation.T))), iteration)


def home_target(config: SceneConfig) -> tuple[FloatArray, FloatArray]:
    """World pose of the home blade: 80 mm above apex A at pitch -40°, phantom yaw 0."""
    position = config.transform_phantom_to_world(np.array([HOME_APEX_X_M, 0.0,
                                                           HOME_HEIGHT_M]))
    rotation = config.rotate_phantom_to_world(euler_to_matrix(0.0, HOME_PITCH_RAD, 0.0))
    return np.asarray(position), np.asarray(rotation)


def solve_home(panda: PandaModel, config: SceneConfig, seeds: FloatArray | None = None
               ) -> FloatArray:
    """A home configuration [rad] for ``config``'s placement (see :func:`home_target`).

    Static IK from the shipped home (the posture it keeps), then from its yaw-turned
    variants (joint 1 towards the phantom); the first that reaches the pose to 0.1 mm and
    0.1° wins.

    Raises:
        ConfigError: no start reaches the home pose (naming the scene file).
    """
    from cutctl.robot.config import load_scene_config

    position, rotation = home_target(config)
    default_home = load_scene_config().q_home
    starts = [default_home]
    heading = float(np.arctan2(position[1], position[0]))
    turned = default_home.copy()
    turned[0] = heading
    turned[6] = default_home[6] + config.phantom_yaw - heading
    starts.append(np.clip(turned, panda.limits.q_min + 0.05, panda.limits.q_max - 0.05))
    if seeds is not None:
        starts.extend(np.atleast_2d(seeds))
    best: StaticIKResult | None = None
    for start in starts:
        result = static_ik(panda, position, rotation, start, posture=start, max_iterations=300)
        if result.reached():
            return result.q
        if best is None or result.position_error < best.position_error:
            best = result
    assert best is not None
    off_mm, off_deg = best.position_error * 1e3, float(np.degrees(best.orientation_error))
    raise ConfigError(f"config {config.source or 'scene'}: no home configuration reaches the "
                      f"blade pose 80 mm above the phantom's apex A (best {off_mm:.1f} mm, "
                      f"{off_deg:.1f} deg away): the phantom is out of the Panda's reach; "
                      "give [home] q or move it")


def check_placement(panda: PandaModel, config: SceneConfig) -> None:
    """Refuse a phantom that goes through the robot's base or lies beyond its reach.

    The base is the vertical cylinder of radius ``BASE_RADIUS_M`` about the world z axis
    from z = 0 to ``BASE_HEIGHT_M``; the phantom the yawed box under its top face. Reach:
    the top-face centre must be within ``max_reach`` of the shoulder.

    Raises:
        ConfigError: naming the scene file, the key and the distances.
    """
    source = config.source or "scene"
    length, width, thickness = config.phantom_size
    top = config.phantom_position
    centre_from_base = config.rotate_world_to_phantom(-np.r_[top[:2], 0.0])[:2]
    outside = np.maximum(np.abs(centre_from_base) - 0.5 * np.array([length, width]), 0.0)
    gap = float(np.linalg.norm(outside))  # [m] horizontal distance from the base axis
    overlaps_height = top[2] - thickness < BASE_HEIGHT_M and top[2] > 0.0
    if overlaps_height and gap < BASE_RADIUS_M:
        raise ConfigError(
            f"config {source}: key 'phantom.position' puts the phantom through the robot's "
            f"base (its nearest edge {gap * 1e3:.0f} mm from the base axis, the base is "
            f"{BASE_RADIUS_M * 1e3:.0f} mm in radius up to z = {BASE_HEIGHT_M:.2f} m)")
    geometry = elbow_geometry(panda)
    distance = float(np.linalg.norm(top - geometry.shoulder))
    if distance > geometry.max_reach:
        raise ConfigError(
            f"config {source}: key 'phantom.position' puts the phantom {distance:.3f} m from "
            f"the shoulder, beyond the Panda's reach with this scalpel "
            f"({geometry.max_reach:.3f} m)")


def load_panda_in_scene(scene_file: str | Path | None = None) -> PandaModel:
    """The Pinocchio model placed by a scene file (``robots/scene.toml`` format).

    Args:
        scene_file: Scene TOML; None: ``robots/scene.toml`` (the cached default model).
            The placement is checked (base, reach) and a home is solved when the file
            gives none.

    Raises:
        ConfigError: the scene file is malformed or its placement impossible.
    """
    base = load_panda_model()
    if scene_file is None:
        return base
    return base.with_scene(resolve_scene_config(base, load_scene_config(scene_file)))


def resolve_scene_config(panda: PandaModel, config: SceneConfig) -> SceneConfig:
    """Check the placement and solve the home when the file gave none."""
    check_placement(panda, config)
    if config.home_solved or not np.all(np.isfinite(config.q_home)):
        return config.with_home(solve_home(panda, config), solved=True)
    return config

"""Where the phantom should stand: a search over placements (x, y, yaw) on the table.

A placement is the phantom frame's origin o = (x, y, z) (z, the phantom's size and the
table stay those of the base scene) and its yaw ψ about the world z axis. Its margin
is the smallest, over the path, of :func:`cutctl.robot.reach.combined_margin`:

    margin = min over t of min(m_q / 0.12 rad, m_r / 2 mm, σ_min / 0.01 m/rad)

(joint-limit, reach and manipulability margins in units of the thresholds at which a
refusal blames each; > 1 means all three clear of them along the path).

The search is in two stages, so that it is quick enough to use interactively:

1. **Screening** on a grid of candidates (``nx × ny`` positions in the region,
   ``nyaw`` yaws in the yaw range): the placement is checked (base, reach), its home
   solved by static IK, then static IK leads the blade through a handful of key poses
   of the trajectory in time order (evenly spaced samples and the extremes of x, y, z
   and of the blade's pitch and yaw), each from the previous solution, so that the
   arm follows one branch as the differential IK would. A candidate fails at the
   first key pose it cannot reach (0.1 mm, 0.1°); otherwise its screening margin is
   the minimum of the combined margin over the key configurations.
2. **Full check** of the best screened candidates, best first: the whole plan + IK +
   pre-motion checks of ``cutctl check``. Its margins are over every 10 ms of the
   path; the best accepted candidate wins. At most ``max_checks`` are checked.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from cutctl.errors import ConfigError, InputError
from cutctl.robot.reach import (
    combined_margin,
    elbow_geometry,
    joint_limit_margins,
    manipulability,
    resolve_scene_config,
    static_ik,
)
from cutctl.spatial import FloatArray, quaternion_to_euler, quaternion_to_matrix
from cutctl.stats import unique_sorted

if TYPE_CHECKING:
    from cutctl.execute.pipeline import ExecuteOptions
    from cutctl.robot.config import SceneConfig
    from cutctl.robot.panda import PandaModel
    from cutctl.trajectory import Trajectory

DEFAULT_REGION = ((0.35, 0.70), (-0.30, 0.30))  # [m] x and y ranges of the origin
DEFAULT_YAW_RANGE = (-60.0, 60.0)  # [deg]
KEY_POSE_COUNT = 8  # evenly spaced key poses (the extremes come on top)


@dataclass(frozen=True)
class PlacementSearch:
    """Where and how finely to search.

    Attributes:
        region: ((x0, x1), (y0, y1)) of the phantom origin [m], world frame.
        yaw_range: (a0, a1) of the phantom's yaw [deg].
        grid: (nx, ny, nyaw) candidates along each.
        max_checks: Full checks at most (stage 2).
        report_count: Placements reported (best first).
    """

    region: tuple[tuple[float, float], tuple[float, float]] = DEFAULT_REGION
    yaw_range: tuple[float, float] = DEFAULT_YAW_RANGE
    grid: tuple[int, int, int] = (7, 5, 5)
    max_checks: int = 3
    report_count: int = 5

    def __post_init__(self) -> None:
        (x0, x1), (y0, y1) = self.region
        a0, a1 = self.yaw_range
        if not (x0 <= x1 and y0 <= y1 and a0 <= a1):
            raise InputError("placement search: each range must be given as LOW:HIGH")
        if abs(a0) > 180.0 or abs(a1) > 180.0:
            raise InputError("placement search: the yaw range must lie in [-180, 180] deg")
        if min(self.grid) < 1 or self.max_checks < 1 or self.report_count < 1:
            raise InputError("placement search: grid sizes and counts must be >= 1")

    def candidates(self) -> list[tuple[float, float, float]]:
        """(x [m], y [m], yaw [rad]) of the grid."""
        (x0, x1), (y0, y1) = self.region
        a0, a1 = self.yaw_range
        nx, ny, nyaw = self.grid
        xs = np.linspace(x0, x1, nx) if nx > 1 else np.array([0.5 * (x0 + x1)])
        ys = np.linspace(y0, y1, ny) if ny > 1 else np.array([0.5 * (y0 + y1)])
        yaws = np.radians(np.linspace(a0, a1, nyaw) if nyaw > 1 else [0.5 * (a0 + a1)])
        return [(float(x), float(y), float(a)) for x in xs for y in ys for a in yaws]


@dataclass
class Candidate:
    """One placement and what the search found for it.

    Attributes:
        x, y: Phantom origin [m] (world).
        yaw: Phantom yaw [rad].
        config: The scene (home solved) when the placement is valid.
        screening_margin: Combined margin over the key poses (None: failed).
        reason: Why it failed screening or the check.
        check_margin: Combined margin of the full check (None: not checked or refused).
        margins: The full check's ``margins`` report block.
        accepted: True when the full check accepted it.
    """

    x: float
    y: float
    yaw: float
    config: SceneConfig | None = None
    screening_margin: float | None = None
    reason: str | None = None
    check_margin: float | None = None
    margins: dict[str, Any] = field(default_factory=dict)
    accepted: bool = False

    def to_json(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {"x_m": self.x, "y_m": self.y, "yaw_deg": float(np.degrees(self.yaw)),
                "screening_margin": self.screening_margin, "check_margin": self.check_margin,
                "accepted": self.accepted, "reason": self.reason, "margins": self.margins}


@dataclass
class PlacementResult:
    """Outcome of :func:`search_placement`.

    Attributes:
        best: The winning candidate (None: no placement works).
        ranked: Checked candidates then the other screened ones, best first.
        evaluated: Candidates screened.
        screened_ok: Candidates that passed screening.
        screening_s: Wall time of stage 1 [s].
        checking_s: Wall time of stage 2 [s].
        checked: Candidates fully checked.
        failures: Candidates that failed screening, with their reasons.
    """

    best: Candidate | None
    ranked: list[Candidate]
    evaluated: int
    screened_ok: int
    screening_s: float
    checking_s: float
    checked: int = 0
    failures: list[Candidate] = field(default_factory=list)


def key_pose_indices(trajectory: Trajectory, count: int = KEY_POSE_COUNT) -> np.ndarray:
    """Samples of the trajectory to screen with: evenly spaced, plus the extremes.

    The extremes are those of the tip's x, y and z and of the blade's pitch and yaw
    (where a joint limit, the reach or a singularity is likeliest to bite). Time order.
    """
    n = len(trajectory.t)
    _, pitch, yaw = quaternion_to_euler(trajectory.quaternion)
    extremes = [int(f(v)) for v in (*trajectory.position.T, pitch, np.unwrap(yaw))
                for f in (np.argmin, np.argmax)]
    even = np.linspace(0, n - 1, count).round().astype(int)
    return unique_sorted(np.r_[even, extremes])


def screen_candidate(panda: PandaModel, base: SceneConfig, candidate: Candidate,
                     positions: FloatArray, rotations: FloatArray) -> Candidate:
    """Stage 1 for one candidate (see the module docstring); fills it in and returns it.

    Args:
        panda: The model (its scene is replaced by the candidate's).
        base: Base scene (phantom height, size, table).
        candidate: Placement to screen.
        positions: (K, 3) key blade positions, phantom frame [m].
        rotations: (K, 3, 3) key blade orientations, phantom frame.
    """
    origin = np.array([candidate.x, candidate.y, base.phantom_position[2]])
    config = replace(base, phantom_position=origin, phantom_yaw=candidate.yaw,
                     q_home=np.full(7, np.nan), home_solved=True,
                     source=f"candidate x={candidate.x:.3f} y={candidate.y:.3f} "
                            f"yaw={np.degrees(candidate.yaw):.1f}")
    try:
        config = resolve_scene_config(panda, config)
    except ConfigError as exc:
        candidate.reason = str(exc).split(": ", 1)[-1]  # without "config <source>: "
        return candidate
    candidate.config = config
    data = panda.model.createData()
    q = config.q_home
    world_positions = config.transform_phantom_to_world(positions)
    world_rotations = config.rotate_phantom_to_world(rotations)
    reached = [q]
    for k in range(len(positions)):
        result = static_ik(panda, world_positions[k], world_rotations[k], q,
                           posture=config.q_home, max_iterations=60, data=data)
        if not result.reached():
            candidate.reason = (f"key pose {k + 1}/{len(positions)} not reached "
                                f"({result.position_error * 1e3:.1f} mm, "
                                f"{np.degrees(result.orientation_error):.1f} deg off)")
            return candidate
        q = result.q
        reached.append(q)
    qs = np.asarray(reached)
    joint_margin, _ = joint_limit_margins(qs, panda.limits)
    margin = combined_margin(joint_margin, elbow_geometry(panda).reach_margin(qs),
                             manipulability(panda, qs, data))
    candidate.screening_margin = float(np.min(margin))
    return candidate


def search_placement(trajectory: Trajectory, panda: PandaModel, base: SceneConfig,
                     search: PlacementSearch | None = None,
                     options: ExecuteOptions | None = None) -> PlacementResult:
    """Find the placement with the largest margin for ``trajectory`` (module docstring).

    Args:
        trajectory: Blade trajectory in the phantom frame.
        panda: The model.
        base: Base scene (height, size and table of the phantom are kept).
        search: Region, yaw range and grid.
        options: Execution options of the full check (default: the defaults).
    """
    from cutctl.execute.pipeline import check_trajectory

    search = search or PlacementSearch()
    start = time.perf_counter()
    keys = key_pose_indices(trajectory)
    positions = trajectory.position[keys]
    rotations = quaternion_to_matrix(trajectory.quaternion[keys])
    candidates = [screen_candidate(panda, base, Candidate(x, y, yaw), positions, rotations)
                  for x, y, yaw in search.candidates()]
    screened = sorted((c for c in candidates if c.screening_margin is not None),
                      key=lambda c: -float(c.screening_margin or 0.0))
    screening_s = time.perf_counter() - start

    start = time.perf_counter()
    checked: list[Candidate] = []
    for candidate in screened[:search.max_checks]:
        assert candidate.config is not None
        placed = panda.with_scene(candidate.config)
        result = check_trajectory(trajectory, options, panda=placed)
        candidate.margins = result.report.get("margins", {})
        candidate.accepted = result.ok
        if result.ok:
            candidate.check_margin = float(candidate.margins["combined"]["min"])
        else:
            candidate.reason = str(result.report.get("error"))
        checked.append(candidate)
    checking_s = time.perf_counter() - start
    accepted = sorted((c for c in checked if c.accepted),
                      key=lambda c: -float(c.check_margin or 0.0))
    rest = [c for c in checked if not c.accepted] + screened[search.max_checks:]
    return PlacementResult(best=accepted[0] if accepted else None, ranked=accepted + rest,
                           evaluated=len(candidates), screened_ok=len(screened),
                           screening_s=screening_s, checking_s=checking_s,
                           checked=len(checked),
                           failures=[c for c in candidates if c.screening_margin is None])

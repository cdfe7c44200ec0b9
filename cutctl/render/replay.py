"""A run directory read for replay: joint angles, blade poses, force, phases, the HUD's labels.

Reads ``RUN_DIR/log.npz`` (DESIGN.md keys, 1 kHz) and, if present, ``report.json``
(``trajectory.rho`` / ``trajectory.seed`` for the HUD, ``scene`` for the phantom's
placement). A simulated or robot run has
``q`` (measured); a run refused after IK has only ``q_ref`` and ``pose_ik``, which are
replayed instead (no force, no tissue contact). Frames of a video are taken at the
log sample nearest to ``t_k = t_0 + k / fps``, k = 0 .. n - 1 with
n = max(1, round((t_end - t_0) · fps)): one frame per 1/fps of log time.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cutctl.errors import InputError
from cutctl.files import load_npz
from cutctl.phases import CUT, PHASE_NAMES
from cutctl.robot.config import SceneConfig, load_scene_config
from cutctl.skill.sections import true_runs
from cutctl.spatial import FloatArray


@dataclass(frozen=True)
class Replay:
    """What a replay needs from a run, sample by sample (M samples).

    Attributes:
        t: (M,) time [s].
        q: (M, 7) joint angles [rad] (measured, or the reference of a refused run).
        pose: (M, 7) blade pose in the phantom frame (position [m], quaternion wxyz).
        pose_cmd: (M, 7) commanded blade pose, or None.
        force: (M, 3) force at the mount in the blade frame [N], or None.
        in_tissue: (M,) bool, all False if the log has none.
        phase: (M,) int phase codes, or None.
        rho: Behaviour parameter of the trajectory, or None.
        seed: Its random seed, or None.
        measured: True if ``q`` is measured (a run), False if it is the reference.
        scene_config: The phantom placement of the run (None: ``robots/scene.toml``).
    """

    t: FloatArray
    q: FloatArray
    pose: FloatArray
    pose_cmd: FloatArray | None
    force: FloatArray | None
    in_tissue: NDArray[np.bool_]
    phase: NDArray[np.int64] | None
    rho: float | None
    seed: int | None
    measured: bool
    scene_config: SceneConfig | None = None

    @property
    def duration(self) -> float:
        """t_end - t_0 [s]."""
        return float(self.t[-1] - self.t[0])

    def frame_count(self, fps: float) -> int:
        """Frames of a video at ``fps`` [1/s]: max(1, round(duration · fps))."""
        return max(1, round(self.duration * fps))

    def frame_samples(self, fps: float) -> NDArray[np.int64]:
        """(n,) log index of each video frame (nearest sample to t_0 + k / fps)."""
        times = self.t[0] + np.arange(self.frame_count(fps)) / fps
        index = np.clip(np.searchsorted(self.t, times), 0, len(self.t) - 1)
        previous = np.clip(index - 1, 0, len(self.t) - 1)
        closer = np.abs(self.t[previous] - times) <= np.abs(self.t[index] - times)
        return np.where(closer, previous, index).astype(np.int64)

    def force_magnitude(self, index: int) -> float:
        """|force| at a sample [N] (0 without a force log)."""
        return 0.0 if self.force is None else float(np.linalg.norm(self.force[index]))

    def tracking_error_mm(self, index: int) -> float | None:
        """|commanded - reached| blade position at a sample [mm], if both are logged."""
        if self.pose_cmd is None:
            return None
        return float(np.linalg.norm(self.pose_cmd[index, :3] - self.pose[index, :3]) * 1e3)

    def phase_label(self, index: int) -> str:
        """Phase name at a sample; a cut is split into arc 1, transfer, arc 2, ..."""
        if self.phase is None:
            return "-"
        code = int(self.phase[index])
        label = PHASE_NAMES.get(code, str(code))
        if code != CUT:
            return label
        runs = true_runs(self.in_tissue)
        for number, (start, stop) in enumerate(runs, start=1):
            if start <= index < stop:
                return f"cut, arc {number}" if len(runs) > 1 else "cut"
        if runs and runs[0][0] < index < runs[-1][1]:
            return "cut, transfer"
        return label


def _array(log: Mapping[str, np.ndarray], key: str, shape_tail: tuple[int, ...], m: int,
           path: Path) -> FloatArray:
    value = np.asarray(log[key])
    if value.shape != (m, *shape_tail) or not np.issubdtype(value.dtype, np.number):
        raise InputError(f"{path}: key '{key}' has shape {value.shape}, expected "
                         f"{(m, *shape_tail)}")
    value = value.astype(np.float64)
    if not np.all(np.isfinite(value)):
        raise InputError(f"{path}: key '{key}' has non-finite values")
    return value


def load_replay(run_dir: Path) -> Replay:
    """Read a run directory for replay.

    Raises:
        InputError: No readable ``log.npz``, or it lacks ``t`` and ``q``/``q_ref`` or
            the blade pose, or a key has the wrong shape (named).
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise InputError(f"RUN_DIR {run_dir}: no such directory")
    path = run_dir / "log.npz"
    log = load_npz(path, what="log")
    try:
        report = json.loads((run_dir / "report.json").read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        report = {}
    return replay_from_log(log, report if isinstance(report, dict) else {}, path)


def replay_from_log(log: Mapping[str, np.ndarray], report: Mapping[str, Any],
                    path: Path | str = "log") -> Replay:
    """A replay of in-memory log arrays and report (``path`` names them in errors).

    Raises:
        InputError: As :func:`load_replay`.
    """
    path = Path(path)
    if "t" not in log:
        raise InputError(f"{path}: key 't' missing")
    t = np.asarray(log["t"], dtype=np.float64)
    if t.ndim != 1 or len(t) < 1 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise InputError(f"{path}: key 't' must be a finite, strictly increasing (M,) array")
    m = len(t)
    measured = "q" in log
    q_key = "q" if measured else "q_ref"
    if q_key not in log:
        raise InputError(f"{path}: neither 'q' nor 'q_ref' in the log: nothing to replay")
    pose_key = next((k for k in ("pose_sim", "pose_ik", "pose_cmd") if k in log), None)
    if pose_key is None:
        raise InputError(f"{path}: no blade pose ('pose_sim', 'pose_ik' or 'pose_cmd')")
    in_tissue = np.zeros(m, dtype=bool)
    if "in_tissue" in log:
        if np.asarray(log["in_tissue"]).shape != (m,):
            raise InputError(f"{path}: key 'in_tissue' has shape "
                             f"{np.asarray(log['in_tissue']).shape}, expected ({m},)")
        in_tissue = np.asarray(log["in_tissue"], dtype=bool)
    phase = None
    if "phase" in log:
        phase = _array(log, "phase", (), m, path).astype(np.int64)
    rho, seed = _trajectory_labels(report)
    return Replay(
        t=t, q=_array(log, q_key, (7,), m, path), pose=_array(log, pose_key, (7,), m, path),
        pose_cmd=_array(log, "pose_cmd", (7,), m, path) if "pose_cmd" in log else None,
        force=_array(log, "force", (3,), m, path) if "force" in log else None,
        in_tissue=in_tissue, phase=phase, rho=rho, seed=seed, measured=measured,
        scene_config=scene_config_of(report))


def scene_config_of(report: Mapping[str, Any]) -> SceneConfig | None:
    """The phantom placement a run used, from report.json's ``scene`` section.

    The section's file is read if it still exists (else ``robots/scene.toml``), then
    the recorded ``phantom_position_m`` and ``phantom_yaw_rad`` are applied, so the
    replay draws the phantom exactly where the run had it (a report written before the
    radians were recorded: ``phantom_yaw_deg``, which moves ~4 % of yaws by an ulp).
    None without a section (defaults).
    """
    section = report.get("scene")
    if not isinstance(section, dict):
        return None
    source = section.get("file")
    try:
        config = load_scene_config(source if isinstance(source, str) and Path(source).is_file()
                                   else None)
    except InputError:
        config = load_scene_config()
    changes: dict[str, Any] = {}
    position = section.get("phantom_position_m")
    if isinstance(position, list) and len(position) == 3:
        changes["phantom_position"] = np.asarray(position, dtype=np.float64)
    yaw_rad, yaw_deg = section.get("phantom_yaw_rad"), section.get("phantom_yaw_deg")
    if isinstance(yaw_rad, int | float) and not isinstance(yaw_rad, bool):
        changes["phantom_yaw"] = float(yaw_rad)
    elif isinstance(yaw_deg, int | float) and not isinstance(yaw_deg, bool):
        changes["phantom_yaw"] = float(np.radians(yaw_deg))
    return replace(config, **changes) if changes else config


def _trajectory_labels(report: Mapping[str, Any]) -> tuple[float | None, int | None]:
    """rho and seed from report.json's ``trajectory`` section (None when absent)."""
    section = report.get("trajectory") or {}
    rho = section.get("rho") if isinstance(section, dict) else None
    seed = section.get("seed") if isinstance(section, dict) else None
    return (float(rho) if isinstance(rho, int | float) else None,
            int(seed) if isinstance(seed, int) else None)

"""Blade pose trajectories: the ``traj.npz`` contract of DESIGN.md.

A trajectory is the blade-tip pose in the phantom frame against time. A
demonstration is a trajectory with a ``label`` (1..10).

| key        | dtype, shape     | meaning                                            |
|------------|------------------|----------------------------------------------------|
| t          | float64 (N,)     | time [s], starts at 0, strictly increasing, N >= 2 |
| position   | float64 (N, 3)   | blade tip in the phantom frame [m]                 |
| quaternion | float64 (N, 4)   | blade orientation in the phantom frame (w, x, y, z)|
| rho        | float64 ()       | optional: behaviour parameter that generated it    |
| seed       | int64 ()         | optional: random seed that generated it            |
| label      | float64 ()       | demonstrations only: behaviour label, 1..10        |
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cutctl.errors import TrajectoryFileError
from cutctl.files import load_npz, save_npz_atomic
from cutctl.spatial import FloatArray

UNIT_NORM_TOLERANCE = 1e-6
ALLOWED_KEYS = frozenset({"t", "position", "quaternion", "rho", "seed", "label"})


@dataclass(frozen=True)
class Trajectory:
    """Blade pose trajectory in the phantom frame.

    Attributes:
        t: (N,) time [s], t[0] = 0, strictly increasing.
        position: (N, 3) blade tip position [m].
        quaternion: (N, 4) blade orientation (w, x, y, z), unit norm.
        rho: Behaviour parameter that generated it, if any.
        seed: Random seed that generated it, if any.
        label: Demonstration label (1..10), if it is a demonstration.
    """

    t: FloatArray
    position: FloatArray
    quaternion: FloatArray
    rho: float | None = None
    seed: int | None = None
    label: float | None = None

    def __post_init__(self) -> None:
        validate_arrays(self.t, self.position, self.quaternion, source="trajectory")

    @property
    def duration(self) -> float:
        """Duration [s]."""
        return float(self.t[-1] - self.t[0])

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write it as a traj.npz (:func:`save_trajectory`: atomic)."""
        save_trajectory(path, self)


def validate_arrays(t: np.ndarray, position: np.ndarray, quaternion: np.ndarray,
                    source: str) -> None:
    """Check the DESIGN.md contract on the three required arrays.

    Raises:
        TrajectoryFileError: naming ``source`` and the offending key.
    """
    for key, arr, ndim, width in (("t", t, 1, None), ("position", position, 2, 3),
                                  ("quaternion", quaternion, 2, 4)):
        if arr.dtype != np.float64:
            raise TrajectoryFileError(f"{source}: key '{key}' must be float64, got {arr.dtype}")
        if arr.ndim != ndim or (width is not None and arr.shape[1] != width):
            want = "(N,)" if width is None else f"(N, {width})"
            raise TrajectoryFileError(f"{source}: key '{key}' must have shape {want}, "
                                      f"got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise TrajectoryFileError(f"{source}: key '{key}' has non-finite values")
    n = t.shape[0]
    if n < 2:
        raise TrajectoryFileError(f"{source}: key 't' needs at least 2 samples, got {n}")
    for key, arr in (("position", position), ("quaternion", quaternion)):
        if arr.shape[0] != n:
            raise TrajectoryFileError(f"{source}: key '{key}' has {arr.shape[0]} rows "
                                      f"but 't' has {n}")
    if t[0] != 0.0:
        raise TrajectoryFileError(f"{source}: key 't' must start at 0, starts at {t[0]:g}")
    if not np.all(np.diff(t) > 0.0):
        bad = int(np.argmax(np.diff(t) <= 0.0))
        raise TrajectoryFileError(f"{source}: key 't' is not strictly increasing "
                                  f"(sample {bad + 1})")
    norm_error = np.abs(np.linalg.norm(quaternion, axis=1) - 1.0)
    if np.any(norm_error > UNIT_NORM_TOLERANCE):
        bad = int(np.argmax(norm_error))
        raise TrajectoryFileError(f"{source}: key 'quaternion' is not unit norm at sample {bad} "
                                  f"(| |q| - 1 | = {norm_error[bad]:.2e} > {UNIT_NORM_TOLERANCE})")


def _optional_scalar(data: dict[str, np.ndarray], key: str, kind: str,
                     source: str) -> np.ndarray | None:
    if key not in data:
        return None
    arr = data[key]
    if arr.shape != ():
        raise TrajectoryFileError(f"{source}: key '{key}' must be a scalar, got shape {arr.shape}")
    if kind == "f" and arr.dtype != np.float64:
        raise TrajectoryFileError(f"{source}: key '{key}' must be float64, got {arr.dtype}")
    if kind == "i" and arr.dtype != np.int64:
        raise TrajectoryFileError(f"{source}: key '{key}' must be int64, got {arr.dtype}")
    if not np.isfinite(arr):
        raise TrajectoryFileError(f"{source}: key '{key}' is not finite")
    return arr


def load_trajectory(path: str | os.PathLike[str], require_label: bool = False) -> Trajectory:
    """Read and validate a ``traj.npz`` (or, with ``require_label``, a demonstration).

    Raises:
        TrajectoryFileError: a one-line message naming the file and the key.
    """
    source = str(path)
    try:
        data = load_npz(path, what="trajectory")
    except TrajectoryFileError:
        raise
    except Exception as exc:  # InputError from load_npz: re-type it.
        raise TrajectoryFileError(str(exc)) from exc
    for key in ("t", "position", "quaternion"):
        if key not in data:
            raise TrajectoryFileError(f"{source}: missing key '{key}'")
    unknown = sorted(set(data) - ALLOWED_KEYS)
    if unknown:
        raise TrajectoryFileError(f"{source}: unknown key '{unknown[0]}'")
    validate_arrays(data["t"], data["position"], data["quaternion"], source=source)
    rho = _optional_scalar(data, "rho", "f", source)
    seed = _optional_scalar(data, "seed", "i", source)
    label = _optional_scalar(data, "label", "f", source)
    if require_label and label is None:
        raise TrajectoryFileError(f"{source}: missing key 'label' (a demonstration needs one)")
    if label is not None and not 1.0 <= float(label) <= 10.0:
        raise TrajectoryFileError(f"{source}: key 'label' must be in [1, 10], got {float(label):g}")
    return Trajectory(t=data["t"], position=data["position"], quaternion=data["quaternion"],
                      rho=None if rho is None else float(rho),
                      seed=None if seed is None else int(seed),
                      label=None if label is None else float(label))


def save_trajectory(path: str | os.PathLike[str], trajectory: Trajectory) -> None:
    """Write ``trajectory`` to ``path`` atomically in the traj.npz format."""
    arrays: dict[str, np.ndarray] = {
        "t": np.asarray(trajectory.t, dtype=np.float64),
        "position": np.asarray(trajectory.position, dtype=np.float64),
        "quaternion": np.asarray(trajectory.quaternion, dtype=np.float64),
    }
    if trajectory.rho is not None:
        arrays["rho"] = np.array(trajectory.rho, dtype=np.float64)
    if trajectory.seed is not None:
        arrays["seed"] = np.array(trajectory.seed, dtype=np.int64)
    if trajectory.label is not None:
        arrays["label"] = np.array(trajectory.label, dtype=np.float64)
    save_npz_atomic(Path(path), arrays)

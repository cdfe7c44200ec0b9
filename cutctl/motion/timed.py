"""The timed excision: blade poses and rates at the control rate, and timing figures."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cutctl.phases import APPROACH, CUT, DESCENT, DWELL, PHASE_NAMES, RETRACT  # noqa: F401 (re-exported)
from cutctl.spatial import FloatArray


@dataclass(frozen=True)
class TimeScaling:
    """How the cut was time-scaled, and the Cartesian limits measured after timing.

    Attributes:
        nominal_cut_duration_s: Duration of the input trajectory [s].
        timed_cut_duration_s: Duration of the timed cut, from rest at its first
            pose to rest at its last pose [s].
        ratio: timed / nominal (≥ 1: the cut is never faster than nominal; the
            ramp-up from rest and the stop add a little even without slowing).
        min_speed_ratio: Smallest ds/dt over the cut once the ramp-up from rest
            is over and before the final stop begins: the ramp-up is the longest
            initial run of samples over which ds/dt strictly increases, the stop
            the longest final run over which it strictly decreases; the min is
            taken over the samples between them, both ends included (with no
            sample between them, the peak of ds/dt). 1.0 means never slowed.
        slowed_fraction: Fraction of the cut's samples with ds/dt < 0.99
            (ramp-up and stop included).
        max_ratio: Largest measured |rate| / limit in force over the whole timed
            motion, keyed translation_velocity, translation_acceleration,
            translation_jerk, rotation_velocity, rotation_acceleration,
            rotation_jerk (finite differences of the timed samples). The approach,
            descent and retract are time-optimal, so they reach 1.0 (to 1e-4).
        cut_max_ratio: The same over the cut alone, against the cut limits.
        path_acceleration_limit: A, the cap on |d²s/dt²| during the cut [1/s].
        path_jerk_limit: J, the cap on |d³s/dt³| during the cut [1/s²].
        total_duration_s: Duration of the whole timed motion [s].
    """

    nominal_cut_duration_s: float
    timed_cut_duration_s: float
    ratio: float
    min_speed_ratio: float
    slowed_fraction: float
    max_ratio: dict[str, float]
    cut_max_ratio: dict[str, float]
    path_acceleration_limit: float
    path_jerk_limit: float
    total_duration_s: float

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict (plain floats), e.g. for a report.json section."""
        return {
            "nominal_cut_duration_s": float(self.nominal_cut_duration_s),
            "timed_cut_duration_s": float(self.timed_cut_duration_s),
            "ratio": float(self.ratio),
            "min_speed_ratio": float(self.min_speed_ratio),
            "slowed_fraction": float(self.slowed_fraction),
            "max_ratio": {key: float(value) for key, value in self.max_ratio.items()},
            "cut_max_ratio": {key: float(value) for key, value in self.cut_max_ratio.items()},
            "path_acceleration_limit": float(self.path_acceleration_limit),
            "path_jerk_limit": float(self.path_jerk_limit),
            "total_duration_s": float(self.total_duration_s),
        }


@dataclass(frozen=True)
class TimedTrajectory:
    """The whole excision motion at the control rate, t_k = k dt (phantom frame).

    Attributes:
        t: (M,) time [s], t_k = k dt.
        position: (M, 3) blade tip position [m].
        quaternion: (M, 4) blade orientation (w, x, y, z), continuous sign.
        linear_velocity: (M, 3) tip velocity [m/s].
        angular_velocity: (M, 3) angular velocity, phantom frame [rad/s].
        linear_acceleration: (M, 3) tip acceleration [m/s²].
        angular_acceleration: (M, 3) angular acceleration, phantom frame [rad/s²].
        phase: (M,) int8, DWELL / APPROACH / DESCENT / CUT / RETRACT. A sample
            where two segments meet (at rest) belongs to the earlier one, except
            the first sample of the cut (at rest at s = 0).
        path_parameter: (M,) s of the cut (the input trajectory's time) [s];
            NaN outside the cut.
        path_rate: (M,) ds/dt during the cut (1 = nominal speed); NaN outside it.
        scaling: Timing figures of the cut and the measured limit ratios.
    """

    t: FloatArray
    position: FloatArray
    quaternion: FloatArray
    linear_velocity: FloatArray
    angular_velocity: FloatArray
    linear_acceleration: FloatArray
    angular_acceleration: FloatArray
    phase: NDArray[np.int8]
    path_parameter: FloatArray
    path_rate: FloatArray
    scaling: TimeScaling

    def __post_init__(self) -> None:
        for name in ("t", "position", "quaternion", "linear_velocity", "angular_velocity",
                     "linear_acceleration", "angular_acceleration", "phase",
                     "path_parameter", "path_rate"):
            getattr(self, name).setflags(write=False)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return float(self.t[1] - self.t[0]) if len(self) > 1 else 0.0

    @property
    def duration(self) -> float:
        """Duration of the whole motion [s]."""
        return float(self.t[-1])

    @property
    def pose(self) -> FloatArray:
        """(M, 7) poses [x y z qw qx qy qz] (the log.npz ``pose_cmd`` layout)."""
        return np.concatenate([self.position, self.quaternion], axis=1)

    def mask(self, phase: int) -> NDArray[np.bool_]:
        """(M,) True at the samples of ``phase``."""
        return np.asarray(self.phase == phase)

"""The blade tip's position from a Franka at rest: q averaged over 0.2 s, cutctl's kinematics.

One capture connects (:func:`cutctl.fci.connection.connect`: probed, bounded), reads the
robot's state with ``read_once`` for ``REST_WINDOW_S`` = 0.2 s (about 200 states at the
FCI's 1 kHz), and disconnects, so that nothing holds the FCI between captures (the
operator guides the arm in Desk's free-drive meanwhile). The measured joint angles are
averaged, q̄ = mean_k q_k, and mapped through cutctl's own Pinocchio model and blade
frame (:class:`cutctl.robot.panda.PandaModel`, the model of the IK) to the blade tip
p = FK_blade(q̄) in the robot's base frame. ``O_T_EE`` is not used: franky-sim reports
the desired pose there, and on a real robot it holds Desk's end-effector, not cutctl's
blade.

At rest means: every sample's tip FK_blade(q_k) within ``REST_TOLERANCE_M`` = 0.1 mm of
p (a tenth of the registration's 1 mm residual limit). Joint speeds are reported, not
tested: a joint held by its controller may chatter about rest (franky-sim's joint 7:
±0.077 rad/s, alternating each state, 0.08 mrad of travel), which moves nothing, and a
drift shows in the tip's spread. A capture that
fails it is :class:`cutctl.errors.InputError` (the operator must hold still); a robot
that stops answering mid-capture is :class:`cutctl.errors.ExecutionRefused`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from cutctl.errors import ExecutionRefused, InputError
from cutctl.fci.client import check_generation, client_connector
from cutctl.fci.connection import CONNECT_TIMEOUT_S, one_line, probe
from cutctl.robot.panda import PandaModel
from cutctl.spatial import FloatArray

REST_WINDOW_S = 0.2  # [s] states averaged per capture
REST_TOLERANCE_M = 1e-4  # [m] largest distance of a sample's tip from the mean tip
MIN_SAMPLES = 10  # states below which the window is refused (a stalled stream)


@dataclass(frozen=True)
class TipCapture:
    """One capture of the blade tip at rest.

    Attributes:
        q: (7,) mean measured joint angles q̄ [rad].
        tip: (3,) blade tip FK_blade(q̄) in the robot's base frame [m].
        samples: States averaged.
        spread: Largest distance of a sample's tip from ``tip`` [m].
        max_speed: Largest |q̇_j| over the window [rad/s] (reported only).
    """

    q: FloatArray
    tip: FloatArray
    samples: int
    spread: float
    max_speed: float

    def to_json(self) -> dict[str, Any]:
        """JSON-able form (mm where the key says so)."""
        return {"q_rad": self.q.tolist(), "tip_m": self.tip.tolist(), "samples": self.samples,
                "spread_mm": self.spread * 1e3, "max_speed_rad_s": self.max_speed}


def tip_at_rest(panda: PandaModel, q: FloatArray, dq: FloatArray) -> TipCapture:
    """The capture of a window of measured states (rows of ``q``, ``dq``, (k, 7)).

    Raises:
        InputError: too few samples, or the arm moved (module docstring).
    """
    q = np.asarray(q, dtype=np.float64)
    dq = np.asarray(dq, dtype=np.float64)
    if len(q) < MIN_SAMPLES:
        raise InputError(f"capture: only {len(q)} robot states in {REST_WINDOW_S:g} s "
                         f"(need {MIN_SAMPLES}); is the robot streaming?")
    data = panda.model.createData()
    q_mean = q.mean(axis=0)
    tip = panda.blade_pose_world(q_mean, data).translation.copy()
    tips = np.array([panda.blade_pose_world(qk, data).translation for qk in q])
    spread = float(np.max(np.linalg.norm(tips - tip, axis=1)))
    max_speed = float(np.max(np.abs(dq)))
    if spread > REST_TOLERANCE_M:
        raise InputError(f"capture: the arm moved (tip spread {spread * 1e3:.3f} mm over "
                         f"{len(q)} states, limit {REST_TOLERANCE_M * 1e3:g} mm): hold the "
                         "blade still on the mark")
    return TipCapture(q_mean, tip, len(q), spread, max_speed)


def read_window(client: Any, window_s: float = REST_WINDOW_S) -> tuple[FloatArray, FloatArray]:
    """(q, dq) of every state the client reads (``read_once``) during ``window_s`` [s],
    (k, 7) each."""
    qs: list[list[float]] = []
    dqs: list[list[float]] = []
    end = time.monotonic() + window_s
    while time.monotonic() < end:
        state = client.read_state()
        qs.append(list(state.q))
        dqs.append(list(state.dq))
    return np.array(qs).reshape(-1, 7), np.array(dqs).reshape(-1, 7)


def capture_tip(host: str, panda: PandaModel, realtime: bool, robot_model: str = "fr3",
                window_s: float = REST_WINDOW_S,
                timeout_s: float = CONNECT_TIMEOUT_S) -> TipCapture:
    """Connect to ``host`` through ``robot_model``'s client (:mod:`cutctl.fci.client`),
    capture the tip at rest (module docstring), disconnect.

    Raises:
        ExecutionRefused: the robot cannot be reached or stops answering.
        InputError: the arm moved during the window; the client is missing or the robot
            is of the other generation.
    """
    connect = client_connector(robot_model)
    protocol = probe(host, timeout_s=timeout_s)
    check_generation(host, robot_model, protocol)
    client = connect(host, realtime, protocol)
    try:
        q, dq = read_window(client, window_s)
    except Exception as exc:  # pylibfranka's own hierarchy (NetworkException, ...)
        raise ExecutionRefused(f"robot {host} stopped answering during a capture: "
                               f"{one_line(exc)}", {"stage": "capture", "host": host}) from exc
    finally:
        client.close()
    return tip_at_rest(panda, q, dq)

#!/usr/bin/env python3
"""How well the controller's model and the lab plant predict a real Panda's joint torques.

Reads the exciting trajectory that Gaz et al. recorded on a real Panda (q, qd and the
link-side torques tau_J at ~1 kHz for 21 s; ``matlab/data/Exciting_Traj/Trajectory_1/
rbt_log`` of github.com/marcocognetti/FrankaEmikaPandaDynModel: fetch it, never commit
it) and prints, per joint, the RMS error [N m] of tau_J predicted by

  (a) the inverse dynamics of example-robot-data's URDF (the controller's model: links,
      hand and fingers, no scalpel): tau = M(q) qdd + C(q, qd) qd + g(q);
  (b) (a) + the identified sigmoidal friction tau_f(qd) (robots/panda_dynamics.toml);
  (i) the identified inertias of the lab plant alone, no friction;
  (c) the lab plant: identified inertias (hand lumped into link 7) + friction, i.e. the
      MuJoCo plant of ``--realism lab`` without its scalpel (tests/sim/test_realism.py
      checks that the MuJoCo plant differs from the URDF model exactly as these do);

and the white-noise level of tau_J, std(second difference)/sqrt(6), which
``robots/realism.toml`` uses as the joint-torque noise.

The samples are put on a uniform 1 kHz grid (linear interpolation; the log's stamps
jitter, 0.7-8.8 ms), qd is low-passed (zero-phase 4th-order Butterworth, --cutoff-hz)
and differentiated for qdd. The first and last 0.5 s are left out (filter edges).

Usage: python tools/panda_dynamics_check.py --data DIR [--cutoff-hz 20]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pinocchio as pin

from cutctl.errors import InputError
from cutctl.paths import ROBOTS_DIR, panda_urdf_path
from cutctl.robot.panda import FINGER_JOINTS
from cutctl.sim.plant import load_panda_dynamics

FILES = {"t": "exciting_traj_time.txt", "q": "exciting_traj_positions.txt",
         "qd": "exciting_traj_velocity.txt", "tau": "exciting_traj_torques.txt"}
RATE_HZ = 1000.0
EDGE_S = 0.5
ISSUE_URDF_RMS = (1.0, 2.8, 2.0, 3.1, 0.6, 0.7, 0.3)  # [N m] issue 12's figures for (a)


def read_recording(directory: Path) -> dict[str, np.ndarray]:
    """t (N,), q, qd, tau (N, 7) from the four text files (7 values a sample, row-major)."""
    out: dict[str, np.ndarray] = {}
    for key, name in FILES.items():
        path = directory / name
        if not path.is_file():
            raise InputError(f"--data {directory}: no {name} (the rbt_log directory of "
                             "FrankaEmikaPandaDynModel's Exciting_Traj)")
        values = np.loadtxt(path)
        out[key] = values if key == "t" else values.reshape(-1, 7)
    if not all(len(out[k]) == len(out["t"]) for k in ("q", "qd", "tau")):
        raise InputError(f"--data {directory}: the four files have different lengths")
    return out


def uniform_samples(recording: dict[str, np.ndarray], cutoff_hz: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """q, qd (filtered), qdd, tau on a uniform 1 kHz grid, the filter edges cut."""
    from scipy.signal import butter, filtfilt

    t = recording["t"]
    grid = np.arange(t[0], t[-1], 1.0 / RATE_HZ)

    def resample(x: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(grid, t, x[:, j]) for j in range(7)], axis=1)

    q, qd, tau = (resample(recording[k]) for k in ("q", "qd", "tau"))
    b, a = butter(4, cutoff_hz / (0.5 * RATE_HZ))
    qd_f = filtfilt(b, a, qd, axis=0)
    qdd = filtfilt(b, a, np.gradient(qd_f, 1.0 / RATE_HZ, axis=0), axis=0)
    keep = slice(int(EDGE_S * RATE_HZ), len(grid) - int(EDGE_S * RATE_HZ))
    return q[keep], qd_f[keep], qdd[keep], tau[keep]


def urdf_model() -> pin.Model:
    """The controller's model: the URDF with the fingers locked (no scalpel)."""
    full = pin.buildModelFromUrdf(str(panda_urdf_path()))
    lock = [full.getJointId(name) for name in FINGER_JOINTS]
    return pin.buildReducedModel(full, lock, pin.neutral(full))


def plant_model(dynamics_path: Path) -> pin.Model:
    """The lab plant without the scalpel: links 1-7 given the identified inertias.

    With ``hand_in_link7`` the hand and fingers have no inertia of their own, so joint
    7 carries the identified link 7 alone.
    """
    inertia = load_panda_dynamics(dynamics_path).inertia
    model = urdf_model()
    if not inertia.hand_in_link7:
        raise InputError(f"{dynamics_path}: this check assumes hand_in_link7 = true")
    for link in range(7):
        model.inertias[link + 1] = pin.Inertia(float(inertia.mass[link]), inertia.com[link],
                                               inertia.tensor(link))
    return model


def inverse_dynamics(model: pin.Model, q: np.ndarray, qd: np.ndarray,
                     qdd: np.ndarray) -> np.ndarray:
    """(N, 7) M qdd + C qd + g [N m] sample by sample."""
    data = model.createData()
    return np.stack([pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in range(len(q))])


def rms(error: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(error**2, axis=0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, required=True,
                        help="the rbt_log directory of the exciting trajectory")
    parser.add_argument("--dynamics", type=Path, default=ROBOTS_DIR / "panda_dynamics.toml")
    parser.add_argument("--cutoff-hz", type=float, default=20.0,
                        help="low-pass cut-off of qd before differentiating [Hz]")
    args = parser.parse_args()
    recording = read_recording(args.data)
    raw_tau = recording["tau"]
    noise = np.diff(raw_tau, 2, axis=0).std(axis=0) / np.sqrt(6.0)
    q, qd, qdd, tau = uniform_samples(recording, args.cutoff_hz)
    friction = load_panda_dynamics(args.dynamics).friction.torque(qd)
    urdf = inverse_dynamics(urdf_model(), q, qd, qdd)
    plant = inverse_dynamics(plant_model(args.dynamics), q, qd, qdd)
    rows = {"(a) URDF inverse dynamics": rms(tau - urdf),
            "(b) URDF + friction": rms(tau - urdf - friction),
            "(i) identified inertia, no friction": rms(tau - plant),
            "(c) lab plant (identified + friction)": rms(tau - plant - friction)}
    duration = recording["t"][-1] - recording["t"][0]
    print(f"exciting trajectory: {len(recording['t'])} samples over {duration:.1f} s "
          f"({len(q)} on the 1 kHz grid after the edges), qd low-pass {args.cutoff_hz:g} Hz")
    print("RMS tau_J prediction error per joint [N m]")
    print(f"  {'model':<40}" + "".join(f"{'j' + str(j + 1):>7}" for j in range(7)))
    for name, values in rows.items():
        print(f"  {name:<40}" + "".join(f"{v:>7.3f}" for v in values))
    print(f"  {'issue 12 figures for (a)':<40}" + "".join(f"{v:>7.1f}" for v in ISSUE_URDF_RMS))
    print(f"  {'tau_J noise std (2nd difference)':<40}" + "".join(f"{v:>7.3f}" for v in noise))
    ratio = rows["(a) URDF inverse dynamics"] / rows["(c) lab plant (identified + friction)"]
    print("  URDF / lab plant error ratio          " + "".join(f"{v:>7.2f}" for v in ratio))


if __name__ == "__main__":
    main()

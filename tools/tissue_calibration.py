"""Drive the tissue model kinematically along 3 mm deep cuts and print the force figures.

Straight cuts along +x, 3 mm deep, blade pitched -40° (handle trailing), at 5,
10 and 20 mm/s, smooth or with sawing (depth ±2 mm at 1, 2 and 3 Hz coupled
into x, y and pitch as in the behaviour model: c_x = 0.2, c_y = 0.13,
c_β = -1.2°/mm), then the project's nominal elliptical excision (smooth and
sawing at 2 Hz). No MuJoCo: the blade follows the motion exactly.

Columns (forces the tissue applies to the blade, N):
  travel mean/peak  resistance along the direction of travel, -F·t̂: mean over the
                    full-depth part of the cut, peak over the whole run;
  -Fx_blade mean/peak  the same for the blade-frame x component (what
                    cutctl.forces reads from the mount sensor);
  lateral |peak|    horizontal force normal to the travel;
  vertical min/max  F_z (> 0 pushes the blade up);
  |F| peak          largest force magnitude.

``--lab SEED`` drives the lab phantom instead (the toughness field of that seed and
the stick–slip of ``[heterogeneity]``): its mean toughness is the calibrated one, so
the figures are larger than the ideal phantom's.

Usage: python tools/tissue_calibration.py [--kind cutting|viscoelastic] [--config PATH]
           [--lab SEED]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from cutctl.sim.tissue.config import load_tissue_model
from cutctl.sim.tissue.drive import DriveResult, Sawing, drive, excision, straight_cut

SPEEDS = (0.005, 0.010, 0.020)  # [m/s]
SAWING_HZ = (None, 1.0, 2.0, 3.0)
DEPTH = 0.003  # [m]


def full_depth_mask(result: DriveResult, fraction: float = 0.95) -> np.ndarray:
    """Samples in tissue between the first and last time the nominal depth is reached."""
    inside = result.in_tissue
    depth = -result.motion.position[:, 2]
    mask = np.zeros(len(depth), dtype=bool)
    deep = np.flatnonzero(inside & (depth >= fraction * DEPTH))
    if deep.size:
        mask[deep[0]:deep[-1] + 1] = True
    return mask & inside


def row(label: str, result: DriveResult, body: np.ndarray | None = None) -> str:
    """One table line of force figures."""
    body = full_depth_mask(result) if body is None else body
    travel = result.travel_force
    blade_x = -result.force_blade[:, 0]
    lateral = result.lateral_force
    vertical = result.vertical_force
    magnitude = np.linalg.norm(result.force, axis=1)
    return (f"{label:<36} {travel[body].mean():>6.2f} {travel.max():>6.2f}   "
            f"{blade_x[body].mean():>6.2f} {blade_x.max():>6.2f}   "
            f"{np.abs(lateral).max():>6.2f}   {vertical.min():>6.2f} {vertical.max():>6.2f}   "
            f"{magnitude.max():>6.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kind", default="cutting", choices=("cutting", "viscoelastic"))
    parser.add_argument("--config", type=Path, default=None, help="tissue TOML file")
    parser.add_argument("--lab", type=int, default=None, metavar="SEED",
                        help="the heterogeneous lab phantom with this field seed")
    args = parser.parse_args()
    model = load_tissue_model(args.kind, args.config, heterogeneous=args.lab is not None,
                              seed=args.lab or 0)
    print(f"tissue model: {args.kind}; forces in N")
    print(f"{'cut':<36} {'travel':>6} {'':>6}   {'-Fx_bl':>6} {'':>6}   {'lat.':>6}   "
          f"{'vert.':>6} {'':>6}   {'|F|':>6}")
    print(f"{'':<36} {'mean':>6} {'peak':>6}   {'mean':>6} {'peak':>6}   {'|peak|':>6}   "
          f"{'min':>6} {'max':>6}   {'peak':>6}")
    for speed in SPEEDS:
        for hz in SAWING_HZ:
            sawing = Sawing(frequency=hz) if hz else None
            motion = straight_cut(speed, depth=DEPTH, duration=4.0, sawing=sawing)
            label = (f"straight {speed * 1e3:4.0f} mm/s "
                     + (f"sawing ±2 mm {hz:.0f} Hz" if hz else "smooth"))
            print(row(label, drive(model, motion)))
    for hz in (None, 2.0):
        sawing = Sawing(frequency=hz) if hz else None
        result = drive(model, excision(sawing=sawing))
        label = "excision " + (f"sawing ±2 mm {hz:.0f} Hz" if hz else "smooth")
        print(row(label, result))


if __name__ == "__main__":
    main()

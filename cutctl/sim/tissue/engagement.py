"""Which part of the cutting edge is inside the phantom slab.

The edge is the segment P(s) = p + s·e_z, 0 <= s <= edge_length, from the tip p
along the blade's z axis (phantom frame). The slab is the box
|x| <= length/2, |y| <= width/2, -thickness <= z <= 0. The engaged part is the
interval [s0, s1] of the segment inside the box, found by clipping the segment
against the six faces (Liang–Barsky): for each axis with coordinate c + s·e and
bounds [lo, hi], the segment is inside for s between (lo - c)/e and (hi - c)/e.
The engaged length s1 - s0 varies continuously with the blade pose, so a blade
sinking into, rising out of, or sliding off the slab gains or loses engaged
edge continuously.

Plain floats in and out: this runs every control tick.
"""

from __future__ import annotations

_PARALLEL = 1e-12  # |e| below which the edge is taken as parallel to a face pair


def engaged_interval(px: float, py: float, pz: float, ex: float, ey: float, ez: float,
                     edge_length: float, half_length: float, half_width: float,
                     thickness: float) -> tuple[float, float]:
    """Interval [s0, s1] of the edge p + s·e (0 <= s <= edge_length) inside the slab.

    The three clips (z, then x, then y; each: [s0, s1] narrowed to the s where
    lo <= c + s·e <= hi, or empty when the edge is parallel to the face pair and
    outside it) are written out in line: this runs every tick, and three calls of one
    clip helper cost 1.14 us against 0.79 us in line (blade in the slab, CPython 3.11).

    Args:
        px, py, pz: Blade tip in the phantom frame [m].
        ex, ey, ez: Unit edge direction (blade z axis) in the phantom frame.
        edge_length: Length of the cutting edge [m].
        half_length: Half the slab's extent along x [m].
        half_width: Half the slab's extent along y [m].
        thickness: Slab thickness (below z = 0) [m].

    Returns:
        (s0, s1) [m] along the edge from the tip; empty (no contact) when s1 <= s0.
    """
    # The common case "blade wholly above the surface" first: both ends at z > 0.
    if pz > 0.0 and pz + edge_length * ez > 0.0:
        return 1.0, 0.0
    s0, s1 = 0.0, edge_length
    lo = -thickness  # z in [-thickness, 0]
    if ez > _PARALLEL:
        enter, leave = (lo - pz) / ez, (0.0 - pz) / ez
    elif ez < -_PARALLEL:
        enter, leave = (0.0 - pz) / ez, (lo - pz) / ez
    elif lo <= pz <= 0.0:
        enter, leave = s0, s1
    else:
        return 1.0, 0.0
    if enter > s0:
        s0 = enter
    if leave < s1:
        s1 = leave
    if s1 <= s0:
        return s0, s1
    lo = -half_length  # x in [-half_length, half_length]
    if ex > _PARALLEL:
        enter, leave = (lo - px) / ex, (half_length - px) / ex
    elif ex < -_PARALLEL:
        enter, leave = (half_length - px) / ex, (lo - px) / ex
    elif lo <= px <= half_length:
        enter, leave = s0, s1
    else:
        return 1.0, 0.0
    if enter > s0:
        s0 = enter
    if leave < s1:
        s1 = leave
    if s1 <= s0:
        return s0, s1
    lo = -half_width  # y in [-half_width, half_width]
    if ey > _PARALLEL:
        enter, leave = (lo - py) / ey, (half_width - py) / ey
    elif ey < -_PARALLEL:
        enter, leave = (half_width - py) / ey, (lo - py) / ey
    elif lo <= py <= half_width:
        enter, leave = s0, s1
    else:
        return 1.0, 0.0
    return (enter if enter > s0 else s0), (leave if leave < s1 else s1)

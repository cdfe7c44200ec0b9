"""Phase codes of a timed excision: the ``phase`` key of log.npz (int8 per sample).

The timing (:mod:`cutctl.motion.timed`) writes them; reports, plots, the renderer and
the viewer read them. Base layer: any package may import it.
"""

from __future__ import annotations

DWELL = 0  # at rest: start dwell, settling at a junction, end dwell
APPROACH = 1  # in air, from the start pose to above the entry point
DESCENT = 2  # straight down to the trajectory's first pose
CUT = 3  # the whole input trajectory, time-scaled
RETRACT = 4  # straight up from the trajectory's last pose
PHASE_NAMES = {DWELL: "dwell", APPROACH: "approach", DESCENT: "descent", CUT: "cut",
               RETRACT: "retract"}

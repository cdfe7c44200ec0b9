"""Memory of the material already cut: a depth map of the kerf over the phantom.

The phantom's top face (x in [-length/2, length/2], y in [-width/2, width/2])
is divided into square cells of side ``cell`` (0.25 mm by default). Each cell
stores the deepest depth [m, > 0 below the surface] the blade tip has reached
there, i.e. the bottom of the slot the blade has opened: material in a cell
shallower than its stored depth is already cut and offers no fracture
resistance (only friction).

Marks are *committed* to the map ``commit_delay`` after the tip made them.
The delay separates the blade's own crack front from the kerf: material the
tip is cutting right now is at the front, not a kerf to slide in. Without it a
blade plunging in place would find its own column "already cut" one tick
after cutting it. Queries read the committed map only.

A committed mark sets the deepest depth of a (2h+1) x (2h+1) block of cells
around the tip's cell (h = ``half_width_cells``): the kerf has a width (the
blade is 0.4 mm thick and wanders laterally by a fraction of a millimetre
while sawing), and a second pass within about h cells of the first runs in
the same kerf.

Storage is a flat Python list (index ix·ny + iy): per-element access to a list
of floats is several times cheaper than to a numpy array from pure Python,
and the model reads at most four cells a tick.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from cutctl.spatial import FloatArray


class KerfMap:
    """Deepest cut depth per cell of the phantom surface, with delayed commits.

    Args:
        length: Phantom extent along x [m].
        width: Phantom extent along y [m].
        cell: Cell side [m].
        half_width_cells: h: a mark covers (2h+1)^2 cells around the tip's cell.
        commit_delay: Time after which a mark enters the map [s].
    """

    def __init__(self, length: float, width: float, cell: float, half_width_cells: int,
                 commit_delay: float) -> None:
        self.cell = cell  # [m]
        self.nx = max(1, math.ceil(length / cell - 1e-9))
        self.ny = max(1, math.ceil(width / cell - 1e-9))
        self.half_width_cells = half_width_cells
        self.commit_delay = commit_delay  # [s]
        self._x0 = -0.5 * length  # [m] lower edge of cell column 0
        self._y0 = -0.5 * width  # [m]
        self._inv_cell = 1.0 / cell  # [1/m]
        self._depth: list[float] = []
        # Pending marks, oldest first: [time, cell index, depth, pending?].
        self._pending: deque[list[float | int | bool]] = deque()
        self._last: list[float | int | bool] | None = None
        self.oldest = math.inf  # [s] time of the oldest pending mark (inf: none pending)
        self.reset()

    def reset(self) -> None:
        """Virgin phantom: nothing cut, nothing pending."""
        self._depth = [0.0] * (self.nx * self.ny)
        self._pending.clear()
        self._last = None
        self.oldest = math.inf

    def mark(self, time: float, x: float, y: float, depth: float) -> None:
        """Record that the tip is at (x, y) [m], ``depth`` [m] below the surface, at ``time``.

        While the tip stays in one cell its pending mark is deepened in place,
        so a tick costs one comparison unless the tip changes cell.
        """
        fx = (x - self._x0) * self._inv_cell
        fy = (y - self._y0) * self._inv_cell
        if not (0.0 <= fx < self.nx and 0.0 <= fy < self.ny) or depth <= 0.0:
            return
        k = int(fx) * self.ny + int(fy)
        last = self._last
        if last is not None and last[1] == k and last[3]:
            if depth > last[2]:  # type: ignore[operator]
                last[2] = depth
            return
        if depth <= self._depth[k]:
            return  # a kerf at least this deep is already there
        entry: list[float | int | bool] = [time, k, depth, True]
        if not self._pending:
            self.oldest = time
        self._pending.append(entry)
        self._last = entry

    def commit(self, time: float) -> None:
        """Move the marks older than ``commit_delay`` at ``time`` [s] into the map.

        Nothing is due unless ``oldest <= time - commit_delay`` (``oldest``: the time
        of the oldest pending mark, inf when none), which callers may test first.
        """
        pending = self._pending
        limit = time - self.commit_delay
        while pending and pending[0][0] <= limit:  # type: ignore[operator]
            entry = pending.popleft()
            entry[3] = False
            self._apply(int(entry[1]), float(entry[2]))
        self.oldest = float(pending[0][0]) if pending else math.inf

    def flush(self) -> None:
        """Commit every pending mark now (e.g. between separate passes in a test)."""
        while self._pending:
            entry = self._pending.popleft()
            entry[3] = False
            self._apply(int(entry[1]), float(entry[2]))
        self.oldest = math.inf

    def _apply(self, k: int, depth: float) -> None:
        ny, h = self.ny, self.half_width_cells
        ix, iy = divmod(k, ny)
        store = self._depth
        for jx in range(max(0, ix - h), min(self.nx, ix + h + 1)):
            base = jx * ny
            for jy in range(max(0, iy - h), min(ny, iy + h + 1)):
                if store[base + jy] < depth:
                    store[base + jy] = depth

    def depth_at(self, x: float, y: float) -> float:
        """Committed kerf depth at (x, y) [m], bilinear between cell centres (0 outside)."""
        gx = (x - self._x0) * self._inv_cell - 0.5
        gy = (y - self._y0) * self._inv_cell - 0.5
        ix = int(gx) if gx >= 0.0 else -1 if gx >= -1.0 else -2
        iy = int(gy) if gy >= 0.0 else -1 if gy >= -1.0 else -2
        tx = gx - ix
        ty = gy - iy
        nx, ny, store = self.nx, self.ny, self._depth
        if 0 <= ix < nx - 1 and 0 <= iy < ny - 1:
            k = ix * ny + iy
            d00, d01, d10, d11 = store[k], store[k + 1], store[k + ny], store[k + ny + 1]
        else:
            if ix < -1 or iy < -1 or ix >= nx or iy >= ny:
                return 0.0
            d00 = store[ix * ny + iy] if 0 <= ix and 0 <= iy else 0.0
            d01 = store[ix * ny + iy + 1] if 0 <= ix and iy + 1 < ny else 0.0
            d10 = store[(ix + 1) * ny + iy] if ix + 1 < nx and 0 <= iy else 0.0
            d11 = store[(ix + 1) * ny + iy + 1] if ix + 1 < nx and iy + 1 < ny else 0.0
        return ((d00 * (1.0 - ty) + d01 * ty) * (1.0 - tx)
                + (d10 * (1.0 - ty) + d11 * ty) * tx)

    def as_array(self) -> FloatArray:
        """(nx, ny) committed depths [m]; cell (i, j) is centred at
        (-length/2 + (i + 0.5)·cell, -width/2 + (j + 0.5)·cell)."""
        return np.asarray(self._depth, dtype=np.float64).reshape(self.nx, self.ny)

    @property
    def pending_count(self) -> int:
        """Marks not yet committed."""
        return len(self._pending)

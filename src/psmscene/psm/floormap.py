"""Where the floor has been seen: a world-frame grid accumulated over the frames.

Walls stand on the floor, so a place where the camera has seen floor on *both* sides of a
line is a place the line is not a wall. The per-frame free-space profile
(:mod:`psmscene.psm.freespace`) only knows what the current frame sees; this map remembers
the floor seen earlier, so a wall segment can be refused room that was seen to be open
before (a pillar's face cannot be a wall that goes on across open floor).

The grid grows as the robot explores; its memory is bounded by the explored area.
"""

from __future__ import annotations

import math

import numpy as np


class FloorMap:
    """Counts of floor points per cell of a square grid on the ground-plane map (``cell``
    and ``min_count``: FreeSpaceConfig.floor_cell and floor_min_count)."""

    def __init__(self, cell: float, min_count: int) -> None:
        self.cell = cell
        self.min_count = min_count
        self.origin = np.zeros(2, dtype=np.int64)  # cell index of grid[0, 0]
        self.grid = np.zeros((0, 0), dtype=np.uint16)

    def _grow(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """Make the grid cover cells lo..hi (inclusive), with a margin."""
        if self.grid.size == 0:
            pad = 20
            self.origin = lo - pad
            self.grid = np.zeros(tuple(hi - lo + 1 + 2 * pad), dtype=np.uint16)
            return
        cur_lo = self.origin
        cur_hi = self.origin + np.array(self.grid.shape) - 1
        if np.all(lo >= cur_lo) and np.all(hi <= cur_hi):
            return
        new_lo = np.minimum(lo - 20, cur_lo)
        new_hi = np.maximum(hi + 20, cur_hi)
        grid = np.zeros(tuple(new_hi - new_lo + 1), dtype=np.uint16)
        off = cur_lo - new_lo
        grid[off[0] : off[0] + self.grid.shape[0], off[1] : off[1] + self.grid.shape[1]] = self.grid
        self.origin, self.grid = new_lo, grid

    def add(self, xy: np.ndarray) -> None:
        """Count (N, 2) world map points of the floor."""
        if len(xy) == 0:
            return
        idx = np.floor(np.asarray(xy, dtype=np.float64) / self.cell).astype(np.int64)
        self._grow(idx.min(axis=0), idx.max(axis=0))
        rel = idx - self.origin
        flat = rel[:, 0] * self.grid.shape[1] + rel[:, 1]
        counts = np.bincount(flat, minlength=self.grid.size).reshape(self.grid.shape)
        np.minimum(self.grid.astype(np.int64) + counts, 65535, out=counts)
        self.grid = counts.astype(np.uint16)

    def seen(self, xy: np.ndarray) -> np.ndarray:
        """(N,) bool: floor seen at these map points."""
        pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        if self.grid.size == 0:
            return np.zeros(len(pts), dtype=bool)
        rel = np.floor(pts / self.cell).astype(np.int64) - self.origin
        inside = (rel >= 0).all(axis=1) & (rel < np.array(self.grid.shape)).all(axis=1)
        out = np.zeros(len(pts), dtype=bool)
        r = rel[inside]
        out[inside] = self.grid[r[:, 0], r[:, 1]] >= self.min_count
        return out

    def open_across(
        self, alpha: float, d: float, t0: float, t1: float, offset: float, min_share: float
    ) -> bool:
        """Has floor been seen on both sides of the line (at ``offset`` from it) over at
        least ``min_share`` of [t0, t1]? Then no wall runs there."""
        if t1 <= t0:
            return False
        n_samples = max(2, math.ceil((t1 - t0) / self.cell))
        t = np.linspace(t0, t1, n_samples)
        n = np.array([math.cos(alpha), math.sin(alpha)])
        u = np.array([-math.sin(alpha), math.cos(alpha)])
        base = d * n + t[:, None] * u
        both = self.seen(base + offset * n) & self.seen(base - offset * n)
        return bool(both.mean() >= min_share)

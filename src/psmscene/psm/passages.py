"""Walls as the outputs show them: a wall line is parted where a passage opens off it.

The filter keeps a wall as one line with segments (paper II-C, eq. 1), so the two pieces of
wall either side of a junction are one wall with an opening. As walls of a building they
are two: each meets the wall of the side corridor (or room) that runs on behind it. A
doorway or a niche is not a passage: nothing runs on behind a doorway's sides, and a
niche's sides end within ``output.passage_depth``.

The rule, on the model alone (no look at the data): wall A is cut in the gap between two of
its segments where another wall B, at least 45 degrees to A, has a segment that starts
within ``output.passage_tolerance`` of A's line and runs on behind A (on the side away from
the camera) for more than ``output.passage_depth`` -- or for more than
``output.passage_open_depth`` with its far end indefinite (not seen to end: the sensor's
range or the view ends there, where a niche's sides would end at its back wall; only with
``output.passage_open_ends``, on since 2026-12-25; see its config text). The
camera has seen B there through the gap, so the gap is the mouth of a passage. The pieces are separate walls of the output
model; the first keeps A's id, each later one gets an id of its own for the rest of the
run (:class:`PassageIds`).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from psmscene.geometry import angle_difference, signed_distance
from psmscene.psm.generate import IdSource
from psmscene.psm.model import EndpointType, PSMHypothesis, Wall

_MIN_ANGLE = math.radians(45.0)


class PassageIds:
    """Ids of the later pieces of parted walls, stable over a run: piece k of wall w keeps
    the id it got first (from the filter's :class:`IdSource`, so it is no other wall's)."""

    def __init__(self, ids: IdSource) -> None:
        self.ids = ids
        self.pieces: dict[tuple[int, int], int] = {}

    def get(self, wall_id: int, piece: int) -> int:
        if piece == 0:
            return wall_id
        key = (wall_id, piece)
        if key not in self.pieces:
            self.pieces[key] = self.ids.wall()
        return self.pieces[key]


def passage_cuts(
    a: Wall,
    walls: list[Wall],
    camera_xy: np.ndarray,
    depth: float,
    tolerance: float,
    open_depth: float = math.inf,
) -> list[float]:
    """Along-line coordinates t on ``a`` where a passage opens off it (module docstring),
    each in a gap between two of its segments."""
    if len(a.segments) < 2:
        return []
    cam = float(signed_distance(a.alpha, a.d, camera_xy))
    if abs(cam) < 1e-6:
        return []
    behind = -math.copysign(1.0, cam)
    gaps = [(s.end.t, n.start.t) for s, n in itertools.pairwise(a.segments)]
    cuts: list[float] = []
    for b in walls:
        if b.id == a.id or not b.segments:
            continue
        if angle_difference(a.alpha, b.alpha) < _MIN_ANGLE:
            continue
        for s in b.segments:
            ends = b.point(np.array([s.start.t, s.end.t]))
            dist = signed_distance(a.alpha, a.d, ends) * behind  # > 0: behind a
            near = int(np.argmin(np.abs(dist)))
            far_end = s.start if near == 1 else s.end
            far_open = far_end.type is EndpointType.INDEFINITE
            runs_on = dist[1 - near] > depth or (far_open and dist[1 - near] > open_depth)
            if abs(dist[near]) > tolerance or not runs_on:
                continue
            t = float(a.along(ends[near][None, :])[0])
            for lo, hi in gaps:
                if lo - tolerance <= t <= hi + tolerance:
                    cuts.append(min(max(t, lo), hi))
                    break
    return sorted(set(cuts))


def _nearest_piece(pieces: list[Wall], xy: np.ndarray) -> int:
    """Id of the piece with a segment nearest to map point ``xy`` (along the line)."""
    t = float(pieces[0].along(np.asarray(xy)[None, :])[0])
    return min(
        pieces,
        key=lambda p: min(max(s.start.t - t, t - s.end.t, 0.0) for s in p.segments),
    ).id


def parted_at_passages(
    h: PSMHypothesis,
    camera_xy: np.ndarray,
    piece_ids: PassageIds,
    depth: float,
    tolerance: float,
    open_depth: float = math.inf,
) -> PSMHypothesis:
    """A copy of ``h`` whose walls are parted where a passage opens off them (module
    docstring); corner partners are moved to the piece that holds the corner. ``h``
    itself is returned when no wall is parted."""
    cuts = {
        w.id: c
        for w in h.walls
        if (c := passage_cuts(w, h.walls, camera_xy, depth, tolerance, open_depth))
    }
    if not cuts:
        return h
    out = h.copy()
    walls: list[Wall] = []
    pieces: dict[int, list[Wall]] = {}  # parted wall id -> its pieces
    for w in out.walls:
        if w.id not in cuts:
            walls.append(w)
            continue
        bounds = [-math.inf, *cuts[w.id], math.inf]
        k = 0
        for lo, hi in itertools.pairwise(bounds):
            segs = [s for s in w.segments if lo <= 0.5 * (s.start.t + s.end.t) < hi]
            if not segs:
                continue
            piece = Wall(piece_ids.get(w.id, k), w.alpha, w.d, w.cov.copy(), segs, w.tall_width)
            k += 1
            walls.append(piece)
            pieces.setdefault(w.id, []).append(piece)
    for w in walls:
        for s in w.segments:
            for e in (s.start, s.end):
                if e.partner in pieces:
                    e.partner = _nearest_piece(pieces[e.partner], w.point(e.t))
    out.walls = walls
    return out

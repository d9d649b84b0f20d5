"""How far a wall is painted past its indefinite ends (the image projection of the PSM,
paper III and Fig. 8; endpoint types, II-C).

An indefinite end has not been seen, so the wall may go on behind what stands in front of
it: :func:`psmscene.render.project_model` paints the wall's line past such an end wherever
the observation lies in front of it or on it. Two things the model and the map already
know say where it does not go on:

* **another wall of the model that the line meets**: a wall does not run through another
  wall; it ends there (at a corner or a T the camera has not seen yet). The extension stops
  at the first such crossing. Without this, the wall of a side room seen through a door was
  painted on across the corridor in front of it;
* **floor seen on both sides of the line** (:class:`psmscene.psm.floormap.FloorMap`, at
  ``freespace.floor_offset`` from it, the test that refuses a wall room over open floor):
  no wall stands there. Such a stretch is skipped, not a stop: the line may go on beyond a
  doorway. Without this, a pillar's face was painted on as a wall across the open floor.

The two need no new threshold. On the suite's development range (the first 40 scenes and
60 corridors) they raised Plane / Scene accuracy by 0.1 / 0.0 and 0.7 / 0.2 points with
no scene worse by more than 0.2 (CHANGELOG, issue 10).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from psmscene.psm.floormap import FloorMap
from psmscene.psm.model import EndpointType, PSMHypothesis, Wall


@dataclass(frozen=True)
class WallExtensions:
    """Per wall id, where its painted extension may go (module doc).

    ``stops[id]``: the along-line coordinates (low, high) the extensions past the first
    start and the last end may not pass (-inf / inf: none). ``open_spans[id]``: the
    along-line intervals (t0, t1) past its ends over floor seen open, which the extension
    skips."""

    stops: dict[int, tuple[float, float]] = field(default_factory=dict)
    open_spans: dict[int, list[tuple[float, float]]] = field(default_factory=dict)


def _indefinite_ends(w: Wall) -> tuple[bool, bool]:
    return (
        w.segments[0].start.type is EndpointType.INDEFINITE,
        w.segments[-1].end.type is EndpointType.INDEFINITE,
    )


def extension_stops(h: PSMHypothesis) -> dict[int, tuple[float, float]]:
    """Per wall: the first point past each indefinite end where its line meets another
    wall's segment (the along-line coordinate; -inf / inf where it meets none)."""
    out: dict[int, tuple[float, float]] = {}
    for w in h.walls:
        open_lo, open_hi = _indefinite_ends(w)
        lo, hi = -math.inf, math.inf
        if open_lo or open_hi:
            ca, sa = math.cos(w.alpha), math.sin(w.alpha)
            t_lo, t_hi = w.segments[0].start.t, w.segments[-1].end.t
            for o in h.walls:
                if o is w:
                    continue
                cb, sb = math.cos(o.alpha), math.sin(o.alpha)
                along_normal = ca * sb - sa * cb  # n_o . u_w
                if abs(along_normal) < 1e-9:
                    continue  # parallel lines never meet
                t = (o.d - w.d * (ca * cb + sa * sb)) / along_normal
                x, y = w.d * ca - t * sa, w.d * sa + t * ca
                s = -sb * x + cb * y  # where on o's line
                if not any(sg.start.t <= s <= sg.end.t for sg in o.segments):
                    continue
                if open_lo and t < t_lo:
                    lo = max(lo, t)
                elif open_hi and t > t_hi:
                    hi = min(hi, t)
        out[w.id] = (lo, hi)
    return out


def open_cells(h: PSMHypothesis, floor: FloorMap, offset: float) -> dict[int, np.ndarray]:
    """Per wall: which cells of its line past each indefinite end lie over floor seen on
    both sides (at ``offset`` metres from the line), out to the extent of the map."""
    out: dict[int, np.ndarray] = {}
    if floor.grid.size == 0:
        return out
    n_cells = math.ceil(math.hypot(*floor.grid.shape)) + 1
    k = np.arange(n_cells)
    for w in h.walls:
        open_lo, open_hi = _indefinite_ends(w)
        if not (open_lo or open_hi):
            continue
        normal = np.array([math.cos(w.alpha), math.sin(w.alpha)])
        along = np.array([-math.sin(w.alpha), math.cos(w.alpha)])
        cells = np.zeros((2, n_cells), dtype=bool)
        for row, (is_open, t_end, sign) in enumerate(
            ((open_lo, w.segments[0].start.t, -1.0), (open_hi, w.segments[-1].end.t, 1.0))
        ):
            if not is_open:
                continue
            t = t_end + sign * (k + 0.5) * floor.cell  # cell centres past the end
            base = w.d * normal + t[:, None] * along
            cells[row] = floor.seen(base + offset * normal) & floor.seen(base - offset * normal)
        out[w.id] = cells
    return out


def spans_of_cells(cells: np.ndarray, t_low: float, t_high: float, cell: float) -> list:
    """The along-line intervals of the open cells of :func:`open_cells` (row 0 past
    ``t_low``, row 1 past ``t_high``), consecutive cells merged, sorted."""
    spans: list[tuple[float, float]] = []
    for row, (t_end, sign) in enumerate(((t_low, -1.0), (t_high, 1.0))):
        flags = np.concatenate([[False], cells[row], [False]])
        edges = np.flatnonzero(flags[1:] != flags[:-1])  # run starts and ends, in cells
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            t0, t1 = t_end + sign * a * cell, t_end + sign * b * cell
            spans.append((min(t0, t1), max(t0, t1)))
    return sorted(spans)


def wall_extensions(h: PSMHypothesis, floor: FloorMap | None, offset: float) -> WallExtensions:
    """The limits of the walls' painted extensions (module doc); without a floor map, only
    the stops at other walls."""
    spans: dict[int, list[tuple[float, float]]] = {}
    if floor is not None:
        ends = {w.id: (w.segments[0].start.t, w.segments[-1].end.t) for w in h.walls}
        for wid, cells in open_cells(h, floor, offset).items():
            spans[wid] = spans_of_cells(cells, *ends[wid], floor.cell)
    return WallExtensions(extension_stops(h), spans)

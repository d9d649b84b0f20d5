"""Generating PSM hypotheses from vertical-plane features (paper II-F).

* **Wall candidates**: the vertical-plane features of a frame grouped into lines (collinear
  features — a wall seen in pieces between clutter — make one candidate).
* **Simple hypotheses** (first frame, and whenever the set is empty): one wall; two
  parallel walls on opposite sides of the robot (a corridor); two or three walls, each
  meeting its neighbour at a dihedral endpoint (a corner, an intersection).
* **Children** (every ``children_every`` frames): a hypothesis combined with a simple
  hypothesis of the current frame (the walls it lacks are added and joined to its walls
  at dihedral endpoints); and *repairs*: where the camera sees through a wall, the wall
  gets an opening, is shortened, or — if the camera sees through most of it — is removed
  (:func:`repair_violations`).

Physically impossible hypotheses (walls crossing, the robot inside a wall, a wall hiding
what the camera observed) are rejected.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from psmscene.config import FreeSpaceConfig, HypothesisConfig, VisibilityConfig
from psmscene.frames import VerticalPlaneFeature
from psmscene.geometry import (
    along_line,
    angle_difference,
    intersect_lines,
    line_normal,
    normalize_line,
    point_on_line,
    signed_distance,
)
from psmscene.psm.floormap import FloorMap
from psmscene.psm.freespace import FreeSpaceProfile, rays_through_segment, violated_intervals
from psmscene.psm.model import (
    Endpoint,
    EndpointType,
    PSMHypothesis,
    Wall,
    WallSegment,
    validity_problems,
)


@dataclass
class IdSource:
    """Fresh ids for hypotheses and walls: monotone and unbounded, so unique over a run
    (corner partners and duplicate signatures key on wall ids; they never recycle)."""

    next_hypothesis: int = 0
    next_wall: int = 0

    def hypothesis(self) -> int:
        self.next_hypothesis += 1
        return self.next_hypothesis - 1

    def wall(self) -> int:
        self.next_wall += 1
        return self.next_wall - 1


def duplicate_key(h: PSMHypothesis, g: HypothesisConfig) -> tuple:
    """Hypotheses with equal keys are duplicates (II-G: merged, their probabilities add):
    :meth:`PSMHypothesis.signature` with the steps of ``g``."""
    return h.signature(g.duplicate_angle_step, g.duplicate_offset_step, g.duplicate_t_step)


@dataclass(slots=True)
class WallCandidate:
    """A line on the map supported by one or more collinear vertical-plane features."""

    alpha: float
    d: float
    t0: float  # extent of the supporting features along the line
    t1: float
    members: list[int] = field(default_factory=list)  # indices into the frame's features
    support: float = 0.0  # total length of the members, metres
    tall_width: float = 0.0  # m, the longest member seen taller than furniture (0: none)

    @property
    def centre(self) -> np.ndarray:
        return point_on_line(self.alpha, self.d, 0.5 * (self.t0 + self.t1))


def _fit_line(points: np.ndarray, weights: np.ndarray) -> tuple[float, float]:
    """Weighted total-least-squares line through (N, 2) points."""
    w = weights / weights.sum()
    c = w @ points
    q = points - c
    cov = (q * w[:, None]).T @ q
    _, evecs = np.linalg.eigh(cov)
    n = evecs[:, 0]  # normal: smallest eigenvalue
    alpha = math.atan2(n[1], n[0])
    return normalize_line(alpha, float(n @ c))


def wall_candidates(
    features: list[VerticalPlaneFeature], g: HypothesisConfig, max_height: float
) -> list[WallCandidate]:
    """Group the frame's vertical-plane features into lines (longest first). ``max_height``
    is the map's height cap (FeatureConfig.max_height) that tells a capped plane."""
    order = sorted(range(len(features)), key=lambda i: -features[i].length)
    cands: list[WallCandidate] = []
    ends: list[list[np.ndarray]] = []
    for i in order:
        f = features[i]
        if f.length < g.min_candidate_length:
            continue
        if g.physical_priors and f.is_capped(g.cap_margin, max_height):
            continue  # the camera sees above it: not a floor-to-ceiling wall
        for k, c in enumerate(cands):
            if angle_difference(c.alpha, f.alpha) > g.candidate_angle:
                continue
            off = signed_distance(c.alpha, c.d, np.stack([f.start, f.end]))
            if np.max(np.abs(off)) > g.candidate_offset:
                continue
            ends[k].extend([f.start, f.end])
            c.members.append(i)
            c.support += f.length
            c.tall_width = max(c.tall_width, f.tall_width)
            pts = np.stack(ends[k])
            wts = np.repeat([features[j].length for j in c.members], 2)
            c.alpha, c.d = _fit_line(pts, wts)
            t = along_line(c.alpha, c.d, pts)
            c.t0, c.t1 = float(t.min()), float(t.max())
            break
        else:
            alpha, d = normalize_line(f.alpha, f.d)
            t = along_line(alpha, d, np.stack([f.start, f.end]))
            cands.append(
                WallCandidate(alpha, d, float(t.min()), float(t.max()), [i], f.length, f.tall_width)
            )
            ends.append([f.start, f.end])
    cands.sort(key=lambda c: -c.support)
    return cands[: g.max_candidates]


def end_types(
    alpha: float,
    d: float,
    t_ends: np.ndarray,
    outwards: np.ndarray,
    profile: FreeSpaceProfile,
    g: HypothesisConfig,
    fs: FreeSpaceConfig,
) -> list[EndpointType]:
    """Types of wall ends seen in this frame (vectorised over ends and probes): an end is
    *occluding* if the camera sees past it -- points observed behind the wall's line just
    beyond the end, at most of the probes in view that have observations -- else
    *indefinite* (out of view, hidden by something nearer, or nothing observed there)."""
    t_ends = np.asarray(t_ends, dtype=np.float64).reshape(-1)
    if t_ends.size == 0:
        return []
    steps = g.end_probe_step * np.arange(1, g.end_probes + 1)
    t = t_ends[:, None] + np.asarray(outwards, dtype=np.float64).reshape(-1, 1) * steps[None, :]
    pts = point_on_line(alpha, d, t)  # (E, K, 2)
    rel = pts - profile.origin
    r = np.hypot(rel[..., 0], rel[..., 1])
    bins = profile.bin_of(np.arctan2(rel[..., 1], rel[..., 0]))
    total = np.where(bins >= 0, profile.total[np.maximum(bins, 0)], 0)
    informative = total > 0
    inc = np.abs(rel @ line_normal(alpha)) / np.maximum(r, 1e-9)
    margin = (fs.margin + fs.margin_per_m2 * r * r) / np.maximum(inc, fs.min_incidence_cos)
    behind = np.where(informative, profile.count_beyond(np.maximum(bins, 0), r + margin), 0)
    seen = informative & (behind >= fs.min_points) & (behind >= fs.min_share * total)
    n_seen = seen.sum(axis=1)
    occluding = (n_seen > 0) & (2 * n_seen > informative.sum(axis=1))
    return [EndpointType.OCCLUDING if o else EndpointType.INDEFINITE for o in occluding]


def end_type(
    alpha: float,
    d: float,
    t_end: float,
    outward: float,
    profile: FreeSpaceProfile,
    g: HypothesisConfig,
    fs: FreeSpaceConfig,
) -> EndpointType:
    """The type of one wall end (see :func:`end_types`)."""
    return end_types(alpha, d, np.array([t_end]), np.array([outward]), profile, g, fs)[0]


def wall_from_candidate(
    c: WallCandidate,
    wall_id: int,
    profile: FreeSpaceProfile,
    g: HypothesisConfig,
    fs: FreeSpaceConfig,
) -> Wall:
    """A wall over the candidate's extent, ends typed from the free space; with the physical
    priors, an opening wherever this frame sees through the line between its features (two
    wall pieces either side of a junction's gap are one line, but not one segment)."""
    start = Endpoint(c.t0, end_type(c.alpha, c.d, c.t0, -1.0, profile, g, fs))
    end = Endpoint(c.t1, end_type(c.alpha, c.d, c.t1, +1.0, profile, g, fs))
    for e in (start, end):
        if e.type is EndpointType.OCCLUDING:
            e.var = g.endpoint_var
    cov = np.diag([g.wall_alpha_var, g.wall_d_var])
    segment = WallSegment(start, end)
    segments = [segment]
    if g.physical_priors and len(c.members) > 1:
        rays = rays_through_segment(profile, c.alpha, c.d, c.t0, c.t1, fs)
        segments = split_at_intervals(segment, violated_intervals(rays, fs), g)
    return Wall(wall_id, c.alpha, c.d, cov, segments or [segment], c.tall_width)


def split_at_intervals(
    s: WallSegment, intervals: list[tuple[float, float]], g: HypothesisConfig
) -> list[WallSegment]:
    """``s`` with an opening over each interval (occluding ends, the variance of an opening's
    edge); pieces shorter than ``min_wall_length`` are dropped."""
    pieces = [s]
    for ta, tb in intervals:
        next_pieces = []
        for p in pieces:
            if tb < p.start.t or ta > p.end.t:
                next_pieces.append(p)
                continue
            if ta - p.start.t >= g.min_wall_length:
                next_pieces.append(
                    WallSegment(p.start, Endpoint(ta, EndpointType.OCCLUDING, g.opening_edge_var))
                )
            if p.end.t - tb >= g.min_wall_length:
                next_pieces.append(
                    WallSegment(Endpoint(tb, EndpointType.OCCLUDING, g.opening_edge_var), p.end)
                )
        pieces = next_pieces
    return pieces


def _corner(a: Wall, b: Wall, g: HypothesisConfig) -> tuple[float, float, int, int] | None:
    """Where walls a and b could meet at a dihedral corner: (t on a, t on b, end of a, end of b)
    with end 0 = start, 1 = end of the wall's extent; None if not plausible."""
    if angle_difference(a.alpha, b.alpha) < g.min_corner_angle:
        return None
    x = intersect_lines(a.alpha, a.d, b.alpha, b.d)
    if x is None:
        return None
    result = []
    for w in (a, b):
        t = float(along_line(w.alpha, w.d, x))
        lo, hi = w.extent
        length = hi - lo
        # the corner must be near one end: beyond it by at most the gate, or inside the
        # extent by at most a share of the length
        inside = min(g.corner_gate_inside, g.corner_inside_share * length)
        if lo - g.corner_gate <= t <= lo + inside:
            result.append((t, 0))
        elif hi - inside <= t <= hi + g.corner_gate:
            result.append((t, 1))
        else:
            return None
    (ta, ea), (tb, eb) = result
    return ta, tb, ea, eb


def _set_end(w: Wall, which: int, t: float, etype: EndpointType, partner: int | None) -> None:
    """Move the first (which = 0) or last (1) end of ``w`` to ``t``; segments beyond go."""
    if which == 0:
        keep = [s for s in w.segments if s.end.t > t] or w.segments[:1]
        keep[0].start = Endpoint(t, etype, 0.0, partner)
    else:
        keep = [s for s in w.segments if s.start.t < t] or w.segments[-1:]
        keep[-1].end = Endpoint(t, etype, 0.0, partner)
    w.segments = keep


def join_at_corner(a: Wall, b: Wall, g: HypothesisConfig) -> bool:
    """Extend or trim walls a and b to meet at a dihedral endpoint, if plausible."""
    corner = _corner(a, b, g)
    if corner is None:
        return False
    ta, tb, ea, eb = corner
    _set_end(a, ea, ta, EndpointType.DIHEDRAL, b.id)
    _set_end(b, eb, tb, EndpointType.DIHEDRAL, a.id)
    return all(s.end.t - s.start.t > g.min_wall_length for s in a.segments + b.segments)


def _has_dihedral(w: Wall, which: int) -> bool:
    seg = w.segments[0] if which == 0 else w.segments[-1]
    e = seg.start if which == 0 else seg.end
    return e.type is EndpointType.DIHEDRAL


def connect_corners(h: PSMHypothesis, g: HypothesisConfig) -> None:
    """Join every pair of walls of ``h`` whose free ends meet plausibly at a corner."""
    for a, b in itertools.combinations(h.walls, 2):
        corner = _corner(a, b, g)
        if corner is None:
            continue
        _, _, ea, eb = corner
        if _has_dihedral(a, ea) or _has_dihedral(b, eb):
            continue
        join_at_corner(a, b, g)


def _met_at(w: Wall, t: float, others: list[Wall], tol: float) -> Wall | None:
    """The other wall (not parallel to ``w``) with a segment through the point at ``t`` on
    ``w``, if any: the wall ``w`` meets there (a corner or a T-junction)."""
    p = w.point(t)
    for o in others:
        if o.id == w.id or angle_difference(o.alpha, w.alpha) < 0.2:
            continue
        if abs(float(signed_distance(o.alpha, o.d, p[None])[0])) > tol:
            continue
        if o.segment_containing(float(along_line(o.alpha, o.d, p)), tol) is not None:
            return o
    return None


def _abuts(w: Wall, t: float, others: list[Wall], tol: float) -> bool:
    """Does the point at ``t`` on ``w`` lie on a segment of another wall (a T-junction: the
    wall cannot go on through it)?"""
    return _met_at(w, t, others, tol) is not None


def _joins_two_walls(w: Wall, others: list[Wall], g: HypothesisConfig) -> bool:
    """``w`` runs between two parallel walls on different lines, each at least
    ``min_bounded_wall_length`` long and seen taller than furniture: the side of a jog or a
    recess in a wall. (A pillar's side face meets the wall and the pillar's short front; a
    wardrobe's, a front whose top is seen.)"""
    tol = g.abut_tolerance
    a = _met_at(w, w.segments[0].start.t, others, tol)
    b = _met_at(w, w.segments[-1].end.t, others, tol)
    if a is None or b is None or a.id == b.id or angle_difference(a.alpha, b.alpha) > 0.2:
        return False
    lo, hi = b.extent
    offset = abs(float(signed_distance(a.alpha, a.d, b.point(0.5 * (lo + hi))[None])[0]))
    return offset >= tol and _tall_and_wide(a, g) and _tall_and_wide(b, g)


def _tall_and_wide(w: Wall, g: HypothesisConfig) -> bool:
    """``w`` is seen taller than furniture and is wider than a pillar
    (``min_bounded_wall_length``); with ``tall_by_width`` the plane seen tall must itself be
    that wide, not only the line it lies on."""
    need = g.min_bounded_wall_length
    wide = w.tall_width >= need if g.tall_by_width else True
    return w.tall and wide and _span(w) >= need


def is_short_and_bounded(
    w: Wall,
    g: HypothesisConfig,
    fs: FreeSpaceConfig,
    others: list[Wall] | None = None,
    profile: FreeSpaceProfile | None = None,
    floor: FloorMap | None = None,
) -> bool:
    """A wall whose extent is shorter than ``min_bounded_wall_length`` and cannot grow to it:
    a pillar or furniture face, not a wall. An end cannot move when it is dihedral or
    occluding, when it abuts another wall (it cannot go on through it), or -- given this
    frame's ``profile`` -- when the camera sees through the line where the wall would have to
    continue to reach that length, or (given the ``floor`` seen so far) when floor was seen on
    both sides of that line."""
    if not w.segments:
        return True
    first, last = w.segments[0].start, w.segments[-1].end
    need = g.min_bounded_wall_length
    length = last.t - first.t
    if length >= need:
        return False
    tol = g.abut_tolerance
    for e, outward in ((first, -1.0), (last, 1.0)):
        if e.type is not EndpointType.INDEFINITE or _abuts(w, e.t, others or [], tol):
            continue
        if profile is not None:
            lo, hi = sorted((e.t, e.t + outward * (need - length)))
            rays = rays_through_segment(profile, w.alpha, w.d, lo, hi, fs)
            if rays.violated.any():
                continue  # the space it would need is seen to be free now
            lo, hi = sorted((e.t + outward * fs.floor_end_gap, e.t + outward * (need - length)))
            if floor is not None and floor.open_across(
                w.alpha, w.d, lo, hi, fs.floor_offset, fs.floor_min_share
            ):
                continue  # ... or floor was seen on both sides of it before
        return False
    # both ends bounded: a pillar or furniture face, unless it is the side of a jog or recess
    return not (g.jog_sides and others and _joins_two_walls(w, others, g))


def _open_limits(
    w: Wall, profile: FreeSpaceProfile | None, fs: FreeSpaceConfig | None
) -> tuple[float, float]:
    """How far ``w``'s line can go on beyond its first and last ends: given this frame's
    ``profile``, to the first place beyond the end where the camera sees through the line;
    else without bound. (Not "to the nearest other wall": the other wall may be the very
    furniture face the stacked-wall rule is to find.)"""
    lo_c, hi_c = w.extent
    lo, hi = -math.inf, math.inf
    if profile is None or fs is None:
        return lo, hi
    for t0, t1, side in ((lo_c - fs.max_range, lo_c, -1), (hi_c, hi_c + fs.max_range, 1)):
        rays = rays_through_segment(profile, w.alpha, w.d, t0, t1, fs)
        seen = rays.t[rays.violated]
        if seen.size:
            if side < 0:
                lo = float(seen.max())
            else:
                hi = float(seen.min())
    return lo, hi


def _on_line_of(a: Wall, b: Wall, t: float, same: bool) -> float:
    """b's along-line coordinate ``t`` (possibly infinite) as a coordinate on a's line
    (``same``: the two lines run the same way)."""
    if math.isinf(t):
        return t if same else -t
    return float(along_line(a.alpha, a.d, b.point(t)))


def _in_gap(near: Wall, far: Wall, tol: float) -> bool:
    """``far``'s seen extent lies within ``near``'s (up to ``tol``) with its middle in an
    opening of ``near`` (between two of its segments): the near wall goes on either side
    of the far one, as the two sides of a recess do. Furniture in front of a wall is the
    other way round: the wall (far) is seen either side of the furniture (near)."""
    if len(near.segments) < 2 or not far.segments:
        return False
    t = np.sort(along_line(near.alpha, near.d, far.point(np.array(far.extent))))
    lo, hi = near.extent
    if t[0] < lo - tol or t[1] > hi + tol:
        return False
    mid = 0.5 * float(t[0] + t[1])
    return any(s.end.t <= mid <= n.start.t for s, n in itertools.pairwise(near.segments))


def _span(w: Wall) -> float:
    """Length of ``w``'s extent, first start to last end."""
    lo, hi = w.extent
    return float(hi - lo)


def _gap_to(t: float, lo: float, hi: float) -> float:
    """Distance from ``t`` to the interval [lo, hi] (0 inside)."""
    return max(lo - t, t - hi, 0.0)


def _recess_past(
    near_seen: tuple[float, float], far_seen: tuple[float, float], t_cam: float
) -> bool:
    """Of two stacked walls (their seen extents on one line, the camera at ``t_cam`` along
    it), is the nearer both the longer and the one seen nearer the camera? Then the farther
    is the back of a recess seen past the near wall's end (a corridor wall, then its
    recess); furniture is the other way round: shorter than the wall behind it, which is
    seen before it."""
    longer = near_seen[1] - near_seen[0] > far_seen[1] - far_seen[0]
    return longer and _gap_to(t_cam, *near_seen) < _gap_to(t_cam, *far_seen)


def _far_end_meets_room_wall(
    near: Wall, far: Wall, walls: Sequence[Wall], camera_xy: np.ndarray, reach: float
) -> bool:
    """Does the end of ``far`` away from ``near`` run into a wall of ``walls`` that goes on
    more than ``reach`` past ``near``'s line into the room (to the camera's side)? A wall
    crossing ``far``'s line within ``reach`` of that end, and seen within ``reach`` of the
    crossing. The back of a recess ends at the recess's side, which goes no further than
    the line of the wall the recess is cut into; a wall that goes on into the room makes the
    far wall the room's own wall, and the near plane furniture standing in front of it.
    (Whether or not the hypothesis joins the two at a corner.)"""
    if not far.segments or not near.segments:
        return False
    far_ends = np.array(far.extent)
    t_on_near = along_line(near.alpha, near.d, far.point(far_ends))
    lo, hi = near.extent
    t_end = float(far_ends[int(np.argmax(np.abs(t_on_near - 0.5 * (lo + hi))))])
    side = math.copysign(1.0, float(signed_distance(near.alpha, near.d, camera_xy[None, :2])[0]))
    for p in walls:
        if p is near or p is far or not p.segments:
            continue
        if angle_difference(p.alpha, far.alpha) < math.pi / 4:
            continue  # not across the far wall's line
        x = intersect_lines(p.alpha, p.d, far.alpha, far.d)
        if x is None or abs(float(along_line(far.alpha, far.d, x[None])[0]) - t_end) > reach:
            continue
        if _gap_to(float(along_line(p.alpha, p.d, x[None])[0]), *p.extent) > reach:
            continue  # seen only far from the crossing
        reached = signed_distance(near.alpha, near.d, p.point(np.array(p.extent))) * side
        if float(np.max(reached)) > reach:
            return True
    return False


def _floor_open_between(
    a: Wall, b: Wall, lo: float, hi: float, floor: FloorMap, fs: FreeSpaceConfig
) -> bool:
    """Floor seen on both sides of both lines over the stretch [lo, hi] of a's line (and
    its projection on b's): neither wall goes on there."""
    ends = a.point(np.array([lo + fs.floor_end_gap, hi - fs.floor_end_gap]))
    tb = np.sort(along_line(b.alpha, b.d, ends))
    return floor.open_across(
        a.alpha, a.d, lo + fs.floor_end_gap, hi - fs.floor_end_gap,
        fs.floor_offset, fs.floor_min_share,
    ) and floor.open_across(
        b.alpha, b.d, float(tb[0]), float(tb[1]), fs.floor_offset, fs.floor_min_share
    )  # fmt: skip


def _stands_behind(
    walls: Sequence[Wall],
    alpha: np.ndarray,
    mid: np.ndarray,
    cam: np.ndarray,
    g: HypothesisConfig,
) -> np.ndarray:
    """(W, K) bool: could the plane k (line angle ``alpha[k]``, extent's middle ``mid[k]``)
    stand close behind wall w, as seen from ``cam`` -- parallel, farther from the camera,
    between ``candidate_offset`` (the same plane) and ``min_wall_separation`` away?"""
    wa = np.array([w.alpha for w in walls])
    wd = np.array([w.d for w in walls])
    cos_w, sin_w = np.cos(wa), np.sin(wa)
    side = np.sign(cam[0] * cos_w + cam[1] * sin_w - wd)  # (W,) the camera's side of each
    off = (mid[None, :, 0] * cos_w[:, None] + mid[None, :, 1] * sin_w[:, None] - wd[:, None]) * (
        side[:, None]
    )  # (W, K) offset of each plane's middle from each wall, the camera's side > 0
    diff = np.abs(np.remainder(wa[:, None] - alpha[None, :] + np.pi / 2, np.pi) - np.pi / 2)
    return (
        (diff <= g.candidate_angle) & (off > -g.min_wall_separation) & (off < -g.candidate_offset)
    )


def observed_walls(
    candidates: list[WallCandidate],
    profile: FreeSpaceProfile,
    g: HypothesisConfig,
    fs: FreeSpaceConfig,
    near: Sequence[Wall],
) -> list[Wall]:
    """The frame's wall candidates (:func:`wall_candidates`) as walls (ids -1, -2, ...): the
    planes this frame sees that could be walls, for :func:`stacked_walls`' ``behind``. Only
    those that could stand close behind one of ``near`` (:func:`_stands_behind`) are made:
    the others cannot make a wall furniture."""
    walls = [w for w in near if w.segments]
    if not candidates or not walls:
        return []
    alpha = np.array([c.alpha for c in candidates])
    mid = np.stack([c.centre for c in candidates])
    ok = _stands_behind(walls, alpha, mid, profile.origin, g).any(axis=0)
    return [
        wall_from_candidate(c, -1 - k, profile, g, fs) for k, c in enumerate(candidates) if ok[k]
    ]


def stacked_walls(
    walls: Sequence[Wall],
    camera_xy: np.ndarray,
    g: HypothesisConfig,
    floor: FloorMap | None = None,
    fs: FreeSpaceConfig | None = None,
    profile: FreeSpaceProfile | None = None,
    behind: Sequence[Wall] = (),
) -> list[int]:
    """Ids of walls standing close in front of a parallel one of ``walls`` (as seen from the
    camera) over an overlapping stretch: two walls that near, one behind the other, are not
    architecture -- the nearer is furniture against the wall (a cabinet, a wardrobe).
    ``behind`` are planes seen in this frame (:func:`observed_walls`): a wall of ``walls``
    standing close in front of one of them, and seen no longer than it, is furniture too,
    whether or not the walls hold that plane (a hypothesis cannot keep a wardrobe's face by
    leaving out the wall seen beside it; a short plane glimpsed past a wall's end, through
    an opening, is no proof against the wall); they are never themselves reported.

    An indefinite end may go on behind clutter, so it counts as open -- but not (given this
    frame's ``profile``) past where the camera sees through its line, nor across a stretch
    where (given the ``floor`` seen so far) floor was seen on both sides of both lines: two
    walls either side of a corridor or of a recess, nearly in line, are not one behind the
    other. Nor are two walls stacked when the nearer has a segment longer than furniture
    (``furniture_max_length``: a jog in the wall line) or when the farther is seen in an
    opening of the nearer (``recess_not_stacked``: the back of a recess, near-far-near)."""
    out: list[int] = []
    cam = np.asarray(camera_xy, dtype=np.float64)[None, :2]
    pairs: Iterable[tuple[Wall, Wall]] = itertools.combinations(walls, 2)
    near_walls = [w for w in walls if w.segments]
    if behind and near_walls:
        mid = np.stack([o.point(np.array([0.5 * sum(o.extent)]))[0] for o in behind])
        ok = _stands_behind(near_walls, np.array([o.alpha for o in behind]), mid, cam[0], g)
        seen = [(near_walls[i], behind[k]) for i, k in zip(*np.nonzero(ok), strict=True)]
        pairs = itertools.chain(pairs, seen)
    observed = {id(o) for o in behind}
    for a, b in pairs:
        if (
            angle_difference(a.alpha, b.alpha) > g.candidate_angle
            or not a.segments
            or not b.segments
        ):
            continue
        sa = float(signed_distance(a.alpha, a.d, cam)[0])
        # b's extent on a's line, and b's offset from a's line (on the camera's side > 0)
        ends_b = b.point(np.array(b.extent))
        off = signed_distance(a.alpha, a.d, ends_b) * math.copysign(1.0, sa)
        if np.any(off * off[::-1] < 0):  # b crosses a's line: not stacked
            continue
        sep = float(np.mean(off))
        if sep == 0.0 or abs(sep) >= g.min_wall_separation or not (sep < 0 or sep < abs(sa)):
            continue  # in line, too far apart, or b beyond the camera: neither in front
        # extents, open where an end is indefinite (the wall may go on behind clutter), up to
        # where the camera sees through the line
        tb = along_line(a.alpha, a.d, ends_b)
        same = bool(tb[0] <= tb[1])
        b_open = (
            b.segments[0].start.type is EndpointType.INDEFINITE,
            b.segments[-1].end.type is EndpointType.INDEFINITE,
        )
        b_start, b_end = _open_limits(b, profile, fs) if any(b_open) else (0.0, 0.0)
        b_first = _on_line_of(a, b, b_start, same) if b_open[0] else None
        b_last = _on_line_of(a, b, b_end, same) if b_open[1] else None
        if not same:
            b_first, b_last = b_last, b_first
        b_lo_c, b_hi_c = float(tb.min()), float(tb.max())
        b_lo = b_lo_c if b_first is None else b_first
        b_hi = b_hi_c if b_last is None else b_last
        lo_c, hi_c = a.extent
        a_open = (
            a.segments[0].start.type is EndpointType.INDEFINITE,
            a.segments[-1].end.type is EndpointType.INDEFINITE,
        )
        a_lim = _open_limits(a, profile, fs) if any(a_open) else (lo_c, hi_c)
        lo = a_lim[0] if a_open[0] else lo_c
        hi = a_lim[1] if a_open[1] else hi_c
        overlap = min(hi, b_hi) - max(lo, b_lo)
        if overlap < g.stack_min_overlap:
            continue
        gap_lo, gap_hi = min(hi_c, b_hi_c), max(lo_c, b_lo_c)  # between the seen extents
        if (
            floor is not None
            and fs is not None
            and gap_hi - gap_lo > g.stack_min_overlap
            and _floor_open_between(a, b, gap_lo, gap_hi, floor, fs)
        ):
            continue  # the open ends would have to cross floor seen on both sides
        # sep > 0 (and within the camera's distance): b between the camera and a; sep < 0:
        # a between the camera and b
        near, far = (b, a) if sep > 0 else (a, b)
        if id(near) in observed:
            continue  # a plane seen this frame is evidence, not a wall to drop
        if max(sg.length for sg in near.segments) > g.furniture_max_length:
            continue  # a stretch longer than furniture: a jog in the wall line, both walls
        if g.recess_not_stacked and _in_gap(near, far, g.stack_min_overlap):
            continue  # near-far-near: the far wall is the back of a recess in the near one
        if g.tall_not_furniture and _tall_and_wide(near, g):
            continue  # seen taller than furniture, and wider than a pillar: architecture
        a_seen, b_seen = (lo_c, hi_c), (b_lo_c, b_hi_c)
        near_seen, far_seen = (b_seen, a_seen) if near is b else (a_seen, b_seen)
        if id(far) in observed and (near_seen[1] - near_seen[0] > far_seen[1] - far_seen[0]):
            continue  # a plane seen this frame, shorter than the wall: not proof enough
        if (
            g.recess_past_wall
            and _recess_past(near_seen, far_seen, float(along_line(a.alpha, a.d, cam)[0]))
            and not (
                g.recess_must_close
                and _far_end_meets_room_wall(near, far, walls, cam[0], g.min_wall_separation)
            )
        ):
            continue  # near-far, the near the longer: a wall with a recess beyond its end
        out.append(near.id)
    return out


def is_consistent(
    h: PSMHypothesis,
    profile: FreeSpaceProfile,
    floor: FloorMap | None,
    g: HypothesisConfig,
    fs: FreeSpaceConfig,
    vis: VisibilityConfig,
    behind: Sequence[Wall] = (),
) -> bool:
    """Physically possible (model.validity_problems), no short bounded walls, no furniture
    face (:func:`stacked_walls`, against the planes ``behind`` seen this frame too), and
    hiding nothing the camera observed."""
    if validity_problems(h, profile.origin, vis):
        return False
    if not g.physical_priors:
        return True
    if any(is_short_and_bounded(w, g, fs, h.walls, profile, floor) for w in h.walls):
        return False
    if stacked_walls(h.walls, profile.origin, g, floor, fs, profile, behind):
        return False
    for w in h.walls:
        for s in w.segments:
            rays = rays_through_segment(profile, w.alpha, w.d, s.start.t, s.end.t, fs)
            if violated_intervals(rays, fs):
                return False
    return True


def _without_furniture_faces(
    walls: list[Wall],
    profile: FreeSpaceProfile,
    floor: FloorMap | None,
    g: HypothesisConfig,
    fs: FreeSpaceConfig,
) -> list[Wall]:
    """The frame's candidate walls less those standing close in front of a parallel one
    (:func:`stacked_walls` on the pair): seen together, the nearer plane is the face of
    furniture against the wall (a wardrobe, a shelf), so no hypothesis proposes it."""
    front = set(stacked_walls(walls, profile.origin, g, floor, fs, profile))
    return [w for w in walls if w.id not in front]


def simple_hypotheses(
    candidates: list[WallCandidate],
    profile: FreeSpaceProfile,
    floor: FloorMap | None,
    ids: IdSource,
    frame_index: int,
    g: HypothesisConfig,
    fs: FreeSpaceConfig,
    vis: VisibilityConfig,
) -> list[PSMHypothesis]:
    """The simple hypotheses of a frame (paper II-F): one wall, two parallel walls, or two
    or three walls joined at dihedral endpoints; only the physically consistent ones."""
    walls = [wall_from_candidate(c, ids.wall(), profile, g, fs) for c in candidates]
    cam = profile.origin
    if g.physical_priors and g.furniture_candidates:
        walls = _without_furniture_faces(walls, profile, floor, g, fs)
    sets: list[list[Wall]] = [[w.copy()] for w in walls]
    n = len(walls)
    for i, j in itertools.combinations(range(n), 2):
        a, b = walls[i], walls[j]
        if angle_difference(a.alpha, b.alpha) <= g.candidate_angle:
            sa = float(signed_distance(a.alpha, a.d, cam[None])[0])
            sb = float(signed_distance(b.alpha, b.d, cam[None])[0])
            sep = abs(sa - sb * math.cos(a.alpha - b.alpha))
            if sa * sb * math.cos(a.alpha - b.alpha) < 0 and sep >= g.min_corridor_width:
                sets.append([a.copy(), b.copy()])
            continue
        ac, bc = a.copy(), b.copy()
        if join_at_corner(ac, bc, g):
            sets.append([ac, bc])
    for i, j, k in itertools.permutations(range(n), 3):
        if i > k:  # a chain and its reverse are the same hypothesis
            continue
        a, b, c = walls[i].copy(), walls[j].copy(), walls[k].copy()
        ab = _corner(a, b, g)
        bc = _corner(b, c, g)
        if ab is None or bc is None or ab[3] == bc[2]:
            continue  # the middle wall must meet its neighbours at opposite ends
        if join_at_corner(a, b, g) and join_at_corner(b, c, g):
            sets.append([a, b, c])
    out: list[PSMHypothesis] = []
    seen: set[tuple] = set()
    for ws in sets:
        h = PSMHypothesis(ids.hypothesis(), ws, 0.0, None, frame_index)
        sig = duplicate_key(h, g)
        if sig in seen or not is_consistent(h, profile, floor, g, fs, vis):
            continue
        seen.add(sig)
        out.append(h)
        if len(out) >= g.max_simple:
            break
    return out


def _similar(w: Wall, other: Wall, g: HypothesisConfig) -> bool:
    """Two walls on (nearly) the same line near w's extent."""
    if angle_difference(w.alpha, other.alpha) > g.candidate_angle:
        return False
    lo, hi = w.extent
    pts = point_on_line(w.alpha, w.d, np.array([lo, hi]))
    return bool(np.max(np.abs(signed_distance(other.alpha, other.d, pts))) <= g.candidate_offset)


def combine(
    parent: PSMHypothesis,
    simple: PSMHypothesis,
    profile: FreeSpaceProfile,
    floor: FloorMap | None,
    ids: IdSource,
    frame_index: int,
    g: HypothesisConfig,
    fs: FreeSpaceConfig,
    vis: VisibilityConfig,
    behind: Sequence[Wall] = (),
) -> PSMHypothesis | None:
    """A child of ``parent`` with the walls of ``simple`` that it lacks (paper II-F), joined
    to its walls at dihedral endpoints; None if nothing new or not consistent (``behind``:
    :func:`is_consistent`)."""
    new_walls = [w for w in simple.walls if not any(_similar(w, pw, g) for pw in parent.walls)]
    if not new_walls:
        return None
    child = parent.copy()
    child.id = ids.hypothesis()
    child.parent = parent.id
    child.born = frame_index
    added = {w.id for w in new_walls}
    for w in new_walls:
        nw = w.copy()
        # corners with walls the child did not take are re-made against the child's walls
        for seg in nw.segments:
            for e in (seg.start, seg.end):
                if e.type is EndpointType.DIHEDRAL and e.partner not in added:
                    e.type, e.partner = EndpointType.INDEFINITE, None
        child.walls.append(nw)
    connect_corners(child, g)
    child.update_dihedral_endpoints()
    if g.physical_priors and g.furniture_in_front:
        _drop_furniture_in_front(child, added, profile, g, floor, fs)
    if g.physical_priors and g.bounded_in_child:
        _drop_bounded_by_new(child, added, profile, g, floor, fs)
    if not is_consistent(child, profile, floor, g, fs, vis, behind):
        return None
    return child


def _drop_furniture_in_front(
    child: PSMHypothesis,
    added: set[int],
    profile: FreeSpaceProfile,
    g: HypothesisConfig,
    floor: FloorMap | None = None,
    fs: FreeSpaceConfig | None = None,
) -> None:
    """A new wall found close behind a parallel wall of the parent (stacked_walls) shows
    the parent's wall to be furniture in front of it: the child keeps the new wall and drops
    the old one (its corners become occluding). A new wall in front of an old one is not
    touched (the child is then inconsistent: the new wall is the furniture)."""
    nearer = [
        i
        for i in stacked_walls(child.walls, profile.origin, g, floor, fs, profile)
        if i not in added
    ]
    if nearer:
        _drop_walls(child, set(nearer), g)


def _drop_walls(child: PSMHypothesis, gone: set[int], g: HypothesisConfig) -> None:
    """Remove the furniture faces ``gone`` from ``child``; corners joined to them lose their
    partner (:func:`_hidden_by_furniture`)."""
    child.walls = [w for w in child.walls if w.id not in gone]
    for w in child.walls:
        for s in w.segments:
            for e in (s.start, s.end):
                if e.type is EndpointType.DIHEDRAL and e.partner in gone:
                    _hidden_by_furniture(e, g)


def _hidden_by_furniture(e: Endpoint, g: HypothesisConfig) -> None:
    """A wall's corner with a plane now known to be furniture (or a pillar's face): the
    wall goes on behind it, out of sight, so the end is indefinite (the next frame types it
    occluding where the camera sees past it, II-E) -- with ``furniture_corner_indefinite``;
    else occluding, as if the camera saw the wall end there."""
    e.partner = None
    if g.furniture_corner_indefinite:
        e.type = EndpointType.INDEFINITE
    else:
        e.type, e.var = EndpointType.OCCLUDING, g.endpoint_var


def _drop_bounded_by_new(
    child: PSMHypothesis,
    added: set[int],
    profile: FreeSpaceProfile,
    g: HypothesisConfig,
    floor: FloorMap | None,
    fs: FreeSpaceConfig,
) -> None:
    """A parent's wall that the child's new walls show to be short and bounded (its open
    end meets a new wall: it cannot go on through it) is a pillar or furniture face: the
    child drops it (its corners become occluding) rather than being rejected for it."""
    new = [w for w in child.walls if w.id in added]
    old = [w for w in child.walls if w.id not in added]
    tol = g.abut_tolerance
    gone = {
        w.id
        for w in old
        if w.segments
        and _span(w) < g.min_bounded_wall_length
        and any(
            e.type is EndpointType.INDEFINITE and _abuts(w, e.t, new, tol)
            for e in (w.segments[0].start, w.segments[-1].end)
        )  # only an open end meeting a new wall can have become bounded
        and is_short_and_bounded(w, g, fs, child.walls, profile, floor)
        and not is_short_and_bounded(w, g, fs, old, profile, floor)
    }
    if gone:
        _drop_walls(child, gone, g)


def repair_violations(
    h: PSMHypothesis,
    profile: FreeSpaceProfile,
    floor: FloorMap | None,
    ids: IdSource,
    frame_index: int,
    g: HypothesisConfig,
    fs: FreeSpaceConfig,
    behind: Sequence[Wall] = (),
) -> PSMHypothesis | None:
    """If the camera sees through walls of ``h`` (or a wall turned out short and bounded,
    or the face of furniture in front of another wall or of a plane ``behind`` seen this
    frame: :func:`stacked_walls`), the repaired child; else None.

    A violated interval of a segment becomes an opening (the segment is split, the new ends
    occluding); at a segment's end it shortens the segment; if it covers more than
    ``max_violated_share`` of the rays that cross the segment, the segment is removed (a
    wall without segments is removed). Dihedral partners of removed ends become occluding.
    """
    if not g.physical_priors:
        return None
    changed = False
    child = h.copy()
    for w in child.walls:
        new_segments: list[WallSegment] = []
        for s in w.segments:
            rays = rays_through_segment(profile, w.alpha, w.d, s.start.t, s.end.t, fs)
            intervals = violated_intervals(rays, fs)
            if not intervals:
                new_segments.append(s)
                continue
            changed = True
            n_bad = int(rays.violated.sum())
            if n_bad > g.max_violated_share * max(rays.bins.size, 1):
                continue  # the camera sees through most of it: drop the segment
            new_segments.extend(split_at_intervals(s, intervals, g))
        w.segments = new_segments
    stacked = set(stacked_walls(child.walls, profile.origin, g, floor, fs, profile, behind))
    furniture: set[int] = set()
    for w in child.walls:
        if w.segments and (
            is_short_and_bounded(w, g, fs, child.walls, profile, floor) or w.id in stacked
        ):
            w.segments = []
            furniture.add(w.id)
            changed = True
    if not changed:
        return None
    child.walls = [w for w in child.walls if w.segments]
    kept = {w.id: w for w in child.walls}
    for w in child.walls:
        for s in w.segments:
            for e in (s.start, s.end):
                if e.type is EndpointType.DIHEDRAL and e.partner is not None:
                    partner = kept.get(e.partner)
                    x = None if partner is None else _partner_has_end_at(partner, w, e)
                    if x:
                        continue
                    if e.partner in furniture:
                        _hidden_by_furniture(e, g)
                    else:  # the partner was seen through: the camera sees the corner open
                        e.type, e.partner, e.var = EndpointType.OCCLUDING, None, g.endpoint_var
    child.id = ids.hypothesis()
    child.parent = h.id
    child.born = frame_index
    return child


def _partner_has_end_at(partner: Wall, w: Wall, e: Endpoint) -> bool:
    """Does ``partner`` still have a dihedral end joined to wall ``w`` near endpoint ``e``?"""
    p = point_on_line(w.alpha, w.d, e.t)
    for s in partner.segments:
        for pe in (s.start, s.end):
            if pe.type is EndpointType.DIHEDRAL and pe.partner == w.id:
                q = point_on_line(partner.alpha, partner.d, pe.t)
                if float(np.hypot(*(p - q))) < 0.2:
                    return True
    return False

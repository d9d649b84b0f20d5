"""Per-frame feature extraction: vertical-plane and point-set features (paper II-D, Fig. 3).

:func:`extract_features` assigns every valid pixel of the working grid exactly one
:class:`~psmscene.frames.PixelKind`:

1. **GROUND**: the ground stage's mask, plus the pixels it missed whose local height is
   within ``ground_band`` (2 cm) of the plane, above or below: they are explained by the
   ground plane within its tolerance. The band is kept narrow on purpose: a wider one
   (the 5 cm ``min_height``) would take the bottom of every box, bin and wall as ground;
   on the synthetic scenes the ground stage's mask leaves less than 0.1 % of the true
   ground out and all of that within 2 cm. Points farther below the plane (a step down, a
   reflection) are *not* ground: they stay in the pool below.
2. **CEILING**: local height above ``max_height``; or, when a ceiling lower than that is in
   view (a peak of the height histogram of the points more than ``ceiling_margin``
   above the camera, 6 cm wide, holding ``ceiling_min_share`` of them and
   ``ceiling_prominence`` times the points of the windows just below and above it: a
   plane at one height, not the band of a wall cut by the top of the view), at or above
   that peak less ``ceiling_tolerance``.
3. **VERTICAL**: the rest go to the ground-plane map in the *world* frame (x, y of
   ``world_from_camera``; height z is the local height). The points at least
   ``min_height`` above the ground are binned into ``map_cell`` cells (5 cm: on the
   synthetic scenes as accurate as 3 cm, with about half the cells for J-linkage). A
   cell's weight is its point count times ``min(1, extent / cell_full_extent)`` with
   ``extent = sqrt(12 var(z))`` (the height span of a uniform stack): walls stack many
   points over a large height, a box top puts a few points at one height in each cell.
   Cells with fewer than ``min_cell_points`` points or an extent below ``min_cell_extent``
   are not fed to J-linkage (:func:`psmscene.features.jlinkage.fit_line_segments`, on the
   cells' mean x, y). Collinear segments of the frame are then merged
   (:func:`merge_collinear`) when the gap between them is at most ``max_segment_gap``, or
   when it is *occluded*: along the bearings across the gap, something in front of the
   line reaches up to the top of the view, or sparse points lie on the line itself. They
   are kept apart when free space is seen through the gap (points beyond the line), and
   also when a low occluder leaves the top of the view open with nothing on the line
   there (a doorway behind a bin whose far side is beyond the depth range).
   A pixel belongs to a segment when its map point lies within the line inlier distance
   (``line_inlier_distance + line_inlier_distance_per_m2 r^2``, r = range from the camera
   on the map, as in J-linkage) of the line and within the segment's extent plus one
   cell (for a sensor noisier than the config's depth model by a factor k > 1, measured by
   :mod:`psmscene.noise`, the per-m^2 term is k times larger, in J-linkage too: its
   band-from-a-blob RMS test would otherwise drop a far wall's noisy strip; with
   ``line_band_allows_noise`` that test also keeps a line whose cells scatter by no more
   than the depth noise ``pose.depth_sigma_per_m2 r^2`` times k, which beyond about 4.8 m is
   more than it allows of the inlier distance); a pixel near
   two segments (a corner) goes to the nearer line. Each feature's line is refitted (total
   least squares) on its pixels' map points; its endpoints are the extreme projections of
   those points. Features with fewer than ``min_line_inliers``
   pixels or shorter than ``min_segment_length`` after that give their pixels back. Each
   feature leaves extraction finished, with its ``top`` (98th percentile of its points'
   heights) and ``visible_top`` (the lower of the heights at which the image's top row cuts
   the vertical lines over its two ends): the hypothesis stage tells a low piece of
   furniture from a wall by them (paper II-F, our prior).
4. **POINT_SET / NOISE**: the remaining pixels are clustered on the image grid
   (:func:`psmscene.features.clusters.cluster_grid`, ``cluster_distance``). A cluster of n
   working-grid points stands for ``n * stride**2`` full-resolution pixels; when that is
   more than ``min_point_set_points`` (the paper's 100) it is a point-set feature
   c = (x, y, P), (x, y) the map projection of the 3-D mean; the rest are NOISE.

The world frame of the features is the one of ``world_from_camera``: with an identity
robot pose it is the frame's local frame.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from psmscene.camera import grid_points
from psmscene.config import FeatureConfig
from psmscene.features.clusters import cluster_grid, full_resolution_count
from psmscene.features.jlinkage import (
    JLinkageParams,
    LineFit,
    LineSegment2D,
    fit_line_segments,
    point_thresholds,
)
from psmscene.frames import (
    CameraIntrinsics,
    FrameFeatures,
    GroundPlane,
    PixelKind,
    PointSetFeature,
    VerticalPlaneFeature,
)
from psmscene.geometry import angle_difference, normalize_line
from psmscene.jit import nb

__all__ = ["LineFitter", "MapSegment", "extract_features", "merge_collinear"]

#: a replacement line fitter: (cell_xy (K, 2), weights (K,), rng, camera xy (2,)) -> LineFit
LineFitter = Callable[[np.ndarray, np.ndarray, np.random.Generator, np.ndarray], LineFit]

_MAX_DENSE_CELLS = 4_000_000  # larger map extents use np.unique instead of a dense grid


@dataclass(slots=True)
class MapSegment:
    """A line segment on the map during extraction: line, extent and its map cells."""

    alpha: float
    d: float
    t0: float  # along-line extent, geometry.along_line coordinates
    t1: float
    cells: np.ndarray  # indices into the cell arrays (J-linkage input)
    weight: float

    def endpoints(self) -> tuple[np.ndarray, np.ndarray]:
        n = np.array([math.cos(self.alpha), math.sin(self.alpha)])
        u = np.array([-n[1], n[0]])
        return self.d * n + self.t0 * u, self.d * n + self.t1 * u


def _tls(xy: np.ndarray, w: np.ndarray | None = None) -> tuple[float, float]:
    """Weighted total-least-squares line (alpha, d), normalised (closed form, atan2).

    psm/generate.py fits its candidate lines by eigh instead; the two formulas differ in
    the last bits on almost every input, so one cannot replace the other without changing
    the outputs (both kept on purpose)."""
    p = np.asarray(xy, dtype=np.float64)
    ww = np.ones(len(p)) if w is None else np.asarray(w, dtype=np.float64)
    sw = float(ww.sum())
    m = (ww @ p) / sw
    q = p - m
    c = (q * ww[:, None]).T @ q / sw
    major = 0.5 * math.atan2(2.0 * c[0, 1], c[0, 0] - c[1, 1])
    alpha = major + 0.5 * math.pi
    d = m[0] * math.cos(alpha) + m[1] * math.sin(alpha)
    return normalize_line(alpha, float(d))


def _along(alpha: float, xy: np.ndarray) -> np.ndarray:
    return -xy[:, 0] * math.sin(alpha) + xy[:, 1] * math.cos(alpha)


def _segment_from_cells(cells: np.ndarray, cell_xy: np.ndarray, cell_w: np.ndarray) -> MapSegment:
    alpha, d = _tls(cell_xy[cells], cell_w[cells])
    t = _along(alpha, cell_xy[cells])
    return MapSegment(alpha, d, float(t.min()), float(t.max()), cells, float(cell_w[cells].sum()))


@nb.njit(cache=True)
def _gap_bin(
    vx: float, vy: float, nx: float, ny: float, d_rel: float, tc: float, g0: float, scale: float
) -> tuple[int, float]:
    """(bin, ray parameter at the line) of a horizontal ray direction; bin -1: misses."""
    den = vx * nx + vy * ny
    if den * d_rel <= 0.0:
        return -1, 0.0  # parallel to the line or pointing away from it
    lam = d_rel / den
    t = tc + lam * (vy * nx - vx * ny)  # along-line coordinate where the ray meets it
    k = math.floor((t - g0) * scale)
    return k, lam


@nb.njit(cache=True)
def _view_top(
    wfc: np.ndarray,
    rx: np.ndarray,
    ry: np.ndarray,
    nx: float,
    ny: float,
    d_rel: float,
    tc: float,
    g0: float,
    scale: float,
    bins: int,
) -> np.ndarray:
    """Per bin of a gap, the tangent of the elevation of the top of the view (-inf: none),
    from the rays of the image's top row and side columns (see :func:`_gap_evidence`)."""
    h, w = ry.size, rx.size
    view_top = np.full(bins, -np.inf)
    for e in range(w + 2 * h):
        if e < w:
            r, c = 0, e
        elif e < w + h:
            r, c = e - w, 0
        else:
            r, c = e - w - h, w - 1
        x, y = rx[c], ry[r]
        vx = wfc[0, 0] * x + wfc[0, 1] * y + wfc[0, 2]
        vy = wfc[1, 0] * x + wfc[1, 1] * y + wfc[1, 2]
        vz = wfc[2, 0] * x + wfc[2, 1] * y + wfc[2, 2]
        k, _ = _gap_bin(vx, vy, nx, ny, d_rel, tc, g0, scale)
        if 0 <= k < bins:
            view_top[k] = max(view_top[k], vz / math.sqrt(vx * vx + vy * vy))
    return view_top


@nb.njit(cache=True)
def _gap_evidence(
    points: np.ndarray,
    valid: np.ndarray,
    kind: np.ndarray,
    wfc: np.ndarray,
    rx: np.ndarray,
    ry: np.ndarray,
    line: np.ndarray,
    g0: float,
    g1: float,
    bins: int,
    base: float,
    per_m2: float,
    margin: float,
    c0: int,
    c1: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Per bin of the gap [g0, g1] along the line: (free, covered) (see :class:`_FreeSpace`).

    Only the grid columns c0..c1 - 1 (those the gap projects to) are read.
    ``line`` = (cos alpha, sin alpha, d); the range tolerance at r is ``base + per_m2 r^2``.
    ``rx``, ``ry`` are the grid's ray slopes (x / z per column, y / z per row): the rays of
    the image border give the top of the view along each bin, reading or not. ``margin``
    is on the tangent of the elevation.
    """
    h, w = valid.shape
    beyond = np.zeros(bins, dtype=np.bool_)
    on = np.zeros(bins, dtype=np.bool_)
    front = np.zeros(bins, dtype=np.bool_)
    occ_top = np.full(bins, -np.inf)
    nx, ny = line[0], line[1]
    cx, cy = wfc[0, 3], wfc[1, 3]
    d_rel = line[2] - (nx * cx + ny * cy)
    tc = cy * nx - cx * ny  # the camera's along-line coordinate
    scale = bins / (g1 - g0)
    view_top = _view_top(wfc, rx, ry, nx, ny, d_rel, tc, g0, scale, bins)
    for r in range(h):
        for c in range(c0, c1):
            if not valid[r, c]:
                continue
            x = points[r, c, 0]
            y = points[r, c, 1]
            q = points[r, c, 2]
            vx = wfc[0, 0] * x + wfc[0, 1] * y + wfc[0, 2] * q
            vy = wfc[1, 0] * x + wfc[1, 1] * y + wfc[1, 2] * q
            k, lam = _gap_bin(vx, vy, nx, ny, d_rel, tc, g0, scale)
            if k < 0 or k >= bins:
                continue
            rh = math.sqrt(vx * vx + vy * vy)
            r_line = lam * rh
            tol = base + per_m2 * r_line * r_line
            if rh > r_line + tol:
                beyond[k] = True
            elif kind[r * w + c] != 1:  # not ground
                if rh >= r_line - tol:
                    on[k] = True
                else:
                    front[k] = True
                    vz = wfc[2, 0] * x + wfc[2, 1] * y + wfc[2, 2] * q
                    occ_top[k] = max(occ_top[k], vz / rh)
    free = beyond & ~on
    # an occluder covers a bin only if it reaches the top of the view: above a low one
    # the wall, if it were there, would have been seen
    tall = occ_top >= view_top - margin
    covered = on | (front & ~beyond & tall)
    return free, covered


def _segment_from_fit(s: LineSegment2D) -> MapSegment:
    """A J-linkage segment (already fitted on its cells) as a MapSegment."""
    u = np.array([-math.sin(s.alpha), math.cos(s.alpha)])
    t0, t1 = sorted((float(s.start @ u), float(s.end @ u)))
    return MapSegment(s.alpha, s.d, t0, t1, np.asarray(s.indices), float(s.weight))


def _affine(i: np.ndarray, v: np.ndarray, n: int) -> np.ndarray:
    """Least-squares v = a i + b evaluated at 0..n-1 (constant if i does not vary)."""
    i = i.astype(np.float64)
    di = i - i.mean()
    var = float(di @ di)
    a = float(di @ (v - v.mean())) / var if var > 0 else 0.0
    return a * (np.arange(n) - i.mean()) + v.mean()


class _FreeSpace:
    """Occlusion evidence for the gaps between collinear segments (module doc 3).

    Every pixel of the frame is a ray from the camera. Seen along one bearing (a bin of
    the gap), the gap of a wall line is *free* when points lie beyond the line (the floor
    or a room behind an opening) and none on it; *covered* when non-ground points lie on
    the line (the wall is there, too sparse to be a feature), or when points in front of
    it (an occluder) reach up to the top of the view so no part of the wall could be seen.
    """

    def __init__(
        self,
        points: np.ndarray,
        valid: np.ndarray,
        kind: np.ndarray,
        world_from_camera: np.ndarray,
        base: float,
        per_m2: float,
        top: float,
    ) -> None:
        self.points = points
        self.valid = valid
        self.kind = kind
        self.wfc = np.ascontiguousarray(world_from_camera[:3], dtype=np.float64)
        self.base = base
        self.per_m2 = per_m2
        self.top = top  # max_height: the wall is looked for up to there
        self._rays: tuple[np.ndarray, np.ndarray, float] | None = None

    def _grid_rays(self) -> tuple[np.ndarray, np.ndarray, float]:
        """Ray slopes of the grid from its valid points: x / z and y / z are affine in the
        column and the row (pinhole), so a least-squares line recovers them exactly."""
        if self._rays is None:
            h, w = self.valid.shape
            step = 4
            sub = self.valid[::step, ::step]
            if np.count_nonzero(sub) < 16:
                step, sub = 1, self.valid
            rr, cc = np.nonzero(sub)
            p = self.points[::step, ::step][rr, cc].astype(np.float64)
            rr, cc = rr * step, cc * step
            rx = _affine(cc, p[:, 0] / p[:, 2], w)
            ry = _affine(rr, p[:, 1] / p[:, 2], h)
            margin = 3.0 * abs(float(ry[-1] - ry[0])) / max(h - 1, 1)  # three grid rows
            self._rays = (rx, ry, margin)
        return self._rays

    def _columns(
        self, alpha: float, d: float, g0: float, g1: float, rx: np.ndarray
    ) -> tuple[int, int]:
        """Grid columns the gap projects to (its ends from the floor to max_height), padded."""
        w = rx.size
        slope = float(rx[-1] - rx[0]) / max(w - 1, 1)
        if slope == 0:
            return 0, w
        n = np.array([math.cos(alpha), math.sin(alpha)])
        u = np.array([-n[1], n[0]])
        ends = np.array([d * n + g0 * u, d * n + g1 * u])
        world = np.array([[e[0], e[1], z] for e in ends for z in (0.0, self.top)])
        rot, t = self.wfc[:, :3], self.wfc[:, 3]
        cam = (world - t) @ rot  # camera coordinates: R^T (p - t)
        if np.any(cam[:, 2] <= 1e-6):
            return 0, w
        cols = (cam[:, 0] / cam[:, 2] - float(rx[0])) / slope
        lo = max(0, math.floor(float(cols.min())) - 2)
        hi = min(w, math.ceil(float(cols.max())) + 3)
        return lo, max(lo, hi)

    def covered_share(
        self, alpha: float, d: float, g0: float, g1: float, bins: int
    ) -> tuple[float, float]:
        """(free share, covered share) of ``bins`` bins across the gap [g0, g1]."""
        if g1 <= g0:
            return 0.0, 1.0
        rx, ry, margin = self._grid_rays()
        c0, c1 = self._columns(alpha, d, g0, g1, rx)
        free, covered = _gap_evidence(
            self.points, self.valid, self.kind, self.wfc, rx, ry,
            np.array([math.cos(alpha), math.sin(alpha), d]), g0, g1, bins,
            self.base, self.per_m2, margin, c0, c1,
        )  # fmt: skip
        return float(free.mean()), float(covered.mean())


def merge_collinear(
    segments: list[MapSegment],
    cell_xy: np.ndarray,
    cell_w: np.ndarray,
    free_space: _FreeSpace | None,
    fc: FeatureConfig,
) -> list[MapSegment]:
    """Merge collinear segments of one frame whose gap is small or occluded (module doc 3).

    Two segments are collinear when their angles differ by at most ``merge_angle`` and the
    lighter one's ends lie within ``merge_offset`` of the heavier one's line (a short far
    piece has a poor angle of its own: its position on the line is what counts). Their gap
    (along the heavier one's line) is bridged when it is at most ``max_segment_gap``, or when, over
    the bearings from the camera across the gap, at most ``merge_max_free`` see through
    it and at least ``merge_min_covered`` are occluded or see the line itself.
    """
    segs = sorted(segments, key=lambda s: -s.weight)
    merged = True
    while merged and len(segs) > 1:
        merged = False
        for i in range(len(segs)):
            for j in range(i + 1, len(segs)):
                a, b = segs[i], segs[j]  # a is the heavier: its line is the reference
                if angle_difference(a.alpha, b.alpha) > fc.merge_angle:
                    continue
                if not _ends_near(a, b, fc.merge_offset):
                    continue
                tb = _along(a.alpha, np.stack(b.endpoints()))
                lo, hi = float(tb.min()), float(tb.max())
                if lo >= a.t1:
                    g0, g1 = a.t1, lo
                elif hi <= a.t0:
                    g0, g1 = hi, a.t0
                else:
                    g0 = g1 = 0.0  # they overlap along the line
                gap = g1 - g0
                join = gap <= fc.max_segment_gap
                if not join and free_space is not None:
                    bins = max(2, math.ceil(gap / fc.map_cell))
                    free, covered = free_space.covered_share(a.alpha, a.d, g0, g1, bins)
                    join = free <= fc.merge_max_free and covered >= fc.merge_min_covered
                if join:
                    cells = np.concatenate([a.cells, b.cells])
                    segs[i] = _segment_from_cells(cells, cell_xy, cell_w)
                    del segs[j]
                    merged = True
                    break
            if merged:
                break
    return segs


def _ends_near(a: MapSegment, b: MapSegment, offset: float) -> bool:
    ends = np.stack(b.endpoints())
    res = ends[:, 0] * math.cos(a.alpha) + ends[:, 1] * math.sin(a.alpha) - a.d
    return bool(np.all(np.abs(res) <= offset))


@nb.njit(cache=True)
def _classify(
    points: np.ndarray,
    valid: np.ndarray,
    mask: np.ndarray,
    lz: np.ndarray,
    wfc: np.ndarray,
    ground_band: float,
    max_height: float,
    kind: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One pass over the grid (module doc 1-2): paints GROUND / CEILING into ``kind``.

    Returns the pool (neither ground nor ceiling): flat pixel index, world point (M, 3)
    and local height of each of its pixels.
    """
    h, w = valid.shape
    n = 0
    for r in range(h):
        for c in range(w):
            if valid[r, c]:
                n += 1
    pidx = np.empty(n, dtype=np.int64)
    pworld = np.empty((n, 3), dtype=np.float32)
    pz = np.empty(n, dtype=np.float32)
    m = 0
    for r in range(h):
        for c in range(w):
            if not valid[r, c]:
                continue
            x = points[r, c, 0]
            y = points[r, c, 1]
            q = points[r, c, 2]
            zz = lz[0] * x + lz[1] * y + lz[2] * q + lz[3]
            if mask[r, c] or abs(zz) <= ground_band:
                kind[r * w + c] = 1  # PixelKind.GROUND
            elif zz > max_height:
                kind[r * w + c] = 2  # PixelKind.CEILING
            else:
                pidx[m] = r * w + c
                for j in range(3):
                    pworld[m, j] = wfc[j, 0] * x + wfc[j, 1] * y + wfc[j, 2] * q + wfc[j, 3]
                pz[m] = zz
                m += 1
    return pidx[:m], pworld[:m], pz[:m]


@nb.njit(cache=True)
def _bin_cells(
    world: np.ndarray, z: np.ndarray, min_z: float, cell: float, max_cells: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Map cells of points: (cell of each point, count, mean x, mean y, var z) per cell.

    Points lower than ``min_z`` are left out (cell -1). Cells are numbered in order of
    first appearance; an empty ``cell_of`` means the map is too large for the dense index
    (more than ``max_cells`` cells).
    """
    m = world.shape[0]
    inv = np.float32(1.0 / cell)
    ix = np.empty(m, dtype=np.int64)
    iy = np.empty(m, dtype=np.int64)
    big = 1 << 40
    x0, y0, x1, y1 = big, big, -big, -big
    for i in range(m):
        a = int(np.floor(world[i, 0] * inv))
        b = int(np.floor(world[i, 1] * inv))
        ix[i] = a
        iy[i] = b
        if z[i] >= min_z:
            x0 = min(x0, a)
            x1 = max(x1, a)
            y0 = min(y0, b)
            y1 = max(y1, b)
    if x0 > x1:  # no point high enough
        e = np.zeros(0)
        return np.full(m, -1, dtype=np.int64), np.zeros(0, dtype=np.int64), e, e, e
    nx = x1 - x0 + 1
    ny = y1 - y0 + 1
    if nx * ny > max_cells:
        e = np.zeros(0)
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), e, e, e
    grid = np.full(nx * ny, -1, dtype=np.int64)
    cell_of = np.empty(m, dtype=np.int64)
    k = 0
    zref = 0.0
    for i in range(m):
        if z[i] < min_z:
            cell_of[i] = -1
            continue
        zref += z[i]
        key = (iy[i] - y0) * nx + (ix[i] - x0)
        c = grid[key]
        if c < 0:
            c = k
            grid[key] = k
            k += 1
        cell_of[i] = c
    count = np.zeros(k, dtype=np.int64)
    sx = np.zeros(k)
    sy = np.zeros(k)
    sz = np.zeros(k)
    szz = np.zeros(k)
    zref /= max(m, 1)
    for i in range(m):
        c = cell_of[i]
        if c < 0:
            continue
        count[c] += 1
        sx[c] += world[i, 0]
        sy[c] += world[i, 1]
        dz = z[i] - zref
        sz[c] += dz
        szz[c] += dz * dz
    mx = sx / count
    my = sy / count
    mz = sz / count
    var = np.maximum(szz / count - mz * mz, 0.0)
    return cell_of, count, mx, my, var


@nb.njit(cache=True)
def _assign(
    world: np.ndarray,
    cam_x: float,
    cam_y: float,
    base: float,
    per_m2: float,
    segs: np.ndarray,
) -> np.ndarray:
    """Segment of each point: the nearest line within its threshold and extent, else -1.

    ``segs`` rows are (cos alpha, sin alpha, d, t_lo, t_hi); the threshold of a point is
    ``base + per_m2 * r^2`` with r its map range from the camera. One branch-free pass per
    segment (vectorised by LLVM).
    """
    m = world.shape[0]
    px = np.empty(m, dtype=np.float32)
    py = np.empty(m, dtype=np.float32)
    best = np.empty(m, dtype=np.float32)
    out = np.full(m, -1, dtype=np.int32)
    for i in range(m):
        px[i] = world[i, 0]
        py[i] = world[i, 1]
        dx = px[i] - cam_x
        dy = py[i] - cam_y
        best[i] = base + per_m2 * (dx * dx + dy * dy)
    for s in range(segs.shape[0]):
        c = np.float32(segs[s, 0])
        sn = np.float32(segs[s, 1])
        d = np.float32(segs[s, 2])
        lo = np.float32(segs[s, 3])
        hi = np.float32(segs[s, 4])
        si = np.int32(s)
        for i in range(m):
            x = px[i]
            y = py[i]
            res = abs(x * c + y * sn - d)
            t = y * c - x * sn
            ok = (res <= best[i]) & (t >= lo) & (t <= hi)
            best[i] = res if ok else best[i]
            out[i] = si if ok else out[i]
    return out.astype(np.int64)


@nb.njit(cache=True)
def _fit_groups(world: np.ndarray, labels: np.ndarray, n: int) -> np.ndarray:
    """Per label 0..n-1: (count, alpha, d, t_min, t_max) of the TLS line of its x, y.

    alpha is the raw normal angle (not normalised); t is along (-sin alpha, cos alpha).
    """
    out = np.zeros((n, 5))
    cnt = np.zeros(n)
    sx = np.zeros(n)
    sy = np.zeros(n)
    for i in range(labels.shape[0]):
        lab = labels[i]
        if lab >= 0:
            cnt[lab] += 1.0
            sx[lab] += world[i, 0]
            sy[lab] += world[i, 1]
    mx = sx / np.maximum(cnt, 1.0)
    my = sy / np.maximum(cnt, 1.0)
    cxx = np.zeros(n)
    cxy = np.zeros(n)
    cyy = np.zeros(n)
    for i in range(labels.shape[0]):
        lab = labels[i]
        if lab >= 0:
            dx = world[i, 0] - mx[lab]
            dy = world[i, 1] - my[lab]
            cxx[lab] += dx * dx
            cxy[lab] += dx * dy
            cyy[lab] += dy * dy
    for s in range(n):
        alpha = 0.5 * math.atan2(2.0 * cxy[s], cxx[s] - cyy[s]) + 0.5 * math.pi
        out[s, 0] = cnt[s]
        out[s, 1] = alpha
        out[s, 2] = mx[s] * math.cos(alpha) + my[s] * math.sin(alpha)
        out[s, 3] = np.inf
        out[s, 4] = -np.inf
    sa = np.sin(out[:, 1])
    ca = np.cos(out[:, 1])
    for i in range(labels.shape[0]):
        lab = labels[i]
        if lab >= 0:
            t = -world[i, 0] * sa[lab] + world[i, 1] * ca[lab]
            out[lab, 3] = min(out[lab, 3], t)
            out[lab, 4] = max(out[lab, 4], t)
    return out


@nb.njit(cache=True)
def _group(labels: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Counting sort of labels 0..n-1 (others ignored): (order, starts (n + 1))."""
    starts = np.zeros(n + 1, dtype=np.int64)
    for lab in labels:
        if 0 <= lab < n:
            starts[lab + 1] += 1
    for i in range(n):
        starts[i + 1] += starts[i]
    pos = starts[:n].copy()
    order = np.empty(starts[n], dtype=np.int64)
    for i in range(labels.shape[0]):
        lab = labels[i]
        if 0 <= lab < n:
            order[pos[lab]] = i
            pos[lab] += 1
    return order, starts


@nb.njit(cache=True)
def _paint(
    kind: np.ndarray,
    feature: np.ndarray,
    pidx: np.ndarray,
    labels: np.ndarray,
    labelled: int,
    unlabelled: int,
) -> None:
    """kind[pidx] = labelled where labels >= 0 (feature = label), else unlabelled (if > 0)."""
    for i in range(pidx.shape[0]):
        if labels[i] >= 0:
            kind[pidx[i]] = labelled
            feature[pidx[i]] = labels[i]
        elif unlabelled > 0:
            kind[pidx[i]] = unlabelled


@nb.njit(cache=True)
def _pool_mask(h: int, w: int, pidx: np.ndarray, seg_of: np.ndarray) -> np.ndarray:
    """(h, w) mask of the pool pixels that no vertical-plane feature took."""
    mask = np.zeros(h * w, dtype=np.bool_)
    for i in range(pidx.shape[0]):
        if seg_of[i] < 0:
            mask[pidx[i]] = True
    return mask.reshape(h, w)


@nb.njit(cache=True)
def _pool_labels(
    labels: np.ndarray,
    pidx: np.ndarray,
    seg_of: np.ndarray,
    new_id: np.ndarray,
    kind: np.ndarray,
    feature: np.ndarray,
) -> np.ndarray:
    """Point set of each pool point (-1: vertical or noise); paints POINT_SET / NOISE."""
    out = np.full(pidx.shape[0], -1, dtype=np.int64)
    for i in range(pidx.shape[0]):
        if seg_of[i] >= 0:
            continue
        p = pidx[i]
        c = new_id[labels[p]]
        out[i] = c
        if c >= 0:
            kind[p] = 4  # PixelKind.POINT_SET
            feature[p] = c
        else:
            kind[p] = 5  # PixelKind.NOISE
    return out


def _map_cells_sparse(
    world: np.ndarray, z: np.ndarray, min_z: float, cell: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_bin_cells` for maps too large for a dense cell index (np.unique)."""
    high = np.flatnonzero(z >= min_z)
    cell_of = np.full(z.size, -1, dtype=np.int64)
    if high.size == 0:
        e = np.zeros(0)
        return cell_of, np.zeros(0, dtype=np.int64), e, e, e
    world, z = world[high], z[high]
    ij = np.floor(world[:, :2] / np.float32(cell)).astype(np.int64)
    ij -= ij.min(axis=0)
    key = ij[:, 1] * (int(ij[:, 0].max()) + 1) + ij[:, 0]
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    cell_of[high] = inverse.reshape(-1)
    k = counts.size
    inv_high = cell_of[high]
    zr = z.astype(np.float64) - float(z.mean())
    mz = np.bincount(inv_high, zr, minlength=k) / counts
    var = np.maximum(np.bincount(inv_high, zr * zr, minlength=k) / counts - mz * mz, 0.0)
    mx = np.bincount(inv_high, world[:, 0], minlength=k) / counts
    my = np.bincount(inv_high, world[:, 1], minlength=k) / counts
    return cell_of, counts, mx, my, var


@nb.njit(cache=True)
def _height_histogram(
    z: np.ndarray, start: float, floor: float, top: float, step: float, bins: int
) -> tuple[np.ndarray, int]:
    """Histogram of the heights in (start, top] and the count of those above ``floor``."""
    hist = np.zeros(bins, dtype=np.int64)
    n_up = 0
    for v in z:
        if start < v <= top:
            hist[min(int((v - start) / step), bins - 1)] += 1
            if v > floor:
                n_up += 1
    return hist, n_up


def _ceiling_height(
    z: np.ndarray,
    floor: float,
    stride: int,
    fc: FeatureConfig,
    top: float | None = None,
    step: float | None = None,
    min_share: float | None = None,
) -> float | None:
    """Height of a ceiling seen below ``top`` (default ``max_height``), or None (module
    doc 2); ``step`` and ``min_share`` default to ``ceiling_bin`` and ``ceiling_min_share``.

    ``z`` are the heights of candidate points; only peaks above ``floor`` count, but the
    histogram starts 3 bins lower so a band cut by ``floor`` is not a peak.
    """
    top = fc.max_height if top is None else top
    step = fc.ceiling_bin if step is None else step
    min_share = fc.ceiling_min_share if min_share is None else min_share
    start = floor - 3 * step
    bins = max(4, math.ceil((top - start) / step))
    hist, n_up = _height_histogram(z, start, floor, top, step, bins)
    if full_resolution_count(n_up, stride) < fc.ceiling_min_points:
        return None
    peak3 = np.convolve(hist, np.ones(3, dtype=np.int64), mode="same")
    k = 4 + int(np.argmax(peak3[4:]))
    if peak3[k] < min_share * n_up:
        return None
    # a plane at one height, not a band cut out of a wall by the top of the view: the
    # windows just below and above the peak must hold far fewer points
    below = int(peak3[k - 3]) if k >= 3 else 0
    above = int(peak3[k + 3]) if k + 3 < bins else 0
    if peak3[k] < fc.ceiling_prominence * max(below, above):
        return None
    return start + (k + 0.5) * step


def detect_ceiling(
    points: np.ndarray,
    valid: np.ndarray,
    ground: GroundPlane,
    world_from_camera: np.ndarray,
    fc: FeatureConfig,
) -> float | None:
    """Height (world z) of the ceiling in view, or None: the peak test of module doc 2 over
    every other valid working-grid point above the camera, up to ``ceiling_search_height``
    (the feature stage itself looks only below ``max_height``). Planes lower than
    ``ceiling_min_height`` (the underside of a table seen from a low camera) are not a
    ceiling. Far ceilings are noisy, so the histogram is coarser (``ceiling_label_bin``) and
    walls, which spread over every height below it, may hold more of the points
    (``ceiling_label_min_share``). Used for the ceiling label (3), not by the features."""
    k = 2
    sub = grid_points(np.asarray(points), np.asarray(valid), k)
    if sub.size == 0:
        return None
    row = np.asarray(world_from_camera, dtype=np.float64)[2]
    z = (sub.astype(np.float64) @ row[:3] + row[3]).astype(np.float32)
    floor = max(ground.height + fc.ceiling_margin, fc.ceiling_min_height)
    if floor >= fc.ceiling_search_height:
        return None
    peak = _ceiling_height(
        z,
        floor,
        int(ground.stride) * k,
        fc,
        fc.ceiling_search_height,
        fc.ceiling_label_bin,
        fc.ceiling_label_min_share,
    )
    if peak is None:
        return None
    near = z[np.abs(z - peak) <= 1.5 * fc.ceiling_label_bin]  # the peak's points
    return float(np.median(near)) if near.size else peak


class _Timer:
    def __init__(self, out: dict[str, float] | None) -> None:
        self.out = out
        self.t = time.perf_counter()

    def lap(self, name: str) -> None:
        if self.out is None:
            return
        now = time.perf_counter()
        self.out[name] = self.out.get(name, 0.0) + (now - self.t)
        self.t = now


@dataclass(frozen=True, slots=True)
class _TopOfView:
    """Where the image's top row cuts the vertical line over a map point (module doc 3)."""

    rot: np.ndarray  # world_from_camera rotation
    origin: np.ndarray  # camera centre, world frame
    fy: float
    cy: float
    den: float  # image-row change per metre of height, up to the depth

    @staticmethod
    def of(world_from_camera: np.ndarray, camera: CameraIntrinsics) -> _TopOfView:
        r = world_from_camera[:3, :3]
        o = world_from_camera[:3, 3]
        up = r.T @ np.array([0.0, 0.0, 1.0])  # camera-frame change per metre of height
        den = camera.fy * up[1] + camera.cy * up[2]
        return _TopOfView(r, o, camera.fy, camera.cy, den)

    def height(self, c: np.ndarray) -> float:
        """Height of the top of the view over map point ``c`` (inf: not cut in front).

        Closed form: the image row of a world point is a ratio of linear functions of its
        height, so row 0 is reached at one height.
        """
        base = self.rot.T @ (np.array([c[0], c[1], 0.0]) - self.origin)  # at height 0
        # row v = fy y / z + cy = 0  <=>  fy (b_y + H u_y) + cy (b_z + H u_z) = 0
        den = self.den
        h = -(self.fy * base[1] + self.cy * base[2]) / den if abs(den) > 1e-12 else -1.0
        return h if h > 0 else math.inf


def _plane_feature(
    alpha: float, d: float, t0: float, t1: float, points: np.ndarray, view: _TopOfView
) -> VerticalPlaneFeature:
    """A finished vertical-plane feature (paper eq. 2) with its ``top`` (98th percentile of
    its points' heights) and ``visible_top`` (the top of the view over its ends)."""
    n = np.array([math.cos(alpha), math.sin(alpha)])
    u = np.array([-n[1], n[0]])
    start = d * n + t0 * u
    end = d * n + t1 * u
    z = points[:, 2]
    k = int(0.98 * (len(z) - 1))
    top = float(np.partition(z, k)[k]) if len(z) else math.nan
    visible_top = float(min(view.height(start), view.height(end)))
    return VerticalPlaneFeature(alpha, d, start, end, points, top, visible_top)


@nb.njit(cache=True)
def _plane_tops(feature: np.ndarray, n: int) -> np.ndarray:
    """(n, w): the top row of plane k's pixels in each image column (-1: none there)."""
    h, w = feature.shape
    top = np.full((n, w), -1, dtype=np.int64)
    for r in range(h):
        for c in range(w):
            k = feature[r, c]
            if k >= 0 and top[k, c] < 0:
                top[k, c] = r
    return top


def _mark_seen_over(
    vertical: list[VerticalPlaneFeature],
    feature: np.ndarray,
    pts32: np.ndarray,
    valid: np.ndarray,
    world_from_camera: np.ndarray,
    fc: FeatureConfig,
) -> None:
    """Sets ``seen_over`` on the vertical planes the camera sees over: in at least
    ``seen_over_share`` of a plane's image columns (``seen_over_min_columns`` at least), a
    pixel just above its top edge (``seen_over_rows`` rows of the working grid) sees a point on
    the map ``seen_over_margin`` behind the plane's line (the side away from the camera).
    Above a wall there is only more wall or the ceiling, on or before its line; above a
    partition or a cabinet, what stands behind it. Such a plane is no floor-to-ceiling wall
    (paper II-F, our prior, like ``is_capped``).

    Sets ``tall`` on the planes the camera sees go on above ``max_height`` (the tallest
    furniture the map holds): in at least ``tall_share`` of the same columns a pixel just
    above the top edge sees a point higher than ``max_height`` on the plane's line (within
    the line fit's inlier distance at its range). Such a plane is no furniture."""
    if not vertical:
        return
    w = feature.shape[1]
    top = _plane_tops(feature, len(vertical))
    kk, top_c = np.nonzero(top >= 0)  # sorted by (plane, column)
    top_r = top[kk, top_c]
    key = kk * w + top_c
    # a column counts where the plane's top is an edge across the image (its neighbour
    # columns' tops within a row), not the steep side edge at an end of the plane, where
    # the pixel above sees past the end, not over the top
    flat = np.zeros(key.size, dtype=bool)
    if key.size > 2:
        left = (key[1:-1] - key[:-2] == 1) & (np.abs(top_r[1:-1] - top_r[:-2]) <= 1)
        right = (key[2:] - key[1:-1] == 1) & (np.abs(top_r[2:] - top_r[1:-1]) <= 1)
        flat[1:-1] = left & right
    usable = (top_r >= fc.seen_over_rows) & flat
    kk, top_c, top_r = kk[usable], top_c[usable], top_r[usable]  # only these columns count
    alpha = np.array([f.alpha for f in vertical])
    d = np.array([f.d for f in vertical])[kk]
    n = np.stack([np.cos(alpha), np.sin(alpha)], axis=1)[kk]  # (P, 2)
    rot, cam = world_from_camera[:2, :3], world_from_camera[:2, 3]
    side = np.sign(n @ cam - d)  # the camera's side of each plane's line
    seen = np.zeros(kk.size, dtype=bool)
    above = np.zeros(kk.size, dtype=bool)
    rot_z, cam_z = world_from_camera[2, :3], float(world_from_camera[2, 3])
    for j in range(1, fc.seen_over_rows + 1):
        r = top_r - j  # >= 0: usable tops are at least seen_over_rows down
        p = pts32[r, top_c].astype(np.float64)
        xy = p @ rot.T + cam
        behind = -side * (np.einsum("pi,pi->p", xy, n) - d)
        ok = valid[r, top_c]
        seen |= ok & (behind > fc.seen_over_margin)
        if fc.tall_share > 0:
            tol = point_thresholds(xy, fc.line_inlier_distance, fc.line_inlier_distance_per_m2, cam)
            above |= ok & (np.abs(behind) <= tol) & (p @ rot_z + cam_z > fc.max_height)
    count = np.bincount(kk, minlength=len(vertical))
    over = np.bincount(kk, weights=seen, minlength=len(vertical))
    tall = np.bincount(kk, weights=above, minlength=len(vertical))
    for i, f in enumerate(vertical):
        enough = count[i] >= fc.seen_over_min_columns
        f.seen_over = bool(enough and over[i] >= fc.seen_over_share * count[i])
        f.tall = bool(enough and fc.tall_share > 0 and tall[i] >= fc.tall_share * count[i])


def _ground_and_ceiling(
    pts32: np.ndarray,
    valid: np.ndarray,
    ground: GroundPlane,
    world_from_camera: np.ndarray,
    fc: FeatureConfig,
    kind: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Module doc 1-2: paints GROUND and CEILING; the pool (pixel, world point, height)."""
    pidx, world, z = _classify(
        pts32,
        valid,
        np.ascontiguousarray(ground.mask, dtype=bool),
        np.ascontiguousarray(ground.local_from_camera[2], dtype=np.float64),
        np.ascontiguousarray(world_from_camera[:3], dtype=np.float64),
        float(fc.ground_band),
        float(fc.max_height),
        kind,
    )
    floor = ground.height + fc.ceiling_margin
    if floor < fc.max_height and z.size:
        zc = _ceiling_height(z, floor, int(ground.stride), fc)
        if zc is not None:
            high = z >= zc - fc.ceiling_tolerance
            kind[pidx[high]] = PixelKind.CEILING
            keep = ~high
            pidx, world, z = pidx[keep], world[keep], z[keep]
    return pidx, world, z


def _map_cells(
    world: np.ndarray, z: np.ndarray, fc: FeatureConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Module doc 3: the J-linkage input, (cell mean x-y (K, 2), cell weights (K,))."""
    cells = _bin_cells(world, z, fc.min_height, fc.map_cell, _MAX_DENSE_CELLS)
    if cells[0].size == 0:
        cells = _map_cells_sparse(world, z, fc.min_height, fc.map_cell)
    _, counts, mx, my, var = cells
    extent = np.sqrt(12.0 * var)
    weight = counts * np.minimum(1.0, extent / fc.cell_full_extent)
    use = np.flatnonzero((counts >= fc.min_cell_points) & (extent >= fc.min_cell_extent))
    return np.stack([mx[use], my[use]], axis=1), weight[use]


def _assign_planes(
    segs: list[MapSegment],
    world: np.ndarray,
    cam_xy: np.ndarray,
    params: JLinkageParams,
    margin: float,
    view: _TopOfView,
) -> tuple[list[VerticalPlaneFeature], np.ndarray]:
    """Module doc 3, last part: pool points to segments (extent + ``margin``), refit,
    filter; returns (features, segment of each pool point)."""
    table = np.array(
        [[math.cos(g.alpha), math.sin(g.alpha), g.d, g.t0 - margin, g.t1 + margin] for g in segs]
    )
    seg_of = _assign(
        world, cam_xy[0], cam_xy[1], params.inlier_distance,
        params.inlier_distance_per_m2, table,
    )  # fmt: skip
    fits = _fit_groups(world, seg_of, len(segs))
    keep = (fits[:, 0] >= params.min_line_inliers) & (
        fits[:, 4] - fits[:, 3] >= params.min_segment_length
    )
    renumber = np.full(len(segs) + 1, -1, dtype=np.int64)  # last entry: label -1
    renumber[np.flatnonzero(keep)] = np.arange(int(keep.sum()))
    seg_of = renumber[seg_of]
    order, starts = _group(seg_of, int(keep.sum()))
    vertical: list[VerticalPlaneFeature] = []
    for k, s in enumerate(np.flatnonzero(keep)):
        _, a_raw, d_raw, t0, t1 = fits[s]
        alpha, d = normalize_line(float(a_raw), float(d_raw))
        if abs(alpha - a_raw) > 1e-9:  # direction flipped by the normalisation
            t0, t1 = -t1, -t0
        points = np.take(world, order[starts[k] : starts[k + 1]], axis=0)
        vertical.append(_plane_feature(alpha, d, float(t0), float(t1), points, view))
    return vertical, seg_of


def _vertical_planes(
    pts32: np.ndarray,
    valid: np.ndarray,
    pool: tuple[np.ndarray, np.ndarray, np.ndarray],
    world_from_camera: np.ndarray,
    view: _TopOfView,
    fc: FeatureConfig,
    rng: np.random.Generator,
    line_fit: LineFitter | None,
    kind: np.ndarray,
    feature: np.ndarray,
    timer: _Timer,
    noise_scale: float = 1.0,
    depth_sigma_per_m2: float = 0.0,
) -> tuple[list[VerticalPlaneFeature], np.ndarray]:
    """Module doc 3: vertical-plane features of the pool; paints VERTICAL (paper II-D)."""
    pidx, world, z = pool
    cam_xy = world_from_camera[:2, 3].astype(np.float64)
    params = JLinkageParams.from_config(fc)
    if noise_scale > 1.0:
        per_m2 = params.inlier_distance_per_m2 * noise_scale
        params = dataclasses.replace(params, inlier_distance_per_m2=per_m2)
    if fc.line_band_allows_noise and depth_sigma_per_m2 > 0:
        noise = noise_scale * depth_sigma_per_m2
        params = dataclasses.replace(params, noise_per_m2=noise)
    vertical: list[VerticalPlaneFeature] = []
    seg_of = np.full(pidx.size, -1, dtype=np.int64)
    if not pidx.size:
        timer.lap("map")
        return vertical, seg_of
    cell_xy, cell_w = _map_cells(world, z, fc)
    timer.lap("map")
    if line_fit is None:
        fit = fit_line_segments(cell_xy, cell_w, params, rng, origin=cam_xy)
    else:
        fit = line_fit(cell_xy, cell_w, rng, cam_xy)
    timer.lap("jlinkage")
    segs = [_segment_from_fit(s) for s in fit.segments]
    if len(segs) > 1:
        free_space = _FreeSpace(
            pts32, valid, kind, world_from_camera, params.inlier_distance + fc.map_cell,
            params.inlier_distance_per_m2, fc.max_height,
        )  # fmt: skip
        segs = merge_collinear(segs, cell_xy, cell_w, free_space, fc)
    timer.lap("merge")
    if segs:
        vertical, seg_of = _assign_planes(segs, world, cam_xy, params, fc.map_cell, view)
        _paint(kind, feature, pidx, seg_of, int(PixelKind.VERTICAL), 0)
    timer.lap("assign")
    return vertical, seg_of


def _point_sets(
    pts32: np.ndarray,
    pool: tuple[np.ndarray, np.ndarray, np.ndarray],
    seg_of: np.ndarray,
    stride: int,
    fc: FeatureConfig,
    kind: np.ndarray,
    feature: np.ndarray,
    timer: _Timer,
) -> tuple[list[PointSetFeature], int]:
    """Module doc 4: point-set features of what is left; paints POINT_SET / NOISE (II-D).

    Returns the features and the number of clusters too small to be one.
    """
    pidx, world, _ = pool
    h, w = pts32.shape[:2]
    psets: list[PointSetFeature] = []
    mask = _pool_mask(h, w, pidx, seg_of)
    if not mask.any():
        return psets, 0
    labels, sizes = cluster_grid(pts32, mask, fc.cluster_distance, fc.cluster_connectivity)
    timer.lap("cluster")
    big = full_resolution_count(sizes, stride) > fc.min_point_set_points
    noise = int(np.count_nonzero(~big))
    n_sets = int(big.sum())
    new_id = np.full(sizes.size, -1, dtype=np.int64)
    new_id[big] = np.arange(n_sets)
    lab = _pool_labels(labels.reshape(-1), pidx, seg_of, new_id, kind, feature)
    order, starts = _group(lab, n_sets)
    for k in range(n_sets):
        p = np.take(world, order[starts[k] : starts[k + 1]], axis=0)
        mean = p.mean(axis=0, dtype=np.float64)
        psets.append(PointSetFeature(x=float(mean[0]), y=float(mean[1]), points=p))
    timer.lap("point_sets")
    return psets, noise


def extract_features(
    points: np.ndarray,
    valid: np.ndarray,
    ground: GroundPlane,
    world_from_camera: np.ndarray,
    camera: CameraIntrinsics,
    fc: FeatureConfig,
    rng: np.random.Generator,
    *,
    line_fit: LineFitter | None = None,
    timings: dict[str, float] | None = None,
    depth_noise: float = 1.0,
    depth_sigma_per_m2: float = 0.0,
) -> FrameFeatures:
    """Vertical-plane and point-set features of one frame, and each pixel's kind (II-D).

    Args:
        points: (h, w, 3) float32 camera-frame points of the working grid
            (:func:`psmscene.camera.backproject` with stride ``ground.stride``).
        valid: (h, w) bool, pixels with a depth reading.
        ground: the frame's ground plane (mask on the same working grid).
        world_from_camera: 4x4 camera-to-world transform
            (:func:`psmscene.frames.world_from_camera`); features are in that world frame.
        camera: the frame's (full-resolution) intrinsics: the top of its view gives each
            vertical-plane feature's ``visible_top``.
        fc: the feature section of the config.
        rng: J-linkage's only source of randomness.
        line_fit: replaces J-linkage: ``line_fit(cell_xy, cell_weights, rng, origin)`` ->
            LineFit (benchmarks use it for the sequential-RANSAC baseline).
        timings: if given, seconds per sub-step are added to it (benchmarks).
        depth_noise: the sensor's depth noise in units of the config's model
            (:meth:`psmscene.perceive.Perception.measure_line_noise`: the recent frames'
            median, measured ``line_noise_spacing`` pixels apart). Over
            ``line_noise_reference`` (and with ``line_inlier_follows_noise``) the
            range-dependent part of the line inlier distance grows by the ratio (module
            doc 3).
        depth_sigma_per_m2: the quadratic term of the sensor's depth-noise model
            (PoseConfig.depth_sigma_per_m2); with ``line_band_allows_noise`` a line whose
            cells scatter by no more than that noise (times ``depth_noise``) passes the
            band test (module doc 3).

    Returns:
        :class:`~psmscene.frames.FrameFeatures`, finished: every valid pixel has exactly
        one kind (module doc), invalid pixels are INVALID; ``pixel_feature`` indexes
        ``vertical`` for VERTICAL pixels, ``point_sets`` for POINT_SET pixels, else -1;
        each vertical-plane feature carries its ``top`` and ``visible_top``.
    """
    timer = _Timer(timings)
    pts = np.asarray(points)
    h, w = valid.shape
    stride = int(ground.stride)
    if pts.shape != (h, w, 3):
        raise ValueError(f"points must be {(h, w, 3)}, got {pts.shape}")
    if ground.mask.shape != (h, w):
        raise ValueError(f"ground mask {ground.mask.shape} does not match the grid {(h, w)}")
    kind = np.zeros(h * w, dtype=np.uint8)
    feature = np.full(h * w, -1, dtype=np.int32)
    vertical: list[VerticalPlaneFeature] = []
    psets: list[PointSetFeature] = []
    noise = 0
    ceiling = None
    if np.any(valid):
        pts32 = np.ascontiguousarray(pts, dtype=np.float32)
        valid_c = np.ascontiguousarray(valid, dtype=bool)
        pool = _ground_and_ceiling(pts32, valid_c, ground, world_from_camera, fc, kind)
        timer.lap("classify")
        view = _TopOfView.of(world_from_camera, camera)
        scale = 1.0
        if fc.line_inlier_follows_noise and math.isfinite(depth_noise):
            scale = depth_noise / max(fc.line_noise_reference, 1e-6)
        vertical, seg_of = _vertical_planes(
            pts32, valid_c, pool, world_from_camera, view, fc, rng, line_fit, kind, feature, timer,
            scale, depth_sigma_per_m2,
        )  # fmt: skip
        _mark_seen_over(vertical, feature.reshape(h, w), pts32, valid_c, world_from_camera, fc)
        psets, noise = _point_sets(pts32, pool, seg_of, stride, fc, kind, feature, timer)
        ceiling = detect_ceiling(pts32, valid_c, ground, world_from_camera, fc)
    return FrameFeatures(
        vertical, psets, kind.reshape(h, w), feature.reshape(h, w), stride, noise, ceiling
    )

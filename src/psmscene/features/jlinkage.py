"""J-linkage line-segment fitting on the ground-plane map (paper II-D; Toldo & Fusiello 2008).

The input is a set of occupied map cells (2-D points, metres) with weights (point counts):
vertical structure stacks many 3-D points into the same cell. The output is a set of line
segments, each a vertical-plane feature ``v = (alpha, d, x1, y1, x2, y2)`` (paper eq. 2),
plus the segment each input point belongs to.

Algorithm (Toldo & Fusiello, "Robust multiple structures estimation with J-linkage", 2008),
with the additions marked (+), each of which can be switched off:

1. **Minimal sets.** ``samples`` point pairs. The first point of a pair is drawn with
   probability ~ ``weight ** sample_weight_power``, the second with that times
   ``exp(-|p - p1|^2 / (2 s^2))``, ``s = neighbour_scale`` (the paper's locality bias:
   nearby pairs are far more often on one structure). Exact rejection sampling (numba).
2. **Preference sets.** Point i prefers hypothesis m when its distance to the line of m is
   at most its inlier distance ``inlier_distance`` (+ ``inlier_distance_per_m2 * r_i^2``
   when an ``origin`` is given: RGB-D depth noise grows with the squared range r_i). A
   hypothesis with fewer inliers than ``min_line_inliers`` (or less weight than
   ``min_line_weight``) is dropped first (+): every point of a cluster prefers every
   hypothesis in the cluster's set, so such a hypothesis can never be in a kept cluster's
   set. The sets are an (N, M) boolean matrix packed into 64-bit words (numba).
3. **Agglomerative clustering.** Points with the same preference set are merged first (what
   the loop does at distance 0 anyway). Then the two clusters of smallest Jaccard distance
   between their preference sets are merged, a cluster's set being the intersection of its
   members' sets, until every distance is 1. (+) With a finite ``link_radius`` only clusters
   that have points within ``link_radius`` of each other may merge (a neighbourhood graph;
   the cost per merge is then O(degree), not O(N)); pieces of one line that this keeps
   apart are joined again in step 4. ``link_radius = inf`` is the paper's algorithm, run
   on the full distance matrix. Both loops (numba) keep per cluster a lower bound of its
   smallest distance, made exact only when the cluster is the candidate for the next merge.
4. **Collinear merge** (+, ``merge_rms_ratio``). Clusters of at least ``merge_min_points``
   points are merged greedily while the union's weighted RMS distance to its own TLS line
   is at most ``merge_rms_ratio`` times the RMS inlier distance: J-linkage splits a long or
   noisy wall where no single sampled line covers all of it.
5. **Lines.** Clusters with fewer than ``min_line_inliers`` points or less weight than
   ``min_line_weight`` are outliers (label -1); each other cluster gets a weighted total
   least squares line.
6. **Reassignment** (+, ``reassign``). J-linkage groups points by preference, not by
   distance; a corner cell may end up with the wall it is farther from, a noisy cell with
   no wall. Lines, heaviest first, claim every unclaimed point that is their inlier and lies
   along them within their cluster's extent extended by ``max_segment_gap``; then all lines
   are refitted. The heaviest-first order keeps a spurious line from taking the heavy cells
   of a real one where they cross.
7. **Segments.** A line's points are sorted along it and split where consecutive points are
   more than ``max_segment_gap`` apart. (+) Only cells of at least ``end_trim_ratio`` times
   the line's weighted median cell weight count here: lighter cells (a horizontal box top,
   a flat clutter blob, stray points) join a segment inside its extent but neither extend it
   nor bridge a gap; beyond its ends they are left out. Each piece is refitted (weighted
   TLS); its end points
   are the projections of its extreme points. A piece is dropped when shorter than
   ``min_segment_length``, with fewer than ``min_line_inliers`` points, less weight than
   ``min_line_weight``, or (+) when it looks like a band cut out of a 2-D clutter blob
   rather than a vertical plane: its weighted RMS residual is above ``max_rms_ratio``
   times the RMS inlier distance (a plane's cells lie much tighter than the inlier band)
   and, with ``noise_per_m2`` (the sensor's depth noise ``noise_per_m2 r^2``), above the
   RMS of that noise over its points (far from the camera a wall's cells scatter by the
   noise, more than the ratio allows of the inlier distance there),
   or the lighter of the two bands of width ``flank_width`` just outside its inlier band
   (along its extent) holds more than ``max_flank_ratio`` times its weight (a wall or a
   box face has free space on the side the camera sees it from).

Points of dropped clusters or segments are labelled -1: they are left to the point-set
clustering of II-D. The result is deterministic for a given ``rng`` state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numba import types
from numba.extending import intrinsic

from psmscene.config import FeatureConfig
from psmscene.features.unionfind import find_root
from psmscene.geometry import normalize_line
from psmscene.jit import nb

__all__ = [
    "JLinkageParams",
    "LineFit",
    "LineSegment2D",
    "fit_line_segments",
]


class SegmentRules(Protocol):
    """The thresholds of the segment step (module doc steps 2 and 7) that J-linkage and the
    sequential-RANSAC baseline share (:func:`split_segments`)."""

    @property
    def inlier_distance(self) -> float: ...
    @property
    def inlier_distance_per_m2(self) -> float: ...
    @property
    def neighbour_scale(self) -> float: ...
    @property
    def sample_weight_power(self) -> float: ...
    @property
    def min_line_inliers(self) -> int: ...
    @property
    def min_line_weight(self) -> float: ...
    @property
    def min_segment_length(self) -> float: ...
    @property
    def max_segment_gap(self) -> float: ...
    @property
    def max_rms_ratio(self) -> float: ...
    @property
    def end_trim_ratio(self) -> float: ...
    @property
    def flank_width(self) -> float: ...
    @property
    def max_flank_ratio(self) -> float: ...


def segment_checks(p: SegmentRules) -> dict[str, bool]:
    """Validity of each shared threshold (name -> ok), for the parameter classes' checks."""
    return {
        "inlier_distance": p.inlier_distance > 0,
        "inlier_distance_per_m2": p.inlier_distance_per_m2 >= 0,
        "neighbour_scale": p.neighbour_scale > 0,
        "sample_weight_power": p.sample_weight_power >= 0,
        "min_line_inliers": p.min_line_inliers >= 2,
        "min_line_weight": p.min_line_weight >= 0,
        "min_segment_length": p.min_segment_length >= 0,
        "max_segment_gap": p.max_segment_gap > 0,
        "flank_width": p.flank_width >= 0,
        "max_flank_ratio": p.max_flank_ratio >= 0,
        "max_rms_ratio": p.max_rms_ratio > 0,
        "end_trim_ratio": 0 <= p.end_trim_ratio <= 1,
    }


@dataclass(frozen=True, slots=True)
class JLinkageParams:
    """Parameters of :func:`fit_line_segments` (metres, map-cell weights). See the module doc.

    No defaults of its own: the values live in :class:`psmscene.config.FeatureConfig`, and
    :meth:`from_config` is the one place that builds them (paper II-D).
    """

    inlier_distance: float  # m: point-to-line distance of an inlier
    inlier_distance_per_m2: float  # m/m^2: extra tolerance per squared range (origin)
    samples: int  # number of minimal sets (point pairs), M
    neighbour_scale: float  # m: Gaussian scale of the locality bias
    sample_weight_power: float  # sampling probability ~ weight ** power (0 = uniform)
    min_line_inliers: int  # fewer points: not a line / not a segment
    min_line_weight: float  # less weight (e.g. point count): not a line / segment
    min_segment_length: float  # m
    max_segment_gap: float  # m: split a line's points at larger gaps
    max_rms_ratio: float  # segment RMS / RMS inlier distance above this: dropped (inf off)
    end_trim_ratio: float  # cells lighter than this x the line's median cell: no bridge
    flank_width: float  # m: width of the bands beside a segment in the flank test
    max_flank_ratio: float  # lighter flank / segment weight above this: dropped (inf off)
    link_radius: float  # m: clusters merge only across points this close (inf: paper)
    merge_rms_ratio: float  # step 4: merge while union RMS <= ratio * inlier d. (0 off)
    merge_min_points: int  # step 4: clusters with fewer points take no part
    reassign: bool  # step 6: heaviest-first reassignment and refit
    noise_per_m2: float = 0.0  # m/m^2: depth noise sigma = this x r^2 a segment may scatter by

    def __post_init__(self) -> None:
        checks = segment_checks(self) | {
            "samples": self.samples >= 0,
            "link_radius": self.link_radius > 0,
            "merge_rms_ratio": self.merge_rms_ratio >= 0,
            "merge_min_points": self.merge_min_points >= 2,
            "noise_per_m2": self.noise_per_m2 >= 0,
        }
        bad = [name for name, ok in checks.items() if not ok]
        if bad:
            raise ValueError(f"JLinkageParams: invalid {', '.join(bad)}")

    @staticmethod
    def from_config(features: FeatureConfig) -> JLinkageParams:
        """The parameters of a :class:`psmscene.config.FeatureConfig` section."""
        f = features
        return JLinkageParams(
            inlier_distance=f.line_inlier_distance,
            inlier_distance_per_m2=f.line_inlier_distance_per_m2,
            samples=f.jlinkage_samples,
            neighbour_scale=f.jlinkage_neighbour_scale,
            sample_weight_power=f.jlinkage_sample_weight_power,
            min_line_inliers=f.min_line_inliers,
            min_line_weight=f.min_line_weight,
            min_segment_length=f.min_segment_length,
            max_segment_gap=f.max_segment_gap,
            flank_width=f.line_flank_width,
            max_flank_ratio=f.line_max_flank_ratio,
            max_rms_ratio=f.line_max_rms_ratio,
            end_trim_ratio=f.line_end_trim_ratio,
            link_radius=f.jlinkage_link_radius,
            merge_rms_ratio=f.jlinkage_merge_rms_ratio,
            merge_min_points=f.jlinkage_merge_min_points,
            reassign=f.jlinkage_reassign,
        )


@dataclass(frozen=True, slots=True)
class LineSegment2D:
    """One fitted segment on the map: the line x cos(alpha) + y sin(alpha) = d and its extent.

    ``alpha`` is in (-pi/2, pi/2] (geometry.normalize_line); ``start`` and ``end`` are the
    projections onto the line of the extreme member points, ordered along
    geometry.line_direction(alpha); ``indices`` index the input points; ``weight`` is their
    weight sum and ``rms`` their weighted RMS distance to the line (metres).
    """

    alpha: float
    d: float
    start: np.ndarray = field(repr=False)  # (2,) float64
    end: np.ndarray = field(repr=False)  # (2,) float64
    indices: np.ndarray = field(repr=False)  # (k,) int64, ascending
    weight: float = 0.0
    rms: float = 0.0

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.end - self.start))

    @property
    def count(self) -> int:
        return int(self.indices.size)


@dataclass(slots=True)
class LineFit:
    """Result of a line-segment fit: segments (heaviest first) and per-point labels.

    ``labels[i]`` is the index into ``segments`` of the segment point i belongs to, or -1.
    """

    segments: list[LineSegment2D]
    labels: np.ndarray  # (N,) int64

    @staticmethod
    def empty(n: int) -> LineFit:
        return LineFit([], np.full(n, -1, dtype=np.int64))


# --------------------------------------------------------------------------------------
# numba kernels
# --------------------------------------------------------------------------------------


@intrinsic
def _popcount(typingctx, x):  # type: ignore[no-untyped-def]
    """Population count of a uint64 (llvm.ctpop: one instruction on x86-64)."""
    sig = types.uint64(types.uint64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return builder.ctpop(args[0])

    return sig, codegen


@nb.njit(cache=True)
def _splitmix(state: np.ndarray) -> float:
    """Next uniform double in [0, 1) of a splitmix64 stream kept in ``state[0]``."""
    state[0] += np.uint64(0x9E3779B97F4A7C15)
    z = state[0]
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return (z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@nb.njit(cache=True)
def _pick(cum: np.ndarray, target: float) -> int:
    """Smallest j with cum[j] > target (cum non-decreasing)."""
    lo = 0
    hi = cum.shape[0] - 1
    while lo < hi:
        mid = (lo + hi) // 2
        if cum[mid] > target:
            hi = mid
        else:
            lo = mid + 1
    return lo


@nb.njit(cache=True)
def _sample_second(
    pts: np.ndarray, first: np.ndarray, sw: np.ndarray, scale: float, seed: np.uint64
) -> np.ndarray:
    """Second point of each pair: P(j) ~ sw[j] exp(-|p_j - p_first|^2 / 2 s^2), j != first.

    Exact rejection sampling: propose j ~ sw, accept with the Gaussian factor; after
    ``tries`` rejections the O(N) inverse-CDF draw is used for that pair.
    """
    n = pts.shape[0]
    m = first.shape[0]
    out = np.full(m, -1, dtype=np.int64)
    inv = 1.0 / (2.0 * scale * scale)
    cum = np.cumsum(sw)
    total = cum[n - 1]
    state = np.array([seed], dtype=np.uint64)
    tries = 64
    full = np.empty(n)
    for k in range(m):
        i = first[k]
        xi = pts[i, 0]
        yi = pts[i, 1]
        done = False
        for _ in range(tries):
            j = _pick(cum, _splitmix(state) * total)
            if j == i:
                continue
            dx = pts[j, 0] - xi
            dy = pts[j, 1] - yi
            if _splitmix(state) < math.exp(-(dx * dx + dy * dy) * inv):
                out[k] = j
                done = True
                break
        if done:
            continue
        acc = 0.0
        for j in range(n):
            if j != i:
                dx = pts[j, 0] - xi
                dy = pts[j, 1] - yi
                acc += sw[j] * math.exp(-(dx * dx + dy * dy) * inv)
            full[j] = acc
        if acc > 0.0:
            out[k] = _pick(full, _splitmix(state) * acc)
    return out


@nb.njit(cache=True)
def _pair_lines(pts: np.ndarray, first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """(M, 3) lines (nx, ny, d) through the pairs; a degenerate pair gives nx = ny = 0."""
    m = first.shape[0]
    lines = np.zeros((m, 3))
    for k in range(m):
        i = first[k]
        j = second[k]
        dx = pts[j, 0] - pts[i, 0]
        dy = pts[j, 1] - pts[i, 1]
        norm = math.sqrt(dx * dx + dy * dy)
        if norm < 1e-12:
            lines[k, 2] = np.inf
            continue
        lines[k, 0] = -dy / norm
        lines[k, 1] = dx / norm
        lines[k, 2] = lines[k, 0] * pts[i, 0] + lines[k, 1] * pts[i, 1]
    return lines


@nb.njit(cache=True, fastmath=True)
def _preferences(
    pts: np.ndarray, w: np.ndarray, thr: np.ndarray, lines: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Packed preference sets (N, ceil(M/64)) uint64 -- bit m of row i: point i is an inlier
    of line m -- and each line's inlier count and inlier weight."""
    n = pts.shape[0]
    m = lines.shape[0]
    words = max((m + 63) // 64, 1)
    xs = np.ascontiguousarray(pts[:, 0])
    ys = np.ascontiguousarray(pts[:, 1])
    bits_t = np.zeros((words, n), dtype=np.uint64)
    count = np.zeros(m, dtype=np.int64)
    weight = np.zeros(m)
    for k in range(m):
        a = lines[k, 0]
        b = lines[k, 1]
        c = lines[k, 2]
        row = bits_t[k >> 6]
        shift = np.uint64(k & 63)
        cnt = 0
        ws = 0.0
        for p in range(n):
            inl = abs(a * xs[p] + b * ys[p] - c) <= thr[p]
            row[p] |= np.uint64(inl) << shift
            cnt += inl
            ws += w[p] if inl else 0.0
        count[k] = cnt
        weight[k] = ws
    return np.ascontiguousarray(bits_t.T), count, weight


@nb.njit(cache=True)
def _keep_columns(bits: np.ndarray, keep: np.ndarray) -> None:
    """Clear, in place, the bits of the hypotheses (columns) that are not kept."""
    for wd in range(bits.shape[1]):
        mask = np.uint64(0)
        for k in range(wd * 64, min(wd * 64 + 64, keep.shape[0])):
            if keep[k]:
                mask |= np.uint64(1) << np.uint64(k - wd * 64)
        for p in range(bits.shape[0]):
            bits[p, wd] &= mask


@nb.njit(cache=True)
def _row_hashes(bits: np.ndarray) -> np.ndarray:
    """A 64-bit hash per row (for grouping identical preference sets)."""
    n = bits.shape[0]
    out = np.empty(n, dtype=np.uint64)
    for r in range(n):
        h = np.uint64(0xCBF29CE484222325)
        for w in range(bits.shape[1]):
            h = (h ^ bits[r, w]) * np.uint64(0x100000001B3)
            h ^= h >> np.uint64(29)
        out[r] = h
    return out


@nb.njit(cache=True)
def _groups_exact(bits: np.ndarray, first_of: np.ndarray, inverse: np.ndarray) -> bool:
    """True when every row equals the representative row of its hash group."""
    for r in range(bits.shape[0]):
        q = first_of[inverse[r]]
        for w in range(bits.shape[1]):
            if bits[r, w] != bits[q, w]:
                return False
    return True


def unique_rows(bits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distinct rows of a packed preference matrix and each row's index among them."""
    h = _row_hashes(bits)
    _, first_of, inverse = np.unique(h, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    if _groups_exact(bits, first_of, inverse):
        return np.ascontiguousarray(bits[first_of]), inverse
    uniq, inverse = np.unique(bits, axis=0, return_inverse=True)  # hash collision: exact path
    return np.ascontiguousarray(uniq), inverse.reshape(-1)


@nb.njit(cache=True)
def _jaccard(bits: np.ndarray, counts: np.ndarray, a: int, b: int) -> float:
    inter = 0
    for w in range(bits.shape[1]):
        inter += _popcount(bits[a, w] & bits[b, w])
    if inter == 0:
        return 1.0
    union = counts[a] + counts[b] - inter
    return 1.0 - inter / union


@nb.njit(cache=True)
def _row_counts(bits: np.ndarray) -> np.ndarray:
    """Size of each row's preference set (set bits per row)."""
    k = bits.shape[0]
    counts = np.zeros(k, dtype=np.int64)
    for r in range(k):
        c = 0
        for w in range(bits.shape[1]):
            c += _popcount(bits[r, w])
        counts[r] = c
    return counts


@nb.njit(cache=True)
def _nearest(dist: np.ndarray, active: np.ndarray, r: int, best: float) -> tuple[float, int]:
    """Smallest ``dist[r, s]`` below ``best`` over active s != r, and that s (-1: none)."""
    arg = -1
    for s in range(dist.shape[0]):
        if s != r and active[s] and dist[r, s] < best:
            best = dist[r, s]
            arg = s
    return best, arg


@nb.njit(cache=True)
def _resolve_roots(parent: np.ndarray) -> None:
    """Point every element (parent >= 0) straight at its root, in place."""
    for r in range(parent.shape[0]):
        if parent[r] >= 0:
            parent[r] = find_root(parent, r)


@nb.njit(cache=True)
def _agglomerate(bits_in: np.ndarray) -> np.ndarray:
    """J-linkage clustering of K preference sets; returns each row's cluster root, -1 if empty.

    Rows must be distinct. Keeps the Jaccard distance matrix ``dist`` and for each active row
    ``low[r]`` <= min_s dist[r, s], exact when ``exact[r]``. The next merge is the row of
    smallest ``low``; a row that is not exact is rescanned first. After merging b into a, only
    row a is recomputed; other rows stay valid lower bounds (only their distance to a changed).
    """
    k = bits_in.shape[0]
    bits = bits_in.copy()
    counts = _row_counts(bits)
    active = counts > 0
    parent = np.arange(k)
    for r in range(k):
        if not active[r]:
            parent[r] = -1
    dist = np.ones((k, k), dtype=np.float32)
    for a in range(k):
        if not active[a]:
            continue
        for b in range(a + 1, k):
            if active[b]:
                dab = _jaccard(bits, counts, a, b)
                dist[a, b] = dab
                dist[b, a] = dab
    low = np.ones(k, dtype=np.float32)
    near = np.full(k, -1, dtype=np.int64)
    exact = np.ones(k, dtype=np.bool_)
    for r in range(k):
        if active[r]:
            low[r], near[r] = _nearest(dist, active, r, np.float32(1.0))
    while True:
        r = -1
        best = np.float32(1.0)
        for s in range(k):
            if active[s] and low[s] < best:
                best = low[s]
                r = s
        if r < 0:
            break  # every distance is 1
        if not exact[r]:
            low[r], near[r] = _nearest(dist, active, r, np.float32(1.0))
            exact[r] = True
            continue
        a = min(r, near[r])
        b = max(r, near[r])
        _intersect(bits, counts, a, b)  # merge b into a
        active[b] = False
        parent[b] = a
        low[b] = 1.0
        best = np.float32(1.0)
        arg = -1
        for s in range(k):
            if s == a or not active[s]:
                continue
            if dist[a, s] < 1.0 and dist[b, s] < 1.0:
                dsa = np.float32(_jaccard(bits, counts, a, s))
            else:
                dsa = np.float32(1.0)  # (A n B) n S is empty when A n S or B n S is
            dist[a, s] = dsa
            dist[s, a] = dsa
            if dsa < best:
                best = dsa
                arg = s
            if dsa <= low[s]:
                low[s] = dsa
                near[s] = a
                exact[s] = True
            elif near[s] == a or near[s] == b:
                exact[s] = False  # its minimum went up: low[s] stays a lower bound
        low[a] = best
        near[a] = arg
        exact[a] = True
    _resolve_roots(parent)
    return parent


@nb.njit(cache=True)
def _radius_pairs(pts: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """All index pairs i < j with |p_i - p_j| <= radius (bucket grid of side >= radius)."""
    n = pts.shape[0]
    if n < 2:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    x0 = pts[:, 0].min()
    y0 = pts[:, 1].min()
    x1 = pts[:, 0].max()
    y1 = pts[:, 1].max()
    # bucket side: >= radius, and at most ~4n buckets so the table stays small
    side = max(radius, math.sqrt((x1 - x0 + radius) * (y1 - y0 + radius) / (4.0 * n)))
    nx = int((x1 - x0) / side) + 3
    ny = int((y1 - y0) / side) + 3
    key = np.empty(n, dtype=np.int64)
    for i in range(n):
        key[i] = (int((pts[i, 0] - x0) / side) + 1) * ny + int((pts[i, 1] - y0) / side) + 1
    first = np.zeros(nx * ny + 1, dtype=np.int64)
    for i in range(n):
        first[key[i] + 1] += 1
    for b in range(nx * ny):
        first[b + 1] += first[b]
    order = np.empty(n, dtype=np.int64)  # counting sort by bucket, stable
    fill = first[:-1].copy()
    for i in range(n):
        order[fill[key[i]]] = i
        fill[key[i]] += 1
    bound = 0
    for i in range(n):
        for dx in range(-1, 2):
            b = key[i] + dx * ny
            bound += first[b + 2] - first[b - 1]
    out_i = np.empty(bound // 2 + n, dtype=np.int64)
    out_j = np.empty(bound // 2 + n, dtype=np.int64)
    r2 = radius * radius
    m = 0
    for i in range(n):
        xi = pts[i, 0]
        yi = pts[i, 1]
        for dx in range(-1, 2):
            b = key[i] + dx * ny
            for q in range(first[b - 1], first[b + 2]):
                j = order[q]
                if j <= i:
                    continue
                ddx = pts[j, 0] - xi
                ddy = pts[j, 1] - yi
                if ddx * ddx + ddy * ddy <= r2:
                    out_i[m] = i
                    out_j[m] = j
                    m += 1
    return out_i[:m].copy(), out_j[:m].copy()


@nb.njit(cache=True)
def _rescan(
    r: int,
    bits: np.ndarray,
    counts: np.ndarray,
    parent: np.ndarray,
    pool: np.ndarray,
    start: np.ndarray,
    size: np.ndarray,
    mark: np.ndarray,
    stamp: int,
    low: np.ndarray,
    near: np.ndarray,
) -> None:
    """Exact nearest neighbour of cluster r; compacts its neighbour list in place."""
    mark[r] = stamp
    best = 1.0
    arg = -1
    n_new = 0
    s0 = start[r]
    for q in range(s0, s0 + size[r]):
        s = find_root(parent, pool[q])
        if mark[s] == stamp:
            continue
        mark[s] = stamp
        pool[s0 + n_new] = s
        n_new += 1
        if counts[s] == 0:
            continue
        d = _jaccard(bits, counts, r, s)
        if d < best:
            best = d
            arg = s
    size[r] = n_new
    low[r] = best
    near[r] = arg


_BLOCK = 32  # block size of the two-level minimum over clusters


@nb.njit(cache=True)
def _block_update(low: np.ndarray, bmin: np.ndarray, r: int) -> None:
    """Recompute the minimum of the block holding r."""
    b = r // _BLOCK
    lo = b * _BLOCK
    hi = min(lo + _BLOCK, low.shape[0])
    v = np.inf
    for q in range(lo, hi):
        if low[q] < v:
            v = low[q]
    bmin[b] = v


@nb.njit(cache=True)
def _argmin_blocks(low: np.ndarray, bmin: np.ndarray) -> int:
    """Index of the smallest ``low`` (first one on ties) from the block minima."""
    bb = 0
    for b in range(1, bmin.shape[0]):
        if bmin[b] < bmin[bb]:
            bb = b
    lo = bb * _BLOCK
    hi = min(lo + _BLOCK, low.shape[0])
    r = lo
    for q in range(lo + 1, hi):
        if low[q] < low[r]:
            r = q
    return r


@nb.njit(cache=True)
def _adjacency(
    ea: np.ndarray, eb: np.ndarray, k: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Adjacency lists of k nodes in a pool with room to grow: (pool, start, size, top);
    node r owns pool[start[r]:start[r] + size[r]], pool[top:] is free."""
    m = ea.shape[0]
    deg = np.zeros(k, dtype=np.int64)
    for e in range(m):
        deg[ea[e]] += 1
        deg[eb[e]] += 1
    cap = max(4 * (2 * m + k), 64)
    pool = np.empty(cap, dtype=np.int64)
    start = np.zeros(k, dtype=np.int64)
    size = np.zeros(k, dtype=np.int64)
    acc = 0
    for r in range(k):
        start[r] = acc
        acc += deg[r]
    for e in range(m):
        a = ea[e]
        b = eb[e]
        pool[start[a] + size[a]] = b
        size[a] += 1
        pool[start[b] + size[b]] = a
        size[b] += 1
    return pool, start, size, acc


@nb.njit(cache=True)
def _edge_nearest(
    bits: np.ndarray, counts: np.ndarray, empty: np.ndarray, ea: np.ndarray, eb: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Exact nearest neighbour along the edges of each node, each edge once: (low, near);
    a non-empty node with no neighbour below 1 gets 1."""
    k = counts.shape[0]
    low = np.full(k, np.inf)
    near = np.full(k, -1, dtype=np.int64)
    for e in range(ea.shape[0]):
        a = ea[e]
        b = eb[e]
        if empty[a] or empty[b]:
            continue
        dab = _jaccard(bits, counts, a, b)
        if dab < low[a]:
            low[a] = dab
            near[a] = b
        if dab < low[b]:
            low[b] = dab
            near[b] = a
    for r in range(k):
        if low[r] > 1.0 and not empty[r]:
            low[r] = 1.0
    return low, near


@nb.njit(cache=True)
def _intersect(bits: np.ndarray, counts: np.ndarray, a: int, b: int) -> None:
    """Merge row b into row a: a's preference set becomes the intersection (and its count)."""
    c = 0
    for w in range(bits.shape[1]):
        bits[a, w] &= bits[b, w]
        c += _popcount(bits[a, w])
    counts[a] = c


@nb.njit(cache=True)
def _union_lists(
    a: int,
    b: int,
    parent: np.ndarray,
    pool: np.ndarray,
    start: np.ndarray,
    size: np.ndarray,
    mark: np.ndarray,
    stamp: int,
    top: int,
) -> tuple[np.ndarray, int]:
    """New neighbour list of a after b merged into it: the roots of both lists, without a,
    deduplicated, appended at ``top`` (the pool grows when full). Returns (pool, top)."""
    mark[a] = stamp
    need = size[a] + size[b]
    if top + need > pool.shape[0]:
        grown = np.empty(2 * (top + need), dtype=np.int64)
        grown[:top] = pool[:top]
        pool = grown
    new_start = top
    n_new = 0
    for src in (a, b):
        for q in range(start[src], start[src] + size[src]):
            s = find_root(parent, pool[q])
            if mark[s] != stamp:
                mark[s] = stamp
                pool[new_start + n_new] = s
                n_new += 1
    start[a] = new_start
    size[a] = n_new
    size[b] = 0
    return pool, new_start + n_new


@nb.njit(cache=True)
def _agglomerate_graph(bits_in: np.ndarray, ea: np.ndarray, eb: np.ndarray) -> np.ndarray:
    """J-linkage clustering restricted to the edges (ea[k], eb[k]) of a neighbourhood graph.

    Clusters merge only along edges (a cluster's neighbours are the union of its members').
    As in :func:`_agglomerate`, ``low[r]`` is a lower bound of cluster r's smallest distance,
    exact when ``exact[r]``; the next merge is found from block minima of ``low``, a row that
    is not exact is rescanned first. A merge costs O(degree). Returns each row's root, -1
    for an empty preference set.
    """
    k = bits_in.shape[0]
    bits = bits_in.copy()
    counts = _row_counts(bits)
    empty = counts == 0
    parent = np.arange(k)
    pool, start, size, top = _adjacency(ea, eb, k)
    low, near = _edge_nearest(bits, counts, empty, ea, eb)
    exact = np.ones(k, dtype=np.bool_)
    mark = np.full(k, -1, dtype=np.int64)
    stamp = 0
    bmin = np.full((k + _BLOCK - 1) // _BLOCK, np.inf)
    for r in range(0, k, _BLOCK):
        _block_update(low, bmin, r)
    while True:
        r = _argmin_blocks(low, bmin)
        if low[r] >= 1.0:
            break  # every distance is 1
        if not exact[r]:
            stamp += 1
            _rescan(r, bits, counts, parent, pool, start, size, mark, stamp, low, near)
            exact[r] = True
            _block_update(low, bmin, r)
            continue
        a = min(r, near[r])
        b = max(r, near[r])
        _intersect(bits, counts, a, b)
        parent[b] = a
        low[b] = np.inf
        _block_update(low, bmin, b)
        stamp += 1
        pool, top = _union_lists(a, b, parent, pool, start, size, mark, stamp, top)
        best = 1.0
        arg = -1
        for q in range(start[a], start[a] + size[a]):
            s = pool[q]
            if empty[s]:
                continue
            d = _jaccard(bits, counts, a, s)
            if d < best:
                best = d
                arg = s
            if d <= low[s]:
                low[s] = d
                near[s] = a
                exact[s] = True
                if d < bmin[s // _BLOCK]:
                    bmin[s // _BLOCK] = d
            elif near[s] == a or near[s] == b:
                exact[s] = False  # its minimum may have gone up: low[s] stays a lower bound
        low[a] = best if arg >= 0 else np.inf
        near[a] = arg
        exact[a] = True
        _block_update(low, bmin, a)
    out = np.empty(k, dtype=np.int64)
    for r in range(k):
        out[r] = -1 if empty[r] else find_root(parent, r)
    return out


@nb.njit(cache=True)
def _union_cost(m: np.ndarray, a: int, b: int) -> float:
    """Weighted mean squared TLS residual of the union of clusters a and b over their mean
    squared inlier distance. Rows of m: (sw, swx, swy, swxx, swxy, swyy, sw thr^2)."""
    sw = m[a, 0] + m[b, 0]
    if sw <= 0.0:
        return np.inf
    mx = (m[a, 1] + m[b, 1]) / sw
    my = (m[a, 2] + m[b, 2]) / sw
    cxx = (m[a, 3] + m[b, 3]) / sw - mx * mx
    cxy = (m[a, 4] + m[b, 4]) / sw - mx * my
    cyy = (m[a, 5] + m[b, 5]) / sw - my * my
    lam = 0.5 * (cxx + cyy) - math.sqrt(0.25 * (cxx - cyy) ** 2 + cxy * cxy)
    return max(lam, 0.0) / ((m[a, 6] + m[b, 6]) / sw)


@nb.njit(cache=True)
def _merge_collinear(m_in: np.ndarray, max_cost: float) -> np.ndarray:
    """Greedy merging of clusters whose union is still one line (cost <= max_cost).

    Returns each cluster's root. Same lower-bound bookkeeping as :func:`_agglomerate`.
    """
    k = m_in.shape[0]
    m = m_in.copy()
    parent = np.arange(k)
    active = np.ones(k, dtype=np.bool_)
    cost = np.full((k, k), np.inf)
    for a in range(k):
        for b in range(a + 1, k):
            c = _union_cost(m, a, b)
            cost[a, b] = c
            cost[b, a] = c
    low = np.full(k, np.inf)
    near = np.full(k, -1, dtype=np.int64)
    exact = np.ones(k, dtype=np.bool_)
    for r in range(k):
        low[r], near[r] = _nearest(cost, active, r, np.inf)
    while True:
        r = -1
        best = max_cost
        for s in range(k):
            if active[s] and low[s] <= best:
                if r < 0 or low[s] < best:
                    best = low[s]
                    r = s
        if r < 0:
            break
        if not exact[r]:
            low[r], near[r] = _nearest(cost, active, r, np.inf)
            exact[r] = True
            continue
        a = min(r, near[r])
        b = max(r, near[r])
        for j in range(m.shape[1]):
            m[a, j] += m[b, j]
        active[b] = False
        parent[b] = a
        low[b] = np.inf
        low[a] = np.inf
        near[a] = -1
        for s in range(k):
            if s == a or not active[s]:
                continue
            c = _union_cost(m, a, s)
            cost[a, s] = c
            cost[s, a] = c
            if c < low[a]:
                low[a] = c
                near[a] = s
            if c <= low[s]:
                low[s] = c
                near[s] = a
                exact[s] = True
            elif near[s] == a or near[s] == b:
                exact[s] = False
        exact[a] = True
    _resolve_roots(parent)
    return parent


# --------------------------------------------------------------------------------------
# shared geometry of the post-processing (also used by line_ransac)
# --------------------------------------------------------------------------------------


def check_points(points: np.ndarray, weights: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Validate (N, 2) points and (N,) non-negative weights; returns float64 copies."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"points must be (N, 2), got shape {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError("points must be finite")
    n = pts.shape[0]
    if weights is None:
        w = np.ones(n)
    else:
        w = np.asarray(weights, dtype=np.float64)
        if w.shape != (n,):
            raise ValueError(f"weights must be ({n},), got shape {w.shape}")
        if not np.all(np.isfinite(w)) or np.any(w < 0):
            raise ValueError("weights must be finite and non-negative")
    return np.ascontiguousarray(pts), np.ascontiguousarray(w)


def compact_labels(labels: np.ndarray, n: int) -> np.ndarray:
    """Relabel non-negative labels < n as 0, 1, ... in increasing order of the old label."""
    present = np.zeros(n + 1, dtype=np.int64)
    present[labels + 1] = 1
    ids = np.cumsum(present) - 1
    return ids[labels + 1]


def point_thresholds(
    pts: np.ndarray, inlier_distance: float, per_m2: float, origin: np.ndarray | None
) -> np.ndarray:
    """Per-point inlier distance: inlier_distance + per_m2 * |p - origin|^2."""
    thr = np.full(pts.shape[0], inlier_distance)
    if origin is not None and per_m2 > 0:
        o = np.asarray(origin, dtype=np.float64).reshape(2)
        thr += per_m2 * np.sum((pts - o) ** 2, axis=1)
    return thr


def sample_pairs(
    pts: np.ndarray,
    w: np.ndarray,
    samples: int,
    neighbour_scale: float,
    weight_power: float,
    rng: np.random.Generator,
    candidates: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Locality-biased minimal sets: (first, second) index arrays into ``pts`` (second -1 = none).

    ``candidates`` restricts sampling to a subset (sequential RANSAC); indices are global.
    """
    idx = np.arange(pts.shape[0]) if candidates is None else np.asarray(candidates)
    sub = np.ascontiguousarray(pts[idx])
    sw = w[idx] ** weight_power if weight_power > 0 else np.ones(idx.size)
    total = float(sw.sum())
    if idx.size < 2 or samples <= 0 or total <= 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    first = rng.choice(idx.size, size=samples, p=sw / total).astype(np.int64)
    seed = np.uint64(rng.integers(0, 2**63, dtype=np.int64))
    second = _sample_second(sub, first, sw, float(neighbour_scale), seed)
    ok = second >= 0
    return idx[first[ok]], idx[second[ok]]


def _normal_angles(cxx: np.ndarray, cxy: np.ndarray, cyy: np.ndarray) -> np.ndarray:
    """Angle of the unit normal (smallest-variance direction) of 2x2 covariances."""
    major = 0.5 * np.arctan2(2.0 * cxy, cxx - cyy)
    return major + 0.5 * np.pi


@nb.njit(cache=True)
def _moments(
    pts: np.ndarray, w: np.ndarray, thr: np.ndarray, labels: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per label 0..n-1: weighted moments (sw, swx, swy, swxx, swxy, swyy, sw thr^2) of the
    points about the mean of all labelled points (returned), and the point count. A label
    whose weights are all zero uses unit weights."""
    m = np.zeros((n, 7))
    count = np.zeros(n, dtype=np.int64)
    wsum = np.zeros(n)
    ref = np.zeros(2)
    k = 0
    for i in range(labels.shape[0]):
        if labels[i] >= 0:
            ref[0] += pts[i, 0]
            ref[1] += pts[i, 1]
            k += 1
            wsum[labels[i]] += w[i]
    if k > 0:
        ref /= k
    for i in range(labels.shape[0]):
        g = labels[i]
        if g < 0:
            continue
        wi = w[i] if wsum[g] > 0 else 1.0
        x = pts[i, 0] - ref[0]
        y = pts[i, 1] - ref[1]
        m[g, 0] += wi
        m[g, 1] += wi * x
        m[g, 2] += wi * y
        m[g, 3] += wi * x * x
        m[g, 4] += wi * x * y
        m[g, 5] += wi * y * y
        m[g, 6] += wi * thr[i] * thr[i]
        count[g] += 1
    return m, count, ref


def lines_from_moments(m: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weighted TLS lines (alpha, d) and RMS residuals of moment rows (see _moments)."""
    sw = np.where(m[:, 0] > 0, m[:, 0], 1.0)
    mx, my = m[:, 1] / sw, m[:, 2] / sw
    cxx = m[:, 3] / sw - mx * mx
    cxy = m[:, 4] / sw - mx * my
    cyy = m[:, 5] / sw - my * my
    alpha = _normal_angles(cxx, cxy, cyy)
    d = (mx + ref[0]) * np.cos(alpha) + (my + ref[1]) * np.sin(alpha)
    lam_min = 0.5 * (cxx + cyy) - np.sqrt(0.25 * (cxx - cyy) ** 2 + cxy**2)
    return alpha, d, np.sqrt(np.maximum(lam_min, 0.0))


def fit_lines(
    pts: np.ndarray, w: np.ndarray, labels: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Weighted TLS line per label 0..n-1: (alpha, d, weight, count, rms); labels < 0 ignored.

    alpha is the normal angle (not normalised); a label with zero weight uses unit weights.
    """
    m, count, ref = _moments(pts, w, np.zeros(pts.shape[0]), labels, n)
    alpha, d, rms = lines_from_moments(m, ref)
    weight = np.bincount(labels[labels >= 0], w[labels >= 0], minlength=n)
    return alpha, d, weight, count, rms


@nb.njit(cache=True)
def _flanks(
    pts: np.ndarray,
    w: np.ndarray,
    thr: np.ndarray,
    alpha: np.ndarray,
    d: np.ndarray,
    t0: np.ndarray,
    t1: np.ndarray,
    width: float,
) -> np.ndarray:
    """Per segment, the weight in the lighter of the two bands (thr, thr + width] beside its
    line, along its extent [t0, t1]."""
    out = np.zeros(alpha.shape[0])
    for g in range(alpha.shape[0]):
        c = math.cos(alpha[g])
        s = math.sin(alpha[g])
        pos = 0.0
        neg = 0.0
        for i in range(pts.shape[0]):
            r = pts[i, 0] * c + pts[i, 1] * s - d[g]
            if abs(r) <= thr[i] or abs(r) > thr[i] + width:
                continue
            t = -pts[i, 0] * s + pts[i, 1] * c
            if t0[g] <= t <= t1[g]:
                if r > 0:
                    pos += w[i]
                else:
                    neg += w[i]
        out[g] = min(pos, neg)
    return out


def _weighted_median(values: np.ndarray, groups: np.ndarray, n: int) -> np.ndarray:
    """Per group 0..n-1, the value below which half of the group's total value lies
    (the weighted median of the values, each weighted by itself); 0 for an empty group."""
    order = np.lexsort((values, groups))
    v, g = values[order], groups[order]
    total = np.bincount(g, v, minlength=n)
    cum = np.cumsum(v)
    before = np.concatenate([[0.0], np.cumsum(total)[:-1]])
    reached = cum - before[g] >= 0.5 * total[g]
    out = np.zeros(n)
    idx = np.flatnonzero(reached)
    first = np.full(n, -1)
    first[g[idx[::-1]]] = idx[::-1]  # the first index that reached half, per group
    out[first >= 0] = v[first[first >= 0]]
    return out


def _gap_runs(
    pts: np.ndarray,
    w: np.ndarray,
    labels: np.ndarray,
    alpha: np.ndarray,
    max_gap: float,
    end_trim_ratio: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Step 7, first half: each line's points split into runs at gaps (module doc).

    Returns (members, seg_of, brk): the points in runs, sorted by line and along it, the run
    of each, and where a run starts; None when no point is in a run.
    """
    members = np.flatnonzero(labels >= 0)
    if members.size == 0:
        return None
    lab = labels[members]
    t = -pts[members, 0] * np.sin(alpha[lab]) + pts[members, 1] * np.cos(alpha[lab])
    order = np.lexsort((t, lab))
    members, lab, t = members[order], lab[order], t[order]
    # solid points: weight >= end_trim_ratio * the line's weighted median cell weight; runs of
    # solid points are split at gaps, the light points inside a run's extent join it
    solid = w[members] >= end_trim_ratio * _weighted_median(w[members], lab, alpha.size)[lab]
    sidx = np.flatnonzero(solid)
    if sidx.size == 0:
        return None
    brk = np.ones(sidx.size, dtype=bool)
    brk[1:] = (lab[sidx[1:]] != lab[sidx[:-1]]) | (np.diff(t[sidx]) > max_gap)
    run = np.cumsum(brk) - 1
    pos = np.arange(members.size)
    prev = np.searchsorted(sidx, pos, side="right") - 1
    nxt = np.searchsorted(sidx, pos, side="left")
    inside = (prev >= 0) & (nxt < sidx.size)
    inside[inside] = run[prev[inside]] == run[nxt[inside]]
    members = members[inside]
    seg_of = run[prev[inside]]
    brk = np.ones(members.size, dtype=bool)
    brk[1:] = seg_of[1:] != seg_of[:-1]
    return members, seg_of, brk


def _segment_list(
    kept: np.ndarray,
    s_alpha: np.ndarray,
    s_d: np.ndarray,
    tmin: np.ndarray,
    tmax: np.ndarray,
    s_weight: np.ndarray,
    s_rms: np.ndarray,
    out_labels: np.ndarray,
) -> list[LineSegment2D]:
    """Step 7, last part: the kept runs (in order) as normalised segments."""
    by_segment = np.argsort(out_labels, kind="stable")  # ascending point index per segment
    bounds = np.searchsorted(out_labels[by_segment], np.arange(kept.size + 1))
    segments: list[LineSegment2D] = []
    for k, s in enumerate(kept):
        a_raw = float(s_alpha[s])
        a, dd = normalize_line(a_raw, float(s_d[s]))
        c, si = math.cos(a), math.sin(a)
        # along-coordinates on the normalised line (its direction may have flipped)
        sign = 1.0 if math.cos(a - a_raw) > 0 else -1.0
        t0, t1 = sorted((sign * float(tmin[s]), sign * float(tmax[s])))
        normal = np.array([c, si])
        direction = np.array([-si, c])
        idx = by_segment[bounds[k] : bounds[k + 1]]
        segments.append(
            LineSegment2D(
                alpha=a,
                d=dd,
                start=dd * normal + t0 * direction,
                end=dd * normal + t1 * direction,
                indices=idx.astype(np.int64),
                weight=float(s_weight[s]),
                rms=float(s_rms[s]),
            )
        )
    return segments


def split_segments(
    pts: np.ndarray,
    w: np.ndarray,
    thr: np.ndarray,
    labels: np.ndarray,
    alpha: np.ndarray,
    d: np.ndarray,
    rules: SegmentRules,
    noise: np.ndarray | None = None,
) -> LineFit:
    """Step 7 of the module doc: split each line's points at gaps, refit, filter, label.

    ``labels`` (N,) assigns points to the lines (alpha, d) (or -1); ``rules`` gives the
    gap, count, weight, length, RMS and flank thresholds (paper II-D). With ``noise``
    (N,), the depth-noise sigma at each point, the RMS test keeps a segment that scatters
    by no more than that noise (weighted RMS over its points), whatever its inlier distance.
    """
    n = pts.shape[0]
    runs = _gap_runs(pts, w, labels, alpha, rules.max_segment_gap, rules.end_trim_ratio)
    if runs is None:
        return LineFit.empty(n)
    members, seg_of, brk = runs
    n_seg = int(seg_of[-1]) + 1
    seg_labels = np.full(n, -1, dtype=np.int64)
    seg_labels[members] = seg_of
    s_alpha, s_d, s_weight, s_count, s_rms = fit_lines(pts, w, seg_labels, n_seg)
    # extent along each segment's own line
    ts = -pts[members, 0] * np.sin(s_alpha[seg_of]) + pts[members, 1] * np.cos(s_alpha[seg_of])
    starts = np.flatnonzero(brk)
    tmin = np.minimum.reduceat(ts, starts)
    tmax = np.maximum.reduceat(ts, starts)
    length = tmax - tmin
    keep = (s_count >= rules.min_line_inliers) & (s_weight >= rules.min_line_weight)
    keep &= length >= rules.min_segment_length
    keep &= s_weight > 0
    max_rms_ratio = rules.max_rms_ratio
    if math.isfinite(max_rms_ratio):
        thr2 = np.bincount(seg_of, w[members] * thr[members] ** 2, minlength=n_seg)
        sw = np.where(s_weight > 0, s_weight, 1.0)
        band = s_rms**2 <= max_rms_ratio**2 * thr2 / sw
        if noise is not None:
            # a far wall scatters by the sensor's noise, more than the ratio allows of its
            # inlier distance there (at 6.5 m 8 cm against 0.4 x 0.17 m); near the camera
            # the noise is far below that allowance, and the test is the ratio's alone
            noise2 = np.bincount(seg_of, w[members] * noise[members] ** 2, minlength=n_seg)
            band |= s_rms**2 <= noise2 / sw
        keep &= band
    if rules.flank_width > 0 and np.any(keep):
        ks = np.flatnonzero(keep)
        flank = _flanks(pts, w, thr, s_alpha[ks], s_d[ks], tmin[ks], tmax[ks], rules.flank_width)
        keep[ks] = flank <= rules.max_flank_ratio * s_weight[ks]
    kept = np.flatnonzero(keep)
    kept = kept[np.lexsort((kept, -s_weight[kept]))]  # heaviest first, stable
    new_index = np.full(n_seg, -1, dtype=np.int64)
    new_index[kept] = np.arange(kept.size)
    out_labels = np.full(n, -1, dtype=np.int64)
    out_labels[members] = new_index[seg_of]
    segments = _segment_list(kept, s_alpha, s_d, tmin, tmax, s_weight, s_rms, out_labels)
    return LineFit(segments, out_labels)


# --------------------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------------------


def fit_line_segments(
    points: np.ndarray,
    weights: np.ndarray | None,
    params: JLinkageParams,
    rng: np.random.Generator,
    *,
    origin: np.ndarray | None = None,
) -> LineFit:
    """Fit line segments to weighted 2-D map points by J-linkage (paper II-D).

    Args:
        points: (N, 2) map coordinates in metres (e.g. centres of occupied map cells).
        weights: (N,) non-negative weights (e.g. point counts per cell), or None for ones.
        params: see :class:`JLinkageParams` and the module doc for every step.
        rng: the only source of randomness; the same state gives the same result.
        origin: (2,) camera position on the map; with ``params.inlier_distance_per_m2 > 0``
            the inlier distance grows with the squared range from it.

    Returns:
        A :class:`LineFit`: segments heaviest first, and each point's segment index or -1.

    Raises:
        ValueError: on malformed points or weights.
    """
    pts, w = check_points(points, weights)
    n = pts.shape[0]
    if n < params.min_line_inliers or n < 2 or params.samples == 0:
        return LineFit.empty(n)
    thr = point_thresholds(pts, params.inlier_distance, params.inlier_distance_per_m2, origin)
    first, second = sample_pairs(
        pts, w, params.samples, params.neighbour_scale, params.sample_weight_power, rng
    )
    if first.size == 0:
        return LineFit.empty(n)
    lines = _pair_lines(pts, first, second)
    # a kept cluster's points all prefer every hypothesis of its set, so a hypothesis with
    # fewer inliers (or less weight) than a kept line needs can never be in one: drop it
    bits, count, support = _preferences(pts, w, thr, lines)
    strong = (count >= params.min_line_inliers) & (support >= params.min_line_weight)
    if not np.any(strong):
        return LineFit.empty(n)
    _keep_columns(bits, strong)
    uniq, inverse = unique_rows(bits)
    if math.isinf(params.link_radius):
        roots = _agglomerate(uniq)  # every pair of clusters may merge: the paper's J-linkage
    else:
        pi, pj = _radius_pairs(pts, params.link_radius)
        a, b = inverse[pi], inverse[pj]
        other = a != b  # duplicate edges are harmless: adjacency lists are deduplicated
        roots = _agglomerate_graph(uniq, a[other], b[other])
    point_root = roots[inverse]
    # compact cluster ids, filter small / light clusters
    valid = point_root >= 0
    cluster = np.full(n, -1, dtype=np.int64)
    if not np.any(valid):
        return LineFit.empty(n)
    cluster[valid] = compact_labels(point_root[valid], uniq.shape[0])
    n_cl = int(cluster.max()) + 1
    if params.merge_rms_ratio > 0:
        cluster = _merge_clusters(pts, w, thr, cluster, n_cl, params)
        n_cl = int(cluster.max()) + 1
    count = np.bincount(cluster[valid], minlength=n_cl)
    weight = np.bincount(cluster[valid], w[valid], minlength=n_cl)
    good = (count >= params.min_line_inliers) & (weight >= params.min_line_weight)
    remap = np.full(n_cl, -1, dtype=np.int64)
    remap[good] = np.arange(int(good.sum()))
    labels = np.where(valid, remap[np.maximum(cluster, 0)], -1)
    n_lines = int(good.sum())
    if n_lines == 0:
        return LineFit.empty(n)
    alpha, d, _, _, _ = fit_lines(pts, w, labels, n_lines)
    if params.reassign:
        labels = _reassign(pts, w, thr, labels, alpha, d, params.max_segment_gap)
        alpha, d, _, _, _ = fit_lines(pts, w, labels, n_lines)
    noise = None
    if params.noise_per_m2 > 0 and origin is not None:  # sigma = noise_per_m2 r^2
        noise = point_thresholds(pts, 0.0, params.noise_per_m2, origin)
    return split_segments(pts, w, thr, labels, alpha, d, params, noise)


def _merge_clusters(
    pts: np.ndarray,
    w: np.ndarray,
    thr: np.ndarray,
    cluster: np.ndarray,
    n_cl: int,
    params: JLinkageParams,
) -> np.ndarray:
    """Step 4: merge clusters (>= merge_min_points) whose union is still one line."""
    valid = cluster >= 0
    count = np.bincount(cluster[valid], minlength=n_cl)
    big = np.flatnonzero(count >= params.merge_min_points)
    if big.size < 2:
        return cluster
    pos = np.full(n_cl + 1, -1, dtype=np.int64)
    pos[big + 1] = np.arange(big.size)
    mom, _, _ = _moments(pts, w, thr, pos[cluster + 1], big.size)
    roots = _merge_collinear(mom, params.merge_rms_ratio**2)
    new_id = np.arange(n_cl)
    new_id[big] = big[roots]
    out = np.where(valid, new_id[np.maximum(cluster, 0)], -1)
    out[valid] = compact_labels(out[valid], n_cl)
    return out


@nb.njit(cache=True)
def _claim(
    pts: np.ndarray,
    thr: np.ndarray,
    labels: np.ndarray,
    alpha: np.ndarray,
    d: np.ndarray,
    order: np.ndarray,
    max_gap: float,
) -> np.ndarray:
    """Lines in ``order`` claim the unclaimed points within their inlier distance and within
    their members' along-line range extended by ``max_gap``."""
    n = pts.shape[0]
    n_lines = alpha.shape[0]
    c = np.cos(alpha)
    s = np.sin(alpha)
    lo = np.full(n_lines, np.inf)
    hi = np.full(n_lines, -np.inf)
    for i in range(n):
        g = labels[i]
        if g >= 0:
            t = -pts[i, 0] * s[g] + pts[i, 1] * c[g]
            lo[g] = min(lo[g], t)
            hi[g] = max(hi[g], t)
    out = np.full(n, -1, dtype=np.int64)
    for g in order:
        if lo[g] > hi[g]:
            continue
        for i in range(n):
            if out[i] >= 0:
                continue
            if abs(pts[i, 0] * c[g] + pts[i, 1] * s[g] - d[g]) > thr[i]:
                continue
            t = -pts[i, 0] * s[g] + pts[i, 1] * c[g]
            if lo[g] - max_gap <= t <= hi[g] + max_gap:
                out[i] = g
    return out


def _reassign(
    pts: np.ndarray,
    w: np.ndarray,
    thr: np.ndarray,
    labels: np.ndarray,
    alpha: np.ndarray,
    d: np.ndarray,
    max_gap: float,
) -> np.ndarray:
    """Step 6: lines, heaviest first, claim the unclaimed points they are inliers of.

    A point can be claimed only within the line's extent (its cluster's along-line range)
    extended by ``max_gap``.
    """
    has = labels >= 0
    weight = np.bincount(labels[has], w[has], minlength=alpha.size)
    order = np.lexsort((np.arange(alpha.size), -weight)).astype(np.int64)
    return _claim(pts, thr, labels, alpha, d, order, max_gap)

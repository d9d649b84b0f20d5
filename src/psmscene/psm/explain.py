"""Which features a PSM hypothesis explains, and with what error (paper appendix).

**Vertical-plane feature v** (appendix, first paragraph):

* candidate walls have a similar angle, ``min(|a_i - a_v|, pi - |a_i - a_v|) < angle_similar``;
* ``dist(v, W_i)``: a frame whose origin is the length-weighted centre of the two lines and
  whose x axis is their length-weighted average direction; the displacement is the largest
  difference along y between the two lines over the extent of v, i.e. at v's two endpoints
  (the difference of two lines is linear in x; it does not depend on the origin, only on
  the axis direction). *Our reading of "the line of W_i"*: the wall segment nearest to v --
  the one overlapping v's projection most, or, with no overlap, the one with the smallest
  gap -- whose length is W_i's weight;
* ``W_match = argmin dist``; v is explained iff the entire v lies within a single segment of
  ``W_match`` and ``eps_v = dist(v, W_match) < epsilon``. "Within" projects v's endpoints on
  the wall's line and allows ``epsilon`` past each segment end; an *indefinite* end does not
  bound v (the wall may continue there; its end has not been observed).

**Point-set feature c** (appendix, second paragraph): among the walls whose segment bounds
(same tolerance and indefinite rule) contain the projection of (x_c, y_c), ``eps_c`` is the
shortest distance of (x_c, y_c) to the wall's line; c is explained iff ``eps_c <= epsilon``
and at least ``point_set_fraction`` of its points P^c, projected on the map, are within
``epsilon`` of that wall's line. P^c is evenly subsampled to ``point_set_sample`` points.

**Without clutter** (``use_clutter = False``, the paper's ablation in section III): every
feature counts as explained, with the best error ignoring epsilon, the angle gate and the
segment bounds: v -- the smallest displacement dist(v, W_i) over all walls; c -- the
distance of (x_c, y_c) to the nearest wall line. Errors are capped at
``ablation_max_error`` (also the error when the hypothesis has no walls). Coverage is then
1 and the accuracy is taken over all features, as in the paper.

Errors of unexplained features: the error against the candidate wall (``v_match`` /
``c_match``) if there is one, else inf.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from psmscene.config import LikelihoodConfig
from psmscene.frames import PointSetFeature, VerticalPlaneFeature
from psmscene.psm.model import EndpointType, PSMHypothesis

_PARALLEL_EPS = 1e-9  # |cos| below which a wall is perpendicular to the frame's x axis


@dataclass(slots=True)
class PreparedFeatures:
    """The features of one frame as arrays, built once and tested against every hypothesis."""

    v_alpha: np.ndarray  # (V,)
    v_d: np.ndarray  # (V,)
    v_ends: np.ndarray  # (V, 2, 2) endpoints, projected on v's own line
    v_length: np.ndarray  # (V,)
    v_dir: np.ndarray  # (V, 2) unit direction of v's line (geometry.line_direction)
    c_xy: np.ndarray  # (C, 2)
    c_points: np.ndarray  # (K, 2) subsampled map points of all point sets, concatenated
    c_owner: np.ndarray  # (K,) index of the point set of each point
    c_count: np.ndarray  # (C,) subsampled points per point set
    v_capped: np.ndarray | None = None  # (V,) bool: planes the camera sees above (no wall)
    v_weight: np.ndarray | None = None  # (V,) coverage weight of each plane (None: 1 each)
    v_end_tol: np.ndarray | None = None  # (V, 2) m, extra bound tolerance of each end
    c_weight: np.ndarray | None = None  # (C,) coverage weight of each point set (pooled)

    @property
    def n_v(self) -> int:
        return len(self.v_alpha)

    @property
    def n_c(self) -> int:
        return len(self.c_xy)


def prepare_features(
    vertical: Sequence[VerticalPlaneFeature],
    point_sets: Sequence[PointSetFeature],
    cfg: LikelihoodConfig,
    capped: np.ndarray | None = None,
    camera_xy: np.ndarray | None = None,
) -> PreparedFeatures:
    """Arrays of a frame's features; each point set keeps at most cfg.point_set_sample points
    (evenly spaced indices, deterministic). ``capped`` (V,) marks vertical planes whose top
    the camera sees well below the top of its view: they are not floor-to-ceiling walls, so
    no wall explains them (they stay clutter). With ``camera_xy`` (the camera on the map)
    each end of a vertical plane may lie ``epsilon_end_per_m2 * range^2`` further past a
    segment end than epsilon: where a plane ends is as uncertain as the depth there, which
    grows with the square of the range (a wall's far end 6 m away moves by 0.1-0.2 m)."""
    nv = len(vertical)
    v_alpha = np.array([v.alpha for v in vertical], dtype=np.float64)
    v_d = np.array([v.d for v in vertical], dtype=np.float64)
    nrm = np.stack([np.cos(v_alpha), np.sin(v_alpha)], axis=1) if nv else np.zeros((0, 2))
    u = np.stack([-np.sin(v_alpha), np.cos(v_alpha)], axis=1) if nv else np.zeros((0, 2))
    raw = (
        np.array([[v.start[:2], v.end[:2]] for v in vertical], dtype=np.float64)
        if nv
        else np.zeros((0, 2, 2))
    )
    t = np.einsum("vki,vi->vk", raw, u)
    ends = v_d[:, None, None] * nrm[:, None, :] + t[:, :, None] * u[:, None, :]
    length = np.abs(t[:, 1] - t[:, 0])
    end_tol = None
    if camera_xy is not None and cfg.epsilon_end_per_m2 > 0.0:
        r2 = np.sum((raw - np.asarray(camera_xy, dtype=np.float64)[:2]) ** 2, axis=2)
        end_tol = cfg.epsilon_end_per_m2 * r2  # (V, 2)
    nc = len(point_sets)
    c_xy = np.array([[c.x, c.y] for c in point_sets], dtype=np.float64).reshape(nc, 2)
    cap = max(1, int(cfg.point_set_sample))
    pts, owner, count = [], [], []
    for k, c in enumerate(point_sets):
        p = np.asarray(c.points)
        if len(p) > cap:
            p = p[np.linspace(0, len(p) - 1, cap).astype(np.int64)]
        pts.append(p[:, :2].astype(np.float64))
        owner.append(np.full(len(p), k, dtype=np.int64))
        count.append(len(p))
    power = cfg.coverage_length_power
    c_pts = np.concatenate(pts) if pts else np.zeros((0, 2))
    c_owner = np.concatenate(owner) if owner else np.zeros(0, dtype=np.int64)
    c_count = np.asarray(count, dtype=np.int64)
    return PreparedFeatures(
        v_alpha,
        v_d,
        ends,
        length,
        u,
        c_xy,
        c_pts,
        c_owner,
        c_count,
        None if capped is None else np.asarray(capped, dtype=bool),
        None if power == 0.0 else length**power,
        end_tol,
        _spreads(c_pts, c_owner, c_count) ** power if cfg.pooled_coverage else None,
    )


def _spreads(xy: np.ndarray, owner: np.ndarray, count: np.ndarray) -> np.ndarray:
    """(C,) extent (m) of each point set's map points along their main axis (the major
    axis of their 2x2 scatter, in closed form): a point set's seen length. ``owner`` holds
    the point sets' points in consecutive blocks of ``count``."""
    nc = len(count)
    out = np.zeros(nc)
    if nc == 0 or len(xy) == 0:
        return out
    n = np.maximum(count, 1).astype(np.float64)
    mean = np.stack([np.bincount(owner, xy[:, k], nc) / n for k in (0, 1)], axis=1)
    q = xy - mean[owner]
    sxx = np.bincount(owner, q[:, 0] * q[:, 0], nc)
    syy = np.bincount(owner, q[:, 1] * q[:, 1], nc)
    sxy = np.bincount(owner, q[:, 0] * q[:, 1], nc)
    theta = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)
    t = q[:, 0] * np.cos(theta)[owner] + q[:, 1] * np.sin(theta)[owner]
    ok = count > 0
    starts = np.concatenate([[0], np.cumsum(count)[:-1]])[ok]
    out[ok] = np.maximum.reduceat(t, starts) - np.minimum.reduceat(t, starts)
    return out


@dataclass(slots=True)
class WallArrays:
    """A hypothesis' walls and segments as arrays (walls without segments are left out)."""

    ids: np.ndarray  # (W,) wall ids
    alpha: np.ndarray  # (W,)
    d: np.ndarray  # (W,)
    n: np.ndarray  # (W, 2) unit normals
    u: np.ndarray  # (W, 2) unit directions
    seg_wall: np.ndarray  # (S,) index into the walls above
    t0: np.ndarray  # (S,)
    t1: np.ndarray  # (S,)
    open0: np.ndarray  # (S,) bool: the start is indefinite (does not bound)
    open1: np.ndarray  # (S,) bool: the end is indefinite
    first: np.ndarray  # (W,) index of each wall's first segment (for reduceat)

    @property
    def n_walls(self) -> int:
        return len(self.ids)


def pack_walls(h: PSMHypothesis) -> WallArrays:
    """The arrays of ``h`` used by every metric below."""
    ids, alpha, d, seg_wall, t0, t1, open0, open1, first = [], [], [], [], [], [], [], [], []
    indefinite = EndpointType.INDEFINITE
    for w in h.walls:
        if not w.segments:
            continue
        i = len(ids)
        first.append(len(t0))
        ids.append(w.id)
        alpha.append(w.alpha)
        d.append(w.d)
        for s in w.segments:
            seg_wall.append(i)
            t0.append(s.start.t)
            t1.append(s.end.t)
            open0.append(s.start.type is indefinite)
            open1.append(s.end.type is indefinite)
    a = np.asarray(alpha, dtype=np.float64)
    ca, sa = np.cos(a), np.sin(a)
    return WallArrays(
        np.asarray(ids, dtype=np.int64),
        a,
        np.asarray(d, dtype=np.float64),
        np.stack([ca, sa], axis=1).reshape(-1, 2),
        np.stack([-sa, ca], axis=1).reshape(-1, 2),
        np.asarray(seg_wall, dtype=np.int64),
        np.asarray(t0, dtype=np.float64),
        np.asarray(t1, dtype=np.float64),
        np.asarray(open0, dtype=bool),
        np.asarray(open1, dtype=bool),
        np.asarray(first, dtype=np.int64),
    )


@dataclass(slots=True)
class Explanation:
    """Per-feature result of the appendix's metrics for one hypothesis and frame.

    ``*_wall`` is the id of the wall that explains the feature (-1 if unexplained);
    ``*_match`` the candidate wall it was tested against (W_match for v, the nearest
    bounding wall for c; -1 if none); ``*_error`` the error against the candidate (inf if
    none). ``c_fraction`` is the share of a point set's points within epsilon of the
    candidate's line.
    """

    v_explained: np.ndarray  # (V,) bool
    v_error: np.ndarray  # (V,) metres
    v_wall: np.ndarray  # (V,) int64
    v_match: np.ndarray  # (V,) int64
    c_explained: np.ndarray  # (C,) bool
    c_error: np.ndarray  # (C,) metres
    c_wall: np.ndarray  # (C,) int64
    c_match: np.ndarray  # (C,) int64
    c_fraction: np.ndarray  # (C,)
    use_clutter: bool = True
    v_weight: np.ndarray | None = None  # (V,) coverage weights (None: each feature counts 1)
    c_weight: np.ndarray | None = None  # (C,) point-set weights of pooled coverage (or None)

    @property
    def n_v(self) -> int:
        return len(self.v_explained)

    @property
    def n_c(self) -> int:
        return len(self.c_explained)

    @property
    def n_v_explained(self) -> int:
        return int(np.count_nonzero(self.v_explained))

    @property
    def n_c_explained(self) -> int:
        return int(np.count_nonzero(self.c_explained))


def _vertical_distances(
    pf: PreparedFeatures, wa: WallArrays
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """dist(v, W_i) (V, W), angle difference (V, W), v's projected interval on the line of
    each segment's wall, lo and hi (V, S), and the extra bound tolerance of lo and hi
    (``PreparedFeatures.v_end_tol`` of the end that projects there; 0 without it).

    Moving along the frame's y axis keeps x fixed, so the y difference of the two lines at
    v's endpoint p_k is |n_i . p_k - d_i| / |u_i . e_x|, e_x the frame's unit x axis. With
    c = |u_v . u_i| and lengths L_v, L_s: e_x = (L_v u_v' + L_s u_i) / |...| (u_v' = u_v
    turned to agree with u_i), so u_i . e_x = (L_v c + L_s) / sqrt(L_v^2 + L_s^2 + 2 L_v L_s c).
    """
    ex, ey = pf.v_ends[..., 0], pf.v_ends[..., 1]  # (V, 2)
    ca, sa = wa.n[:, 0], wa.n[:, 1]  # (W,)
    # v's endpoints projected on each wall's line (t) and their signed distances
    t0v = -ex[:, 0:1] * sa + ey[:, 0:1] * ca  # (V, W)
    t1v = -ex[:, 1:2] * sa + ey[:, 1:2] * ca
    sd = np.maximum(
        np.abs(ex[:, 0:1] * ca + ey[:, 0:1] * sa - wa.d),
        np.abs(ex[:, 1:2] * ca + ey[:, 1:2] * sa - wa.d),
    )  # (V, W): max over the two endpoints
    sw = wa.seg_wall
    lo_s = np.minimum(t0v, t1v)[:, sw]  # (V, S)
    hi_s = np.maximum(t0v, t1v)[:, sw]
    if pf.v_end_tol is None:
        tol_lo = tol_hi = np.zeros((1, 1))
    else:
        first_lo = (t0v <= t1v)[:, sw]
        e0, e1 = pf.v_end_tol[:, 0:1], pf.v_end_tol[:, 1:2]
        tol_lo = np.where(first_lo, e0, e1)
        tol_hi = np.where(first_lo, e1, e0)
    # nearest segment of each wall: largest overlap (negative: minus the gap)
    score = np.minimum(hi_s, wa.t1) - np.maximum(lo_s, wa.t0)
    best_score = np.maximum.reduceat(score, wa.first, axis=1)  # (V, W)
    chosen = score >= best_score[:, sw]
    c = np.abs(pf.v_dir @ wa.u.T)[:, sw]  # (V, S)
    lv = pf.v_length[:, None]
    ls = (wa.t1 - wa.t0)[None, :]
    cos_x = (lv * c + ls) / np.sqrt(lv * lv + ls * ls + 2.0 * lv * ls * c)
    with np.errstate(divide="ignore", invalid="ignore"):
        disp = sd[:, sw] / cos_x
    disp = np.where(cos_x > _PARALLEL_EPS, disp, np.inf)
    dist = np.minimum.reduceat(np.where(chosen, disp, np.inf), wa.first, axis=1)  # (V, W)
    diff = np.abs(wa.alpha[None, :] - pf.v_alpha[:, None])
    dang = np.minimum(diff, np.pi - diff)
    return dist, dang, lo_s, hi_s, tol_lo, tol_hi


def _bounds_ok(
    lo: np.ndarray,
    hi: np.ndarray,
    wa: WallArrays,
    tol: float,
    tol_lo: np.ndarray | float = 0.0,
    tol_hi: np.ndarray | float = 0.0,
) -> np.ndarray:
    """(F, S) bool: [lo, hi] lies within the segment, ``tol`` (+ ``tol_lo`` / ``tol_hi``)
    past its ends allowed, indefinite ends unbounded."""
    return (wa.open0 | (lo >= wa.t0 - (tol + tol_lo))) & (wa.open1 | (hi <= wa.t1 + (tol + tol_hi)))


def _explain_vertical(
    pf: PreparedFeatures, wa: WallArrays, cfg: LikelihoodConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertical-plane features (appendix, first paragraph): explained, error, match."""
    nv, nw = pf.n_v, wa.n_walls
    eps = cfg.epsilon
    cap = cfg.ablation_max_error
    v_explained = np.zeros(nv, dtype=bool)
    v_error = np.full(nv, np.inf)
    v_match = np.full(nv, -1, dtype=np.int64)
    if nv and nw:
        dist, dang, lo_s, hi_s, tol_lo, tol_hi = _vertical_distances(pf, wa)
        if cfg.use_clutter:
            gated = np.where(dang < cfg.angle_similar, dist, np.inf)
            m = np.argmin(gated, axis=1)
            rows = np.arange(nv)
            best = gated[rows, m]
            has = np.isfinite(best)
            inside = np.maximum.reduceat(
                _bounds_ok(lo_s, hi_s, wa, eps, tol_lo, tol_hi).astype(np.int8), wa.first, axis=1
            ).astype(bool)  # (V, W)
            v_explained = has & inside[rows, m] & (best < eps)
            if pf.v_capped is not None:
                v_explained &= ~pf.v_capped
            v_error = best
            v_match = np.where(has, wa.ids[m], -1)
        else:
            m = np.argmin(dist, axis=1)
            best = dist[np.arange(nv), m]
            v_error = np.minimum(best, cap)
            v_match = wa.ids[m]
            v_explained[:] = True
    elif nv and not cfg.use_clutter:
        v_error[:] = cap
        v_explained[:] = True
    return v_explained, v_error, v_match


def _explain_point_sets(
    pf: PreparedFeatures, wa: WallArrays, cfg: LikelihoodConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Point-set features (appendix, second paragraph): explained, error, match, fraction."""
    nc, nw = pf.n_c, wa.n_walls
    eps = cfg.epsilon
    cap = cfg.ablation_max_error
    c_explained = np.zeros(nc, dtype=bool)
    c_error = np.full(nc, np.inf)
    c_match = np.full(nc, -1, dtype=np.int64)
    c_fraction = np.zeros(nc)
    if nc and nw:
        line_dist = np.abs(pf.c_xy @ wa.n.T - wa.d[None, :])  # (C, W)
        if cfg.use_clutter:
            tc = (pf.c_xy @ wa.u.T)[:, wa.seg_wall]  # (C, S)
            inside = np.maximum.reduceat(
                _bounds_ok(tc, tc, wa, eps).astype(np.int8), wa.first, axis=1
            ).astype(bool)
            eligible = np.where(inside, line_dist, np.inf)
            m = np.argmin(eligible, axis=1)
            best = eligible[np.arange(nc), m]
            has = np.isfinite(best)
            c_error = best
            c_match = np.where(has, wa.ids[m], -1)
            if len(pf.c_points):
                wi = m[pf.c_owner]
                pd = np.abs(
                    pf.c_points[:, 0] * wa.n[wi, 0] + pf.c_points[:, 1] * wa.n[wi, 1] - wa.d[wi]
                )
                near = np.bincount(pf.c_owner, weights=pd <= eps, minlength=nc)
                c_fraction = np.where(has & (pf.c_count > 0), near / np.maximum(pf.c_count, 1), 0.0)
            c_explained = has & (best <= eps) & (c_fraction >= cfg.point_set_fraction)
        else:
            m = np.argmin(line_dist, axis=1)
            c_error = np.minimum(line_dist[np.arange(nc), m], cap)
            c_match = wa.ids[m]
            c_explained[:] = True
            c_fraction[:] = np.nan
    elif nc and not cfg.use_clutter:
        c_error[:] = cap
        c_explained[:] = True
        c_fraction[:] = np.nan
    return c_explained, c_error, c_match, c_fraction


def explain_prepared(
    h: PSMHypothesis | WallArrays, pf: PreparedFeatures, cfg: LikelihoodConfig
) -> Explanation:
    """The appendix's explanation of ``pf`` by ``h`` (see the module docstring)."""
    wa = h if isinstance(h, WallArrays) else pack_walls(h)
    v_explained, v_error, v_match = _explain_vertical(pf, wa, cfg)
    c_explained, c_error, c_match, c_fraction = _explain_point_sets(pf, wa, cfg)
    return Explanation(
        v_explained,
        v_error,
        np.where(v_explained, v_match, -1),
        v_match,
        c_explained,
        c_error,
        np.where(c_explained, c_match, -1),
        c_match,
        c_fraction,
        cfg.use_clutter,
        pf.v_weight,
        pf.c_weight,
    )


def explain(
    h: PSMHypothesis,
    vertical: Sequence[VerticalPlaneFeature],
    point_sets: Sequence[PointSetFeature],
    cfg: LikelihoodConfig,
) -> Explanation:
    """Explain one frame's features by ``h`` (appendix). For many hypotheses, call
    :func:`prepare_features` once and :func:`explain_prepared` per hypothesis."""
    return explain_prepared(h, prepare_features(vertical, point_sets, cfg), cfg)


def points_explained_by_wall(
    h: PSMHypothesis | WallArrays, points_xy: np.ndarray, cfg: LikelihoodConfig
) -> np.ndarray:
    """(N,) int64: id of the wall that explains each map point, -1 for none.

    A point is explained by a wall if it is within epsilon of the wall's line and its
    projection lies within a segment's bounds (epsilon past the ends, indefinite ends
    unbounded: the same rules as the features); the nearest such wall wins. Accepts (N, 2)
    or (N, 3) points (z is ignored).
    """
    wa = h if isinstance(h, WallArrays) else pack_walls(h)
    pts = np.asarray(points_xy)[..., :2].reshape(-1, 2).astype(np.float64, copy=False)
    out = np.full(len(pts), -1, dtype=np.int64)
    if wa.n_walls == 0 or len(pts) == 0:
        return out
    eps = cfg.epsilon
    sw = wa.seg_wall
    chunk = 65536
    for s0 in range(0, len(pts), chunk):
        p = pts[s0 : s0 + chunk]
        dist = np.abs(p @ wa.n.T - wa.d[None, :])[:, sw]  # (N, S)
        t = (p @ wa.u.T)[:, sw]
        ok = _bounds_ok(t, t, wa, eps) & (dist <= eps)
        dist = np.where(ok, dist, np.inf)
        k = np.argmin(dist, axis=1)
        hit = np.isfinite(dist[np.arange(len(p)), k])
        out[s0 : s0 + chunk] = np.where(hit, wa.ids[sw[k]], -1)
    return out

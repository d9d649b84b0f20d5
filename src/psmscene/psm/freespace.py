"""Free space seen in a frame, and the walls that would hide it (paper II-F: physical validity).

A PSM wall is a vertical plane from the floor to the ceiling. A hypothesis whose wall
segment lies between the camera and something the camera actually observed (a point on
the floor, on another wall, on clutter) is physically impossible: the wall would have
hidden that point. This is how generated hypotheses are rejected (paper II-F: "physically
impossible hypotheses are rejected") and how openings are found: where the camera sees
*through* the line of a wall, the wall has an opening (a doorway), or ends.

Every valid point of a frame (ground included) is binned on the ground-plane map by its
azimuth from the camera's map position and its horizontal range. For each azimuth bin,
``beyond[a, k]`` counts the points at range >= k * range_step, so "how many observed
points lie behind this wall along this ray" is one lookup.

A ray with *no* return is evidence too: the sensor saw nothing along it out to its range.
If the sensor showed this frame that it reaches farther than a wall would stand (points
observed beyond it), a wall there would have returned the ray. :class:`EmptyRays` bins the
working grid's rays above the horizon by azimuth and elevation, with and without a return,
so that "most rays that would meet this wall below ``empty_wall_height`` came back empty"
is one lookup too (see :func:`rays_through_segment`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from psmscene.config import FreeSpaceConfig
from psmscene.jit import nb


@dataclass(slots=True)
class EmptyRays:
    """A frame's rays above the horizon by azimuth bin and elevation, and which came back
    empty (no depth reading)."""

    tan_step: float  # tan(elevation) per elevation bin
    empty_below: np.ndarray  # (A, T + 1) int32: empty rays of bin a with tan(e) < k * tan_step
    all_below: np.ndarray  # (A, T + 1) int32: all rays of bin a with tan(e) < k * tan_step
    reach: float  # m, ray length the sensor reached in this frame (a high quantile)
    eye_height: float  # m, the camera centre above the floor

    def counts(self, bins: np.ndarray, max_tan: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(empty, all) rays of each bin with 0 <= tan(elevation) < max_tan."""
        k = np.floor(np.asarray(max_tan) / self.tan_step).astype(np.int64)
        np.minimum(np.maximum(k, 0, out=k), self.all_below.shape[1] - 1, out=k)
        return self.empty_below[bins, k], self.all_below[bins, k]


@dataclass(slots=True)
class FreeSpaceProfile:
    """Azimuth-binned range histogram of one frame's observed points (world map frame)."""

    origin: np.ndarray  # (2,) camera centre projected on the map
    az_start: float  # world azimuth of the lower edge of bin 0, radians
    az_step: float  # radians per azimuth bin
    range_step: float  # metres per range bin
    beyond: np.ndarray  # (A, K + 1) int32: points of bin a at range >= k * range_step
    total: np.ndarray  # (A,) int32: points per azimuth bin
    empty: EmptyRays | None = None  # rays without a return (None: not used)
    centre_rays: np.ndarray = field(init=False, repr=False)  # (A, 2) unit centre rays

    def __post_init__(self) -> None:
        az = self.bin_centres()
        self.centre_rays = np.stack([np.cos(az), np.sin(az)], axis=1)

    @property
    def n_bins(self) -> int:
        return int(self.total.size)

    def bin_centres(self) -> np.ndarray:
        """World azimuth of each bin's centre ray."""
        return self.az_start + (np.arange(self.n_bins) + 0.5) * self.az_step

    def bin_of(self, azimuth: np.ndarray) -> np.ndarray:
        """Bin index of world azimuths (-1 outside the profile)."""
        rel = np.remainder(np.asarray(azimuth) - self.az_start, 2.0 * math.pi)
        idx = np.floor(rel / self.az_step).astype(np.int64)
        idx[(idx < 0) | (idx >= self.n_bins)] = -1
        return idx

    def count_beyond(self, bins: np.ndarray, ranges: np.ndarray) -> np.ndarray:
        """Observed points of each bin at a range of at least ``ranges`` (same shapes)."""
        k = np.ceil(np.asarray(ranges) / self.range_step).astype(np.int64)
        np.minimum(np.maximum(k, 0, out=k), self.beyond.shape[1] - 1, out=k)
        return self.beyond[bins, k]


def build_profile(
    points_world: np.ndarray,
    origin_xy: np.ndarray,
    heading: float,
    fov: float,
    cfg: FreeSpaceConfig,
) -> FreeSpaceProfile:
    """Bin (N, 3) observed world points by azimuth and range around ``origin_xy``.

    The profile spans the horizontal field of view ``fov`` around ``heading`` plus a
    margin of ``cfg.fov_margin`` on each side (a pitched camera sees a little wider on
    the floor near the image corners).
    """
    origin = np.asarray(origin_xy, dtype=np.float64)[:2]
    half = fov / 2.0 + cfg.fov_margin
    n_bins = max(1, math.ceil(2.0 * half / cfg.azimuth_step))
    az_step = 2.0 * half / n_bins
    az_start = heading - half
    n_range = math.ceil(cfg.max_range / cfg.range_step) + 1
    pts = np.asarray(points_world)
    dx = pts[:, 0].astype(np.float64) - origin[0]
    dy = pts[:, 1].astype(np.float64) - origin[1]
    rng = np.hypot(dx, dy)
    beyond = _beyond(
        np.arctan2(dy, dx),
        rng,
        float(az_start),
        float(az_step),
        n_bins,
        float(cfg.min_range),
        float(cfg.range_step),
        n_range,
    )
    total = beyond[:, 0].copy()
    return FreeSpaceProfile(origin, az_start, az_step, cfg.range_step, beyond, total)


def empty_rays(
    profile: FreeSpaceProfile,
    rays_camera: tuple[np.ndarray, np.ndarray],
    valid: np.ndarray,
    world_from_camera: np.ndarray,
    fx: float,
    stride: int,
    cfg: FreeSpaceConfig,
) -> EmptyRays:
    """Bin the working grid's rays above the horizon (every ``empty_row_stride``-th row, every
    column) by the profile's azimuth bins and by tan(elevation), counting those without a
    return. ``rays_camera`` are the grid's normalised ray coordinates (x/z, y/z), ``valid``
    its pixels with a reading, ``fx`` the focal length (px) and ``stride`` the grid's. Only a
    run of empty pixels along a row at least ``empty_min_run`` wide counts (a speckle hole or
    the projector's shadow beside a near object is narrower). The reach is the
    ``empty_reach_quantile`` of the profile's horizontal ranges of observed points.

    Rows and columns of the grid without a single reading are the sensor's border (a
    registered Kinect depth image has 30-50 such rows at the top and 40-70 columns at the
    sides), not rays into free space: they count as neither, and a run of empty pixels
    reaching such a column counts as reaching the image's side."""
    k = cfg.empty_row_stride
    valid = np.asarray(valid, dtype=np.bool_)
    seen_cols = np.ascontiguousarray(valid.any(axis=0))
    seen_rows = valid.any(axis=1)[::k]
    n_tan = max(1, math.ceil(cfg.empty_max_tan / cfg.empty_tan_step))
    hist_all = np.zeros((profile.n_bins, n_tan), dtype=np.int32)
    hist_empty = np.zeros((profile.n_bins, n_tan), dtype=np.int32)
    _bin_rays(
        np.ascontiguousarray(rays_camera[0][0], dtype=np.float64),
        np.ascontiguousarray(rays_camera[1][::k, 0][seen_rows], dtype=np.float64),
        np.ascontiguousarray(valid[::k][seen_rows]),
        seen_cols,
        np.ascontiguousarray(np.asarray(world_from_camera, dtype=np.float64)[:3, :3]),
        profile.az_start,
        profile.az_step,
        cfg.empty_tan_step,
        max(1, round(cfg.empty_min_run * fx / stride)),
        hist_all,
        hist_empty,
    )
    all_below = np.zeros((profile.n_bins, n_tan + 1), dtype=np.int32)
    empty_below = np.zeros((profile.n_bins, n_tan + 1), dtype=np.int32)
    np.cumsum(hist_all, axis=1, out=all_below[:, 1:])
    np.cumsum(hist_empty, axis=1, out=empty_below[:, 1:])
    eye = float(np.asarray(world_from_camera, dtype=np.float64)[2, 3])
    return EmptyRays(cfg.empty_tan_step, empty_below, all_below, _reach(profile, cfg), eye)


def _reach(profile: FreeSpaceProfile, cfg: FreeSpaceConfig) -> float:
    """The ``empty_reach_quantile`` of the profile's horizontal ranges (from its histogram)."""
    per_range = profile.beyond.sum(axis=0, dtype=np.int64)  # points at range >= k * step
    n = int(per_range[0])
    if n == 0:
        return 0.0
    # the first range bin with at most (1 - q) of the points at or beyond it
    k = int(np.searchsorted(-per_range, -(1.0 - cfg.empty_reach_quantile) * n, side="right"))
    return max(0, k - 1) * profile.range_step


@nb.njit(cache=True)
def _bin_rays(
    rx: np.ndarray,
    ry: np.ndarray,
    valid: np.ndarray,
    seen_cols: np.ndarray,
    rot: np.ndarray,
    az_start: float,
    az_step: float,
    tan_step: float,
    min_run: int,
    hist_all: np.ndarray,
    hist_empty: np.ndarray,
) -> None:
    """Count the grid's rays above the horizon per (azimuth bin, tan(elevation) bin), all and
    those without a reading in a long run (:func:`empty_rays`; a pixel without a reading in
    a short run counts as neither; columns not in ``seen_cols`` count as neither)."""
    n_bins, n_tan = hist_all.shape
    two_pi = 2.0 * math.pi
    n_u = rx.shape[0]
    # the columns inside the sensor's border: [u0, u1)
    u0 = 0
    while u0 < n_u and not seen_cols[u0]:
        u0 += 1
    u1 = n_u
    while u1 > u0 and not seen_cols[u1 - 1]:
        u1 -= 1
    empty = np.zeros(n_u, dtype=np.bool_)
    for v in range(ry.shape[0]):
        y = ry[v]
        # empty: in a run of pixels without a reading that is at least min_run long or
        # runs to the image's side (shorter runs between readings: holes, shadows)
        u = u0
        while u < u1:
            if valid[v, u]:
                empty[u] = False
                u += 1
                continue
            w = u
            while w < u1 and not valid[v, w]:
                w += 1
            keep = w - u >= min_run or u == u0 or w == u1
            for q in range(u, w):
                empty[q] = keep and seen_cols[q]
            u = w
        for u in range(u0, u1):
            if not (valid[v, u] or empty[u]):
                continue
            x = rx[u]
            dz = rot[2, 0] * x + rot[2, 1] * y + rot[2, 2]
            if dz < 0.0:
                continue
            dx = rot[0, 0] * x + rot[0, 1] * y + rot[0, 2]
            dy = rot[1, 0] * x + rot[1, 1] * y + rot[1, 2]
            horiz = math.sqrt(dx * dx + dy * dy)
            if horiz <= 1e-9:
                continue
            ti = int(dz / horiz / tan_step)
            if ti >= n_tan:
                continue
            rel = math.atan2(dy, dx) - az_start
            rel -= two_pi * math.floor(rel / two_pi)
            ai = math.floor(rel / az_step)
            if ai < 0 or ai >= n_bins:
                continue
            hist_all[ai, ti] += 1
            if empty[u]:
                hist_empty[ai, ti] += 1


@nb.njit(cache=True)
def _beyond(
    azimuth: np.ndarray,
    rng: np.ndarray,
    az_start: float,
    az_step: float,
    n_bins: int,
    min_range: float,
    range_step: float,
    n_range: int,
) -> np.ndarray:
    """(n_bins, n_range + 1) int32: per azimuth bin, the points at range >= k * range_step
    (points nearer than ``min_range`` or outside the bins left out). One pass, with the
    arithmetic of ``np.remainder(azimuth - az_start, 2 pi)`` (fmod, then Python's sign
    rule), ``np.floor(rel / az_step)`` and ``rng / range_step`` truncated, so the bins are
    those of the array code this replaced (issue 13), bit for bit."""
    two_pi = 2.0 * math.pi
    hist = np.zeros((n_bins, n_range), dtype=np.int64)
    for i in range(azimuth.size):
        r = rng[i]
        if not r > min_range:
            continue
        rel = np.fmod(azimuth[i] - az_start, two_pi)
        if rel != 0.0:
            if (two_pi < 0.0) != (rel < 0.0):
                rel += two_pi
        else:
            rel = math.copysign(0.0, two_pi)
        a = np.floor(rel / az_step)
        if not (a >= 0.0 and a < n_bins):
            continue
        q = r / range_step
        k = n_range - 1 if q >= n_range - 1 else np.int64(q)
        hist[np.int64(a), k] += 1
    beyond = np.zeros((n_bins, n_range + 1), dtype=np.int32)
    for a in range(n_bins):
        run = 0
        for k in range(n_range - 1, -1, -1):
            run += hist[a, k]
            beyond[a, k] = run
    return beyond


@dataclass(slots=True)
class SegmentRays:
    """The profile's rays that cross one wall segment."""

    bins: np.ndarray  # (B,) azimuth bin indices
    t: np.ndarray  # (B,) along-line coordinate where each ray crosses the wall
    distance: np.ndarray  # (B,) range from the camera to the crossing
    behind: np.ndarray  # (B,) observed points clearly behind the wall along the ray
    total: np.ndarray  # (B,) observed points along the ray
    violated: np.ndarray  # (B,) bool: the ray sees through the wall


def rays_through_segment(
    profile: FreeSpaceProfile,
    alpha: float,
    d: float,
    t0: float,
    t1: float,
    cfg: FreeSpaceConfig,
) -> SegmentRays:
    """Which centre rays of the profile cross the wall segment [t0, t1], and what lies behind.

    A point counts as *behind* when it is farther along the ray than the wall by more than
    the margin, measured perpendicular to the wall (``margin + margin_per_m2 * r^2``)
    and converted to a distance along the ray by the incidence angle.
    """
    ray = profile.centre_rays
    n = np.array([math.cos(alpha), math.sin(alpha)])
    u = np.array([-math.sin(alpha), math.cos(alpha)])
    o = profile.origin
    cos_inc = ray @ n  # (A,)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = (d - o @ n) / cos_inc  # distance along the ray to the wall line
    hit = o[None, :] + lam[:, None] * ray
    t_hit = hit @ u
    ok = np.isfinite(lam) & (lam > 0) & (t_hit >= t0) & (t_hit <= t1) & (lam < cfg.max_range)
    bins = np.flatnonzero(ok)
    lam_b = lam[bins]
    inc = np.maximum(np.abs(cos_inc[bins]), cfg.min_incidence_cos)
    margin = (cfg.margin + cfg.margin_per_m2 * lam_b**2) / inc
    behind = profile.count_beyond(bins, lam_b + margin)
    total = profile.total[bins]
    violated = (behind >= cfg.min_points) & (behind >= cfg.min_share * np.maximum(total, 1))
    t_b = t_hit[bins]
    if profile.empty is not None and bins.size:
        violated |= _seen_empty(profile.empty, bins, t_b, lam_b, np.abs(cos_inc[bins]), cfg)
    return SegmentRays(bins, t_b, lam_b, behind, total, violated)


def _seen_empty(
    empty: EmptyRays,
    bins: np.ndarray,
    t: np.ndarray,
    lam: np.ndarray,
    cos_inc: np.ndarray,
    cfg: FreeSpaceConfig,
) -> np.ndarray:
    """Rays (profile bins crossing a wall at along-line ``t``, range ``lam``) along which the
    wall would have been seen but the sensor returned nothing: of the rays of the bin that
    would meet the wall between the camera's height and ``empty_wall_height``, at least
    ``empty_min_rays`` and ``empty_share`` came back empty, the wall is within
    ``empty_reach_share`` of the frame's reach and not seen at a grazing angle (where a real
    wall drops out), and such rays run on for ``empty_min_width`` along the line (a speckle
    hole or a projector shadow is narrower)."""
    max_tan = np.minimum((cfg.empty_wall_height - empty.eye_height) / lam, cfg.empty_max_tan)
    n_empty, n_all = empty.counts(bins, max_tan)
    far_end = lam * np.sqrt(1.0 + np.maximum(max_tan, 0.0) ** 2)
    seen = (
        (max_tan > 0.0)
        & (lam >= cfg.empty_min_range)
        & (far_end <= cfg.empty_reach_share * empty.reach)
        & (cos_inc >= math.cos(math.radians(cfg.empty_max_incidence)))
        & (n_empty >= cfg.empty_min_rays)
        & (n_empty >= cfg.empty_share * np.maximum(n_all, 1))
    )
    if not seen.any():
        return seen
    # keep runs of consecutive bins at least empty_min_width long along the line
    out = np.zeros_like(seen)
    for i, j in _runs(seen, bins):
        if abs(float(t[j] - t[i])) >= cfg.empty_min_width:
            out[i : j + 1] = True
    return out


def _runs(flags: np.ndarray, bins: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) index of each run of set ``flags`` over consecutive profile ``bins``."""
    out: list[tuple[int, int]] = []
    n = flags.size
    i = 0
    while i < n:
        if not flags[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and flags[j + 1] and bins[j + 1] == bins[j] + 1:
            j += 1
        out.append((i, j))
        i = j + 1
    return out


def violated_intervals(rays: SegmentRays, cfg: FreeSpaceConfig) -> list[tuple[float, float]]:
    """Along-line intervals of consecutive violated rays (at least ``min_rays`` of them)."""
    if rays.bins.size == 0:
        return []
    out: list[tuple[float, float]] = []
    for i, j in _runs(rays.violated, rays.bins):
        if j - i + 1 >= cfg.min_rays:
            ts = rays.t[i : j + 1]
            out.append((float(ts.min()), float(ts.max())))
    return out

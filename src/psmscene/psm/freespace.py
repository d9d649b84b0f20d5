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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from psmscene.config import FreeSpaceConfig
from psmscene.jit import nb


@dataclass(slots=True)
class FreeSpaceProfile:
    """Azimuth-binned range histogram of one frame's observed points (world map frame)."""

    origin: np.ndarray  # (2,) camera centre projected on the map
    az_start: float  # world azimuth of the lower edge of bin 0, radians
    az_step: float  # radians per azimuth bin
    range_step: float  # metres per range bin
    beyond: np.ndarray  # (A, K + 1) int32: points of bin a at range >= k * range_step
    total: np.ndarray  # (A,) int32: points per azimuth bin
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
    return SegmentRays(bins, t_hit[bins], lam_b, behind, total, violated)


def violated_intervals(rays: SegmentRays, cfg: FreeSpaceConfig) -> list[tuple[float, float]]:
    """Along-line intervals of consecutive violated rays (at least ``min_rays`` of them)."""
    if rays.bins.size == 0:
        return []
    out: list[tuple[float, float]] = []
    v, bins, n = rays.violated, rays.bins, rays.bins.size
    i = 0
    while i < n:
        if not v[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and v[j + 1] and bins[j + 1] == bins[j] + 1:
            j += 1
        if j - i + 1 >= cfg.min_rays:
            ts = rays.t[i : j + 1]
            out.append((float(ts.min()), float(ts.max())))
        i = j + 1
    return out

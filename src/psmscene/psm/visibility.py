"""Which walls of a PSM hypothesis a camera pose sees: |M_i|_t of eq. 8 (paper II-G).

Map rays are cast from the camera's map position across the horizontal field of view;
each ray stops at the nearest wall segment it meets within ``max_range``, so a wall hidden
behind another is not visible. Everything is vectorised over rays x segments.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from psmscene.config import VisibilityConfig
from psmscene.geometry import Pose2
from psmscene.psm.model import PSMHypothesis


@dataclass(slots=True)
class VisibleWalls:
    """The walls a pose sees and, per ray, what the ray hit."""

    wall_ids: list[int]  # visible walls, sorted by id
    intervals: dict[int, tuple[float, float]]  # wall id -> visible [t_min, t_max] on its line
    ray_angles: np.ndarray  # (R,) world heading of each ray, radians
    ray_wall: np.ndarray  # (R,) int64 id of the wall hit, -1 for none within max_range
    ray_distance: np.ndarray  # (R,) metres to the hit, inf for none
    ray_t: np.ndarray  # (R,) along-line coordinate of the hit on its wall, nan for none
    ray_segment: np.ndarray  # (R,) index of the segment hit within its wall, -1 for none

    @property
    def count(self) -> int:
        """|M_i|_t: the number of visible walls."""
        return len(self.wall_ids)


def visible_walls(
    h: PSMHypothesis,
    camera_xy: np.ndarray,
    heading: float,
    fov: float,
    max_range: float,
    n_rays: int,
) -> VisibleWalls:
    """Cast ``n_rays`` rays evenly over [heading - fov/2, heading + fov/2] (both edges
    included) from ``camera_xy`` and keep the nearest segment each ray hits within
    ``max_range``."""
    angles = heading + np.linspace(-fov / 2.0, fov / 2.0, n_rays)
    r = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (R, 2)
    o = np.asarray(camera_xy, dtype=np.float64)[:2]
    wall_of, seg_of, t0, t1, ids = [], [], [], [], []
    alphas, ds = [], []
    for w in h.walls:
        for j, s in enumerate(w.segments):
            wall_of.append(w.id)
            seg_of.append(j)
            t0.append(s.start.t)
            t1.append(s.end.t)
            alphas.append(w.alpha)
            ds.append(w.d)
        ids.append(w.id)
    n_r = len(angles)
    none_wall = np.full(n_r, -1, dtype=np.int64)
    if not wall_of:
        return VisibleWalls(
            [], {}, angles, none_wall, np.full(n_r, np.inf), np.full(n_r, np.nan), none_wall.copy()
        )
    a = np.asarray(alphas)
    d = np.asarray(ds)
    t0a, t1a = np.asarray(t0), np.asarray(t1)
    nrm = np.stack([np.cos(a), np.sin(a)], axis=1)
    u = np.stack([-np.sin(a), np.cos(a)], axis=1)
    p0 = d[:, None] * nrm + t0a[:, None] * u  # (S, 2)
    e = (t1a - t0a)[:, None] * u  # (S, 2) segment vector
    q = p0 - o  # (S, 2)
    denom = r[:, 0:1] * e[None, :, 1] - r[:, 1:2] * e[None, :, 0]  # cross(r, e): (R, S)
    q_x_e = q[:, 0] * e[:, 1] - q[:, 1] * e[:, 0]  # (S,)
    q_x_r = q[None, :, 0] * r[:, 1:2] - q[None, :, 1] * r[:, 0:1]  # (R, S)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = q_x_e[None, :] / denom
        s = q_x_r / denom
    hit = (np.abs(denom) > 1e-12) & (lam > 0.0) & (lam <= max_range) & (s >= 0.0) & (s <= 1.0)
    dist = np.where(hit, lam, np.inf)
    best = np.argmin(dist, axis=1)
    rows = np.arange(n_r)
    best_d = dist[rows, best]
    any_hit = np.isfinite(best_d)
    wall_arr = np.asarray(wall_of, dtype=np.int64)
    ray_wall = np.where(any_hit, wall_arr[best], -1)
    ray_seg = np.where(any_hit, np.asarray(seg_of, dtype=np.int64)[best], -1)
    s_best = s[rows, best]
    ray_t = np.where(any_hit, t0a[best] + s_best * (t1a[best] - t0a[best]), np.nan)
    intervals: dict[int, tuple[float, float]] = {}
    for wid in np.unique(ray_wall[any_hit]):
        ts = ray_t[ray_wall == wid]
        intervals[int(wid)] = (float(ts.min()), float(ts.max()))
    return VisibleWalls(sorted(intervals), intervals, angles, ray_wall, best_d, ray_t, ray_seg)


def visible_from_pose(
    h: PSMHypothesis, pose: Pose2, fov: float, cfg: VisibilityConfig
) -> VisibleWalls:
    """:func:`visible_walls` from a robot pose (the camera is above the local origin and
    looks along the local x axis) with the ray count and range of ``cfg``."""
    return visible_walls(h, np.array([pose.x, pose.y]), pose.theta, fov, cfg.max_range, cfg.n_rays)

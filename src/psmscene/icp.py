"""3-DoF ICP refinement of the robot's motion (paper II-B, last step).

The model: the current frame's non-ground points, in its local frame, moved by the motion
estimate ``delta`` (rotation about z, translation in x-y) land on the previous frame's
surfaces. Correspondences are found by *projective association* — a moved point is
projected into the previous frame's working grid and paired with the point seen at that
pixel — which needs no search structure and costs O(points). The residual is point-to-plane
with the previous surface's normal; only surfaces with a clearly horizontal normal (walls,
furniture sides) constrain (x, y, theta), so others are left out. The KLT inliers can be
added as point-to-point terms in the same Gauss-Newton solve, which keeps the solve
well-posed where the walls alone are degenerate (a corridor leaves motion along it free);
any direction the data still leave unconstrained is not updated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from psmscene.frames import CameraIntrinsics
from psmscene.geometry import Pose2


@dataclass(slots=True)
class IcpTarget:
    """The previous frame's working grid, as ICP needs it."""

    points: np.ndarray  # (h, w, 3) float32 camera-frame points; z = 0: no reading
    usable: np.ndarray  # (h, w) bool: valid depth and not ground
    grid_camera: CameraIntrinsics  # intrinsics of the working grid
    local_from_camera: np.ndarray  # 4x4 of that frame
    stride: int  # working-grid stride (pixels of the full image per grid step)


@dataclass(slots=True)
class IcpResult:
    """Refined motion and how well the surfaces agree."""

    delta: Pose2  # target_local_from_source_local
    residual: float  # RMS point-to-plane residual of the matches, metres (nan: no match)
    matches: int  # point-to-plane matches used in the last iteration
    iterations: int
    refined: bool  # False: too few matches, ``delta`` is the initial estimate


def _normals_at(
    points: np.ndarray, usable: np.ndarray, rows: np.ndarray, cols: np.ndarray, edge_ratio: float
) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (camera frame) at grid pixels from central differences; ok mask."""
    h, w = usable.shape
    inside = (rows >= 1) & (rows < h - 1) & (cols >= 1) & (cols < w - 1)
    r = np.where(inside, rows, 1)
    c = np.where(inside, cols, 1)
    left, right = points[r, c - 1], points[r, c + 1]
    up, down = points[r - 1, c], points[r + 1, c]
    centre_z = points[r, c, 2]
    ok = inside & usable[r, c - 1] & usable[r, c + 1] & usable[r - 1, c] & usable[r + 1, c]
    limit = edge_ratio * centre_z * 2.0
    ok &= np.abs(right[:, 2] - left[:, 2]) <= limit
    ok &= np.abs(down[:, 2] - up[:, 2]) <= limit
    n = np.cross(right - left, down - up)
    norm = np.linalg.norm(n, axis=1)
    ok &= norm > 0
    n = n / np.where(norm > 0, norm, 1.0)[:, None]
    return n, ok


def icp_3dof(
    source: np.ndarray,
    target: IcpTarget,
    initial: Pose2,
    iterations: int,
    max_distance: float,
    min_horizontal: float,
    min_points: int,
    plane_sigma: float,
    edge_ratio: float,
    degenerate_ratio: float,
    track_source: np.ndarray | None = None,
    track_target: np.ndarray | None = None,
    track_sigma: float = 0.01,
) -> IcpResult:
    """Refine ``initial`` (target_local_from_source_local) by 3-DoF point-to-plane ICP.

    ``source`` are (M, 3) points in the source (current) local frame; ``track_source`` and
    ``track_target`` optional (K, 2) map points of KLT inliers that must also agree.
    """
    src = np.asarray(source, dtype=np.float64).reshape(-1, 3)
    rot = target.local_from_camera[:3, :3]
    trans = target.local_from_camera[:3, 3]
    cam = target.grid_camera
    h, w = target.usable.shape
    have_tracks = track_source is not None and track_target is not None and len(track_source) > 0
    delta = initial
    residual = math.nan
    matches = 0
    done = 0
    refined = False
    for it in range(max(iterations, 0)):
        moved = delta.apply(src)
        p_cam = (moved - trans) @ rot  # camera frame of the target
        z = p_cam[:, 2]
        front = z > 1e-3
        zs = np.where(front, z, 1.0)
        u = np.rint(cam.fx * p_cam[:, 0] / zs + cam.cx)
        v = np.rint(cam.fy * p_cam[:, 1] / zs + cam.cy)
        inside = front & (u >= 0) & (u < w) & (v >= 0) & (v < h)
        idx = np.flatnonzero(inside)
        cols = u[idx].astype(np.intp)
        rows = v[idx].astype(np.intp)
        keep = target.usable[rows, cols]
        idx, rows, cols = idx[keep], rows[keep], cols[keep]
        normals, ok = _normals_at(target.points, target.usable, rows, cols, edge_ratio)
        idx, rows, cols, normals = idx[ok], rows[ok], cols[ok], normals[ok]
        q = target.points[rows, cols].astype(np.float64) @ rot.T + trans
        n = normals @ rot.T
        horizontal = np.hypot(n[:, 0], n[:, 1])
        p = moved[idx]
        diff = p - q
        dist = np.linalg.norm(diff, axis=1)
        good = (horizontal >= min_horizontal) & (dist <= max_distance)
        p, diff, n = p[good], diff[good], n[good]
        matches = len(p)
        if matches < min_points:
            break
        r = np.einsum("ij,ij->i", n, diff)
        residual = float(np.sqrt(np.mean(r * r)))
        # Huber weights at 2 sigma keep a few wrong matches from dominating.
        k = 2.0 * plane_sigma
        a = np.abs(r)
        wts = np.where(a <= k, 1.0, k / np.maximum(a, 1e-12)) / plane_sigma**2
        jac = np.stack([n[:, 0], n[:, 1], n[:, 1] * p[:, 0] - n[:, 0] * p[:, 1]], axis=1)
        hess = (jac * wts[:, None]).T @ jac
        grad = (jac * wts[:, None]).T @ r
        if have_tracks:
            ts = delta.apply(np.asarray(track_source, dtype=np.float64))
            e = ts - np.asarray(track_target, dtype=np.float64)
            wt = 1.0 / track_sigma**2
            jx = np.stack([np.ones(len(ts)), np.zeros(len(ts)), -ts[:, 1]], axis=1)
            jy = np.stack([np.zeros(len(ts)), np.ones(len(ts)), ts[:, 0]], axis=1)
            hess += wt * (jx.T @ jx + jy.T @ jy)
            grad += wt * (jx.T @ e[:, 0] + jy.T @ e[:, 1])
        evals, evecs = np.linalg.eigh(hess)
        strong = evals > degenerate_ratio * max(float(evals[-1]), 1e-300)
        coeff = (evecs.T @ -grad) / np.where(strong, evals, 1.0)
        step = evecs @ np.where(strong, coeff, 0.0)
        delta = Pose2(float(step[0]), float(step[1]), float(step[2])).compose(delta)
        refined = True
        done = it + 1
        if abs(step[0]) + abs(step[1]) < 1e-5 and abs(step[2]) < 1e-5:
            break
    return IcpResult(delta, residual, matches, done, refined)

"""3-DoF ICP refinement of the robot's motion (paper II-B, last step).

The model: the current frame's non-ground points, in its local frame, moved by the motion
estimate ``delta`` (rotation about z, translation in x-y) land on the previous frame's
surfaces. Correspondences are found by *projective association* — a moved point is
projected into the previous frame's working grid and paired with the point seen at that
pixel — which needs no search structure and costs O(points). The residual is point-to-plane
with the previous surface's normal; only surfaces with a clearly horizontal normal (walls,
furniture sides) constrain (x, y, theta), so the others are left out.

The KLT inliers enter the same Gauss-Newton solve as point-to-point terms on the map, each
with the 2x2 covariance of its two lifted ends (depth noise along the viewing ray, pixel
noise across it). That keeps the solve well-posed where the walls alone are degenerate (a
corridor leaves the motion along it free); a direction the data still leave unconstrained is
not updated, so it keeps the initial estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from psmscene.config import PoseConfig
from psmscene.frames import CameraIntrinsics
from psmscene.geometry import Pose2
from psmscene.jit import njit


@dataclass(slots=True)
class IcpTarget:
    """The previous frame's surfaces on a coarse grid, as ICP needs them (:func:`build_target`)."""

    points: np.ndarray  # (h, w, 3) float32 smoothed points, local frame of that frame
    normals: np.ndarray  # (h, w, 3) float32 unit normals, local frame
    ok: np.ndarray  # (h, w) bool: a usable point with a horizontal-enough normal
    depth: np.ndarray  # (h, w) float32 camera depth (for the noise model)
    grid_camera: CameraIntrinsics  # intrinsics of this grid
    local_from_camera: np.ndarray  # 4x4 of that frame

    @property
    def count(self) -> int:
        return int(self.ok.sum())


@dataclass(slots=True)
class TrackTerms:
    """KLT inliers as map correspondences: ``delta(source) ~ target`` with covariances."""

    source: np.ndarray  # (K, 2) current-frame local x-y
    target: np.ndarray  # (K, 2) previous-frame local x-y
    source_cov: np.ndarray  # (K, 2, 2)
    target_cov: np.ndarray  # (K, 2, 2)


@dataclass(frozen=True, slots=True)
class IcpSettings:
    """The knobs of :func:`refine_3dof` and :func:`build_target` (paper II-B).

    No defaults of its own: :meth:`from_config` builds it from the PoseConfig section.
    """

    iterations: int
    max_distance: float  # m, correspondence gate
    min_horizontal: float  # |n_xy| of a usable target normal
    min_points: int
    plane_sigma: float  # m, model error of a point-to-plane residual
    depth_sigma: float  # m
    depth_sigma_per_m2: float  # m / m^2
    edge_ratio: float
    target_step: int  # target grid = every target_step-th working-grid cell
    smooth: int  # box side (target cells) of the point smoothing
    normal_span: int  # target cells either side for the normal's differences
    planarity: float  # sine of the largest bend at a target normal
    degenerate_ratio: float

    @staticmethod
    def from_config(pc: PoseConfig) -> IcpSettings:
        """The ICP settings of a :class:`psmscene.config.PoseConfig` section (the one place)."""
        return IcpSettings(
            iterations=pc.icp_iterations,
            max_distance=pc.icp_max_distance,
            min_horizontal=pc.icp_min_horizontal,
            min_points=pc.icp_min_points,
            plane_sigma=pc.icp_plane_sigma,
            depth_sigma=pc.depth_sigma,
            depth_sigma_per_m2=pc.depth_sigma_per_m2,
            edge_ratio=pc.depth_edge_ratio,
            target_step=pc.icp_target_step,
            smooth=pc.icp_smooth,
            normal_span=pc.icp_normal_span,
            planarity=pc.icp_planarity,
            degenerate_ratio=pc.icp_degenerate_ratio,
        )


@dataclass(slots=True)
class IcpResult:
    """Refined motion and how well the surfaces agree."""

    delta: Pose2  # target_local_from_source_local
    residual: float  # RMS point-to-plane residual of the matches, metres (nan: no match)
    matches: int  # point-to-plane matches used in the last iteration
    iterations: int
    refined: bool  # False: nothing to refine with, ``delta`` is the initial estimate


@njit(cache=True)
def _halves(smooth, i, j, di, dj):  # type: ignore[no-untyped-def]
    """The two halves (a, b) of the central difference at (i, j) along (di, dj):
    a = p - p[-], b = p[+] - p, as six components."""
    x = smooth[i, j, 0]
    y = smooth[i, j, 1]
    z = smooth[i, j, 2]
    return (
        x - smooth[i - di, j - dj, 0],
        y - smooth[i - di, j - dj, 1],
        z - smooth[i - di, j - dj, 2],
        smooth[i + di, j + dj, 0] - x,
        smooth[i + di, j + dj, 1] - y,
        smooth[i + di, j + dj, 2] - z,
    )


@njit(cache=True)
def _bends(ax, ay, az, bx, by, bz, p2):  # type: ignore[no-untyped-def]
    """True when the halves a, b of a difference bend: |a x b|^2 > p2 |a|^2 |b|^2."""
    qx = ay * bz - az * by
    qy = az * bx - ax * bz
    qz = ax * by - ay * bx
    na = (ax * ax + ay * ay + az * az) * (bx * bx + by * by + bz * bz)
    return qx * qx + qy * qy + qz * qz > p2 * na


@njit(cache=True)
def _smooth_box(pts, use, k, edge_ratio, smooth, full):  # type: ignore[no-untyped-def]
    """Means of the k x k boxes of usable cells without a depth jump, into ``smooth``
    (where ``full``)."""
    h, w = use.shape
    half = k // 2
    inv = 1.0 / (k * k)
    for i in range(half, h - half):
        for j in range(half, w - half):
            if not use[i, j]:
                continue
            zmin = 1e30
            zmax = -1e30
            sx = 0.0
            sy = 0.0
            sz = 0.0
            good = True
            for a in range(i - half, i + half + 1):
                for b in range(j - half, j + half + 1):
                    if not use[a, b]:
                        good = False
                        break
                    z = pts[a, b, 2]
                    zmin = min(zmin, z)
                    zmax = max(zmax, z)
                    sx += pts[a, b, 0]
                    sy += pts[a, b, 1]
                    sz += z
                if not good:
                    break
            if not good or zmax - zmin > edge_ratio * pts[i, j, 2] * k:
                continue
            smooth[i, j, 0] = sx * inv
            smooth[i, j, 1] = sy * inv
            smooth[i, j, 2] = sz * inv
            full[i, j] = True


@njit(cache=True)
def _target_kernel(pts, use, k, span, edge_ratio, planarity, min_horizontal, rot, trans):  # type: ignore[no-untyped-def]
    h, w = use.shape
    smooth = np.zeros((h, w, 3), np.float32)
    full = np.zeros((h, w), np.bool_)
    _smooth_box(pts, use, k, edge_ratio, smooth, full)
    local = np.zeros((h, w, 3), np.float32)
    normals = np.zeros((h, w, 3), np.float32)
    ok = np.zeros((h, w), np.bool_)
    p2 = planarity * planarity
    for i in range(h):
        for j in range(w):
            if not full[i, j]:
                continue
            x = smooth[i, j, 0]
            y = smooth[i, j, 1]
            z = smooth[i, j, 2]
            for c in range(3):
                local[i, j, c] = rot[c, 0] * x + rot[c, 1] * y + rot[c, 2] * z + trans[c]
            if i < span or j < span or i >= h - span or j >= w - span:
                continue
            if not (
                full[i, j - span] and full[i, j + span] and full[i - span, j] and full[i + span, j]
            ):
                continue
            # the two halves of the horizontal (a, b) and vertical (c, d) differences
            ax, ay, az, bx, by, bz = _halves(smooth, i, j, 0, span)
            cx, cy, cz, dx, dy, dz = _halves(smooth, i, j, span, 0)
            if planarity > 0 and (
                _bends(ax, ay, az, bx, by, bz, p2) or _bends(cx, cy, cz, dx, dy, dz, p2)
            ):
                continue
            hx = ax + bx
            hy = ay + by
            hz = az + bz
            vx = cx + dx
            vy = cy + dy
            vz = cz + dz
            nx = hy * vz - hz * vy
            ny = hz * vx - hx * vz
            nz = hx * vy - hy * vx
            norm = math.sqrt(nx * nx + ny * ny + nz * nz)
            if norm <= 0:
                continue
            lx = (rot[0, 0] * nx + rot[0, 1] * ny + rot[0, 2] * nz) / norm
            ly = (rot[1, 0] * nx + rot[1, 1] * ny + rot[1, 2] * nz) / norm
            lz = (rot[2, 0] * nx + rot[2, 1] * ny + rot[2, 2] * nz) / norm
            if math.sqrt(lx * lx + ly * ly) < min_horizontal:
                continue
            normals[i, j, 0] = lx
            normals[i, j, 1] = ly
            normals[i, j, 2] = lz
            ok[i, j] = True
    return local, normals, ok


def build_target(
    points: np.ndarray,
    usable: np.ndarray,
    grid_camera: CameraIntrinsics,
    local_from_camera: np.ndarray,
    settings: IcpSettings,
) -> IcpTarget:
    """Smoothed points and normals of a frame on every ``settings.target_step``-th grid cell.

    ``points`` (h, w, 3) camera-frame points of the working grid whose intrinsics are
    ``grid_camera``; ``usable`` marks valid, non-ground cells. Points are averaged over a
    ``smooth`` x ``smooth`` box of usable cells (a box with an unusable cell or a depth jump
    of more than ``edge_ratio`` of the depth per cell is dropped); normals come from central
    differences ``normal_span`` cells apart and are dropped at a crease (the two halves of a
    difference bend by more than asin(planarity): a room corner) or when not horizontal
    enough to constrain (x, y, theta).
    """
    step = max(int(settings.target_step), 1)
    pts = np.ascontiguousarray(points[::step, ::step], dtype=np.float32)
    use = np.ascontiguousarray(usable[::step, ::step], dtype=np.bool_)
    cam = grid_camera.subsampled(step) if step > 1 else grid_camera
    k = max(int(settings.smooth), 1) | 1  # odd box side
    local, normals, ok = _target_kernel(
        pts,
        use,
        k,
        max(int(settings.normal_span), 1),
        float(settings.edge_ratio),
        float(settings.planarity),
        float(settings.min_horizontal),
        np.ascontiguousarray(local_from_camera[:3, :3], dtype=np.float64),
        np.ascontiguousarray(local_from_camera[:3, 3], dtype=np.float64),
    )
    return IcpTarget(local, normals, ok, pts[..., 2].copy(), cam, local_from_camera)


def source_points(frame: IcpTarget, count: int) -> tuple[np.ndarray, np.ndarray]:
    """An evenly spread subsample of a frame's smoothed, usable points: (M, 3) local, depths."""
    idx = np.flatnonzero(frame.ok.ravel())
    if len(idx) == 0 or count <= 0:
        return np.empty((0, 3)), np.empty(0)
    step = max(1, len(idx) // count)
    pick = idx[step // 2 :: step][:count]
    return (
        frame.points.reshape(-1, 3)[pick].astype(np.float64),
        frame.depth.ravel()[pick].astype(np.float64),
    )


@njit(cache=True)
def _icp_kernel(  # type: ignore[no-untyped-def]
    src,
    src_var,
    dx,
    dy,
    th,
    tp,
    tn,
    tok,
    tz,
    intrinsics,
    rot,
    trans,
    max_d2,
    plane_var,
    depth_sigma,
    depth_sigma_per_m2,
    smooth2,
):
    """Point-to-plane normal equations at the motion (dx, dy, th), projective association."""
    h, w = tok.shape
    fx, fy, cx, cy = intrinsics[0], intrinsics[1], intrinsics[2], intrinsics[3]
    c = math.cos(th)
    s = math.sin(th)
    hess = np.zeros((3, 3))
    grad = np.zeros(3)
    matches = 0
    r2 = 0.0
    for m in range(src.shape[0]):
        px = c * src[m, 0] - s * src[m, 1] + dx
        py = s * src[m, 0] + c * src[m, 1] + dy
        pz = src[m, 2]
        ex = px - trans[0]
        ey = py - trans[1]
        ez = pz - trans[2]
        # camera = rot^T (local - trans)
        qx = rot[0, 0] * ex + rot[1, 0] * ey + rot[2, 0] * ez
        qy = rot[0, 1] * ex + rot[1, 1] * ey + rot[2, 1] * ez
        qz = rot[0, 2] * ex + rot[1, 2] * ey + rot[2, 2] * ez
        if qz <= 1e-3:
            continue
        fu = fx * qx / qz + cx + 0.5
        fv = fy * qy / qz + cy + 0.5
        if fu < 0.0 or fv < 0.0:
            continue
        u = int(fu)  # nearest cell
        v = int(fv)
        if u >= w or v >= h or not tok[v, u]:
            continue
        tx = tp[v, u, 0]
        ty = tp[v, u, 1]
        ez = pz - tp[v, u, 2]
        ex = px - tx
        ey = py - ty
        if ex * ex + ey * ey + ez * ez > max_d2:
            continue
        nx = tn[v, u, 0]
        ny = tn[v, u, 1]
        r = nx * ex + ny * ey + tn[v, u, 2] * ez
        sd = depth_sigma + depth_sigma_per_m2 * tz[v, u] * tz[v, u]
        var = plane_var + src_var[m] + sd * sd / smooth2
        a = abs(r) / math.sqrt(var)
        wt = (1.0 if a <= 2.0 else 2.0 / a) / var  # Huber at 2 sigma
        j2 = ny * tx - nx * ty  # at the target point: independent of the source's noise
        hess[0, 0] += wt * nx * nx
        hess[0, 1] += wt * nx * ny
        hess[0, 2] += wt * nx * j2
        hess[1, 1] += wt * ny * ny
        hess[1, 2] += wt * ny * j2
        hess[2, 2] += wt * j2 * j2
        grad[0] += wt * nx * r
        grad[1] += wt * ny * r
        grad[2] += wt * j2 * r
        matches += 1
        r2 += r * r
    hess[1, 0] = hess[0, 1]
    hess[2, 0] = hess[0, 2]
    hess[2, 1] = hess[1, 2]
    return hess, grad, matches, r2


@njit(cache=True)
def _track_kernel(src, dst, cov_s, cov_d, dx, dy, th):  # type: ignore[no-untyped-def]
    """Normal equations of the KLT map terms, each with its 2x2 covariance R C_s R^T + C_d."""
    c = math.cos(th)
    s = math.sin(th)
    hess = np.zeros((3, 3))
    grad = np.zeros(3)
    for k in range(src.shape[0]):
        px = c * src[k, 0] - s * src[k, 1] + dx
        py = s * src[k, 0] + c * src[k, 1] + dy
        ex = px - dst[k, 0]
        ey = py - dst[k, 1]
        a = cov_s[k, 0, 0]
        b = cov_s[k, 0, 1]
        d = cov_s[k, 1, 1]
        s00 = c * c * a - 2 * c * s * b + s * s * d + cov_d[k, 0, 0]
        s01 = c * s * (a - d) + (c * c - s * s) * b + cov_d[k, 0, 1]
        s11 = s * s * a + 2 * c * s * b + c * c * d + cov_d[k, 1, 1]
        det = s00 * s11 - s01 * s01
        i00 = s11 / det
        i01 = -s01 / det
        i11 = s00 / det
        # J = [[1, 0, -py], [0, 1, px]]; accumulate J^T Lambda J and J^T Lambda e
        lx0 = i00
        ly0 = i01
        lx1 = i01
        ly1 = i11
        lx2 = -i00 * py + i01 * px
        ly2 = -i01 * py + i11 * px
        jx = (1.0, 0.0, -py)
        jy = (0.0, 1.0, px)
        lx = (lx0, lx1, lx2)
        ly = (ly0, ly1, ly2)
        for p in range(3):
            grad[p] += lx[p] * ex + ly[p] * ey
            for q in range(3):
                hess[p, q] += lx[p] * jx[q] + ly[p] * jy[q]
    return hess, grad


def _icp_terms(
    src: np.ndarray,
    src_var: np.ndarray,
    delta: Pose2,
    target: IcpTarget,
    rot: np.ndarray,
    trans: np.ndarray,
    settings: IcpSettings,
    smooth2: float,
) -> tuple[np.ndarray, np.ndarray, int, float]:
    """Point-to-plane normal equations at ``delta``: (hessian, gradient, matches, sum r^2)."""
    cam = target.grid_camera
    hess, grad, n_match, r2 = _icp_kernel(
        src,
        src_var,
        delta.x,
        delta.y,
        delta.theta,
        target.points,
        target.normals,
        target.ok,
        target.depth,
        np.array([cam.fx, cam.fy, cam.cx, cam.cy], dtype=np.float64),
        rot,
        trans,
        settings.max_distance**2,
        settings.plane_sigma**2,
        settings.depth_sigma,
        settings.depth_sigma_per_m2,
        smooth2,
    )
    return hess, grad, int(n_match), r2


def _track_arrays(tracks: TrackTerms | None) -> tuple[np.ndarray, ...] | None:
    """The KLT terms as contiguous float64 arrays for :func:`_track_kernel` (None: none)."""
    if tracks is None or len(tracks.source) == 0:
        return None
    return tuple(
        np.ascontiguousarray(a, dtype=np.float64)
        for a in (tracks.source, tracks.target, tracks.source_cov, tracks.target_cov)
    )


def _constrained_step(hess: np.ndarray, grad: np.ndarray, degenerate_ratio: float) -> np.ndarray:
    """Gauss-Newton step; directions weaker than ``degenerate_ratio`` of the strongest
    eigenvalue are not updated (they keep the initial estimate)."""
    evals, evecs = np.linalg.eigh(hess)
    strong = evals > degenerate_ratio * max(float(evals[-1]), 1e-300)
    coeff = (evecs.T @ -grad) / np.where(strong, evals, 1.0)
    return evecs @ np.where(strong, coeff, 0.0)


def refine_3dof(
    source: np.ndarray,
    source_depth: np.ndarray,
    target: IcpTarget | None,
    initial: Pose2,
    settings: IcpSettings,
    tracks: TrackTerms | None = None,
) -> IcpResult:
    """Refine ``initial`` (target_local_from_source_local) by 3-DoF point-to-plane ICP.

    ``source`` are (M, 3) smoothed points in the source (current) local frame (see
    :func:`source_points`) with their camera depths ``source_depth``; ``tracks`` the
    KLT inliers that must also agree. The Jacobian is taken at the target point, whose noise
    is independent of the source point's: taking it at the noisy moved point would correlate
    it with the residual and bias the rotation (errors in variables). Paper II-B.
    """
    src = np.ascontiguousarray(np.asarray(source, dtype=np.float64).reshape(-1, 3))
    smooth2 = float(max(settings.smooth, 1) ** 2)
    sd = settings.depth_sigma + settings.depth_sigma_per_m2 * np.asarray(source_depth) ** 2
    src_var = np.ascontiguousarray(sd * sd / smooth2, dtype=np.float64)
    track = _track_arrays(tracks)
    icp = target if target is not None and len(src) > 0 and bool(target.ok.any()) else None
    if icp is not None:
        rot = np.ascontiguousarray(icp.local_from_camera[:3, :3], dtype=np.float64)
        trans = np.ascontiguousarray(icp.local_from_camera[:3, 3], dtype=np.float64)
    delta = initial
    residual = math.nan
    matches = 0
    done = 0
    refined = False
    for it in range(max(settings.iterations, 0)):
        hess = np.zeros((3, 3))
        grad = np.zeros(3)
        icp_ok = False
        if icp is not None:
            h_i, g_i, matches, r2 = _icp_terms(
                src, src_var, delta, icp, rot, trans, settings, smooth2
            )
            if matches >= settings.min_points:
                icp_ok = True
                residual = math.sqrt(r2 / matches)
                hess += h_i
                grad += g_i
        if track is not None:
            h_t, g_t = _track_kernel(*track, delta.x, delta.y, delta.theta)
            hess += h_t
            grad += g_t
        if not icp_ok and track is None:
            break
        step = _constrained_step(hess, grad, settings.degenerate_ratio)
        delta = Pose2(float(step[0]), float(step[1]), float(step[2])).compose(delta)
        refined = True
        done = it + 1
        if abs(step[0]) + abs(step[1]) < 1e-5 and abs(step[2]) < 1e-6:
            break
    if not (icp is not None and matches >= settings.min_points):
        residual = math.nan
    return IcpResult(delta, residual, matches, done, refined)

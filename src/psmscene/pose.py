"""The 3-DoF robot pose (x, y, theta) from sparse KLT tracks and ICP (paper II-B).

Per frame t: Harris corners of frame t-1 are tracked into frame t by pyramidal KLT (on the
half-resolution level by default) with a forward-backward check; both ends are lifted to 3-D
with their frame's depth (bilinear, rejected on holes and depth edges) and moved into each
frame's *local* frame with its ``GroundPlane.local_from_camera`` (paper II-A). The ground
plane fixes height, pitch and roll, so what is left is a rotation about z and a translation
in x-y: a 2-D weighted Procrustes fit inside RANSAC over minimal pairs (local z must agree
too). The estimate is then refined by one 3-DoF Gauss-Newton solve (psmscene.icp) over the
KLT inliers, each with the covariance of its two lifted ends, and point-to-plane ICP on the
non-ground points. ``pose_t = pose_{t-1} * delta_t``.

Fall-backs, in order: KLT keeps too few tracks (a fast turn) -> ORB descriptors are matched
instead; still too few inliers, or a fit faster than the robot can move -> constant motion
(paper footnote 2; damped from the second predicted frame in a row so a long outage does not
run away), refined by ICP unless the tracks contradicted the 3-DoF model. ``quality``
(:class:`~psmscene.frames.PoseQuality`) is POOR when the 3-DoF model does not explain the
motion (few inliers, the best 6-DoF fit of the inliers tilts, large residuals, the ground
normal turned) and LOST when nothing measured the motion at all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import cv2
import numpy as np

from psmscene.config import PoseConfig
from psmscene.frames import CameraIntrinsics, Frame, GroundPlane, PoseEstimate, PoseQuality
from psmscene.geometry import Pose2
from psmscene.icp import (
    IcpResult,
    IcpSettings,
    IcpTarget,
    TrackTerms,
    build_target,
    refine_3dof,
    source_points,
)

# --------------------------------------------------------------------------- 2-D fitting


def fit_rigid_2d(src: np.ndarray, dst: np.ndarray, weights: np.ndarray | None = None) -> Pose2:
    """Weighted 2-D Procrustes: the Pose2 T minimising sum w |T(src) - dst|^2 (paper II-B)."""
    s = np.asarray(src, dtype=np.float64)[:, :2]
    d = np.asarray(dst, dtype=np.float64)[:, :2]
    w = np.ones(len(s)) if weights is None else np.asarray(weights, dtype=np.float64)
    wsum = float(w.sum())
    cs = (w @ s) / wsum
    cd = (w @ d) / wsum
    s0 = s - cs
    d0 = d - cd
    sin_part = float(w @ (d0[:, 1] * s0[:, 0] - d0[:, 0] * s0[:, 1]))
    cos_part = float(w @ (d0[:, 0] * s0[:, 0] + d0[:, 1] * s0[:, 1]))
    theta = math.atan2(sin_part, cos_part)
    c, sn = math.cos(theta), math.sin(theta)
    tx = cd[0] - (c * cs[0] - sn * cs[1])
    ty = cd[1] - (sn * cs[0] + c * cs[1])
    return Pose2(float(tx), float(ty), theta)


@dataclass(slots=True)
class RansacResult:
    """A 3-DoF fit and its support."""

    delta: Pose2
    inliers: np.ndarray  # (N,) bool
    rms: float  # RMS 3-D residual of the inliers, metres
    chi: float  # RMS of the inliers' residuals in units of their sigma (sqrt(weight) * e)


def ransac_rigid_2d(
    src: np.ndarray,
    dst: np.ndarray,
    thresholds: np.ndarray,
    iterations: int,
    min_pair_distance: float,
    rng: np.random.Generator,
    weights: np.ndarray | None = None,
) -> RansacResult | None:
    """RANSAC over minimal pairs, vectorised over hypotheses; MSAC scoring; LS refit.

    ``src``/``dst`` are (N, 3) points (z is compared but not fitted: a 3-DoF motion keeps
    it), ``thresholds`` the (N,) inlier distances, ``weights`` 1 / sigma^2 of each
    correspondence (refit weights; ``chi`` of the result is in these units). Returns None with fewer than 2 points or
    no well-spread pair.
    """
    s = np.asarray(src, dtype=np.float64)
    d = np.asarray(dst, dtype=np.float64)
    n = len(s)
    if n < 2:
        return None
    w = np.ones(n) if weights is None else np.asarray(weights, dtype=np.float64)
    thr2 = np.asarray(thresholds, dtype=np.float64) ** 2
    dz2 = (s[:, 2] - d[:, 2]) ** 2
    i = rng.integers(0, n, iterations)
    j = rng.integers(0, n, iterations)
    vs = s[j, :2] - s[i, :2]
    vd = d[j, :2] - d[i, :2]
    ls = np.hypot(vs[:, 0], vs[:, 1])
    ld = np.hypot(vd[:, 0], vd[:, 1])
    ok = (i != j) & (ls >= min_pair_distance) & (np.abs(ls - ld) <= thr2[i] ** 0.5 + thr2[j] ** 0.5)
    if not ok.any():
        # fall back to any distinct pair: a small scene still gives a (weaker) fit
        ok = (i != j) & (ls > 1e-6)
        if not ok.any():
            return None
    i, j, vs, vd = i[ok], j[ok], vs[ok], vd[ok]
    theta = np.arctan2(vs[:, 0] * vd[:, 1] - vs[:, 1] * vd[:, 0], (vs * vd).sum(axis=1))
    c, sn = np.cos(theta), np.sin(theta)
    ms = 0.5 * (s[i, :2] + s[j, :2])
    md = 0.5 * (d[i, :2] + d[j, :2])
    tx = md[:, 0] - (c * ms[:, 0] - sn * ms[:, 1])
    ty = md[:, 1] - (sn * ms[:, 0] + c * ms[:, 1])
    px = c[:, None] * s[None, :, 0] - sn[:, None] * s[None, :, 1] + tx[:, None]
    py = sn[:, None] * s[None, :, 0] + c[:, None] * s[None, :, 1] + ty[:, None]
    err2 = (px - d[None, :, 0]) ** 2 + (py - d[None, :, 1]) ** 2 + dz2[None, :]
    cost = np.minimum(err2, thr2[None, :]).sum(axis=1)
    best = int(np.argmin(cost))
    inl = err2[best] <= thr2
    if inl.sum() < 2:
        return RansacResult(
            Pose2(float(tx[best]), float(ty[best]), float(theta[best])), inl, math.nan, math.nan
        )
    delta = Pose2.identity()
    for _ in range(2):  # least-squares refit on the inliers, then re-select them once
        delta = fit_rigid_2d(s[inl], d[inl], w[inl])
        e2 = ((delta.apply(s) - d) ** 2).sum(axis=1)
        new = e2 <= thr2
        if new.sum() < 2 or np.array_equal(new, inl):
            break
        inl = new
    e2 = ((delta.apply(s) - d) ** 2).sum(axis=1)
    rms = float(np.sqrt(e2[inl].mean())) if inl.any() else math.nan
    chi = float(np.sqrt((w[inl] * e2[inl]).mean())) if inl.any() else math.nan
    return RansacResult(delta, inl, rms, chi)


def tilt_of_fit(src: np.ndarray, dst: np.ndarray) -> float:
    """Angle (rad) by which the best 6-DoF rigid fit src -> dst tilts the z axis.

    Near 0 when the 3-DoF model holds; large when the camera rolled or pitched relative to
    what the ground planes say (hand-held motion, a wrong ground plane).
    """
    s = np.asarray(src, dtype=np.float64)
    d = np.asarray(dst, dtype=np.float64)
    if len(s) < 3:
        return math.nan
    s0 = s - s.mean(axis=0)
    d0 = d - d.mean(axis=0)
    u, _, vt = np.linalg.svd(s0.T @ d0)
    sign = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    r = vt.T @ np.diag([1.0, 1.0, sign]) @ u.T
    return math.acos(max(-1.0, min(1.0, float(r[2, 2]))))


# --------------------------------------------------------------------------- depth lifting


#: The range of 9 normal samples stays below this many sigmas 99 % of the time.
_RANGE_SIGMAS = 5.0
#: A correspondence's gate grows by this many sigmas of the depth noise beyond the model.
_GATE_SIGMAS = 3.0


def sample_depth(
    depth: np.ndarray,
    uv: np.ndarray,
    min_depth: float,
    max_depth: float,
    edge_ratio: float,
    noise: float = 0.0,
) -> np.ndarray:
    """Bilinear depth at sub-pixel ``uv`` (N, 2); NaN without a reading or on a depth edge.

    A track is rejected when any of the 3x3 pixels around it has no reading, or their depth
    spread exceeds ``edge_ratio`` times the depth (it straddles an occlusion boundary) plus
    what depth noise of ``noise`` metres beyond the sensor model spreads 9 readings by.
    """
    h, w = depth.shape
    pts = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    out = np.full(len(pts), np.nan)
    if len(pts) == 0:
        return out
    u, v = pts[:, 0], pts[:, 1]
    iu = np.rint(u)
    iv = np.rint(v)
    inside = (iu >= 1) & (iu <= w - 2) & (iv >= 1) & (iv <= h - 2) & np.isfinite(u) & np.isfinite(v)
    idx = np.flatnonzero(inside)
    if len(idx) == 0:
        return out
    cu = iu[idx].astype(np.intp)
    cv = iv[idx].astype(np.intp)
    patch = np.stack([depth[cv + dv, cu + du] for dv in (-1, 0, 1) for du in (-1, 0, 1)], axis=1)
    lo = patch.min(axis=1)
    hi = patch.max(axis=1)
    centre = patch[:, 4]
    ok = (
        (lo >= min_depth)
        & (hi <= max_depth)
        & (hi - lo <= edge_ratio * centre + _RANGE_SIGMAS * noise)
    )
    u0 = np.floor(u[idx]).astype(np.intp)
    v0 = np.floor(v[idx]).astype(np.intp)
    fu = u[idx] - u0
    fv = v[idx] - v0
    z = (
        depth[v0, u0] * (1 - fu) * (1 - fv)
        + depth[v0, u0 + 1] * fu * (1 - fv)
        + depth[v0 + 1, u0] * (1 - fu) * fv
        + depth[v0 + 1, u0 + 1] * fu * fv
    )
    out[idx[ok]] = z[ok]
    return out


def lift(uv: np.ndarray, z: np.ndarray, camera: CameraIntrinsics) -> np.ndarray:
    """(N, 3) camera-frame points of pixels ``uv`` at depth ``z``."""
    x = (uv[:, 0] - camera.cx) / camera.fx * z
    y = (uv[:, 1] - camera.cy) / camera.fy * z
    return np.stack([x, y, z], axis=1)


def to_local(points_camera: np.ndarray, local_from_camera: np.ndarray) -> np.ndarray:
    """Camera-frame points into the local ground frame (paper II-A transform)."""
    return points_camera @ local_from_camera[:3, :3].T + local_from_camera[:3, 3]


def lifted_covariance(
    uv: np.ndarray,
    z: np.ndarray,
    camera: CameraIntrinsics,
    local_from_camera: np.ndarray,
    depth_sigma: np.ndarray,
    pixel_sigma: float,
    floor_sigma: float,
) -> np.ndarray:
    """(N, 2, 2) map covariance of lifted points: depth noise along the ray, pixel noise across.

    ``depth_sigma`` is each point's (N,) depth standard deviation; ``floor_sigma`` an
    isotropic term for what the sensor model leaves out (ground-plane error).
    """
    a = local_from_camera[:2, :3]
    ray = np.stack(
        [(uv[:, 0] - camera.cx) / camera.fx, (uv[:, 1] - camera.cy) / camera.fy, np.ones(len(z))],
        axis=1,
    )
    r = ray @ a.T  # (N, 2): the ray's direction on the map
    lateral = z * pixel_sigma / camera.fx
    axy = a[:, :2] @ a[:, :2].T  # image-plane directions on the map
    cov = (depth_sigma**2)[:, None, None] * r[:, :, None] * r[:, None, :]
    cov += (lateral**2)[:, None, None] * axy[None]
    cov += floor_sigma**2 * np.eye(2)[None]
    return cov


# --------------------------------------------------------------------------- the tracker


@dataclass(slots=True)
class _Reference:
    """What is kept of the last frame with depth: the frame tracks start from."""

    grey: np.ndarray  # tracking-resolution grey image
    corners: np.ndarray  # (N, 1, 2) float32 at the tracking resolution
    depth: np.ndarray  # (H, W) float32 metres
    camera: CameraIntrinsics
    target: IcpTarget
    pose: Pose2  # world_from_local of that frame
    timestamp: float  # seconds
    extra_noise: float = 0.0  # m, its depth noise beyond the sensor model's (track())


@dataclass(slots=True)
class _Current:
    """The frame being tracked, as the steps of :meth:`PoseTracker.track` need it."""

    frame: Frame
    grey: np.ndarray  # tracking-resolution grey image
    depth: np.ndarray  # (H, W) float32 metres
    local_from_camera: np.ndarray  # 4x4, from this frame's ground plane (paper II-A)
    target: IcpTarget  # this frame's surfaces for ICP
    extra_noise: float = 0.0  # m, its depth noise beyond the sensor model's (track())


@dataclass(slots=True)
class _Matches:
    """Matched pixels with depth at both ends, lifted to the two local frames, and the fit."""

    uv0: np.ndarray
    uv1: np.ndarray
    z0: np.ndarray
    z1: np.ndarray
    sig0: np.ndarray
    sig1: np.ndarray
    src: np.ndarray  # current local frame
    dst: np.ndarray  # reference local frame
    fit: RansacResult | None

    @property
    def inliers(self) -> int:
        return int(self.fit.inliers.sum()) if self.fit is not None else 0


class PoseTracker:
    """Stateful 3-DoF tracker: ``track(frame, ground, points)`` once per frame (paper II-B).

    ``points`` is the working-grid back-projection ``camera.backproject(frame.depth,
    frame.camera, ground.stride)`` and ``ground.mask`` marks its ground pixels. Frame 0 (or
    the first frame after :meth:`reset`) gets the identity pose: it defines the world frame.
    A frame without depth does not replace the reference frame, so the next frame is tracked
    from the last frame that had depth.
    """

    def __init__(self, cfg: PoseConfig) -> None:
        self.cfg = cfg
        self._icp = IcpSettings.from_config(cfg)
        self.reset()

    def reset(self, origin: Pose2 | None = None) -> None:
        """Forget everything: the next frame defines the world frame again, at ``origin``
        (default the identity; a new view starts where the last one was, so the trajectory
        stays in one frame)."""
        self._ref: _Reference | None = None
        self._origin = origin if origin is not None else Pose2.identity()
        self._pose = self._origin
        self._velocity = Pose2.identity()  # last per-frame motion (constant-motion model)
        self._predicted_run = 0  # consecutive frames whose motion was predicted
        self._previous_delta = Pose2.identity()  # the motion before that
        self._previous_normal: np.ndarray | None = None
        self._started = False
        self._carried: np.ndarray | None = None  # tracked corners to reuse in the next frame
        self._detected = 0  # corners found by the last detection
        self._rng = np.random.default_rng(self.cfg.seed)

    @property
    def pose(self) -> Pose2:
        """world_from_local of the last tracked frame."""
        return self._pose

    # -- per-frame pieces -----------------------------------------------------------------

    @property
    def _scale(self) -> float:
        return 2.0 if self.cfg.track_half_resolution else 1.0

    def _grey(self, frame: Frame) -> np.ndarray:
        grey = np.asarray(frame.grey)
        if grey.dtype != np.uint8:
            grey = cv2.normalize(grey, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
        if self.cfg.track_half_resolution:
            grey = cv2.pyrDown(grey)
        return np.ascontiguousarray(grey)

    def _sigma_z(self, z: np.ndarray) -> np.ndarray:
        return self.cfg.depth_sigma + self.cfg.depth_sigma_per_m2 * z * z

    def _corners(self, grey: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Harris corners where there is depth; tracked ones are reused while enough remain."""
        cfg = self.cfg
        carried = self._carried
        enough = cfg.redetect_fraction * min(cfg.max_corners, self._detected)
        if carried is not None and len(carried) > 0 and len(carried) >= enough:
            return carried
        step = int(self._scale)
        valid = (depth[::step, ::step] > 0).astype(np.uint8)
        if valid.shape != grey.shape or not valid.any():
            return np.empty((0, 1, 2), np.float32)
        pts = cv2.goodFeaturesToTrack(
            grey,
            cfg.max_corners,
            cfg.corner_quality,
            cfg.corner_min_distance / self._scale,
            mask=valid,
            blockSize=3,
            useHarrisDetector=True,
            k=cfg.harris_k,
        )
        if pts is None:
            self._detected = 0
            return np.empty((0, 1, 2), np.float32)
        self._detected = len(pts)
        return pts.astype(np.float32).reshape(-1, 1, 2)

    def _tracks(self, ref: _Reference, grey: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """KLT ref -> current with a forward-backward check; (uv_ref, uv_cur) at full res."""
        cfg = self.cfg
        p0 = ref.corners
        empty = np.empty((0, 2))
        if len(p0) == 0:
            return empty, empty
        win = (cfg.klt_window, cfg.klt_window)
        crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, cfg.klt_iterations, 0.01)
        p1, st1, _ = cv2.calcOpticalFlowPyrLK(
            ref.grey, grey, p0, None, winSize=win, maxLevel=cfg.klt_levels, criteria=crit
        )
        if p1 is None:
            return empty, empty
        pb, st2, _ = cv2.calcOpticalFlowPyrLK(
            grey, ref.grey, p1, None, winSize=win, maxLevel=cfg.klt_levels, criteria=crit
        )
        fb = np.linalg.norm((pb - p0).reshape(-1, 2), axis=1) * self._scale
        h, w = grey.shape
        q = p1.reshape(-1, 2)
        inside = (q[:, 0] >= 0) & (q[:, 0] <= w - 1) & (q[:, 1] >= 0) & (q[:, 1] <= h - 1)
        ok = (st1.ravel() == 1) & (st2.ravel() == 1) & (fb <= cfg.forward_backward_max) & inside
        self._carried = p1[ok].astype(np.float32).reshape(-1, 1, 2)
        return p0.reshape(-1, 2)[ok] * self._scale, q[ok] * self._scale

    # -- the public step ------------------------------------------------------------------

    def track(
        self, frame: Frame, ground: GroundPlane, points: np.ndarray, extra_noise: float = 0.0
    ) -> PoseEstimate:
        """Estimate the pose of ``frame`` (paper II-B); never raises on degenerate input.

        ``extra_noise`` (metres) is this frame's depth noise beyond the sensor model
        (``depth_sigma``, ``depth_sigma_per_m2``), for a frame far noisier than the recent
        ones (:class:`psmscene.noise.NoiseMonitor`): its depth-edge test, track weights,
        RANSAC gate and ICP weights allow for it, and so do those of the next frame tracked
        from it."""
        cfg = self.cfg
        grey = self._grey(frame)
        depth = np.asarray(frame.depth, dtype=np.float32)
        stride = max(int(ground.stride), 1)
        grid_depth = points[..., 2]
        mask = ground.mask if ground.mask.shape == grid_depth.shape else None
        usable = (grid_depth >= cfg.min_depth) & (grid_depth <= cfg.max_depth)
        if mask is not None:
            usable &= ~mask
        local_from_camera = ground.local_from_camera
        target = build_target(
            points, usable, frame.camera.subsampled(stride), local_from_camera, self._icp
        )
        normal = np.asarray(ground.normal_camera, dtype=np.float64)
        normal_change = (
            0.0
            if self._previous_normal is None
            else math.acos(max(-1.0, min(1.0, float(normal @ self._previous_normal))))
        )
        self._previous_normal = normal

        ref = self._ref
        self._carried = None
        if not self._started:
            estimate = PoseEstimate(self._origin, Pose2.identity())
            self._started = True
            self._pose = self._origin
        elif ref is None or ref.depth.shape != depth.shape or ref.camera != frame.camera:
            # nothing to track from (no frame with depth yet, or the camera changed)
            motion = self._prediction()
            pose = self._pose.compose(motion)
            estimate = PoseEstimate(pose, motion, predicted=True, quality=PoseQuality.LOST)
            self._advance(motion, pose, True)
        else:
            cur = _Current(frame, grey, depth, local_from_camera, target, extra_noise)
            estimate = self._estimate(cur, ref)
            if normal_change > cfg.poor_normal_change and estimate.quality == PoseQuality.GOOD:
                estimate.quality = PoseQuality.POOR

        if bool((grid_depth > 0).any()):
            corners = self._corners(grey, depth)
            self._ref = _Reference(
                grey,
                corners,
                depth,
                frame.camera,
                target,
                self._pose,
                float(frame.timestamp),
                extra_noise,
            )
        return estimate

    def _prediction(self) -> Pose2:
        """Constant motion (paper footnote 2); damped from the second predicted frame on."""
        if self._predicted_run == 0:
            return self._velocity
        f = self.cfg.prediction_decay
        v = self._velocity
        return Pose2(v.x * f, v.y * f, v.theta * f)

    def _advance(self, delta: Pose2, pose: Pose2, predicted: bool) -> None:
        self._previous_delta = self._velocity
        self._velocity = delta
        self._pose = pose
        self._predicted_run = self._predicted_run + 1 if predicted else 0

    def _plausible(self, delta: Pose2, dt: float) -> bool:
        """Within what the robot can move in ``dt`` seconds (speed and turn-rate limits)."""
        cfg = self.cfg
        return (
            math.hypot(delta.x, delta.y) <= cfg.max_speed * dt
            and abs(delta.theta) <= cfg.max_turn_rate * dt
        )

    def _match_fit(
        self, uv0: np.ndarray, uv1: np.ndarray, ref: _Reference, cur: _Current
    ) -> _Matches:
        """Lift matched pixels (ref, current) to both local frames and RANSAC a 3-DoF fit."""
        cfg = self.cfg
        e0, e1 = ref.extra_noise, cur.extra_noise
        z0 = sample_depth(ref.depth, uv0, cfg.min_depth, cfg.max_depth, cfg.depth_edge_ratio, e0)
        z1 = sample_depth(cur.depth, uv1, cfg.min_depth, cfg.max_depth, cfg.depth_edge_ratio, e1)
        ok = np.isfinite(z0) & np.isfinite(z1)
        uv0, uv1, z0, z1 = uv0[ok], uv1[ok], z0[ok], z1[ok]
        dst = to_local(lift(uv0, z0, ref.camera), ref.target.local_from_camera)
        src = to_local(lift(uv1, z1, cur.frame.camera), cur.local_from_camera)
        sig0 = np.hypot(self._sigma_z(z0), e0)
        sig1 = np.hypot(self._sigma_z(z1), e1)
        fit = None
        if len(src) >= 2:
            thresholds = cfg.ransac_threshold + cfg.ransac_threshold_per_m2 * (z0**2 + z1**2) / 2
            thresholds = thresholds + _GATE_SIGMAS * math.hypot(e0, e1)
            fit = ransac_rigid_2d(
                src,
                dst,
                thresholds,
                cfg.ransac_iterations,
                cfg.ransac_min_pair_distance,
                self._rng,
                1.0 / (sig0**2 + sig1**2 + cfg.track_sigma**2),
            )
        return _Matches(uv0, uv1, z0, z1, sig0, sig1, src, dst, fit)

    def _orb_matches(self, grey0: np.ndarray, grey1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mutual-best ORB matches between two tracking images; (uv0, uv1) at full res."""
        orb = cv2.ORB_create(self.cfg.wide_baseline_features)
        k0, d0 = orb.detectAndCompute(grey0, None)
        k1, d1 = orb.detectAndCompute(grey1, None)
        empty = np.empty((0, 2))
        if d0 is None or d1 is None or len(k0) < 2 or len(k1) < 2:
            return empty, empty
        matches = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True).match(d0, d1)
        if not matches:
            return empty, empty
        uv0 = np.array([k0[m.queryIdx].pt for m in matches]) * self._scale
        uv1 = np.array([k1[m.trainIdx].pt for m in matches]) * self._scale
        return uv0, uv1

    def _best_matches(self, cur: _Current, ref: _Reference) -> tuple[_Matches, int]:
        """KLT matches and their fit; ORB matches instead when KLT lost the motion (II-B).

        Returns the matches and the number of correspondences they came from.
        """
        cfg = self.cfg
        uv0, uv1 = self._tracks(ref, cur.grey)
        correspondences = len(uv0)
        m = self._match_fit(uv0, uv1, ref, cur)
        if (
            m.inliers < cfg.min_correspondences
            and correspondences < cfg.wide_baseline_below
            and cfg.wide_baseline_features > 0
        ):
            # KLT lost the motion (too fast, or blur): match ORB descriptors instead
            uv0w, uv1w = self._orb_matches(ref.grey, cur.grey)
            mw = self._match_fit(uv0w, uv1w, ref, cur)
            if mw.inliers >= cfg.min_correspondences and mw.inliers > m.inliers:
                m, correspondences = mw, len(uv0w)
        return m, correspondences

    def _track_terms(
        self, m: _Matches, fit: RansacResult, cur: _Current, ref: _Reference
    ) -> TrackTerms:
        """The fit's inliers as map terms of the ICP solve, with their covariances (II-B)."""
        cfg = self.cfg
        inl = fit.inliers
        return TrackTerms(
            m.src[inl, :2],
            m.dst[inl, :2],
            lifted_covariance(
                m.uv1[inl],
                m.z1[inl],
                cur.frame.camera,
                cur.local_from_camera,
                m.sig1[inl],
                cfg.klt_sigma,
                cfg.track_sigma,
            ),
            lifted_covariance(
                m.uv0[inl],
                m.z0[inl],
                ref.camera,
                ref.target.local_from_camera,
                m.sig0[inl],
                cfg.klt_sigma,
                cfg.track_sigma,
            ),
        )

    def _quality(
        self,
        m: _Matches,
        result: IcpResult,
        implausible: bool,
        predicted: bool,
        contradicted: bool,
    ) -> PoseQuality:
        """How far the 3-DoF model explains the motion (module doc; paper II-B)."""
        cfg = self.cfg
        fit = m.fit
        icp_used = result.matches >= cfg.icp_min_points
        if implausible:
            return PoseQuality.POOR
        if predicted:
            return PoseQuality.POOR if icp_used or contradicted else PoseQuality.LOST
        if fit is not None:
            tilt = tilt_of_fit(m.src[fit.inliers], m.dst[fit.inliers])
            if (
                m.inliers < cfg.poor_inlier_fraction * max(len(m.src), 1)
                or (math.isfinite(tilt) and tilt > cfg.poor_tilt)
                or (math.isfinite(fit.chi) and fit.chi > cfg.poor_residual)
                or (icp_used and result.residual > cfg.poor_icp_residual)
            ):
                return PoseQuality.POOR
        return PoseQuality.GOOD

    def _estimate(self, cur: _Current, ref: _Reference) -> PoseEstimate:
        """One tracked frame: matches, 3-DoF fit, ICP refinement, quality (paper II-B)."""
        cfg = self.cfg
        # constant-motion prediction of ref -> current (footnote 2)
        prediction = ref.pose.inverse().compose(self._pose.compose(self._prediction()))
        m, correspondences = self._best_matches(cur, ref)
        fit = m.fit
        inliers = m.inliers
        dt = float(cur.frame.timestamp) - ref.timestamp
        dt = max(dt if math.isfinite(dt) else 0.0, cfg.min_frame_interval)
        implausible = fit is not None and not self._plausible(fit.delta, dt)
        predicted = fit is None or inliers < cfg.min_correspondences or implausible
        initial = prediction if predicted or fit is None else fit.delta

        tracks = None
        if not predicted and fit is not None:
            tracks = self._track_terms(m, fit, cur, ref)
        # Many tracks, none fitting a 3-DoF motion: the model fails (hand-held roll/pitch),
        # and ICP from a guess would only wander; keep the prediction.
        contradicted = predicted and len(m.src) >= cfg.min_correspondences
        if contradicted:
            source, source_depth = np.empty((0, 3)), np.empty(0)
        else:
            source, source_depth = source_points(cur.target, cfg.icp_points)
        icp = self._icp
        extra = max(ref.extra_noise, cur.extra_noise)
        if extra > 0:  # a noisy frame: its ICP residuals are that much noisier
            icp = replace(icp, depth_sigma=icp.depth_sigma + extra)
        result = refine_3dof(source, source_depth, ref.target, initial, icp, tracks)
        delta_ref = result.delta if result.refined else initial
        if not self._plausible(delta_ref, dt):
            delta_ref, implausible = initial, True
        pose = ref.pose.compose(delta_ref)
        delta = self._pose.inverse().compose(pose)
        icp_used = result.matches >= cfg.icp_min_points
        quality = self._quality(m, result, implausible, predicted, contradicted)
        self._advance(delta, pose, predicted)
        return PoseEstimate(
            pose=pose,
            delta=delta,
            correspondences=correspondences,
            inliers=inliers,
            icp_residual=result.residual if icp_used else math.nan,
            predicted=predicted,
            quality=quality,
        )

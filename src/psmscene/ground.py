"""Per-frame ground-plane extraction and the camera-to-local transform (paper II-A).

One frame goes through:

1. integral-image normals on a coarse grid (``normal_stride``; :mod:`psmscene.normals`);
2. candidates: pixels whose normal is within ``normal_angle_max`` (phi_ground = pi/6) of
   the expected up normal N_appx: the camera's -y axis at first, then the filtered normal;
3. sequential vectorised RANSAC on a subsample of the candidates for planes whose normal
   is within phi_ground of N_appx and that lie below the camera (height >= min_height),
   scored with a tolerance that grows with the depth noise. Among competing horizontal
   planes (floor, table or box tops) the one consistent with the filter wins; without a
   filter, or with none consistent, the lowest plane with enough support of its own;
4. least squares on the candidates that are inliers of that plane and whose normal agrees
   with it: a fit of the inverse depth, linear in the ray coordinates, which unlike total
   least squares is not biased by depth noise along the rays (:func:`fit_plane`);
5. the ground mask on the working grid: valid pixels near the plane whose residual,
   averaged over their near-plane neighbours, is small; closed morphologically, where the
   close may only add near-plane pixels (thin clutter such as a leg is not swallowed);
6. the rigid-mount filter of height, pitch and roll (exponential, gain ``filter_gain``,
   a running mean over the first frames). A frame with too few ground inliers
   (``min_inlier_fraction``), a failed RANSAC or a measurement that jumps from the filter
   (``max_jump_height``, ``max_jump_angle``) returns the filtered plane and its mask with
   ``measured=False``; ``reinit_after`` consistent jumps in a row restart the filter.

A measured frame returns its own plane (not the filtered one). Before any ground has been
measured the fallback is the default plane of the config: height ``default_height``,
pitch ``default_pitch``, roll 0, with an empty mask (a guess explains no pixels).

The inlier tolerance of a point at depth z for a plane at height h is
``inlier_distance + inlier_sigmas * sigma(z) * h / z``: a depth error e along the viewing
ray moves a ground point by e * h / z off the plane (sigma(z) is the sensor model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from psmscene.camera import backproject
from psmscene.config import GroundConfig
from psmscene.frames import Frame, GroundPlane
from psmscene.normals import integral_normals

#: Numerical guard: 3-point samples spanning an angle with a smaller sine are degenerate.
_MIN_SINE = 0.05

#: N_appx of the first frame: the camera's down axis [0, 1, 0] flipped to point up (II-A fn. 1).
CAMERA_UP = np.array([0.0, -1.0, 0.0])


def normal_from_pitch_roll(pitch: float, roll: float) -> np.ndarray:
    """Unit up normal in camera coordinates with the given pitch and roll.

    The inverse of :attr:`GroundPlane.pitch` and :attr:`GroundPlane.roll`:
    n = [cos(pitch) sin(roll), -cos(pitch) cos(roll), -sin(pitch)].
    """
    cp = math.cos(pitch)
    return np.array([cp * math.sin(roll), -cp * math.cos(roll), -math.sin(pitch)])


def fit_plane(points: np.ndarray, sigma: np.ndarray) -> tuple[np.ndarray, float]:
    """Weighted least-squares plane (normal, height) of (N, 3) camera points.

    A plane not through the camera centre, n . p + h = 0, has an inverse depth that is
    linear in the ray coordinates: 1 / z = theta . (x / z, y / z, 1) with theta = -n / h.
    The ray coordinates are exact and only the depth is noisy (sigma per point, metres),
    so ordinary least squares on 1 / z, weighted by z^4 / sigma^2, is unbiased, where a
    total-least-squares fit is biased by the noise along the rays (errors in variables).
    The normal points away from the plane towards the camera; height > 0.
    """
    p = np.asarray(points, dtype=np.float64)
    z = p[:, 2]
    s = z / np.asarray(sigma, dtype=np.float64)
    q = p * s[:, None]  # rows: (ray coordinates) * sqrt(weight)
    theta = np.linalg.lstsq(q.T @ q, q.T @ s, rcond=None)[0]
    norm = float(np.linalg.norm(theta))
    return -theta / norm, 1.0 / norm


@dataclass(slots=True)
class _Filter:
    """Filtered height, pitch and roll of the rigidly mounted camera (paper II-A)."""

    height: float
    pitch: float
    roll: float
    count: int = 1  # measurements accepted since (re)initialisation

    @property
    def normal(self) -> np.ndarray:
        return normal_from_pitch_roll(self.pitch, self.roll)


def _grid(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The (h, w, 3) float32 working-grid points as given (contiguous), their (h*w, 3)
    rows and the (h*w,) rows with a reading."""
    pts = np.ascontiguousarray(points, dtype=np.float32)
    if pts.ndim != 3 or pts.shape[2] != 3:
        raise ValueError(f"points must be (h, w, 3), got {pts.shape}")
    flat = pts.reshape(-1, 3)
    return pts, flat, flat[:, 2] > 0


class GroundEstimator:
    """Ground plane of each frame of a sequence, with the temporal filter as explicit state.

    ``stride`` is the working-grid stride (GridConfig.stride) of the points and the mask.
    """

    def __init__(self, cfg: GroundConfig, stride: int) -> None:
        if stride < 1:
            raise ValueError(f"stride must be >= 1, got {stride}")
        self.cfg = cfg
        self.stride = int(stride)
        self._rng = np.random.default_rng(cfg.ransac_seed)
        self._filter: _Filter | None = None
        self._rejected: list[tuple[float, np.ndarray]] = []  # consecutive jumps (h, n)
        k = max(1, int(cfg.close_kernel))
        self._close_kernel = np.ones((k, k), np.uint8)

    # ----------------------------------------------------------------------------- state

    def reset(self) -> None:
        """Forget the filter (a new sequence or a re-mounted camera)."""
        self._rng = np.random.default_rng(self.cfg.ransac_seed)
        self._filter = None
        self._rejected = []

    @property
    def n_appx(self) -> np.ndarray:
        """The expected up normal N_appx: the filtered normal, or [0, -1, 0] before any."""
        return CAMERA_UP.copy() if self._filter is None else self._filter.normal

    @property
    def filtered(self) -> tuple[np.ndarray, float] | None:
        """(normal, height) of the filter, or None before the first measurement."""
        if self._filter is None:
            return None
        return self._filter.normal, self._filter.height

    def _fallback_plane(self) -> tuple[np.ndarray, float]:
        if self._filter is not None:
            return self._filter.normal, self._filter.height
        return normal_from_pitch_roll(self.cfg.default_pitch, 0.0), self.cfg.default_height

    # ---------------------------------------------------------------------------- stage

    def estimate(self, frame: Frame, points: np.ndarray | None = None) -> GroundPlane:
        """The ground plane of ``frame`` (paper II-A); never raises on missing ground.

        ``points`` is the (h, w, 3) float32 ``backproject(frame.depth, frame.camera,
        stride)`` if the caller has it already (invalid pixels are (0, 0, 0)); the mask is
        on that working grid.
        """
        cfg = self.cfg
        if points is None:
            points = backproject(frame.depth, frame.camera, self.stride)
        pts, flat, valid = _grid(points)
        shape = pts.shape[:2]
        n_valid = int(np.count_nonzero(valid))
        slope = self._slope(flat[:, 2], valid)

        if n_valid >= cfg.ransac_min_points:
            plane = self._measure(frame, pts, self.n_appx)
            if plane is not None:
                mask, inliers = self._mask(flat, valid, slope, *plane, shape)
                if inliers >= cfg.min_inlier_fraction * n_valid and self._accept(*plane):
                    return self._result(plane, mask, inliers, measured=True)

        plane = self._fallback_plane()
        if self._filter is None:  # a guess explains no pixels
            return self._result(plane, np.zeros(shape, bool), 0, measured=False)
        mask, inliers = self._mask(flat, valid, slope, *plane, shape)
        return self._result(plane, mask, inliers, measured=False)

    def measure_afresh(
        self, frame: Frame, points: np.ndarray
    ) -> tuple[np.ndarray, float, int] | None:
        """(normal, height, inlier count) of the ground as a first frame finds it: N_appx the
        camera's up axis and no filter to prefer a plane consistent with it (the lowest large
        plane wins, module doc 3); None when there is none. The filter and the random stream
        of :meth:`estimate` are left as they were (a separate stream, seeded alike), so a
        frame measured afresh changes nothing unless its caller acts on the result."""
        pts, flat, valid = _grid(points)
        if int(np.count_nonzero(valid)) < self.cfg.ransac_min_points:
            return None
        saved = self._filter, self._rng
        self._filter, self._rng = None, np.random.default_rng(self.cfg.ransac_seed)
        try:
            plane = self._measure(frame, pts, CAMERA_UP.copy())
        finally:
            self._filter, self._rng = saved
        if plane is None:
            return None
        slope = self._slope(flat[:, 2], valid)
        _, inliers = self._mask(flat, valid, slope, *plane, pts.shape[:2])
        return plane[0], plane[1], inliers

    def jumps(self, normal: np.ndarray, height: float, ground: GroundPlane) -> bool:
        """Is the plane (``normal``, ``height``) further from ``ground`` than a rigid mount
        moves in a frame (``max_jump_height``, ``max_jump_angle``)?"""
        return self._jump(normal, height, ground.normal_camera, ground.height)

    def _jump(
        self, normal: np.ndarray, height: float, other_normal: np.ndarray, other_height: float
    ) -> bool:
        """Two planes further apart than a rigid mount moves in a frame."""
        cos = float(np.asarray(normal, dtype=np.float64) @ other_normal)
        angle = math.acos(max(-1.0, min(1.0, cos)))
        return abs(height - other_height) > self.cfg.max_jump_height or (
            angle > self.cfg.max_jump_angle
        )

    def _result(
        self, plane: tuple[np.ndarray, float], mask: np.ndarray, inliers: int, measured: bool
    ) -> GroundPlane:
        return GroundPlane(
            normal_camera=np.array(plane[0], dtype=np.float64),
            height=float(plane[1]),
            mask=mask,
            stride=self.stride,
            measured=measured,
            inlier_count=inliers,
        )

    # ------------------------------------------------------------------ measurement parts

    def _sigma(self, z: np.ndarray) -> np.ndarray:
        """Depth noise sigma(z) of the sensor model, metres."""
        cfg = self.cfg
        return cfg.depth_noise_base + cfg.depth_noise_quadratic * (z - cfg.depth_noise_offset) ** 2

    def _slope(self, z: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """k sigma(z) / z per pixel (0 where invalid): the tolerance is base + height * slope.

        A depth error e along the ray of a ground point moves it by e * h / z off the plane.
        """
        cfg = self.cfg
        zc = np.maximum(z, np.float32(1e-3))
        sigma = zc - np.float32(cfg.depth_noise_offset)
        sigma *= sigma
        sigma *= np.float32(cfg.depth_noise_quadratic)
        sigma += np.float32(cfg.depth_noise_base)
        sigma *= np.float32(cfg.inlier_sigmas)
        sigma /= zc
        sigma *= valid
        return sigma

    def _coarse(self, frame: Frame, pts: np.ndarray) -> np.ndarray:
        """(hc, wc, 3) points on the grid of the normals (normal_stride)."""
        ns = max(1, int(self.cfg.normal_stride))
        if ns % self.stride == 0:
            step = ns // self.stride
            return np.ascontiguousarray(pts[::step, ::step])
        return backproject(frame.depth, frame.camera, ns)

    def _measure(
        self, frame: Frame, pts: np.ndarray, n_appx: np.ndarray
    ) -> tuple[np.ndarray, float] | None:
        """Normals, candidates, RANSAC and least squares on the coarse grid; None on failure."""
        cfg = self.cfg
        coarse = self._coarse(frame, pts)
        normals, ok = integral_normals(
            coarse, cfg.normal_window, cfg.normal_min_valid, cfg.normal_depth_jump
        )
        cos_max = math.cos(cfg.normal_angle_max)
        ok &= normals @ n_appx.astype(np.float32) >= np.float32(cos_max)
        flat = coarse.reshape(-1, 3)
        idx = np.flatnonzero(ok)
        cand = flat.take(idx, axis=0)
        cand_n = normals.reshape(-1, 3).take(idx, axis=0)
        if len(cand) < cfg.ransac_min_points:
            return None
        hyp = self._ransac(cand, n_appx)
        if hyp is None:
            return None
        normal, height = hyp
        # Least squares on the inliers among the candidates whose normal agrees with the
        # plane's: the foot of a wall or a box (normals blended with the floor's) cannot
        # pull the plane.
        valid = np.ones(len(cand), bool)
        slope = self._slope(cand[:, 2], valid)
        sigma = self._sigma(cand[:, 2])
        cos_refine = np.float32(math.cos(cfg.refine_normal_angle))
        for _ in range(max(1, cfg.refine_iterations)):
            inl = self._inliers(cand, valid, slope, normal, height, cfg.refine_slack)
            inl &= cand_n @ normal.astype(np.float32) >= cos_refine
            sel = np.flatnonzero(inl)
            if sel.size < cfg.ransac_min_points:
                return None
            if sel.size > cfg.refine_max_points:  # an even subsample is as good, and faster
                sel = sel[:: -(-sel.size // cfg.refine_max_points)]
            normal, height = fit_plane(cand.take(sel, axis=0), sigma.take(sel))
            if normal @ n_appx < cos_max or height < cfg.min_height:
                return None
        return normal, height

    def _inliers(
        self,
        flat: np.ndarray,
        valid: np.ndarray,
        slope: np.ndarray,
        normal: np.ndarray,
        height: float,
        slack: float = 1.0,
    ) -> np.ndarray:
        """Pixels within ``slack`` inlier tolerances of the plane."""
        dist = np.abs(flat @ normal.astype(np.float32) + np.float32(height))
        tol = slope * np.float32(height * slack)
        tol += np.float32(self.cfg.inlier_distance * slack)
        return (dist <= tol) & valid

    def _ransac(self, cand: np.ndarray, n_appx: np.ndarray) -> tuple[np.ndarray, float] | None:
        """Sequential vectorised RANSAC on the candidates; the plane chosen per the module doc.

        Round k fits the best-supported plane to the candidates the planes of rounds < k do
        not explain (up to ``ransac_planes`` rounds), so a floor that holds only a small
        share of the candidates next to a large table top is still found.
        """
        cfg = self.cfg
        rng = self._rng
        m = len(cand)
        if m > cfg.ransac_points:
            sample = cand.take(rng.choice(m, cfg.ransac_points, replace=False), axis=0)
        else:
            sample = cand
        sample = np.ascontiguousarray(sample, dtype=np.float32)
        slope = self._slope(sample[:, 2], sample[:, 2] > 0)
        min_support = max(cfg.ransac_min_points, cfg.lower_plane_ratio * len(sample))
        planes: list[tuple[np.ndarray, float, int]] = []
        rest = np.arange(len(sample))
        for _ in range(max(1, cfg.ransac_planes)):
            if rest.size < (min_support if planes else cfg.ransac_min_points):
                break
            found = self._best_plane(sample[rest], slope[rest], n_appx)
            if found is None:
                break
            normal, height, inl = found
            planes.append((normal, height, int(inl.sum())))
            rest = rest[~inl]
        if not planes:
            return None

        if self._filter is not None:
            f = self._filter
            gate_h = cfg.hypothesis_gate * cfg.max_jump_height
            gate_a = math.cos(min(math.pi, cfg.hypothesis_gate * cfg.max_jump_angle))
            consistent = [
                p
                for p in planes
                if abs(p[1] - f.height) <= gate_h
                and p[0] @ f.normal >= gate_a
                and p[2] >= min_support
            ]
            if consistent:
                best = max(consistent, key=lambda p: p[2])
                # A clearly lower plane with at least as much support is still returned:
                # the filter rejects it as a jump, but if it persists the filter restarts
                # on it (a filter that started on a table top recovers the floor).
                lower = [
                    p for p in planes if p[2] >= best[2] and p[1] > best[1] + cfg.lower_plane_margin
                ]
                if lower:
                    best = max(lower, key=lambda p: p[1])
                return best[0], best[1]

        # The ground is the lowest large plane: a plane clearly below the best-supported
        # one, with enough support of its own, wins.
        chosen = planes[0]
        lower = [
            p
            for p in planes[1:]
            if p[2] >= min_support and p[1] > chosen[1] + cfg.lower_plane_margin
        ]
        if lower:
            chosen = max(lower, key=lambda p: p[1])
        return chosen[0], chosen[1]

    def _best_plane(
        self, sample: np.ndarray, slope: np.ndarray, n_appx: np.ndarray
    ) -> tuple[np.ndarray, float, np.ndarray] | None:
        """Best of ``ransac_iterations`` 3-point planes: (normal, height, inlier flags)."""
        cfg = self.cfg
        m = len(sample)
        idx = self._rng.integers(0, m, (cfg.ransac_iterations, 3))
        p0 = sample[idx[:, 0]].astype(np.float64)
        a = sample[idx[:, 1]] - p0
        b = sample[idx[:, 2]] - p0
        nrm = np.cross(a, b)
        length = np.linalg.norm(nrm, axis=1)
        span = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
        good = length > _MIN_SINE * np.maximum(span, 1e-12)  # not (nearly) collinear
        nrm /= np.maximum(length, 1e-12)[:, None]
        nrm[nrm @ n_appx < 0] *= -1.0
        hgt = -np.einsum("ij,ij->i", nrm, p0)
        good &= (nrm @ n_appx >= math.cos(cfg.normal_angle_max)) & (hgt >= cfg.min_height)
        if not good.any():
            return None
        nrm, hgt = nrm[good], hgt[good]
        h32 = hgt.astype(np.float32)
        dist = sample @ nrm.T.astype(np.float32)  # (m, H) point-to-plane distances
        dist += h32
        np.abs(dist, out=dist)
        tol = slope[:, None] * h32
        tol += np.float32(cfg.inlier_distance)
        inl = dist <= tol
        best = int(np.argmax(np.count_nonzero(inl, axis=0)))
        return nrm[best], float(hgt[best]), inl[:, best]

    def _accept(self, normal: np.ndarray, height: float) -> bool:
        """Filter update with jump rejection; True if the measurement is accepted."""
        cfg = self.cfg
        pitch = math.asin(max(-1.0, min(1.0, -float(normal[2]))))
        roll = math.atan2(float(normal[0]), -float(normal[1]))
        f = self._filter
        if f is None:
            self._filter = _Filter(height, pitch, roll)
            self._rejected = []
            return True
        if self._jump(normal, height, f.normal, f.height):
            # A rigid mount does not jump: reject, unless the jump persists consistently.
            if self._rejected:
                h0, n0 = self._rejected[-1]
                if self._jump(normal, height, n0, h0):
                    self._rejected = []
            self._rejected.append((height, normal))
            if len(self._rejected) < cfg.reinit_after:
                return False
            self._filter = _Filter(height, pitch, roll)
            self._rejected = []
            return True
        self._rejected = []
        gain = max(cfg.filter_gain, 1.0 / (f.count + 1))
        f.height += gain * (height - f.height)
        f.pitch += gain * (pitch - f.pitch)
        f.roll += gain * math.remainder(roll - f.roll, 2.0 * math.pi)
        f.count += 1
        return True

    # ---------------------------------------------------------------------------- mask

    def _mask(
        self,
        flat: np.ndarray,
        valid: np.ndarray,
        slope: np.ndarray,
        normal: np.ndarray,
        height: float,
        shape: tuple[int, int],
    ) -> tuple[np.ndarray, int]:
        """Ground mask on the working grid, and the count of its pixel-wise inliers.

        Near-plane pixels (within ``close_slack`` tolerances) whose residual averaged over
        their near-plane neighbours (``mask_window`` box) is within the ``mask_sigmas``
        tolerance, closed by ``close_kernel``; the close may add only near-plane pixels, so
        it fills noise holes but does not swallow the bottoms of thin clutter.
        """
        cfg = self.cfg
        resid = flat @ normal.astype(np.float32)
        resid += np.float32(height)
        absr = np.abs(resid)
        tol = slope * np.float32(height)
        count = int(np.count_nonzero((absr <= tol + np.float32(cfg.inlier_distance)) & valid))
        if count == 0:
            return np.zeros(shape, bool), 0
        slack = np.float32(cfg.close_slack)
        loose = absr <= tol * slack + np.float32(cfg.inlier_distance) * slack
        loose &= valid
        # Residuals averaged over near-plane neighbours: less noise, and a surface rising
        # from the floor (a wall's or a box's bottom) has a mean residual that grows at once.
        resid *= loose
        loose2 = loose.reshape(shape)
        box = (int(cfg.mask_window), int(cfg.mask_window))
        border = cv2.BORDER_CONSTANT
        rsum = cv2.boxFilter(resid.reshape(shape), -1, box, normalize=False, borderType=border)
        lsum = cv2.boxFilter(
            loose2.view(np.uint8), cv2.CV_32F, box, normalize=False, borderType=border
        )
        tol *= np.float32(cfg.mask_sigmas / cfg.inlier_sigmas)
        tol += np.float32(cfg.inlier_distance)
        strict = np.abs(rsum) <= tol.reshape(shape) * lsum
        strict &= loose2
        closed = cv2.morphologyEx(strict.view(np.uint8), cv2.MORPH_CLOSE, self._close_kernel)
        return closed.view(bool) & loose2, count

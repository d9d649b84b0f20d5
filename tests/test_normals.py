"""Integral-image normals (Holz et al. 2011) on analytic planes."""

from __future__ import annotations

import numpy as np
from ground_scene import CAMERA

from psmscene.camera import backproject, pixel_rays
from psmscene.normals import integral_normals

STRIDE = 4


def plane_depth(normal: np.ndarray, height: float) -> np.ndarray:
    """Depth image of the plane n . p + h = 0 (0 where the ray misses it)."""
    rx, ry = pixel_rays(CAMERA, 1)
    dot = normal[0] * rx + normal[1] * ry + normal[2]
    with np.errstate(divide="ignore"):
        z = np.where(dot < 0, -height / dot, 0.0)
    return z.astype(np.float32)


def unit(v: list[float]) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64)
    return a / np.linalg.norm(a)


def max_angle_deg(normals: np.ndarray, truth: np.ndarray) -> float:
    cos = np.clip(normals @ truth.astype(np.float32), -1.0, 1.0)
    return float(np.degrees(np.arccos(cos.min())))


def test_plane_normals_are_exact_and_face_the_camera() -> None:
    for n in (unit([0.05, -0.96, -0.26]), unit([0.3, 0.1, -0.95]), unit([-0.7, 0.0, -0.7])):
        pts = backproject(plane_depth(n, 1.0), CAMERA, STRIDE)
        normals, ok = integral_normals(pts, 2)
        seen = pts[..., 2] > 0
        assert ok.sum() > 0.8 * seen.sum()
        assert max_angle_deg(normals[ok], n) < 0.05
        assert np.all(np.einsum("ij,ij->i", normals[ok], pts[ok]) < 0)


def test_invalid_depth_does_not_poison_neighbours() -> None:
    n = unit([0.05, -0.96, -0.26])
    depth = plane_depth(n, 0.8)
    rng = np.random.default_rng(0)
    depth[rng.random(depth.shape) < 0.3] = 0.0  # 30 % dropouts
    depth[200:260, 300:360] = 0.0  # and a hole
    pts = backproject(depth, CAMERA, STRIDE)
    normals, ok = integral_normals(pts, 2)
    assert ok.sum() > 0.4 * ok.size
    assert max_angle_deg(normals[ok], n) < 0.05
    assert not ok[pts[..., 2] <= 0].any()


def test_no_fake_normals_at_a_depth_discontinuity() -> None:
    """Two frontal planes at 1.5 m and 3 m: no normal bridges the step between them."""
    depth = np.full((480, 640), 1.5, np.float32)
    depth[:, 320:] = 3.0
    pts = backproject(depth, CAMERA, STRIDE)
    normals, ok = integral_normals(pts, 2, depth_jump=0.1)
    assert ok.sum() > 0.6 * ok.size
    assert max_angle_deg(normals[ok], np.array([0.0, 0.0, -1.0])) < 0.05
    assert not ok[:, 80 - 4 : 80 + 4].any()  # the step sits between coarse columns 79 and 80


def test_noisy_ground_normals_stay_near_the_truth() -> None:
    n = unit([0.03, -0.96, -0.26])
    depth = plane_depth(n, 0.8)
    depth[depth > 6.0] = 0.0
    rng = np.random.default_rng(1)
    depth += (rng.standard_normal(depth.shape) * (0.0012 + 0.0019 * (depth - 0.4) ** 2)) * (
        depth > 0
    )
    pts = backproject(depth.astype(np.float32), CAMERA, STRIDE)
    normals, ok = integral_normals(pts, 2)
    cos = normals[ok] @ n.astype(np.float32)
    assert ok.sum() > 0.5 * ok.size
    assert np.mean(cos > np.cos(np.radians(30.0))) > 0.95  # candidates for phi_ground

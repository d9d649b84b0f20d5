"""Back-projection and projection with pinhole intrinsics (camera frame: x right, y down, z forward)."""

from __future__ import annotations

import numpy as np

from psmscene.frames import CameraIntrinsics


def pixel_rays(camera: CameraIntrinsics, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Normalised ray coordinates ((x - cx) / fx, (y - cy) / fy) of the working grid.

    Returns two float32 arrays of shape (h, w) for the pixels (0, 0), (0, stride), ...
    """
    cols = np.arange(0, camera.width, stride, dtype=np.float32)
    rows = np.arange(0, camera.height, stride, dtype=np.float32)
    rx = (cols - np.float32(camera.cx)) / np.float32(camera.fx)
    ry = (rows - np.float32(camera.cy)) / np.float32(camera.fy)
    return np.broadcast_to(rx[None, :], (rows.size, cols.size)), np.broadcast_to(
        ry[:, None], (rows.size, cols.size)
    )


_RAY_CACHE: dict[tuple[CameraIntrinsics, int], tuple[np.ndarray, np.ndarray]] = {}


def cached_pixel_rays(camera: CameraIntrinsics, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """:func:`pixel_rays`, computed once per (camera, stride)."""
    key = (camera, stride)
    rays = _RAY_CACHE.get(key)
    if rays is None:
        rays = pixel_rays(camera, stride)
        if len(_RAY_CACHE) > 16:
            _RAY_CACHE.clear()
        _RAY_CACHE[key] = rays
    return rays


def backproject(depth: np.ndarray, camera: CameraIntrinsics, stride: int = 1) -> np.ndarray:
    """(h, w, 3) float32 camera-frame points of the working grid; invalid pixels are (0, 0, 0)."""
    z = depth[::stride, ::stride]
    rx, ry = cached_pixel_rays(camera, stride)
    out = np.empty((*z.shape, 3), dtype=np.float32)
    np.multiply(rx, z, out=out[..., 0])
    np.multiply(ry, z, out=out[..., 1])
    out[..., 2] = z
    return out


def project(points: np.ndarray, camera: CameraIntrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (u, v) of (N, 3) camera-frame points with z > 0."""
    pts = np.asarray(points)
    z = pts[..., 2]
    return camera.fx * pts[..., 0] / z + camera.cx, camera.fy * pts[..., 1] / z + camera.cy


def grid_points(points: np.ndarray, mask: np.ndarray, step: int = 1) -> np.ndarray:
    """(N, 3) the ``points[::step, ::step][mask[::step, ::step]]`` of an (h, w, 3) grid, in
    row-major order, by one gather of the flat indices (a boolean index of the strided
    view costs three times as much)."""
    sub = np.ascontiguousarray(points[::step, ::step]).reshape(-1, points.shape[-1])
    return sub.take(np.flatnonzero(mask[::step, ::step]), axis=0)

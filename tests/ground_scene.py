"""Analytic depth images for the ground tests and benchmark: ray casting a floor, boxes, walls.

The scene is built in the local frame of frames.GroundPlane (z up, x forward, origin on the
floor under the camera): the camera at height h, its up normal from pitch and roll.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from psmscene.camera import pixel_rays
from psmscene.frames import CameraIntrinsics, Frame

CAMERA = CameraIntrinsics(640, 480, 589.0, 589.0, 319.5, 239.5)
FLOOR, BOX, WALL = 1, 2, 3


@dataclass
class Scene:
    height: float = 0.8
    pitch: float = np.deg2rad(15.0)
    roll: float = np.deg2rad(2.0)
    # boxes (x0, x1, y0, y1, top) in the local frame, standing on the floor
    boxes: list[tuple[float, float, float, float, float]] = field(default_factory=list)
    wall_x: float | None = 4.0  # a wall facing the camera at local x = wall_x
    floor: bool = True
    max_range: float = 8.0

    @property
    def local_from_camera(self) -> np.ndarray:
        """3x3 rotation whose columns are the camera axes in the local frame.

        Built from the physical motion, independently of frames.GroundPlane: level camera
        (right = -y, down = -z, forward = +x), tilted down by ``pitch`` about its x axis,
        then rolled by ``roll`` about its optical axis, positive lifting its right side.
        """
        sp, cp = np.sin(self.pitch), np.cos(self.pitch)
        right = np.array([0.0, -1.0, 0.0])
        down = np.array([-sp, 0.0, -cp])
        forward = np.array([cp, 0.0, -sp])
        sr, cr = np.sin(self.roll), np.cos(self.roll)
        return np.stack([cr * right - sr * down, sr * right + cr * down, forward], axis=1)

    @property
    def normal(self) -> np.ndarray:
        """The true up normal in camera coordinates."""
        return self.local_from_camera.T @ np.array([0.0, 0.0, 1.0])


def render(scene: Scene, camera: CameraIntrinsics = CAMERA) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free (depth, label) images: depth float32 metres, label FLOOR/BOX/WALL or 0."""
    rot = scene.local_from_camera
    rx, ry = pixel_rays(camera, 1)
    d_cam = np.stack([rx, ry, np.ones_like(rx)], axis=-1).astype(np.float64)
    d = d_cam @ rot.T  # ray directions in the local frame, scaled so that t = camera depth
    o = np.array([0.0, 0.0, scene.height])
    best = np.full(rx.shape, np.inf)
    label = np.zeros(rx.shape, np.uint8)
    with np.errstate(divide="ignore", invalid="ignore"):
        if scene.floor:
            t = np.where(d[..., 2] < 0, -o[2] / d[..., 2], np.inf)
            hit = t < best
            best[hit], label[hit] = t[hit], FLOOR
        if scene.wall_x is not None:
            t = np.where(d[..., 0] > 0, scene.wall_x / d[..., 0], np.inf)
            hit = (t < best) & (o[2] + t * d[..., 2] >= 0)
            best[hit], label[hit] = t[hit], WALL
        for x0, x1, y0, y1, top in scene.boxes:
            lo = np.array([x0, y0, 0.0])
            hi = np.array([x1, y1, top])
            t1 = (lo - o) / d
            t2 = (hi - o) / d
            tmin = np.nanmax(np.minimum(t1, t2), axis=-1)
            tmax = np.nanmin(np.maximum(t1, t2), axis=-1)
            t = np.where((tmax >= tmin) & (tmin > 0), tmin, np.inf)
            hit = t < best
            best[hit], label[hit] = t[hit], BOX
    far = best > scene.max_range
    best[far] = 0.0
    label[far] = 0
    return best.astype(np.float32), label


def noisy(depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Kinect-like axial noise sigma(z) = 0.0012 + 0.0019 (z - 0.4)^2 on valid depths."""
    sigma = 0.0012 + 0.0019 * (depth - 0.4) ** 2
    out = depth + rng.standard_normal(depth.shape).astype(np.float32) * sigma.astype(np.float32)
    out[depth <= 0] = 0.0
    return out.astype(np.float32)


def make_frame(depth: np.ndarray, index: int = 0, camera: CameraIntrinsics = CAMERA) -> Frame:
    rgb = np.zeros((camera.height, camera.width, 3), np.uint8)
    return Frame(index, f"{index:06d}", index / 30.0, rgb, depth, camera)


CLUTTER_BOXES = [
    (1.6, 2.0, 0.3, 0.8, 0.5),  # box left of centre
    (2.2, 2.5, -0.9, -0.5, 0.3),  # small box on the right
    (1.2, 1.25, -0.2, -0.15, 0.45),  # a thin leg
]

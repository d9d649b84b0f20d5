"""A tiny pinhole RGB-D renderer for the pose tests: a textured floor and textured walls.

Not a test module (no ``test_`` prefix): tests/test_pose.py and tests/test_icp.py import it.
The texture is value noise fixed in world coordinates, so KLT can track it across frames.
Robot poses are (x, y, theta) of the local frame in the world; the camera sits ``height``
above the floor, pitched down by ``pitch`` (no roll unless asked), as in DESIGN.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from psmscene.frames import CameraIntrinsics, Frame, GroundPlane
from psmscene.geometry import Pose2

CAM = CameraIntrinsics(640, 480, 525.0, 525.0, 319.5, 239.5, 5000.0)


@dataclass
class Plane:
    """A textured plane {p : n . p = d}; ``axes`` are two in-plane unit vectors (texture u, v)."""

    normal: np.ndarray
    d: float
    axes: tuple[np.ndarray, np.ndarray]
    is_ground: bool = False
    texture: np.ndarray = field(default_factory=lambda: np.zeros((1, 1)))
    cell: float = 0.04  # metres per texture cell


def _value_noise(rng: np.random.Generator, size: int = 256) -> np.ndarray:
    return rng.uniform(0.0, 255.0, (size, size)).astype(np.float32)


def default_scene(seed: int = 0, walls: bool = True) -> list[Plane]:
    """Floor z = 0, a front wall x = 3.5 and a left wall y = 1.6 (world frame, z up)."""
    rng = np.random.default_rng(seed)
    ex, ey, ez = np.eye(3)
    planes = [Plane(ez, 0.0, (ex, ey), True, _value_noise(rng))]
    if walls:
        planes.append(Plane(ex, 3.5, (ey, ez), False, _value_noise(rng)))
        planes.append(Plane(ey, 1.6, (ex, ez), False, _value_noise(rng)))
    return planes


def camera_rotation(theta: float, pitch: float, roll: float = 0.0) -> np.ndarray:
    """world_from_camera rotation: camera (x right, y down, z forward), pitched down, yawed."""
    r0 = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # columns: cam axes
    cr, sr = math.cos(roll), math.sin(roll)
    r_roll = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])  # about forward (x)
    cp, sp = math.cos(pitch), math.sin(pitch)
    r_pitch = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    ct, st = math.cos(theta), math.sin(theta)
    r_yaw = np.array([[ct, -st, 0.0], [st, ct, 0.0], [0.0, 0.0, 1.0]])
    return r_yaw @ r_pitch @ r_roll @ r0


def _bilinear(tex: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    n = tex.shape[0]
    u0 = np.floor(u)
    v0 = np.floor(v)
    fu = u - u0
    fv = v - v0
    i0 = u0.astype(np.int64) % n
    j0 = v0.astype(np.int64) % n
    i1 = (i0 + 1) % n
    j1 = (j0 + 1) % n
    return (
        tex[j0, i0] * (1 - fu) * (1 - fv)
        + tex[j0, i1] * fu * (1 - fv)
        + tex[j1, i0] * (1 - fu) * fv
        + tex[j1, i1] * fu * fv
    )


def render(
    planes: list[Plane],
    pose: Pose2,
    height: float = 0.8,
    pitch: float = math.radians(15.0),
    roll: float = 0.0,
    camera: CameraIntrinsics = CAM,
    index: int = 0,
    noise: np.random.Generator | None = None,
) -> tuple[Frame, np.ndarray, np.ndarray]:
    """Render one frame; returns (frame, ground label image (H, W) bool, world_from_camera).

    With ``noise``, depth gets Kinect-like noise (sigma = 1.2 mm + 1.9 mm (z - 0.4)^2 per m^2,
    then 1 mm quantisation) and the image Gaussian noise of 3 grey levels.
    """
    r = camera_rotation(pose.theta, pitch, roll)
    centre = np.array([pose.x, pose.y, height])
    cols, rows = np.meshgrid(np.arange(camera.width), np.arange(camera.height))
    rays_cam = np.stack(
        [(cols - camera.cx) / camera.fx, (rows - camera.cy) / camera.fy, np.ones(cols.shape)],
        axis=-1,
    )
    rays = rays_cam @ r.T  # world directions, camera z component = 1
    best_t = np.full(cols.shape, np.inf)
    grey = np.zeros(cols.shape)
    ground = np.zeros(cols.shape, bool)
    for plane in planes:
        denom = rays @ plane.normal
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (plane.d - centre @ plane.normal) / denom
        hit = (t > 0.05) & (t < best_t) & np.isfinite(t)
        if not hit.any():
            continue
        pts = centre + t[hit][:, None] * rays[hit]
        u = pts @ plane.axes[0] / plane.cell
        v = pts @ plane.axes[1] / plane.cell
        value = 0.6 * _bilinear(plane.texture, u, v) + 0.4 * _bilinear(
            plane.texture[::-1], u / 4.0, v / 4.0
        )
        best_t[hit] = t[hit]
        grey[hit] = value
        ground[hit] = plane.is_ground
    depth = np.where(np.isfinite(best_t), best_t, 0.0).astype(np.float32)  # ray z = 1
    if noise is not None:
        sigma = 0.0012 + 0.0019 * (depth - 0.4) ** 2
        noisy = depth + sigma * noise.standard_normal(depth.shape)
        depth = np.where(depth > 0, np.round(noisy * 1000.0) / 1000.0, 0.0).astype(np.float32)
        grey = grey + 3.0 * noise.standard_normal(grey.shape)
    grey8 = np.clip(np.rint(grey), 0, 255).astype(np.uint8)
    frame = Frame(
        index, f"{index:06d}", 0.1 * index, np.repeat(grey8[..., None], 3, 2), depth, camera
    )
    world_from_camera = np.eye(4)
    world_from_camera[:3, :3] = r
    world_from_camera[:3, 3] = centre
    return frame, ground, world_from_camera


def true_ground(
    ground_full: np.ndarray,
    pitch: float = math.radians(15.0),
    roll: float = 0.0,
    height: float = 0.8,
    stride: int = 2,
    measured: bool = True,
) -> GroundPlane:
    """The exact GroundPlane of a rendered frame (normal = world up in camera coordinates)."""
    r = camera_rotation(0.0, pitch, roll)
    normal = r.T @ np.array([0.0, 0.0, 1.0])
    mask = ground_full[::stride, ::stride].copy()
    return GroundPlane(normal, height, mask, stride, measured, int(mask.sum()))

"""The multi-plane RANSAC baseline (benchmarks/baseline_ransac.py) on analytic frames.

A 160x120 camera 0.8 m above a floor, pitched 10 deg down, facing a wall 2.5 m ahead at
an angle; depth is the exact ray-plane intersection (plus 1 mm noise). The baseline must
label the floor 1 and the wall one id 100 + k, each with > 95 % of its pixels right.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("open3d")

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from baseline_ransac import BaselineParams, label_frame

from psmscene.camera import pixel_rays
from psmscene.frames import CLUTTER, GROUND, WALL_BASE, CameraIntrinsics

CAMERA = CameraIntrinsics(160, 120, 147.25, 147.25, 79.5, 59.5)
PITCH = math.radians(10.0)
HEIGHT = 0.8
# camera frame: x right, y down, z forward; the up direction tilted by the pitch
UP = np.array([0.0, -math.cos(PITCH), -math.sin(PITCH)])
YAW = math.radians(25.0)  # the wall is turned 25 deg about the up axis


def _wall_normal() -> np.ndarray:
    """A horizontal unit normal pointing back at the camera, rotated by YAW about UP."""
    forward = np.array([0.0, 0.0, 1.0]) - (np.array([0.0, 0.0, 1.0]) @ UP) * UP
    forward /= np.linalg.norm(forward)
    side = np.cross(UP, forward)
    return -(math.cos(YAW) * forward + math.sin(YAW) * side)


def render(
    box: bool = False, rng: np.random.Generator | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(depth metres, truth label: 1 floor, 100 wall, 2 box) of the analytic frame."""
    rx, ry = pixel_rays(CAMERA)
    rays = np.stack([rx, ry, np.ones_like(rx)], axis=-1).astype(np.float64)
    planes = [(UP, HEIGHT, GROUND), (_wall_normal(), 2.5, WALL_BASE)]
    depth = np.full(rx.shape, np.inf)
    label = np.zeros(rx.shape, np.uint16)
    for n, d, lab in planes:
        with np.errstate(divide="ignore"):
            t = -d / (rays @ n)
        closer = (t > 0) & (t < depth)
        depth[closer] = t[closer]
        label[closer] = lab
    if box:  # a box face at z = 1.4, x in [-0.5, -0.1], from the floor up 0.45 m
        p = rays * 1.4
        h = p @ UP + HEIGHT
        hit = (p[..., 0] > -0.5) & (p[..., 0] < -0.1) & (h > 0) & (h < 0.45) & (depth > 1.4)
        depth[hit] = 1.4
        label[hit] = CLUTTER
    if rng is not None:
        depth = depth + rng.normal(0.0, 0.001, depth.shape)
    return depth.astype(np.float32), label


def test_floor_and_wall_labelled() -> None:
    depth, truth = render(rng=np.random.default_rng(0))
    plane, scene = label_frame(depth, CAMERA, BaselineParams())
    floor = truth == GROUND
    wall = truth == WALL_BASE
    assert np.mean(scene[floor] == GROUND) > 0.95
    wall_ids = scene[wall][scene[wall] >= WALL_BASE]
    assert wall_ids.size, "no wall found"
    k = np.bincount(wall_ids).argmax()
    assert np.mean(scene[wall] == k) > 0.95
    # no clutter here: labels/plane says the same
    assert np.mean(plane[floor] == GROUND) > 0.95
    assert np.mean(plane[wall] == k) > 0.95


def test_box_is_clutter_with_structure_behind() -> None:
    depth, truth = render(box=True, rng=np.random.default_rng(1))
    plane, scene = label_frame(depth, CAMERA, BaselineParams())
    box = truth == CLUTTER
    assert np.mean(scene[box] == CLUTTER) > 0.95
    assert np.mean(scene[truth == GROUND] == GROUND) > 0.95
    # labels/plane: behind the box, the floor or the wall the bare scene shows there
    _, bare = render()
    k = np.bincount(scene[truth == WALL_BASE]).argmax()
    assert k >= WALL_BASE
    expected = np.where(bare == WALL_BASE, k, bare)
    assert np.mean(plane[box] == expected[box]) > 0.95

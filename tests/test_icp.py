"""3-DoF ICP refinement (paper II-B): projective point-to-plane on rendered depth, known motion."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from render_rgbd import Plane, default_scene, render, true_ground

from psmscene.camera import backproject
from psmscene.config import PoseConfig
from psmscene.geometry import Pose2
from psmscene.icp import (
    IcpSettings,
    IcpTarget,
    TrackTerms,
    build_target,
    refine_3dof,
    source_points,
)

SETTINGS = IcpSettings.from_config(PoseConfig(icp_iterations=20))
TRUTH = Pose2(0.05, 0.01, math.radians(2.0))


@lru_cache(maxsize=16)
def _target(pose: Pose2, walls: str = "both", seed: int = -1) -> IcpTarget:
    planes = default_scene(0)
    if walls == "front":
        planes = [p for p in planes if p.is_ground or p.normal[0] == 1.0]
    noise = None if seed < 0 else np.random.default_rng(seed)
    frame, ground_px, _ = render(planes, pose, noise=noise)
    ground = true_ground(ground_px)
    pts = backproject(frame.depth, frame.camera, 2)
    usable = (pts[..., 2] > 0.3) & ~ground.mask
    return build_target(pts, usable, frame.camera.subsampled(2), ground.local_from_camera, SETTINGS)


def _error(est: Pose2, truth: Pose2 = TRUTH) -> tuple[float, float]:
    e = truth.inverse().compose(est)
    return math.hypot(e.x, e.y), abs(math.degrees(e.theta))


def test_target_keeps_walls_and_drops_ground_and_creases() -> None:
    tgt = _target(Pose2())
    assert tgt.count > 2000
    n = tgt.normals[tgt.ok]
    # every kept normal is horizontal (a wall), along x or y of this room
    assert np.all(np.hypot(n[:, 0], n[:, 1]) > 0.99)
    off = np.minimum(np.abs(n[:, 0]), np.abs(n[:, 1]))
    assert np.mean(off < 0.02) > 0.97 and np.all(off < 0.15)
    # no kept point near the room corner (x = 3.5, y = 1.6): the crease is left out
    p = tgt.points[tgt.ok]
    assert np.min(np.hypot(p[:, 0] - 3.5, p[:, 1] - 1.6)) > 0.05


def test_icp_alone_recovers_a_known_motion() -> None:
    src, depth = source_points(_target(TRUTH), 1500)
    res = refine_3dof(src, depth, _target(Pose2()), Pose2(0.02, 0.03, 0.0), SETTINGS)
    dist, ang = _error(res.delta)
    assert res.refined and res.matches > 500
    assert dist < 1e-3 and ang < 0.02, (dist, ang)
    assert res.residual < 1e-3


def test_icp_on_noisy_depth_stays_within_a_few_millimetres() -> None:
    src, depth = source_points(_target(TRUTH, seed=2), 1500)
    res = refine_3dof(src, depth, _target(Pose2(), seed=1), TRUTH, SETTINGS)
    dist, ang = _error(res.delta)
    assert dist < 0.005 and ang < 0.1, (dist, ang)


def test_one_wall_leaves_motion_along_it_at_the_initial_guess() -> None:
    """Facing a single wall (x = 3.5): y is unconstrained and must not be invented."""
    truth = Pose2(0.05, 0.0, 0.0)
    src, depth = source_points(_target(truth, "front"), 1500)
    initial = Pose2(0.0, 0.03, 0.0)  # wrong in x (observable) and y (not observable)
    res = refine_3dof(src, depth, _target(Pose2(), "front"), initial, SETTINGS)
    assert abs(res.delta.x - truth.x) < 2e-3  # corrected towards the wall
    assert abs(res.delta.y - 0.03) < 0.01  # left where it was along the wall


def test_track_terms_fix_the_direction_icp_cannot_see() -> None:
    truth = Pose2(0.05, 0.02, 0.0)
    src, depth = source_points(_target(truth, "front"), 1500)
    rng = np.random.default_rng(0)
    a = rng.uniform([0.5, -1.0], [3.0, 1.0], (30, 2))
    b = truth.apply(a)
    cov = np.tile(np.eye(2) * 0.003**2, (30, 1, 1))
    res = refine_3dof(
        src, depth, _target(Pose2(), "front"), Pose2(), SETTINGS, TrackTerms(a, b, cov, cov)
    )
    dist, ang = _error(res.delta, truth)
    assert dist < 2e-3 and ang < 0.05, (dist, ang)


def test_nothing_to_match_returns_the_initial_guess() -> None:
    empty = build_target(
        np.zeros((240, 320, 3), np.float32),
        np.zeros((240, 320), bool),
        _target(Pose2()).grid_camera.subsampled(1),
        np.eye(4),
        SETTINGS,
    )
    assert empty.count == 0
    guess = Pose2(0.1, 0.2, 0.3)
    res = refine_3dof(np.zeros((10, 3)), np.ones(10), empty, guess, SETTINGS)
    assert res.delta == guess and not res.refined and math.isnan(res.residual)


def test_depth_edge_is_not_a_surface() -> None:
    """A box in front of a wall: no target normal straddles the occlusion boundary."""
    planes = default_scene(0, walls=False)
    ex, ey, ez = np.eye(3)
    planes.append(Plane(ex, 3.5, (ey, ez), False, planes[0].texture))
    frame, ground_px, _ = render(planes, Pose2())
    depth = frame.depth.copy()
    depth[150:300, 250:400] = np.minimum(depth[150:300, 250:400], 1.5)  # a near block
    ground = true_ground(ground_px)
    pts = backproject(depth, frame.camera, 2)
    tgt = build_target(
        pts,
        (pts[..., 2] > 0.3) & ~ground.mask,
        frame.camera.subsampled(2),
        ground.local_from_camera,
        SETTINGS,
    )
    z = tgt.depth[tgt.ok]
    assert np.all((np.abs(z - 1.5) < 0.05) | (z > 3.0))  # on the block or on the wall, not between

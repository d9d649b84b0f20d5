"""The 3-DoF pose tracker (paper II-B) on rendered frames whose motion is known exactly."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest
from render_rgbd import default_scene, render, true_ground

from psmscene.camera import backproject
from psmscene.config import PoseConfig
from psmscene.frames import (
    CameraIntrinsics,
    Frame,
    GroundPlane,
    PoseQuality,
    world_from_camera,
)
from psmscene.geometry import Pose2
from psmscene.pose import (
    PoseTracker,
    fit_rigid_2d,
    ransac_rigid_2d,
    sample_depth,
    tilt_of_fit,
)

PITCH = math.radians(15.0)


def _step_error(truth: Pose2, est: Pose2) -> tuple[float, float]:
    e = truth.inverse().compose(est)
    return math.hypot(e.x, e.y), abs(math.degrees(e.theta))


@lru_cache(maxsize=64)
def _rendered(
    x: float, y: float, theta_deg: float, walls: bool = True, floor: bool = True, seed: int = -1
):
    planes = default_scene(0, walls=walls)
    if not floor:
        planes = [p for p in planes if not p.is_ground]
    noise = None if seed < 0 else np.random.default_rng(seed)
    frame, ground_px, _ = render(planes, Pose2(x, y, math.radians(theta_deg)), noise=noise)
    return frame, ground_px


def _inputs(
    x: float, y: float, theta_deg: float, index: int = 0, **kw
) -> tuple[Frame, GroundPlane, np.ndarray]:
    frame, ground_px = _rendered(x, y, theta_deg, **kw)
    frame = Frame(index, f"{index:06d}", 0.1 * index, frame.rgb, frame.depth, frame.camera)
    ground = true_ground(ground_px)
    return frame, ground, backproject(frame.depth, frame.camera, ground.stride)


# --------------------------------------------------------------------------- 2-D fitting


def test_procrustes_is_exact_on_clean_correspondences() -> None:
    rng = np.random.default_rng(0)
    for _ in range(50):
        truth = Pose2(*rng.uniform(-1, 1, 2), rng.uniform(-math.pi, math.pi))
        src = rng.uniform(-3, 3, (20, 2))
        est = fit_rigid_2d(src, truth.apply(src), rng.uniform(0.5, 2.0, 20))
        assert abs(est.x - truth.x) < 1e-9 and abs(est.y - truth.y) < 1e-9
        assert abs(math.remainder(est.theta - truth.theta, 2 * math.pi)) < 1e-9


def test_ransac_recovers_known_motion_despite_outliers() -> None:
    rng = np.random.default_rng(1)
    for _ in range(30):
        truth = Pose2(rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1))
        n = 200
        src = np.column_stack([rng.uniform(0.5, 4, n), rng.uniform(-2, 2, n), rng.uniform(0, 2, n)])
        dst = truth.apply(src) + rng.normal(0, 0.003, (n, 3))
        bad = rng.random(n) < 0.35  # 35 % gross outliers
        dst[bad] += rng.uniform(-0.5, 0.5, (int(bad.sum()), 3))
        fit = ransac_rigid_2d(src, dst, np.full(n, 0.02), 100, 0.2, rng)
        assert fit is not None
        assert abs(fit.delta.x - truth.x) < 3e-3 and abs(fit.delta.y - truth.y) < 3e-3
        assert abs(fit.delta.theta - truth.theta) < math.radians(0.2)
        far = np.abs(dst - truth.apply(src)).max(axis=1) > 0.1
        assert not (fit.inliers & far).any()  # no gross outlier is kept


def test_ransac_needs_two_points() -> None:
    rng = np.random.default_rng(0)
    assert ransac_rigid_2d(np.zeros((1, 3)), np.zeros((1, 3)), np.ones(1), 10, 0.1, rng) is None


def test_tilt_of_fit_sees_roll_but_not_yaw() -> None:
    rng = np.random.default_rng(2)
    pts = rng.uniform(-2, 2, (50, 3))
    yaw = Pose2(0.1, 0.2, 0.3)
    assert tilt_of_fit(pts, yaw.apply(pts)) < 1e-6
    a = math.radians(4.0)
    roll = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    assert abs(tilt_of_fit(pts, pts @ roll.T) - a) < 1e-6


def test_sample_depth_rejects_holes_and_edges() -> None:
    depth = np.full((20, 20), 2.0, np.float32)
    depth[:, 10:] = 3.0  # an occlusion edge between columns 9 and 10
    depth[5, 5] = 0.0  # a hole
    z = sample_depth(
        depth, np.array([[3.0, 12.0], [9.5, 12.0], [5.2, 5.0], [15.25, 3.0]]), 0.3, 6, 0.03
    )
    assert z[0] == pytest.approx(2.0) and z[3] == pytest.approx(3.0)
    assert np.isnan(z[1]) and np.isnan(z[2])


# --------------------------------------------------------------------------- rendered frames


def test_first_frame_is_identity_and_defines_the_world() -> None:
    tracker = PoseTracker(PoseConfig())
    frame, ground, pts = _inputs(0.0, 0.0, 0.0)
    est = tracker.track(frame, ground, pts)
    assert est.pose == Pose2.identity() and not est.predicted and est.quality == PoseQuality.GOOD
    m = world_from_camera(ground, est.pose)
    assert m[2, 3] == pytest.approx(0.8)  # camera 0.8 m above the world's ground z = 0


def test_a_reset_at_an_origin_starts_the_world_there_and_tracks_on_from_it() -> None:
    """A new view starts where the camera was last known: the first frame after
    ``reset(origin)`` is at ``origin``, and the next one's motion composes onto it."""
    tracker = PoseTracker(PoseConfig())
    tracker.track(*_inputs(0.0, 0.0, 0.0, 0, seed=10))
    origin = Pose2(2.0, -1.0, math.radians(30.0))
    tracker.reset(origin)
    first = tracker.track(*_inputs(0.0, 0.0, 0.0, 1, seed=10))
    assert first.pose == origin and first.quality == PoseQuality.GOOD
    est = tracker.track(*_inputs(0.06, 0.02, 2.0, 2, seed=11))
    dist, ang = _step_error(origin.compose(Pose2(0.06, 0.02, math.radians(2.0))), est.pose)
    assert dist < 0.01 and ang < 0.2, (dist, ang)


@pytest.mark.parametrize(
    "motion",
    [(0.0, 0.0, 3.0), (0.06, 0.02, 2.0), (0.04, -0.03, -2.5)],
    ids=["rotation-in-place", "forward-left", "forward-right"],
)
def test_known_motion_is_recovered(motion: tuple[float, float, float]) -> None:
    tracker = PoseTracker(PoseConfig())
    tracker.track(*_inputs(0.0, 0.0, 0.0, 0, seed=10))
    est = tracker.track(*_inputs(*motion, 1, seed=11))
    truth = Pose2(motion[0], motion[1], math.radians(motion[2]))
    dist, ang = _step_error(truth, est.delta)
    assert dist < 0.01 and ang < 0.2, (dist, ang)
    assert not est.predicted and est.quality == PoseQuality.GOOD
    assert est.inliers >= 50 and est.correspondences >= est.inliers
    assert est.icp_residual < 0.01


def test_short_trajectory_stays_within_a_centimetre() -> None:
    tracker = PoseTracker(PoseConfig())
    worst = 0.0
    for k in range(8):
        truth = Pose2(0.03 * k, 0.005 * k, math.radians(1.5 * k))
        est = tracker.track(*_inputs(truth.x, truth.y, math.degrees(truth.theta), k, seed=20 + k))
        dist, ang = _step_error(truth, est.pose)
        worst = max(worst, dist)
        assert ang < 0.2
    assert worst < 0.01


def test_frame_without_ground_still_tracks() -> None:
    """Walls only, no floor in view: the ground of the mount (measured=False) is used."""
    tracker = PoseTracker(PoseConfig())
    f0, g0, p0 = _inputs(0.0, 0.0, 0.0, 0, floor=False)
    f1, g1, p1 = _inputs(0.05, 0.0, 2.0, 1, floor=False)
    for g in (g0, g1):
        g.measured = False
        assert not g.mask.any()
    tracker.track(f0, g0, p0)
    est = tracker.track(f1, g1, p1)
    dist, ang = _step_error(Pose2(0.05, 0.0, math.radians(2.0)), est.delta)
    assert dist < 0.01 and ang < 0.2 and not est.predicted


def test_frame_without_depth_is_predicted_by_constant_motion() -> None:
    tracker = PoseTracker(PoseConfig())
    tracker.track(*_inputs(0.0, 0.0, 0.0, 0))
    est1 = tracker.track(*_inputs(0.04, 0.0, 1.0, 1))
    frame, ground, _ = _inputs(0.08, 0.0, 2.0, 2)
    blind = Frame(2, "blind", 0.2, frame.rgb, np.zeros_like(frame.depth), frame.camera)
    pts = backproject(blind.depth, blind.camera, 2)
    ground.mask[:] = False
    est2 = tracker.track(blind, ground, pts)
    assert est2.predicted and est2.quality == PoseQuality.LOST
    d = est1.delta.inverse().compose(est2.delta)  # constant motion (paper footnote 2)
    assert abs(d.x) < 1e-9 and abs(d.y) < 1e-9 and abs(d.theta) < 1e-9
    # the next frame with depth is tracked from the last frame that had depth
    est3 = tracker.track(*_inputs(0.12, 0.0, 3.0, 3))
    dist, ang = _step_error(Pose2(0.12, 0.0, math.radians(3.0)), est3.pose)
    assert dist < 0.01 and ang < 0.2 and not est3.predicted


def test_textureless_frame_is_predicted_then_refined_by_icp() -> None:
    """No corners at all: constant motion is the initial guess, ICP on the walls corrects it."""
    tracker = PoseTracker(PoseConfig())
    tracker.track(*_inputs(0.0, 0.0, 0.0, 0))
    tracker.track(*_inputs(0.04, 0.0, 1.0, 1))
    frame, ground, pts = _inputs(0.07, 0.01, 1.5, 2)  # not the constant-motion pose
    flat = Frame(2, "flat", 0.2, np.full_like(frame.rgb, 128), frame.depth, frame.camera)
    est = tracker.track(flat, ground, pts)
    assert est.predicted and est.correspondences == 0 and est.quality == PoseQuality.POOR
    dist, ang = _step_error(Pose2(0.07, 0.01, math.radians(1.5)), est.pose)
    assert dist < 0.01 and ang < 0.2, (dist, ang)


def test_blank_frame_is_lost_without_exception() -> None:
    tracker = PoseTracker(PoseConfig())
    tracker.track(*_inputs(0.0, 0.0, 0.0, 0))
    frame, ground, _ = _inputs(0.0, 0.0, 0.0, 0)
    blank = Frame(
        1, "blank", 0.1, np.zeros_like(frame.rgb), np.zeros_like(frame.depth), frame.camera
    )
    ground.mask[:] = False
    est = tracker.track(blank, ground, backproject(blank.depth, blank.camera, 2))
    assert est.predicted and est.quality == PoseQuality.LOST and np.isnan(est.icp_residual)


def test_roll_and_pitch_the_ground_does_not_explain_make_tracking_poor() -> None:
    """A hand-held tilt the ground plane does not follow breaks the 3-DoF model: poor."""
    planes = default_scene(0)
    f0, gpx0, _ = render(planes, Pose2(), pitch=PITCH)
    f1, _, _ = render(
        planes,
        Pose2(0.0, 0.0, math.radians(1.0)),
        pitch=PITCH + math.radians(4),
        roll=math.radians(3),
    )
    ground = true_ground(gpx0, measured=False)  # the filtered, unchanged plane
    tracker = PoseTracker(PoseConfig())
    tracker.track(f0, ground, backproject(f0.depth, f0.camera, 2))
    f1 = Frame(1, "1", 0.1, f1.rgb, f1.depth, f1.camera)
    est = tracker.track(f1, ground, backproject(f1.depth, f1.camera, 2))
    assert est.quality in (PoseQuality.POOR, PoseQuality.LOST)


def test_changed_camera_does_not_raise() -> None:
    tracker = PoseTracker(PoseConfig())
    tracker.track(*_inputs(0.0, 0.0, 0.0, 0))
    frame, ground, _ = _inputs(0.0, 0.0, 0.0, 1)
    cam = CameraIntrinsics(320, 240, 262.5, 262.5, 159.75, 119.75)
    small = Frame(1, "s", 0.1, frame.rgb[::2, ::2].copy(), frame.depth[::2, ::2].copy(), cam)
    g = GroundPlane(ground.normal_camera, 0.8, ground.mask[::2, ::2].copy(), 2)
    est = tracker.track(small, g, backproject(small.depth, cam, 2))
    assert est.predicted and est.quality == PoseQuality.LOST


def test_random_input_never_raises() -> None:
    """Noise images, random depth holes and grounds, odd timestamps: always an estimate."""
    rng = np.random.default_rng(3)
    cam = CameraIntrinsics(160, 120, 130.0, 130.0, 79.5, 59.5)
    tracker = PoseTracker(PoseConfig())
    for k in range(12):
        rgb = rng.integers(0, 256, (120, 160, 3), dtype=np.uint8)
        depth = rng.uniform(0.2, 9.0, (120, 160)).astype(np.float32)
        depth[rng.random((120, 160)) < rng.uniform(0, 1)] = 0.0
        frame = Frame(k, str(k), float(rng.choice([0.0, 0.1 * k, -1.0])), rgb, depth, cam)
        pts = backproject(depth, cam, 2)
        normal = rng.normal(size=3)
        normal /= np.linalg.norm(normal)
        ground = GroundPlane(normal, float(rng.uniform(0.1, 2)), rng.random((60, 80)) < 0.3, 2)
        est = tracker.track(frame, ground, pts)
        assert est.quality in tuple(PoseQuality)
        assert all(math.isfinite(v) for v in (est.pose.x, est.pose.y, est.pose.theta))


def test_sample_depth_allows_for_extra_noise_on_the_edge_test() -> None:
    rng = np.random.default_rng(1)
    depth = (2.0 + rng.normal(0.0, 0.05, (40, 40))).astype(np.float32)  # 5 cm noise, flat
    uv = np.array([[10.0 + k, 20.0] for k in range(20)])
    plain = sample_depth(depth, uv, 0.3, 8.0, 0.03)
    allowed = sample_depth(depth, uv, 0.3, 8.0, 0.03, noise=0.05)
    assert np.isnan(plain).mean() > 0.5  # taken for depth edges without the allowance
    assert np.isfinite(allowed).all() and np.abs(allowed - 2.0).max() < 0.2
    depth[:, 20:] = 4.0  # a real edge (2 m) is still one
    assert np.isnan(sample_depth(depth, np.array([[20.0, 20.0]]), 0.3, 8.0, 0.03, 0.05)).all()

"""Ground-plane extraction (paper II-A) on analytic depth images whose truth is known."""

from __future__ import annotations

import math
from dataclasses import replace
from functools import cache

import numpy as np
import pytest
from ground_scene import BOX, CAMERA, CLUTTER_BOXES, FLOOR, Scene, make_frame, noisy, render

from psmscene.camera import backproject
from psmscene.config import GroundConfig
from psmscene.frames import GroundPlane
from psmscene.ground import CAMERA_UP, GroundEstimator, fit_plane, normal_from_pitch_roll

STRIDE = 2
CLUTTERED = Scene(boxes=CLUTTER_BOXES)
POSES = {
    "brief": CLUTTERED,
    "low-steep": replace(
        CLUTTERED, height=0.5, pitch=math.radians(25.0), roll=math.radians(-3.0), wall_x=3.0
    ),
    "high-level": replace(CLUTTERED, height=1.1, pitch=math.radians(5.0), wall_x=6.0),
}
TABLE = Scene(boxes=[(1.2, 3.0, -1.5, 1.5, 0.4)], wall_x=5.0)  # a box top filling the view
FACING_WALL = Scene(wall_x=0.6)  # the wall hides the floor


@cache
def _render(scene_name: str) -> tuple[np.ndarray, np.ndarray]:
    scenes = {**POSES, "table": TABLE, "wall": FACING_WALL}
    return render(scenes[scene_name])


def frame_of(scene_name: str, seed: int, index: int = 0):
    depth, _ = _render(scene_name)
    return make_frame(noisy(depth, np.random.default_rng(seed)), index)


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.acos(min(1.0, float(a @ b) / np.linalg.norm(a) / np.linalg.norm(b))))


def mask_scores(mask: np.ndarray, label: np.ndarray) -> tuple[float, float]:
    truth = label[::STRIDE, ::STRIDE] == FLOOR
    hit = np.count_nonzero(mask & truth)
    return hit / max(1, np.count_nonzero(mask)), hit / np.count_nonzero(truth)


# ---------------------------------------------------------------------- conventions


def test_normal_from_pitch_roll_inverts_groundplane_angles() -> None:
    rng = np.random.default_rng(0)
    for _ in range(200):
        pitch, roll = rng.uniform(-1.2, 1.2), rng.uniform(-1.2, 1.2)
        n = normal_from_pitch_roll(pitch, roll)
        gp = GroundPlane(n, 1.0, np.zeros((1, 1), bool), 1)
        assert np.linalg.norm(n) == pytest.approx(1.0)
        assert gp.pitch == pytest.approx(pitch) and gp.roll == pytest.approx(roll)


def test_sign_conventions_match_a_physically_built_camera() -> None:
    """Pitch > 0 looks down, roll > 0 lifts the camera's right side; local_from_camera maps
    the floor to z = 0, the camera centre to (0, 0, h) and the view direction to +x."""
    scene = Scene(height=0.8, pitch=math.radians(15.0), roll=math.radians(2.0))
    assert np.allclose(scene.normal, normal_from_pitch_roll(scene.pitch, scene.roll))
    gp = GroundPlane(scene.normal, scene.height, np.zeros((1, 1), bool), 1)
    assert math.degrees(gp.pitch) == pytest.approx(15.0)
    assert math.degrees(gp.roll) == pytest.approx(2.0)
    depth, label = render(replace(scene, wall_x=None))
    pts = backproject(depth, CAMERA, 8)[label[::8, ::8] == FLOOR].astype(np.float64)
    local = pts @ gp.rotation.T + np.array([0.0, 0.0, scene.height])
    assert np.abs(local[:, 2]).max() < 1e-4
    assert np.allclose(gp.local_from_camera @ [0, 0, 0, 1], [0, 0, scene.height, 1])
    forward = gp.rotation @ np.array([0.0, 0.0, 1.0])
    assert forward[0] > 0.9 and abs(forward[1]) < 1e-9


def test_fit_plane_is_unbiased_on_a_narrow_noisy_strip() -> None:
    """Depth noise along the rays biases total least squares; the inverse-depth fit is not."""
    n_true = normal_from_pitch_roll(math.radians(15.0), math.radians(2.0))
    rng = np.random.default_rng(1)
    rx, ry = rng.uniform(-0.5, 0.5, 4000), rng.uniform(0.33, 0.38, 4000)  # a thin band
    rays = np.stack([rx, ry, np.ones_like(rx)], axis=1)
    z = -0.8 / (rays @ n_true)
    sigma = 0.0012 + 0.0019 * (z - 0.4) ** 2
    pts = rays * (z + rng.standard_normal(z.size) * sigma)[:, None]
    n, h = fit_plane(pts, sigma)
    assert angle_deg(n, n_true) < 0.05 and h == pytest.approx(0.8, abs=1e-3)


# ------------------------------------------------------------------ single frames


@pytest.mark.parametrize("name", list(POSES))
def test_cluttered_floor_is_recovered(name: str) -> None:
    scene = POSES[name]
    depth, label = _render(name)
    est = GroundEstimator(GroundConfig(), STRIDE)
    frame = frame_of(name, seed=7)
    g = est.estimate(frame, backproject(frame.depth, frame.camera, STRIDE))
    assert g.measured and g.stride == STRIDE and g.mask.shape == (240, 320)
    assert abs(g.height - scene.height) < 0.01
    assert angle_deg(g.normal_camera, scene.normal) < 0.5
    assert abs(math.degrees(g.pitch - scene.pitch)) < 0.5
    assert abs(math.degrees(g.roll - scene.roll)) < 0.5
    precision, recall = mask_scores(g.mask, label)
    assert precision >= 0.99 and recall >= 0.97
    assert g.inlier_count > 0.9 * np.count_nonzero(label[::STRIDE, ::STRIDE] == FLOOR)
    # Nothing in the mask is really more than 2 cm above the floor: box and wall bottoms
    # (and the thin leg) are not swallowed by the close.
    true_pts = backproject(depth, CAMERA, STRIDE)
    above = true_pts @ scene.normal.astype(np.float32) + np.float32(scene.height)
    assert above[g.mask].max() < 0.02
    # Only valid depths can be ground.
    assert not np.any(g.mask & (frame.depth[::STRIDE, ::STRIDE] <= 0))


def test_points_argument_is_optional_and_runs_are_repeatable() -> None:
    frame = frame_of("brief", seed=3)
    a = GroundEstimator(GroundConfig(), STRIDE).estimate(frame)
    b = GroundEstimator(GroundConfig(), STRIDE).estimate(
        frame, backproject(frame.depth, frame.camera, STRIDE)
    )
    assert np.array_equal(a.mask, b.mask) and a.height == b.height


def test_box_top_is_not_taken_as_the_ground() -> None:
    """A 0.4 m box top holds most candidates, the floor only a strip: the lowest plane wins."""
    _, label = _render("table")
    for seed in range(3):
        est = GroundEstimator(replace(GroundConfig(), ransac_seed=seed), STRIDE)
        g = est.estimate(frame_of("table", seed=seed))
        assert g.measured
        assert abs(g.height - TABLE.height) < 0.01
        box = label[::STRIDE, ::STRIDE] == BOX
        assert np.count_nonzero(g.mask & box) < 0.05 * np.count_nonzero(g.mask)


def test_box_top_with_filter_keeps_the_floor() -> None:
    est = GroundEstimator(GroundConfig(), STRIDE)
    for i in range(3):
        est.estimate(frame_of("brief", seed=i, index=i))
    g = est.estimate(frame_of("table", seed=9, index=3))
    assert g.measured and abs(g.height - 0.8) < 0.01


def test_facing_a_wall_falls_back_to_the_filtered_plane() -> None:
    est = GroundEstimator(GroundConfig(), STRIDE)
    first = est.estimate(frame_of("wall", seed=0))
    cfg = GroundConfig()
    assert not first.measured
    assert first.height == cfg.default_height
    assert first.pitch == pytest.approx(cfg.default_pitch) and first.roll == pytest.approx(0.0)
    assert np.allclose(first.normal_camera, CAMERA_UP) and not first.mask.any()

    good = est.estimate(frame_of("brief", seed=1, index=1))
    assert good.measured
    filtered_n, filtered_h = est.filtered
    g = est.estimate(frame_of("wall", seed=2, index=2))
    assert not g.measured
    assert g.height == pytest.approx(filtered_h) and np.allclose(g.normal_camera, filtered_n)
    assert np.count_nonzero(g.mask) < 0.01 * g.mask.size


def test_a_frame_without_depth_returns_the_fallback() -> None:
    est = GroundEstimator(GroundConfig(), STRIDE)
    empty = make_frame(np.zeros((480, 640), np.float32))
    g = est.estimate(empty)
    assert not g.measured and g.mask.shape == (240, 320) and not g.mask.any()
    assert g.inlier_count == 0
    est.estimate(frame_of("brief", seed=0, index=1))
    g = est.estimate(empty)
    assert not g.measured and abs(g.height - 0.8) < 0.01 and not g.mask.any()


# --------------------------------------------------------------------- sequences


def test_one_bad_frame_keeps_the_filter_steady() -> None:
    """A frame whose depth is 12 % too long (a plane 10 cm lower) is rejected as a jump."""
    est = GroundEstimator(GroundConfig(), STRIDE)
    heights, measured = [], []
    for i in range(8):
        frame = frame_of("brief", seed=100 + i, index=i)
        if i == 4:
            frame.depth = frame.depth * np.float32(1.12)
        g = est.estimate(frame)
        heights.append(g.height)
        measured.append(g.measured)
        assert abs(est.filtered[1] - 0.8) < 0.003
    assert measured == [True] * 4 + [False] + [True] * 3
    assert abs(heights[4] - 0.8) < 0.003
    assert angle_deg(est.filtered[0], CLUTTERED.normal) < 0.1


def test_a_lasting_change_restarts_the_filter() -> None:
    """A camera re-mounted 10 cm higher: after reinit_after rejected frames, it is believed."""
    cfg = replace(GroundConfig(), reinit_after=3)
    est = GroundEstimator(cfg, STRIDE)
    for i in range(3):
        assert est.estimate(frame_of("brief", seed=i, index=i)).measured
    measured = []
    for i in range(3, 7):
        frame = frame_of("brief", seed=i, index=i)
        frame.depth = frame.depth * np.float32(1.125)  # same view from 0.9 m
        g = est.estimate(frame)
        measured.append(g.measured)
    assert measured == [False, False, True, True]
    assert abs(g.height - 0.9) < 0.01 and abs(est.filtered[1] - 0.9) < 0.01


def test_reset_forgets_the_filter() -> None:
    est = GroundEstimator(GroundConfig(), STRIDE)
    est.estimate(frame_of("brief", seed=0))
    assert est.filtered is not None
    est.reset()
    assert est.filtered is None and np.allclose(est.n_appx, CAMERA_UP)


def test_a_plane_above_the_camera_is_never_the_ground() -> None:
    """The floor image flipped upside down is a ceiling 0.8 m above: no ground, fallback."""
    est = GroundEstimator(GroundConfig(), STRIDE)
    est.estimate(frame_of("brief", seed=0))
    depth, _ = render(replace(CLUTTERED, boxes=[], wall_x=None, roll=0.0, pitch=0.0))
    ceiling = make_frame(noisy(depth[::-1].copy(), np.random.default_rng(0)), 1)
    g = est.estimate(ceiling)
    assert not g.measured and abs(g.height - 0.8) < 0.01
    fresh = GroundEstimator(GroundConfig(), STRIDE).estimate(ceiling)
    assert not fresh.measured and fresh.height == GroundConfig().default_height


def test_a_filter_started_on_a_table_top_recovers_the_floor() -> None:
    """First view: only a 0.4 m table top. The floor, once seen for reinit_after frames,
    takes over; until then the table plane is kept with measured=False."""
    cfg = replace(GroundConfig(), reinit_after=3)
    est = GroundEstimator(cfg, STRIDE)
    only_table = Scene(boxes=[(0.9, 3.5, -3.0, 3.0, 0.4)], wall_x=5.0)
    depth, _ = render(only_table)
    g = est.estimate(make_frame(noisy(depth, np.random.default_rng(0))))
    assert g.measured and abs(g.height - 0.4) < 0.01
    out = [est.estimate(frame_of("brief", seed=i, index=i)) for i in range(1, 5)]
    assert [g.measured for g in out] == [False, False, True, True]
    assert abs(out[-1].height - 0.8) < 0.01


@pytest.mark.parametrize("stride", [1, 3, 4])
def test_dropouts_and_other_working_grids(stride: int) -> None:
    """20 % random dropouts and a large hole; the mask follows the working grid asked for."""
    depth, label = _render("brief")
    rng = np.random.default_rng(5)
    d = noisy(depth, rng)
    d[rng.random(d.shape) < 0.2] = 0.0
    d[300:400, 100:300] = 0.0
    g = GroundEstimator(GroundConfig(), stride).estimate(make_frame(d))
    assert g.measured and g.stride == stride
    assert g.mask.shape == d[::stride, ::stride].shape
    assert abs(g.height - 0.8) < 0.01 and angle_deg(g.normal_camera, CLUTTERED.normal) < 0.5
    truth = (label[::stride, ::stride] == FLOOR) & (d[::stride, ::stride] > 0)
    hit = np.count_nonzero(g.mask & truth)
    assert hit / np.count_nonzero(g.mask) >= 0.99 and hit / np.count_nonzero(truth) >= 0.97


# ------------------------------------------------------------------ measured afresh


def test_measured_afresh_is_the_first_frame_ground_and_leaves_the_filter_alone() -> None:
    """A camera 0.5 m high pitched 25 deg after a filter settled on 0.8 m / 15 deg: the
    filter rejects that plane as a jump, a fresh measurement finds it (within 1 cm, 0.5 deg),
    and the estimates of the frames after are exactly those of a run without it."""
    steep = POSES["low-steep"]
    frames = [frame_of("brief", seed=i, index=i) for i in range(3)]
    later = [frame_of("brief", seed=10 + i, index=4 + i) for i in range(3)]
    other = frame_of("low-steep", seed=7, index=3)

    def run(measure: bool) -> list[GroundPlane]:
        est = GroundEstimator(GroundConfig(), STRIDE)
        for f in frames:
            est.estimate(f)
        g = est.estimate(other)
        assert not g.measured and abs(g.height - 0.8) < 0.01
        if measure:
            points = backproject(other.depth, other.camera, STRIDE)
            fresh = est.measure_afresh(other, points)
            assert fresh is not None
            normal, height, inliers = fresh
            assert abs(height - steep.height) < 0.01
            assert angle_deg(normal, steep.normal) < 0.5
            assert inliers > 0.2 * g.mask.size
            assert est.jumps(normal, height, g)
            assert not est.jumps(g.normal_camera, g.height, g)
        return [est.estimate(f) for f in later]

    with_fresh, without = run(True), run(False)
    for a, b in zip(with_fresh, without, strict=True):
        assert a.height == b.height and np.array_equal(a.normal_camera, b.normal_camera)
        assert np.array_equal(a.mask, b.mask)


def test_nothing_to_measure_afresh_facing_a_wall() -> None:
    est = GroundEstimator(GroundConfig(), STRIDE)
    est.estimate(frame_of("brief", seed=0))
    wall = frame_of("wall", seed=1, index=1)
    assert est.measure_afresh(wall, backproject(wall.depth, wall.camera, STRIDE)) is None

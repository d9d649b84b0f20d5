import math

import numpy as np
from map_scenes import Surface, observe

from psmscene.camera import cached_pixel_rays
from psmscene.config import FreeSpaceConfig
from psmscene.frames import CameraIntrinsics
from psmscene.psm.freespace import (
    build_profile,
    empty_rays,
    rays_through_segment,
    violated_intervals,
)

CFG = FreeSpaceConfig()
FOV = math.radians(57)


def _profile(surfaces, heading=math.pi / 2):
    cam = np.zeros(2)
    pts, feats = observe(surfaces, cam, heading)
    return build_profile(pts, cam, heading, FOV, CFG), feats


def test_true_wall_is_not_violated() -> None:
    prof, _ = _profile([Surface(np.array([-5.0, 2.0]), np.array([5.0, 2.0]), 2.5)])
    rays = rays_through_segment(prof, math.pi / 2, 2.0, -5, 5, CFG)
    assert rays.bins.size > 50
    assert not rays.violated.any()
    assert violated_intervals(rays, CFG) == []


def test_wall_in_front_of_observations_is_violated() -> None:
    prof, _ = _profile([Surface(np.array([-5.0, 2.0]), np.array([5.0, 2.0]), 2.5)])
    rays = rays_through_segment(prof, math.pi / 2, 1.2, -5, 5, CFG)
    assert rays.violated.mean() > 0.9


def test_doorway_gives_an_interval() -> None:
    walls = [
        Surface(np.array([-5.0, 2.0]), np.array([0.2, 2.0]), 2.5),
        Surface(np.array([1.0, 2.0]), np.array([5.0, 2.0]), 2.5),
    ]
    prof, _ = _profile(walls)
    rays = rays_through_segment(prof, math.pi / 2, 2.0, -5, 5, CFG)
    iv = violated_intervals(rays, CFG)
    assert len(iv) == 1
    # t runs along (-sin a, cos a) = (-1, 0): x = 0.2..1.0 is t = -1.0..-0.2
    lo, hi = iv[0]
    assert -1.05 < lo < -0.85 and -0.35 < hi < -0.15


def test_box_front_wall_is_violated_above_the_box() -> None:
    # a 0.5 m box face at y = 1.2 in front of a wall at y = 2.5: points above the box
    # (on the wall behind) lie behind a floor-to-ceiling wall at the box front
    surfaces = [
        Surface(np.array([-0.4, 1.2]), np.array([0.4, 1.2]), 0.5),
        Surface(np.array([-5.0, 2.5]), np.array([5.0, 2.5]), 2.5),
    ]
    cam = np.zeros(2)
    pts, _ = observe(surfaces, cam, math.pi / 2)
    # add the wall above the box (what the camera sees over it)
    above = [[x, 2.5, z] for x in np.linspace(-0.8, 0.8, 400) for z in np.arange(0.6, 1.4, 0.05)]
    prof = build_profile(np.vstack([pts, above]), cam, math.pi / 2, FOV, CFG)
    rays = rays_through_segment(prof, math.pi / 2, 1.2, -0.4, 0.4, CFG)
    assert rays.violated.mean() > 0.8


# ---------------------------------------------------------------- rays that come back empty

CAMERA = CameraIntrinsics(640, 480, 525.0, 525.0, 319.5, 239.5)
EYE = 0.8  # m above the floor
# camera looking along world +x, level: camera x (right) = world -y, camera y (down) = -z
WORLD_FROM_CAMERA = np.array(
    [[0.0, 0.0, 1.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, EYE], [0.0, 0.0, 0.0, 1.0]]
)


def _gap_frame(
    gap: tuple[float, float] | None,
    wall_x: float = 3.0,
    reach: float = 4.2,
    border: tuple[int, int] = (0, 0),
):
    """A wall across the view at x = wall_x with an opening at y in ``gap`` and nothing
    within range behind it: rays through the opening above the horizon come back empty.
    ``border`` (rows, columns) of the grid at the top and at both sides have no readings.
    Returns the profile with its empty rays (the frame's farthest points at ``reach``)."""
    rx, ry = cached_pixel_rays(CAMERA, 2)
    d = np.stack([rx, ry, np.ones_like(rx)], axis=-1) @ WORLD_FROM_CAMERA[:3, :3].T
    y_at_wall = wall_x * d[..., 1] / d[..., 0]
    through = np.zeros(rx.shape, dtype=bool)
    if gap is not None:
        through = (y_at_wall > gap[0]) & (y_at_wall < gap[1]) & (d[..., 2] >= 0.0)
    valid = ~through
    rows, cols = border
    valid[:rows] = False
    if cols:
        valid[:, :cols] = False
        valid[:, -cols:] = False
    ys = np.linspace(-1.5, 1.5, 300)
    wall = np.array([[wall_x, y, z] for y in ys for z in (0.3, 1.0, 1.6)])
    far = np.array([[math.sqrt(reach**2 - 4.0), 2.0, EYE]])  # the farthest point seen, aside
    pts = np.vstack([wall, np.repeat(far, 10, axis=0)])
    prof = build_profile(pts, WORLD_FROM_CAMERA[:2, 3], 0.0, CAMERA.horizontal_fov, CFG)
    prof.empty = empty_rays(prof, (rx, ry), valid, WORLD_FROM_CAMERA, CAMERA.fx, 2, CFG)
    return prof


def test_an_opening_beyond_the_sensor_range_is_seen_through() -> None:
    # nothing returns through the opening although the sensor reached 4.2 m: a wall across
    # it at 3 m would have been seen, so the opening is free space
    prof = _gap_frame((-0.6, 0.6))
    rays = rays_through_segment(prof, 0.0, 3.0, -1.5, 1.5, CFG)
    iv = violated_intervals(rays, CFG)
    assert len(iv) == 1
    lo, hi = iv[0]
    assert -0.7 < lo < -0.5 and 0.5 < hi < 0.7


def test_a_wall_with_its_returns_is_not_seen_through() -> None:
    prof = _gap_frame(None)
    rays = rays_through_segment(prof, 0.0, 3.0, -1.5, 1.5, CFG)
    assert rays.bins.size > 50 and not rays.violated.any()


def test_empty_rays_beyond_the_reach_of_the_sensor_say_nothing() -> None:
    # the sensor reached only 3.2 m this frame: a wall at 3 m (up to 3.2 m along the rays
    # that would meet it below 2 m) may simply be out of range
    prof = _gap_frame((-0.6, 0.6), reach=3.2)
    rays = rays_through_segment(prof, 0.0, 3.0, -1.5, 1.5, CFG)
    assert not rays.violated.any()


def test_a_narrow_hole_is_not_an_opening() -> None:
    prof = _gap_frame((-0.05, 0.05))
    rays = rays_through_segment(prof, 0.0, 3.0, -1.5, 1.5, CFG)
    assert violated_intervals(rays, CFG) == []


def test_empty_rays_at_a_grazing_angle_say_nothing() -> None:
    # a side wall along the view (y = 1 m), where a real wall drops out at grazing incidence
    prof = _gap_frame((-3.0, 3.0))
    rays = rays_through_segment(prof, math.pi / 2, 1.0, 2.5, 6.0, CFG)
    assert not rays.violated.any()


def test_a_shadow_beside_a_near_object_is_not_an_opening() -> None:
    # 0.28 m of wall without readings, but only 0.09 rad wide in the image between readings:
    # the projector's shadow beside a near object looks like this
    prof = _gap_frame((-0.14, 0.14))
    rays = rays_through_segment(prof, 0.0, 3.0, -1.5, 1.5, CFG)
    assert violated_intervals(rays, CFG) == []
    wide = _gap_frame((-0.3, 0.3))  # 0.2 rad: an opening
    assert len(violated_intervals(rays_through_segment(wide, 0.0, 3.0, -1.5, 1.5, CFG), CFG)) == 1


def test_the_sensors_border_is_not_an_opening() -> None:
    # a registered Kinect depth image has no readings in its top 30-50 rows and in 40-70
    # columns at its sides: those rays never had a chance to return (the wall tested runs
    # past the border on the right, y < -1.5 m; the farthest point seen is on the left)
    prof = _gap_frame(None, border=(20, 25))
    rays = rays_through_segment(prof, 0.0, 3.0, -2.5, 1.5, CFG)
    assert rays.bins.size > 20 and not rays.violated.any()
    # an opening inside the border is still seen through
    prof = _gap_frame((-0.6, 0.6), border=(20, 25))
    assert len(violated_intervals(rays_through_segment(prof, 0.0, 3.0, -2.5, 1.5, CFG), CFG)) == 1


def _beyond_by_arrays(points, origin, heading, fov, cfg):
    """The profile's counts as build_profile computed them before issue 13 (the reference)."""
    half = fov / 2.0 + cfg.fov_margin
    n_bins = max(1, math.ceil(2.0 * half / cfg.azimuth_step))
    az_step = 2.0 * half / n_bins
    n_range = math.ceil(cfg.max_range / cfg.range_step) + 1
    dx = points[:, 0].astype(np.float64) - origin[0]
    dy = points[:, 1].astype(np.float64) - origin[1]
    rng = np.hypot(dx, dy)
    rel = np.remainder(np.arctan2(dy, dx) - (heading - half), 2.0 * math.pi)
    with np.errstate(invalid="ignore"):  # NaN points: dropped, whatever their cast
        a_idx = np.floor(rel / az_step).astype(np.int64)
    keep = (a_idx >= 0) & (a_idx < n_bins) & (rng > cfg.min_range)
    r_idx = np.minimum((rng[keep] / cfg.range_step).astype(np.int64), n_range - 1)
    flat = a_idx[keep] * n_range + r_idx
    hist = np.bincount(flat, minlength=n_bins * n_range).reshape(n_bins, n_range)
    beyond = np.zeros((n_bins, n_range + 1), dtype=np.int32)
    beyond[:, :n_range] = np.cumsum(hist[:, ::-1], axis=1)[:, ::-1]
    return beyond


def test_profile_counts_are_those_of_the_array_formulation() -> None:
    rng = np.random.default_rng(3)
    origin = np.array([0.3, -0.2])
    for heading in (0.0, math.pi / 2, -3.0, math.pi, 2.0 * math.pi, 7.5):
        pts = np.concatenate(
            [
                rng.uniform(-12.0, 12.0, (5000, 3)),  # all round, beyond max_range too
                rng.normal(0.0, 0.05, (500, 3)) + np.array([*origin, 0.0]),  # near the camera
                np.array([[origin[0] + CFG.min_range, origin[1], 0.0], [*origin, 1.0]]),
                np.array([[np.nan, 1.0, 0.0], [1.0, np.nan, 0.0]]),
            ]
        ).astype(np.float32)
        # points on bin edges and on the wrap-around of the azimuth
        az = heading + np.linspace(-math.pi, math.pi, 721)
        ring = np.column_stack([origin[0] + 2 * np.cos(az), origin[1] + 2 * np.sin(az), az * 0])
        pts = np.concatenate([pts, ring.astype(np.float32)])
        fov = math.radians(58.0)
        want = _beyond_by_arrays(pts, origin, heading, fov, CFG)
        got = build_profile(pts, origin, heading, fov, CFG)
        assert got.beyond.dtype == want.dtype and np.array_equal(got.beyond, want)
        assert np.array_equal(got.total, want[:, 0])

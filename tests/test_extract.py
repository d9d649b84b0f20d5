"""Tests of features.extract on analytic depth images whose truth is known (paper II-D).

The scenes are ray-cast exactly: a pinhole 640x480 camera (fx = fy = 589), 0.8 m above a
floor and pitched down 15 deg, vertical walls, boxes and cylinders standing on the floor,
with RGB-D-like depth noise. The renderer is also used by test_cli_features and the
feature benchmarks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pytest

from psmscene.camera import backproject
from psmscene.config import Config, FeatureConfig
from psmscene.features.extract import _TopOfView, extract_features
from psmscene.frames import CameraIntrinsics, GroundPlane, PixelKind, VerticalPlaneFeature
from psmscene.geometry import Pose2, angle_difference, normalize_line, rigid_matrix

CAMERA = CameraIntrinsics(640, 480, 589.0, 589.0, 319.5, 239.5, 5000.0)
HEIGHT = 0.8
PITCH = math.radians(15.0)
STRIDE = 2
FLOOR, WALL0, OBJECT0 = 1, 100, 10  # truth ids: floor, wall k = 100 + k, object j = 10 + j


# --------------------------------------------------------------------------------------
# analytic scenes (local frame of the camera: x forward, y left, z up)
# --------------------------------------------------------------------------------------


@dataclass
class Box:
    center: tuple[float, float]
    size: tuple[float, float]  # along its x and y axes
    yaw: float
    height: float
    z0: float = 0.0

    def corners(self) -> np.ndarray:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        hx, hy = self.size[0] / 2, self.size[1] / 2
        local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
        return local @ np.array([[c, s], [-s, c]]) + np.asarray(self.center)


@dataclass
class Cylinder:
    center: tuple[float, float]
    radius: float
    height: float
    z0: float = 0.0


@dataclass
class Scene:
    walls: list[tuple[tuple[float, float], tuple[float, float]]] = field(default_factory=list)
    boxes: list[Box] = field(default_factory=list)
    cylinders: list[Cylinder] = field(default_factory=list)
    wall_height: float = 2.5
    height: float = HEIGHT
    pitch: float = PITCH

    def local_from_camera(self) -> np.ndarray:
        p = self.pitch
        right = [0.0, -1.0, 0.0]
        down = [-math.sin(p), 0.0, -math.cos(p)]
        forward = [math.cos(p), 0.0, -math.sin(p)]
        return rigid_matrix(np.array([right, down, forward]).T, np.array([0, 0, self.height]))

    def wall_lines(self) -> list[tuple[float, float]]:
        out = []
        for p0, p1 in self.walls:
            dx, dy = p1[0] - p0[0], p1[1] - p0[1]
            a = math.atan2(dx, -dy)
            out.append(normalize_line(a, p0[0] * math.cos(a) + p0[1] * math.sin(a)))
        return out


def _vertical_quad(o, dirs, p0, p1, z0, z1):
    """Depth t (camera z) of each ray on the vertical rectangle p0-p1, z in [z0, z1]."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    e = p1 - p0
    length = float(np.linalg.norm(e))
    u = e / length
    n = np.array([-u[1], u[0]])
    denom = dirs[..., 0] * n[0] + dirs[..., 1] * n[1]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((p0 - o[:2]) @ n) / denom
    hx = o[0] + t * dirs[..., 0]
    hy = o[1] + t * dirs[..., 1]
    hz = o[2] + t * dirs[..., 2]
    s = (hx - p0[0]) * u[0] + (hy - p0[1]) * u[1]
    ok = (t > 0) & (s >= 0) & (s <= length) & (hz >= z0) & (hz <= z1)
    return np.where(ok, t, np.inf)


def render(
    scene: Scene,
    noise: bool = True,
    seed: int = 0,
    camera: CameraIntrinsics = CAMERA,
    noise_scale: float = 1.0,
) -> tuple[np.ndarray, np.ndarray]:
    """(depth (H, W) float32 metres, truth ids (H, W) int32) of a scene, full resolution;
    the depth noise is ``noise_scale`` times the Kinect model's."""
    lfc = scene.local_from_camera()
    v, u = np.mgrid[0 : camera.height, 0 : camera.width].astype(np.float64)
    rays = np.stack([(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, np.ones_like(u)], -1)
    dirs = rays @ lfc[:3, :3].T  # local directions; ray parameter t = camera depth
    o = lfc[:3, 3]
    best = np.full(u.shape, np.inf)
    ids = np.zeros(u.shape, dtype=np.int32)

    def take(t, ident):
        nonlocal best
        closer = t < best
        best = np.where(closer, t, best)
        ids[closer] = ident

    with np.errstate(divide="ignore", invalid="ignore"):
        take(np.where(dirs[..., 2] < 0, -o[2] / dirs[..., 2], np.inf), FLOOR)
    for k, (p0, p1) in enumerate(scene.walls):
        take(_vertical_quad(o, dirs, p0, p1, 0.0, scene.wall_height), WALL0 + k)
    j = 0
    for b in scene.boxes:
        c = b.corners()
        z1 = b.z0 + b.height
        for i in range(4):
            take(_vertical_quad(o, dirs, c[i], c[(i + 1) % 4], b.z0, z1), OBJECT0 + j)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (z1 - o[2]) / dirs[..., 2]
        hx, hy = o[0] + t * dirs[..., 0], o[1] + t * dirs[..., 1]
        cy, sy = math.cos(b.yaw), math.sin(b.yaw)
        lx = (hx - b.center[0]) * cy + (hy - b.center[1]) * sy
        ly = -(hx - b.center[0]) * sy + (hy - b.center[1]) * cy
        inside = (np.abs(lx) <= b.size[0] / 2) & (np.abs(ly) <= b.size[1] / 2) & (t > 0)
        take(np.where(inside, t, np.inf), OBJECT0 + j)
        j += 1
    for cyl in scene.cylinders:
        dx, dy = dirs[..., 0], dirs[..., 1]
        ox, oy = o[0] - cyl.center[0], o[1] - cyl.center[1]
        a = dx * dx + dy * dy
        bq = 2 * (ox * dx + oy * dy)
        cq = ox * ox + oy * oy - cyl.radius**2
        disc = bq * bq - 4 * a * cq
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (-bq - np.sqrt(np.maximum(disc, 0))) / (2 * a)
            hz = o[2] + t * dirs[..., 2]
            ok = (disc >= 0) & (t > 0) & (hz >= cyl.z0) & (hz <= cyl.z0 + cyl.height)
            take(np.where(ok, t, np.inf), OBJECT0 + j)
            z1 = cyl.z0 + cyl.height
            t = (z1 - o[2]) / dirs[..., 2]
            hx, hy = o[0] + t * dx - cyl.center[0], o[1] + t * dy - cyl.center[1]
            take(np.where((t > 0) & (hx * hx + hy * hy <= cyl.radius**2), t, np.inf), OBJECT0 + j)
        j += 1
    depth = np.where(np.isfinite(best) & (best < 8.0), best, 0.0)
    ids[depth == 0] = 0
    if noise:
        rng = np.random.default_rng(seed)
        sigma = noise_scale * (0.0012 + 0.0019 * (depth - 0.4) ** 2)
        depth = np.where(depth > 0, depth + sigma * rng.standard_normal(depth.shape), 0.0)
        depth = np.round(depth * camera.depth_scale) / camera.depth_scale
    return depth.astype(np.float32), ids


def true_ground(scene: Scene, points: np.ndarray, ids_grid: np.ndarray) -> GroundPlane:
    """The exact ground plane; its mask = floor pixels within 2 cm of the plane."""
    lfc = scene.local_from_camera()
    normal = lfc[2, :3].copy()  # local z axis in camera coordinates
    z = points @ normal + scene.height
    mask = (ids_grid == FLOOR) & (np.abs(z) < 0.02)
    return GroundPlane(normal, scene.height, mask, STRIDE)


def run_scene(
    scene: Scene,
    pose: Pose2 | None = None,
    cfg: FeatureConfig | None = None,
    seed: int = 0,
    noise: bool = True,
    noise_scale: float = 1.0,
    depth_noise: float = 1.0,
):
    depth, ids = render(scene, noise=noise, seed=seed, noise_scale=noise_scale)
    points = backproject(depth, CAMERA, STRIDE)
    ids_grid = ids[::STRIDE, ::STRIDE]
    ground = true_ground(scene, points, ids_grid)
    pose = pose or Pose2.identity()
    wfc = pose.matrix4() @ ground.local_from_camera
    feats = extract_features(
        points, depth[::STRIDE, ::STRIDE] > 0, ground, wfc, CAMERA, cfg or FeatureConfig(),
        np.random.default_rng(seed), depth_noise=depth_noise,
    )  # fmt: skip
    return feats, ids_grid, depth


def corner_scene() -> Scene:
    """Two walls meeting at a concave corner 3 m ahead, a box, a bin and a small floating cube."""
    return Scene(
        walls=[((1.0, 2.0), (3.0, 0.0)), ((3.0, 0.0), (1.0, -2.0))],
        boxes=[
            Box((1.68, 0.68), (0.4, 0.4), math.pi / 4, 0.5),
            Box((2.0, -0.1), (0.025, 0.025), 0.0, 0.025, z0=0.4),  # a tiny lamp: noise
        ],
        cylinders=[Cylinder((1.8, -0.6), 0.18, 0.6)],
    )


def line_error(alpha: float, d: float, true_alpha: float, true_d: float) -> tuple[float, float]:
    """(angle error rad, offset error m) of two normalised lines."""
    da = angle_difference(alpha, true_alpha)
    dd = d - true_d if abs(alpha - true_alpha) <= math.pi / 2 else d + true_d
    return da, abs(dd)


def matches(feats, alpha, d, max_angle=None, max_offset=0.03):
    max_angle = math.radians(2.0) if max_angle is None else max_angle
    return [
        f
        for f in feats.vertical
        if (e := line_error(f.alpha, f.d, alpha, d))[0] <= max_angle and e[1] <= max_offset
    ]


# --------------------------------------------------------------------------------------
# tests
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def corner():
    scene = corner_scene()
    feats, ids, depth = run_scene(scene)
    return scene, feats, ids, depth


def test_each_wall_gives_one_accurate_feature(corner):
    scene, feats, _, _ = corner
    for alpha, d in scene.wall_lines():
        found = matches(feats, alpha, d)
        assert len(found) == 1, (alpha, d, [(f.alpha, f.d, f.length) for f in feats.vertical])
        assert found[0].length > 1.5


def test_wall_behind_a_low_box_is_not_split(corner):
    scene, feats, _, _ = corner
    alpha, d = scene.wall_lines()[0]  # the box stands 0.25 m in front of wall 0
    near = matches(feats, alpha, d, math.radians(5), 0.1)
    assert len(near) == 1


def test_every_valid_pixel_has_one_kind_and_consistent_feature(corner):
    _, feats, _, depth = corner
    valid = depth[::STRIDE, ::STRIDE] > 0
    kind = feats.pixel_kind
    assert kind.dtype == np.uint8 and feats.pixel_feature.dtype == np.int32
    assert np.all((kind == PixelKind.INVALID) == ~valid)
    assert set(np.unique(kind[valid])) <= {1, 2, 3, 4, 5}
    vert = kind == PixelKind.VERTICAL
    pset = kind == PixelKind.POINT_SET
    assert np.all(feats.pixel_feature[~(vert | pset)] == -1)
    for i, f in enumerate(feats.vertical):
        assert f.points.shape == (int(np.sum(vert & (feats.pixel_feature == i))), 3)
        assert f.points.dtype == np.float32
    for i, c in enumerate(feats.point_sets):
        assert c.points.shape == (int(np.sum(pset & (feats.pixel_feature == i))), 3)
        assert np.allclose([c.x, c.y], c.points[:, :2].mean(axis=0), atol=1e-4)
    assert np.all(feats.pixel_feature[vert] < len(feats.vertical))
    assert np.all(feats.pixel_feature[pset] < len(feats.point_sets))


def test_pixel_kinds_match_the_truth(corner):
    _, feats, ids, _ = corner
    kind = feats.pixel_kind
    wall = ids >= WALL0
    floor = ids == FLOOR
    assert np.mean(kind[floor] == PixelKind.GROUND) > 0.99
    assert np.mean(kind[wall] == PixelKind.VERTICAL) > 0.97
    # the bin (object 2) is not a wall: a point set, or short vertical planes (chords of its
    # curve, min_segment_length 0.2 m) too short to propose a wall and capped (seen above)
    cyl = ids == OBJECT0 + 2
    assert np.mean(np.isin(kind[cyl], (PixelKind.POINT_SET, PixelKind.VERTICAL))) > 0.9
    cfg = Config()
    for i in {int(i) for i in feats.pixel_feature[cyl & (kind == PixelKind.VERTICAL)]}:
        f = feats.vertical[i]
        assert f.length < cfg.hypotheses.min_candidate_length
        assert f.is_capped(cfg.hypotheses.cap_margin, cfg.features.max_height)
    bin_sets = {int(i) for i in feats.pixel_feature[cyl & (kind == PixelKind.POINT_SET)]}
    centres = [(feats.point_sets[i].x, feats.point_sets[i].y) for i in bin_sets]
    assert any(math.hypot(x - 1.8, y + 0.6) < 0.2 for x, y in centres)


def test_small_cluster_is_noise(corner):
    _, feats, ids, _ = corner
    lamp = ids == OBJECT0 + 1
    assert 0 < lamp.sum() * STRIDE**2 <= 100
    assert np.all(feats.pixel_kind[lamp] == PixelKind.NOISE)
    assert feats.noise_clusters >= 1


def test_features_come_with_their_height_in_view(corner):
    # extraction returns finished features: a wall rises through the top of the view, the
    # faces of the 0.5 m box and bin stop well below it (paper II-D; priors of II-F)
    scene, feats, _, _ = corner
    walls = [f for line in scene.wall_lines() for f in matches(feats, *line)]
    assert len(walls) == 2
    for f in feats.vertical:
        assert math.isfinite(f.top) and math.isfinite(f.visible_top)
        assert f.visible_top > HEIGHT
        assert f.is_capped(0.3, 2.2) != any(f is g for g in walls)
    for f in walls:
        assert abs(f.top - f.visible_top) < 0.1


def test_features_are_in_the_world_frame():
    scene = corner_scene()
    pose = Pose2(1.5, -0.7, math.radians(35.0))
    feats, _, _ = run_scene(scene, pose=pose)
    from psmscene.geometry import transform_line

    for alpha, d in scene.wall_lines():
        wa, wd = transform_line(alpha, d, pose)
        assert len(matches(feats, wa, wd)) == 1
    for f in feats.vertical:
        res = f.points[:, 0] * math.cos(f.alpha) + f.points[:, 1] * math.sin(f.alpha) - f.d
        assert np.median(np.abs(res)) < 0.02


def test_wall_fully_hidden_by_a_cabinet_is_merged_across_the_occlusion():
    scene = Scene(
        walls=[((3.0, 3.0), (3.0, -3.0))],
        boxes=[Box((2.0, 0.3), (0.4, 0.6), 0.0, 1.4)],  # hides the wall behind it entirely
    )
    feats, ids, _ = run_scene(scene)
    alpha, d = scene.wall_lines()[0]
    found = matches(feats, alpha, d)
    assert len(found) == 1
    f = found[0]
    ys = sorted([f.start[1], f.end[1]])
    assert ys[0] < -1.0 and ys[1] > 1.0  # spans the occluded stretch
    # the cabinet's pixels are not wall pixels: its front face is a feature of its own
    assert np.all(f.points[:, 0] > 2.9)
    cab = ids == OBJECT0
    cab_features = set(np.unique(feats.pixel_feature[cab])) - {-1}
    assert cab_features and all(abs(feats.vertical[i].d - 1.8) < 0.03 for i in cab_features)


def test_wall_with_a_doorway_is_split_at_the_doorway():
    scene = Scene(
        walls=[((3.0, 3.0), (3.0, 0.6)), ((3.0, -0.3), (3.0, -3.0)), ((5.0, 4.0), (5.0, -4.0))],
    )
    feats, _, _ = run_scene(scene)
    alpha, d = scene.wall_lines()[0]
    found = matches(feats, alpha, d)
    assert len(found) == 2
    spans = sorted(sorted([f.start[1], f.end[1]]) for f in found)
    assert spans[0][1] < -0.2 and spans[1][0] > 0.5  # nothing bridges the doorway
    back = scene.wall_lines()[2]
    assert len(matches(feats, *back)) == 1  # the wall seen through the doorway


def test_empty_frame_gives_no_features():
    depth = np.zeros((240, 320, 3), dtype=np.float32)
    valid = np.zeros((240, 320), dtype=bool)
    ground = GroundPlane(np.array([0.0, -1.0, 0.0]), 0.8, valid.copy(), STRIDE)
    feats = extract_features(
        depth,
        valid,
        ground,
        ground.local_from_camera,
        CAMERA,
        FeatureConfig(),
        np.random.default_rng(0),
    )
    assert feats.vertical == [] and feats.point_sets == []
    assert np.all(feats.pixel_kind == PixelKind.INVALID) and np.all(feats.pixel_feature == -1)
    assert feats.stride == STRIDE and feats.noise_clusters == 0


def test_points_missed_by_the_ground_mask_near_the_floor_are_ground():
    scene = corner_scene()
    depth, ids = render(scene, seed=3)
    points = backproject(depth, CAMERA, STRIDE)
    ids_grid = ids[::STRIDE, ::STRIDE]
    ground = true_ground(scene, points, ids_grid)
    ground.mask[::3] = False  # the ground stage missed every third row
    feats = extract_features(
        points, depth[::STRIDE, ::STRIDE] > 0, ground, ground.local_from_camera, CAMERA,
        FeatureConfig(), np.random.default_rng(0),
    )  # fmt: skip
    assert np.mean(feats.pixel_kind[ids_grid == FLOOR] == PixelKind.GROUND) > 0.99


def test_high_points_are_ceiling():
    scene = corner_scene()
    scene.pitch = math.radians(-10.0)  # looking up: the walls' upper parts are in view
    depth, ids = render(scene, seed=1)
    points = backproject(depth, CAMERA, STRIDE)
    ids_grid = ids[::STRIDE, ::STRIDE]
    ground = true_ground(scene, points, ids_grid)
    fc = FeatureConfig()
    feats = extract_features(
        points, depth[::STRIDE, ::STRIDE] > 0, ground, ground.local_from_camera, CAMERA, fc,
        np.random.default_rng(0),
    )  # fmt: skip
    z = points @ ground.local_from_camera[2, :3] + scene.height
    high = (depth[::STRIDE, ::STRIDE] > 0) & (z > fc.max_height + 0.05)
    assert high.sum() > 100
    assert np.all(feats.pixel_kind[high] == PixelKind.CEILING)
    assert not np.any(feats.pixel_kind[z < fc.max_height - 0.05] == PixelKind.CEILING)


def test_low_ceiling_is_detected():
    # a room with a 1.9 m ceiling seen from below: render a ceiling as a big box top
    scene = Scene(walls=[((3.0, 3.0), (3.0, -3.0))], wall_height=1.9, pitch=math.radians(-12))
    depth, ids = render(scene, seed=2)
    # add the ceiling plane z = 1.9 analytically
    lfc = scene.local_from_camera()
    v, u = np.mgrid[0:480, 0:640].astype(np.float64)
    dz = ((u - CAMERA.cx) / CAMERA.fx) * lfc[2, 0] + ((v - CAMERA.cy) / CAMERA.fy) * lfc[2, 1]
    dz += lfc[2, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(dz > 0, (1.9 - scene.height) / dz, np.inf)
    ceil = t < np.where(depth > 0, depth, np.inf)
    depth = np.where(ceil, t, depth).astype(np.float32)
    points = backproject(depth, CAMERA, STRIDE)
    ids_grid = ids[::STRIDE, ::STRIDE]
    ground = true_ground(scene, points, ids_grid)
    feats = extract_features(
        points, depth[::STRIDE, ::STRIDE] > 0, ground, ground.local_from_camera, CAMERA,
        FeatureConfig(), np.random.default_rng(0),
    )  # fmt: skip
    c = ceil[::STRIDE, ::STRIDE]
    assert c.sum() > 1000
    assert np.mean(feats.pixel_kind[c] == PixelKind.CEILING) > 0.98
    assert len(matches(feats, *scene.wall_lines()[0])) == 1


def test_deterministic_for_a_seed(corner):
    scene = corner_scene()
    a, _, _ = run_scene(scene, seed=0)
    _, b, _, _ = corner
    assert np.array_equal(a.pixel_kind, b.pixel_kind)
    assert np.array_equal(a.pixel_feature, b.pixel_feature)


def test_doorway_behind_a_low_bin_and_beyond_range_is_still_split():
    # nothing measured through the doorway (beyond the range limit) and a low bin in
    # front of it: the bin does not reach the top of the view, so had the wall been there
    # it would have been seen above the bin: the gap is not occluded
    scene = Scene(
        walls=[((3.0, 3.0), (3.0, 0.6)), ((3.0, -0.3), (3.0, -3.0))],
        cylinders=[Cylinder((2.0, 0.15), 0.3, 0.6)],
    )
    depth, ids = render(scene)
    depth[depth > 3.6] = 0.0  # the sensor's range limit
    points = backproject(depth, CAMERA, STRIDE)
    ground = true_ground(scene, points, ids[::STRIDE, ::STRIDE])
    feats = extract_features(
        points, depth[::STRIDE, ::STRIDE] > 0, ground, ground.local_from_camera, CAMERA,
        FeatureConfig(), np.random.default_rng(0),
    )  # fmt: skip
    found = matches(feats, *scene.wall_lines()[0])
    assert len(found) == 2
    spans = sorted(sorted([f.start[1], f.end[1]]) for f in found)
    assert spans[0][1] < -0.2 and spans[1][0] > 0.5


CAM_TOP = CameraIntrinsics(640, 480, 525.0, 525.0, 319.5, 239.5)


def test_vertical_extent_of_a_wall_ahead() -> None:
    """A level camera h above the ground sees a plane d ahead up to h + d cy / fy."""
    h, d = 0.8, 3.0
    world_from_camera = np.eye(4)
    world_from_camera[:3, :3] = [[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]
    world_from_camera[:3, 3] = [0.0, 0.0, h]
    z = np.linspace(0.0, 2.0, 101, dtype=np.float32)
    pts = np.stack([np.full_like(z, d), np.zeros_like(z), z], axis=1)
    f = VerticalPlaneFeature(0.0, d, np.array([d, -0.5]), np.array([d, 0.5]), pts)
    top = _TopOfView.of(world_from_camera, CAM_TOP)
    assert min(top.height(f.start), top.height(f.end)) == pytest.approx(
        h + d * CAM_TOP.cy / CAM_TOP.fy
    )


def _partition_scene(height: float) -> Scene:
    """A wall 4.5 m ahead and a free-standing partition 2.5 m ahead, 2 m wide, 5 cm thick."""
    return Scene(
        walls=[((4.5, 3.0), (4.5, -3.0))],
        boxes=[Box((2.5, 0.0), (0.05, 2.0), 0.0, height)],
    )


def test_a_partition_the_camera_sees_over_is_no_wall() -> None:
    """Its top is in view just below the top of the view (too close for the height margin
    alone), and just above it the camera sees the wall 2 m behind: ``seen_over``."""
    feats, _, _ = run_scene(_partition_scene(1.0))
    (probe,) = matches(feats, 0.0, 2.475)
    height = probe.visible_top - 0.1  # within the height margin (0.25 m) of the view's top
    feats, _, _ = run_scene(_partition_scene(height))
    (partition,) = matches(feats, 0.0, 2.475)
    (wall,) = matches(feats, 0.0, 4.5)
    assert partition.seen_over and not wall.seen_over
    assert partition.is_capped(0.25, 2.2) and not wall.is_capped(0.25, 2.2)
    off = FeatureConfig(seen_over_share=2.0)  # the height margin alone: taken for a wall
    feats, _, _ = run_scene(_partition_scene(height), cfg=off)
    (partition,) = matches(feats, 0.0, 2.475)
    assert not partition.seen_over and not partition.is_capped(0.25, 2.2)


def test_the_side_edge_of_a_wall_end_is_not_seen_over() -> None:
    """A wall ending in view (a doorway beyond it): past its end the camera sees far, but
    that is past its side edge, not over its top."""
    scene = Scene(walls=[((1.0, 1.0), (3.5, 1.0)), ((6.0, 3.0), (6.0, -3.0))])
    feats, _, _ = run_scene(scene)
    side = matches(feats, *scene.wall_lines()[0])
    assert side and not any(f.seen_over for f in side)


def test_a_wall_seen_going_on_above_the_tallest_furniture_is_tall() -> None:
    """A camera 1.2 m up sees the wall 4.5 m ahead up to 3 m (above ``max_height``, 2.2 m,
    on its line: ``tall``) and a 2.1 m cabinet 2.9 m ahead, behind whose top it sees the wall
    (not ``tall``: it stops below the map's height cap)."""
    scene = Scene(
        walls=[((4.5, 3.0), (4.5, -3.0))],
        boxes=[Box((3.2, 0.0), (0.6, 1.5), 0.0, 2.1)],
        height=1.2,
        pitch=0.0,
    )
    feats, _, _ = run_scene(scene)
    walls = matches(feats, 0.0, 4.5)
    (face,) = matches(feats, 0.0, 2.9)
    assert walls and all(w.tall for w in walls)
    assert not face.tall
    feats, _, _ = run_scene(scene, cfg=FeatureConfig(tall_share=0.0))  # the rule off
    assert not any(f.tall for f in feats.vertical)


def test_a_far_wall_with_noisier_depth_than_the_model_is_still_one_wall() -> None:
    """A wall 4.6 m ahead seen by a sensor 1.6 times noisier than the config's model: its
    map strip is thicker than the line fit's band allows for (J-linkage's RMS test takes it
    for a blob cut into a band) unless the band grows with the measured noise (module doc 3)."""
    from psmscene.noise import depth_noise

    scene = Scene(walls=[((4.6, 3.0), (4.6, -3.0))])
    depth, _ = render(scene, seed=1, noise_scale=1.6)
    measured = depth_noise(depth[::STRIDE, ::8].astype(np.float64), 0.0012, 0.0019).relative
    assert measured > 1.1
    for level, follows, is_wall in (
        (measured, True, True),
        (1.0, True, False),
        (measured, False, False),
    ):
        cfg = FeatureConfig(line_inlier_follows_noise=follows)
        feats, ids, _ = run_scene(scene, cfg=cfg, seed=1, noise_scale=1.6, depth_noise=level)
        wall = feats.pixel_kind[ids == WALL0]
        share = float(np.mean(wall == PixelKind.VERTICAL))
        if is_wall:
            assert share > 0.9
            assert len(feats.vertical) == 1
            da, dd = line_error(
                feats.vertical[0].alpha, feats.vertical[0].d, *scene.wall_lines()[0]
            )
            assert da < math.radians(1.0) and dd < 0.02
        else:
            assert share < 0.5

import math

import numpy as np

from psmscene.config import OutputConfig
from psmscene.frames import (
    CLUTTER,
    GROUND,
    WALL_BASE,
    CameraIntrinsics,
    FrameFeatures,
    GroundPlane,
    PixelKind,
    world_from_camera,
)
from psmscene.geometry import Pose2
from psmscene.psm.model import EndpointType, PSMHypothesis, Wall
from psmscene.render import label_images, project_model

CAM = CameraIntrinsics(640, 480, 589.0, 589.0, 319.5, 239.5)


def _camera(height: float = 0.8, pitch: float = 0.2618) -> np.ndarray:
    n = np.array([0.0, -math.cos(pitch), -math.sin(pitch)])
    g = GroundPlane(n, height, np.zeros((1, 1), bool), 1)
    return world_from_camera(g, Pose2.identity())


def _wall_ahead(dist=3.0, wall_id=7) -> PSMHypothesis:
    # the wall x = dist, facing the camera (which looks along +x in the world)
    w = Wall.through(
        wall_id,
        np.array([dist, -5.0]),
        np.array([dist, 5.0]),
        EndpointType.INDEFINITE,
        EndpointType.INDEFINITE,
    )
    return PSMHypothesis(0, [w])


def test_projection_matches_geometry() -> None:
    t = _camera()
    proj = project_model(_wall_ahead(3.0), t, CAM)
    # centre column: rows above the wall/ground line are wall, below are ground
    col = proj.labels[:, 320]
    assert col[0] == WALL_BASE + 7 and col[-1] == GROUND
    # where the wall is hit, the camera-frame depth of the hit matches the analytic one
    row = 100
    ray = np.array([(320 - CAM.cx) / CAM.fx, (row - CAM.cy) / CAM.fy, 1.0])
    d_world = t[:3, :3] @ ray
    z_expected = (3.0 - t[0, 3]) / d_world[0]
    assert abs(proj.depth[row, 320] - z_expected) < 1e-3
    # the bottom row hits the ground at the analytic depth
    ray = np.array([(320 - CAM.cx) / CAM.fx, (479 - CAM.cy) / CAM.fy, 1.0])
    d_world = t[:3, :3] @ ray
    assert abs(proj.depth[479, 320] - (-t[2, 3] / d_world[2])) < 1e-3


def test_opening_shows_what_is_behind() -> None:
    t = _camera()
    w = Wall.through(3, np.array([3.0, -5.0]), np.array([3.0, 5.0]))
    # cut an opening y in [-0.5, 0.5] (t = y for alpha = 0)
    seg = w.segments[0]
    from psmscene.psm.model import Endpoint, WallSegment

    w.segments = [
        WallSegment(seg.start, Endpoint(-0.5, EndpointType.OCCLUDING)),
        WallSegment(Endpoint(0.5, EndpointType.OCCLUDING), seg.end),
    ]
    proj = project_model(PSMHypothesis(0, [w]), t, CAM)
    assert proj.labels[0, 320] == 0  # nothing modelled beyond the doorway, above the floor
    assert proj.labels[0, 20] == WALL_BASE + 3


def test_scene_labels_paint_unexplained_pixels_in_front_of_the_model() -> None:
    t = _camera()
    proj = project_model(_wall_ahead(3.0), t, CAM)
    depth = proj.depth.copy()
    depth[~np.isfinite(depth)] = 0
    # a box: pixels 200..260 x 300..340 observed 1 m in front of the wall
    depth[200:260, 300:340] -= 1.0
    stride = 2
    kind = np.full((240, 320), PixelKind.VERTICAL, np.uint8)
    feat = np.zeros((240, 320), np.int32)
    kind[100:130, 150:170] = PixelKind.POINT_SET
    feats = FrameFeatures([], [], kind, feat, stride)
    plane, scene = label_images(
        proj, depth, feats, np.array([True]), np.array([False]), OutputConfig()
    )
    assert (plane == proj.labels)[depth > 0].all()
    assert (scene[200:260, 300:340] == CLUTTER).all()
    assert (scene[:200] != CLUTTER).all()  # explained wall pixels stay wall
    depth[0, 0] = 0
    plane, scene = label_images(
        proj, depth, feats, np.array([True]), np.array([False]), OutputConfig()
    )
    assert plane[0, 0] == 0 and scene[0, 0] == 0


def test_observations_above_the_floor_are_clutter() -> None:
    t = _camera()
    proj = project_model(_wall_ahead(5.0), t, CAM)
    depth = proj.depth.copy()
    depth[~np.isfinite(depth)] = 0
    # the bottom 5 cm of a box standing on the floor: observed slightly in front of the floor
    rows, cols = slice(400, 420), slice(300, 340)
    height_rate = proj.height_rate[rows, cols]
    # the ray meets a point 5 cm above the floor at depth (0.05 - origin height) / rate
    depth[rows, cols] = (0.05 - proj.origin_height) / height_rate
    feats = FrameFeatures(
        [], [], np.full((240, 320), PixelKind.GROUND, np.uint8), np.zeros((240, 320), np.int32), 2
    )
    plane, scene = label_images(
        proj, depth, feats, np.zeros(0, bool), np.zeros(0, bool), OutputConfig()
    )
    assert (plane[rows, cols] == GROUND).all()
    assert (scene[rows, cols] == CLUTTER).all()
    assert (scene[430:, :] == GROUND).mean() > 0.99  # the floor itself stays floor
    # in a frame whose depth is 10 cm noisier than the sensor model, 5 cm is within the noise
    plane, scene = label_images(
        proj, depth, feats, np.zeros(0, bool), np.zeros(0, bool), OutputConfig(), None, 0.1
    )
    assert (scene[rows, cols] == GROUND).all()


def test_extension_leaves_the_floor_past_its_foot_to_the_floor() -> None:
    """A wall's indefinite extension is painted where the observation is on it, not on the
    open floor just past its foot line: there the observed point is nearer the floor than
    the extension (the thin band of 'wall' across the floor a noisy margin gave)."""
    from psmscene.psm.model import Endpoint, WallSegment

    t = _camera()
    # the wall x = 3 ends (indefinitely) at y = 1: the camera looks past its end at the floor
    w = Wall.through(5, np.array([3.0, 1.0]), np.array([3.0, 6.0]))
    seg = w.segments[0]
    w.segments = [WallSegment(Endpoint(seg.start.t, EndpointType.INDEFINITE), seg.end)]
    h = PSMHypothesis(0, [w])
    open_floor = project_model(PSMHypothesis(0, []), t, CAM).depth
    observed = np.where(np.isfinite(open_floor), open_floor, 0.0).astype(np.float32)
    segment = project_model(h, t, CAM).labels == WALL_BASE + 5
    proj = project_model(h, t, CAM, observed_depth=observed, margin=0.1)
    extension = (proj.labels == WALL_BASE + 5) & ~segment
    # before: every floor pixel within 0.1 m behind the foot line was wall (a band of rows)
    assert extension.sum() == 0, np.flatnonzero(extension.any(axis=1))
    # where the observation lies on the extension, it is the wall
    on_wall = project_model(
        PSMHypothesis(0, [Wall.through(5, np.array([3.0, -6.0]), np.array([3.0, 6.0]))]), t, CAM
    )
    seen = np.where(np.isfinite(on_wall.depth), on_wall.depth, 0.0).astype(np.float32)
    proj = project_model(h, t, CAM, observed_depth=seen, margin=0.1)
    assert ((proj.labels == WALL_BASE + 5) & ~segment)[:, 320].sum() > 100


def test_extension_stops_at_the_wall_it_meets_and_skips_open_floor() -> None:
    """With ``extensions`` (psm.extension), the indefinite end of the wall x = 3 (at y = 1)
    is painted on over the clutter in front of it only as far as a wall its line meets (at
    y = 0.5 here: left of image column 225, where y / x = 0.5 / 3 is seen), and nowhere over
    floor seen open on both sides of its line."""
    from psmscene.psm.extension import WallExtensions
    from psmscene.psm.model import Endpoint, WallSegment

    t = _camera()
    w = Wall.through(5, np.array([3.0, 1.0]), np.array([3.0, 6.0]))
    seg = w.segments[0]
    w.segments = [WallSegment(Endpoint(seg.start.t, EndpointType.INDEFINITE), seg.end)]
    h = PSMHypothesis(0, [w])
    clutter = Wall.through(9, np.array([2.5, -9.0]), np.array([2.5, 9.0]))
    front = project_model(PSMHypothesis(0, [clutter]), t, CAM).depth
    seen = np.where(np.isfinite(front), front, 0.0).astype(np.float32)
    segment = project_model(h, t, CAM).labels == WALL_BASE + 5

    def painted(extensions: WallExtensions | None) -> np.ndarray:
        proj = project_model(h, t, CAM, observed_depth=seen, margin=0.1, extensions=extensions)
        return (proj.labels == WALL_BASE + 5) & ~segment

    free = painted(None)
    assert free.any(axis=0)[600:].all()  # on across the whole image to the right
    t_meet = -math.sin(w.alpha) * 3.0 + math.cos(w.alpha) * 0.5  # along-line y = 0.5
    stopped = painted(WallExtensions(stops={5: (t_meet, math.inf)}))
    cols = np.flatnonzero(stopped.any(axis=0))
    assert len(cols) > 50 and cols.max() <= 225 and (stopped <= free).all()
    t_end = w.segments[0].start.t
    assert not painted(WallExtensions(open_spans={5: [(t_end - 20.0, t_end)]})).any()
    # open only from 1.5 m past the end on: the first 1.5 m (to y = -0.5) stay painted
    part = painted(WallExtensions(open_spans={5: [(t_end - 20.0, t_end - 1.5)]}))
    assert part.any() and (part <= free).all() and part.sum() < free.sum()


def _project_model_arrays(h, world_from_camera, camera, stride=1, observed_depth=None, margin=0.1):
    """The array formulation project_model had before its numba kernel (the reference)."""
    from psmscene.camera import cached_pixel_rays

    rx, ry = cached_pixel_rays(camera, stride)
    r = world_from_camera[:3, :3].astype(np.float32)
    o = world_from_camera[:3, 3]
    dx = r[0, 0] * rx + r[0, 1] * ry + r[0, 2]
    dy = r[1, 0] * rx + r[1, 1] * ry + r[1, 2]
    dz = r[2, 0] * rx + r[2, 1] * ry + r[2, 2]
    best = np.full(rx.shape, np.inf, dtype=np.float32)
    labels = np.zeros(rx.shape, dtype=np.uint16)
    with np.errstate(divide="ignore", invalid="ignore"):
        tg = np.float32(-o[2]) / dz
        hit = (dz < 0) & (tg > 0)
        best[hit] = tg[hit]
        labels[hit] = GROUND
        for w in h.walls:
            ca, sa = math.cos(w.alpha), math.sin(w.alpha)
            tw = np.float32(w.d - (ca * o[0] + sa * o[1])) / (ca * dx + sa * dy)
            ok = (tw > 0) & (tw < best)
            along = np.float32(-sa * o[0] + ca * o[1]) + tw * (-sa * dx + ca * dy)
            inside = np.zeros_like(ok)
            for s in w.segments:
                inside |= (along >= s.start.t) & (along <= s.end.t)
            ok &= inside
            best[ok] = tw[ok]
            labels[ok] = WALL_BASE + w.id
        if observed_depth is not None:
            z_obs = observed_depth[::stride, ::stride]
            for w in h.walls:
                first, last = w.segments[0].start, w.segments[-1].end
                open_lo = first.type is EndpointType.INDEFINITE
                open_hi = last.type is EndpointType.INDEFINITE
                if not (open_lo or open_hi):
                    continue
                ca, sa = math.cos(w.alpha), math.sin(w.alpha)
                tw = np.float32(w.d - (ca * o[0] + sa * o[1])) / (ca * dx + sa * dy)
                along = np.float32(-sa * o[0] + ca * o[1]) + tw * (-sa * dx + ca * dy)
                beyond = np.zeros(tw.shape, dtype=bool)
                if open_lo:
                    beyond |= along < first.t
                if open_hi:
                    beyond |= along > last.t
                ok = beyond & (tw > 0) & (tw < best) & (z_obs > 0) & (z_obs <= tw + margin)
                ok &= z_obs - tw < best - z_obs
                best[ok] = tw[ok]
                labels[ok] = WALL_BASE + w.id
    return labels, best, dz


def test_ray_cast_kernel_is_bit_identical_to_the_array_formulation() -> None:
    """The numba ray cast gives exactly the labels and depths of the NumPy expressions it
    replaced (float32 throughout, Python and NumPy scalars compared as NumPy would)."""
    from psmscene.psm.model import Endpoint, WallSegment

    rng = np.random.default_rng(3)
    cam = CameraIntrinsics(160, 120, 147.0, 147.0, 79.5, 59.5)
    types = list(EndpointType)
    for trial in range(12):
        walls = []
        for k in range(int(rng.integers(0, 5))):
            cuts = np.sort(rng.uniform(-6.0, 6.0, size=2 * int(rng.integers(1, 4))))
            as_numpy = trial % 2 == 0  # endpoint t as np.float64 (strong) or float (weak)
            segs = [
                WallSegment(
                    Endpoint(cuts[i] if as_numpy else float(cuts[i]), types[int(rng.integers(3))]),
                    Endpoint(
                        cuts[i + 1] if as_numpy else float(cuts[i + 1]), types[int(rng.integers(3))]
                    ),
                )
                for i in range(0, len(cuts), 2)
            ]
            alpha = float(rng.uniform(-math.pi / 2, math.pi / 2))
            walls.append(Wall(k, alpha, float(rng.uniform(-4.0, 4.0)), np.zeros((2, 2)), segs))
        h = PSMHypothesis(0, walls)
        n = np.array([0.0, -math.cos(0.26), -math.sin(0.26)])
        g = GroundPlane(n, 0.8, np.zeros((1, 1), bool), 1)
        pose = Pose2(
            float(rng.uniform(-2, 2)), float(rng.uniform(-2, 2)), float(rng.uniform(-3, 3))
        )
        t = world_from_camera(g, pose)
        depth = rng.uniform(0.0, 8.0, size=(cam.height, cam.width)).astype(np.float32)
        depth[rng.random(depth.shape) < 0.2] = 0.0
        margin = 0.1 if trial % 3 else np.float64(0.1)
        for observed in (None, depth):
            want = _project_model_arrays(h, t, cam, 1, observed, margin)
            got = project_model(h, t, cam, 1, observed, margin)
            assert np.array_equal(got.labels, want[0])
            assert np.array_equal(got.depth, want[1])
            assert np.array_equal(got.height_rate, want[2])

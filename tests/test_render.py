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

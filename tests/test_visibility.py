import math

import numpy as np
import pytest

from psmscene.config import VisibilityConfig
from psmscene.geometry import Pose2
from psmscene.psm.model import EndpointType, PSMHypothesis, Wall
from psmscene.psm.visibility import visible_from_pose, visible_walls

O = EndpointType.OCCLUDING
FOV = math.radians(57.0)
N_RAYS = VisibilityConfig().n_rays


def test_wall_behind_another_is_not_visible() -> None:
    front = Wall.through(0, (3.0, -3.0), (3.0, 3.0), O, O)
    behind = Wall.through(1, (5.0, -1.0), (5.0, 1.0), O, O)
    h = PSMHypothesis(0, [front, behind])
    vis = visible_walls(h, np.zeros(2), 0.0, FOV, 8.0, N_RAYS)
    assert vis.wall_ids == [0]
    assert vis.count == 1
    # every ray hits the front wall at 3 / cos(angle)
    np.testing.assert_allclose(vis.ray_distance, 3.0 / np.cos(vis.ray_angles), rtol=1e-9)
    assert set(vis.ray_wall.tolist()) == {0}


def test_wall_behind_a_gap_is_seen_through_it() -> None:
    left = Wall.through(0, (3.0, 0.5), (3.0, 3.0), O, O)
    right = Wall.through(1, (3.0, -3.0), (3.0, -0.5), O, O)
    behind = Wall.through(2, (5.0, -2.0), (5.0, 2.0), O, O)
    h = PSMHypothesis(0, [left, right, behind])
    vis = visible_walls(h, np.zeros(2), 0.0, FOV, 8.0, n_rays=129)
    assert vis.wall_ids == [0, 1, 2]
    # the far wall is seen only through the gap: its y on the map within +-0.5 * 5/3
    t_lo, t_hi = vis.intervals[2]
    ys = behind.point(np.array([t_lo, t_hi]))[:, 1]
    assert np.abs(ys).max() <= 0.5 * 5.0 / 3.0 + 1e-9
    assert np.abs(ys).max() > 0.5 * 5.0 / 3.0 - 0.1


def test_corridor() -> None:
    """Camera at the origin looking down a corridor of half-width 1 along +x."""
    left = Wall.through(0, (-1.0, 1.0), (20.0, 1.0), O, O)
    right = Wall.through(1, (-1.0, -1.0), (20.0, -1.0), O, O)
    end = Wall.through(2, (4.0, -1.0), (4.0, 1.0), O, O)
    max_range = 5.0
    # without the end wall: both side walls, central rays see nothing within range
    vis = visible_walls(PSMHypothesis(0, [left, right]), np.zeros(2), 0.0, FOV, max_range, N_RAYS)
    assert vis.wall_ids == [0, 1]
    central = np.abs(vis.ray_angles) < math.atan2(1.0, math.sqrt(max_range**2 - 1.0))
    assert np.all(vis.ray_wall[central] == -1)
    assert np.all(np.isinf(vis.ray_distance[central]))
    assert np.all(np.isnan(vis.ray_t[central]))
    # the visible stretch of the left wall starts where the edge ray meets it
    xs = left.point(np.array(vis.intervals[0]))[:, 0]
    assert xs.min() == pytest.approx(1.0 / math.tan(FOV / 2.0), abs=1e-9)
    assert xs.max() <= math.sqrt(max_range**2 - 1.0) + 1e-9
    # with the end wall in range, it takes the central rays
    vis = visible_walls(
        PSMHypothesis(0, [left, right, end]), np.zeros(2), 0.0, FOV, max_range, N_RAYS
    )
    assert vis.wall_ids == [0, 1, 2]
    assert np.all(vis.ray_wall[central] == 2)
    # out of range, it is not visible
    far = Wall.through(2, (6.0, -1.0), (6.0, 1.0), O, O)
    vis = visible_walls(
        PSMHypothesis(0, [left, right, far]), np.zeros(2), 0.0, FOV, max_range, N_RAYS
    )
    assert vis.wall_ids == [0, 1]


def test_walls_behind_the_camera_or_outside_the_view_are_not_visible() -> None:
    back = Wall.through(0, (-3.0, -3.0), (-3.0, 3.0), O, O)
    side = Wall.through(1, (-1.0, 3.0), (0.5, 3.0), O, O)  # left of the 57 degree view
    vis = visible_walls(PSMHypothesis(0, [back, side]), np.zeros(2), 0.0, FOV, 8.0, N_RAYS)
    assert vis.count == 0 and vis.intervals == {}
    vis = visible_walls(PSMHypothesis(0, []), np.zeros(2), 0.0, FOV, 8.0, N_RAYS)
    assert vis.count == 0 and vis.ray_wall.shape == (64,)


def test_visible_from_pose_uses_the_pose_and_config() -> None:
    wall = Wall.through(0, (-3.0, 5.0), (3.0, 5.0), O, O)
    h = PSMHypothesis(0, [wall])
    cfg = VisibilityConfig(n_rays=16, max_range=6.0)
    vis = visible_from_pose(h, Pose2(0.0, 1.0, math.pi / 2), FOV, cfg)
    assert vis.wall_ids == [0] and len(vis.ray_angles) == 16
    np.testing.assert_allclose(vis.ray_distance, 4.0 / np.cos(vis.ray_angles - math.pi / 2))
    vis = visible_from_pose(h, Pose2(0.0, 1.0, -math.pi / 2), FOV, cfg)
    assert vis.count == 0

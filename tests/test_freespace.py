import math

import numpy as np
from map_scenes import Surface, observe

from psmscene.config import FreeSpaceConfig
from psmscene.psm.freespace import build_profile, rays_through_segment, violated_intervals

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

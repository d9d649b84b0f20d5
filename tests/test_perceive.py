"""Stage 1 (perceive.Perception): one path for run, track and features (paper II-A, II-B, II-D)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from psmscene.config import Config
from psmscene.frames import CameraIntrinsics, VerticalPlaneFeature
from psmscene.io.sequence import open_sequence
from psmscene.perceive import Perception, annotate_vertical_extent
from psmscene.synth.cache import cached_scene

CAM = CameraIntrinsics(640, 480, 525.0, 525.0, 319.5, 239.5)


def test_vertical_extent_of_a_wall_ahead() -> None:
    """A level camera h above the ground sees a plane d ahead up to h + d cy / fy."""
    h, d = 0.8, 3.0
    world_from_camera = np.eye(4)
    world_from_camera[:3, :3] = [[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]
    world_from_camera[:3, 3] = [0.0, 0.0, h]
    z = np.linspace(0.0, 2.0, 101, dtype=np.float32)
    pts = np.stack([np.full_like(z, d), np.zeros_like(z), z], axis=1)
    f = VerticalPlaneFeature(0.0, d, np.array([d, -0.5]), np.array([d, 0.5]), pts)
    annotate_vertical_extent([f], world_from_camera, CAM)
    assert f.top == pytest.approx(float(np.partition(z, 98)[98]))
    assert f.visible_top == pytest.approx(h + d * CAM.cy / CAM.fy)


def test_track_and_perceive_give_the_same_poses() -> None:
    seq = cached_scene("corner", seed=0, frames=30)
    frames = list(itertools.takewhile(lambda f: f.index < 6, open_sequence(seq)))
    tracking, perceiving = Perception(Config()), Perception(Config())
    for frame in frames:
        t = tracking.track(frame)
        p = perceiving.perceive(frame)
        assert np.array_equal(t.world_from_camera, p.world_from_camera)
        assert t.pose.pose == p.pose.pose and t.ground.height == p.ground.height
        assert set(p.timings) == {"backproject", "ground", "pose", "features"}
        assert all(not math.isnan(v.visible_top) for v in p.features.vertical)

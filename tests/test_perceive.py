"""Stage 1 (perceive.Perception): one path for run, track and features (paper II-A, II-B, II-D)."""

from __future__ import annotations

import itertools
import math

import numpy as np

from psmscene.config import Config
from psmscene.frames import CameraIntrinsics
from psmscene.io.sequence import open_sequence
from psmscene.perceive import Perception
from psmscene.synth.cache import cached_scene

CAM = CameraIntrinsics(640, 480, 525.0, 525.0, 319.5, 239.5)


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

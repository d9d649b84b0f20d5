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


def test_a_frozen_frame_keeps_the_previous_pose_and_model() -> None:
    from dataclasses import replace

    from psmscene.interpret import Interpreter

    seq = cached_scene("corner", seed=0, frames=30)
    frames = list(itertools.takewhile(lambda f: f.index < 12, open_sequence(seq)))
    # a driver that froze for frames 4-7: it repeats frame 3's images under new stamps
    frozen = [
        replace(frames[3], index=f.index, stem=f.stem, timestamp=f.timestamp)
        if 4 <= f.index <= 7
        else f
        for f in frames
    ]
    clean = [c.pose.pose for c in map(Interpreter(Config()).step, frames)]
    interp = Interpreter(Config())
    got = [interp.step(f, labels=f.index in (0, 6, 10)) for f in frozen]
    for i in range(4, 8):
        assert got[i].pose.pose == got[3].pose.pose  # exactly: not tracked
        assert got[i].filter is got[3].filter  # the model is not updated by a repeat
        assert got[i].stem == frames[i].stem and got[i].index == i
    labels = got[6].plane_labels
    assert labels is not None and (labels == 1).any() and (labels >= 100).any()
    # after the freeze the tracker picks up from frame 3 and the pose rejoins the clean run's
    a, b = got[10].pose.pose, clean[10]
    assert math.hypot(a.x - b.x, a.y - b.y) < 0.03 and abs(a.theta - b.theta) < 0.02
    # with the rule off the repeats are tracked (and the model stepped) like any frame
    cfg = Config()
    cfg.pose.skip_repeated = False
    off = Interpreter(cfg)
    naive = [off.step(f) for f in frozen]
    assert naive[5].filter is not naive[3].filter


def test_a_burst_of_depth_noise_does_not_change_the_model() -> None:
    from dataclasses import replace

    from psmscene.interpret import Interpreter

    seq = cached_scene("corner", seed=0, frames=30)
    frames = list(itertools.takewhile(lambda f: f.index < 12, open_sequence(seq)))
    rng = np.random.default_rng(0)

    def noisy(f):  # 5 cm of depth noise, as a failing sensor would give
        d = f.depth + rng.normal(0.0, 0.05, f.depth.shape).astype(np.float32)
        return replace(f, depth=np.where(f.depth > 0, np.maximum(d, 0.01), 0).astype(np.float32))

    burst = [noisy(f) if 5 <= f.index <= 8 else f for f in frames]
    clean = [c.pose.pose for c in map(Interpreter(Config()).step, frames)]
    interp = Interpreter(Config())
    got = [interp.step(f, labels=f.index == 6) for f in burst]
    assert [r.noisy for r in got] == [5 <= i <= 8 for i in range(12)]
    for i in range(5, 9):
        assert got[i].filter is got[4].filter  # the model is not changed by a noisy frame
        assert got[i].extra_noise > 0.03
    labels = got[6].scene_labels
    assert labels is not None and (labels == 1).any() and (labels >= 100).any()
    for i in range(5, 12):  # the poses, tracked with the noise allowed for, stay on course
        a, b = got[i].pose.pose, clean[i]
        assert math.hypot(a.x - b.x, a.y - b.y) < 0.03 and abs(a.theta - b.theta) < 0.02
    assert got[9].filter is not got[4].filter  # the next clean frame steps the filter
    cfg = Config()
    cfg.grid.noisy_depth_ratio = 0.0  # off: every frame steps the filter
    off = Interpreter(cfg)
    assert not any(off.step(f).noisy for f in burst)


def test_the_line_fit_allows_for_the_measured_depth_noise() -> None:
    """Perception measures the depth noise the line fit allows for (features.line_noise_*):
    about the model's for a sensor like the model, clearly above it for a noisier one;
    nothing with line_inlier_follows_noise off."""
    from types import SimpleNamespace

    from test_extract import CAMERA, Scene, render

    from psmscene.camera import backproject

    scene = Scene(walls=[((4.6, 3.0), (4.6, -3.0))])
    levels = {}
    for scale in (1.0, 1.6):
        depth, _ = render(scene, seed=2, noise_scale=scale)
        located = SimpleNamespace(points=backproject(depth, CAMERA, Config().grid.stride))
        perception = Perception(Config())
        for _ in range(3):
            perception.measure_line_noise(located)  # type: ignore[arg-type]
        levels[scale] = perception.line_noise.level
    assert levels[1.0] < 1.0 < 1.1 < levels[1.6]
    assert 1.4 < levels[1.6] / levels[1.0] < 1.8
    off = Perception(Config.from_dict({"features": {"line_inlier_follows_noise": False}}))
    off.measure_line_noise(located)  # type: ignore[arg-type]
    assert math.isnan(off.line_noise.level)

"""End-to-end ground check on the project's synthetic scenes (gt/mount.json, gt/scene label 1).

The scenes are rendered once into the cache.
"""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

from psmscene.camera import backproject
from psmscene.config import GroundConfig
from psmscene.ground import GroundEstimator, normal_from_pitch_roll
from psmscene.io.sequence import open_sequence
from psmscene.synth import cache as synth_cache
from psmscene.synth import scenes as synth_scenes

FRAMES = 10
STRIDE = 2


@pytest.mark.slow
@pytest.mark.parametrize("name", synth_scenes.scene_names())
def test_ground_on_synthetic_scene(name: str) -> None:
    path = synth_cache.cached_scene(name, frames=FRAMES)
    mount = json.loads((path / "gt" / "mount.json").read_text())
    n_true = normal_from_pitch_roll(mount["pitch"], mount["roll"])
    est = GroundEstimator(GroundConfig(), STRIDE)
    precision, recall = [], []
    for frame in open_sequence(path).frames():
        g = est.estimate(frame, backproject(frame.depth, frame.camera, STRIDE))
        assert g.measured
        assert abs(g.height - mount["height"]) < 0.01
        cos = min(1.0, float(g.normal_camera @ n_true))
        assert math.degrees(math.acos(cos)) < 0.5
        assert abs(g.pitch - mount["pitch"]) < math.radians(0.5)
        assert abs(g.roll - mount["roll"]) < math.radians(0.5)
        label = cv2.imread(str(path / "gt" / "scene" / f"{frame.stem}.png"), cv2.IMREAD_UNCHANGED)
        truth = label[::STRIDE, ::STRIDE] == 1
        hit = np.count_nonzero(g.mask & truth)
        precision.append(hit / max(1, np.count_nonzero(g.mask)))
        recall.append(hit / max(1, np.count_nonzero(truth)))
    assert np.median(precision) >= 0.99 and min(precision) >= 0.98
    assert np.median(recall) >= 0.97 and min(recall) >= 0.95

"""The ceiling (issue 10): found in view, estimated over frames, labelled 3 where it is seen."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from psmscene.config import Config, FeatureConfig
from psmscene.features.extract import detect_ceiling
from psmscene.frames import CEILING, WALL_BASE, GroundPlane
from psmscene.interpret import Interpreter
from psmscene.io.recorder import Recorder
from psmscene.io.sequence import open_sequence
from psmscene.psm.ceiling import CeilingEstimate
from psmscene.synth import write_sequence
from psmscene.synth.random_scenes import random_scene

LEVEL = np.array([[0.0, 0.0, 1.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 1.0],
                  [0.0, 0.0, 0.0, 1.0]])  # fmt: skip  # level camera 1 m up, looking along x


def _room_points(ceiling: float, rng: np.random.Generator, noise: float = 0.01) -> np.ndarray:
    """A (200, 200, 3) camera-frame cloud: a wall 4 m ahead from the floor to ``ceiling``
    and the ceiling in front of it (world: x ahead, z up; camera 1 m above the ground)."""
    ys = np.linspace(-2.0, 2.0, 200)
    wall = [(4.0, y, z) for z in np.linspace(0.0, ceiling, 100) for y in ys]
    top = [(x, y, ceiling) for x in np.linspace(1.5, 4.0, 100) for y in ys]
    pts = np.array(wall + top)
    pts[:, 2] += rng.normal(0.0, noise, len(pts))
    cam = (np.linalg.inv(LEVEL) @ np.c_[pts, np.ones(len(pts))].T).T[:, :3]
    return cam.reshape(200, 200, 3).astype(np.float32)


def test_a_ceiling_in_view_is_found_within_two_centimetres() -> None:
    grid = _room_points(2.7, np.random.default_rng(0))
    valid = np.ones(grid.shape[:2], dtype=bool)
    ground = GroundPlane(np.array([0.0, -1.0, 0.0]), 1.0, np.zeros((200, 200), bool), stride=2)
    found = detect_ceiling(grid, valid, ground, LEVEL, FeatureConfig())
    assert found is not None and abs(found - 2.7) < 0.02
    assert detect_ceiling(grid[100:], valid[100:], ground, LEVEL, FeatureConfig()) is not None
    assert detect_ceiling(grid[:100], valid[:100], ground, LEVEL, FeatureConfig()) is None


def test_a_table_underside_seen_from_a_low_camera_is_not_a_ceiling() -> None:
    """A horizontal plane 0.75 m up, seen from 0.4 m, holding most points above the camera."""
    xs, ys = np.meshgrid(np.linspace(0.5, 1.5, 200), np.linspace(-0.6, 0.6, 200))
    world = np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, 0.75)], axis=1)
    low = LEVEL.copy()
    low[2, 3] = 0.4
    cam = (np.linalg.inv(low) @ np.c_[world, np.ones(len(world))].T).T[:, :3]
    grid = cam.reshape(200, 200, 3).astype(np.float32)
    ground = GroundPlane(np.array([0.0, -1.0, 0.0]), 0.4, np.zeros((200, 200), bool), stride=2)
    assert detect_ceiling(grid, np.ones((200, 200), bool), ground, low, FeatureConfig()) is None


def test_the_estimate_waits_for_enough_frames_and_takes_the_median() -> None:
    est = CeilingEstimate(min_detections=3)
    for h in (2.70, None, 2.72):
        est.add(h)
    assert est.height is None  # two detections
    est.add(3.50)  # one outlier frame
    assert est.height == pytest.approx(2.72)  # the middle one, not pulled up


@pytest.mark.slow
def test_a_run_labels_the_seen_ceiling_3_and_not_the_walls(tmp_path: Path) -> None:
    """A randomised junction whose level camera sees the ceiling: labels 3 appear, lie where
    the truth has no wall or ground (the ceiling is 0 in gt), and the model reports it."""
    seq = tmp_path / "seq"
    scene = random_scene(1, "junction")
    write_sequence(scene, seq, frames=21)
    interp = Interpreter(Config())
    rec = Recorder(tmp_path / "out", interp.cfg, name="junction")
    for f in itertools.takewhile(lambda f: f.index < 21, open_sequence(seq)):
        rec.add(interp.step(f, labels=f.index % 10 == 0))
    rec.close(interp.finish())
    doc = json.loads((tmp_path / "out" / "interpretation.json").read_text())
    assert doc["ceiling"]["height"] == pytest.approx(scene.world.ceiling_height, abs=0.03)
    stem = sorted(p.name for p in (tmp_path / "out" / "labels" / "plane").iterdir())[-1]
    plane = cv2.imread(str(tmp_path / "out" / "labels" / "plane" / stem), cv2.IMREAD_UNCHANGED)
    truth = cv2.imread(str(seq / "gt" / "plane" / stem), cv2.IMREAD_UNCHANGED)
    ceiling = plane == CEILING
    assert ceiling.sum() > 1000
    assert np.mean(truth[ceiling] == 0) > 0.98  # the ceiling, not a wall or the ground
    assert np.mean(plane[truth >= WALL_BASE] == CEILING) < 0.005

"""Wall loss (psmscene.evaluation.wallloss): which walls count as in view, which as lost."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from psmscene.evaluation.wallloss import wall_loss, walls_in_view

H, W = 40, 50


def _sequence(root: Path, frames: int, plane: np.ndarray, scene: np.ndarray, pred: np.ndarray):
    """A sequence of ``frames`` identical frames with these truths, and a run's labels."""
    seq, out = root / "seq", root / "out"
    for d in (seq / "gt" / "plane", seq / "gt" / "scene", out / "labels" / "plane"):
        d.mkdir(parents=True)
    stems = [f"{i / 15:.6f}" for i in range(frames)]
    (seq / "rgb.txt").write_text("# t file\n" + "".join(f"{s} rgb/{s}.png\n" for s in stems))
    for s in stems:
        cv2.imwrite(str(seq / "gt" / "plane" / f"{s}.png"), plane)
        cv2.imwrite(str(seq / "gt" / "scene" / f"{s}.png"), scene)
        cv2.imwrite(str(out / "labels" / "plane" / f"{s}.png"), pred)
    return seq, out


def test_a_wall_seen_only_behind_clutter_beyond_the_range_is_not_in_view(tmp_path: Path) -> None:
    # a pillar (clutter in gt/scene) covers 30 % of the image; in gt/plane its upper part
    # is wall 100, which lies beyond the sensor's range and has no pixel of its own
    plane = np.zeros((H, W), np.uint8)
    scene = np.zeros((H, W), np.uint8)
    plane[20:, :] = scene[20:, :] = 1  # floor
    plane[5:20, 10:30] = 100  # what the renderer knows stands behind the pillar
    scene[5:20, 10:30] = 2  # what the camera sees: the pillar
    pred = plane.copy()
    pred[5:20, 10:30] = 1  # the run draws the floor behind it (it cannot know the wall)
    seq, out = _sequence(tmp_path, 21, plane, scene, pred)
    assert wall_loss(walls_in_view(seq, out)) == (0, 0)  # never seen: not in view
    assert wall_loss(walls_in_view(seq, out, in_view="plane")) == (2, 2)  # the old count


def test_a_visible_wall_labelled_clutter_is_lost(tmp_path: Path) -> None:
    plane = np.ones((H, W), np.uint8)
    plane[:20, :] = 101
    scene = plane.copy()
    pred = plane.copy()
    pred[:20, :30] = 2  # 60 % of the wall labelled clutter
    seq, out = _sequence(tmp_path, 21, plane, scene, pred)
    rows = walls_in_view(seq, out)
    assert [r.frame for r in rows] == [0, 10, 20]
    assert [r.eligible for r in rows] == [False, True, True]  # seen in 10 frames by frame 10
    assert rows[1].visible == rows[1].pixels == 20 * W and rows[1].share == pytest.approx(0.4)
    assert wall_loss(rows) == (2, 2)
    with pytest.raises(ValueError):
        walls_in_view(seq, out, in_view="scene")


def test_a_missing_truth_image_is_named(tmp_path: Path) -> None:
    plane = np.ones((H, W), np.uint8)
    seq, out = _sequence(tmp_path, 3, plane, plane, plane)
    gone = sorted((seq / "gt" / "scene").iterdir())[1]
    gone.unlink()
    with pytest.raises(FileNotFoundError, match=gone.name):
        walls_in_view(seq, out)
    assert len(walls_in_view(seq, out, in_view="plane")) == 0  # gt/plane is all it needs

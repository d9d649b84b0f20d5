"""psmscene.evaluation.seen_bound: the Plane Accuracy a method that labels only walls it
has seen can reach at best (issue 10)."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from psmscene.evaluation.seen_bound import seen_wall_bound


def _sequence(root: Path, frames: list[tuple[np.ndarray, np.ndarray]]) -> Path:
    """A sequence folder with only what the bound reads: rgb.txt and gt/{plane,scene}."""
    for kind in ("plane", "scene"):
        (root / "gt" / kind).mkdir(parents=True)
    lines = []
    for i, (plane, scene) in enumerate(frames):
        stem = f"{i:.6f}"
        lines.append(f"{i}.0 rgb/{stem}.jpg")
        cv2.imwrite(str(root / "gt" / "plane" / f"{stem}.png"), plane.astype(np.uint16))
        cv2.imwrite(str(root / "gt" / "scene" / f"{stem}.png"), scene.astype(np.uint16))
    (root / "rgb.txt").write_text("\n".join(lines) + "\n")
    return root


def _halves(left: int, right: int) -> np.ndarray:
    img = np.full((4, 4), left, np.uint16)
    img[:, 2:] = right
    return img


def test_a_wall_hidden_behind_clutter_is_out_of_reach_until_it_is_seen(tmp_path: Path) -> None:
    """Wall 102 owns the right half of gt/plane, but a cabinet hides it (gt/scene: clutter)
    in frame 0; frame 1 shows it. Frame 0 can score at best 50 %, frame 1 100 %."""
    plane = _halves(101, 102)
    frames = [(plane, _halves(101, 2)), (plane, _halves(101, 102))]
    seq = _sequence(tmp_path / "seq", frames)
    assert seen_wall_bound(seq, label_every=1) == pytest.approx(0.75)


def test_a_wall_seen_in_an_unscored_frame_is_seen(tmp_path: Path) -> None:
    plane = _halves(101, 102)
    hidden, shown = _halves(101, 2), _halves(101, 102)
    seq = _sequence(tmp_path / "seq", [(plane, hidden), (plane, shown), (plane, hidden)])
    # frames 0 and 2 scored: 0.5 and, wall 102 seen in frame 1 though hidden again, 1.0
    assert seen_wall_bound(seq, label_every=2) == pytest.approx(0.75)


def test_unscored_pixels_and_the_floor_do_not_count_against_it(tmp_path: Path) -> None:
    plane = _halves(1, 103)
    plane[0, :] = 0  # not labelled in the truth: not scored
    scene = _halves(1, 2)  # the floor seen, wall 103 never
    seq = _sequence(tmp_path / "seq", [(plane, scene)])
    # 12 scored pixels: 6 floor, 6 of the unseen wall
    assert seen_wall_bound(seq, label_every=1) == pytest.approx(0.5)
    empty = _sequence(tmp_path / "empty", [(np.zeros((4, 4)), np.zeros((4, 4)))])
    assert math.isnan(seen_wall_bound(empty, label_every=1))

"""The failures of issue 10 ("what goes wrong"), each on a scene built to show it
(psmscene.synth.probe_scenes); scored against the scenes' exact ground truth.

Where today's method still fails, the test is a strict xfail that says what goes wrong; it
fails loudly (XPASS) once the method handles it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from psmscene.cli import main
from psmscene.evaluation.wallloss import walls_in_view
from psmscene.synth.cache import cached_probe_scene
from psmscene.synth.probe_scenes import PROBE_SCENES

pytestmark = pytest.mark.slow


def _run(name: str, tmp_path: Path) -> tuple[Path, Path, dict]:
    seq = cached_probe_scene(name)
    out = tmp_path / name
    assert main(["run", str(seq), "--out", str(out), "--quiet"]) == 0
    return seq, out, json.loads((out / "metrics.json").read_text())


def _world_walls(out: Path) -> list[np.ndarray]:
    """The segment end points ((K, 2), world frame) of each wall of the final model."""
    doc = json.loads((out / "interpretation.json").read_text())
    return [np.array([p for s in w["segments"] for p in (s["start"], s["end"])], dtype=float)
            for w in doc["walls"]]  # fmt: skip


def _has_wall_along(out: Path, p0: tuple[float, float], p1: tuple[float, float],
                    tol: float = 0.05) -> bool:  # fmt: skip
    """Some model wall lies within ``tol`` of the line p0-p1 (world frame of the run)."""
    a, b = np.asarray(p0, float), np.asarray(p1, float)
    u = (b - a) / np.linalg.norm(b - a)
    n = np.array([-u[1], u[0]])
    for pts in _world_walls(out):
        off = (pts - a) @ n
        if np.all(np.abs(off) < tol) and np.ptp((pts - a) @ u) > 0.5:
            return True
    return False


def test_probe_scenes_are_deterministic_and_distinct() -> None:
    a, b = PROBE_SCENES["shelf_beside_wall"](), PROBE_SCENES["shelf_beside_wall"]()
    assert a.world == b.world and a.pose(77) == b.pose(77)
    assert len({f().name for f in PROBE_SCENES.values()}) == len(PROBE_SCENES)


@pytest.fixture(scope="module")
def shelf_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict]:
    return _run("shelf_beside_wall", tmp_path_factory.mktemp("shelf"))


def test_the_wall_beyond_a_tall_shelf_is_not_lost(shelf_run: tuple[Path, Path, dict]) -> None:
    # frames 60-70 see the shelf's 1.3 m face first and 0.9 m of the wall past its end: the
    # longer, nearer face is not taken for furniture yet (hypotheses.recess_past_wall), so
    # the wall beyond is modelled beside it (before that rule: 89.8 % of its pixels at frame
    # 70); from frame 80 the wall is seen the longer and the face is furniture
    seq, out, _ = shelf_run
    left = [r for r in walls_in_view(seq, out) if r.wall == 100 and r.eligible]
    assert len(left) >= 4
    assert not [r.frame for r in left if r.lost], [(r.frame, round(r.share, 2)) for r in left]


def test_the_wall_behind_a_wardrobe_is_the_wall(shelf_run: tuple[Path, Path, dict]) -> None:
    out = shelf_run[1]
    # world frame = the first camera's local frame = the design frame (start at the origin)
    assert _has_wall_along(out, (2.0, -1.1), (8.0, -1.1))
    assert not _has_wall_along(out, (4.8, -0.79), (6.0, -0.79), tol=0.1)


def test_a_pillar_against_a_wall_is_clutter_not_a_wall(tmp_path: Path) -> None:
    seq, out, m = _run("pillar_against_wall", tmp_path)
    assert m["plane_accuracy"] >= 0.99 and m["scene_accuracy"] >= 0.97, m
    rows = walls_in_view(seq, out)
    assert not [r for r in rows if r.lost]
    # the pillar faces (0.45 m and 0.5 m in front of their walls) are not model walls
    start_x, start_y, start_yaw = 2.0, 1.2, math.radians(10.0)
    c, s = math.cos(-start_yaw), math.sin(-start_yaw)

    def local(x: float, y: float) -> tuple[float, float]:
        dx, dy = x - start_x, y - start_y
        return (c * dx - s * dy, s * dx + c * dy)

    for p0, p1 in (((5.55, 1.98), (5.55, 2.42)), ((3.35, 4.5), (3.85, 4.5))):
        assert not _has_wall_along(out, local(*p0), local(*p1), tol=0.1)


def test_a_wall_is_a_wall_again_after_the_robot_turned_away_and_back(tmp_path: Path) -> None:
    seq, out, m = _run("wall_after_turn", tmp_path)
    rows = walls_in_view(seq, out)
    assert not [r for r in rows if r.lost], [(r.frame, r.wall, r.share) for r in rows if r.lost]
    # the wall faced first (x = 7) is in view at the start and again after the return
    faced = sorted({r.frame for r in rows if r.wall == 101 and r.eligible})
    assert faced and faced[0] <= 60 and faced[-1] >= 150, faced
    assert m["plane_accuracy"] >= 0.98


def test_a_long_drive_does_not_decay(tmp_path: Path) -> None:
    _, _, m = _run("long_corridor", tmp_path)
    plane = np.array([f["plane_accuracy"] for f in m["per_frame"]])
    third = len(plane) // 3
    assert len(plane) == 30
    assert plane[-third:].mean() >= plane[:third].mean() - 0.01, plane.round(3)
    assert plane.min() >= 0.95 and m["scene_accuracy"] >= 0.97, plane.round(3)

"""The randomised scene family (synth/random_scenes.py): deterministic, collision-free, exact truth."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from psmscene.cli import main
from psmscene.errors import ConfigError
from psmscene.synth import verify_sequence
from psmscene.synth.random_scenes import (
    FAMILIES,
    ROBOT_CLEARANCE,
    PathPiece,
    ScriptedPath,
    _segment_distance,
    random_scene,
)


@pytest.mark.parametrize("family", [*FAMILIES, "mixed"])
def test_same_seed_same_scene_other_seed_other_scene(family: str) -> None:
    a, b, c = random_scene(5, family), random_scene(5, family), random_scene(6, family)
    assert json.dumps(a.world.to_json()) == json.dumps(b.world.to_json())
    assert a.mount == b.mount and a.camera == b.camera and a.sensor == b.sensor
    assert json.dumps(a.world.to_json()) != json.dumps(c.world.to_json())


@pytest.mark.parametrize("family", FAMILIES)
def test_the_robot_never_drives_into_a_wall_or_an_object(family: str) -> None:
    for seed in range(8):
        sc = random_scene(seed, family)
        xy = np.array(
            [sc.pose(i).apply(np.zeros((1, 2)))[0] for i in range(sc.frames)], dtype=np.float64
        )
        segs = np.array(
            [(*s.start, *s.end) for w in sc.world.walls for s in w.segments], dtype=np.float64
        )
        assert _segment_distance(xy, segs).min() >= ROBOT_CLEARANCE - 1e-6, (family, seed)
        for obj in sc.world.clutter:
            assert obj.footprint_distance(xy).min() >= ROBOT_CLEARANCE - 1e-6, (family, seed)
        first = sc.pose(0)
        assert np.allclose([first.x, first.y, first.theta], 0.0)  # world = first local frame


def test_the_family_covers_what_the_suite_needs() -> None:
    """Over 40 seeds of each family: mounts, pitches and contents span the issue's ranges."""
    kinds: set[str] = set()
    heights, pitches, ranges = [], [], []
    for family in FAMILIES:
        for seed in range(40):
            sc = random_scene(seed, family)
            kinds |= {c.kind for c in sc.world.clutter}
            heights.append(sc.mount.height)
            pitches.append(math.degrees(sc.mount.pitch))
            ranges.append(sc.sensor.max_range)
    assert {"shelf", "wardrobe", "fridge", "pillar", "partition", "person", "boxes"} <= kinds
    assert {"table", "sofa", "bed", "chair", "bin"} <= kinds
    assert 0.4 <= min(heights) < 0.6 and 1.2 < max(heights) <= 1.4
    assert 0.0 <= min(pitches) < 3.0 and 17.0 < max(pitches) <= 20.0
    assert 3.5 <= min(ranges) < 4.0 and 7.5 < max(ranges) <= 8.0


def test_a_spin_in_place_turns_without_moving() -> None:
    path = ScriptedPath([PathPiece("spin", 2.0, angle=1.0), PathPiece("drive", 2.0, 1.0)])
    mid = path.pose(1.0)
    assert math.hypot(mid.x, mid.y) < 1e-12 and 0.0 < mid.theta < 1.0
    end = path.pose(4.0)
    assert end.theta == pytest.approx(1.0)
    assert math.hypot(end.x, end.y) == pytest.approx(1.0)
    assert path.arc_length(4.0) == pytest.approx(1.0)


def test_an_unknown_family_is_a_clear_error() -> None:
    with pytest.raises(ConfigError, match="unknown family 'kitchen'"):
        random_scene(0, "kitchen")


@pytest.mark.slow
def test_a_rendered_random_scene_passes_the_truth_self_test(tmp_path: Path) -> None:
    out = tmp_path / "seq"
    args = ["synth", "--random", "3", "--family", "junction", "--frames", "3", "--out", str(out)]
    assert main(args) == 0
    meta = json.loads((out / "gt" / "synth.json").read_text())
    assert meta["scene"] == "random-junction-3" and meta["frames"] == 3
    report = verify_sequence(out)
    assert report.ok, report.summary()
    psm = json.loads((out / "gt" / "psm.json").read_text())
    assert len(psm["walls"]) >= 4

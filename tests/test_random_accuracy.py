"""Accuracy floors on randomised scenes of the development range (issue 10): every family,
30 frames (3 scored), scored like the suite benchmark (CONTRACT.md section 3).

The passing seeds are regression guards. The ``xfail(strict=True)`` cases are known failures
of today's method, each on a scene that shows one (issue 10, "what goes wrong"); they fail
loudly (XPASS) once the method handles them, and then become floors.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from psmscene.cli import main
from psmscene.synth.cache import cached_random_scene

FRAMES = 30
FLOOR = 0.94  # Plane and Scene Accuracy; these scenes score 0.96-1.00 today

KNOWN = {
    ("junction", 1): "a near, low-texture side wall is not modelled in the first frames",
}


def _score(family: str, seed: int, tmp_path: Path) -> tuple[float, float]:
    seq = cached_random_scene(seed, family, FRAMES)
    out = tmp_path / "out"
    assert main(["run", str(seq), "--out", str(out), "--quiet"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["frames_scored"] == 3
    return m["plane_accuracy"], m["scene_accuracy"]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("family", "seed"),
    [
        ("corridor", 0),
        ("corridor", 1),  # a wardrobe beside the wall (hypotheses.furniture_candidates)
        ("corridor", 2),
        ("junction", 0),
        ("room", 0),
        ("room", 2),
        ("hall", 0),
        ("hall", 2),
    ],
)
def test_randomised_scenes_stay_above_the_floor(family: str, seed: int, tmp_path: Path) -> None:
    plane, scene = _score(family, seed, tmp_path)
    assert plane >= FLOOR and scene >= FLOOR, (plane, scene)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("family", "seed"),
    [
        pytest.param(f, s, marks=pytest.mark.xfail(strict=True, reason=why))
        for (f, s), why in KNOWN.items()
    ],
)
def test_known_failures_of_the_method(family: str, seed: int, tmp_path: Path) -> None:
    plane, scene = _score(family, seed, tmp_path)
    assert plane >= FLOOR and scene >= FLOOR, (plane, scene)


@pytest.mark.slow
def test_a_wall_seen_down_a_side_corridor_is_modelled_from_the_start(tmp_path: Path) -> None:
    """Development junction-4: the far wall of the side corridor (true wall 3, a tenth of
    the image) is seen from frame 0. Its hypothesis leaves a small point set on the main
    wall's line past the corner unexplained; with the paper's per-kind coverage that one
    point set outweighed the 1.2 m wall and the wall stayed out of the MAP until frame 15
    (2 % of its pixels labelled wall at frame 10). Pooled coverage
    (``likelihood.pooled_coverage``) weighs the point set by its size."""
    from psmscene.evaluation.wallloss import walls_in_view

    seq = cached_random_scene(4, "junction", 11)
    out = tmp_path / "out"
    assert main(["run", str(seq), "--out", str(out), "--quiet"]) == 0
    row = next(r for r in walls_in_view(seq, out) if r.frame == 10 and r.wall == 103)
    assert row.pixels >= 0.1 * 640 * 480
    assert row.share >= 0.9, row


@pytest.mark.slow
def test_a_wall_is_not_painted_on_across_the_open_floor(tmp_path: Path) -> None:
    """Development corridor-45: a wall's indefinite end was painted on (project_model's
    extension) over a round pillar in front of the corridor wall and across the open floor,
    so the corridor wall behind it took the wrong wall's label. The extension now stops at
    the first wall its line meets and skips floor seen open on both sides of its line
    (``output.extension_limits``, psm.extension); without that it fails the floor."""
    seq = cached_random_scene(45, "corridor", FRAMES)
    plane, scene = _score("corridor", 45, tmp_path)
    assert plane >= FLOOR and scene >= FLOOR, (plane, scene)
    config = tmp_path / "off.toml"
    config.write_text("[output]\nextension_limits = false\n")
    out = tmp_path / "off"
    assert main(["run", str(seq), "--out", str(out), "--quiet", "--config", str(config)]) == 0
    assert json.loads((out / "metrics.json").read_text())["plane_accuracy"] < FLOOR


@pytest.mark.slow
def test_the_two_walls_either_side_of_a_passage_are_two_from_the_start(tmp_path: Path) -> None:
    """Development junction-5: the far faces either side of the junction's passage stand on
    one line. Before the walls behind them are seen a metre deep, they were one wall with
    an opening, so the one-to-one wall matching of the scores (and of the truth, which has
    two walls there, as the independent renderer's has) found one of them wrong. With
    ``output.passage_open_ends`` the wall is parted where a side wall runs on behind the gap
    and is not seen to end; without it the first scored frames fail the floor."""
    plane, scene = _score("junction", 5, tmp_path)
    assert plane >= FLOOR and scene >= FLOOR, (plane, scene)
    config = tmp_path / "off.toml"
    config.write_text("[output]\npassage_open_ends = false\n")
    out = tmp_path / "off"
    seq = cached_random_scene(5, "junction", FRAMES)
    assert main(["run", str(seq), "--out", str(out), "--quiet", "--config", str(config)]) == 0
    assert json.loads((out / "metrics.json").read_text())["plane_accuracy"] < FLOOR

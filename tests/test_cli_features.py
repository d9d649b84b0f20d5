"""Tests of ``psmscene features SEQ --frame STEM --out DIR`` through the real CLI."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from test_extract import CAMERA, FLOOR, WALL0, corner_scene, render

from psmscene.cli import main


@pytest.fixture(scope="module")
def sequence(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 4-frame TUM folder of the static analytic corner scene."""
    root = tmp_path_factory.mktemp("seq")
    (root / "rgb").mkdir()
    (root / "depth").mkdir()
    rgb_lines, depth_lines = [], []
    for i in range(4):
        depth, ids = render(corner_scene(), seed=i)
        rgb = np.full((*ids.shape, 3), 90, np.uint8)
        rgb[ids == FLOOR] = (150, 120, 90)
        rgb[ids >= WALL0] = (200, 200, 210)
        stamp = f"{i / 15:.6f}"
        cv2.imwrite(str(root / "rgb" / f"{stamp}.png"), rgb)
        cv2.imwrite(
            str(root / "depth" / f"{stamp}.png"),
            np.round(depth * CAMERA.depth_scale).astype(np.uint16),
        )
        rgb_lines.append(f"{stamp} rgb/{stamp}.png")
        depth_lines.append(f"{stamp} depth/{stamp}.png")
    (root / "rgb.txt").write_text("# rgb\n" + "\n".join(rgb_lines) + "\n")
    (root / "depth.txt").write_text("# depth\n" + "\n".join(depth_lines) + "\n")
    cam = {k: getattr(CAMERA, k) for k in ("width", "height", "fx", "fy", "cx", "cy")}
    (root / "camera.json").write_text(json.dumps({**cam, "depth_scale": CAMERA.depth_scale}))
    return root


def test_writes_the_figure(sequence: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "out"
    code = main(["features", str(sequence), "--frame", "0.200000", "--out", str(out)])
    assert code == 0
    png = out / "features_0.200000.png"
    img = cv2.imread(str(png))
    assert img is not None and img.shape[0] > 400 and img.shape[1] > 1200
    assert sorted(p.name for p in out.iterdir()) == [png.name]  # no temporary left behind
    said = capsys.readouterr().out
    assert "vertical-plane features" in said and str(png) in said
    n_vertical = int(said.split()[0])
    assert n_vertical >= 2  # the two walls at least


def test_unknown_stem_is_a_one_line_error(
    sequence: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    code = main(["features", str(sequence), "--frame", "nope", "--out", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "nope" in err and "Traceback" not in err
    assert not any(tmp_path.iterdir())


def test_missing_sequence_is_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    code = main(["features", str(tmp_path / "none"), "--frame", "0", "--out", str(tmp_path)])
    assert code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1

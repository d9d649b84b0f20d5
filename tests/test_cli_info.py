import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from test_sequence import BROKEN, H, W, make_broken, make_sequence

from psmscene.cli import main
from psmscene.cli.info import sample_indices

REAL = Path("/work/shared/data/real")


def test_text_report(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    root = make_sequence(tmp_path, n=5)
    (root / "groundtruth.txt").write_text("0.0 0 0 0 0 0 0 1\n")
    assert main(["info", str(root)]) == 0
    out, err = capfd.readouterr()
    assert err == ""
    assert f"path         {root}" in out
    assert "5 associated (unpaired: 0 colour, 0 depth)" in out
    assert "10.00 Hz" in out and "duration     0.40 s" in out
    assert f"{W}x{H}  fx 10  fy 11  cx 4  cy 3  depth scale 1000/m  (camera.json)" in out
    assert "groundtruth.txt: yes, gt/: no" in out
    assert "unreadable   0 of 5 frames checked" in out


def test_json_report_matches_the_images(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    root = make_sequence(tmp_path, n=4)
    assert main(["info", str(root), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["frames"] == 4 and info["unpaired_rgb"] == info["unpaired_depth"] == 0
    assert info["rate_hz"] == pytest.approx(10.0) and info["duration_s"] == pytest.approx(0.3)
    assert info["camera"]["source"] == "camera.json" and info["camera"]["fy"] == 11.0
    assert info["valid_depth_share"] == pytest.approx((W * H - 3) / (W * H))
    lows, highs = [], []
    for p in sorted((root / "depth").iterdir()):
        raw = cv2.imread(str(p), cv2.IMREAD_UNCHANGED) / 1000.0
        lo, hi = np.percentile(raw[raw > 0], [5, 95])
        lows.append(lo)
        highs.append(hi)
    assert info["depth_range_m"] == pytest.approx([np.median(lows), np.median(highs)], rel=1e-5)
    assert info["groundtruth"] is False and info["gt_dir"] is False
    assert info["unreadable"] == 0 and info["frames_sampled"] == 4


def test_preset_camera_option(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    root = make_sequence(tmp_path, n=1, size=(640, 480), camera=None)
    assert main(["info", str(root), "--camera", "fr3", "--json"]) == 0
    cam = json.loads(capsys.readouterr().out)["camera"]
    assert cam["source"] == "preset fr3" and (cam["fx"], cam["cy"]) == (535.4, 247.6)


@pytest.mark.parametrize("case", list(BROKEN))
def test_bad_input_is_one_stderr_line_and_exit_2(
    tmp_path: Path, capfd: pytest.CaptureFixture[str], case: str
) -> None:
    root = make_broken(tmp_path / "seq", case)
    assert main(["info", str(root)]) == 2
    out, err = capfd.readouterr()
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("psmscene: error: ") and "Traceback" not in err


def test_unpaired_and_unreadable_frames_are_one_warning_line_each(
    tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    root = make_sequence(tmp_path, rgb_stamps=[0.0, 0.1, 0.2, 0.3], depth_stamps=[0.0, 0.1, 0.2])
    data = (root / "rgb/0.200000.png").read_bytes()
    (root / "rgb/0.200000.png").write_bytes(data[:40])
    assert main(["info", str(root), "--check-all", "--json"]) == 0
    out, err = capfd.readouterr()
    info = json.loads(out)
    assert info["unpaired_rgb"] == 1 and info["frames"] == 3
    assert info["unreadable"] == 1 and info["frames_checked"] == 3
    lines = err.splitlines()
    assert len(lines) == 2, err
    assert lines[0].startswith("psmscene: warning: ") and "1 colour and 0 depth" in lines[0]
    assert "0.200000.png: truncated PNG" in lines[1] and "frame 2 skipped" in lines[1]


def test_sample_indices_are_even_and_bounded() -> None:
    idx = sample_indices(200, 30)
    assert len(idx) == 30 and idx[0] == 0 and idx[-1] == 199
    gaps = np.diff(idx)
    assert gaps.min() >= 6 and gaps.max() <= 7
    assert sample_indices(5, 30) == [0, 1, 2, 3, 4] and sample_indices(0, 30) == []


def test_real_process_prints_one_line_without_traceback(tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[1] / "src")}
    proc = subprocess.run(
        [sys.executable, "-m", "psmscene", "info", str(tmp_path / "nope")],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr == f"psmscene: error: {tmp_path / 'nope'}: no such folder\n"


@pytest.mark.skipif(not (REAL / "tum_fr1_rpy").is_dir(), reason="real data not present")
def test_real_tum_folder(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["info", str(REAL / "tum_fr1_rpy"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["frames"] == 130 and info["groundtruth"] is True
    assert info["rate_hz"] == pytest.approx(10.0, rel=0.01)
    assert 0.5 < info["valid_depth_share"] < 1.0
    assert 0.3 < info["depth_range_m"][0] < info["depth_range_m"][1] < 6.0

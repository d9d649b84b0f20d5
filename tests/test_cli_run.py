"""End to end: `psmscene run` on short synthetic scenes writes CONTRACT.md section 2 and
meets accuracy floors; the streaming API gives the same kind of result frame by frame."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from psmscene.cli import main
from psmscene.io.labels import read_label_png
from psmscene.io.ply import read_ply
from psmscene.io.trajectory import read_tum_trajectory
from psmscene.synth.cache import cached_scene


@pytest.mark.slow
def test_run_writes_the_contract_and_meets_accuracy_floors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    seq = cached_scene("corner", seed=0, frames=30)
    out = tmp_path / "out"
    assert main(["run", str(seq), "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    doc = json.loads((out / "interpretation.json").read_text())
    assert doc["frames"] == 30
    assert set(doc["ground"]) >= {"normal_camera", "height"}
    assert abs(doc["ground"]["height"] - 0.88) < 0.02
    for w in doc["walls"]:
        assert -math.pi / 2 < w["alpha"] <= math.pi / 2 and 0 <= w["id"] < 65000
        for s in w["segments"]:
            assert s["start_type"] in ("dihedral", "occluding", "indefinite")
            assert s["end_type"] in ("dihedral", "occluding", "indefinite")
    assert doc["clutter"], "a cluttered corner leaves clutter"
    for c in doc["clutter"]:
        pts, _ = read_ply(out / c["ply"])
        assert len(pts) == c["points"] and np.allclose(pts.mean(axis=0), c["centroid"], atol=1e-3)
    traj = read_tum_trajectory(out / "trajectory.txt")
    assert len(traj) == 30
    for i in (0, 10, 20):
        stem = f"{i / 15:.6f}"
        for kind in ("plane", "scene"):
            lab = read_label_png(out / "labels" / kind / f"{stem}.png")
            assert lab.shape == (480, 640)
    assert not (out / "labels" / "plane" / f"{1 / 15:.6f}.png").exists()
    assert (out / "map.png").stat().st_size > 10_000
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["frames_scored"] == 3
    assert metrics["plane_accuracy"] >= 0.95
    assert metrics["scene_accuracy"] >= 0.90
    assert metrics["ate_rmse"] <= 0.03


def test_run_on_a_missing_folder_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["run", str(tmp_path / "nope"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "nope" in err[0]
    assert not (tmp_path / "o" / "interpretation.json").exists()


@pytest.mark.slow
def test_streaming_api_recovers_the_room_walls() -> None:
    from psmscene.config import Config
    from psmscene.evaluation import compare_walls
    from psmscene.interpret import Interpreter
    from psmscene.io.psm_json import read_walls
    from psmscene.io.sequence import open_sequence

    seq_path = cached_scene("empty_room", seed=0, frames=20)
    interp = Interpreter(Config())
    results = [interp.step(frame) for frame in open_sequence(seq_path)]
    assert [r.index for r in results] == list(range(20))
    assert all(r.hypotheses <= Config().hypotheses.max_hypotheses for r in results)
    truth, _ = read_walls(seq_path / "gt" / "psm.json")
    matches = compare_walls(results[-1].model.walls, truth)
    found = [m for m in matches if m.pred_id is not None and m.offset_error < 0.05]
    assert len(found) >= 2  # the walls in view, within 5 cm
    assert all(math.degrees(m.angle_error) <= 2.0 for m in found)


@pytest.mark.slow
def test_pipelined_run_is_identical(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    seq = cached_scene("corner", seed=0, frames=30)
    a, b = tmp_path / "seq", tmp_path / "pipe"
    assert main(["run", str(seq), "--out", str(a), "--quiet"]) == 0
    assert main(["run", str(seq), "--out", str(b), "--quiet", "--pipelined"]) == 0
    capsys.readouterr()
    assert (a / "trajectory.txt").read_text() == (b / "trajectory.txt").read_text()
    for kind in ("plane", "scene"):
        for png in sorted((a / "labels" / kind).glob("*.png")):
            assert np.array_equal(
                read_label_png(png), read_label_png(b / "labels" / kind / png.name)
            )
    ja = json.loads((a / "interpretation.json").read_text())
    jb = json.loads((b / "interpretation.json").read_text())
    assert ja["walls"] == jb["walls"] and ja["clutter"] == jb["clutter"]


def test_which_frames_are_decoded_in_colour_changes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Issue 13: a run decodes a JPEG's colour only for the frames it shows (the overlays
    of labelled frames, every frame of --video); the method sees the file's own luminance
    either way, so no overlays, and colour for every frame, give the default run's results."""
    seq = cached_scene("corner", seed=0, frames=30)
    runs = {
        "default": [],
        "no_overlays": ["--no-overlays"],
        "video": ["--video", str(tmp_path / "v.mp4")],
    }
    for name, extra in runs.items():
        assert main(["run", str(seq), "--out", str(tmp_path / name), "--quiet", *extra]) == 0
    capsys.readouterr()
    a = tmp_path / "default"
    assert len(list((a / "overlays").glob("*.png"))) == 3
    assert not (tmp_path / "no_overlays" / "overlays").exists()
    for name in ("no_overlays", "video"):
        b = tmp_path / name
        assert (a / "trajectory.txt").read_text() == (b / "trajectory.txt").read_text()
        for png in sorted((a / "labels" / "scene").glob("*.png")):
            assert np.array_equal(
                read_label_png(png), read_label_png(b / "labels" / "scene" / png.name)
            )
        ja = json.loads((a / "interpretation.json").read_text())
        jb = json.loads((b / "interpretation.json").read_text())
        assert ja["walls"] == jb["walls"] and ja["clutter"] == jb["clutter"]


def _copy_scene(tmp_path: Path, frames: int = 10) -> Path:
    """A writable copy of a short cached scene (images linked, lists copied)."""
    src = cached_scene("corner", seed=0, frames=frames)
    dst = tmp_path / "seq"
    shutil.copytree(src, dst, symlinks=True, ignore=shutil.ignore_patterns("rgb", "depth"))
    for sub in ("rgb", "depth"):
        (dst / sub).mkdir()
        for f in (src / sub).iterdir():
            shutil.copy(f, dst / sub / f.name)
    return dst


def test_run_reads_lists_with_a_byte_order_mark_and_rejects_nan(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    seq = _copy_scene(tmp_path)
    for name in ("rgb.txt", "depth.txt"):
        p = seq / name
        p.write_bytes(b"\xef\xbb\xbf" + p.read_bytes().replace(b"\n", b"\r\n"))
    out = tmp_path / "out"
    assert main(["run", str(seq), "--out", str(out), "--quiet", "--max-frames", "3"]) == 0
    assert json.loads((out / "interpretation.json").read_text())["frames"] == 3
    lines = (seq / "rgb.txt").read_text(encoding="utf-8-sig").splitlines()
    number = next(i for i, line in enumerate(lines, 1) if line.startswith("0.133333"))
    lines[number - 1] = "nan " + lines[number - 1].split()[1]
    (seq / "rgb.txt").write_text("\n".join(lines) + "\n")
    capsys.readouterr()
    assert main(["run", str(seq), "--out", str(tmp_path / "o2"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"rgb.txt: line {number}: timestamp 'nan'" in err[0]


def test_out_that_is_a_file_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    seq = cached_scene("corner", seed=0, frames=10)
    out = tmp_path / "out.txt"
    out.write_text("mine\n")
    assert main(["run", str(seq), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "out.txt: exists and is not a folder" in err[0]
    assert out.read_text() == "mine\n"
    assert main(["run", str(seq), "--out", str(out / "sub"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "out.txt" in err[0] and "Traceback" not in err[0]


def test_summary_names_unpaired_and_unreadable_frames(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    seq = _copy_scene(tmp_path)
    depth = (seq / "depth.txt").read_text().splitlines()
    gone = ("0.066667", "0.200000")
    (seq / "depth.txt").write_text(
        "\n".join(line for line in depth if not line.startswith(gone)) + "\n"
    )
    loop = seq / "rgb" / "0.133333.jpg"  # pair 1 after the two unpaired ones are gone
    loop.unlink()
    loop.symlink_to(loop.name)
    out = tmp_path / "out"
    assert main(["run", str(seq), "--out", str(out), "--max-frames", "5"]) == 0
    summary = capsys.readouterr().out
    assert "unpaired      2 colour frames with no depth frame within 0.02 s" in summary
    assert "0.066667, 0.200000" in summary
    assert "skipped       1 unreadable: 0.133333 (" in summary and "cannot read" in summary
    doc = json.loads((out / "interpretation.json").read_text())
    assert doc["frames"] == 4 and doc["skipped_frames"] == 1


def test_summary_counts_frames_with_far_noisier_depth(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import cv2

    seq = _copy_scene(tmp_path, frames=12)
    scale = json.loads((seq / "camera.json").read_text())["depth_scale"]
    rng = np.random.default_rng(0)
    files = sorted((seq / "depth").iterdir())
    for f in files[6:8]:  # a two-frame burst of 5 cm depth noise
        raw = cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
        noisy = np.clip(raw + rng.normal(0.0, 0.05 * scale, raw.shape), 1, 65535)
        cv2.imwrite(str(f), np.where(raw > 0, noisy, 0).round().astype(np.uint16))
    assert main(["run", str(seq), "--out", str(tmp_path / "out"), "--no-overlays"]) == 0
    summary = capsys.readouterr().out
    assert "depth         2 frames far noisier than the recent ones" in summary


def test_summary_names_frames_that_repeat_the_frame_before(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    seq = _copy_scene(tmp_path, frames=12)
    for sub in ("rgb", "depth"):
        files = sorted((seq / sub).iterdir())
        for f in files[5:8]:  # a stalled driver: frame 4's images three more times
            shutil.copy(files[4], f)
    stems = [f.stem for f in sorted((seq / "rgb").iterdir())][5:8]
    assert main(["run", str(seq), "--out", str(tmp_path / "out"), "--no-overlays"]) == 0
    summary = capsys.readouterr().out
    assert (
        f"frozen        3 frames repeat the images of the frame before (a stalled stream): "
        f"{', '.join(stems)};" in summary
    )
    assert main(["run", str(_copy_scene(tmp_path / "b")), "--out", str(tmp_path / "o2")]) == 0
    assert "frozen" not in capsys.readouterr().out


# imported by none of a run's stages: each costs start-up time (issue 13)
NOT_IMPORTED_BY_RUN = (
    "matplotlib",
    "scipy.linalg",  # numba checks for BLAS with scipy.linalg.cython_blas (psmscene.jit)
    "scipy.optimize",
    "scipy.spatial",
    "tqdm",
    "rerun",
    "rosbags",
    "open3d",
    "pyrealsense2",
)


def test_a_scored_run_imports_nothing_it_does_not_use(tmp_path: Path) -> None:
    import subprocess
    import sys

    seq = cached_scene("corner", seed=0, frames=12)
    code = (
        "import sys\n"
        "from psmscene.cli import main\n"
        f"assert main(['run', {str(seq)!r}, '--out', {str(tmp_path / 'o')!r}, '--quiet']) == 0\n"
        f"heavy = [m for m in {NOT_IMPORTED_BY_RUN!r} if m in sys.modules]\n"
        "assert not heavy, heavy\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
    assert (tmp_path / "o" / "metrics.json").is_file() and (tmp_path / "o" / "map.png").is_file()


def test_the_summary_gives_the_whole_process_time_by_the_wall_clock(tmp_path: Path) -> None:
    """The summary's whole-process figure (start-up, first frame, the others, outputs) is
    the process's wall time as a caller measures it, up to the process's exit (issue 13)."""
    import subprocess
    import sys
    import time

    seq = cached_scene("corner", seed=0, frames=12)
    cmd = [sys.executable, "-m", "psmscene", "run", str(seq), "--out", str(tmp_path / "o")]
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=True)
    outer = time.perf_counter() - start
    (line,) = [s for s in proc.stdout.splitlines() if s.strip().startswith("whole process")]
    total = float(line.split()[2])
    parts = [float(line.split(word)[1].split()[0]) for word in ("start-up", "first frame")]
    assert "11 more" in line and all(p > 0 for p in parts)
    assert outer - 0.3 <= total <= outer + 0.02


def test_the_whole_process_line_reads_back_and_is_left_out_without_frames() -> None:
    from psmscene.cli.run import RunTimes, parse_whole_process, whole_process_lines

    times = RunTimes(startup=0.61, first_frame=0.42, frames=4.71, outputs=0.15)
    (line,) = whole_process_lines(150, times)
    got = parse_whole_process("psmscene run: a -> b\n" + line + "\n  median ms ...")
    assert got == pytest.approx(
        {"total": 5.89, "startup": 0.61, "first_frame": 0.42, "frames": 4.71, "outputs": 0.15}
    )
    (one,) = whole_process_lines(1, RunTimes(0.5, 0.4, 0.0, 0.1))
    assert "more" not in one and parse_whole_process(one)["frames"] == 0.0  # type: ignore[index]
    assert whole_process_lines(0, times) == []
    (noted,) = whole_process_lines(2, RunTimes(3.0, 0.4, 0.1, 0.1, ("rendering", 2.5)))
    assert "start-up 3.00 s (rendering 2.50 s of it)" in noted
    assert parse_whole_process(noted)["startup"] == 3.0  # type: ignore[index]
    assert parse_whole_process("psmscene run: a -> b\n  frames 3 in 0.1 s") is None

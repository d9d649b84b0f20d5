"""``psmscene track``: outputs, summary and errors, on a rendered TUM folder with known poses."""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from render_rgbd import CAM, default_scene, render

from psmscene.cli import main
from psmscene.evaluation import absolute_trajectory_error
from psmscene.geometry import Pose2
from psmscene.io.trajectory import format_tum, read_tum_trajectory
from psmscene.synth.cache import cached_scene


def _write_sequence(folder: Path, n: int = 12) -> list[Pose2]:
    """A TUM-layout folder: rgb/, depth/, lists, camera.json and groundtruth.txt."""
    (folder / "rgb").mkdir(parents=True)
    (folder / "depth").mkdir()
    planes = default_scene(3)
    rng = np.random.default_rng(5)
    rgb_lines, depth_lines, stamps, poses, truth = [], [], [], [], []
    for k in range(n):
        pose = Pose2(0.03 * k, 0.004 * k, math.radians(1.2 * k))
        frame, _, wfc = render(planes, pose, index=k, noise=rng)
        stamp = 1000.0 + 0.1 * k
        name = f"{stamp:.6f}.png"
        cv2.imwrite(str(folder / "rgb" / name), cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR))
        cv2.imwrite(
            str(folder / "depth" / name),
            np.round(frame.depth * CAM.depth_scale).astype(np.uint16),
        )
        rgb_lines.append(f"{stamp:.6f} rgb/{name}")
        depth_lines.append(f"{stamp:.6f} depth/{name}")
        stamps.append(stamp)
        poses.append(wfc)
        truth.append(pose)
    (folder / "rgb.txt").write_text("# colour\n" + "\n".join(rgb_lines) + "\n")
    (folder / "depth.txt").write_text("# depth\n" + "\n".join(depth_lines) + "\n")
    cam = {k: getattr(CAM, k) for k in ("width", "height", "fx", "fy", "cx", "cy", "depth_scale")}
    (folder / "camera.json").write_text(json.dumps(cam))
    (folder / "groundtruth.txt").write_text(format_tum(stamps, poses))
    return truth


def test_track_writes_trajectory_and_csv_and_reports_ate(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    seq = tmp_path / "seq"
    truth = _write_sequence(seq)
    out = tmp_path / "out"
    assert main(["track", str(seq), "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "ATE RMSE m" in printed and "groundtruth.txt read only for this score" in printed

    est = read_tum_trajectory(out / "trajectory.txt")
    ref = read_tum_trajectory(seq / "groundtruth.txt")
    assert len(est) == len(truth)
    assert np.allclose(est.timestamps, ref.timestamps)
    # the first camera sits ~0.8 m above the world's ground plane (z up), at x = y = 0
    assert abs(est.positions[0, 2] - 0.8) < 0.03 and np.abs(est.positions[0, :2]).max() < 1e-9
    # same motion as the truth, up to where the world frame is put (both start at the first pose)
    moved_est = est.positions[-1] - est.positions[0]
    moved_ref = ref.positions[-1] - ref.positions[0]
    assert np.linalg.norm(moved_est[:2] - moved_ref[:2]) < 0.02

    rows = (out / "track.csv").read_text().splitlines()
    header = rows[0].split(",")
    assert header[:11] == [
        "stem",
        "timestamp",
        "ground_height",
        "pitch_deg",
        "roll_deg",
        "ground_measured",
        "correspondences",
        "inliers",
        "icp_residual",
        "predicted",
        "quality",
    ]
    assert len(rows) == 1 + len(truth)
    first = dict(zip(header, rows[1].split(","), strict=True))
    assert first["stem"] == "1000.000000" and first["quality"] == "good"
    assert abs(float(first["ground_height"]) - 0.8) < 0.03
    assert abs(float(first["pitch_deg"]) - 15.0) < 1.0


def test_missing_sequence_is_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["track", str(tmp_path / "nope"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "nope" in err[0]
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_track_on_a_synthetic_scene_meets_the_ate_bound(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """End to end on psmscene.synth's corner scene (30 frames): ATE <= 3 cm, steps sane."""
    seq = cached_scene("corner", seed=0, frames=30)
    out = tmp_path / "out"
    assert main(["track", str(seq), "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    est = read_tum_trajectory(out / "trajectory.txt")
    ref = read_tum_trajectory(seq / "groundtruth.txt")
    assert absolute_trajectory_error(est, ref).rmse <= 0.03
    for k in range(len(est) - 1):  # frame-to-frame: within 5 cm and 2 degrees
        de = np.linalg.inv(est.poses[k]) @ est.poses[k + 1]
        dr = np.linalg.inv(ref.poses[k]) @ ref.poses[k + 1]
        d = np.linalg.inv(dr) @ de
        angle = math.degrees(math.acos(min(1.0, max(-1.0, (np.trace(d[:3, :3]) - 1) / 2))))
        assert np.linalg.norm(d[:3, 3]) <= 0.05 and angle <= 2.0


def test_track_is_run_without_stage_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Same frames, same Perception path: track's trajectory is run's, to the last bit, and
    --max-depth is grid.max_depth (the synthetic corner has readings beyond 3 m)."""
    seq = cached_scene("corner", seed=0, frames=30)
    run_out, track_out = tmp_path / "run", tmp_path / "track"
    assert main(["run", str(seq), "--out", str(run_out), "--quiet", "--max-frames", "8"]) == 0
    assert main(["track", str(seq), "--out", str(track_out), "--quiet", "--frames", "8"]) == 0
    capsys.readouterr()
    assert (run_out / "trajectory.txt").read_bytes() == (track_out / "trajectory.txt").read_bytes()

    cfg = tmp_path / "near.toml"
    cfg.write_text("[grid]\nmax_depth = 3.0\n")
    near_cfg, near_flag = tmp_path / "near_cfg", tmp_path / "near_flag"
    assert main(["track", str(seq), "--out", str(near_cfg), "--quiet", "--frames", "8",
                 "--config", str(cfg)]) == 0  # fmt: skip
    assert main(["track", str(seq), "--out", str(near_flag), "--quiet", "--frames", "8",
                 "--max-depth", "3"]) == 0  # fmt: skip
    capsys.readouterr()
    near = (near_cfg / "trajectory.txt").read_bytes()
    assert near == (near_flag / "trajectory.txt").read_bytes()
    assert near != (track_out / "trajectory.txt").read_bytes()

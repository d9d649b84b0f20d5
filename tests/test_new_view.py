"""A new view (``ground.new_view``): separate snapshots, or a camera carried or re-mounted.

A robot's camera does not jump between frames. When the tracker cannot relate a frame to
the last one and the ground, measured afresh, lies beyond a rigid mount's jump from the
filtered one, nothing learnt from the last view applies: the ground filter, the pose
reference and the model restart (psmscene.perceive.Perception._new_view).
"""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from config_runs import per_frame_scores
from ground_scene import CAMERA, Scene, render

from psmscene.cli import main
from psmscene.config import Config
from psmscene.frames import Frame
from psmscene.interpret import Interpreter
from psmscene.io.sequence import open_sequence
from psmscene.perceive import Perception
from psmscene.synth.cache import cached_random_scene

SNAPSHOT_MOUNTS = [  # (height m, pitch deg, roll deg)
    (0.8, 15.0, 2.0),
    (0.8, 15.0, 2.0),
    (0.5, 25.0, -8.0),
    (1.2, 5.0, 8.0),
    (0.3, 25.0, 4.0),
]


def _snapshot(index: int, height: float, pitch: float, roll: float) -> Frame:
    scene = Scene(height=height, pitch=np.deg2rad(pitch), roll=np.deg2rad(roll))
    depth, _ = render(scene)
    rgb = np.full((CAMERA.height, CAMERA.width, 3), 128, np.uint8)  # nothing to track
    return Frame(index, f"{index:06d}", float(index), rgb, depth.astype(np.float32), CAMERA)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b, -1.0, 1.0))))


def test_each_snapshot_with_another_mount_gets_its_own_ground() -> None:
    perception = Perception(Config())
    for i, (h, pitch, roll) in enumerate(SNAPSHOT_MOUNTS):
        tracked = perception.track(_snapshot(i, h, pitch, roll))
        true = Scene(height=h, pitch=np.deg2rad(pitch), roll=np.deg2rad(roll)).normal
        assert tracked.ground.measured, i
        assert abs(tracked.ground.height - h) < 0.01, (i, tracked.ground.height)
        assert _angle_deg(tracked.ground.normal_camera, true) < 0.5, i
        assert tracked.new_view == (i >= 2), i  # frame 1 repeats frame 0's mount


def test_without_the_rule_the_rigid_mount_filter_keeps_the_first_ground() -> None:
    cfg = Config()
    cfg.ground = replace(cfg.ground, new_view=False)
    perception = Perception(cfg)
    heights = [
        perception.track(_snapshot(i, *m)).ground.height for i, m in enumerate(SNAPSHOT_MOUNTS)
    ]
    assert all(abs(h - 0.8) < 0.01 for h in heights)  # 0.5, 1.2 and 0.3 m never believed


@pytest.mark.slow
def test_a_continuous_run_never_starts_a_new_view() -> None:
    """The rule must not fire on a robot's own run: four randomised scenes of different
    families and mounts, 30 frames each."""
    for family, seed in (("corridor", 0), ("junction", 0), ("room", 0), ("hall", 0)):
        seq = cached_random_scene(seed, family, 30)
        interp = Interpreter(Config())
        source = open_sequence(seq)
        for i in range(len(source)):
            interp.step(source.read(i))
        assert interp.new_views == [], (family, seed)


def _concatenated(parts: list[Path], frames: int, out: Path) -> Path:
    """One sequence of the first ``frames`` frames of each of ``parts`` (same camera), with
    their ground truth: separate views one after the other."""
    for sub in ("rgb", "depth", "gt/plane", "gt/scene"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    shutil.copy(parts[0] / "camera.json", out / "camera.json")
    rgb_lines, depth_lines = [], []
    k = 0
    for part in parts:
        assert (part / "camera.json").read_text() == (parts[0] / "camera.json").read_text()
        rows = [
            line.split()
            for line in (part / "rgb.txt").read_text().splitlines()
            if line and not line.startswith("#")
        ]
        for _, name in rows[:frames]:
            stem = Path(name).stem
            new = f"{k:06d}"
            shutil.copy(part / name, out / "rgb" / f"{new}.jpg")
            shutil.copy(part / "depth" / f"{stem}.png", out / "depth" / f"{new}.png")
            for kind in ("plane", "scene"):
                gt = part / "gt" / kind / f"{stem}.png"
                if gt.exists():
                    shutil.copy(gt, out / "gt" / kind / f"{new}.png")
            rgb_lines.append(f"{k / 15:.6f} rgb/{new}.jpg")
            depth_lines.append(f"{k / 15:.6f} depth/{new}.png")
            k += 1
    (out / "rgb.txt").write_text("\n".join(rgb_lines) + "\n")
    (out / "depth.txt").write_text("\n".join(depth_lines) + "\n")
    return out


@pytest.mark.slow
def test_a_second_view_is_interpreted_as_well_as_on_its_own(tmp_path: Path) -> None:
    """Two randomised rooms (same intrinsics; camera 1.0 m high pitched 8 deg, then 0.89 m
    pitched 14 deg), ten frames each, run as one sequence: the second room's first scored
    frame scores as the second room run on its own does; without the rule it is worse."""
    first, second = cached_random_scene(0, "room", 10), cached_random_scene(2, "room", 10)
    both = _concatenated([first, second], 10, tmp_path / "both")

    alone = per_frame_scores(second, tmp_path, "alone", "")[0]
    joined = per_frame_scores(both, tmp_path, "joined", "")
    off = per_frame_scores(both, tmp_path, "off", "[ground]\nnew_view = false\n")
    assert [r["stem"] for r in joined] == ["000000", "000010"]
    for key in ("plane_accuracy", "scene_accuracy"):
        assert joined[1][key] >= alone[key] - 0.01, (key, joined[1][key], alone[key])
    assert off[1]["scene_accuracy"] < joined[1]["scene_accuracy"] - 0.05, (off[1], joined[1])


def test_a_noisy_first_frame_of_a_new_view_still_restarts_the_model() -> None:
    """The noisy-frame rule keeps the last model for a frame far noisier than the recent
    ones; the first frame of a new view has no model of its own to keep, so it restarts
    the model all the same (and is labelled from the new view's model, not the old)."""
    interp = Interpreter(Config())
    rng = np.random.default_rng(0)
    results = []
    for i, m in enumerate(SNAPSHOT_MOUNTS[:3]):
        frame = _snapshot(i, *m)
        if i == 2:  # a burst of depth noise, 5 cm, on the new view's first frame
            noise = rng.normal(0.0, 0.05, frame.depth.shape).astype(np.float32)
            frame.depth = np.where(frame.depth > 0, frame.depth + noise, 0).astype(np.float32)
        results.append(interp.step(frame))
    assert interp.new_views == [2] and results[2].new_view
    assert results[2].filter is not results[1].filter  # stepped afresh, not the last result


REAL_SNAPSHOTS = Path("/work/shared/data/real/felixchen_floor_boxes")


@pytest.mark.skipif(not REAL_SNAPSHOTS.is_dir(), reason="the real recordings are not here")
def test_real_separate_snapshots_each_get_their_own_ground() -> None:
    """11 separate RealSense snapshots 0.2 m above a bedroom floor (`felixchen_floor_boxes`,
    real, no labels): run as one sequence, the ground is measured in 8 of them with the rule,
    in 1 without (the rigid-mount filter rejects every other mount)."""
    source = open_sequence(REAL_SNAPSHOTS)

    def measured(cfg: Config) -> int:
        perception = Perception(cfg)
        return sum(perception.track(source.read(i)).ground.measured for i in range(len(source)))

    off = Config()
    off.ground = replace(off.ground, new_view=False)
    assert measured(Config()) >= 8
    assert measured(off) <= 1


@pytest.mark.slow
def test_the_run_summary_and_track_csv_name_the_new_view(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Two randomised rooms run as one sequence: ``run`` says at which frame the second view
    starts, and ``track`` marks it in track.csv (``new_view`` 1 there, 0 elsewhere)."""
    both = _concatenated(
        [cached_random_scene(0, "room", 10), cached_random_scene(2, "room", 10)],
        10,
        tmp_path / "both",
    )
    assert main(["run", str(both), "--out", str(tmp_path / "run"), "--no-overlays"]) == 0
    out = capsys.readouterr().out
    assert "new views     1 frame the tracker" in out and ": 000010;" in out, out
    assert main(["track", str(both), "--out", str(tmp_path / "track")]) == 0
    rows = (tmp_path / "track" / "track.csv").read_text().splitlines()
    header = rows[0].split(",")
    flags = [row.split(",")[header.index("new_view")] for row in rows[1:]]
    assert flags == ["0"] * 10 + ["1"] + ["0"] * 9

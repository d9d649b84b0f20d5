"""Written synthetic sequences: layout (CONTRACT.md 1 and 3), truth self-test, cache, CLI."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from psmscene.cli import main
from psmscene.errors import InputError
from psmscene.frames import CameraIntrinsics
from psmscene.io.labels import read_label_png
from psmscene.io.trajectory import read_tum_trajectory
from psmscene.io.tum_lists import associate, read_tum_list, stem_of
from psmscene.synth import (
    Mount,
    Scene,
    Synthesizer,
    cached_path,
    cached_scene,
    get_scene,
    scene_names,
    verify_sequence,
    write_sequence,
)
from psmscene.synth import cache as cache_module

HALF = CameraIntrinsics(320, 240, 294.5, 294.5, 159.5, 119.5, 5000.0)


def spread(scene: Scene, frames: int = 4, camera: CameraIntrinsics = HALF) -> Scene:
    """The scene at a lower rate so a few frames span its whole path, at half resolution."""
    return replace(scene, frames=frames, rate=(frames - 1) / scene.path.duration, camera=camera)


@pytest.fixture(scope="module")
def corridor_seq(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("synth") / "corridor"
    write_sequence("corridor", out, frames=3)
    return out


def test_layout_matches_the_contract(corridor_seq: Path) -> None:
    seq = corridor_seq
    cam = json.loads((seq / "camera.json").read_text())
    assert cam == {
        "width": 640,
        "height": 480,
        "fx": 589.0,
        "fy": 589.0,
        "cx": 319.5,
        "cy": 239.5,
        "depth_scale": 5000.0,
    }
    rgb, depth = read_tum_list(seq / "rgb.txt"), read_tum_list(seq / "depth.txt")
    assert [e.timestamp for e in rgb] == [e.timestamp for e in depth]
    assert len(associate(rgb, depth)) == 3
    stems = [stem_of(e.path) for e in rgb]
    assert stems == ["0.000000", "0.066667", "0.133333"]
    for e, stem in zip(depth, stems, strict=True):
        assert (seq / f"rgb/{stem}.jpg").is_file() and e.path == f"depth/{stem}.png"
        img = cv2.imread(str(seq / e.path), cv2.IMREAD_UNCHANGED)
        assert img.dtype == np.uint16 and img.shape == (480, 640)
        col = cv2.imread(str(seq / f"rgb/{stem}.jpg"))
        assert col.shape == (480, 640, 3)
        for kind in ("plane", "scene"):
            assert read_label_png(seq / f"gt/{kind}/{stem}.png").shape == (480, 640)
    traj = read_tum_trajectory(seq / "groundtruth.txt")
    assert list(traj.timestamps) == pytest.approx([e.timestamp for e in rgb])
    mount = json.loads((seq / "gt/mount.json").read_text())
    assert set(mount) == {"height", "pitch", "roll"}
    psm = json.loads((seq / "gt/psm.json").read_text())
    assert psm["ground"]["height"] == mount["height"] and len(psm["ground"]["normal_camera"]) == 3
    for w in psm["walls"]:
        assert {"id", "alpha", "d", "segments"} <= set(w)
        for s in w["segments"]:
            assert set(s) == {"start", "start_type", "end", "end_type"}
            assert {s["start_type"], s["end_type"]} <= {"dihedral", "occluding", "indefinite"}
    assert not any(p.name.startswith(".") for p in seq.parent.iterdir())


def test_first_pose_is_the_identity_robot_pose(corridor_seq: Path) -> None:
    traj = read_tum_trajectory(corridor_seq / "groundtruth.txt")
    mount = json.loads((corridor_seq / "gt/mount.json").read_text())
    m = Mount(mount["height"], mount["pitch"], mount["roll"])
    assert np.allclose(traj.poses[0], m.local_from_camera, atol=1e-6)
    assert traj.poses[0][:3, 3] == pytest.approx([0.0, 0.0, m.height])


def test_a_seed_renders_the_same_bytes(tmp_path: Path) -> None:
    sc = spread(get_scene("lab"), 2)
    a = write_sequence(sc, tmp_path / "a", seed=5).path
    b = write_sequence(sc, tmp_path / "b", seed=5).path
    c = write_sequence(sc, tmp_path / "c", seed=6).path
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file() and p.name != "synth.json")
    assert len(files) > 10
    for rel in files:
        assert (a / rel).read_bytes() == (b / rel).read_bytes(), rel
    assert (a / "depth/0.000000.png").read_bytes() != (c / "depth/0.000000.png").read_bytes()
    assert (a / "gt/world.json").read_bytes() == (c / "gt/world.json").read_bytes()


@pytest.mark.parametrize("name", scene_names())
def test_truth_self_test_passes(name: str, tmp_path: Path) -> None:
    seq = write_sequence(spread(get_scene(name)), tmp_path / name).path
    report = verify_sequence(seq)
    assert report.ok, report.summary()
    checked = {
        k: sum(f.checked.get(k, 0) for f in report.frames) for k in ("ground", "wall", "clutter")
    }
    assert checked["ground"] > 1000 and checked["wall"] > 1000
    assert (checked["clutter"] > 100) == (name != "empty_room")


def test_truth_self_test_catches_wrong_labels_and_depth(corridor_seq: Path, tmp_path: Path) -> None:
    assert verify_sequence(corridor_seq, frames=[0]).ok
    bad = tmp_path / "bad"
    shutil.copytree(corridor_seq, bad)
    scene_png = bad / "gt/scene/0.000000.png"
    labels = read_label_png(scene_png)
    labels[labels == 2] = 1  # clutter claimed as ground
    cv2.imwrite(str(scene_png), labels)
    report = verify_sequence(bad, frames=[0])
    assert not report.ok and "ground" in report.summary()
    shutil.copy(corridor_seq / "gt/scene/0.000000.png", scene_png)
    depth_png = bad / "depth/0.066667.png"
    raw = cv2.imread(str(depth_png), cv2.IMREAD_UNCHANGED)
    raw[raw > 0] += 100  # 2 cm too far
    cv2.imwrite(str(depth_png), raw)
    assert not verify_sequence(bad, frames=[1]).ok


def test_existing_folder_needs_force_and_interrupts_leave_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    sc = spread(get_scene("empty_room"), 2)
    out = tmp_path / "seq"
    write_sequence(sc, out)
    with pytest.raises(InputError, match="--force"):
        write_sequence(sc, out)
    before = (out / "depth/0.000000.png").read_bytes()

    def boom(self: Synthesizer, pose: np.ndarray, index: int = 0) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(Synthesizer, "frame", boom)
    with pytest.raises(KeyboardInterrupt):
        write_sequence(sc, out, force=True)
    assert (out / "depth/0.000000.png").read_bytes() == before  # the old folder is intact
    with pytest.raises(KeyboardInterrupt):
        write_sequence(sc, tmp_path / "new")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["seq"]


def test_cache_renders_once(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PSMSCENE_CACHE", str(tmp_path))
    path = cached_scene("empty_room", seed=1, frames=2)
    assert path == cached_path("empty_room", 1, 2)
    assert path.parent == tmp_path / "synth" and path.name.startswith("empty_room-s1-n2-v")
    assert (path / "gt/synth.json").is_file()

    def fail(*args: object, **kwargs: object) -> None:
        raise AssertionError("rendered again")

    monkeypatch.setattr(cache_module, "write_sequence", fail)
    assert cached_scene("empty_room", seed=1, frames=2) == path


# -- CLI -----------------------------------------------------------------------------------


def test_cli_unknown_scene_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["synth", "--scene", "kitchen", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "kitchen" in err and all(n in err for n in scene_names())


def test_cli_writes_and_refuses_a_non_empty_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "seq"
    assert (
        main(["synth", "--scene", "empty_room", "--out", str(out), "--frames", "2", "--seed", "4"])
        == 0
    )
    msg = capsys.readouterr().out
    assert "2 frames" in msg and "MB" in msg and " s " in msg
    assert json.loads((out / "gt/synth.json").read_text())["seed"] == 4
    assert main(["synth", "--scene", "empty_room", "--out", str(out), "--frames", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--force" in err
    assert (
        main(["synth", "--scene", "empty_room", "--out", str(out), "--frames", "1", "--force"]) == 0
    )
    assert len(read_tum_list(out / "rgb.txt")) == 1


def test_truth_scored_against_itself_is_perfect(tmp_path: Path) -> None:
    from psmscene.evaluation import score_sequence, sequence_stems
    from psmscene.io.labels import write_label_png

    seq = write_sequence(spread(get_scene("corner")), tmp_path / "seq").path
    out = tmp_path / "out"
    stems = sequence_stems(seq)
    for stem in stems:
        for kind in ("plane", "scene"):
            labels = read_label_png(seq / "gt" / kind / f"{stem}.png").astype(np.int64)
            labels[labels >= 100] += 7  # other wall ids: the scorer matches them
            write_label_png(out / "labels" / kind / f"{stem}.png", labels)
    shutil.copy(seq / "groundtruth.txt", out / "trajectory.txt")
    m = score_sequence(stems, seq / "gt", out, label_every=1, groundtruth=seq / "groundtruth.txt")
    assert m.frames_scored == len(stems) == 4
    assert m.plane_accuracy == 1.0 and m.scene_accuracy == 1.0
    assert m.ate_rmse == pytest.approx(0.0, abs=1e-6)
    first = score_sequence(stems, seq / "gt", out, label_every=10)
    meta = json.loads((seq / "gt/synth.json").read_text())
    assert first.clutterness == pytest.approx(meta["clutterness"])

import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from psmscene.errors import InputError
from psmscene.evaluation import (
    FrameScore,
    Metrics,
    combine,
    frame_accuracy,
    score_sequence,
    write_metrics,
)
from psmscene.io.labels import write_label_png

H, W = 30, 40


def scene_pair() -> tuple[np.ndarray, np.ndarray]:
    """gt/plane and gt/scene of one frame: ceiling (0), walls 100 | 101, ground, a clutter box.

    Under the clutter gt/plane shows what is behind it (wall above row 18, ground below).
    """
    plane = np.zeros((H, W), np.uint16)
    plane[5:18, :25] = 100
    plane[5:18, 25:] = 101
    plane[18:] = 1
    scene = plane.copy()
    scene[12:23, 8:16] = 2
    return plane, scene


N_SCORED = 25 * W  # rows 5..29
N_CLUTTER = 11 * 8


def test_perfect_prediction_scores_one() -> None:
    plane, scene = scene_pair()
    for gt in (plane, scene):
        s = frame_accuracy(gt.copy(), gt)
        assert s.accuracy == 1.0
        assert s.scored == N_SCORED
        assert s.correct == N_SCORED


def test_wall_ids_are_matched_not_compared() -> None:
    plane, _ = scene_pair()
    swapped = plane.copy()
    swapped[plane == 100] = 101
    swapped[plane == 101] = 100
    assert frame_accuracy(swapped, plane).accuracy == 1.0
    renamed = plane.copy()
    renamed[plane == 100] = 107
    renamed[plane == 101] = 342
    s = frame_accuracy(renamed, plane)
    assert s.accuracy == 1.0
    assert s.wall_matches == {107: 100, 342: 101}


def test_clutter_labelled_as_wall_costs_scene_not_plane_accuracy() -> None:
    plane, scene = scene_pair()
    pred_scene = scene.copy()
    pred_scene[scene == 2] = 100  # the clutter box called wall
    pred_plane = plane.copy()
    s_scene = frame_accuracy(pred_scene, scene)
    assert s_scene.correct == N_SCORED - N_CLUTTER
    assert s_scene.accuracy == pytest.approx(1 - N_CLUTTER / N_SCORED)
    assert frame_accuracy(pred_plane, plane).accuracy == 1.0


def test_clutter_must_be_clutter_and_ground_ground() -> None:
    plane, scene = scene_pair()
    pred = scene.copy()
    pred[scene == 1] = 2  # ground called clutter
    n_ground = int((scene == 1).sum())
    assert frame_accuracy(pred, scene).correct == N_SCORED - n_ground
    pred = scene.copy()
    pred[scene == 2] = 1  # clutter called ground
    assert frame_accuracy(pred, scene).correct == N_SCORED - N_CLUTTER
    pred = plane.copy()
    pred[plane == 1] = 100  # ground called a wall that is also a true wall
    assert frame_accuracy(pred, plane).correct == N_SCORED - int((plane == 1).sum())


def test_predicted_zero_on_a_scored_pixel_is_wrong() -> None:
    plane, _ = scene_pair()
    pred = plane.copy()
    pred[20:22, :] = 0
    assert frame_accuracy(pred, plane).correct == N_SCORED - 2 * W
    assert frame_accuracy(np.zeros_like(plane), plane).accuracy == 0.0


def test_pixels_with_gt_zero_are_ignored() -> None:
    plane, scene = scene_pair()
    rng = np.random.default_rng(1)
    junk = rng.choice(np.array([0, 1, 2, 100, 101, 555], np.uint16), size=(H, W))
    for gt in (plane, scene):
        pred = np.where(gt == 0, junk, gt).astype(np.uint16)
        s = frame_accuracy(pred, gt)
        assert s.accuracy == 1.0
        assert s.scored == int((gt != 0).sum())


def test_one_predicted_wall_over_two_true_walls_gets_one() -> None:
    plane, _ = scene_pair()
    pred = plane.copy()
    pred[plane >= 100] = 100
    s = frame_accuracy(pred, plane)
    n_ground = 12 * W
    assert s.correct == n_ground + 13 * 25  # credit for the larger true wall only
    assert s.wall_matches == {100: 100}


def test_matching_maximises_total_agreement_not_greedily() -> None:
    # counts A-X 5, A-Y 4, B-X 4: greedy A-X gives 5, the optimum A-Y + B-X gives 8
    gt = np.array([[100] * 5 + [101] * 4 + [100] * 4], np.uint16)
    pred = np.array([[200] * 9 + [201] * 4], np.uint16)
    s = frame_accuracy(pred, gt)
    assert s.correct == 8
    assert s.wall_matches == {200: 101, 201: 100}


def _brute_force(pred: np.ndarray, gt: np.ndarray) -> int:
    m = gt != 0
    p, g = pred[m].astype(int), gt[m].astype(int)
    correct = int(((p == g) & (g < 100)).sum())
    pw = sorted(set(p[(p >= 100) & (g >= 100)].tolist()))
    gw = sorted(set(g[(p >= 100) & (g >= 100)].tolist()))
    best = 0
    for k in range(min(len(pw), len(gw)) + 1):
        for ps in itertools.permutations(pw, k):
            for gs in itertools.combinations(gw, k):
                for perm in itertools.permutations(gs):
                    n = sum(int(((p == a) & (g == b)).sum()) for a, b in zip(ps, perm, strict=True))
                    best = max(best, n)
    return correct + best


def test_agrees_with_brute_force_on_random_images() -> None:
    rng = np.random.default_rng(7)
    values = np.array([0, 1, 2, 100, 101, 102, 140], np.uint16)
    for _ in range(15):
        gt = rng.choice(values, size=(6, 7))
        pred = rng.choice(np.array([0, 1, 2, 103, 100, 117], np.uint16), size=(6, 7))
        s = frame_accuracy(pred, gt)
        assert s.correct == _brute_force(pred, gt)
        assert s.scored == int((gt != 0).sum())


def test_clutterness_of_a_frame() -> None:
    _, scene = scene_pair()
    s = frame_accuracy(scene, scene)
    assert s.clutter == N_CLUTTER
    assert s.clutterness == pytest.approx(N_CLUTTER / N_SCORED)


def test_shape_mismatch_is_an_error() -> None:
    plane, _ = scene_pair()
    with pytest.raises(ValueError, match="shape"):
        frame_accuracy(plane[:-1], plane)


# --- sequences ---------------------------------------------------------------------------


def write_gt(gt_dir: Path, stems: list[str]) -> None:
    plane, scene = scene_pair()
    for stem in stems:
        write_label_png(gt_dir / "plane" / f"{stem}.png", plane)
        write_label_png(gt_dir / "scene" / f"{stem}.png", scene)


def write_pred(out_dir: Path, stem: str, plane: np.ndarray, scene: np.ndarray) -> None:
    write_label_png(out_dir / "labels" / "plane" / f"{stem}.png", plane)
    write_label_png(out_dir / "labels" / "scene" / f"{stem}.png", scene)


def test_missing_frame_scores_zero_and_lowers_the_mean(tmp_path: Path) -> None:
    stems = [f"{i:06d}" for i in range(25)]  # frames 0, 10, 20 are scored
    gt, out = tmp_path / "gt", tmp_path / "out"
    write_gt(gt, [stems[0], stems[10], stems[20]])
    plane, scene = scene_pair()
    write_pred(out, stems[0], plane, scene)
    write_pred(out, stems[20], plane, scene)
    m = score_sequence(stems, gt, out)
    assert [f.stem for f in m.frames] == [stems[0], stems[10], stems[20]]
    assert m.frames_scored == 3
    assert m.frames_missing == 1
    assert m.plane_accuracy == pytest.approx(2 / 3)
    assert m.scene_accuracy == pytest.approx(2 / 3)
    # clutterness comes from the ground truth alone, missing prediction or not
    assert m.clutterness == pytest.approx(N_CLUTTER / N_SCORED)
    assert [f.plane_accuracy for f in m.frames] == [1.0, 0.0, 1.0]


def test_sequence_accuracy_is_the_mean_of_frame_accuracies(tmp_path: Path) -> None:
    stems = ["a", "b", "c", "d"]
    gt, out = tmp_path / "gt", tmp_path / "out"
    write_gt(gt, ["a", "c"])
    plane, scene = scene_pair()
    write_pred(out, "a", plane, scene)
    bad_scene = scene.copy()
    bad_scene[scene == 2] = 100
    one_wall = plane.copy()
    one_wall[plane >= 100] = 100
    write_pred(out, "c", one_wall, bad_scene)
    m = score_sequence(stems, gt, out, label_every=2)
    assert m.frames_scored == 2
    frame_c_plane = (12 * W + 13 * 25) / N_SCORED
    assert m.plane_accuracy == pytest.approx((1 + frame_c_plane) / 2)
    assert m.scene_accuracy == pytest.approx((1 + 1 - N_CLUTTER / N_SCORED) / 2)


def test_missing_ground_truth_for_a_scored_frame_is_an_error(tmp_path: Path) -> None:
    gt = tmp_path / "gt"
    write_gt(gt, ["a"])
    with pytest.raises(InputError, match=r"b\.png: no such label image"):
        score_sequence(["a", "x", "b"], gt, tmp_path / "out", label_every=2)


def test_prediction_of_the_wrong_size_is_an_error(tmp_path: Path) -> None:
    gt, out = tmp_path / "gt", tmp_path / "out"
    write_gt(gt, ["a"])
    plane, scene = scene_pair()
    write_pred(out, "a", plane[:, :20], scene)
    with pytest.raises(
        InputError, match=r"plane.a\.png: label image is 20x30, ground truth is 40x30"
    ):
        score_sequence(["a"], gt, out)


def test_frame_without_labelled_pixels_is_not_scored(tmp_path: Path) -> None:
    gt, out = tmp_path / "gt", tmp_path / "out"
    write_gt(gt, ["a"])
    empty = np.zeros((H, W), np.uint16)
    write_label_png(gt / "plane" / "b.png", empty)
    write_label_png(gt / "scene" / "b.png", empty)
    plane, scene = scene_pair()
    write_pred(out, "a", plane, scene)
    with pytest.warns(UserWarning, match="without any labelled pixel"):
        m = score_sequence(["a", "b"], gt, out, label_every=1)
    assert m.frames_scored == 1
    assert m.frames_empty == 1
    assert m.plane_accuracy == 1.0


def test_combine_is_the_mean_over_all_frames(tmp_path: Path) -> None:
    plane, scene = scene_pair()
    gt_a, out_a = tmp_path / "a" / "gt", tmp_path / "a" / "out"
    write_gt(gt_a, ["0"])
    write_pred(out_a, "0", plane, scene)
    gt_b, out_b = tmp_path / "b" / "gt", tmp_path / "b" / "out"
    write_gt(gt_b, ["0", "1", "2"])  # no predictions at all
    ma = score_sequence(["0"], gt_a, out_a, label_every=1, name="a")
    mb = score_sequence(["0", "1", "2"], gt_b, out_b, label_every=1, name="b")
    both = combine([ma, mb])
    assert both.frames_scored == 4
    assert both.plane_accuracy == pytest.approx(0.25)  # not (1 + 0) / 2
    assert both.sequences == 2
    assert [f["sequence"] for f in both.to_json()["per_frame"]] == ["a", "b", "b", "b"]


def test_metrics_json_schema(tmp_path: Path) -> None:
    plane, scene = scene_pair()
    gt, out = tmp_path / "gt", tmp_path / "out"
    write_gt(gt, ["s0"])
    write_pred(out, "s0", plane, scene)
    m = score_sequence(["s0"], gt, out)
    write_metrics(out / "metrics.json", m)
    data = json.loads((out / "metrics.json").read_text())
    for key in ("plane_accuracy", "scene_accuracy", "clutterness"):
        assert isinstance(data[key], float) and 0.0 <= data[key] <= 1.0
    assert data["ate_rmse"] is None
    assert data["frames_scored"] == 1
    assert data["per_frame"][0]["stem"] == "s0"
    assert data["per_frame"][0]["plane_accuracy"] == 1.0
    assert data["per_frame"][0]["scene_accuracy"] == 1.0


def test_empty_metrics_are_well_defined() -> None:
    m = Metrics(frames=())
    assert m.frames_scored == 0
    assert m.to_json()["plane_accuracy"] == 0.0
    assert FrameScore(0, 0, 0).accuracy == 1.0


def test_label_images_in_memory_score_as_their_files(tmp_path: Path) -> None:
    stems = ["a", "b", "c", "d"]
    gt, out = tmp_path / "gt", tmp_path / "out"
    write_gt(gt, ["a", "c"])
    plane, scene = scene_pair()
    one_wall = plane.copy()
    one_wall[plane >= 100] = 100
    write_pred(out, "a", plane, scene)
    write_pred(out, "c", one_wall, scene)
    from_files = score_sequence(stems, gt, out, label_every=2)
    # "c" from memory (its file is gone: not read), "a" still from its file
    (out / "labels" / "plane" / "c.png").unlink()
    (out / "labels" / "scene" / "c.png").unlink()
    in_memory = score_sequence(stems, gt, out, label_every=2, predicted={"c": (one_wall, scene)})
    assert in_memory.to_json() == from_files.to_json()
    assert score_sequence(stems, gt, out, label_every=2).frames_missing == 1
    with pytest.raises(InputError, match=r"plane.c\.png: label image is 20x30"):
        score_sequence(stems, gt, out, label_every=2, predicted={"c": (plane[:, :20], scene)})


def test_a_recorder_keeps_label_images_for_scoring_up_to_its_budget(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from psmscene.config import Config
    from psmscene.io import recorder

    plane, scene = scene_pair()
    rec = recorder.Recorder(tmp_path / "out", Config(), keep_labels=True)
    monkeypatch.setattr(recorder, "KEEP_LABEL_BYTES", 2 * (plane.nbytes + scene.nbytes))
    for stem in ("a", "b", "c", "a"):
        rec._keep(stem, plane, scene)
    assert sorted(rec._kept) == ["a", "b"] and rec._kept_bytes == 2 * (plane.nbytes + scene.nbytes)
    rec._keep("a", plane.astype(np.int32), scene)  # not as the file holds it: read back
    assert sorted(rec._kept) == ["b"]
    kept = rec._kept["b"][0]
    assert np.array_equal(kept, plane) and kept is not plane
    assert not recorder.Recorder(tmp_path / "o2", Config())._keep_labels

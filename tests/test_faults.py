"""The fault sweep's perturbations (benchmarks/faults.py) do what their names say, and a
fault it found stays mended."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import faults

RATE = faults.RATE
STAMPS = [i / RATE for i in range(60)]


def test_drops_and_kidnap_remove_frames_and_keep_stems() -> None:
    plan = faults.clean_plan(STAMPS)
    kept = faults.drop_random(plan, 0.3, np.random.default_rng(0))
    assert len(kept) == 42 and all(o in plan for o in kept)
    assert [o.t_rgb for o in kept] == sorted(o.t_rgb for o in kept)
    k = faults.kidnap(plan, 20, 20)
    assert len(k) == 40 and k[19].rgb == 19 and k[20].rgb == 40


def test_blackout_marks_a_tenth_of_the_depth_images() -> None:
    plan = faults.blackout(faults.clean_plan(STAMPS), 0.1, np.random.default_rng(0))
    assert sum(o.depth_op == "blackout" for o in plan) == 6
    assert all(o.rgb_op == "" for o in plan)


def test_frozen_images_carry_the_truth_of_the_images_delivered() -> None:
    plan = faults.freeze(faults.clean_plan(STAMPS), 20, 15)
    assert {o.rgb for o in plan[20:35]} == {20} and {o.depth for o in plan[20:35]} == {20}
    assert {o.gt for o in plan[20:35]} == {20}
    assert [o.gt for o in plan[:20] + plan[35:]] == list(range(20)) + list(range(35, 60))
    assert plan[35].rgb == 35


def test_frozen_true_keeps_the_truth_of_where_the_camera_was() -> None:
    plan = faults.fault_plan("frozen_true", 60, STAMPS, np.random.default_rng(0))
    frozen = [o for o in plan if o.rgb != o.gt]
    assert len(frozen) == 14 and len({o.rgb for o in frozen}) == 1
    assert [o.gt for o in plan] == list(range(60))


def test_stop_repeats_a_frame_and_shifts_the_rest() -> None:
    plan = faults.stop(faults.clean_plan(STAMPS), 30, 30, RATE)
    assert len(plan) == 90
    assert {o.rgb for o in plan[30:61]} == {30} and plan[61].rgb == 31
    stems = [o.stem for o in plan]
    assert len(set(stems)) == 90  # new stems for the shifted frames
    assert np.allclose(np.diff([o.t_rgb for o in plan]), 1 / RATE)


def test_out_of_step_pairs_colour_with_the_next_depth() -> None:
    plan = faults.out_of_step(faults.clean_plan(STAMPS))
    assert [o.depth for o in plan[:-1]] == list(range(1, 60))
    assert all(o.t_depth == o.t_rgb for o in plan[:-1]) and math.isnan(plan[-1].t_depth)


def test_jitter_is_about_five_milliseconds() -> None:
    plan = faults.jitter(faults.clean_plan(STAMPS), 0.005, np.random.default_rng(0))
    err = np.array([o.t_rgb - t for o, t in zip(plan, STAMPS, strict=True)])
    assert 0.003 < err.std() < 0.007 and [o.stem for o in plan] == [f"{t:.6f}" for t in STAMPS]


def test_image_perturbations() -> None:
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (20, 30, 3), np.uint8)
    assert faults.exposure(rgb, 2.0).max() == 255 and faults.exposure(rgb, 1.0).tolist() == (
        rgb.tolist()
    )
    flat = np.full_like(rgb, 77)
    assert np.array_equal(faults.motion_blur(flat, 15), flat)
    blurred = faults.motion_blur(rgb, 15).astype(float)
    assert (
        np.abs(np.diff(blurred, axis=1)).mean()
        < np.abs(np.diff(rgb.astype(float), axis=1)).mean() / 3
    )
    raw = rng.integers(500, 5000, (20, 30)).astype(np.uint16)
    raw[0] = 0
    noisy = faults.depth_noise(raw, 50.0, rng)
    assert (noisy[0] == 0).all() and (noisy[1:] > 0).all()
    assert 40 < (noisy[1:].astype(float) - raw[1:]).std() < 60


def test_perfect_labels_of_a_frozen_frame_miss_the_view_it_does_not_show(tmp_path: Path) -> None:
    import cv2

    stamps = [0.0, 1 / RATE, 2 / RATE]
    for kind in ("plane", "scene"):
        (tmp_path / "gt" / kind).mkdir(parents=True)
        for i, t in enumerate(stamps):
            img = np.ones((4, 4), np.uint8)  # all ground
            img[:, : i + 1] = 2  # clutter in the first i + 1 columns
            cv2.imwrite(str(tmp_path / "gt" / kind / f"{t:.6f}.png"), img)
    src = faults.Source(tmp_path, stamps, [], [], 1000.0)
    plan = faults.freeze(faults.clean_plan(stamps), 0, 3, true_truth=True)
    stems = [o.stem for o in plan]
    # frame 0 is shown throughout: frame 1 differs in one column of four, frame 2 in two
    plane, scene = faults.delivered_truth_bound(src, plan, stems)
    assert math.isclose(plane, (1 + 0.75 + 0.5) / 3) and math.isclose(scene, plane)
    clean = faults.clean_plan(stamps)
    assert faults.delivered_truth_bound(src, clean, stems) == (1.0, 1.0)
    late = faults.out_of_step(clean)[:-1]  # the colour image still shows the scored view
    assert faults.delivered_truth_bound(src, late, [o.stem for o in late]) == (1.0, 1.0)


def test_reseed_is_the_clean_input_run_with_another_sampler_seed() -> None:
    from psmscene.batch import Pair
    from psmscene.config import Config

    rng = np.random.default_rng(0)
    assert faults.fault_plan("reseed", 60, STAMPS, rng) == faults.clean_plan(STAMPS)
    cfg = Pair(Path("seq"), Path("out"), faults.FAULT_CONFIG["reseed"]).config()
    assert cfg.features.jlinkage_seed != Config().features.jlinkage_seed
    assert set(faults.FAULT_CONFIG) <= set(faults.FAULTS)


@pytest.mark.slow
def test_a_shelf_front_in_line_with_a_pillar_face_stays_furniture_when_frames_drop(
    tmp_path: Path,
) -> None:
    """corridor:1 of the development range with 10 % of its frames dropped (the sweep's
    drop10; its drop30 showed the same until the tracker took a JPEG's own luminance, a
    grey image one grey level apart, issue 13): a 1.87 m shelf front (its top seen) and,
    3 m on along its line, a
    floor-to-ceiling pillar's 0.5 m face, both 0.43 m in front of the right wall. J-linkage
    joined them into one line, seen tall over the pillar only; the line counted as tall and
    wide, so the shelf front was kept as a wall over the wall behind it (Scene 0.76 at the
    last scored frame, 0.96 with the rule). The height must come from a plane itself wider
    than a pillar (hypotheses.tall_by_width)."""
    from config_runs import per_frame_scores

    src, plan, seed = faults.planned("corridor:1", "drop10", 60)
    seq = tmp_path / "drop10"
    faults.write_plan(src, plan, seq, seed)

    def last_scene(rule: str) -> float:
        config = f"[hypotheses]\ntall_by_width = {rule}\n"
        return per_frame_scores(seq, tmp_path, rule, config)[-1]["scene_accuracy"]

    assert last_scene("true") >= 0.93
    assert last_scene("false") < 0.80

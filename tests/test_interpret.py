"""The streaming API (paper Fig. 1): Interpreter.step / finish and the Recorder, on the first
frames of the cached synthetic corner scene."""

from __future__ import annotations

import itertools
import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from config_runs import per_frame_scores

from psmscene.cli import main
from psmscene.config import Config
from psmscene.frames import ClutterRegion, Frame, PoseQuality
from psmscene.interpret import FrameResult, Interpretation, Interpreter
from psmscene.io.labels import read_label_png
from psmscene.io.recorder import Recorder, Truth
from psmscene.io.sequence import open_sequence
from psmscene.psm.model import PSMHypothesis
from psmscene.synth.cache import cached_scene

N = 12  # frames of the scene used
EVERY = 5  # labels for i % EVERY == 0


@pytest.fixture(scope="module")
def seq_path() -> Path:
    return cached_scene("corner", seed=0, frames=30)


def frames(path: Path) -> Iterator[Frame]:
    return itertools.takewhile(lambda f: f.index < N, open_sequence(path))


def stream(path: Path, cfg: Config) -> tuple[list[FrameResult], Interpretation]:
    interp = Interpreter(cfg)
    results = [interp.step(f, labels=f.index % EVERY == 0) for f in frames(path)]
    return results, interp.finish()


@pytest.fixture(scope="module")
def streamed(seq_path: Path) -> tuple[list[FrameResult], Interpretation]:
    return stream(seq_path, Config())


def test_step_gives_a_pose_and_a_model_per_frame(
    streamed: tuple[list[FrameResult], Interpretation],
) -> None:
    results, _ = streamed
    assert [r.index for r in results] == list(range(N))
    for r in results:
        assert r.world_from_camera.shape == (4, 4)
        assert np.allclose(r.world_from_camera[:3, :3].T @ r.world_from_camera[:3, :3], np.eye(3))
        assert isinstance(r.model, PSMHypothesis)
        assert isinstance(r.pose.quality, PoseQuality)
        assert set(r.timings) >= {"backproject", "ground", "pose", "features", "hypotheses"}
    # the first camera sits above the world origin (the ground point under it)
    assert np.abs(results[0].world_from_camera[:2, 3]).max() < 1e-9
    assert abs(results[0].world_from_camera[2, 3] - 0.88) < 0.03
    assert results[-1].model.walls, "the corner's walls are found within a few frames"


def test_labels_only_when_asked(streamed: tuple[list[FrameResult], Interpretation]) -> None:
    results, _ = streamed
    for r in results:
        if r.index % EVERY == 0:
            assert r.plane_labels is not None and r.scene_labels is not None
            assert r.plane_labels.shape == (480, 640) and r.plane_labels.dtype == np.uint16
            assert r.scene_labels.shape == (480, 640) and r.scene_labels.dtype == np.uint16
            assert "labels" in r.timings
        else:
            assert r.plane_labels is None and r.scene_labels is None
            assert "labels" not in r.timings


def test_finish_gives_the_model_and_the_clutter(
    streamed: tuple[list[FrameResult], Interpretation],
) -> None:
    results, final = streamed
    assert final.frames == N
    assert [w.id for w in final.model.walls] == [w.id for w in results[-1].model.walls]
    assert final.ground is results[-1].ground
    assert final.hypotheses >= 1 and 0.0 <= final.posterior <= 1.0
    assert final.clutter, "a cluttered corner leaves clutter"
    for region in final.clutter:
        assert isinstance(region, ClutterRegion)
        assert region.points.ndim == 2 and region.points.shape[1] == 3 and len(region.points)


def test_two_interpreters_with_the_same_config_agree(
    seq_path: Path, streamed: tuple[list[FrameResult], Interpretation]
) -> None:
    results, final = streamed
    again, final2 = stream(seq_path, Config())
    for a, b in zip(results, again, strict=True):
        assert np.array_equal(a.world_from_camera, b.world_from_camera)
        assert a.hypotheses == b.hypotheses
        assert [(w.id, w.alpha, w.d) for w in a.model.walls] == [
            (w.id, w.alpha, w.d) for w in b.model.walls
        ]
        if a.plane_labels is not None:
            assert np.array_equal(a.plane_labels, b.plane_labels)
            assert np.array_equal(a.scene_labels, b.scene_labels)
    assert len(final.clutter) == len(final2.clutter)
    for ra, rb in zip(final.clutter, final2.clutter, strict=True):
        assert np.array_equal(ra.points, rb.points)


def test_the_feature_sampler_is_seeded_by_the_config() -> None:
    cfg = Config()
    cfg.features.jlinkage_seed = 7
    rng = Interpreter(cfg).perception.rng
    assert rng.bit_generator.state == np.random.default_rng(7).bit_generator.state


def test_the_recorder_writes_what_the_cli_writes(
    seq_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cli_out, api_out = tmp_path / "cli", tmp_path / "api"
    args = ["run", str(seq_path), "--out", str(cli_out), "--quiet"]
    assert main([*args, "--max-frames", str(N), "--label-every", str(EVERY)]) == 0
    capsys.readouterr()

    cfg = Config()
    cfg.output.label_every = EVERY
    seq = open_sequence(seq_path)
    rec = Recorder(api_out, cfg, name=seq.path.name)
    interp = Interpreter(cfg)
    for frame in frames(seq_path):
        rec.add(interp.step(frame, labels=frame.index % EVERY == 0))
    assert seq.gt_dir is not None
    truth = Truth([p.stem for p in seq.pairs[:N]], seq.gt_dir, seq.groundtruth)
    recording = rec.close(interp.finish(), truth=truth)
    assert recording.frames == N and recording.metrics is not None

    files = sorted(p.relative_to(cli_out) for p in cli_out.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(api_out) for p in api_out.rglob("*") if p.is_file())
    assert Path("interpretation.json") in files and Path("metrics.json") in files
    assert len([f for f in files if f.parts[0] == "labels"]) == 2 * len(range(0, N, EVERY))
    for f in files:
        a, b = cli_out / f, api_out / f
        if f.suffix == ".png" and f.parts[0] == "labels":
            assert np.array_equal(read_label_png(a), read_label_png(b)), f
        elif f.suffix == ".json":
            assert json.loads(a.read_text()) == json.loads(b.read_text()), f
        elif f.name != "map.png":
            assert a.read_bytes() == b.read_bytes(), f


def test_a_new_recorder_removes_a_stale_interpretation(tmp_path: Path) -> None:
    (tmp_path / "interpretation.json").write_text("{}")
    Recorder(tmp_path, Config())
    assert not (tmp_path / "interpretation.json").exists()


def test_the_pipelined_mode_takes_any_iterable_of_frames(
    seq_path: Path, streamed: tuple[list[FrameResult], Interpretation]
) -> None:
    from psmscene.pipeline import run_pipelined

    results, final = streamed
    gen = (f for f in frames(seq_path))  # a plain generator, iterated by the forked child
    interp, piped = run_pipelined(
        gen, Config(), lambda i: i % EVERY == 0, keep_rgb=lambda i: i % EVERY == 0
    )
    got = list(piped)
    assert [r.index for r in got] == list(range(N))
    # the colour frame comes back only where asked for (overlays, video)
    assert [r.rgb is not None for r in got] == [i % EVERY == 0 for i in range(N)]
    kept = [(a, b) for a, b in zip(results, got, strict=True) if b.rgb is not None]
    assert all(np.array_equal(a.rgb, b.rgb) for a, b in kept)
    for a, b in zip(results, got, strict=True):
        assert np.array_equal(a.world_from_camera, b.world_from_camera)
        if a.plane_labels is not None:
            assert np.array_equal(a.scene_labels, b.scene_labels)
    assert [w.id for w in interp.finish().model.walls] == [w.id for w in final.model.walls]


@pytest.mark.slow
def test_the_corner_shelf_face_is_not_a_wall_whatever_the_jlinkage_draws(tmp_path: Path) -> None:
    """The built-in corner with J-linkage seed 13 (seed 5 until the tracker took a JPEG's
    own luminance, issue 13): the shelf's face, seen before the stretch of wall behind it
    up to the room's corner, once made a hypothesis with a recess behind it that won from
    frame 20 (Plane 0.95 there, 0.93 by frame 40). A recess must close
    (hypotheses.recess_must_close); with the rule off the scene still shows the failure."""
    seq = cached_scene("corner", seed=0, frames=30)

    def plane_per_frame(rule: str) -> list[float]:
        config = f"[features]\njlinkage_seed = 13\n[hypotheses]\nrecess_must_close = {rule}\n"
        return [f["plane_accuracy"] for f in per_frame_scores(seq, tmp_path, rule, config)]

    assert min(plane_per_frame("true")) >= 0.99
    assert min(plane_per_frame("false")) < 0.97

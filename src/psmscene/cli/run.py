"""`psmscene run SEQ --out OUT`: interpret a sequence and write CONTRACT.md section 2."""

from __future__ import annotations

import argparse
import gc
import itertools
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from psmscene.cli.common import (
    add_camera_option,
    add_config_option,
    add_quiet_option,
    command_parser,
    load_config,
    require_at_least,
)
from psmscene.cli.progress import progress_bar
from psmscene.config import Config
from psmscene.frames import Frame
from psmscene.interpret import STAGES, FrameResult, Interpretation, Interpreter
from psmscene.io.recorder import Recorder, Recording, Truth
from psmscene.io.sources import FrameSource, add_source_options, open_source, options_from_args
from psmscene.io.tum_lists import ASSOCIATION_MAX_DIFF
from psmscene.presets import PRESETS, apply_preset
from psmscene.process_age import process_age
from psmscene.sync import realign

if TYPE_CHECKING:
    from psmscene.rerun_view import RerunLogger


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = command_parser(
        sub,
        "run",
        description="Interpret an RGB-D sequence on-line: the Planar Semantic Model (ground "
        "and walls) and the clutter it does not explain.",
    )
    p.add_argument(
        "seq",
        type=Path,
        help="TUM-layout folder (CONTRACT.md section 1), ROS 1 .bag, ROS 2 bag folder or .mcap",
    )
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--label-every", type=int, default=None, help="write labels for i %% N == 0")
    add_config_option(p)
    p.add_argument("--preset", choices=sorted(PRESETS), help="likelihood preset (see README)")
    p.add_argument("--no-clutter", action="store_true", help="paper's ablation: no clutter concept")
    add_camera_option(p)
    p.add_argument("--max-frames", type=int, default=None, help="stop after N frames")
    add_quiet_option(p, "no progress bar or summary")
    p.add_argument(
        "--video",
        type=Path,
        metavar="MP4",
        help="also write a video: the label overlay and the growing map side by side, one "
        "frame per input frame at the sequence's rate (OpenCV mp4v)",
    )
    p.add_argument(
        "--no-overlays",
        action="store_true",
        help="do not write overlays/STEM.png (output.overlays = false)",
    )
    p.add_argument(
        "--pipelined",
        action="store_true",
        help="use a second core: a second process reads and perceives frame t+1 while this "
        "one interprets frame t (identical results)",
    )
    add_source_options(p)
    g = p.add_argument_group("rerun viewer (pip install 'psmscene[viz]')")
    g.add_argument("--rerun", action="store_true", help="stream the run to a rerun viewer")
    g.add_argument("--rerun-save", type=Path, metavar="RRD", help="record the run as an .rrd file")
    return p


def build_config(args: argparse.Namespace) -> Config:
    """The run's configuration: --config, then --preset, --no-clutter and --label-every."""
    cfg = load_config(args.config)
    if args.preset:
        apply_preset(cfg, args.preset)
    if args.no_clutter:
        cfg.likelihood.use_clutter = False
    require_at_least("--label-every", args.label_every, 1)
    if args.label_every is not None:
        cfg.output.label_every = args.label_every
    if getattr(args, "no_overlays", False):
        cfg.output.overlays = False
    return cfg


def _results(
    seq: FrameSource,
    cfg: Config,
    total: int,
    pipelined: bool = False,
    viz: RerunLogger | None = None,
    video: bool = False,
    lag_changes: list[tuple[int, int]] | None = None,
) -> tuple[Interpreter, Iterator[FrameResult]]:
    """The interpreter and its results over the first ``total`` frames (two cores with
    ``pipelined``; identical results); ``lag_changes`` collects the colour / depth pairing
    changes (psmscene.sync)."""
    every = cfg.output.label_every
    overlays = cfg.output.overlays

    def colour(i: int) -> bool:
        """Only the overlays, the video and the viewer show colour (issue 13)."""
        return video or viz is not None or (overlays and i % every == 0)

    frames: Iterator[Frame] = itertools.takewhile(
        lambda f: f.index < total, seq.frames(colour=colour)
    )
    frames = realign(frames, cfg.grid, lag_changes)
    if viz is not None:
        frames = viz.watch(frames)
    if pipelined:
        from psmscene.pipeline import run_pipelined

        return run_pipelined(
            frames,
            cfg,
            lambda i: i % every == 0,
            keep_rgb=colour,
        )
    interp = Interpreter(cfg)
    return interp, interp.run(frames, lambda f: f.index % every == 0)


@dataclass(frozen=True, slots=True)
class SequenceRun:
    """What :func:`run_sequence` returns: the recording, the final interpretation, the
    seconds the frames took (end-of-run files excluded) and the frames it skipped."""

    recording: Recording
    final: Interpretation
    elapsed: float
    skipped: list[tuple[str, str]]
    lag_changes: list[tuple[int, int]] = field(default_factory=list)  # (frame, depth lag)
    times: RunTimes | None = None  # where the whole process's time went


@dataclass(slots=True)
class RunTimes:
    """Wall-clock seconds of the parts of a whole ``psmscene run`` process (issue 13)."""

    # the process's age when the frame loop started (psmscene.process_age): for
    # `psmscene run`, whose process runs one sequence, its start-up; a process that runs
    # many (a batch worker) counts its earlier sequences in it too
    startup: float
    first_frame: float  # the first frame: the compiled kernels load (or compile) on it
    frames: float  # the other frames
    outputs: float  # after the last frame: the final model, scores, files written
    prior: tuple[str, float] | None = None  # other work of the process within its start-up

    @property
    def total(self) -> float:
        """The whole process, as far as it has gone."""
        return self.startup + self.first_frame + self.frames + self.outputs


def run_sequence(
    seq: FrameSource,
    out: Path,
    cfg: Config,
    total: int | None = None,
    pipelined: bool = False,
    on_result: Callable[[int, FrameResult], None] | None = None,
    video: Path | None = None,
    viz: RerunLogger | None = None,
) -> SequenceRun:
    """Interpret the first ``total`` frames of ``seq`` (all if None) into ``out``
    (CONTRACT.md section 2), scoring when SEQ/gt exists: the job of ``psmscene run``, also
    run by ``psmscene batch`` per pair. ``on_result(frames_done, result)`` is called after
    each frame; ``video`` is the ``--video`` file, ``viz`` the rerun logger."""
    total = len(seq) if total is None else min(len(seq), total)
    gt_dir = getattr(seq, "gt_dir", None)
    recorder = Recorder(
        out, cfg, seq.path.name, video, getattr(seq, "rate", None), keep_labels=gt_dir is not None
    )
    age = process_age()
    start = time.perf_counter()
    first: float | None = None
    lag_changes: list[tuple[int, int]] = []
    interp, results = _results(seq, cfg, total, pipelined, viz, video is not None, lag_changes)
    seen: set[int] = set()
    for result in results:
        if first is None:
            first = time.perf_counter() - start
        recorder.add(result)
        seen.add(result.index)
        if viz is not None:
            viz.log(result)
        if on_result is not None:
            on_result(recorder.frames, result)
    skipped = skipped_frames(seq, total, seen)
    elapsed = time.perf_counter() - start
    final = interp.finish()
    truth = None
    if gt_dir is not None:
        truth = Truth([p.stem for p in seq.pairs[:total]], gt_dir, seq.groundtruth)  # type: ignore[attr-defined]
    recording = recorder.close(final, len(skipped), truth)
    if viz is not None:
        viz.close(final)
    first = elapsed if first is None else first
    times = RunTimes(age, first, elapsed - first, time.perf_counter() - start - elapsed)
    return SequenceRun(recording, final, elapsed, skipped, lag_changes, times)


def run(args: argparse.Namespace) -> int:
    cfg = build_config(args)
    seq = open_source(args.seq, options_from_args(args))
    # the modules' objects (numpy, numba, psmscene) are there for good: the collector's full
    # passes during the run need not walk them again (a third of its time)
    gc.freeze()
    return execute(args, cfg, seq)


def execute(args: argparse.Namespace, cfg: Config, seq: FrameSource) -> int:
    """The run on an opened frame source (a folder, a bag, a live camera)."""
    viz = open_viz(args, seq.path.name)
    total = len(seq) if args.max_frames is None else min(len(seq), args.max_frames)
    with progress_bar(total, seq.path.name, args.quiet) as bar:

        def advance(_done: int, result: FrameResult) -> None:
            bar.set_postfix_str(f"{result.hypotheses} hypotheses", refresh=False)
            bar.update()

        video = getattr(args, "video", None)  # `live` has no --video
        r = run_sequence(seq, args.out, cfg, total, args.pipelined, advance, video, viz)
    recording, final, elapsed, skipped = r.recording, r.final, r.elapsed, r.skipped
    times = r.times
    prior = getattr(args, "prior_work", None)  # `psmscene demo`: rendering the scene
    if times is not None and prior is not None:
        times = replace(times, prior=prior)
    if not args.quiet:
        print(format_summary(seq, recording, final, elapsed, skipped, r.lag_changes, times))
    return 0


def open_viz(args: argparse.Namespace, name: str) -> RerunLogger | None:
    """The rerun logger of ``--rerun`` / ``--rerun-save``, or None."""
    if not (args.rerun or args.rerun_save):
        return None
    from psmscene.rerun_view import RerunLogger

    return RerunLogger(name, spawn=args.rerun, save=args.rerun_save)


SUMMARY_LIST = 5  # frames named per category in the summary; the warnings name every one


def skipped_frames(seq: FrameSource, total: int, seen: set[int]) -> list[tuple[str, str]]:
    """(stem, why) of the first ``total`` pairs that produced no result: unreadable frames
    (counted in this process, or in the reader process with ``--pipelined``)."""
    reasons: dict[int, str] = getattr(seq, "skip_reasons", {})
    return [
        (p.stem, reasons.get(p.index, "could not be read (see the warning above)"))
        for p in seq.pairs[:total]
        if p.index not in seen
    ]


def _first(items: list[str], total: int) -> str:
    shown = ", ".join(items[:SUMMARY_LIST])
    return shown + (f", ... ({total - SUMMARY_LIST} more)" if total > SUMMARY_LIST else "")


def input_lines(seq: FrameSource, skipped: list[tuple[str, str]]) -> list[str]:
    """Summary lines naming the frames skipped as unreadable and those left unpaired."""
    lines = []
    if skipped:
        named = [f"{stem} ({why})" for stem, why in skipped]
        lines.append(f"  skipped       {len(skipped)} unreadable: {_first(named, len(named))}")
    u = seq.unpaired
    tol = f"within {ASSOCIATION_MAX_DIFF:g} s"
    for count, stamps, what, other in (
        (u.rgb, u.rgb_stamps, "colour", "depth"),
        (u.depth, u.depth_stamps, "depth", "colour"),
    ):
        if count:
            first = _first([f"{t:.6f}" for t in stamps], count)
            lines.append(
                f"  unpaired      {count} {what} frames with no {other} frame {tol}, "
                f"not used: {first}"
            )
    return lines


def whole_process_lines(frames: int, times: RunTimes | None) -> list[str]:
    """The summary line of where the whole process's wall time went (issue 13): none when
    no frame was interpreted."""
    if times is None or frames < 1:
        return []
    rest = f", {frames - 1} more {times.frames:.2f} s" if frames > 1 else ""
    prior = f" ({times.prior[0]} {times.prior[1]:.2f} s of it)" if times.prior else ""
    return [
        f"  whole process {times.total:.2f} s ({frames / times.total:.1f} fps): start-up "
        f"{times.startup:.2f} s{prior}, first frame {times.first_frame:.2f} s (numba's "
        f"kernels load, or after an install compile, on it){rest}, outputs {times.outputs:.2f} s"
    ]


#: the parts of :func:`whole_process_lines`, as :func:`parse_whole_process` returns them
WHOLE_PROCESS_PARTS = ("total", "startup", "first_frame", "frames", "outputs")


def parse_whole_process(summary: str) -> dict[str, float] | None:
    """The seconds of the whole-process line of a run's summary (:func:`whole_process_lines`)
    by part (``WHOLE_PROCESS_PARTS``; ``frames`` 0 for a one-frame run), or None when the
    summary has no such line."""
    for line in summary.splitlines():
        words = line.split()
        if words[:2] != ["whole", "process"]:
            continue
        try:
            got = {
                "total": float(words[2]),
                "startup": float(words[words.index("start-up") + 1]),
                "first_frame": float(words[words.index("frame") + 1]),
                "outputs": float(words[words.index("outputs") + 1]),
            }
            got["frames"] = float(words[words.index("more") + 1]) if "more" in words else 0.0
        except (ValueError, IndexError):
            return None
        return got
    return None


def format_summary(
    seq: FrameSource,
    rec: Recording,
    final: Interpretation,
    elapsed: float,
    skipped: list[tuple[str, str]] | None = None,
    lag_changes: list[tuple[int, int]] | None = None,
    times: RunTimes | None = None,
) -> str:
    """The report printed at the end of ``psmscene run``."""
    out = rec.out_dir
    fps = rec.frames / max(elapsed, 1e-9)
    stage_line = "  ".join(
        f"{k} {1000 * float(np.median(rec.timings[k])):.1f}" for k in STAGES if rec.timings.get(k)
    )
    lines = [
        f"psmscene run: {seq.path} -> {out}",
        f"  frames        {rec.frames} in {elapsed:.1f} s ({fps:.1f} fps), skipped "
        f"{seq.skipped if skipped is None else len(skipped)}",
        *input_lines(seq, [] if skipped is None else skipped),
        *whole_process_lines(rec.frames, times),
        f"  median ms     {stage_line}",
        f"  model         {len(final.model.walls)} walls, posterior {final.posterior:.2f}, "
        f"{final.hypotheses} hypotheses",
        f"  clutter       {len(final.clutter)} regions, {rec.clutter_points} voxels",
        f"  pose          {rec.poor_poses} poor frames, {rec.predicted_poses} predicted, "
        f"{rec.ground_fallbacks} ground fall-backs",
    ]
    for index, lag in lag_changes or []:
        which = {-1: "the previous", 0: "its own", 1: "the next"}[lag]
        lines.append(
            f"  pairing       from frame {index} each colour image takes the depth image "
            f"listed with {which} colour frame (the images show the streams out of step; "
            "grid.sync_window = 0 turns this off)"
        )
    if rec.repeated_stems:
        n = len(rec.repeated_stems)
        lines.append(
            f"  frozen        {n} frames repeat the images of the frame before (a stalled "
            f"stream): {_first(rec.repeated_stems, n)}; each is labelled from the last new "
            "frame's pose and model (pose.skip_repeated)"
        )
    if rec.new_view_stems:
        n = len(rec.new_view_stems)
        lines.append(
            f"  new views     {n} frame{'s' if n != 1 else ''} the tracker could not relate to "
            "the one before, with the ground beyond a rigid mount's jump (separate snapshots, "
            f"a carried camera): {_first(rec.new_view_stems, n)}; the ground, pose and model "
            "restart at each, and the final model is that of the last view (ground.new_view = "
            "false turns this off)"
        )
    if rec.noisy_frames:
        lines.append(
            f"  depth         {rec.noisy_frames} frames far noisier than the recent ones "
            "(tracked allowing for it; the model not changed by them)"
        )
    metrics = rec.metrics
    if metrics is not None:
        ate = "n/a" if metrics.ate_rmse is None else f"{100 * metrics.ate_rmse:.1f} cm"
        lines.append(
            f"  scores        plane {100 * metrics.plane_accuracy:.2f} %  scene "
            f"{100 * metrics.scene_accuracy:.2f} %  ATE {ate}  ({metrics.frames_scored} frames)"
        )
    lines.append(f"  pictures      {out / 'map.png'}, labels in {out / 'labels'}")
    if (out / "overlays").is_dir():
        lines.append(f"  overlays      {out / 'overlays'}")
    if (out / "occupancy.yaml").is_file():
        lines.append(f"  planner map   {out / 'occupancy.yaml'} (ROS map_server)")
    return "\n".join(lines)

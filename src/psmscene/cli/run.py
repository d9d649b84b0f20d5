"""`psmscene run SEQ --out OUT`: interpret a sequence and write CONTRACT.md section 2."""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from pathlib import Path

import numpy as np

from psmscene.config import Config
from psmscene.errors import ConfigError
from psmscene.io.atomic import write_text_atomic
from psmscene.io.labels import write_label_png
from psmscene.io.trajectory import format_tum
from psmscene.presets import PRESETS, apply_preset


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "run",
        help="interpret a sequence: PSM + clutter (CONTRACT.md section 2)",
        description="Interpret an RGB-D sequence on-line: the Planar Semantic Model (ground "
        "and walls) and the clutter it does not explain.",
    )
    p.add_argument("seq", type=Path, help="sequence folder (TUM layout, CONTRACT.md section 1)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--label-every", type=int, default=None, help="write labels for i %% N == 0")
    p.add_argument("--config", type=Path, help="TOML file overriding parameters")
    p.add_argument("--preset", choices=sorted(PRESETS), help="likelihood preset (see README)")
    p.add_argument("--no-clutter", action="store_true", help="paper's ablation: no clutter concept")
    p.add_argument("--camera", help="intrinsics preset fr1|fr2|fr3 or a camera.json")
    p.add_argument("--max-frames", type=int, default=None, help="stop after N frames")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    p.add_argument(
        "--pipelined",
        action="store_true",
        help="use a second core: a second process reads and perceives frame t+1 while this "
        "one interprets frame t (identical results)",
    )
    return p


def build_config(args: argparse.Namespace) -> Config:
    cfg = Config.load(args.config) if args.config else Config()
    if args.preset:
        apply_preset(cfg, args.preset)
    if args.no_clutter:
        cfg.likelihood.use_clutter = False
    if args.label_every is not None:
        if args.label_every < 1:
            raise ConfigError("--label-every", "must be at least 1")
        cfg.output.label_every = args.label_every
    return cfg


class Progress:
    """A one-line progress bar with frames per second, on a terminal only."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total = total
        self.enabled = enabled and sys.stderr.isatty()
        self.start = time.perf_counter()
        self.last = 0.0

    def update(self, done: int, hypotheses: int) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self.last < 0.2 and done < self.total:
            return
        self.last = now
        rate = done / max(now - self.start, 1e-9)
        width = 30
        filled = int(width * done / max(self.total, 1))
        bar = "#" * filled + "-" * (width - filled)
        sys.stderr.write(
            f"\r[{bar}] {done}/{self.total} frames  {rate:5.1f} fps  {hypotheses:3d} hypotheses"
        )
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")


def run(args: argparse.Namespace) -> int:
    from psmscene.evaluation import score_sequence
    from psmscene.interpret import STAGES, Interpreter
    from psmscene.io.interpretation import interpretation_dict, write_clutter, write_interpretation
    from psmscene.io.sequence import open_sequence
    from psmscene.mapplot import draw_map

    cfg = build_config(args)
    seq = open_sequence(args.seq, camera=args.camera)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    (out / "interpretation.json").unlink(missing_ok=True)  # present only when complete
    every = cfg.output.label_every
    total = len(seq) if args.max_frames is None else min(len(seq), args.max_frames)
    progress = Progress(total, not args.quiet)
    stamps: list[float] = []
    poses: list[np.ndarray] = []
    stems: list[str] = []
    timings: dict[str, list[float]] = {s: [] for s in STAGES}
    path_xy: list[np.ndarray] = []
    poor = predicted = fallbacks = 0
    start = time.perf_counter()
    if args.pipelined:
        from psmscene.pipeline import run_pipelined

        interp, results = run_pipelined(
            args.seq, cfg, total, lambda i: i % every == 0, camera=args.camera
        )
    else:
        interp = Interpreter(cfg)
        frames = itertools.takewhile(lambda f: f.index < total, seq)
        results = interp.run(frames, lambda f: f.index % every == 0)
    for result in results:
        want = result.plane_labels is not None
        stems.append(result.stem)
        stamps.append(result.timestamp)
        poses.append(result.world_from_camera)
        path_xy.append(result.world_from_camera[:2, 3].copy())
        for k, v in result.timings.items():
            timings[k].append(v)
        poor += result.pose.quality != "good"
        predicted += result.pose.predicted
        fallbacks += not result.ground.measured
        if want and result.plane_labels is not None and result.scene_labels is not None:
            write_label_png(out / "labels" / "plane" / f"{result.stem}.png", result.plane_labels)
            write_label_png(out / "labels" / "scene" / f"{result.stem}.png", result.scene_labels)
        progress.update(len(stems), result.hypotheses)
    progress.close()
    elapsed = time.perf_counter() - start
    final = interp.finish()
    write_text_atomic(out / "trajectory.txt", format_tum(stamps, poses))
    write_clutter(out, final.clutter)
    clutter_pts = (
        np.concatenate([r.points for r in final.clutter]) if final.clutter else np.zeros((0, 3))
    )
    draw_map(
        out / "map.png",
        final.model,
        np.array(path_xy) if path_xy else np.zeros((0, 2)),
        clutter_pts,
        title=f"{seq.path.name}: {len(final.model.walls)} walls, {len(final.clutter)} clutter regions",
    )
    metrics = None
    if seq.gt_dir is not None:
        from psmscene.evaluation import write_metrics

        metrics = score_sequence(
            [p.stem for p in seq.pairs[:total]],
            seq.gt_dir,
            out,
            every,
            seq.groundtruth,
            model_walls=final.model.walls,  # interpretation.json is written last
        )
        write_metrics(out / "metrics.json", metrics)
    doc = interpretation_dict(
        final.frames,
        final.model,
        final.ground,
        final.clutter,
        final.hypotheses,
        final.posterior,
        extra={
            "trajectory": "trajectory.txt",
            "label_every": every,
            "skipped_frames": seq.skipped,
            "use_clutter": cfg.likelihood.use_clutter,
        },
    )
    write_interpretation(out / "interpretation.json", doc)
    if not args.quiet:
        fps = len(stems) / max(elapsed, 1e-9)
        print(f"psmscene run: {seq.path} -> {out}")
        print(
            f"  frames        {len(stems)} in {elapsed:.1f} s ({fps:.1f} fps), skipped {seq.skipped}"
        )
        stage_line = "  ".join(
            f"{k} {1000 * float(np.median(v)):.1f}" for k, v in timings.items() if v
        )
        print(f"  median ms     {stage_line}")
        print(
            f"  model         {len(final.model.walls)} walls, posterior {final.posterior:.2f}, "
            f"{final.hypotheses} hypotheses"
        )
        print(f"  clutter       {len(final.clutter)} regions, {len(clutter_pts)} voxels")
        print(
            f"  pose          {poor} poor frames, {predicted} predicted, {fallbacks} ground fall-backs"
        )
        if metrics is not None:
            ate = "n/a" if metrics.ate_rmse is None else f"{100 * metrics.ate_rmse:.1f} cm"
            print(
                f"  scores        plane {100 * metrics.plane_accuracy:.2f} %  scene "
                f"{100 * metrics.scene_accuracy:.2f} %  ATE {ate}  ({metrics.frames_scored} frames)"
            )
        print(f"  pictures      {out / 'map.png'}, labels in {out / 'labels'}")
    return 0

"""Replay the colour / depth pairing check (psmscene.sync, issue 11) on whole sequences.

For every frame i of each sequence the alignment of colour image i with the depth images of
frames i-1 .. i+2 is computed once (``sync.alignment`` of ``sync.colour_gradient`` and
``sync.depth_edges``, on the frames as the reader pairs them); the vote and the lag
decision (``sync.vote``, ``sync.LagVotes``) are then replayed for two streams:

* **in step** (the sequence as it is): every frame on a pairing other than its own is wrong;
* **depth one frame late** (colour i listed with the depth image of frame i + 1, the fault
  sweep's ``out_of_step``): every frame not re-paired with its own depth image is a miss.

The pipeline's realign gives the same decisions (it sees the same scores); the replay is
only faster, so that settings can be compared over many scenes. Scenes are rendered like
``suite.py``'s (development range unless ``--range validation``), or given as folders.

    PYTHONPATH=src python benchmarks/suite.py ... (renders DIR/seq), then
    PYTHONPATH=src python benchmarks/sync_replay.py --range development --per-family 10 \\
        --out DIR [--margin 0.08] [--min-votes 8] [--min-edge-pixels 100] [--per-scene]
    PYTHONPATH=src python benchmarks/sync_replay.py --seqs SEQ [SEQ ...]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import suite

from psmscene import sync
from psmscene.config import GridConfig
from psmscene.io.sources import open_source

OFFSETS = (-1, 0, 1, 2)  # depth frame i + offset against colour frame i


def alignments(seq: Path) -> np.ndarray:
    """(n, 4) alignment of colour i with depth i-1, i, i+1, i+2 (NaN where none)."""
    grads, edges = [], []
    for frame in open_source(seq):
        grads.append(sync.colour_gradient(frame.rgb))
        edges.append(sync.depth_edges(frame.depth))
    n = len(grads)
    out = np.full((n, len(OFFSETS)), np.nan)
    for i in range(n):
        for k, off in enumerate(OFFSETS):
            if 0 <= i + off < n:
                out[i, k] = sync.alignment(grads[i], edges[i + off])
    return out


def replay(scores: np.ndarray, cur: int, cfg: GridConfig) -> tuple[list[int | None], list[int]]:
    """Votes and the lag after each frame, ``scores`` columns cur-1, cur, cur+1 as lags
    -1, 0, +1 (the first frame has no previous one, the last no next one: no vote)."""
    votes = sync.LagVotes(cfg.sync_window, cfg.sync_min_votes, cfg.sync_ratio)
    cast: list[int | None] = []
    lags: list[int] = []
    n = len(scores)
    for i, s in enumerate(scores):
        v = None
        if 0 < i < n - 1:
            v = sync.vote([float(s[cur - 1]), float(s[cur]), float(s[cur + 1])])
        cast.append(v)
        lags.append(votes.add(v))
    return cast, lags


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seqs", nargs="*", type=Path, default=[])
    ap.add_argument("--range", choices=("development", "validation"), default="development")
    ap.add_argument("--per-family", type=int, default=0)
    ap.add_argument("--families", nargs="*", default=list(suite.FAMILIES))
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--out", type=Path, default=Path("/tmp/psmscene_sync_replay"))
    ap.add_argument("--margin", type=float, default=sync.VOTE_MARGIN)
    ap.add_argument("--min-votes", type=int, default=GridConfig().sync_min_votes)
    ap.add_argument("--min-edge-pixels", type=int, default=sync.MIN_EDGE_PIXELS)
    ap.add_argument("--per-scene", action="store_true")
    args = ap.parse_args(argv)
    sync.VOTE_MARGIN = args.margin
    sync.MIN_EDGE_PIXELS = args.min_edge_pixels
    cfg = GridConfig(sync_min_votes=args.min_votes)
    seeds = suite.DEVELOPMENT if args.range == "development" else suite.VALIDATION
    seqs = list(args.seqs)
    for family in args.families:
        for seed in list(seeds)[: args.per_family]:
            scene = suite.Scene(family, seed, args.frames, args.out)
            suite._render(scene)
            seqs.append(scene.seq)
    right = wrong = none = wrong_frames = missed = total = 0
    for seq in seqs:
        scores = alignments(seq)
        cast, lags = replay(scores, 1, cfg)  # in step: column 1 is the frame's own depth
        _, late_lags = replay(scores, 2, cfg)  # depth late: its own depth is now the previous
        r = sum(v == 0 for v in cast)
        w = sum(v is not None and v != 0 for v in cast)
        wf = sum(lag != 0 for lag in lags)
        m = sum(lag != -1 for lag in late_lags[:-1])
        right, wrong, none = right + r, wrong + w, none + cast.count(None)
        wrong_frames, missed, total = wrong_frames + wf, missed + m, total + len(cast)
        if args.per_scene:
            print(f"{seq.name:28s} votes {r:3d} right {w:3d} wrong; in step: {wf:3d} frames "
                  f"wrongly paired; one late: {m:3d} of {len(cast) - 1} not re-paired")  # fmt: skip
    print(
        f"{len(seqs)} sequences, margin {args.margin:g}, {args.min_votes} votes, "
        f"{args.min_edge_pixels} edge pixels: in step {right} right / {wrong} wrong / {none} no "
        f"votes, {wrong_frames} frames wrongly paired; depth one frame late: "
        f"{100 * missed / max(total - len(seqs), 1):.0f} % of frames not re-paired"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

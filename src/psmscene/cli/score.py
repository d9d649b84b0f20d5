"""``psmscene score SEQ OUT``: score an interpretation against SEQ/gt (CONTRACT.md section 3)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from psmscene.cli.common import command_parser
from psmscene.errors import ConfigError, InputError
from psmscene.evaluation import Metrics, score_sequence, sequence_stems, write_metrics


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = command_parser(
        sub,
        "score",
        description=(
            "Plane and Scene Accuracy of OUT/labels against SEQ/gt, clutterness, and the "
            "ATE of OUT/trajectory.txt against SEQ/groundtruth.txt when both exist. "
            "Writes OUT/metrics.json."
        ),
    )
    p.add_argument("seq", type=Path, metavar="SEQ", help="sequence folder with gt/")
    p.add_argument("out", type=Path, metavar="OUT", help="output folder of `psmscene run`")
    p.add_argument(
        "--label-every",
        type=int,
        default=10,
        metavar="N",
        help="score frames whose 0-based index i has i %% N == 0 (default 10)",
    )
    return p


def format_table(metrics: Metrics) -> str:
    """A small human-readable table of the scores."""
    ate = "-" if metrics.ate is None else f"{100.0 * metrics.ate.rmse:.2f}"
    ate_note = "" if metrics.ate is None else f"  ({metrics.ate.poses} poses)"
    rows = [
        ("frames scored", f"{metrics.frames_scored}"),
        ("labels missing", f"{metrics.frames_missing}"),
        ("Plane Accuracy %", f"{100.0 * metrics.plane_accuracy:.2f}"),
        ("Scene Accuracy %", f"{100.0 * metrics.scene_accuracy:.2f}"),
        ("clutterness %", f"{100.0 * metrics.clutterness:.2f}"),
        ("ATE RMSE cm", ate + ate_note),
    ]
    for w in metrics.walls or ():
        if w.pred_id is None:
            rows.append((f"true wall {w.truth_id}", "not in the model"))
        else:
            rows.append(
                (
                    f"true wall {w.truth_id}",
                    f"wall {w.pred_id}: angle {math.degrees(w.angle_error):.2f} deg, "
                    f"offset {100 * w.offset_error:.1f} cm",
                )
            )
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def run(args: argparse.Namespace) -> int:
    seq: Path = args.seq
    out: Path = args.out
    if not seq.is_dir():
        raise InputError(seq, "no such sequence folder")
    if not (seq / "gt").is_dir():
        raise InputError(seq / "gt", "no ground truth to score against")
    if not out.is_dir():
        raise InputError(out, "no such output folder")
    if args.label_every < 1:
        raise ConfigError(None, f"--label-every must be >= 1, got {args.label_every}")
    stems = sequence_stems(seq)
    metrics = score_sequence(
        stems,
        seq / "gt",
        out,
        label_every=args.label_every,
        groundtruth=seq / "groundtruth.txt",
    )
    write_metrics(out / "metrics.json", metrics)
    print(format_table(metrics))
    print(f"wrote {out / 'metrics.json'}")
    return 0

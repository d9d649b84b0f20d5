"""``psmscene track SEQ --out OUT``: ground plane + 3-DoF pose per frame (paper II-A, II-B).

It is ``psmscene run`` without stage 2: the frames go through the same
:class:`psmscene.perceive.Perception` (depth limited to ``grid.max_depth``, which
``--max-depth`` overrides), so the trajectory is the one ``run`` writes. Writes
``OUT/trajectory.txt`` (camera-to-world, TUM format, readable by evo) and
``OUT/track.csv`` (one row per frame: the ground plane found and how the pose was obtained),
and prints a summary. ``SEQ/groundtruth.txt`` is never used by the tracking: when it exists
it is read once, after the last frame, only to report the ATE of the result.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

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
from psmscene.errors import ConfigError, InputError
from psmscene.frames import Frame, GroundPlane, PoseEstimate, PoseQuality
from psmscene.io.atomic import write_text_atomic
from psmscene.io.sources import add_source_options
from psmscene.io.trajectory import Trajectory, read_tum_trajectory, write_tum_trajectory
from psmscene.perceive import Perception

CSV_HEADER = (
    "stem,timestamp,ground_height,pitch_deg,roll_deg,ground_measured,correspondences,"
    "inliers,icp_residual,predicted,quality,x,y,theta_deg,ms,new_view"
)


@dataclass(slots=True)
class TrackRow:
    """What ``track`` records of one frame."""

    stem: str
    timestamp: float
    ground: GroundPlane
    estimate: PoseEstimate
    world_from_camera: np.ndarray  # 4x4
    ms: float  # ground + pose time for this frame
    new_view: bool = False  # the ground, pose and model restarted here (ground.new_view)

    def csv(self) -> str:
        g, e = self.ground, self.estimate
        p = e.pose
        return (
            f"{self.stem},{self.timestamp:.6f},{g.height:.4f},{math.degrees(g.pitch):.3f},"
            f"{math.degrees(g.roll):.3f},{int(g.measured)},{e.correspondences},{e.inliers},"
            f"{e.icp_residual:.5f},{int(e.predicted)},{e.quality},{p.x:.4f},{p.y:.4f},"
            f"{math.degrees(p.theta):.3f},{self.ms:.2f},{int(self.new_view)}"
        )


@dataclass(slots=True)
class TrackSummary:
    """Counts over a run."""

    rows: list[TrackRow] = field(default_factory=list)

    @property
    def frames(self) -> int:
        return len(self.rows)

    def count(self, predicate: Callable[[TrackRow], bool]) -> int:
        return sum(1 for r in self.rows if predicate(r))

    def trajectory(self) -> Trajectory:
        stamps = np.array([r.timestamp for r in self.rows], dtype=np.float64)
        poses = np.array([r.world_from_camera for r in self.rows], dtype=np.float64)
        return Trajectory(stamps, poses.reshape(-1, 4, 4))


def track_frames(
    frames: Iterable[Frame],
    cfg: Config,
    progress: Callable[[int], None] | None = None,
) -> TrackSummary:
    """Stage 1 up to the pose over ``frames`` (:meth:`psmscene.perceive.Perception.track`,
    the same path as ``psmscene run``, so the same trajectory)."""
    perception = Perception(cfg)
    summary = TrackSummary()
    for k, frame in enumerate(frames):
        t = perception.track(frame)
        ms = 1000.0 * sum(t.timings.values())
        summary.rows.append(
            TrackRow(
                frame.stem, frame.timestamp, t.ground, t.pose, t.world_from_camera, ms, t.new_view
            )
        )
        if progress is not None:
            progress(k + 1)
    return summary


def write_outputs(out: Path, summary: TrackSummary) -> None:
    """OUT/trajectory.txt (TUM, camera-to-world) and OUT/track.csv, atomically."""
    out.mkdir(parents=True, exist_ok=True)
    traj = summary.trajectory()
    write_tum_trajectory(out / "trajectory.txt", traj.timestamps, list(traj.poses))
    lines = [CSV_HEADER, *(r.csv() for r in summary.rows)]
    write_text_atomic(out / "track.csv", "\n".join(lines) + "\n")


def path_length(positions: np.ndarray) -> float:
    """Length of a polyline of (N, 3) positions, metres."""
    if len(positions) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(positions, axis=0), axis=1).sum())


def format_summary(summary: TrackSummary, groundtruth: Path | None) -> str:
    """The report printed at the end of a run (ATE only when ground truth exists)."""
    n = summary.frames
    rows = summary.rows
    ms = np.array([r.ms for r in rows]) if rows else np.zeros(1)
    heights = np.array([r.ground.height for r in rows]) if rows else np.zeros(1)
    pitch = np.degrees([r.ground.pitch for r in rows]) if rows else np.zeros(1)
    roll = np.degrees([r.ground.roll for r in rows]) if rows else np.zeros(1)
    measured = summary.count(lambda r: r.ground.measured)
    lines = [
        f"frames              {n}",
        f"ground measured     {measured} ({n - measured} used the filtered plane)",
        f"ground height m     median {np.median(heights):.3f}  "
        f"(min {heights.min():.3f}, max {heights.max():.3f})",
        f"camera pitch deg    median {np.median(pitch):.2f}  roll median {np.median(roll):.2f}",
        f"constant-motion     {summary.count(lambda r: r.estimate.predicted)} frames "
        "(too few KLT inliers, or an implausible fit)",
        f"poor / lost         {summary.count(lambda r: r.estimate.quality == PoseQuality.POOR)}"
        f" / {summary.count(lambda r: r.estimate.quality == PoseQuality.LOST)} frames",
        f"path length m       {path_length(summary.trajectory().positions):.3f} (estimated)",
        f"ms per frame        median {np.median(ms):.1f} (ground + pose)",
    ]
    views = summary.count(lambda r: r.new_view)
    if views:
        lines.append(
            f"new views           {views} frame{'s' if views != 1 else ''} (the tracker lost "
            "the camera and the ground moved beyond a rigid mount's jump: the ground and pose "
            "restarted there)"
        )
    bad = summary.count(lambda r: r.estimate.quality != PoseQuality.GOOD)
    if n and bad > 0.2 * n:
        lines.append(
            f"warning: tracking is poor on {bad} of {n} frames: the camera does not move "
            "like a wheeled robot with a rigid mount (roll/pitch changes or too little texture "
            "and structure); the 3-DoF trajectory is unreliable"
        )
    if groundtruth is None:
        lines.append("ATE                 - (no groundtruth.txt)")
    else:
        from psmscene.evaluation import absolute_trajectory_error

        try:
            reference = read_tum_trajectory(groundtruth)
            ate = absolute_trajectory_error(summary.trajectory(), reference)
        except InputError as exc:
            lines.append(f"ATE                 - ({exc.problem})")
        else:
            ref_len = path_length(reference.positions)
            share = f", {100.0 * ate.rmse / ref_len:.2f} % of the path" if ref_len > 0 else ""
            lines.append(
                f"ATE RMSE m          {ate.rmse:.4f}  (max {ate.max:.4f}, {ate.poses} poses"
                f"{share}; groundtruth.txt read only for this score)"
            )
    return "\n".join(lines)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = command_parser(
        sub,
        "track",
        description=(
            "Run the ground-plane (II-A) and pose (II-B) stages of `psmscene run` over "
            "SEQ (the same path, so the same trajectory). Writes "
            "OUT/trajectory.txt (camera-to-world, TUM format) and OUT/track.csv, and prints "
            "a summary; when SEQ/groundtruth.txt exists its ATE is reported at the end "
            "(the tracking itself never reads it)."
        ),
    )
    p.add_argument(
        "seq", type=Path, metavar="SEQ", help="TUM-layout folder, ROS 1 .bag, ROS 2 folder or .mcap"
    )
    p.add_argument("--out", type=Path, required=True, metavar="OUT", help="output folder")
    add_config_option(p)
    add_camera_option(p)
    add_source_options(p)
    p.add_argument(
        "--frames", type=int, metavar="N", help="track only the first N frames (default: all)"
    )
    p.add_argument(
        "--max-depth",
        type=float,
        metavar="M",
        help="depth readings beyond M metres are treated as no reading (overrides grid.max_depth)",
    )
    add_quiet_option(p)
    return p


def run(args: argparse.Namespace) -> int:
    from psmscene.io.sources import open_source, options_from_args

    cfg = load_config(args.config)
    require_at_least("--frames", args.frames, 1)
    if args.max_depth is not None:
        if not args.max_depth > 0:
            raise ConfigError("--max-depth", f"must be positive, got {args.max_depth}")
        cfg.grid.max_depth = args.max_depth
    out: Path = args.out
    if out.exists() and not out.is_dir():
        raise InputError(out, "exists and is not a folder")
    seq = open_source(args.seq, options_from_args(args))
    total = len(seq) if args.frames is None else min(args.frames, len(seq))
    bar = progress_bar(total, "tracking", args.quiet)

    def progress(k: int) -> None:
        bar.update(k - bar.n)

    with bar:
        summary = track_frames(
            seq.frames(range(total), prefetch=2, colour=lambda _: False), cfg, progress
        )
    write_outputs(out, summary)
    print(format_summary(summary, seq.groundtruth))
    print(f"wrote {out / 'trajectory.txt'} and {out / 'track.csv'}")
    return 0

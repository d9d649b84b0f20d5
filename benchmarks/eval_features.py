"""Accuracy of the per-frame features on the synthetic scenes with exact truth (paper II-D).

    /work/venv/bin/python benchmarks/eval_features.py [--scenes corner lab ...] [--every 5]
        [--line jlinkage|ransac] [--oracle-ground] [--seq DIR ...]

Each scene comes from ``psmscene.synth.cache.cached_scene(name)`` (or ``--seq`` folders with
the same gt/ layout). The ground stage (GroundEstimator) runs on every frame in order, as in
the pipeline; every ``--every``-th frame is scored. Only this script reads the truth: the
features are computed with world_from_camera = the TRUE camera-to-world pose of
groundtruth.txt, so feature errors are not pose errors (``--oracle-ground`` also replaces
the estimated ground plane and mask by gt/mount.json and the gt ground pixels).

Scores per scene:

* walls: a true wall (gt/psm.json) is *visible* in a frame when its gt/scene pixels (label
  100 + id, valid depth) cover at least 0.5 m of its line (5 cm bins along the true line,
  each with at least 10 working-grid pixels: a few stray readings at the sensor's range
  limit do not make a wall visible).
  It is *found* when a vertical-plane feature has angle error <= 2 deg and offset <= 3 cm.
  ``frames ok`` = share of scored frames in which every visible wall is found (target
  >= 95 %); ``recall`` = found / visible over all (frame, wall) pairs; angle and offset
  errors are those of the best feature within 5 deg / 10 cm of each visible wall.
* splits: two features within 5 deg / 10 cm of one wall, apart along it with no true
  opening (gap of gt/psm.json segments) between them, count as a spurious split; one such
  feature spanning a true opening counts as bridged (right when the opening is occluded).
* clutter: of the clutter pixels (gt label 2, valid) that are not VERTICAL, the share that
  is POINT_SET (target >= 90 %); and how the clutter pixels split over the kinds.
* pixels: share of gt wall pixels that are VERTICAL and of gt ground pixels that are GROUND.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from itertools import pairwise  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from psmscene.camera import backproject  # noqa: E402
from psmscene.config import Config  # noqa: E402
from psmscene.features.extract import LineFitter, extract_features  # noqa: E402
from psmscene.frames import (  # noqa: E402
    FrameFeatures,
    GroundPlane,
    PixelKind,
    VerticalPlaneFeature,
)
from psmscene.geometry import angle_difference, transform_points  # noqa: E402
from psmscene.ground import GroundEstimator  # noqa: E402
from psmscene.io.labels import read_label_png  # noqa: E402
from psmscene.io.sequence import open_sequence  # noqa: E402
from psmscene.io.trajectory import read_tum_trajectory  # noqa: E402

SCENES = ["corner", "lab", "corridor", "intersection", "empty_room"]
MAX_ANGLE = math.radians(2.0)
MAX_OFFSET = 0.03
NEAR_ANGLE = math.radians(5.0)
NEAR_OFFSET = 0.10
VISIBLE_LENGTH = 0.5  # m
BIN = 0.05  # m, bins along a wall for its visible length
BIN_MIN_PIXELS = 10  # working-grid pixels a bin needs to count as seen
CLUTTER, WALL_BASE, GROUND_LABEL = 2, 100, 1


def line_error(alpha: float, d: float, true_alpha: float, true_d: float) -> tuple[float, float]:
    """(angle error rad, offset error m) between two normalised map lines."""
    da = angle_difference(alpha, true_alpha)
    dd = d - true_d if abs(alpha - true_alpha) <= math.pi / 2 else d + true_d
    return da, abs(dd)


def feature_error(f: VerticalPlaneFeature, true_alpha: float, true_d: float) -> tuple[float, float]:
    """(angle error, offset) of a feature to a true line; the offset is the distance of the
    feature's midpoint from the true line (|d - d_true| grows with the distance of the
    segment from the world origin: 1 deg at 4 m is 7 cm; that stricter test is also counted,
    as ``recall |dd|``)."""
    mid = 0.5 * (f.start + f.end)
    off = abs(mid[0] * math.cos(true_alpha) + mid[1] * math.sin(true_alpha) - true_d)
    return angle_difference(f.alpha, true_alpha), off


def ransac_fitter(cfg: Config) -> LineFitter:
    """The sequential-RANSAC baseline (features/line_ransac.py) with cfg's thresholds."""
    from psmscene.features.line_ransac import RansacLineParams, fit_line_segments_ransac

    params = RansacLineParams.from_config(cfg.features)

    def fit(xy: np.ndarray, w: np.ndarray, rng: np.random.Generator, origin: np.ndarray):
        return fit_line_segments_ransac(xy, w, params, rng, origin=origin)

    return fit


@dataclass
class WallStats:
    visible: int = 0
    found: int = 0
    found_d: int = 0  # with |d - d_true| <= 3 cm instead of the midpoint offset
    split: int = 0  # two matching features of one wall with no true opening between them
    bridged: int = 0  # a matching feature spanning a true opening (seen or occluded)
    angle_err: list[float] = field(default_factory=list)
    offset_err: list[float] = field(default_factory=list)


@dataclass
class SceneStats:
    name: str
    frames: int = 0
    frames_ok: int = 0
    walls: WallStats = field(default_factory=WallStats)
    clutter_free: int = 0  # clutter pixels not VERTICAL
    clutter_covered: int = 0  # of those, POINT_SET
    clutter_kinds: np.ndarray = field(default_factory=lambda: np.zeros(6, np.int64))
    wall_px: int = 0
    wall_vertical: int = 0
    ground_px: int = 0
    ground_ground: int = 0
    ms: list[float] = field(default_factory=list)
    n_vertical: list[int] = field(default_factory=list)
    n_sets: list[int] = field(default_factory=list)
    misses: list[str] = field(default_factory=list)


def _openings(wall: dict) -> list[tuple[float, float]]:
    """Along-line intervals of the gaps between a true wall's segments."""
    a = float(wall["alpha"])
    u = np.array([-math.sin(a), math.cos(a)])
    spans = sorted(
        tuple(sorted((float(np.dot(sg["start"], u)), float(np.dot(sg["end"], u)))))
        for sg in wall["segments"]
    )
    return [(spans[i][1], spans[i + 1][0]) for i in range(len(spans) - 1)]


def _splits(near: list[VerticalPlaneFeature], wall: dict) -> tuple[int, int]:
    """(spurious splits, bridged openings) among the features along one true wall."""
    a = float(wall["alpha"])
    u = np.array([-math.sin(a), math.cos(a)])
    spans = sorted(tuple(sorted((float(f.start @ u), float(f.end @ u)))) for f in near)
    opens = _openings(wall)
    split = 0
    for (_, e0), (s1, _) in pairwise(spans):
        if s1 <= e0:
            continue  # overlapping pieces: not a split
        if not any(o0 < s1 + 0.1 and o1 > e0 - 0.1 for o0, o1 in opens):
            split += 1
    bridged = sum(1 for t0, t1 in spans for o0, o1 in opens if t0 < o0 - 0.1 and t1 > o1 + 0.1)
    return split, bridged


def score_frame(
    stats: SceneStats,
    feats: FrameFeatures,
    labels: np.ndarray,
    world_points: np.ndarray,
    valid: np.ndarray,
    walls: list[dict],
    stem: str,
) -> None:
    """Add one frame's scores (module doc) to ``stats``."""
    kind = feats.pixel_kind
    ok = True
    for wall in walls:
        px = valid & (labels == WALL_BASE + int(wall["id"]))
        if not px.any():
            continue
        a, d = float(wall["alpha"]), float(wall["d"])
        xy = world_points[px][:, :2]
        t = -xy[:, 0] * math.sin(a) + xy[:, 1] * math.cos(a)
        _, per_bin = np.unique(np.floor(t / BIN), return_counts=True)
        covered = int(np.count_nonzero(per_bin >= BIN_MIN_PIXELS)) * BIN
        if covered < VISIBLE_LENGTH:
            continue
        stats.walls.visible += 1
        errs = [feature_error(f, a, d) for f in feats.vertical]
        found = any(e[0] <= MAX_ANGLE and e[1] <= MAX_OFFSET for e in errs)
        split, bridged = _splits(
            [
                f
                for f, e in zip(feats.vertical, errs, strict=True)
                if e[0] <= NEAR_ANGLE and e[1] <= NEAR_OFFSET
            ],
            wall,
        )
        stats.walls.split += split
        stats.walls.bridged += bridged
        near = [e for e in errs if e[0] <= NEAR_ANGLE and e[1] <= NEAR_OFFSET]
        if near:
            best = min(near, key=lambda e: e[0] / MAX_ANGLE + e[1] / MAX_OFFSET)
            stats.walls.angle_err.append(math.degrees(best[0]))
            stats.walls.offset_err.append(best[1])
        stats.walls.found_d += any(
            (e := line_error(f.alpha, f.d, a, d))[0] <= MAX_ANGLE and e[1] <= MAX_OFFSET
            for f in feats.vertical
        )
        if found:
            stats.walls.found += 1
        else:
            ok = False
            what = f"{math.degrees(near[0][0]):.1f}deg/{100 * near[0][1]:.1f}cm" if near else "-"
            stats.misses.append(f"{stem} wall {wall['id']} ({covered:.1f} m visible, {what})")
    stats.frames += 1
    stats.frames_ok += ok
    clutter = valid & (labels == CLUTTER)
    stats.clutter_kinds += np.bincount(kind[clutter], minlength=6)
    free = clutter & (kind != PixelKind.VERTICAL)
    stats.clutter_free += int(free.sum())
    stats.clutter_covered += int(np.sum(free & (kind == PixelKind.POINT_SET)))
    wall_px = valid & (labels >= WALL_BASE)
    stats.wall_px += int(wall_px.sum())
    stats.wall_vertical += int(np.sum(wall_px & (kind == PixelKind.VERTICAL)))
    g = valid & (labels == GROUND_LABEL)
    stats.ground_px += int(g.sum())
    stats.ground_ground += int(np.sum(g & (kind == PixelKind.GROUND)))
    stats.n_vertical.append(len(feats.vertical))
    stats.n_sets.append(len(feats.point_sets))


def evaluate_sequence(
    path: Path,
    cfg: Config,
    every: int,
    line_fit: LineFitter | None = None,
    oracle_ground: bool = False,
    max_frames: int | None = None,
) -> SceneStats:
    """Scores of one gt sequence folder (module doc)."""
    cv2.setNumThreads(1)
    seq = open_sequence(path)
    traj = read_tum_trajectory(path / "groundtruth.txt")
    psm = json.loads((path / "gt" / "psm.json").read_text())
    mount = json.loads((path / "gt" / "mount.json").read_text())
    stride = cfg.grid.stride
    estimator = GroundEstimator(cfg.ground, stride)
    stats = SceneStats(path.name)
    n = len(seq) if max_frames is None else min(len(seq), max_frames)
    for frame in seq.frames(range(n)):
        points = backproject(frame.depth, frame.camera, stride)
        ground = estimator.estimate(frame, points)
        if frame.index % every:
            continue
        labels = read_label_png(path / "gt" / "scene" / f"{frame.stem}.png")[::stride, ::stride]
        valid = points[..., 2] > 0
        if oracle_ground:
            p, r = float(mount["pitch"]), float(mount["roll"])
            normal = np.array([math.sin(r) * math.cos(p), -math.cos(r) * math.cos(p), -math.sin(p)])
            ground = GroundPlane(normal, float(mount["height"]), labels == GROUND_LABEL, stride)
        k = int(np.argmin(np.abs(traj.timestamps - frame.timestamp)))
        world_from_camera = traj.poses[k]
        t0 = time.perf_counter()
        feats = extract_features(
            points,
            valid,
            ground,
            world_from_camera,
            frame.camera,
            cfg.features,
            np.random.default_rng(frame.index),
            line_fit=line_fit,
        )
        stats.ms.append(1e3 * (time.perf_counter() - t0))
        world_points = transform_points(world_from_camera, points.astype(np.float64))
        score_frame(stats, feats, labels, world_points, valid, psm["walls"], frame.stem)
    return stats


def report(all_stats: list[SceneStats]) -> str:
    head = (
        f"{'scene':<13}{'frames':>7}{'ok %':>7}{'recall %':>9}{'|dd| %':>7}{'walls':>7}"
        f"{'ang med/p95 deg':>17}{'off med/p95 cm':>16}{'clutter->set %':>15}"
        f"{'wall px V %':>12}{'gnd px G %':>11}{'#V':>5}{'#C':>5}{'split':>6}{'bridge':>7}"
        f"{'ms med':>8}"
    )
    lines = [head]
    for s in all_stats:
        w = s.walls
        ang = np.array(w.angle_err) if w.angle_err else np.array([np.nan])
        off = 100 * np.array(w.offset_err) if w.offset_err else np.array([np.nan])
        cl = 100 * s.clutter_covered / s.clutter_free if s.clutter_free else float("nan")
        lines.append(
            f"{s.name.split('-')[0]:<13}{s.frames:>7}{100 * s.frames_ok / max(s.frames, 1):>7.1f}"
            f"{100 * w.found / max(w.visible, 1):>9.1f}{100 * w.found_d / max(w.visible, 1):>7.1f}"
            f"{w.visible:>7}"
            f"{np.median(ang):>8.2f} /{np.percentile(ang, 95):>6.2f}"
            f"{np.median(off):>8.2f} /{np.percentile(off, 95):>5.2f}"
            f"{cl:>15.1f}{100 * s.wall_vertical / max(s.wall_px, 1):>12.1f}"
            f"{100 * s.ground_ground / max(s.ground_px, 1):>11.1f}"
            f"{np.mean(s.n_vertical):>5.1f}{np.mean(s.n_sets):>5.1f}{w.split:>6}{w.bridged:>7}"
            f"{np.median(s.ms):>8.1f}"
        )
    lines.append("clutter pixels by kind (ground / ceiling / vertical / point set / noise), %:")
    for s in all_stats:
        ck = 100 * s.clutter_kinds[1:] / max(int(s.clutter_kinds.sum()), 1)
        lines.append(f"  {s.name.split('-')[0]:<13}" + " / ".join(f"{v:.1f}" for v in ck))
    return "\n".join(lines)


def config_with(overrides: list[str]) -> Config:
    """Config() with ``section.key=value`` overrides (TOML values)."""
    import tomllib

    table: dict[str, dict] = {}
    for item in overrides:
        key, _, value = item.partition("=")
        section, _, name = key.partition(".")
        table.setdefault(section, {})[name] = tomllib.loads(f"v = {value}")["v"]
    return Config.from_dict(table)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", nargs="*", default=SCENES)
    ap.add_argument("--seq", nargs="*", default=[], type=Path, help="extra gt sequence folders")
    ap.add_argument("--every", type=int, default=5, help="score every N-th frame")
    ap.add_argument("--frames", type=int, default=None, help="use only the first N frames")
    ap.add_argument("--line", choices=["jlinkage", "ransac"], default="jlinkage")
    ap.add_argument("--oracle-ground", action="store_true")
    ap.add_argument("--misses", action="store_true", help="list every missed wall")
    ap.add_argument(
        "--set", nargs="*", default=[], metavar="SECTION.KEY=VALUE", help="config overrides"
    )
    args = ap.parse_args()
    cfg = config_with(args.set)
    line_fit = ransac_fitter(cfg) if args.line == "ransac" else None
    paths: list[Path] = list(args.seq)
    if args.scenes:
        from psmscene.synth.cache import cached_scene

        paths += [cached_scene(name) for name in args.scenes]
    all_stats = []
    for p in paths:
        s = evaluate_sequence(p, cfg, args.every, line_fit, args.oracle_ground, args.frames)
        all_stats.append(s)
        print(f"{p.name}: {s.frames} frames scored", file=sys.stderr, flush=True)
        if args.misses:
            for m in s.misses:
                print("  missed", m, file=sys.stderr)
    print(f"line fitter: {args.line}; ground: {'oracle' if args.oracle_ground else 'estimated'}")
    print(report(all_stats))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Speed of the per-frame feature stage (paper II-D) per sub-step, J-linkage vs the baseline.

    /work/venv/bin/python benchmarks/bench_features.py [--repeats 5] [--every 10]
        [--synth corner lab ...] [--no-real] [--quality]

One core: cv2.setNumThreads(1) and single-threaded BLAS / numba. Frames:

* the analytic scenes of tests/test_extract.py (corner with a box and a bin, a wall hidden
  by a cabinet, a wall with a doorway), exact ground;
* the psmscene.synth scenes (every ``--every``-th frame; the ground stage run over every
  frame; world_from_camera = the true pose) when psmscene.synth is importable;
* real frames from /work/shared/data/real (cmu_aims_lab_floor every 20th frame,
  felixchen_floor_boxes; ground stage per frame, pose = identity).

The back-projection and the ground stage are not timed. For each frame
:func:`extract_features` runs ``--repeats`` times; the per-frame figure is the median over
repeats, the reported figure the median over frames, in wall-clock ms and in process CPU
ms (steadier on a shared machine); ``best`` is the median over frames of the fastest
repeat, the figure closest to an idle core. The same frames are then run with the sequential-RANSAC
baseline (features/line_ransac.py, the thresholds of the config) in place of J-linkage.

``--quality`` also scores both line fitters on the synth scenes with
benchmarks/eval_features.py (wall recall, errors, clutter coverage) and on the analytic
scenes (walls found within 2 deg / 3 cm, spurious features).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))

import eval_features  # noqa: E402
import test_extract as scenes  # noqa: E402

from psmscene.camera import backproject  # noqa: E402
from psmscene.config import Config  # noqa: E402
from psmscene.features.extract import LineFitter, extract_features  # noqa: E402
from psmscene.frames import CameraIntrinsics, GroundPlane  # noqa: E402
from psmscene.ground import GroundEstimator  # noqa: E402
from psmscene.io.sequence import open_sequence  # noqa: E402
from psmscene.io.trajectory import read_tum_trajectory  # noqa: E402

REAL = Path("/work/shared/data/real")
STEPS = ["classify", "map", "jlinkage", "merge", "assign", "cluster", "point_sets"]


@dataclass
class BenchFrame:
    source: str
    points: np.ndarray
    valid: np.ndarray
    ground: GroundPlane
    world_from_camera: np.ndarray
    camera: CameraIntrinsics


def analytic_frames() -> list[BenchFrame]:
    out = []
    named = {
        "analytic corner": scenes.corner_scene(),
        "analytic cabinet": scenes.Scene(
            walls=[((3.0, 3.0), (3.0, -3.0))],
            boxes=[scenes.Box((2.0, 0.3), (0.4, 0.6), 0.0, 1.4)],
        ),
        "analytic doorway": scenes.Scene(
            walls=[((3.0, 3.0), (3.0, 0.6)), ((3.0, -0.3), (3.0, -3.0)), ((5.0, 4.0), (5.0, -4.0))]
        ),
    }
    for name, sc in named.items():
        depth, ids = scenes.render(sc)
        pts = backproject(depth, scenes.CAMERA, scenes.STRIDE)
        g = scenes.true_ground(sc, pts, ids[:: scenes.STRIDE, :: scenes.STRIDE])
        out.append(BenchFrame(name, pts, pts[..., 2] > 0, g, g.local_from_camera, scenes.CAMERA))
    return out


def sequence_frames(
    path: Path, cfg: Config, every: int, label: str, warmup_each: bool = False
) -> list[BenchFrame]:
    """Every ``every``-th frame of a TUM folder with its estimated ground (pose: gt or I)."""
    seq = open_sequence(path)
    traj = read_tum_trajectory(path / "groundtruth.txt") if seq.groundtruth else None
    est = GroundEstimator(cfg.ground, cfg.grid.stride)
    out = []
    for frame in seq.frames():
        if warmup_each:
            est = GroundEstimator(cfg.ground, cfg.grid.stride)  # unrelated snapshots
        pts = backproject(frame.depth, frame.camera, cfg.grid.stride)
        g = est.estimate(frame, pts)
        if frame.index % every:
            continue
        wfc = g.local_from_camera
        if traj is not None and (path / "gt").is_dir():
            wfc = traj.poses[int(np.argmin(np.abs(traj.timestamps - frame.timestamp)))]
        out.append(BenchFrame(label, pts, pts[..., 2] > 0, g, wfc, frame.camera))
    return out


def time_frames(
    frames: list[BenchFrame], cfg: Config, repeats: int, line_fit: LineFitter | None
) -> dict[str, dict[str, np.ndarray]]:
    """Per source: per-step wall ms (median over repeats) per frame, plus total wall/CPU."""
    res: dict[str, dict[str, list[float]]] = {}
    for i, f in enumerate(frames):
        per: dict[str, list[float]] = {}
        for _ in range(repeats):
            tm: dict[str, float] = {}
            c0 = time.process_time()
            t0 = time.perf_counter()
            extract_features(
                f.points,
                f.valid,
                f.ground,
                f.world_from_camera,
                f.camera,
                cfg.features,
                np.random.default_rng(i),
                line_fit=line_fit,
                timings=tm,
            )
            per.setdefault("total", []).append(1e3 * (time.perf_counter() - t0))
            per.setdefault("best", []).append(per["total"][-1])
            per.setdefault("cpu", []).append(1e3 * (time.process_time() - c0))
            for s in STEPS:
                per.setdefault(s, []).append(1e3 * tm.get(s, 0.0))
        r = res.setdefault(f.source, {})
        for k, v in per.items():
            r.setdefault(k, []).append(float(np.min(v) if k == "best" else np.median(v)))
    return {src: {k: np.array(v) for k, v in r.items()} for src, r in res.items()}


def print_timing(title: str, res: dict[str, dict[str, np.ndarray]]) -> None:
    print(
        f"\n{title}: median ms per frame (wall clock; cpu = process CPU time; "
        "best = fastest repeat, closest to an idle core)"
    )
    cols = ["frames", *STEPS, "total", "cpu", "best"]
    print(f"{'source':<22}" + "".join(f"{c:>11}" for c in cols))
    every: dict[str, list[float]] = {}
    for src, r in res.items():
        row = [f"{len(r['total']):>11d}"]
        for c in cols[1:]:
            row.append(f"{np.median(r[c]):>11.2f}")
            every.setdefault(c, []).extend(r[c].tolist())
        print(f"{src:<22}" + "".join(row))
    n = len(every["total"])
    print(
        f"{'all frames':<22}{n:>11d}" + "".join(f"{np.median(every[c]):>11.2f}" for c in cols[1:])
    )


def analytic_quality(cfg: Config, line_fit: LineFitter | None) -> str:
    """Walls found (<= 2 deg, <= 3 cm) and features matching no wall or box face."""
    cases = {
        "corner": scenes.corner_scene(),
        "cabinet": scenes.Scene(
            walls=[((3.0, 3.0), (3.0, -3.0))],
            boxes=[scenes.Box((2.0, 0.3), (0.4, 0.6), 0.0, 1.4)],
        ),
        "doorway": scenes.Scene(
            walls=[((3.0, 3.0), (3.0, 0.6)), ((3.0, -0.3), (3.0, -3.0)), ((5.0, 4.0), (5.0, -4.0))]
        ),
    }
    out = []
    for name, sc in cases.items():
        depth, ids = scenes.render(sc)
        pts = backproject(depth, scenes.CAMERA, scenes.STRIDE)
        g = scenes.true_ground(sc, pts, ids[:: scenes.STRIDE, :: scenes.STRIDE])
        feats = extract_features(
            pts, pts[..., 2] > 0, g, g.local_from_camera, scenes.CAMERA, cfg.features,
            np.random.default_rng(0),
            line_fit=line_fit,
        )  # fmt: skip
        lines = sorted(set(sc.wall_lines()))
        found = sum(bool(scenes.matches(feats, a, d)) for a, d in lines)
        faces = []
        for b in sc.boxes:
            c = b.corners()
            for k in range(4):
                p0, p1 = c[k], c[(k + 1) % 4]
                a = math.atan2(p1[0] - p0[0], -(p1[1] - p0[1]))
                faces.append(scenes.normalize_line(a, p0[0] * math.cos(a) + p0[1] * math.sin(a)))
        known = lines + faces
        spurious = sum(
            not any(
                (e := scenes.line_error(f.alpha, f.d, a, d))[0] < math.radians(5) and e[1] < 0.1
                for a, d in known
            )
            for f in feats.vertical
        )
        out.append(f"{name}: walls {found}/{len(lines)}, spurious {spurious}")
    return "; ".join(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--every", type=int, default=10)
    ap.add_argument("--synth", nargs="*", default=eval_features.SCENES)
    ap.add_argument("--no-real", action="store_true")
    ap.add_argument("--quality", action="store_true")
    ap.add_argument("--set", nargs="*", default=[], metavar="SECTION.KEY=VALUE")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    cfg = eval_features.config_with(args.set)
    frames = analytic_frames()
    synth_paths: list[Path] = []
    if args.synth:
        try:
            from psmscene.synth.cache import cached_scene

            synth_paths = [cached_scene(n) for n in args.synth]
        except ImportError:  # not on this branch yet: scenes already in the cache
            cache = Path(os.environ.get("PSMSCENE_CACHE", Path.home() / ".cache" / "psmscene"))
            for n in args.synth:
                found = sorted((cache / "synth").glob(f"{n}-s0-n*-v*"))
                synth_paths += found[-1:]
            if not synth_paths:
                print("psmscene.synth not available: synthetic scenes skipped", file=sys.stderr)
    for p in synth_paths:
        frames += sequence_frames(p, cfg, args.every, f"synth {p.name.split('-')[0]}")
    if not args.no_real and REAL.is_dir():
        frames += sequence_frames(REAL / "cmu_aims_lab_floor", cfg, 20, "real cmu_aims_lab")
        frames += sequence_frames(
            REAL / "felixchen_floor_boxes", cfg, 1, "real felixchen", warmup_each=True
        )
    # warm up (numba compile / cache load) on one frame
    ransac = eval_features.ransac_fitter(cfg)
    time_frames(frames[:1], cfg, 1, None)
    time_frames(frames[:1], cfg, 1, ransac)
    print_timing("J-linkage (the pipeline)", time_frames(frames, cfg, args.repeats, None))
    print_timing("sequential RANSAC baseline", time_frames(frames, cfg, args.repeats, ransac))
    if args.quality:
        for name, fit in (("J-linkage", None), ("RANSAC", ransac)):
            print(f"\nquality, {name}: analytic {analytic_quality(cfg, fit)}")
            stats = [eval_features.evaluate_sequence(p, cfg, args.every, fit) for p in synth_paths]
            if stats:
                print(eval_features.report(stats))
    return 0


if __name__ == "__main__":
    sys.exit(main())

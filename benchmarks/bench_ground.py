"""Speed and accuracy of the ground stage (paper II-A) on one core, with Open3D as the peer.

    /work/venv/bin/python benchmarks/bench_ground.py [--frames 30] [--no-open3d]

Frames are analytic 640x480 depth images (tests/ground_scene.py: a floor, boxes, a thin
leg and a wall, Kinect-like noise 0.0012 + 0.0019 (z - 0.4)^2) seen from several mounts;
the truth of each pixel is known. Reported per scene: median wall-clock ms per frame of
GroundEstimator.estimate with the working-grid points given, including the
back-projection, and the median process CPU time of estimate (steadier on a shared machine); height and normal errors; ground-mask precision and recall on the
working grid (stride 2). The peer is Open3D's PointCloud.segment_plane RANSAC on the same
working-grid points, its plane taken as the ground (points within its threshold).
When psmscene.synth is available, its scenes are scored the same way (gt/mount.json,
gt/scene label 1 = ground).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from ground_scene import CLUTTER_BOXES, FLOOR, Scene, make_frame, noisy, render  # noqa: E402

from psmscene.camera import backproject  # noqa: E402
from psmscene.config import GroundConfig  # noqa: E402
from psmscene.ground import GroundEstimator  # noqa: E402

STRIDE = 2
BASE = Scene(boxes=CLUTTER_BOXES)
SCENES = {
    "brief h0.8 p15 r2": BASE,
    "low h0.5 p25 r-3": replace(
        BASE, height=0.5, pitch=math.radians(25.0), roll=math.radians(-3.0), wall_x=3.0
    ),
    "high h1.1 p5, wall 6 m": replace(BASE, height=1.1, pitch=math.radians(5.0), wall_x=6.0),
    "table top 0.4 m": Scene(boxes=[(1.2, 3.0, -1.5, 1.5, 0.4)], wall_x=5.0),
}


def scores(mask: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    hit = np.count_nonzero(mask & truth)
    return hit / max(1, np.count_nonzero(mask)), hit / max(1, np.count_nonzero(truth))


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = float(a @ b) / float(np.linalg.norm(a) * np.linalg.norm(b))
    return math.degrees(math.acos(min(1.0, abs(c))))


def bench_scene(name: str, scene: Scene, frames: int, use_o3d: bool) -> None:
    depth, label = render(scene)
    truth = label[::STRIDE, ::STRIDE] == FLOOR
    rng = np.random.default_rng(0)
    est = GroundEstimator(GroundConfig(), STRIDE)
    cpu_given: list[float] = []
    t_given, t_full, err_h, err_n, prec, rec, measured = [], [], [], [], [], [], 0
    o3d_t, o3d_p, o3d_r, o3d_h = [], [], [], []
    frames_pts = []
    frames_in = []
    for i in range(frames):
        frame = make_frame(noisy(depth, rng), i)
        t0 = time.perf_counter()
        pts = backproject(frame.depth, frame.camera, STRIDE)
        c1, t1 = time.process_time(), time.perf_counter()
        g = est.estimate(frame, pts)
        c2, t2 = time.process_time(), time.perf_counter()
        t_given.append(t2 - t1)
        t_full.append(t2 - t0)
        cpu_given.append(c2 - c1)
        measured += g.measured
        err_h.append(abs(g.height - scene.height))
        err_n.append(angle_deg(g.normal_camera, scene.normal))
        p, r = scores(g.mask, truth)
        prec.append(p)
        rec.append(r)
        frames_pts.append(pts)
        frames_in.append(frame)
    # the new-view check's fresh measurement (Perception._new_view: only on frames the
    # tracker could not relate to the last whose filtered ground explains almost nothing)
    t_fresh = []
    for frame, pts in zip(frames_in, frames_pts, strict=True):
        t1 = time.perf_counter()
        est.measure_afresh(frame, pts)
        t_fresh.append(time.perf_counter() - t1)
    for pts in frames_pts if use_o3d else []:  # a separate pass: no cache interference
        t, p, r, eh = open3d_peer(pts, truth, scene)
        o3d_t.append(t)
        o3d_p.append(p)
        o3d_r.append(r)
        o3d_h.append(eh)
    ms = 1e3 * np.median(t_given)
    print(
        f"{name:24s} psmscene: {ms:5.2f} ms ({1e3 * np.median(t_full):5.2f} with backproject; "
        f"CPU {1e3 * np.median(cpu_given):5.2f})  "
        f"|dh| med {100 * np.median(err_h):.2f} max {100 * np.max(err_h):.2f} cm  "
        f"angle med {np.median(err_n):.3f} max {np.max(err_n):.3f} deg  "
        f"P {np.median(prec):.4f} (min {np.min(prec):.4f})  R {np.median(rec):.4f} "
        f"(min {np.min(rec):.4f})  measured {measured}/{frames}  "
        f"measure_afresh {1e3 * np.median(t_fresh):5.2f} ms"
    )
    if use_o3d:
        print(
            f"{'':24s} open3d:   {1e3 * np.median(o3d_t):6.2f} ms  "
            f"|dh| med {100 * np.median(o3d_h):.2f} cm  "
            f"P {np.median(o3d_p):.4f}  R {np.median(o3d_r):.4f}"
        )


O3D_THRESHOLD = 0.02  # m
O3D_ITERATIONS = 200


def open3d_peer(
    pts: np.ndarray, truth: np.ndarray, scene: Scene
) -> tuple[float, float, float, float]:
    """Open3D segment_plane on the valid working-grid points: (s, precision, recall, |dh|)."""
    import open3d as o3d

    flat = pts.reshape(-1, 3)
    valid = np.flatnonzero(flat[:, 2] > 0)
    t0 = time.perf_counter()
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(flat[valid].astype(np.float64)))
    model, inliers = cloud.segment_plane(O3D_THRESHOLD, 3, O3D_ITERATIONS)
    t = time.perf_counter() - t0
    mask = np.zeros(truth.size, bool)
    mask[valid[np.asarray(inliers, dtype=np.int64)]] = True
    p, r = scores(mask.reshape(truth.shape), truth)
    return t, p, r, abs(abs(float(model[3])) / float(np.linalg.norm(model[:3])) - scene.height)


def bench_synth(frames: int, use_o3d: bool) -> None:
    """The project's synthetic scenes (psmscene.synth): truth from gt/mount.json, gt/scene."""
    import importlib
    import json

    from psmscene.io.sequence import open_sequence

    cache = importlib.import_module("psmscene.synth.cache")
    scenes = importlib.import_module("psmscene.synth.scenes")
    for name in scenes.scene_names():
        path = cache.cached_scene(name, frames=frames)
        mount = json.loads((path / "gt" / "mount.json").read_text())
        truth_scene = Scene(
            height=mount["height"], pitch=mount["pitch"], roll=mount["roll"], boxes=[]
        )
        est = GroundEstimator(GroundConfig(), STRIDE)
        t_est, err_h, err_n, prec, rec, o3d_rows, measured = [], [], [], [], [], [], 0
        kept = []
        for frame in open_sequence(path).frames():
            label = cv2.imread(str(path / "gt" / "scene" / f"{frame.stem}.png"), -1)
            truth = label[::STRIDE, ::STRIDE] == FLOOR
            pts = backproject(frame.depth, frame.camera, STRIDE)
            t0 = time.perf_counter()
            g = est.estimate(frame, pts)
            t_est.append(time.perf_counter() - t0)
            measured += g.measured
            err_h.append(abs(g.height - truth_scene.height))
            err_n.append(angle_deg(g.normal_camera, truth_scene.normal))
            p, r = scores(g.mask, truth)
            prec.append(p)
            rec.append(r)
            kept.append((pts, truth))
        for pts, truth in kept if use_o3d else []:  # a separate pass, as above
            o3d_rows.append(open3d_peer(pts, truth, truth_scene))
        print(
            f"synth {name:18s} psmscene: {1e3 * np.median(t_est):5.2f} ms  "
            f"|dh| med {100 * np.median(err_h):.2f} max {100 * np.max(err_h):.2f} cm  "
            f"angle med {np.median(err_n):.3f} max {np.max(err_n):.3f} deg  "
            f"P {np.median(prec):.4f} (min {np.min(prec):.4f})  R {np.median(rec):.4f} "
            f"(min {np.min(rec):.4f})  measured {measured}/{len(t_est)}"
        )
        if o3d_rows:
            t, p, r, eh = (np.array(c) for c in zip(*o3d_rows, strict=True))
            print(
                f"{'':24s} open3d:   {1e3 * np.median(t):6.2f} ms  "
                f"|dh| med {100 * np.median(eh):.2f} cm  P {np.median(p):.4f}  R {np.median(r):.4f}"
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--no-open3d", action="store_true")
    ap.add_argument("--synth-frames", type=int, default=20, help="frames per synthetic scene")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    use_o3d = not args.no_open3d
    if use_o3d:
        try:
            import open3d as o3d

            o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
            o3d.utility.random.seed(0)
        except ImportError:
            print("open3d not installed: peer skipped")
            use_o3d = False
    print(
        f"{args.frames} frames per scene, 640x480, stride {STRIDE}, one thread; open3d "
        f"segment_plane(distance_threshold={O3D_THRESHOLD}, ransac_n=3, "
        f"num_iterations={O3D_ITERATIONS})"
    )
    for name, scene in SCENES.items():
        bench_scene(name, scene, args.frames, use_o3d)
    try:
        __import__("psmscene.synth.cache")
    except ImportError:
        print("psmscene.synth not available: synthetic scenes skipped")
    else:
        bench_synth(args.synth_frames, use_o3d)


if __name__ == "__main__":
    main()

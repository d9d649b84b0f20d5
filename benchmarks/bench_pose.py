"""Pose stage (paper II-B) speed and accuracy, beside Open3D's RGB-D odometry on the same frames.

    PYTHONPATH=src:tests /work/venv/bin/python benchmarks/bench_pose.py [SEQ ...] [--frames N]

With no SEQ, a rendered 640x480 sequence (tests/render_rgbd.py: textured floor and two walls,
Kinect-like depth noise, camera 0.8 m high pitched 15 degrees, a known planar path) is used.
A SEQ is a TUM-layout folder: its ground planes come from psmscene.ground (not timed here);
its groundtruth.txt, when present, is read only to score both trajectories.

Per sequence it prints the median milliseconds per frame of ``PoseTracker.track`` and of
Open3D's ``compute_rgbd_odometry`` (RGBDOdometryJacobianFromHybridTerm, the previous
motion as initial guess, chained to a trajectory; image conversion included), both on one
core (``cv2.setNumThreads(1)``, OMP_NUM_THREADS=1) and both as wall and CPU time, and the
ATE RMSE of each against ground truth (rigid alignment, psmscene.evaluation.ate).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import cv2
import numpy as np

from psmscene.camera import backproject
from psmscene.config import Config
from psmscene.evaluation import absolute_trajectory_error, associate_stamps
from psmscene.frames import Frame, GroundPlane, world_from_camera
from psmscene.geometry import Pose2
from psmscene.io.sequence import open_sequence
from psmscene.io.trajectory import Trajectory, read_tum_trajectory
from psmscene.pose import PoseTracker


@dataclass
class Sequence:
    name: str
    frames: list[Frame]
    grounds: list[GroundPlane]
    points: list[np.ndarray]
    reference: Trajectory | None


def rendered_sequence(n: int) -> Sequence:
    """A known planar path through the renderer's room (forward, turning, back)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from render_rgbd import default_scene, render, true_ground

    planes = default_scene(0)
    rng = np.random.default_rng(7)
    frames, grounds, points, poses = [], [], [], []
    for k in range(n):
        t = k / max(n - 1, 1)
        pose = Pose2(
            1.2 * t, 0.3 * math.sin(math.pi * t), math.radians(25.0) * math.sin(2 * math.pi * t)
        )
        frame, ground_px, wfc = render(planes, pose, index=k, noise=rng)
        g = true_ground(ground_px)
        frames.append(frame)
        grounds.append(g)
        points.append(backproject(frame.depth, frame.camera, g.stride))
        poses.append(wfc)
    stamps = np.array([f.timestamp for f in frames])
    return Sequence("rendered", frames, grounds, points, Trajectory(stamps, np.array(poses)))


def folder_sequence(path: Path, n: int | None, cfg: Config) -> Sequence:
    from psmscene.ground import GroundEstimator

    seq = open_sequence(path)  # as `psmscene track` reads it
    count = len(seq) if n is None else min(n, len(seq))
    stage = GroundEstimator(cfg.ground, cfg.grid.stride)
    frames, grounds, points = [], [], []
    for frame in seq.frames(range(count)):
        pts = backproject(frame.depth, frame.camera, cfg.grid.stride)
        frames.append(frame)
        grounds.append(stage.estimate(frame, pts))
        points.append(pts)
    ref = read_tum_trajectory(seq.groundtruth) if seq.groundtruth else None
    return Sequence(path.name, frames, grounds, points, ref)


def run_ours(
    seq: Sequence, cfg: Config
) -> tuple[Trajectory, list[float], list[float], dict[str, int]]:
    tracker = PoseTracker(cfg.pose)
    poses, wall, cpu = [], [], []
    counts = {"predicted": 0, "poor": 0, "lost": 0}
    for frame, ground, pts in zip(seq.frames, seq.grounds, seq.points, strict=True):
        w0, c0 = time.perf_counter(), time.process_time()
        est = tracker.track(frame, ground, pts)
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
        poses.append(world_from_camera(ground, est.pose))
        counts["predicted"] += est.predicted
        if est.quality in ("poor", "lost"):
            counts[est.quality] += 1
    stamps = np.array([f.timestamp for f in seq.frames])
    return Trajectory(stamps, np.array(poses)), wall[1:], cpu[1:], counts


def run_open3d(seq: Sequence, init: str) -> tuple[Trajectory, list[float], list[float], int]:
    import open3d as o3d

    cam = seq.frames[0].camera
    intr = o3d.camera.PinholeCameraIntrinsic(cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy)
    option = o3d.pipelines.odometry.OdometryOption()  # Open3D's defaults (depth 0..4 m)
    jac = o3d.pipelines.odometry.RGBDOdometryJacobianFromHybridTerm()

    def rgbd(frame: Frame):  # type: ignore[no-untyped-def]
        return o3d.geometry.RGBDImage.create_from_color_and_depth(
            o3d.geometry.Image(np.ascontiguousarray(frame.rgb)),
            o3d.geometry.Image(np.ascontiguousarray(frame.depth, dtype=np.float32)),
            depth_scale=1.0,
            depth_trunc=option.depth_max,
            convert_rgb_to_intensity=True,
        )

    world = np.eye(4)
    poses = [world]
    wall, cpu = [], []
    failures = 0
    previous = rgbd(seq.frames[0])
    motion = np.eye(4)
    for frame in seq.frames[1:]:
        w0, c0 = time.perf_counter(), time.process_time()
        current = rgbd(frame)
        guess = motion if init == "previous" else np.eye(4)
        ok, trans, _ = o3d.pipelines.odometry.compute_rgbd_odometry(
            current, previous, intr, guess, jac, option
        )
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
        if ok:
            motion = trans  # previous_from_current
        else:
            failures += 1
        world = world @ motion
        poses.append(world)
        previous = current
    stamps = np.array([f.timestamp for f in seq.frames])
    return Trajectory(stamps, np.array(poses)), wall, cpu, failures


def ate(traj: Trajectory, ref: Trajectory | None) -> str:
    """ATE RMSE and the worst frame-to-frame error (translation, rotation) against ``ref``."""
    if ref is None:
        return "-"
    res = absolute_trajectory_error(traj, ref)
    ie, ir = associate_stamps(traj.timestamps, ref.timestamps)
    est, gt = traj.poses[ie], ref.poses[ir]
    worst_t = worst_r = 0.0
    for k in range(len(est) - 1):
        d = np.linalg.inv(np.linalg.inv(gt[k]) @ gt[k + 1]) @ (np.linalg.inv(est[k]) @ est[k + 1])
        worst_t = max(worst_t, float(np.linalg.norm(d[:3, 3])))
        cos = min(1.0, max(-1.0, (float(np.trace(d[:3, :3])) - 1.0) / 2.0))
        worst_r = max(worst_r, math.degrees(math.acos(cos)))
    return f"{100.0 * res.rmse:.2f} cm (worst step {100 * worst_t:.1f} cm {worst_r:.2f} deg)"


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("seq", nargs="*", type=Path, help="TUM-layout folders (default: rendered)")
    ap.add_argument("--frames", type=int, default=None, help="first N frames of each sequence")
    ap.add_argument("--no-open3d", action="store_true", help="skip the Open3D peer")
    ap.add_argument(
        "--open3d-init",
        choices=("identity", "previous"),
        default="identity",
        help="Open3D's initial motion: identity (its examples) or the previous motion",
    )
    args = ap.parse_args()
    cv2.setNumThreads(1)
    cfg = Config()
    seqs = (
        [rendered_sequence(args.frames or 60)]
        if not args.seq
        else [folder_sequence(p, args.frames, cfg) for p in args.seq]
    )
    for seq in seqs:
        traj, wall, cpu, counts = run_ours(seq, cfg)
        path_len = 0.0
        if seq.reference is not None:
            _, ir = associate_stamps(traj.timestamps, seq.reference.timestamps)
            used = seq.reference.positions[np.sort(ir)]  # the reference over the frames run
            path_len = float(np.linalg.norm(np.diff(used, axis=0), axis=1).sum())
        print(f"== {seq.name}: {len(seq.frames)} frames, reference path {path_len:.2f} m")
        print(
            f"psmscene pose   median {1e3 * np.median(wall):6.2f} ms wall, {1e3 * np.median(cpu):6.2f} ms cpu"
            f"  ATE {ate(traj, seq.reference)}  predicted {counts['predicted']}, poor {counts['poor']}, lost {counts['lost']}"
        )
        if not args.no_open3d:
            traj3, wall3, cpu3, fails = run_open3d(seq, args.open3d_init)
            print(
                f"open3d hybrid   median {1e3 * np.median(wall3):6.2f} ms wall, {1e3 * np.median(cpu3):6.2f} ms cpu"
                f"  ATE {ate(traj3, seq.reference)}  failures {fails}"
            )


if __name__ == "__main__":
    main()

"""The per-frame loop (paper Fig. 1): ground, pose, features, hypotheses, interpretation.

``Interpreter(config).step(frame) -> FrameResult`` is the streaming API; ``psmscene run``
is built on it. Each step is on-line: the result of frame t depends only on frames 0..t.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field, replace

import numpy as np

from psmscene.camera import backproject
from psmscene.clutter import ClutterMap, ClutterRegion
from psmscene.config import Config
from psmscene.features.extract import extract_features
from psmscene.frames import (
    Frame,
    FrameFeatures,
    GroundPlane,
    PoseEstimate,
    world_from_camera,
)
from psmscene.geometry import transform_points
from psmscene.ground import GroundEstimator
from psmscene.pose import PoseTracker
from psmscene.psm.filter import FilterStep, HypothesisFilter
from psmscene.psm.floormap import FloorMap
from psmscene.psm.freespace import FreeSpaceProfile, build_profile
from psmscene.psm.model import PSMHypothesis
from psmscene.render import label_images, project_model

STAGES = ("backproject", "ground", "pose", "features", "hypotheses", "labels")


@dataclass(slots=True)
class FrameResult:
    """Everything the pipeline knows after one frame."""

    index: int
    stem: str
    timestamp: float
    ground: GroundPlane
    pose: PoseEstimate
    world_from_camera: np.ndarray  # (4, 4) camera-to-world
    features: FrameFeatures
    filter: FilterStep
    profile: FreeSpaceProfile
    timings: dict[str, float] = field(default_factory=dict)  # seconds per stage
    plane_labels: np.ndarray | None = None  # (H, W) uint16 when labels were requested
    scene_labels: np.ndarray | None = None

    @property
    def model(self) -> PSMHypothesis:
        """The MAP hypothesis as it stands after this frame."""
        return self.filter.map_hypothesis

    @property
    def hypotheses(self) -> int:
        return self.filter.hypotheses


@dataclass(slots=True)
class Interpretation:
    """The final output of a run: the MAP model and the clutter regions (CONTRACT.md 2)."""

    frames: int
    model: PSMHypothesis
    ground: GroundPlane | None
    posterior: float
    hypotheses: int
    clutter: list[ClutterRegion]


@dataclass(slots=True)
class Percept:
    """What stage 1 of a frame found: the input to the hypothesis stage."""

    frame: Frame  # depth limited to grid.max_depth
    ground: GroundPlane
    pose: PoseEstimate
    world_from_camera: np.ndarray
    features: FrameFeatures
    profile: FreeSpaceProfile
    floor_xy: np.ndarray  # (N, 2) world map points of the ground seen in this frame
    timings: dict[str, float]


class Interpreter:
    """On-line interpretation of an RGB-D stream (paper II and III)."""

    def __init__(
        self,
        config: Config | None = None,
        seed: int = 0,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        """``clock`` times the stages (FrameResult.timings): wall-clock by default;
        ``time.thread_time`` gives CPU time, robust to other load on a shared machine."""
        self.cfg = config or Config()
        self.clock = clock
        stride = self.cfg.grid.stride
        self.ground = GroundEstimator(self.cfg.ground, stride)
        self.pose = PoseTracker(self.cfg.pose)
        self.filter = HypothesisFilter(self.cfg)
        self.clutter = ClutterMap(self.cfg.output.clutter_voxel)
        fs = self.cfg.freespace
        self.floor = FloorMap(fs.floor_cell, fs.floor_min_count)
        self.rng = np.random.default_rng(seed)
        self.frames = 0
        self.last: FrameResult | None = None

    def perceive(self, frame: Frame) -> Percept:
        """Stage 1 of a frame: ground, pose, features and the free-space profile (paper II-A,
        II-B, II-D). Depends only on earlier frames' stage 1, so in the pipelined mode it
        runs for frame t+1 while :meth:`interpret` works on frame t."""
        cfg = self.cfg
        stride = cfg.grid.stride
        timings: dict[str, float] = {}
        t0 = self.clock()
        if cfg.grid.max_depth > 0:
            far = frame.depth > cfg.grid.max_depth
            if far.any():
                frame = replace(frame, depth=np.where(far, np.float32(0), frame.depth))
        points = backproject(frame.depth, frame.camera, stride)
        valid = points[..., 2] > 0
        t1 = self.clock()
        timings["backproject"] = t1 - t0
        ground = self.ground.estimate(frame, points)
        t2 = self.clock()
        timings["ground"] = t2 - t1
        pose = self.pose.track(frame, ground, points)
        t3 = self.clock()
        timings["pose"] = t3 - t2
        cam_to_world = world_from_camera(ground, pose.pose)
        features = extract_features(
            points, valid, ground, cam_to_world, frame.camera, cfg.features, self.rng
        )
        k = cfg.freespace.point_stride
        world_pts = transform_points(cam_to_world, points[::k, ::k][valid[::k, ::k]])
        heading = pose.pose.theta
        fov = frame.camera.horizontal_fov
        profile = build_profile(world_pts, cam_to_world[:2, 3], heading, fov, cfg.freespace)
        fk = cfg.freespace.floor_stride
        floor_pts = points[::fk, ::fk][ground.mask[::fk, ::fk] & valid[::fk, ::fk]]
        floor_xy = transform_points(cam_to_world, floor_pts)[:, :2]
        timings["features"] = self.clock() - t3
        return Percept(frame, ground, pose, cam_to_world, features, profile, floor_xy, timings)

    def interpret(self, p: Percept, labels: bool = False) -> FrameResult:
        """Stage 2 of a frame: refine, generate and test the hypotheses (paper II-E-G), the
        clutter, and with ``labels`` the label images of the MAP hypothesis (paper III)."""
        t4 = self.clock()
        timings = dict(p.timings)
        self.floor.add(p.floor_xy)
        p.profile.floor = self.floor
        fov = p.frame.camera.horizontal_fov
        step = self.filter.step(
            p.frame.index,
            p.features.vertical,
            p.features.point_sets,
            p.profile,
            p.pose.pose.theta,
            fov,
        )
        self._accumulate_clutter(p.features, step)
        t5 = self.clock()
        timings["hypotheses"] = t5 - t4
        result = FrameResult(
            p.frame.index,
            p.frame.stem,
            p.frame.timestamp,
            p.ground,
            p.pose,
            p.world_from_camera,
            p.features,
            step,
            p.profile,
            timings,
        )
        if labels:
            result.plane_labels, result.scene_labels = self.paint(p.frame, result)
            timings["labels"] = self.clock() - t5
        self.frames += 1
        self.last = result
        return result

    def step(self, frame: Frame, labels: bool = False) -> FrameResult:
        """Process one frame; with ``labels`` also paint labels/plane and labels/scene."""
        return self.interpret(self.perceive(frame), labels)

    def run(
        self, frames: Iterable[Frame], labels: Callable[[Frame], bool] = lambda _: False
    ) -> Iterator[FrameResult]:
        """Step through ``frames``; ``labels(frame)`` says which frames get label images.
        (The two-core pipelined mode is :func:`psmscene.pipeline.run_pipelined`.)"""
        for frame in frames:
            yield self.step(frame, labels(frame))

    def paint(self, frame: Frame, result: FrameResult) -> tuple[np.ndarray, np.ndarray]:
        """labels/plane and labels/scene of the MAP hypothesis for this frame."""
        projection = project_model(
            result.model,
            result.world_from_camera,
            frame.camera,
            observed_depth=frame.depth,
            margin=self.cfg.output.clutter_margin,
        )
        v_ok, c_ok = self._explained(result)
        return label_images(projection, frame.depth, result.features, v_ok, c_ok, self.cfg.output)

    @staticmethod
    def _explained(result: FrameResult) -> tuple[np.ndarray, np.ndarray]:
        terms = result.filter.map_terms
        nv, nc = len(result.features.vertical), len(result.features.point_sets)
        if terms is None or not result.model.walls:
            return np.zeros(nv, dtype=bool), np.zeros(nc, dtype=bool)
        expl = terms.explanation
        return expl.v_explained.astype(bool), expl.c_explained.astype(bool)

    def _accumulate_clutter(self, features: FrameFeatures, step: FilterStep) -> None:
        """Points of the features the MAP leaves unexplained become clutter (paper III)."""
        if step.map_terms is None:
            return
        expl = step.map_terms.explanation
        # without walls every feature is unexplained; with them, the explanation says
        chunks = [
            f.points for f, ok in zip(features.vertical, expl.v_explained, strict=True) if not ok
        ]
        chunks += [
            c.points for c, ok in zip(features.point_sets, expl.c_explained, strict=True) if not ok
        ]
        if chunks:
            self.clutter.add(np.concatenate(chunks), self.cfg.output.clutter_points_per_frame)

    def finish(self) -> Interpretation:
        """The final MAP model and the clutter regions it leaves unexplained."""
        model = self.filter.map
        regions = self.clutter.regions(
            model, self.cfg.output, self.cfg.likelihood, self.cfg.features.min_height
        )
        last = self.last
        posterior = last.filter.posterior if last else 0.0
        return Interpretation(
            self.frames,
            model,
            last.ground if last else None,
            posterior if math.isfinite(posterior) else 0.0,
            len(self.filter.hypotheses),
            regions,
        )

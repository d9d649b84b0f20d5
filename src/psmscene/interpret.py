"""The per-frame loop (paper Fig. 1): ground, pose, features, hypotheses, interpretation.

``Interpreter(config).step(frame) -> FrameResult`` is the streaming API; ``psmscene run``
is built on it. Each step is on-line: the result of frame t depends only on frames 0..t.
A step is stage 1 (:class:`psmscene.perceive.Perception`: ground II-A, pose II-B, features
II-D) then stage 2 (:meth:`Interpreter.interpret`: the hypothesis filter of ``psm/``,
II-E to II-G, the clutter and the labels of III). :meth:`Interpreter.finish` gives the
final :class:`Interpretation`; :class:`psmscene.io.recorder.Recorder` writes it out.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field, replace

import numpy as np

from psmscene.clutter import ClutterMap
from psmscene.config import Config
from psmscene.frameclock import FrameClock
from psmscene.frames import (
    ClutterRegion,
    Frame,
    FrameFeatures,
    GroundPlane,
    PoseEstimate,
)
from psmscene.noise import smoothed_depth
from psmscene.perceive import Percept, Perception
from psmscene.psm.ceiling import CeilingEstimate
from psmscene.psm.extension import wall_extensions
from psmscene.psm.filter import FilterStep, HypothesisFilter
from psmscene.psm.floormap import FloorMap
from psmscene.psm.freespace import FreeSpaceProfile
from psmscene.psm.labelids import WallLabelIds, relabelled
from psmscene.psm.model import PSMHypothesis
from psmscene.psm.passages import PassageIds, parted_at_passages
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
    wall_ids: dict[int, int] | None = None  # with the labels: model wall id -> label id - 100
    rgb: np.ndarray | None = None  # (H, W, 3) uint8 colour image, unless stage 1 dropped it
    noisy: bool = False  # depth far noisier than the recent frames': the model was not changed
    repeated: bool = False  # the previous frame's images again (a stalled stream): result kept
    extra_noise: float = 0.0  # m, that frame's depth noise beyond the recent level
    walls: PSMHypothesis | None = None  # the MAP parted at passages (psm.passages)
    new_view: bool = False  # the first frame of a new view: the model restarted here

    @property
    def model(self) -> PSMHypothesis:
        """The MAP hypothesis as it stands after this frame, as the outputs show it: its
        walls parted where a passage opens off them (:mod:`psmscene.psm.passages`)."""
        return self.walls if self.walls is not None else self.filter.map_hypothesis

    @property
    def hypotheses(self) -> int:
        return self.filter.hypotheses


@dataclass(slots=True)
class Interpretation:
    """The final output of a run: the MAP model and the clutter regions (CONTRACT.md 2).
    The model's walls carry their output ids, the ids of the label images
    (:mod:`psmscene.psm.labelids`)."""

    frames: int
    model: PSMHypothesis
    ground: GroundPlane | None
    posterior: float
    hypotheses: int
    clutter: list[ClutterRegion]
    ceiling: float | None = None  # height of the ceiling (world z), when one was found
    floor: FloorMap | None = None  # the floor seen over the run (the occupancy grid's free space)


class Interpreter:
    """On-line interpretation of an RGB-D stream (paper II and III)."""

    def __init__(self, config: Config, clock: Callable[[], float] = time.perf_counter) -> None:
        """``clock`` times the stages (FrameResult.timings): wall-clock by default;
        ``time.thread_time`` gives CPU time, robust to other load on a shared machine. The
        only source of randomness is seeded by ``config.features.jlinkage_seed``."""
        self.cfg = config
        self.clock = clock
        self.perception = Perception(self.cfg, clock)
        self.filter = HypothesisFilter.from_config(self.cfg)
        self.clutter = ClutterMap(self.cfg.output.clutter_voxel)
        fs = self.cfg.freespace
        self.floor = FloorMap(fs.floor_cell, fs.floor_min_count)
        self.frames = 0
        self.last: FrameResult | None = None
        self.wall_ids = WallLabelIds()
        self.passage_ids = PassageIds(self.filter.ids)
        self.ceiling = CeilingEstimate(self.cfg.output.ceiling_detections)
        g = self.cfg.hypotheses
        self.frame_clock = FrameClock(g.rate_window, g.rate_quantile)
        self._filtered_at: float | None = None  # timestamp of the last frame the filter took
        self.new_views: list[int] = []  # indices of the frames that started a new view

    def perceive(self, frame: Frame) -> Percept:
        """Stage 1 of a frame (:meth:`psmscene.perceive.Perception.perceive`: ground, pose,
        features, free space; paper II-A, II-B, II-D). Depends only on earlier frames' stage
        1, so in the pipelined mode it runs for frame t+1 while :meth:`interpret` works on
        frame t."""
        return self.perception.perceive(frame)

    def interpret(self, p: Percept, labels: bool = False) -> FrameResult:
        """Stage 2 of a frame: refine, generate and test the hypotheses (paper II-E-G), the
        clutter, and with ``labels`` the label images of the MAP hypothesis (paper III)."""
        self.frame_clock.add(p.frame.timestamp)
        if p.repeated and self.last is not None:
            return self._repeat(p, labels)
        if p.new_view:
            # the first frame of a new view builds the model afresh, noisy or not: the last
            # view's model is not this view's to keep
            self._restart(p.frame.index)
        elif p.noisy and self.last is not None:
            return self._noisy(p, labels)
        t4 = self.clock()
        timings = dict(p.timings)
        self.floor.add(p.floor_xy)
        self.ceiling.add(p.features.ceiling_height)
        fov = p.frame.camera.horizontal_fov
        periods = self.frame_clock.periods(p.frame.timestamp, self._filtered_at)
        self._filtered_at = float(p.frame.timestamp)
        step = self.filter.step(
            p.frame.index,
            p.features.vertical,
            p.features.point_sets,
            p.profile,
            self.floor,
            p.pose.pose.theta,
            fov,
            periods,
        )
        self._accumulate_clutter(p.features, step)
        t5 = self.clock()
        timings["hypotheses"] = t5 - t4
        return self._record(p, self._result(p, step, timings), labels, t5)

    def _restart(self, frame_index: int) -> None:
        """A new view (:attr:`Percept.new_view`): what was learnt from the last one -- the
        hypotheses, the clutter, the floor seen and the ceiling -- does not apply to it, so
        the model starts again as at the first frame (ids go on, so none is reused)."""
        fs = self.cfg.freespace
        self.filter.restart(frame_index)
        self.clutter = ClutterMap(self.cfg.output.clutter_voxel)
        self.floor = FloorMap(fs.floor_cell, fs.floor_min_count)
        self.ceiling = CeilingEstimate(self.cfg.output.ceiling_detections)
        self._filtered_at = None
        self.new_views.append(frame_index)

    def _output_model(self, h: PSMHypothesis, world_from_camera: np.ndarray) -> PSMHypothesis:
        """``h`` as the outputs show it: walls parted at passages (psm.passages)."""
        out = self.cfg.output
        return parted_at_passages(
            h,
            world_from_camera[:2, 3],
            self.passage_ids,
            out.passage_depth,
            out.passage_tolerance,
            out.passage_open_depth if out.passage_open_ends else math.inf,
        )

    def _result(self, p: Percept, step: FilterStep, timings: dict[str, float]) -> FrameResult:
        """The result of percept ``p`` with the filter's ``step`` (labels not yet painted)."""
        return FrameResult(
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
            rgb=p.frame.rgb if p.frame.rgb.size else None,
            walls=self._output_model(step.map_hypothesis, p.world_from_camera),
            new_view=p.new_view,
        )

    def _record(self, p: Percept, result: FrameResult, labels: bool, t: float) -> FrameResult:
        """With ``labels``, paint ``result``'s label images (timed from ``t``); count the
        frame and keep ``result`` as the last one."""
        if labels:
            result.plane_labels, result.scene_labels = self.paint(p.frame, result)
            result.timings["labels"] = self.clock() - t
        self.frames += 1
        self.last = result
        return result

    def _repeat(self, p: Percept, labels: bool) -> FrameResult:
        """A frame with the previous frame's images (Perception.track): the previous
        result under this frame's name; the filter, clutter and floor are not updated."""
        last = self.last
        assert last is not None
        result = replace(
            last,
            index=p.frame.index,
            stem=p.frame.stem,
            timestamp=p.frame.timestamp,
            pose=p.pose,
            timings={},
            plane_labels=None,
            scene_labels=None,
            wall_ids=None,
            rgb=p.frame.rgb if p.frame.rgb.size else None,
            repeated=True,
        )
        return self._record(p, result, labels, self.clock())

    def _noisy(self, p: Percept, labels: bool) -> FrameResult:
        """A frame whose depth is far noisier than the recent frames' (Perception._track):
        its features would change the model by noise, so the filter, clutter, floor and
        ceiling are not updated; the model as it stood is labelled at this frame's pose,
        with the clutter margins grown by the extra noise (``grid.noise_sigmas``)."""
        last = self.last
        assert last is not None
        t = self.clock()
        result = self._result(p, last.filter, dict(p.timings))
        result.noisy, result.extra_noise = True, p.extra_noise
        result.timings["hypotheses"] = 0.0
        return self._record(p, result, labels, t)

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
        """labels/plane and labels/scene of the MAP hypothesis for this frame (sets
        ``result.wall_ids``, the output ids of its walls)."""
        result.wall_ids = self.wall_ids.of_model(result.model, self._live_wall_ids())
        depth, extra = frame.depth, result.extra_noise
        if result.noisy and self.cfg.grid.noise_smoothing > 1:
            depth, extra = smoothed_depth(depth, extra, self.cfg.grid.noise_smoothing)
        projection = project_model(
            result.model,
            result.world_from_camera,
            frame.camera,
            observed_depth=depth,
            margin=self.cfg.output.clutter_margin,
            wall_ids=result.wall_ids,
            extensions=wall_extensions(result.model, self.floor, self.cfg.freespace.floor_offset)
            if self.cfg.output.extension_limits
            else None,
        )
        v_ok, c_ok = self._explained(result)
        return label_images(
            projection,
            depth,
            result.features,
            v_ok,
            c_ok,
            self.cfg.output,
            self.ceiling.height,
            self.cfg.grid.noise_sigmas * extra,
        )

    @staticmethod
    def _explained(result: FrameResult) -> tuple[np.ndarray, np.ndarray]:
        terms = result.filter.map_terms
        nv, nc = len(result.features.vertical), len(result.features.point_sets)
        if terms is None or not result.model.walls or result.noisy:
            # a noisy frame's features were not tested against the model: none is explained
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

    def _live_wall_ids(self) -> set[int]:
        return {w.id for h in self.filter.hypotheses for w in h.walls}

    def finish(self) -> Interpretation:
        """The final MAP model (walls with their output ids) and the clutter regions it
        leaves unexplained."""
        model = self.filter.map
        if self.last is not None:
            model = self._output_model(model, self.last.world_from_camera)
        model = relabelled(model, self.wall_ids.of_model(model, self._live_wall_ids()))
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
            self.ceiling.height,
            self.floor,
        )

"""Stage 1 of a frame (paper Fig. 1): depth limit, ground (II-A), pose (II-B), features (II-D).

:class:`Perception` is the only place these stages are wired: ``psmscene run`` (through
:meth:`psmscene.interpret.Interpreter.perceive`), ``psmscene track`` (:meth:`Perception.track`,
which stops after the pose), ``psmscene features``, ``psmscene bench`` and the pipelined mode
all go through it, so they see the same depth (``grid.max_depth``), the same ground, the same
pose and the same J-linkage random stream (seeded by ``features.jlinkage_seed``).

Stage 1 of frame t depends only on stage 1 of frames 0..t-1, never on the hypotheses, so the
pipelined mode can run it for frame t+1 while stage 2 works on frame t.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from psmscene.camera import backproject, cached_pixel_rays, grid_points
from psmscene.config import Config
from psmscene.features.extract import extract_features
from psmscene.frames import (
    Frame,
    FrameFeatures,
    GroundPlane,
    PoseEstimate,
    PoseQuality,
    world_from_camera,
)
from psmscene.geometry import Pose2, transform_points
from psmscene.ground import GroundEstimator
from psmscene.noise import DepthNoise, NoiseMonitor, depth_noise
from psmscene.pose import PoseTracker
from psmscene.psm.freespace import FreeSpaceProfile, build_profile, empty_rays


@dataclass(slots=True)
class Located:
    """A frame on the working grid with its ground plane (paper II-A)."""

    frame: Frame  # depth limited to grid.max_depth
    points: np.ndarray  # (h, w, 3) float32 camera-frame points of the working grid
    valid: np.ndarray  # (h, w) bool: pixels with a depth reading
    ground: GroundPlane
    timings: dict[str, float]  # seconds: backproject, ground
    noise: DepthNoise = field(default_factory=lambda: DepthNoise(math.nan, math.nan))


@dataclass(slots=True)
class Tracked:
    """Stage 1 up to the pose (paper II-A, II-B): what ``psmscene track`` records."""

    located: Located
    pose: PoseEstimate
    world_from_camera: np.ndarray  # (4, 4)
    timings: dict[str, float]  # seconds: backproject, ground, pose
    repeated: bool = False  # the same images as the previous frame: its pose, not tracked
    noisy: bool = False  # depth far noisier than the recent frames' (Perception._track)
    extra_noise: float = 0.0  # m, the noisy frame's depth noise beyond the recent level
    new_view: bool = False  # the first frame of a new view (Perception._new_view): restarted

    @property
    def frame(self) -> Frame:
        return self.located.frame

    @property
    def ground(self) -> GroundPlane:
        return self.located.ground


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
    repeated: bool = False  # the same images as the previous frame (see Perception.track)
    noisy: bool = False  # depth far noisier than the recent frames' (Perception._track)
    extra_noise: float = 0.0  # m, the noisy frame's depth noise beyond the recent level
    new_view: bool = False  # the first frame of a new view: the model restarts here


class Perception:
    """Stage 1 of the on-line loop: holds the ground filter, the pose tracker and the
    J-linkage random generator, which carry state from frame to frame (paper II-A, II-B,
    II-D). Frames must be given in order."""

    def __init__(self, config: Config, clock: Callable[[], float] = time.perf_counter) -> None:
        """``clock`` times the stages (``timings`` of the results)."""
        self.cfg = config
        self.clock = clock
        self.ground = GroundEstimator(config.ground, config.grid.stride)
        self.pose = PoseTracker(config.pose)
        self.rng = np.random.default_rng(config.features.jlinkage_seed)
        self._last_tracked: Tracked | None = None
        self._last_input: Frame | None = None  # the frame as given (depth not yet limited)
        self._last_percept: Percept | None = None
        grid = config.grid
        self.noise = NoiseMonitor(
            grid.noisy_depth_ratio, grid.noise_window, grid.noise_accept_after
        )
        # the depth noise the line fit allows for (features.line_noise_spacing): the recent
        # frames' median, noisy frames left out
        self.line_noise = NoiseMonitor(0.0, grid.noise_window, grid.noise_accept_after)

    def limit_depth(self, frame: Frame) -> Frame:
        """The frame with readings beyond ``grid.max_depth`` set to 0 (no reading)."""
        max_depth = self.cfg.grid.max_depth
        if max_depth > 0:
            far = frame.depth > max_depth
            if far.any():
                return replace(frame, depth=np.where(far, np.float32(0), frame.depth))
        return frame

    def locate(self, frame: Frame) -> Located:
        """Depth limit, working-grid points and the ground plane of a frame (paper II-A)."""
        timings: dict[str, float] = {}
        t0 = self.clock()
        frame = self.limit_depth(frame)
        points = backproject(frame.depth, frame.camera, self.cfg.grid.stride)
        valid = points[..., 2] > 0
        t1 = self.clock()
        timings["backproject"] = t1 - t0
        ground = self.ground.estimate(frame, points)
        timings["ground"] = self.clock() - t1
        pc = self.cfg.pose
        noise = (
            depth_noise(points[..., 2], pc.depth_sigma, pc.depth_sigma_per_m2)
            if self.cfg.grid.noisy_depth_ratio > 0
            else DepthNoise(math.nan, math.nan)
        )
        return Located(frame, points, valid, ground, timings, noise)

    def _repeats(self, frame: Frame) -> bool:
        """``frame`` carries exactly the images of the previous frame (a frozen driver)."""
        before = self._last_input
        if not self.cfg.pose.skip_repeated or before is None:
            return False
        return bool(
            frame.depth.shape == before.depth.shape
            and np.array_equal(frame.depth[::16, ::16], before.depth[::16, ::16])
            and np.array_equal(frame.depth, before.depth)
            and np.array_equal(frame.grey, before.grey)
        )

    def track(self, frame: Frame) -> Tracked:
        """Stage 1 up to the robot pose (paper II-A, II-B); ``psmscene track`` stops here.
        A frame that repeats the previous one's images (``pose.skip_repeated``) keeps its
        pose and is not tracked: the camera's motion during a freeze is unknown, and
        tracking it as a stop would make the next real frame a jump from the wrong place."""
        if self._repeats(frame):
            last = self._last_tracked
            assert last is not None
            frame = replace(frame, depth=last.frame.depth)
            located = replace(last.located, frame=frame)
            pose = replace(last.pose, delta=Pose2.identity())
            return Tracked(located, pose, last.world_from_camera, {}, repeated=True)
        tracked = self._track(frame)
        self._last_tracked, self._last_input = tracked, frame
        return tracked

    def _track(self, frame: Frame) -> Tracked:
        """Locate and track a frame. A frame whose depth is far noisier than the recent
        frames' (:class:`psmscene.noise.NoiseMonitor`, ``grid.noisy_depth_ratio``) is
        tracked with its noise allowed for and marked ``noisy`` (the model is not changed
        by it, :meth:`psmscene.interpret.Interpreter.interpret`)."""
        located = self.locate(frame)
        t2 = self.clock()
        noisy, excess = self.noise.add(located.noise)
        pose = self.pose.track(located.frame, located.ground, located.points, excess)
        new_view = self._new_view(located, pose)
        if new_view:
            # the last frame's pose is the new view's origin (where the camera was last known)
            origin = self._last_tracked.pose.pose if self._last_tracked else None
            self.ground.reset()
            t3 = self.clock()
            ground = self.ground.estimate(located.frame, located.points)  # as a first frame
            timings = {**located.timings, "ground": located.timings["ground"] + self.clock() - t3}
            located = replace(located, ground=ground, timings=timings)
            self.pose.reset(origin)
            pose = self.pose.track(located.frame, located.ground, located.points, excess)
        timings = dict(located.timings)
        timings["pose"] = self.clock() - t2
        world_from_cam = world_from_camera(located.ground, pose.pose)
        return Tracked(
            located,
            pose,
            world_from_cam,
            timings,
            noisy=noisy,
            extra_noise=excess,
            new_view=new_view,
        )

    def _new_view(self, located: Located, pose: PoseEstimate) -> bool:
        """Does this frame start a new view (``ground.new_view``)? The tracker could not
        relate it to the last frame (pose not good), and the ground measured afresh, as in
        a first frame (:meth:`GroundEstimator.measure_afresh`), holds at least
        ``min_inlier_fraction`` of the valid pixels (the share below which the ground stage
        says "too little ground in view") beyond a rigid mount's jump from the ground the
        filter gave, which is not in the frame: it explains less than that share or, when
        the tracker found no motion at all (pose lost), less than the fresh one. A robot's
        camera does not jump so: the frames are separate snapshots, or the camera was
        carried or re-mounted, and nothing learnt from the last view applies. (A robot
        facing a wall sees no ground at all; one whose mount tilts a little still sees the
        filtered plane's floor; a blurred or dark frame has no other ground.)"""
        g = self.cfg.ground
        if not g.new_view or pose.quality is PoseQuality.GOOD or self.ground.filtered is None:
            return False
        need = g.min_inlier_fraction * int(np.count_nonzero(located.valid))
        held = located.ground.inlier_count
        if held >= need and pose.quality is not PoseQuality.LOST:
            return False
        fresh = self.ground.measure_afresh(located.frame, located.points)
        if fresh is None:
            return False
        normal, height, inliers = fresh
        return (
            inliers >= need
            and (held < need or inliers > held)
            and self.ground.jumps(normal, height, located.ground)
        )

    def features(self, located: Located, world_from_camera: np.ndarray) -> FrameFeatures:
        """Vertical-plane and point-set features of a located frame in the frame given by
        ``world_from_camera``, with their vertical extent (paper II-D)."""
        return extract_features(
            located.points,
            located.valid,
            located.ground,
            world_from_camera,
            located.frame.camera,
            self.cfg.features,
            self.rng,
            depth_noise=self.line_noise.level,
            depth_sigma_per_m2=self.cfg.pose.depth_sigma_per_m2,
        )

    def measure_line_noise(self, located: Located) -> None:
        """Add a frame's depth noise, measured between readings ``features.line_noise_spacing``
        full-resolution pixels apart, to the level the line fit allows for. Readings that
        close share the sensor's spatially correlated noise, which the second difference of
        neighbours cancels; a wall's points on the map scatter by all of it."""
        fc, pc = self.cfg.features, self.cfg.pose
        if not fc.line_inlier_follows_noise:
            return
        step = max(1, round(fc.line_noise_spacing / self.cfg.grid.stride))
        z = located.points[:, ::step, 2]
        self.line_noise.add(depth_noise(z, pc.depth_sigma, pc.depth_sigma_per_m2))

    def perceive(self, frame: Frame) -> Percept:
        """All of stage 1: ground, pose, features and the free-space profile (paper II-A,
        II-B, II-D). A repeated frame (:meth:`track`) gets the previous frame's percept."""
        tracked = self.track(frame)
        if tracked.repeated and self._last_percept is not None:
            return replace(
                self._last_percept,
                frame=tracked.frame,
                pose=tracked.pose,
                timings={},
                repeated=True,
            )
        t3 = self.clock()
        cfg = self.cfg
        loc = tracked.located
        world_from_cam = tracked.world_from_camera
        if not tracked.noisy:
            self.measure_line_noise(loc)
        features = self.features(loc, world_from_cam)
        points, valid = loc.points, loc.valid
        k = cfg.freespace.point_stride
        world_pts = transform_points(world_from_cam, grid_points(points, valid, k))
        heading = tracked.pose.pose.theta
        fov = loc.frame.camera.horizontal_fov
        profile = build_profile(world_pts, world_from_cam[:2, 3], heading, fov, cfg.freespace)
        if cfg.freespace.empty_share <= 1.0:
            camera = loc.frame.camera
            rays = cached_pixel_rays(camera, cfg.grid.stride)
            profile.empty = empty_rays(
                profile, rays, valid, world_from_cam, camera.fx, cfg.grid.stride, cfg.freespace
            )
        fk = cfg.freespace.floor_stride
        floor_pts = grid_points(points, loc.ground.mask & valid, fk)
        floor_xy = transform_points(world_from_cam, floor_pts)[:, :2]
        timings = tracked.timings
        timings["features"] = self.clock() - t3
        percept = Percept(
            loc.frame,
            loc.ground,
            tracked.pose,
            world_from_cam,
            features,
            profile,
            floor_xy,
            timings,
            noisy=tracked.noisy,
            extra_noise=tracked.extra_noise,
            new_view=tracked.new_view,
        )
        self._last_percept = percept
        return percept

"""The built-in synthetic scenes, modelled on the paper's four videos (III) plus an empty room.

Each scene is defined in a convenient design frame and then moved so that the first robot
pose is the identity: the world frame of every output is the local frame of the first frame
(CONTRACT.md section 2). Geometry is fixed by the scene's name; the seed only changes the
sensor noise and the textures.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from psmscene.errors import ConfigError
from psmscene.frames import CameraIntrinsics, world_from_camera
from psmscene.geometry import Pose2
from psmscene.synth.sensor import SensorModel
from psmscene.synth.world import (
    ClutterObject,
    Mount,
    RobotPath,
    Turn,
    Wall,
    World,
    box,
    chair,
    cylinder,
    pillar,
    table,
)

D = "dihedral"
O = "occluding"

#: 640x480, fx = fy = 589 (57.0 deg horizontal field of view), principal point at the centre.
DEFAULT_CAMERA = CameraIntrinsics(640, 480, 589.0, 589.0, 319.5, 239.5, 5000.0)


@dataclass(frozen=True)
class Scene:
    """A synthetic sequence: a world, a camera mount, a robot path and a frame rate."""

    name: str
    description: str
    world: World  # in the world frame (the first frame's local frame)
    mount: Mount
    path: RobotPath
    frames: int  # default frame count
    rate: float  # Hz
    target_clutterness: float  # share of scored pixels that are clutter (paper Fig. 7)
    camera: CameraIntrinsics = DEFAULT_CAMERA
    sensor: SensorModel = field(default_factory=SensorModel)

    @property
    def travel(self) -> float:
        """Metres travelled over the default frame count."""
        return self.path.arc_length((self.frames - 1) / self.rate)

    def timestamp(self, index: int) -> float:
        return index / self.rate

    def pose(self, index: int) -> Pose2:
        """Robot pose (world_from_local) of frame ``index``; the identity for frame 0.

        Past the scene's default frame count the robot drives the path back and forth
        (reversing at each end), so long runs keep moving (cost-growth benchmarks)."""
        t = self.timestamp(index)
        duration = (self.frames - 1) / self.rate
        if duration > 0 and t > duration:
            tau = math.fmod(t, 2.0 * duration)
            t = tau if tau <= duration else 2.0 * duration - tau
        return self.path.pose(t)

    def world_from_camera(self, index: int) -> np.ndarray:
        """4x4 camera-to-world transform of frame ``index``."""
        return world_from_camera(self.mount.ground_plane(), self.pose(index))


def _room(x0: float, y0: float, x1: float, y1: float, material: str = "plaster") -> list[Wall]:
    """Four walls of a closed rectangular room, ids 0..3 (y = y0, x = x1, y = y1, x = x0)."""
    a, b, c, d = (x0, y0), (x1, y0), (x1, y1), (x0, y1)
    return [
        Wall.build(0, [(a, b, D, D)], material),
        Wall.build(1, [(b, c, D, D)], material),
        Wall.build(2, [(c, d, D, D)], material),
        Wall.build(3, [(d, a, D, D)], material),
    ]


def _scene(
    name: str,
    description: str,
    walls: list[Wall],
    clutter: list[ClutterObject],
    start: Pose2,
    mount: Mount,
    path: RobotPath,
    frames: int,
    rate: float,
    target: float,
    floor: str,
    ceiling_height: float,
) -> Scene:
    design = World(tuple(walls), tuple(clutter), ceiling_height, floor)
    world = design.moved(start.inverse())
    return Scene(name, description, world, mount, path, frames, rate, target)


def corner() -> Scene:
    """A very cluttered corner: two walls meeting at a concave dihedral corner (CORNER)."""
    walls = _room(0.0, 0.0, 6.0, 6.0, "plaster_warm")
    clutter = [
        # shelf against wall 3 (x = 0), boxes stacked in the corner, a desk along wall 0
        box((0.22, 1.75), (0.42, 1.0), 1.85, 0.0, "cabinet", "shelf"),
        box((0.3, 0.28), (0.55, 0.5), 0.45, 0.05, "cardboard"),
        box((0.32, 0.3), (0.45, 0.42), 0.4, -0.1, "cardboard", z0=0.45),
        box((0.85, 0.3), (0.5, 0.55), 0.55, 0.0, "cardboard"),
        box((0.35, 0.95), (0.5, 0.5), 0.35, 0.2, "plastic_green"),
        table((2.1, 0.42), (1.3, 0.7), 0.0, material="wood"),
        box((1.8, 0.4), (0.4, 0.3), 0.3, 0.3, "cardboard", z0=0.74),
        box((2.5, 0.35), (0.32, 0.45), 0.45, 0.0, "plastic_red"),
        chair((2.0, 1.15), -math.pi / 2 + 0.3, material="fabric"),
        cylinder((1.2, 0.85), 0.17, 0.55, "metal"),
        box((0.3, 2.75), (0.45, 0.6), 0.7, 0.0, "cardboard"),
        cylinder((0.95, 1.9), 0.2, 0.4, "plastic_yellow", "bucket"),
        box((3.25, 0.3), (0.5, 0.45), 0.9, 0.0, "cabinet", "cabinet"),
    ]
    start = Pose2(3.8, 3.65, math.atan2(-3.65, -3.8) + 0.12)
    path = RobotPath(1.55, 9.93, (Turn(0.2, 1.2, -0.15),))
    return _scene(
        "corner",
        "a very cluttered corner of a room, ~1.5 m of travel towards it (paper CORNER)",
        walls, clutter, start, Mount(0.88, math.radians(10.0), math.radians(1.5)), path,
        150, 15.0, 0.35, "carpet_tiles", 2.6,
    )  # fmt: skip


def lab() -> Scene:
    """Tables and chairs along the walls of a room (LAB)."""
    walls = _room(0.0, 0.0, 7.0, 6.0, "plaster_blue")
    clutter = [
        table((5.95, 3.6), (0.75, 1.6), 0.0, material="light_wood"),
        table((5.95, 1.8), (0.75, 1.6), 0.0, material="light_wood"),
        chair((5.25, 3.3), 0.0 + math.pi, material="fabric"),
        chair((5.3, 1.6), math.pi - 0.25, material="fabric_red"),
        table((4.0, 5.55), (1.6, 0.8), 0.0, material="light_wood"),
        chair((4.2, 4.8), -math.pi / 2 - 0.2, material="fabric"),
        box((6.7, 5.1), (0.5, 1.2), 1.4, 0.0, "cabinet", "cabinet"),
        box((5.8, 3.3), (0.4, 0.3), 0.35, 0.15, "cardboard", z0=0.74),
        cylinder((6.6, 0.5), 0.18, 0.6, "metal"),
    ]
    start = Pose2(2.6, 1.6, math.radians(30.0))
    path = RobotPath(1.5, 9.93, (Turn(0.1, 1.3, math.radians(12.0)),))
    return _scene(
        "lab",
        "tables and chairs along the walls of a room, ~1.5 m of travel (paper LAB)",
        walls, clutter, start, Mount(0.78, math.radians(8.0), math.radians(0.5)), path,
        150, 15.0, 0.208, "planks", 2.7,
    )  # fmt: skip


def corridor() -> Scene:
    """~5 m along a 2 m corridor with objects on the sides and a doorway (CORRIDOR)."""
    y_l, y_r, x_back, x_far = 1.0, -1.0, -1.0, 9.2
    door0, door1 = 3.6, 4.5
    walls = [
        Wall.build(0, [((x_back, y_l), (door0, y_l), D, O), ((door1, y_l), (x_far, y_l), O, D)],
                   "plaster_green"),
        Wall.build(1, [((x_back, y_r), (x_far, y_r), D, D)], "plaster_green"),
        Wall.build(2, [((x_far, y_r), (x_far, y_l), D, D)], "plaster"),
        Wall.build(3, [((x_back, y_l), (x_back, y_r), D, D)], "plaster"),
    ]  # fmt: skip
    clutter = [
        box((2.3, -0.8), (0.5, 0.36), 0.45, 0.0, "cardboard"),
        cylinder((3.1, 0.8), 0.16, 0.5, "metal"),
        box((6.2, -0.84), (0.55, 0.3), 0.6, 0.0, "cabinet", "cabinet"),
        box((7.4, 0.82), (0.4, 0.34), 0.35, 0.1, "plastic_red"),
    ]
    start = Pose2(0.0, 0.05, 0.0)
    path = RobotPath(
        5.0, 16.6, (Turn(0.5, 2.0, math.radians(-3.0)), Turn(2.8, 2.0, math.radians(3.0)))
    )
    return _scene(
        "corridor",
        "~5 m along a 2 m corridor with objects on the sides, a doorway and the far wall",
        walls, clutter, start, Mount(0.68, math.radians(10.0), 0.0), path,
        250, 15.0, 0.095, "tiles", 2.6,
    )  # fmt: skip


def intersection() -> Scene:
    """A right turn around an empty L intersection, a pillar along a wall (INTERSECTION)."""
    yl, yr, xb, xe, xi, yf = 1.1, -1.1, -0.5, 5.2, 3.0, -9.0
    walls = [
        Wall.build(0, [((xb, yl), (xe, yl), D, D)], "plaster"),
        Wall.build(1, [((xe, yl), (xe, yf), D, D)], "plaster"),
        Wall.build(2, [((xb, yr), (xi, yr), D, D)], "plaster"),  # convex corner at (xi, yr)
        Wall.build(3, [((xi, yr), (xi, yf), D, D)], "plaster"),
        Wall.build(4, [((xi, yf), (xe, yf), D, D)], "plaster"),
        Wall.build(5, [((xb, yr), (xb, yl), D, D)], "plaster"),
    ]
    clutter = [pillar((xe - 0.25, -1.5), 0.5, 2.8, material="concrete")]
    start = Pose2(1.0, 0.0, 0.0)
    path = RobotPath(5.3, 10.95, (Turn(1.7, 2.4, -math.pi / 2),))
    return _scene(
        "intersection",
        "a right turn around an empty L intersection with a pillar along a wall",
        walls, clutter, start, Mount(1.0, math.radians(8.0), math.radians(2.0)), path,
        220, 20.0, 0.102, "big_tiles", 2.8,
    )  # fmt: skip


def empty_room() -> Scene:
    """A closed room without clutter (0 %)."""
    walls = _room(0.0, 0.0, 6.0, 4.8, "plaster")
    start = Pose2(2.6, 1.3, math.radians(30.0))
    path = RobotPath(1.5, 9.93, (Turn(0.2, 1.2, math.radians(15.0)),))
    return _scene(
        "empty_room",
        "a closed room with no clutter",
        walls, [], start, Mount(0.75, math.radians(12.0), math.radians(1.0)), path,
        150, 15.0, 0.0, "planks", 2.6,
    )  # fmt: skip


_BUILDERS: dict[str, Callable[[], Scene]] = {
    "corner": corner,
    "lab": lab,
    "corridor": corridor,
    "intersection": intersection,
    "empty_room": empty_room,
}
_CACHE: dict[str, Scene] = {}


def scene_names() -> list[str]:
    """Names of the built-in scenes."""
    return list(_BUILDERS)


def get_scene(name: str) -> Scene:
    """The built-in scene ``name``; an unknown name is a one-line ConfigError."""
    if name not in _BUILDERS:
        raise ConfigError(None, f"unknown scene {name!r}; choose one of: {', '.join(_BUILDERS)}")
    if name not in _CACHE:
        _CACHE[name] = _BUILDERS[name]()
    return _CACHE[name]

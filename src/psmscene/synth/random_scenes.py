"""A randomised family of synthetic scenes: the yardstick for scenes the method was not built on.

``random_scene(seed, family)`` is deterministic per (seed, family). Families:

* ``corridor``: 1.5-3 m wide, 9-14 m long, with doorways (rooms behind) and recesses;
* ``junction``: L, T and X junctions of two corridors, driven straight or turned into;
* ``room``: a room 3-8 m across with doorways (a corridor wall behind each);
* ``hall``: an open hall 10-18 m across: few walls, mostly far away;
* ``mixed``: one of the four, drawn from the seed.

Contents are drawn per scene: tall furniture against the walls (shelves, wardrobes, fridges,
1.5-2.2 m), low furniture (desks, tables, sofas, beds), stacked boxes up to 1.6 m, square
and round pillars (free-standing and against walls, floor to ceiling), partitions lower than
the ceiling, chairs, bins and people-sized cylinders. The camera mount (height 0.4-1.4 m,
pitch 0-20 deg, roll up to 3 deg), the path (straight, turns, spins in place, S-curves,
stops), the sensor (noise level, disparity quantisation, holes, grazing dropouts, range
3.5-8 m), the intrinsics and the materials (some walls nearly without texture) are random
too; low mounts and level cameras see the ceiling. Ground truth is exact, as for the
built-in scenes (CONTRACT.md section 3): everything that is not ground, ceiling or a wall is
clutter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from psmscene.errors import ConfigError
from psmscene.frames import CameraIntrinsics
from psmscene.geometry import Pose2
from psmscene.synth.scenes import Scene
from psmscene.synth.sensor import SensorModel
from psmscene.synth.world import (
    Box,
    ClutterObject,
    Cylinder,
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

FAMILIES = ("corridor", "junction", "room", "hall")
D, O = "dihedral", "occluding"
WALL_MATERIALS = ("plaster", "plaster_blue", "plaster_green", "plaster_warm", "plaster_plain")
FLOOR_MATERIALS = ("tiles", "carpet_tiles", "big_tiles", "planks")
CAMERAS = (
    (525.0, 525.0, 319.5, 239.5),  # Kinect v1 (TUM default)
    (589.0, 589.0, 319.5, 239.5),  # the built-in scenes' camera
    (570.3, 570.3, 320.0, 240.0),  # Xtion / Kinect factory
    (615.0, 615.0, 322.0, 236.0),  # RealSense colour at 640x480
)
ROBOT_CLEARANCE = 0.45  # m: path samples stay this far from walls and objects
FREE_CLEARANCE = 0.8  # m: free-standing objects stand this far from the path
Face = tuple[np.ndarray, np.ndarray, np.ndarray]  # segment start, end, unit normal inwards
FAMILY_SALT = {"corridor": 11, "junction": 23, "room": 37, "hall": 53, "mixed": 71}


# --------------------------------------------------------------------------- paths
@dataclass(frozen=True, slots=True)
class PathPiece:
    """One piece of a scripted path: drive (with turns), spin in place, or stop."""

    kind: str  # "drive" | "spin" | "stop"
    duration: float  # s
    length: float = 0.0  # m (drive)
    turns: tuple[Turn, ...] = ()  # (drive)
    angle: float = 0.0  # rad, positive = left (spin)


class ScriptedPath:
    """A robot path made of pieces; the interface of :class:`RobotPath` (``pose``,
    ``arc_length``), with spins in place and stops. Each piece starts and ends at rest."""

    def __init__(self, pieces: list[PathPiece]) -> None:
        self.pieces = pieces
        self.starts: list[Pose2] = []
        self.t0: list[float] = []
        self.s0: list[float] = []
        self.drives: list[RobotPath | None] = []
        pose, t, s = Pose2.identity(), 0.0, 0.0
        for p in pieces:
            self.starts.append(pose)
            self.t0.append(t)
            self.s0.append(s)
            drive = (
                RobotPath(p.length, p.duration, p.turns, speed_wobble=1.0)
                if p.kind == "drive"
                else None
            )
            self.drives.append(drive)
            pose = pose.compose(self._local(p, drive, p.duration))
            t += p.duration
            s += p.length if p.kind == "drive" else 0.0
        self.duration = t
        self.length = s

    @staticmethod
    def _local(p: PathPiece, drive: RobotPath | None, tau: float) -> Pose2:
        if drive is not None:
            return drive.pose(tau)
        if p.kind == "spin":
            u = min(max(tau / p.duration, 0.0), 1.0)
            return Pose2(0.0, 0.0, p.angle * (u - math.sin(2 * math.pi * u) / (2 * math.pi)))
        return Pose2.identity()

    def _piece(self, t: float) -> int:
        k = int(np.searchsorted(self.t0, t, side="right")) - 1
        return min(max(k, 0), len(self.pieces) - 1)

    def pose(self, t: float) -> Pose2:
        """Robot pose (world_from_local) at time ``t``; pose(0) is the identity."""
        k = self._piece(t)
        tau = min(t - self.t0[k], self.pieces[k].duration)
        return self.starts[k].compose(self._local(self.pieces[k], self.drives[k], tau))

    def arc_length(self, t: float) -> float:
        """Distance travelled at time ``t`` seconds."""
        k = self._piece(t)
        drive = self.drives[k]
        tau = min(t - self.t0[k], self.pieces[k].duration)
        return self.s0[k] + (drive.arc_length(tau) if drive is not None else 0.0)


# --------------------------------------------------------------------------- layout
@dataclass
class _Layout:
    """Walls, wall faces for furniture and clutter of a scene being built (design frame)."""

    rng: np.random.Generator
    ceiling: float
    material: str
    walls: list[Wall] = field(default_factory=list)
    faces: list[Face] = field(default_factory=list)
    clutter: list[ClutterObject] = field(default_factory=list)
    bounds: tuple[float, float, float, float] = (-1.0, -1.0, 1.0, 1.0)  # free-space box

    def wall(self, pieces: list[tuple[tuple[float, float], tuple[float, float], str, str]],
             inward: tuple[float, float] | None = None) -> None:  # fmt: skip
        """Add a wall line with its segments; ``inward`` (a unit normal towards the robot's
        side) makes its segments places for furniture."""
        w = Wall.build(len(self.walls), pieces, self.material)
        self.walls.append(w)
        if inward is not None:
            n = np.array(inward, dtype=np.float64)
            for s in w.segments:
                self.faces.append((np.array(s.start), np.array(s.end), n))

    def segments(self) -> np.ndarray:
        """(S, 4) all wall segments as x1, y1, x2, y2."""
        rows = [(*s.start, *s.end) for w in self.walls for s in w.segments]
        return np.array(rows, dtype=np.float64).reshape(-1, 4)


def _segment_distance(points: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """(N,) distance of each (N, 2) point to the nearest of the (S, 4) segments."""
    if len(segs) == 0:
        return np.full(len(points), np.inf)
    a, b = segs[None, :, :2], segs[None, :, 2:]
    ab = b - a
    t = np.clip(
        np.sum((points[:, None, :] - a) * ab, axis=2) / np.maximum(np.sum(ab * ab, axis=2), 1e-12),
        0.0,
        1.0,
    )
    q = a + t[..., None] * ab
    return np.min(np.linalg.norm(points[:, None, :] - q, axis=2), axis=1)


def _footprint_samples(obj: ClutterObject) -> np.ndarray:
    """(N, 2) points on the outline and inside of an object's footprint."""
    pts = []
    for p in obj.parts:
        if isinstance(p, Box):
            c, s = math.cos(p.yaw), math.sin(p.yaw)
            for u in (-0.5, 0.0, 0.5):
                for v in (-0.5, 0.0, 0.5):
                    x, y = u * p.size[0], v * p.size[1]
                    pts.append((p.center[0] + c * x - s * y, p.center[1] + s * x + c * y))
        elif isinstance(p, Cylinder):
            for a in np.linspace(0, 2 * math.pi, 8, endpoint=False):
                pts.append(
                    (p.center[0] + p.radius * math.cos(a), p.center[1] + p.radius * math.sin(a))
                )
            pts.append(p.center)
    return np.array(pts, dtype=np.float64)


def _fits(layout: _Layout, obj: ClutterObject, path_xy: np.ndarray, against_wall: bool) -> bool:
    pts = _footprint_samples(obj)
    x0, y0, x1, y1 = layout.bounds
    if (pts[:, 0] < x0).any() or (pts[:, 0] > x1).any():
        return False
    if (pts[:, 1] < y0).any() or (pts[:, 1] > y1).any():
        return False
    clearance = ROBOT_CLEARANCE if against_wall else FREE_CLEARANCE
    if np.min(obj.footprint_distance(path_xy)) < clearance:
        return False
    if not against_wall and _segment_distance(pts, layout.segments()).min() < 0.05:
        return False
    for other in layout.clutter:
        if other.footprint_distance(pts).min() < 0.03:
            return False
        if obj.footprint_distance(_footprint_samples(other)).min() < 0.03:
            return False
    return True


def _on_face(
    rng: np.random.Generator, face: Face, width: float,
    depth: float, gap: float,
) -> tuple[tuple[float, float], float] | None:  # fmt: skip
    """Centre and yaw of a footprint (width along the wall, depth away from it) on a face."""
    a, b, n = face
    length = float(np.linalg.norm(b - a))
    if length < width + 0.1:
        return None
    u = (b - a) / length
    t = rng.uniform(width / 2 + 0.05, length - width / 2 - 0.05)
    c = a + t * u + (gap + depth / 2) * n
    return (float(c[0]), float(c[1])), math.atan2(u[1], u[0])


def _tall_furniture(rng: np.random.Generator, face: Face, ceiling: float) -> ClutterObject | None:
    kind = str(rng.choice(["shelf", "wardrobe", "fridge"]))
    width = {"shelf": rng.uniform(0.6, 2.0), "wardrobe": rng.uniform(0.9, 2.0)}.get(
        kind, rng.uniform(0.6, 0.9)
    )
    depth = rng.uniform(0.35, 0.45) if kind == "shelf" else rng.uniform(0.55, 0.7)
    height = min(rng.uniform(1.5, 2.2), ceiling - 0.15)
    placed = _on_face(rng, face, width, depth, rng.uniform(0.0, 0.04))
    if placed is None:
        return None
    c, yaw = placed
    material = {"shelf": "light_wood", "wardrobe": "wood", "fridge": "metal"}[kind]
    return box(c, (width, depth), height, yaw, material, kind)


def _wall_pillar(rng: np.random.Generator, face: Face, ceiling: float) -> ClutterObject | None:
    size = rng.uniform(0.3, 0.6)
    placed = _on_face(rng, face, size, size, 0.0)
    if placed is None:
        return None
    c, yaw = placed
    return pillar(c, size, ceiling, yaw=yaw, material=str(rng.choice(["concrete", "plaster"])))


def _low_spec(rng: np.random.Generator) -> tuple[str, float, float, float]:
    """(kind, width, depth, height) of a desk, table, sofa or bed."""
    kind = str(rng.choice(["desk", "table", "sofa", "bed"]))
    if kind in ("desk", "table"):
        return kind, rng.uniform(0.7, 1.8), rng.uniform(0.6, 0.9), rng.uniform(0.7, 0.78)
    if kind == "sofa":
        return kind, rng.uniform(1.4, 2.2), rng.uniform(0.8, 0.95), rng.uniform(0.7, 0.9)
    return kind, rng.uniform(1.9, 2.1), rng.uniform(0.9, 1.6), rng.uniform(0.45, 0.6)


def _low_furniture(
    rng: np.random.Generator, spec: tuple[str, float, float, float], c: tuple[float, float],
    yaw: float,
) -> ClutterObject:  # fmt: skip
    kind, width, depth, height = spec
    if kind in ("desk", "table"):
        return table(c, (width, depth), yaw, height=height, material="light_wood")
    material = str(rng.choice(["fabric", "fabric_red"])) if kind == "sofa" else "fabric"
    return box(c, (width, depth), height, yaw, material, kind)


def _box_stack(rng: np.random.Generator, c: tuple[float, float], yaw: float) -> ClutterObject:
    parts: list[Box] = []
    z = 0.0
    top = rng.uniform(0.4, 1.6)
    while z < top - 0.15:
        h = min(rng.uniform(0.25, 0.5), top - z)
        sx, sy = rng.uniform(0.35, 0.6), rng.uniform(0.3, 0.5)
        off = rng.uniform(-0.05, 0.05, 2)
        parts.append(Box((c[0] + off[0], c[1] + off[1]), (sx, sy), yaw + rng.uniform(-0.2, 0.2),
                         z, z + h))  # fmt: skip
        z += h
    return ClutterObject("boxes", tuple(parts), "cardboard")


def _free_object(
    rng: np.random.Generator, c: tuple[float, float], yaw: float, ceiling: float
) -> ClutterObject:
    kind = str(rng.choice(["low", "boxes", "pillar", "round_pillar", "partition", "chair", "bin",
                           "person"]))  # fmt: skip
    if kind == "low":
        return _low_furniture(rng, _low_spec(rng), c, yaw)
    if kind == "boxes":
        return _box_stack(rng, c, yaw)
    if kind == "pillar":
        return pillar(c, rng.uniform(0.3, 0.6), ceiling, yaw=yaw)
    if kind == "round_pillar":
        return pillar(c, rng.uniform(0.3, 0.6), ceiling, round_=True)
    if kind == "partition":
        return box(c, (rng.uniform(1.0, 2.5), rng.uniform(0.04, 0.06)), rng.uniform(1.2, 1.8),
                   yaw, str(rng.choice(["cabinet", "fabric"])), "partition")  # fmt: skip
    if kind == "chair":
        return chair(c, yaw, material=str(rng.choice(["fabric", "fabric_red"])))
    if kind == "bin":
        return cylinder(c, rng.uniform(0.12, 0.25), rng.uniform(0.3, 0.7),
                        str(rng.choice(["metal", "plastic_yellow"])))  # fmt: skip
    return cylinder(c, rng.uniform(0.18, 0.25), rng.uniform(1.6, 1.85), "fabric", "person")


def _furnish(layout: _Layout, path: np.ndarray, n_wall: int, n_free: int) -> None:
    """Place up to ``n_wall`` objects against wall faces and ``n_free`` free-standing ones,
    where the camera will see them: faces within 4 m of the path, free objects 1-4 m ahead
    of a pose of the path (``path``: (N, 3) samples x, y, heading)."""
    rng = layout.rng
    path_xy = path[:, :2]
    near = [
        f
        for f in layout.faces
        if _segment_distance(path_xy, np.array([[*f[0], *f[1]]])).min() < 4.0
    ]
    for _ in range(n_wall):
        for _try in range(20):
            if not near:
                break
            face = near[int(rng.integers(len(near)))]
            r = rng.random()
            if r < 0.55:
                obj = _tall_furniture(rng, face, layout.ceiling)
            elif r < 0.75:
                obj = _wall_pillar(rng, face, layout.ceiling)
            else:
                spec = _low_spec(rng)
                placed = _on_face(rng, face, spec[1], spec[2], 0.03)
                obj = None if placed is None else _low_furniture(rng, spec, *placed)
            if obj is not None and _fits(layout, obj, path_xy, against_wall=True):
                layout.clutter.append(obj)
                break
    for _ in range(n_free):
        for _try in range(30):
            x, y, heading = path[int(rng.integers(len(path)))]
            bearing = heading + rng.uniform(-0.5, 0.5)
            r = rng.uniform(1.5, 4.5)
            c = (float(x + r * math.cos(bearing)), float(y + r * math.sin(bearing)))
            obj = _free_object(rng, c, float(rng.uniform(-math.pi, math.pi)), layout.ceiling)
            if _fits(layout, obj, path_xy, against_wall=False):
                layout.clutter.append(obj)
                break


# --------------------------------------------------------------------------- families
def _side_wall(
    layout: _Layout, y: float, x0: float, x1: float, side: int, features: list[tuple[str, float, float]],
) -> None:  # fmt: skip
    """A corridor side wall on y = const from x0 to x1 with doorways and recesses; ``side``
    is +1 for the left wall (the corridor is at smaller y), -1 for the right wall."""
    rng = layout.rng
    pieces: list[tuple[tuple[float, float], tuple[float, float], str, str]] = []
    x, start_type = x0, D
    inward = (0.0, -float(side))
    for kind, a, b in features:
        end_type = O if kind == "door" else D
        pieces.append(((x, y), (a, y), start_type, end_type))
        if kind == "door":  # a room behind: back wall and two side walls
            depth = rng.uniform(2.0, 3.5)
            yb = y + side * depth
            layout.wall([((a - 1.2, yb), (b + 1.2, yb), D, D)])
            layout.wall([((a - 1.2, y), (a - 1.2, yb), D, D)])
            layout.wall([((b + 1.2, y), (b + 1.2, yb), D, D)])
        else:  # a recess
            depth = rng.uniform(0.3, 0.8)
            yr = y + side * depth
            layout.wall([((a, y), (a, yr), D, D)], inward=(1.0, 0.0))
            layout.wall([((b, y), (b, yr), D, D)], inward=(-1.0, 0.0))
            layout.wall([((a, yr), (b, yr), D, D)], inward=inward)
        x, start_type = b, end_type
    pieces.append(((x, y), (x1, y), start_type, D))
    layout.wall(pieces, inward=inward)


def _wall_features(
    rng: np.random.Generator, x0: float, x1: float
) -> list[tuple[str, float, float]]:
    out: list[tuple[str, float, float]] = []
    x = x0 + rng.uniform(2.0, 3.5)
    while x < x1 - 2.5:
        if rng.random() < 0.5:
            kind = "door" if rng.random() < 0.6 else "recess"
            width = rng.uniform(0.8, 1.0) if kind == "door" else rng.uniform(1.0, 3.0)
            out.append((kind, x, x + width))
            x += width + rng.uniform(2.6, 4.0)  # rooms behind doors need 1.2 m each side
        else:
            x += rng.uniform(1.0, 2.5)
    return out


def _drive_time(length: float, rng: np.random.Generator) -> float:
    return length / rng.uniform(0.3, 0.6)


def _corridor(layout: _Layout, rng: np.random.Generator) -> tuple[Pose2, list[PathPiece]]:
    w = rng.uniform(1.5, 3.0)
    length = rng.uniform(9.0, 14.0)
    xb = -1.5
    layout.wall([((xb, -w / 2), (xb, w / 2), D, D)])
    layout.wall([((length, -w / 2), (length, w / 2), D, D)], inward=(-1.0, 0.0))
    _side_wall(layout, w / 2, xb, length, +1, _wall_features(rng, xb, length))
    _side_wall(layout, -w / 2, xb, length, -1, _wall_features(rng, xb, length))
    layout.bounds = (xb, -w / 2, length, w / 2)
    start = Pose2(rng.uniform(-0.5, 1.0), rng.uniform(-0.15, 0.15) * w, rng.uniform(-0.08, 0.08))
    return start, _drive_pieces(rng, w)


def _drive_pieces(rng: np.random.Generator, width: float) -> list[PathPiece]:
    """A drive along a corridor: straight, gentle S-curves, stops, a look to one side."""
    pieces: list[PathPiece] = []
    for k in range(int(rng.integers(1, 4))):
        r = 0.0 if k == 0 else rng.random()  # start by driving
        if r < 0.6:
            d = rng.uniform(1.0, 3.0)
            turns: tuple[Turn, ...] = ()
            if rng.random() < 0.5:  # an S-curve: out and back in
                a = rng.uniform(0.1, 0.3) * min(width / 2.0, 1.0) * rng.choice([-1, 1])
                turns = (Turn(0.1 * d, 0.35 * d, a), Turn(0.55 * d, 0.35 * d, -a))
            pieces.append(PathPiece("drive", _drive_time(d, rng), d, turns))
        elif r < 0.8:
            pieces.append(PathPiece("stop", rng.uniform(0.5, 2.0)))
        else:
            a = rng.uniform(0.3, 0.8) * rng.choice([-1, 1])
            pieces.append(PathPiece("spin", abs(a) / rng.uniform(0.3, 0.6), angle=a))
            pieces.append(PathPiece("spin", abs(a) / rng.uniform(0.3, 0.6), angle=-a))
    return pieces


def _junction(layout: _Layout, rng: np.random.Generator) -> tuple[Pose2, list[PathPiece]]:
    w1, w2 = rng.uniform(1.5, 3.0), rng.uniform(1.5, 3.0)
    shape = str(rng.choice(["L", "T", "X"]))
    xj = rng.uniform(4.0, 7.0)
    lb = rng.uniform(4.0, 8.0)  # branch length
    xb, xe = -1.5, xj + rng.uniform(4.0, 7.0)
    a, b = xj - w2 / 2, xj + w2 / 2
    left_branch = True if shape == "L" else bool(rng.random() < 0.5)
    sides = [+1, -1] if shape == "X" else [+1 if left_branch else -1]
    layout.wall([((xb, -w1 / 2), (xb, w1 / 2), D, D)])
    for side in (+1, -1):
        y = side * w1 / 2
        inward = (0.0, -float(side))
        if side in sides:
            yb = side * (w1 / 2 + lb)
            far = (b, y) if shape == "L" else (xe, y)
            pieces = [((xb, y), (a, y), D, D)]
            if shape != "L":
                pieces.append(((b, y), far, D, D))
            layout.wall(pieces, inward=inward)
            layout.wall([((a, y), (a, yb), D, D)], inward=(1.0, 0.0))
            if shape != "L":
                layout.wall([((b, y), (b, yb), D, D)], inward=(-1.0, 0.0))
            layout.wall([((a, yb), (b, yb), D, D)], inward=(0.0, -float(side)))
        else:
            end = b if shape == "L" else xe
            layout.wall([((xb, y), (end, y), D, D)], inward=inward)
    if shape == "L":  # the main corridor ends; the branch's far wall continues it
        ys = sorted([-w1 / 2, w1 / 2 + lb] if left_branch else [-(w1 / 2 + lb), w1 / 2])
        layout.wall([((b, ys[0]), (b, ys[1]), D, D)], inward=(-1.0, 0.0))
    else:
        layout.wall([((xe, -w1 / 2), (xe, w1 / 2), D, D)], inward=(-1.0, 0.0))
    reach = w1 / 2 + lb
    layout.bounds = (xb, -reach if -1 in sides else -w1 / 2, xe, reach if +1 in sides else w1 / 2)
    y0, th0 = rng.uniform(-0.1, 0.1) * w1, rng.uniform(-0.05, 0.05)
    turn_into = shape == "L" or rng.random() < 0.6
    if not turn_into:
        start = Pose2(xj - rng.uniform(1.0, 3.0), y0, th0)
        d = xj + rng.uniform(0.5, 2.0) - start.x
        return start, [PathPiece("drive", _drive_time(d, rng), d)]
    side = sides[0] if shape != "X" else int(rng.choice(sides))
    angle = side * math.pi / 2
    arc = rng.uniform(1.2, 1.8) * min(w1, w2) / 1.5
    probe = RobotPath(arc, 1.0, (Turn(0.0, arc, angle),), speed_wobble=0.0)
    end = probe.pose_at_length(arc)  # the turn's displacement from its start
    s0 = rng.uniform(0.5, 1.5)  # straight before the turn
    start = Pose2(max(xj - end.x - s0, xb + 0.8), y0, th0)
    s0 = xj - end.x - start.x
    extra = rng.uniform(0.5, 1.5)
    total = s0 + arc + extra
    return start, [PathPiece("drive", _drive_time(total, rng), total, (Turn(s0, arc, angle),))]


def _rect_room(layout: _Layout, rng: np.random.Generator, sx: float, sy: float, doors: int) -> None:
    corners = [(0.0, 0.0), (sx, 0.0), (sx, sy), (0.0, sy)]
    inwards = [(0.0, 1.0), (-1.0, 0.0), (0.0, -1.0), (1.0, 0.0)]
    with_door = set(rng.choice(4, size=min(doors, 4), replace=False).tolist())
    for k in range(4):
        p, q = np.array(corners[k]), np.array(corners[(k + 1) % 4])
        length = float(np.linalg.norm(q - p))
        u = (q - p) / length
        if k in with_door and length > 2.5:
            width = rng.uniform(0.8, 1.2)
            t = rng.uniform(0.6, length - 0.6 - width)
            a, b = p + t * u, p + (t + width) * u
            layout.wall([(tuple(p), tuple(a), D, O), (tuple(b), tuple(q), O, D)], inward=inwards[k])
            n = -np.array(inwards[k])  # outwards: a corridor wall behind the doorway
            off = rng.uniform(1.5, 3.0)
            layout.wall([(tuple(a - 2.0 * u + off * n), tuple(b + 2.0 * u + off * n), D, D)])
        else:
            layout.wall([(tuple(p), tuple(q), D, D)], inward=inwards[k])
    layout.bounds = (0.0, 0.0, sx, sy)


def _room_pieces(rng: np.random.Generator, room: float) -> list[PathPiece]:
    pieces: list[PathPiece] = []
    for k in range(int(rng.integers(2, 4))):
        r = 0.0 if k == 0 and rng.random() < 0.7 else rng.random()
        if r < 0.45:
            d = rng.uniform(0.6, 0.45 * room)
            a = rng.uniform(-0.6, 0.6)
            pieces.append(PathPiece("drive", _drive_time(d, rng), d, (Turn(0.2 * d, 0.6 * d, a),)))
        elif r < 0.8:
            a = rng.uniform(0.5, math.pi) * rng.choice([-1, 1])
            pieces.append(PathPiece("spin", abs(a) / rng.uniform(0.35, 0.7), angle=a))
        else:
            pieces.append(PathPiece("stop", rng.uniform(0.5, 1.5)))
    return pieces


def _room(layout: _Layout, rng: np.random.Generator) -> tuple[Pose2, list[PathPiece]]:
    sx, sy = rng.uniform(3.0, 8.0), rng.uniform(3.0, 8.0)
    _rect_room(layout, rng, sx, sy, int(rng.integers(1, 3)))
    start = Pose2(rng.uniform(0.25, 0.45) * sx, rng.uniform(0.25, 0.45) * sy,
                  rng.uniform(0.2, 1.3))  # fmt: skip
    return start, _room_pieces(rng, min(sx, sy))


def _hall(layout: _Layout, rng: np.random.Generator) -> tuple[Pose2, list[PathPiece]]:
    sx, sy = rng.uniform(10.0, 18.0), rng.uniform(8.0, 14.0)
    _rect_room(layout, rng, sx, sy, int(rng.integers(0, 2)))
    start = Pose2(rng.uniform(0.3, 0.5) * sx, rng.uniform(0.3, 0.5) * sy,
                  rng.uniform(-math.pi, math.pi))  # fmt: skip
    return start, _room_pieces(rng, 6.0)


_BUILD = {"corridor": _corridor, "junction": _junction, "room": _room, "hall": _hall}
_CLUTTER = {"corridor": (4, 3), "junction": (3, 3), "room": (4, 3), "hall": (2, 6)}


def _path_ok(
    layout: _Layout, start: Pose2, path: ScriptedPath, duration: float
) -> np.ndarray | None:
    """(N, 3) design-frame path samples (x, y, heading) over ``duration`` seconds, or None
    when the path comes near a wall or leaves the free-space box."""
    poses = [start.compose(path.pose(float(t))) for t in np.arange(0.0, duration + 1e-9, 0.1)]
    xyt = np.array([(p.x, p.y, p.theta) for p in poses])
    xy = xyt[:, :2]
    x0, y0, x1, y1 = layout.bounds
    inside = (xy[:, 0] > x0) & (xy[:, 0] < x1) & (xy[:, 1] > y0) & (xy[:, 1] < y1)
    if not inside.all() or _segment_distance(xy, layout.segments()).min() < ROBOT_CLEARANCE:
        return None
    return xyt


def _sensor(rng: np.random.Generator) -> SensorModel:
    k = rng.uniform(0.7, 1.6)
    return SensorModel(
        sigma0=0.0012 * k,
        sigma2=0.0019 * k,
        quant=rng.uniform(2.0e-3, 3.5e-3),
        max_range=rng.uniform(3.5, 8.0),
        grazing_start=math.radians(rng.uniform(65.0, 78.0)),
        speckle_seeds=rng.uniform(1e-4, 1.2e-3),
        mixed_pixel_rate=rng.uniform(0.1, 0.5),
    )


RANDOM_VERSION = 1  # bump when a seed would give another scene
RANDOM_FRAMES = 120  # default length (8 s at 15 Hz); fewer frames render a prefix
RANDOM_RATE = 15.0  # Hz


def random_scene(seed: int, family: str = "mixed") -> Scene:
    """A random scene of ``family``, the same for the same (seed, family)."""
    frames, rate = RANDOM_FRAMES, RANDOM_RATE
    if family not in (*FAMILIES, "mixed"):
        raise ConfigError(None, f"unknown family {family!r}; choose one of: "
                          f"{', '.join((*FAMILIES, 'mixed'))}")  # fmt: skip
    rng = np.random.default_rng([int(seed), FAMILY_SALT[family]])
    fam = str(rng.choice(FAMILIES)) if family == "mixed" else family
    ceiling = float(rng.uniform(2.4, 3.2))
    duration = (frames - 1) / rate
    for _attempt in range(60):
        material = str(rng.choice(WALL_MATERIALS))
        layout = _Layout(rng, ceiling, material)
        start, pieces = _BUILD[fam](layout, rng)
        path = ScriptedPath(pieces)
        if path.duration < duration:  # stand still for the rest of the sequence
            path = ScriptedPath([*pieces, PathPiece("stop", duration - path.duration + 1.0)])
        path_xy = _path_ok(layout, start, path, duration)
        if path_xy is not None:
            break
    else:
        raise RuntimeError(f"random scene {seed} ({fam}): no collision-free path found")
    n_wall, n_free = _CLUTTER[fam]
    _furnish(
        layout, path_xy, int(rng.integers(0, n_wall + 1)) + 1, int(rng.integers(0, n_free + 1))
    )
    design = World(tuple(layout.walls), tuple(layout.clutter), ceiling,
                   str(rng.choice(FLOOR_MATERIALS)))  # fmt: skip
    world = design.moved(start.inverse())
    mount = Mount(rng.uniform(0.4, 1.4), math.radians(rng.uniform(0.0, 20.0)),
                  math.radians(rng.uniform(-3.0, 3.0)))  # fmt: skip
    fx, fy, cx, cy = CAMERAS[int(rng.integers(len(CAMERAS)))]
    camera = CameraIntrinsics(640, 480, fx, fy, cx, cy, 5000.0)
    return Scene(
        f"random-{fam}-{seed}",
        f"randomised {fam} scene, seed {seed} (family {family})",
        world, mount, path, frames, rate, 0.0, camera, _sensor(rng),  # type: ignore[arg-type]
    )  # fmt: skip

"""The world model of the synthetic scenes: ground, ceiling, walls with segments, clutter.

* Ground: the plane z = 0. Ceiling: z = ``ceiling_height``. Both are infinite.
* A wall is one infinite map line ``x cos(alpha) + y sin(alpha) = d`` (geometry.py
  convention, alpha in (-pi/2, pi/2]) with one or more segments along it; each segment is a
  zero-thickness vertical rectangle from the floor to the ceiling. Openings are the gaps
  between segments. Segments are sorted by the along-line coordinate
  (:func:`psmscene.geometry.along_line`), and ``start`` is the end of smaller coordinate.
* Endpoint types (paper II-C): ``dihedral`` (two walls meet), ``occluding`` (the wall's free
  end, e.g. a doorway side) or ``indefinite`` (not defined by the world).
* Clutter: objects standing on the ground made of parts: oriented boxes (rotated about z)
  and vertical cylinders. Chairs, tables and pillars are compositions of those.
* Robot motion: :class:`RobotPath` is a smooth planar path that starts at the identity
  pose; the camera is rigidly mounted on the robot (:class:`Mount`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

from psmscene.frames import GroundPlane
from psmscene.geometry import Pose2, along_line, line_through, signed_distance, transform_line
from psmscene.io.psm_json import segment_json, wall_json

EndpointType = Literal["dihedral", "occluding", "indefinite"]
ENDPOINT_TYPES: tuple[str, ...] = ("dihedral", "occluding", "indefinite")

Point2 = tuple[float, float]


def _p2(p: Sequence[float] | np.ndarray) -> Point2:
    return (float(p[0]), float(p[1]))


@dataclass(frozen=True, slots=True)
class Segment:
    """One wall segment on the map: from ``start`` to ``end`` (increasing along-line coordinate)."""

    start: Point2
    end: Point2
    start_type: str = "dihedral"
    end_type: str = "dihedral"


@dataclass(frozen=True, slots=True)
class Wall:
    """A wall: a map line (alpha, d) and its segments (paper eq. 1)."""

    id: int
    alpha: float
    d: float
    segments: tuple[Segment, ...]
    material: str = "plaster"

    @staticmethod
    def build(
        wall_id: int,
        pieces: Sequence[tuple[Sequence[float], Sequence[float], str, str]],
        material: str = "plaster",
    ) -> Wall:
        """A wall from segments ``(p1, p2, type1, type2)`` that must all lie on one line.

        The line is the one through the first piece; the segments are re-oriented and sorted
        by along-line coordinate, with their endpoint types following their points.
        """
        if not pieces:
            raise ValueError(f"wall {wall_id} has no segments")
        p1, p2, _, _ = pieces[0]
        alpha, d = line_through(np.asarray(p1, float), np.asarray(p2, float))
        segs: list[tuple[float, Segment]] = []
        for a, b, ta, tb in pieces:
            for t in (ta, tb):
                if t not in ENDPOINT_TYPES:
                    raise ValueError(f"wall {wall_id}: unknown endpoint type {t!r}")
            pa, pb = np.asarray(a, float), np.asarray(b, float)
            off = np.abs(signed_distance(alpha, d, np.stack([pa, pb])))
            if off.max() > 1e-9:
                raise ValueError(f"wall {wall_id}: segment {a}-{b} is not on the wall's line")
            sa, sb = along_line(alpha, d, np.stack([pa, pb]))
            if abs(sb - sa) < 1e-9:
                raise ValueError(f"wall {wall_id}: empty segment at {a}")
            if sa > sb:
                pa, pb, ta, tb, sa, sb = pb, pa, tb, ta, sb, sa
            segs.append((float(sa), Segment(_p2(pa), _p2(pb), ta, tb)))
        segs.sort(key=lambda x: x[0])
        for (_, s1), (_, s2) in itertools.pairwise(segs):
            if along_line(alpha, d, np.array(s2.start)) < along_line(alpha, d, np.array(s1.end)):
                raise ValueError(f"wall {wall_id}: segments overlap")
        return Wall(wall_id, alpha, d, tuple(s for _, s in segs), material)

    def extents(self) -> list[tuple[float, float]]:
        """Along-line interval (s_start, s_end) of each segment."""
        return [
            (
                float(along_line(self.alpha, self.d, np.array(s.start))),
                float(along_line(self.alpha, self.d, np.array(s.end))),
            )
            for s in self.segments
        ]

    def moved(self, pose: Pose2) -> Wall:
        """The wall expressed in the parent frame of ``pose`` (points mapped by ``pose.apply``)."""
        alpha, d = transform_line(self.alpha, self.d, pose)
        pieces = []
        for s in self.segments:
            a = pose.apply(np.array(s.start))
            b = pose.apply(np.array(s.end))
            pieces.append((a, b, s.start_type, s.end_type))
        w = Wall.build(self.id, pieces, self.material)
        # keep the exactly transformed line (build() re-derives it from two points)
        return replace(w, alpha=alpha, d=d)

    def to_json(self) -> dict[str, Any]:
        """The interpretation.json form (CONTRACT.md section 2), by :mod:`psmscene.io.psm_json`."""
        segments = [segment_json(s.start, s.start_type, s.end, s.end_type) for s in self.segments]
        return wall_json(self.id, self.alpha, self.d, segments)


@dataclass(frozen=True, slots=True)
class Box:
    """An oriented box: footprint centre (x, y), full ``size`` along its own axes, yaw about z."""

    center: Point2
    size: Point2
    yaw: float
    z0: float
    z1: float

    def moved(self, pose: Pose2) -> Box:
        c = pose.apply(np.array(self.center))
        return Box(
            _p2(c), self.size, math.remainder(self.yaw + pose.theta, 2 * math.pi), self.z0, self.z1
        )

    def corners(self) -> np.ndarray:
        """(8, 3) world corners."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        hx, hy = self.size[0] / 2, self.size[1] / 2
        out = []
        for z in (self.z0, self.z1):
            for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                x, y = sx * hx, sy * hy
                out.append((self.center[0] + c * x - s * y, self.center[1] + s * x + c * y, z))
        return np.array(out)

    def footprint_distance(self, xy: np.ndarray) -> np.ndarray:
        """Distance of (N, 2) map points to the box's footprint (0 inside)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy = xy[:, 0] - self.center[0], xy[:, 1] - self.center[1]
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        qx = np.maximum(np.abs(lx) - self.size[0] / 2, 0)
        qy = np.maximum(np.abs(ly) - self.size[1] / 2, 0)
        return np.hypot(qx, qy)

    def to_json(self) -> dict[str, Any]:
        return {
            "type": "box",
            "center": list(self.center),
            "size": list(self.size),
            "yaw": self.yaw,
            "z": [self.z0, self.z1],
        }


@dataclass(frozen=True, slots=True)
class Cylinder:
    """A vertical cylinder: axis at map point ``center``, ``radius``, from z0 to z1."""

    center: Point2
    radius: float
    z0: float
    z1: float

    def moved(self, pose: Pose2) -> Cylinder:
        return Cylinder(_p2(pose.apply(np.array(self.center))), self.radius, self.z0, self.z1)

    def corners(self) -> np.ndarray:
        """(8, 3) corners of a bounding square prism (for screen-space culling)."""
        r = self.radius * 1.001
        out = []
        for z in (self.z0, self.z1):
            for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                out.append((self.center[0] + sx * r, self.center[1] + sy * r, z))
        return np.array(out)

    def footprint_distance(self, xy: np.ndarray) -> np.ndarray:
        d = np.hypot(xy[:, 0] - self.center[0], xy[:, 1] - self.center[1]) - self.radius
        return np.maximum(d, 0.0)

    def to_json(self) -> dict[str, Any]:
        return {
            "type": "cylinder",
            "center": list(self.center),
            "radius": self.radius,
            "z": [self.z0, self.z1],
        }


Part = Box | Cylinder


@dataclass(frozen=True, slots=True)
class ClutterObject:
    """One clutter object (label 2): a named composition of parts sharing one material."""

    kind: str
    parts: tuple[Part, ...]
    material: str = "cardboard"

    def moved(self, pose: Pose2) -> ClutterObject:
        return ClutterObject(self.kind, tuple(p.moved(pose) for p in self.parts), self.material)

    def footprint_distance(self, xy: np.ndarray) -> np.ndarray:
        return np.min([p.footprint_distance(xy) for p in self.parts], axis=0)


def _rot(x: float, y: float, yaw: float) -> Point2:
    c, s = math.cos(yaw), math.sin(yaw)
    return (c * x - s * y, s * x + c * y)


def _add(a: Point2, b: Point2) -> Point2:
    return (a[0] + b[0], a[1] + b[1])


def box(
    center: Sequence[float],
    size: Sequence[float],
    height: float,
    yaw: float = 0.0,
    material: str = "cardboard",
    kind: str = "box",
    z0: float = 0.0,
) -> ClutterObject:
    """A box standing on the ground (or at ``z0``): footprint ``size`` (sx, sy), ``height``."""
    return ClutterObject(kind, (Box(_p2(center), _p2(size), yaw, z0, z0 + height),), material)


def cylinder(
    center: Sequence[float],
    radius: float,
    height: float,
    material: str = "metal",
    kind: str = "bin",
) -> ClutterObject:
    """A vertical cylinder standing on the ground (a bin, a drum, a round pillar)."""
    return ClutterObject(kind, (Cylinder(_p2(center), radius, 0.0, height),), material)


def _legs(c: Point2, hx: float, hy: float, yaw: float, leg: float, z1: float) -> list[Part]:
    """Four square legs of side ``leg`` from the ground to ``z1``, at (+-hx, +-hy) about ``c``
    in the frame turned by ``yaw``."""
    return [
        Box(_add(c, _rot(sx * hx, sy * hy, yaw)), (leg, leg), yaw, 0.0, z1)
        for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))
    ]


def chair(
    center: Sequence[float],
    yaw: float,
    seat: float = 0.44,
    seat_height: float = 0.46,
    back_height: float = 0.9,
    leg: float = 0.035,
    material: str = "fabric",
) -> ClutterObject:
    """A chair: a seat, four legs and a back, all boxes. ``yaw`` is the direction it faces."""
    c = _p2(center)
    t = 0.04  # seat thickness
    parts: list[Part] = [Box(c, (seat, seat), yaw, seat_height - t, seat_height)]
    h = seat / 2 - leg / 2
    parts += _legs(c, h, h, yaw, leg, seat_height - t)
    back_c = _add(c, _rot(-seat / 2 + 0.02, 0.0, yaw))
    parts.append(Box(back_c, (0.04, seat), yaw, seat_height, back_height))
    return ClutterObject("chair", tuple(parts), material)


def table(
    center: Sequence[float],
    size: Sequence[float],
    yaw: float = 0.0,
    height: float = 0.74,
    top: float = 0.035,
    leg: float = 0.05,
    material: str = "wood",
) -> ClutterObject:
    """A table: a top of footprint ``size`` and four legs at its corners."""
    c = _p2(center)
    sx, sy = float(size[0]), float(size[1])
    parts: list[Part] = [Box(c, (sx, sy), yaw, height - top, height)]
    hx, hy = sx / 2 - leg / 2 - 0.03, sy / 2 - leg / 2 - 0.03
    parts += _legs(c, hx, hy, yaw, leg, height - top)
    return ClutterObject("table", tuple(parts), material)


def pillar(
    center: Sequence[float],
    size: float,
    height: float,
    round_: bool = False,
    yaw: float = 0.0,
    material: str = "concrete",
) -> ClutterObject:
    """A pillar from floor to ceiling: clutter, as in the paper's INTERSECTION (III)."""
    if round_:
        return ClutterObject("pillar", (Cylinder(_p2(center), size / 2, 0.0, height),), material)
    return ClutterObject("pillar", (Box(_p2(center), (size, size), yaw, 0.0, height),), material)


@dataclass(frozen=True, slots=True)
class World:
    """Ground z = 0, a ceiling, walls and clutter, in one frame."""

    walls: tuple[Wall, ...]
    clutter: tuple[ClutterObject, ...] = ()
    ceiling_height: float = 2.6
    floor_material: str = "tiles"
    ceiling_material: str = "ceiling"

    def __post_init__(self) -> None:
        ids = [w.id for w in self.walls]
        if len(set(ids)) != len(ids):
            raise ValueError(f"duplicate wall ids {ids}")

    def moved(self, pose: Pose2) -> World:
        """The world expressed in the parent frame of ``pose``."""
        return replace(
            self,
            walls=tuple(w.moved(pose) for w in self.walls),
            clutter=tuple(c.moved(pose) for c in self.clutter),
        )

    def wall(self, wall_id: int) -> Wall:
        for w in self.walls:
            if w.id == wall_id:
                return w
        raise KeyError(wall_id)

    def to_json(self) -> dict[str, Any]:
        """Everything the renderer uses: gt/world.json (walls, clutter parts, ceiling)."""
        return {
            "ceiling_height": self.ceiling_height,
            "walls": [w.to_json() for w in self.walls],
            "clutter": [
                {
                    "id": i,
                    "kind": c.kind,
                    "material": c.material,
                    "parts": [p.to_json() for p in c.parts],
                }
                for i, c in enumerate(self.clutter)
            ],
        }


def parts_from_json(obj: dict[str, Any]) -> list[Part]:
    """All clutter parts of a gt/world.json document."""
    parts: list[Part] = []
    for c in obj["clutter"]:
        for p in c["parts"]:
            z0, z1 = float(p["z"][0]), float(p["z"][1])
            if p["type"] == "box":
                parts.append(Box(_p2(p["center"]), _p2(p["size"]), float(p["yaw"]), z0, z1))
            elif p["type"] == "cylinder":
                parts.append(Cylinder(_p2(p["center"]), float(p["radius"]), z0, z1))
            else:
                raise ValueError(f"unknown part type {p['type']!r}")
    return parts


@dataclass(frozen=True, slots=True)
class Mount:
    """The camera's rigid mount on the robot: height above ground, pitch down, roll."""

    height: float  # metres
    pitch: float  # radians, positive = optical axis below the horizon
    roll: float = 0.0  # radians

    @property
    def normal_camera(self) -> np.ndarray:
        """The ground's up normal in camera coordinates (the pipeline's convention)."""
        p, r = self.pitch, self.roll
        return np.array(
            [math.sin(r) * math.cos(p), -math.cos(r) * math.cos(p), -math.sin(p)], dtype=np.float64
        )

    def ground_plane(self) -> GroundPlane:
        return GroundPlane(
            normal_camera=self.normal_camera,
            height=self.height,
            mask=np.zeros((0, 0), dtype=bool),
            stride=1,
        )

    @property
    def local_from_camera(self) -> np.ndarray:
        """4x4 camera-to-local transform, exactly as psmscene.frames.GroundPlane builds it."""
        return self.ground_plane().local_from_camera

    def to_json(self) -> dict[str, float]:
        return {"height": self.height, "pitch": self.pitch, "roll": self.roll}


@dataclass(frozen=True, slots=True)
class Turn:
    """A smooth turn on a path: ``angle`` radians (positive = left) spread over ``length`` metres
    of path starting at arc length ``start``; curvature follows a raised cosine (C1)."""

    start: float
    length: float
    angle: float


@dataclass(frozen=True, slots=True)
class RobotPath:
    """A smooth planar path from the identity pose, travelled in ``duration`` seconds.

    Heading follows the path's tangent (a wheeled robot). The speed profile
    v(u) ~ 1 - k cos(2 pi u) (u = t / duration) starts and ends at (1 - k) times the mean
    speed; beyond ``duration`` the robot stands still.
    """

    length: float  # metres of travel
    duration: float  # seconds
    turns: tuple[Turn, ...] = ()
    speed_wobble: float = 0.6  # k
    _table: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] = field(
        init=False,
        repr=False,
        compare=False,
        default=None,  # type: ignore[assignment]
    )

    def __post_init__(self) -> None:
        n = max(math.ceil(self.length / 0.0005), 2) + 1
        s = np.linspace(0.0, self.length, n)
        kappa = np.zeros_like(s)
        for t in self.turns:
            u = (s - t.start) / t.length
            inside = (u >= 0) & (u <= 1)
            kappa[inside] += t.angle / t.length * (1 - np.cos(2 * np.pi * u[inside]))
        ds = np.diff(s)
        theta = np.concatenate([[0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * ds)])
        # positions by Simpson-like midpoint integration of the unit tangent
        th_mid = 0.5 * (theta[1:] + theta[:-1])
        x = np.concatenate([[0.0], np.cumsum(np.cos(th_mid) * ds)])
        y = np.concatenate([[0.0], np.cumsum(np.sin(th_mid) * ds)])
        object.__setattr__(self, "_table", (s, x, y, theta))

    def arc_length(self, t: float) -> float:
        """Distance travelled at time ``t`` seconds."""
        u = min(max(t / self.duration, 0.0), 1.0)
        k = self.speed_wobble
        return self.length * (u - k * math.sin(2 * math.pi * u) / (2 * math.pi))

    def pose_at_length(self, s: float) -> Pose2:
        table_s, x, y, theta = self._table
        return Pose2(
            float(np.interp(s, table_s, x)),
            float(np.interp(s, table_s, y)),
            math.remainder(float(np.interp(s, table_s, theta)), 2 * math.pi),
        )

    def pose(self, t: float) -> Pose2:
        """Robot pose (world_from_local) at time ``t``; pose(0) is the identity."""
        return self.pose_at_length(self.arc_length(t))

"""Vectorised ray casting of a synthetic world (no per-pixel Python loops).

Every pixel's ray is ``o + t D`` with ``D = R_wc (rx, ry, 1)``: the ray parameter ``t`` *is*
the camera-frame depth z. For each ray the nearest hit among the ground, the ceiling, the
wall segments (floor-to-ceiling rectangles) and the clutter parts (oriented boxes by the
slab method, vertical cylinders by the quadratic plus caps) is kept. Walls and parts are
first culled to the image rectangle their near-plane-clipped projection covers, so a small
object costs only its own pixels.

Two casts share the work: the structure alone (ground, ceiling, walls) gives gt/plane, and
the clutter cast on top of it gives what the camera sees (gt/scene), CONTRACT.md 3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from psmscene.camera import pixel_rays
from psmscene.frames import CLUTTER, GROUND, CameraIntrinsics, wall_label
from psmscene.synth.world import Box, Cylinder, World

# surface kinds
KIND_NONE = 0
KIND_GROUND = 1
KIND_CEILING = 2
KIND_WALL = 3
KIND_BOX = 4  # a planar box face
KIND_CYL_SIDE = 5
KIND_CYL_CAP = 6

NEAR = 1e-4  # metres: near plane for screen-space culling

_BOX_EDGES = (
    (0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4),
    (0, 4), (1, 5), (2, 6), (3, 7),
)  # fmt: skip
_QUAD_EDGES = ((0, 1), (1, 2), (2, 3), (3, 0))


@dataclass(slots=True)
class SurfaceTable:
    """Per-surface attributes, indexed by surface id (sid); sid 0 = no hit.

    Planar surfaces have a constant outward ``normal`` and texture axes: the texture
    coordinates of a point p are ((p - origin) . e1, (p - origin) . e2), in metres.
    Cylinder sides use (radius * azimuth, z) and the radial normal.
    """

    kind: np.ndarray  # (S,) uint8
    label: np.ndarray  # (S,) uint16: the gt/scene value of the surface
    material: list[str]  # (S,) material name
    normal: np.ndarray  # (S, 3) float32
    origin: np.ndarray  # (S, 3) float32
    e1: np.ndarray  # (S, 3) float32
    e2: np.ndarray  # (S, 3) float32
    cyl: np.ndarray  # (S, 3) float32: centre x, y, radius (cylinder sides)
    owner: np.ndarray  # (S,) int32: wall id, clutter object index, or -1

    def __len__(self) -> int:
        return len(self.kind)


@dataclass(slots=True)
class Hits:
    """The nearest hit of every pixel ray: depth (camera z, inf = no hit) and surface id."""

    depth: np.ndarray  # (H, W) float32
    surface: np.ndarray  # (H, W) int32
    plane_depth: np.ndarray  # (H, W) float32: structure alone
    plane_surface: np.ndarray  # (H, W) int32: structure alone
    origin: np.ndarray  # (3,) camera centre in the world
    dirs: tuple[np.ndarray, np.ndarray, np.ndarray]  # world ray directions, (H, W) each


def _segment_quads(world: World) -> list[tuple[int, np.ndarray, tuple[float, float]]]:
    """(wall id, (4, 3) corners, along-line extent) of every wall segment."""
    out = []
    h = world.ceiling_height
    for w in world.walls:
        for seg, ext in zip(w.segments, w.extents(), strict=True):
            a, b = seg.start, seg.end
            quad = np.array(
                [[a[0], a[1], 0.0], [b[0], b[1], 0.0], [b[0], b[1], h], [a[0], a[1], h]]
            )
            out.append((w.id, quad, ext))
    return out


class Renderer:
    """Ray casts one :class:`World` from arbitrary camera poses."""

    def __init__(self, world: World, camera: CameraIntrinsics) -> None:
        self.world = world
        self.camera = camera
        rx, ry = pixel_rays(camera)  # the pipeline's own rays (camera.backproject)
        self.rx, self.ry = rx[:1, :], ry[:, :1]  # (1, W) and (H, 1) for broadcasting
        self._build_table()

    # -- surface table --------------------------------------------------------------------
    def _build_table(self) -> None:
        kind: list[int] = []
        label: list[int] = []
        material: list[str] = []
        normal: list[tuple[float, float, float]] = []
        origin: list[tuple[float, float, float]] = []
        e1: list[tuple[float, float, float]] = []
        e2: list[tuple[float, float, float]] = []
        cyl: list[tuple[float, float, float]] = []
        owner: list[int] = []

        def add(k, lab, mat, n, o, a, b, c=(0.0, 0.0, 0.0), own=-1) -> int:
            kind.append(k)
            label.append(lab)
            material.append(mat)
            normal.append(n)
            origin.append(o)
            e1.append(a)
            e2.append(b)
            cyl.append(c)
            owner.append(own)
            return len(kind) - 1

        z3 = (0.0, 0.0, 0.0)
        add(KIND_NONE, 0, "none", z3, z3, z3, z3)
        w = self.world
        add(KIND_GROUND, GROUND, w.floor_material, (0, 0, 1), z3, (1, 0, 0), (0, 1, 0))
        add(
            KIND_CEILING, 0, w.ceiling_material, (0, 0, -1), (0, 0, w.ceiling_height),
            (1, 0, 0), (0, 1, 0),
        )  # fmt: skip
        # (sid, wall id, (4, 3) corners, cos alpha, sin alpha, d, s_start, s_end)
        self.walls: list[tuple[int, int, np.ndarray, float, float, float, float, float]] = []
        for wid, quad, (s1, s2) in _segment_quads(w):
            wall = w.wall(wid)
            ca, sa = math.cos(wall.alpha), math.sin(wall.alpha)
            sid = add(
                KIND_WALL, wall_label(wid), wall.material, (ca, sa, 0.0),
                (wall.d * ca, wall.d * sa, 0.0), (-sa, ca, 0.0), (0, 0, 1), own=wid,
            )  # fmt: skip
            self.walls.append((sid, wid, quad, ca, sa, wall.d, s1, s2))
        self.parts: list[tuple[int, Box | Cylinder]] = []
        for index, obj in enumerate(w.clutter):
            for part in obj.parts:
                if isinstance(part, Box):
                    c, s = math.cos(part.yaw), math.sin(part.yaw)
                    ax, ay, az = (c, s, 0.0), (-s, c, 0.0), (0.0, 0.0, 1.0)
                    base = (part.center[0], part.center[1], part.z0)
                    faces = [
                        ((-c, -s, 0.0), ay, az), ((c, s, 0.0), ay, az),
                        ((s, -c, 0.0), ax, az), ((-s, c, 0.0), ax, az),
                        ((0.0, 0.0, -1.0), ax, ay), ((0.0, 0.0, 1.0), ax, ay),
                    ]  # fmt: skip
                    first = len(kind)
                    for n, a, b in faces:
                        add(KIND_BOX, CLUTTER, obj.material, n, base, a, b, own=index)
                    self.parts.append((first, part))
                else:
                    cc = (part.center[0], part.center[1], part.radius)
                    base = (part.center[0], part.center[1], part.z0)
                    first = add(
                        KIND_CYL_SIDE, CLUTTER, obj.material, z3, base, z3, (0, 0, 1), cc, index
                    )
                    add(KIND_CYL_CAP, CLUTTER, obj.material, (0, 0, 1), base, (1, 0, 0), (0, 1, 0), cc, index)  # fmt: skip
                    add(KIND_CYL_CAP, CLUTTER, obj.material, (0, 0, -1), base, (1, 0, 0), (0, 1, 0), cc, index)  # fmt: skip
                    self.parts.append((first, part))
        f32 = np.float32
        self.table = SurfaceTable(
            kind=np.array(kind, np.uint8),
            label=np.array(label, np.uint16),
            material=material,
            normal=np.array(normal, f32),
            origin=np.array(origin, f32),
            e1=np.array(e1, f32),
            e2=np.array(e2, f32),
            cyl=np.array(cyl, f32),
            owner=np.array(owner, np.int32),
        )

    # -- culling ----------------------------------------------------------------------------
    def _screen_rect(
        self, corners: np.ndarray, edges: tuple[tuple[int, int], ...], cam_from_world: np.ndarray
    ) -> tuple[int, int, int, int] | None:
        """Pixel rectangle (r0, r1, c0, c1) that holds every pixel centre whose ray can hit the
        convex polytope with these corners, or None if it is behind the camera / off-image."""
        pc = corners @ cam_from_world[:3, :3].T + cam_from_world[:3, 3]
        z = pc[:, 2]
        front = z > NEAR
        if not front.any():
            return None
        pts = [pc[front]]
        if not front.all():
            clipped = []
            for i, j in edges:
                if front[i] != front[j]:
                    s = (NEAR - z[i]) / (z[j] - z[i])
                    clipped.append(pc[i] + s * (pc[j] - pc[i]))
            if clipped:
                pts.append(np.array(clipped))
        p = np.concatenate(pts)
        cam = self.camera
        u = cam.fx * p[:, 0] / p[:, 2] + cam.cx
        v = cam.fy * p[:, 1] / p[:, 2] + cam.cy
        c0 = max(math.floor(u.min()) - 1, 0)
        c1 = min(math.ceil(u.max()) + 2, cam.width)
        r0 = max(math.floor(v.min()) - 1, 0)
        r1 = min(math.ceil(v.max()) + 2, cam.height)
        if c0 >= c1 or r0 >= r1:
            return None
        return r0, r1, c0, c1

    # -- casting ----------------------------------------------------------------------------
    def cast(self, world_from_camera: np.ndarray) -> Hits:
        """Nearest hits of all pixel rays from a camera-to-world pose (4x4)."""
        R = np.asarray(world_from_camera, dtype=np.float64)[:3, :3]
        o = np.asarray(world_from_camera, dtype=np.float64)[:3, 3]
        cam_from_world = np.linalg.inv(world_from_camera)
        rx, ry = self.rx, self.ry
        dx = (float(R[0, 0]) * rx + float(R[0, 2])) + float(R[0, 1]) * ry
        dy = (float(R[1, 0]) * rx + float(R[1, 2])) + float(R[1, 1]) * ry
        dz = (float(R[2, 0]) * rx + float(R[2, 2])) + float(R[2, 1]) * ry
        ox, oy, oz = float(o[0]), float(o[1]), float(o[2])
        h = float(self.world.ceiling_height)
        if not 0.0 < oz < h:
            raise ValueError(f"camera height {oz} outside the room (0, {h})")
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(dz < 0, -oz / dz, np.where(dz > 0, (h - oz) / dz, np.inf))
        t = t.astype(np.float32, copy=False)
        sid = np.where(dz < 0, 1, 2).astype(np.int32)

        def window(rect: tuple[int, int, int, int]) -> tuple[np.ndarray, ...]:
            """Views of the ray directions, depth and surface buffers inside ``rect``."""
            r0, r1, c0, c1 = rect
            return tuple(a[r0:r1, c0:c1] for a in (dx, dy, dz, t, sid))

        for s_id, _wid, quad, ca, sa, d, s1, s2 in self.walls:
            rect = self._screen_rect(quad, _QUAD_EDGES, cam_from_world)
            if rect is None:
                continue
            ddx, ddy, _, tr, sr = window(rect)
            with np.errstate(divide="ignore", invalid="ignore"):
                tw = (d - ca * ox - sa * oy) / (ca * ddx + sa * ddy)
                s = (-sa * ox + ca * oy) + tw * (-sa * ddx + ca * ddy)
            m = (tw > 0) & (s >= s1) & (s <= s2) & (tw < tr)
            if m.any():
                tr[m] = tw[m]
                sr[m] = s_id
        plane_t = t.copy()
        plane_sid = sid.copy()

        for first, part in self.parts:
            rect = self._screen_rect(part.corners(), _BOX_EDGES, cam_from_world)
            if rect is None:
                continue
            cast_part = self._cast_box if isinstance(part, Box) else self._cast_cylinder
            cast_part(part, first, (ox, oy, oz), window(rect))  # type: ignore[arg-type]
        return Hits(t, sid, plane_t, plane_sid, o, (dx, dy, dz))

    @staticmethod
    def _cast_box(
        part: Box, first: int, o: tuple[float, float, float], win: tuple[np.ndarray, ...]
    ) -> None:
        """Slab test of one oriented box; ``win`` is the window's ray directions and its depth
        ``tr`` and surface ``sr`` views, which it updates."""
        ddx, ddy, ddz, tr, sr = win
        c, s = math.cos(part.yaw), math.sin(part.yaw)
        qx, qy = o[0] - part.center[0], o[1] - part.center[1]
        lox, loy = c * qx + s * qy, -s * qx + c * qy
        hx, hy = part.size[0] / 2, part.size[1] / 2
        with np.errstate(divide="ignore", invalid="ignore"):
            ldx = c * ddx + s * ddy
            ldy = -s * ddx + c * ddy
            ix, iy, iz = 1.0 / ldx, 1.0 / ldy, 1.0 / ddz
            a, b = (-hx - lox) * ix, (hx - lox) * ix
            txn, txf = np.minimum(a, b), np.maximum(a, b)
            a, b = (-hy - loy) * iy, (hy - loy) * iy
            tyn, tyf = np.minimum(a, b), np.maximum(a, b)
            a, b = (part.z0 - o[2]) * iz, (part.z1 - o[2]) * iz
            tzn, tzf = np.minimum(a, b), np.maximum(a, b)
        tn = np.maximum(np.maximum(txn, tyn), tzn)
        tf = np.minimum(np.minimum(txf, tyf), tzf)
        m = (tn <= tf) & (tn > 0) & (tn < tr)
        if not m.any():
            return
        tnm = tn[m]
        face = np.where(
            tnm == txn[m],
            np.where(ldx[m] > 0, 0, 1),
            np.where(tnm == tyn[m], np.where(ldy[m] > 0, 2, 3), np.where(ddz[m] > 0, 4, 5)),
        )
        tr[m] = tnm
        sr[m] = first + face

    @staticmethod
    def _cast_cylinder(
        part: Cylinder, first: int, o: tuple[float, float, float], win: tuple[np.ndarray, ...]
    ) -> None:
        """Side (quadratic) and caps of one vertical cylinder; updates the ``tr``, ``sr`` views
        of ``win`` (as :meth:`_cast_box`)."""
        ddx, ddy, ddz, tr, sr = win
        qx, qy = o[0] - part.center[0], o[1] - part.center[1]
        r2 = part.radius * part.radius
        cc = qx * qx + qy * qy - r2
        if cc <= 0:
            raise ValueError("camera inside a cylinder")
        a = ddx * ddx + ddy * ddy
        hb = qx * ddx + qy * ddy
        disc = hb * hb - a * cc
        with np.errstate(divide="ignore", invalid="ignore"):
            ts = (-hb - np.sqrt(np.maximum(disc, 0))) / a
            zs = o[2] + ts * ddz
            best = np.where((disc >= 0) & (ts > 0) & (zs >= part.z0) & (zs <= part.z1), ts, np.inf)
            face = np.zeros(best.shape, np.int32)
            for k, zc in ((1, part.z1), (2, part.z0)):
                if zc <= 0.0:
                    continue  # a base on the ground is never visible
                tc = (zc - o[2]) / ddz
                px, py = qx + tc * ddx, qy + tc * ddy
                ok = (tc > 0) & (px * px + py * py <= r2) & (tc < best)
                best = np.where(ok, tc, best)
                face[ok] = k
        best = best.astype(np.float32)
        m = best < tr
        if m.any():
            tr[m] = best[m]
            sr[m] = first + face[m]


@dataclass(slots=True)
class SurfaceSample:
    """Per-pixel geometry of the visible surfaces, for shading and the sensor model.

    All arrays are (H, W) float32; normals face the camera. Where a ray hits nothing the
    values are meaningless (surface id 0).
    """

    nx: np.ndarray
    ny: np.ndarray
    nz: np.ndarray
    u: np.ndarray  # texture coordinates, metres
    v: np.ndarray
    cos_incidence: np.ndarray  # |cos| of the angle between the ray and the normal
    ray_norm: np.ndarray  # |D|: range = depth * |D|


def sample_surfaces(hits: Hits, table: SurfaceTable) -> SurfaceSample:
    """Normals, texture coordinates and incidence of the visible surfaces (deferred)."""
    dx, dy, dz = hits.dirs
    t = np.where(np.isfinite(hits.depth), hits.depth, np.float32(0.0))
    o = hits.origin
    sid = hits.surface
    take = np.take
    org, e1, e2, nrm = table.origin, table.e1, table.e2, table.normal
    qx = (float(o[0]) + t * dx) - take(org[:, 0], sid)
    qy = (float(o[1]) + t * dy) - take(org[:, 1], sid)
    qz = (float(o[2]) + t * dz) - take(org[:, 2], sid)
    u = qx * take(e1[:, 0], sid) + qy * take(e1[:, 1], sid) + qz * take(e1[:, 2], sid)
    v = qx * take(e2[:, 0], sid) + qy * take(e2[:, 1], sid) + qz * take(e2[:, 2], sid)
    nx, ny, nz = take(nrm[:, 0], sid), take(nrm[:, 1], sid), take(nrm[:, 2], sid)
    side = take(table.kind, sid) == KIND_CYL_SIDE
    if side.any():
        cyl = table.cyl[sid[side]]
        # qx, qy are relative to the base centre = the axis for cylinder sides
        rx_, ry_ = qx[side], qy[side]
        rr = np.maximum(np.hypot(rx_, ry_), np.float32(1e-9))
        nx[side], ny[side], nz[side] = rx_ / rr, ry_ / rr, 0.0
        u[side] = cyl[:, 2] * np.arctan2(ry_, rx_)
    ray_norm = np.sqrt(dx * dx + dy * dy + dz * dz)
    ndot = nx * dx + ny * dy + nz * dz
    sign = np.where(ndot > 0, np.float32(-1.0), np.float32(1.0))
    nx *= sign
    ny *= sign
    nz *= sign
    cos_inc = np.abs(ndot) / ray_norm
    return SurfaceSample(nx, ny, nz, u, v, cos_inc, ray_norm)

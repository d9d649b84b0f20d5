"""Self-test of the truth of a written synthetic sequence (read back from its files).

Independently of the renderer's code, from the files alone (camera.json, groundtruth.txt,
depth PNGs, gt/*), :func:`verify_sequence` checks that

* the first pose is the identity robot pose and every pose keeps the mount of gt/mount.json;
* gt/psm.json equals the walls of gt/world.json; segments lie on their lines, sorted; every
  ``dihedral`` endpoint meets another wall's dihedral endpoint, every ``occluding`` one none;
* labels are 0 wherever depth is 0; gt/plane is non-zero only where gt/scene is, and equal
  to it wherever gt/scene shows structure; depth is 0 or inside the valid range;
* back-projected with the true pose, the measured depth of a pixel labelled ground lies on
  z = 0, of a pixel labelled wall k on wall k's plane inside one of its segments, of a
  clutter pixel on the surface of a clutter part, each within the sensor's error bound
  (4 sigma of the axial noise + half a quantisation step + PNG rounding);
* the gt/plane label of every labelled pixel is the nearest structure surface (ground or a
  wall segment) along its ray, by a separate plane-by-plane cast.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from psmscene.errors import InputError
from psmscene.io.labels import read_label_png
from psmscene.io.psm_json import read_psm_document
from psmscene.io.trajectory import read_tum_trajectory
from psmscene.io.tum_lists import associate, read_tum_list, stem_of
from psmscene.synth.sensor import SensorModel
from psmscene.synth.world import Box, Cylinder, Mount, Part, parts_from_json

TIE = 1e-5  # relative depth difference under which two surfaces are a tie (corners)
EXTENT = 1e-5  # m of slack on segment extents (pixel rays grazing a segment end)

Images = tuple[np.ndarray, np.ndarray, np.ndarray]  # a frame's depth, gt/scene, gt/plane


@dataclass(slots=True)
class FrameCheck:
    """The result for one frame: pixels checked per class, worst residual/bound, failures."""

    index: int
    stem: str
    checked: dict[str, int] = field(default_factory=dict)
    worst: dict[str, float] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)


@dataclass(slots=True)
class TruthReport:
    path: Path
    problems: list[str]
    frames: list[FrameCheck]

    @property
    def ok(self) -> bool:
        return not self.problems and all(not f.failures for f in self.frames)

    def summary(self) -> str:
        lines = [f"{self.path}: {'OK' if self.ok else 'FAILED'}"]
        lines += [f"  {p}" for p in self.problems]
        for f in self.frames:
            worst = ", ".join(f"{k} {v:.2f}" for k, v in f.worst.items())
            lines.append(f"  frame {f.index} ({f.stem}): worst residual/bound {worst}")
            lines += [f"    {m}" for m in f.failures]
        return "\n".join(lines)


def _read_json(path: Path) -> Any:
    if not path.is_file():
        raise InputError(path, "missing")
    return json.loads(path.read_text(encoding="utf-8"))


def _sensor_from(meta: dict[str, Any]) -> SensorModel:
    known = {f.name for f in fields(SensorModel)}
    values = {k: v for k, v in meta.get("sensor", {}).items() if k in known}
    return SensorModel(**values)


def _box_sdf(part: Box, p: np.ndarray) -> np.ndarray:
    c, s = math.cos(part.yaw), math.sin(part.yaw)
    dx, dy = p[:, 0] - part.center[0], p[:, 1] - part.center[1]
    zc = 0.5 * (part.z0 + part.z1)
    q = np.stack(
        [
            np.abs(c * dx + s * dy) - part.size[0] / 2,
            np.abs(-s * dx + c * dy) - part.size[1] / 2,
            np.abs(p[:, 2] - zc) - (part.z1 - part.z0) / 2,
        ],
        axis=1,
    )
    return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)


def _cylinder_sdf(part: Cylinder, p: np.ndarray) -> np.ndarray:
    dr = np.hypot(p[:, 0] - part.center[0], p[:, 1] - part.center[1]) - part.radius
    dz = np.maximum(part.z0 - p[:, 2], p[:, 2] - part.z1)
    return np.minimum(np.maximum(dr, dz), 0) + np.hypot(np.maximum(dr, 0), np.maximum(dz, 0))


def clutter_distance(parts: list[Part], p: np.ndarray) -> np.ndarray:
    """Unsigned distance of (N, 3) points to the nearest clutter part surface."""
    if not parts:
        return np.full(len(p), np.inf)
    d = [np.abs(_box_sdf(q, p) if isinstance(q, Box) else _cylinder_sdf(q, p)) for q in parts]
    return np.min(d, axis=0)


def _walls_of(doc: dict[str, Any]) -> list[dict[str, Any]]:
    return sorted(doc["walls"], key=lambda w: w["id"])


def _check_walls(psm: dict[str, Any], world: dict[str, Any]) -> list[str]:
    problems: list[str] = []
    pw, ww = _walls_of(psm), _walls_of(world)
    strip = [{k: w[k] for k in ("id", "alpha", "d", "segments")} for w in pw]
    if strip != ww:
        problems.append("gt/psm.json walls differ from gt/world.json")
    ends: list[tuple[int, np.ndarray, str]] = []
    for w in pw:
        a, d = w["alpha"], w["d"]
        if not -math.pi / 2 < a <= math.pi / 2:
            problems.append(f"wall {w['id']}: alpha {a} outside (-pi/2, pi/2]")
        n, u = np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])
        last = -np.inf
        for seg in w["segments"]:
            p1, p2 = np.array(seg["start"]), np.array(seg["end"])
            if max(abs(p1 @ n - d), abs(p2 @ n - d)) > 1e-6:
                problems.append(f"wall {w['id']}: a segment is off the line")
            if not last <= p1 @ u < p2 @ u:
                problems.append(f"wall {w['id']}: segments not sorted along the line")
            last = p2 @ u
            ends += [(w["id"], p1, seg["start_type"]), (w["id"], p2, seg["end_type"])]
    for wid, p, kind in ends:
        others = [k for j, q, k in ends if j != wid and np.linalg.norm(q - p) < 1e-6]
        if kind == "dihedral" and "dihedral" not in others:
            problems.append(f"wall {wid}: dihedral endpoint {p.round(3)} meets no other wall")
        if kind == "occluding" and others:
            problems.append(f"wall {wid}: occluding endpoint {p.round(3)} touches another wall")
    return problems


def verify_sequence(path: str | Path, frames: list[int] | None = None) -> TruthReport:
    """Check the truth of the sequence at ``path`` (all frames, or the given indices)."""
    root = Path(path)
    cam = _read_json(root / "camera.json")
    mount = _read_json(root / "gt" / "mount.json")
    psm = read_psm_document(root / "gt" / "psm.json")
    world = _read_json(root / "gt" / "world.json")
    meta = _read_json(root / "gt" / "synth.json")
    sensor = _sensor_from(meta)
    scale = float(cam["depth_scale"])
    pairs = associate(read_tum_list(root / "rgb.txt"), read_tum_list(root / "depth.txt"))
    traj = read_tum_trajectory(root / "groundtruth.txt")
    problems: list[str] = []
    if len(traj) != len(pairs):
        problems.append(f"{len(traj)} poses for {len(pairs)} frames")
    problems += _check_walls(psm, world)

    h = float(mount["height"])
    n_cam = Mount(h, float(mount["pitch"]), float(mount["roll"])).normal_camera
    if np.abs(np.array(psm["ground"]["normal_camera"]) - n_cam).max() > 1e-9:
        problems.append("gt/psm.json ground normal disagrees with gt/mount.json")
    if abs(psm["ground"]["height"] - h) > 1e-9:
        problems.append("gt/psm.json ground height disagrees with gt/mount.json")
    for i, T in enumerate(traj.poses):
        up = T[:3, :3].T @ np.array([0.0, 0.0, 1.0])
        if abs(T[2, 3] - h) > 1e-5 or np.abs(up - n_cam).max() > 1e-5:
            problems.append(f"pose {i}: camera height or tilt differs from the mount")
            break
    T0 = traj.poses[0]
    fwd = T0[:3, :3] @ np.array([0.0, 0.0, 1.0])
    if np.abs(T0[:2, 3]).max() > 1e-6 or abs(math.atan2(fwd[1], fwd[0])) > 1e-5:
        problems.append("the first pose is not the identity robot pose")

    walls = {w["id"]: w for w in psm["walls"]}
    parts = parts_from_json(world)
    ceiling = float(world["ceiling_height"])
    wanted = range(len(pairs)) if frames is None else frames
    checks = []
    for i in wanted:
        rgb_entry, depth_entry = pairs[i]
        stem = stem_of(rgb_entry.path)
        fc = FrameCheck(i, stem)
        raw = cv2.imread(str(root / depth_entry.path), cv2.IMREAD_UNCHANGED)
        if raw is None or raw.dtype != np.uint16:
            fc.failures.append(f"{depth_entry.path}: not a 16-bit PNG")
            checks.append(fc)
            continue
        depth = raw.astype(np.float64) / scale
        scene = read_label_png(root / "gt" / "scene" / f"{stem}.png")
        plane = read_label_png(root / "gt" / "plane" / f"{stem}.png")
        _check_frame(fc, depth, scene, plane, traj.poses[i], cam, sensor, walls, parts, ceiling)
        checks.append(fc)
    return TruthReport(root, problems, checks)


def _check_frame(
    fc: FrameCheck,
    depth: np.ndarray,
    scene: np.ndarray,
    plane: np.ndarray,
    T: np.ndarray,
    cam: dict[str, Any],
    sensor: SensorModel,
    walls: dict[int, dict[str, Any]],
    parts: list[Part],
    ceiling: float,
) -> None:
    """All checks of one frame (module docstring), failures appended to ``fc``."""
    if not _check_labels(fc, (depth, scene, plane), cam, sensor, list(walls)):
        return
    rays = _Rays.of(depth, scene, plane, T, cam)
    scale = float(cam["depth_scale"])
    tw_all, tw_strict = _check_structure(fc, rays, sensor, scale, walls, ceiling)
    _check_clutter(fc, rays, sensor, scale, parts)
    _check_nearest(fc, rays, walls, ceiling, tw_all, tw_strict)


def _check_labels(
    fc: FrameCheck, images: Images, cam: dict[str, Any], sensor: SensorModel, walls: list[int]
) -> bool:
    """Sizes, label values, labels only on depth, depth range of (depth, gt/scene,
    gt/plane); False if the sizes differ."""
    depth, scene, plane = images
    fail = fc.failures.append
    valid = depth > 0
    if depth.shape != (cam["height"], cam["width"]) or scene.shape != depth.shape:
        fail("image size differs from camera.json")
        return False
    if np.any(scene[~valid]) or np.any(plane[~valid]):
        fail("labels where there is no depth")
    if np.any((depth[valid] < sensor.min_range - 1e-3) | (depth[valid] > sensor.max_range + 1e-3)):
        fail("depth outside the valid range")
    allowed = np.array([0, 1, 2] + [100 + k for k in walls])
    if not np.isin(scene, allowed).all() or not np.isin(plane, allowed).all():
        fail("unknown label values")
    if np.any((plane > 0) & (scene == 0)):
        fail("gt/plane labelled where gt/scene is not")
    structure = (scene == 1) | (scene >= 100)
    if np.any(structure & (plane != scene)):
        fail("gt/plane differs from gt/scene on structure pixels")
    return True


@dataclass(slots=True)
class _Rays:
    """The valid pixels of a frame as world rays from the true camera centre."""

    z: np.ndarray  # (n,) measured depth
    o: np.ndarray  # (3,) camera centre, world
    D: np.ndarray  # (n, 3) world ray directions with unit depth
    lab: np.ndarray  # (n,) gt/scene label
    plab: np.ndarray  # (n,) gt/plane label

    @staticmethod
    def of(
        depth: np.ndarray, scene: np.ndarray, plane: np.ndarray, T: np.ndarray, cam: dict[str, Any]
    ) -> _Rays:
        rows, cols = np.nonzero(depth > 0)
        z = depth[rows, cols]
        rays = np.stack(
            [(cols - cam["cx"]) / cam["fx"], (rows - cam["cy"]) / cam["fy"], np.ones_like(z)],
            axis=1,
        )
        R, o = T[:3, :3], T[:3, 3]
        return _Rays(z, o, rays @ R.T, scene[rows, cols], plane[rows, cols])


def _residual(
    fc: FrameCheck,
    name: str,
    sel: np.ndarray,
    z: np.ndarray,
    t_true: np.ndarray,
    sensor: SensorModel,
    scale: float,
) -> None:
    """Measured depth ``z[sel]`` against the true surface ``t_true`` within the error bound."""
    fc.checked[name] = fc.checked.get(name, 0) + int(sel.sum())
    if not sel.any():
        return
    err = np.abs(z[sel] - t_true) / sensor.error_bound(t_true, scale)
    fc.worst[name] = max(fc.worst.get(name, 0.0), float(np.nanmax(err)))
    bad = ~(err <= 1.0)
    if bad.any():
        fc.failures.append(f"{name}: {int(bad.sum())} of {int(sel.sum())} pixels off their surface")


def _check_structure(
    fc: FrameCheck,
    r: _Rays,
    sensor: SensorModel,
    scale: float,
    walls: dict[int, dict[str, Any]],
    ceiling: float,
) -> tuple[dict[int, np.ndarray], dict[int, np.ndarray]]:
    """Ground pixels on z = 0, wall pixels on their plane inside a segment; the wall hits of
    every ray, segments grown and shrunk by EXTENT."""
    D, o = r.D, r.o
    g = r.lab == 1
    with np.errstate(divide="ignore", invalid="ignore"):
        tg = -o[2] / D[g, 2]
    _residual(fc, "ground", g, r.z, np.where(D[g, 2] < 0, tg, np.inf), sensor, scale)
    tw_all: dict[int, np.ndarray] = {}  # segments grown by EXTENT: what a label may claim
    tw_strict: dict[int, np.ndarray] = {}  # shrunk by EXTENT: what must win when nearer
    for k, w in walls.items():
        tw_all[k] = _wall_hits(w, o, D, ceiling, EXTENT)
        tw_strict[k] = _wall_hits(w, o, D, ceiling, -EXTENT)
        sel = r.lab == 100 + k
        _residual(fc, "wall", sel, r.z, tw_all[k][sel], sensor, scale)
    return tw_all, tw_strict


def _check_clutter(
    fc: FrameCheck, r: _Rays, sensor: SensorModel, scale: float, parts: list[Part]
) -> None:
    """Clutter pixels: the measured point on the surface of a clutter part."""
    c = r.lab == 2
    fc.checked["clutter"] = int(c.sum())
    if c.any():
        zc = r.z[c]
        p = r.o + zc[:, None] * r.D[c]
        b0 = sensor.error_bound(zc, scale)
        bound = sensor.error_bound(zc + b0, scale) * np.linalg.norm(r.D[c], axis=1)
        dist = clutter_distance(parts, p) / bound
        fc.worst["clutter"] = float(dist.max())
        if np.any(dist > 1.0):
            fc.failures.append(
                f"clutter: {int((dist > 1).sum())} of {int(c.sum())} pixels off every part"
            )


def _check_nearest(
    fc: FrameCheck,
    r: _Rays,
    walls: dict[int, dict[str, Any]],
    ceiling: float,
    tw_all: dict[int, np.ndarray],
    tw_strict: dict[int, np.ndarray],
) -> None:
    """gt/plane is the nearest structure along the ray (ceiling where unlabelled)."""
    D, o, plab = r.D, r.o, r.plab
    with np.errstate(divide="ignore", invalid="ignore"):
        t_floor = np.where(D[:, 2] < 0, -o[2] / D[:, 2], np.inf)
        t_ceil = np.where(D[:, 2] > 0, (ceiling - o[2]) / D[:, 2], np.inf)
    cand = [t_floor, t_ceil] + [tw_strict[k] for k in walls]
    nearest = np.min(np.stack(cand), axis=0)
    t_lab = np.full(len(r.z), np.inf)
    t_lab[plab == 1] = t_floor[plab == 1]
    for k in walls:
        s = plab == 100 + k
        t_lab[s] = tw_all[k][s]
    zero = plab == 0
    t_lab[zero] = t_ceil[zero]  # an unlabelled valid pixel must see the ceiling
    mismatch = ~(t_lab <= nearest * (1 + TIE))
    fc.checked["plane"] = len(r.z)
    if mismatch.any():
        fc.failures.append(
            f"gt/plane: {int(mismatch.sum())} pixels not labelled with the nearest structure"
        )


def _wall_hits(
    w: dict[str, Any], o: np.ndarray, D: np.ndarray, ceiling: float, slack: float
) -> np.ndarray:
    """Ray parameter (= depth) of each ray's hit on wall ``w`` inside a segment (grown by
    ``slack`` metres at both ends), else inf."""
    a, d = w["alpha"], w["d"]
    n = np.array([math.cos(a), math.sin(a)])
    u = np.array([-math.sin(a), math.cos(a)])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (d - n @ o[:2]) / (D[:, :2] @ n)
    p = o + t[:, None] * D
    s = p[:, :2] @ u
    inside = np.zeros(len(t), bool)
    for seg in w["segments"]:
        s1, s2 = np.array(seg["start"]) @ u, np.array(seg["end"]) @ u
        inside |= (s >= s1 - slack) & (s <= s2 + slack)
    ok = (t > 0) & inside & (p[:, 2] >= -1e-9) & (p[:, 2] <= ceiling + 1e-9)
    return np.where(ok, t, np.inf)

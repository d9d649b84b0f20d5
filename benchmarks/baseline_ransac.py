"""The per-frame multi-plane RANSAC baseline: what a user would do without psmscene.

    /work/venv/bin/python benchmarks/baseline_ransac.py SEQ OUT [--set key=value ...]
        [--label-every N] [--all-cores]

Each frame is interpreted on its own (no tracking, no model, no temporal filtering):

1. back-project the depth on a working grid (every ``stride``-th pixel);
2. repeatedly run Open3D ``PointCloud.segment_plane`` (RANSAC, ransac_n 3, ``iterations``)
   on a random sample of ``ransac_sample`` of the remaining points, re-collect the plane's
   inliers among all remaining points with a threshold that grows with depth
   (``inlier_t0 + inlier_t2 z^2``, the Kinect noise model), refit by least squares, remove
   them, until the plane's support or the remaining points are small;
3. merge coplanar planes (normals within ``merge_angle_deg``, offsets within
   ``merge_offset``); give each inlier to the nearest plane where bands overlap (creases);
4. split each plane's inlier mask into 8-connected components on the image grid (after a
   3x3 closing) and keep only components of at least ``min_component_share`` of the grid, so
   that a small coplanar piece (a table top, a cabinet face) is not taken for the plane;
5. classify: ground = the lowest (largest camera height) up-facing plane (normal within
   ``up_angle_deg`` of the camera's -y) with support >= ``min_ground_share``; the up
   direction is then the ground's normal. Walls = planes whose normal is within
   ``vertical_angle_deg`` of horizontal, with support >= ``min_wall_share`` of the grid,
   horizontal extent >= ``min_wall_width`` and (unless ``max_behind_share`` is None) at
   most that share of the points whose rays cross the plane's observed patch lying behind
   it (a wall has nothing behind it; a cabinet face or a chair back has the wall); ids
   0, 1, ... per frame by support. Everything else with a depth reading is clutter;
6. label the full image: each valid pixel takes the structural plane (ground or wall) it is
   nearest to, within the depth-dependent threshold, provided that plane's kept components
   cover one of the pixel's surrounding grid points; otherwise clutter (2); no depth = 0.
   ``labels/plane``: a clutter pixel takes the ground or wall whose plane its ray meets
   first beyond the observed point (minus ``behind_margin``); walls are bounded by their
   observed horizontal extent plus ``wall_extent_margin`` (None = infinite planes); if no
   plane is met, the ground if the ray points down, else 0.

Labels are written for frames i % label_every == 0 and scored with psmscene.evaluation
(CONTRACT.md sections 2-3). Requires the ``open3d`` optional extra.
"""

from __future__ import annotations

import os

ONE_THREAD_VARS = (
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "NUMBA_NUM_THREADS",
)
if __name__ == "__main__":  # per-frame figures are quoted for one core (not on import)
    for _var in ONE_THREAD_VARS:
        os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import asdict, dataclass, field, fields, replace  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from psmscene.camera import cached_pixel_rays  # noqa: E402
from psmscene.evaluation import Metrics, score_sequence, sequence_stems, write_metrics  # noqa: E402
from psmscene.frames import CLUTTER, GROUND, UNLABELLED, WALL_BASE, CameraIntrinsics  # noqa: E402
from psmscene.io.labels import write_label_png  # noqa: E402
from psmscene.io.sequence import open_sequence  # noqa: E402


@dataclass(frozen=True, slots=True)
class BaselineParams:
    """Tunables of the baseline (units in the comments)."""

    stride: int = 4  # working-grid stride, pixels
    ransac_threshold: float = 0.03  # segment_plane distance threshold, m
    ransac_n: int = 3  # points per RANSAC sample
    iterations: int = 300  # RANSAC iterations per plane
    ransac_sample: int = 10000  # segment_plane sees a random sample of this many points (0 = all)
    inlier_t0: float = 0.02  # inlier band after the fit: t0 + t2 z^2, m
    inlier_t2: float = 0.004  # m per m^2 of depth
    min_plane_share: float = 0.01  # stop when a plane holds fewer grid points (share of valid)
    min_remaining_share: float = 0.03  # stop when fewer valid grid points remain (share)
    max_planes: int = 12  # at most this many RANSAC planes per frame
    merge_angle_deg: float = 5.0  # coplanar merge: angle between normals, degrees
    merge_offset: float = 0.05  # coplanar merge: difference of plane offsets, m
    components: bool = True  # keep only large connected components of each plane
    min_component_share: float = 0.002  # share of the grid a kept component must cover
    up_angle_deg: float = 20.0  # ground: normal within this of the camera's up (-y), degrees
    min_ground_share: float = 0.02  # ground support, share of the grid
    vertical_angle_deg: float = 15.0  # walls: normal within this of horizontal, degrees
    min_wall_share: float = 0.02  # wall support, share of the grid
    min_wall_width: float = 0.5  # wall horizontal extent (5-95 percentile), m
    max_behind_share: float | None = 0.2  # walls: most points seen through the plane (None = off)
    behind_margin: float = 0.05  # labels/plane: intersections beyond depth - margin, m
    wall_extent_margin: float | None = 0.5  # labels/plane: wall extent bound, m (None = inf)
    seed: int = 0  # Open3D random seed

    def with_overrides(self, items: list[str]) -> BaselineParams:
        """A copy with ``key=value`` overrides (values parsed as JSON; 'none' = None)."""
        known = {f.name for f in fields(self)}
        changes: dict[str, Any] = {}
        for item in items:
            key, sep, raw = item.partition("=")
            if not sep or key not in known:
                raise SystemExit(f"--set {item!r}: expected key=value with key in {sorted(known)}")
            changes[key] = None if raw.lower() in ("none", "null") else json.loads(raw.lower())
        return replace(self, **changes)


@dataclass(slots=True)
class Plane:
    """A fitted plane n . p + d = 0 (camera frame) and its inliers on the working grid."""

    normal: np.ndarray  # (3,) unit
    offset: float  # d
    mask: np.ndarray  # (h, w) bool inliers on the working grid
    kind: int = CLUTTER  # GROUND, CLUTTER or WALL_BASE + k
    extent: tuple[float, float] = (-math.inf, math.inf)  # walls: along the horizontal axis
    axis: np.ndarray = field(default_factory=lambda: np.zeros(3))  # walls: horizontal axis

    @property
    def support(self) -> int:
        return int(np.count_nonzero(self.mask))


def _band(z: np.ndarray, p: BaselineParams) -> np.ndarray:
    """Depth-dependent inlier band t0 + t2 z^2 (metres)."""
    return p.inlier_t0 + p.inlier_t2 * z * z


def _fit(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares plane (unit normal, offset) through (N, 3) points."""
    c = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - c, full_matrices=False)
    n = vt[2].astype(np.float64)
    return n, -float(n @ c)


def _orient_up(n: np.ndarray, d: float, up: np.ndarray) -> tuple[np.ndarray, float]:
    """Flip (n, d) so that n points along ``up`` (horizontal planes) or towards the camera."""
    if abs(float(n @ up)) > 0.5:
        s = 1.0 if float(n @ up) >= 0 else -1.0
    else:
        s = 1.0 if d >= 0 else -1.0  # camera (origin) on the positive side
    return n * s, d * s


def extract_planes(pts: np.ndarray, valid: np.ndarray, p: BaselineParams) -> list[Plane]:
    """Sequential Open3D RANSAC on the valid working-grid points (steps 2-3)."""
    import open3d as o3d

    o3d.utility.random.seed(p.seed)
    rng = np.random.default_rng(p.seed)
    flat = pts.reshape(-1, 3).astype(np.float64)
    z = flat[:, 2]
    band = _band(z, p)
    remaining = valid.ravel().copy()
    n_valid = int(remaining.sum())
    up_cam = np.array([0.0, -1.0, 0.0])
    planes: list[Plane] = []
    while len(planes) < p.max_planes:
        idx = np.flatnonzero(remaining)
        if idx.size < max(p.ransac_n, p.min_remaining_share * n_valid):
            break
        sample = idx
        if 0 < p.ransac_sample < idx.size:
            sample = rng.choice(idx, p.ransac_sample, replace=False)
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(flat[sample]))
        model, inl = cloud.segment_plane(p.ransac_threshold, p.ransac_n, p.iterations)
        if len(inl) < p.ransac_n:
            break
        n = np.asarray(model[:3], dtype=np.float64)
        scale = float(np.linalg.norm(n))
        n, d = n / scale, float(model[3]) / scale
        for _ in range(2):  # re-collect with the depth-dependent band, refit
            sel = idx[np.abs(flat[idx] @ n + d) < band[idx]]
            if sel.size < p.ransac_n:
                break
            n, d = _fit(flat[sel])
        sel = idx[np.abs(flat[idx] @ n + d) < band[idx]]
        if sel.size < max(p.ransac_n, p.min_plane_share * n_valid):
            break
        remaining[sel] = False
        mask = np.zeros(flat.shape[0], bool)
        mask[sel] = True
        n, d = _orient_up(n, d, up_cam)
        planes.append(Plane(n, d, mask.reshape(valid.shape)))
    return _reassign(_merge(planes, flat, p, up_cam), flat, band)


def _reassign(planes: list[Plane], flat: np.ndarray, band: np.ndarray) -> list[Plane]:
    """Give each inlier to the nearest plane (where bands overlap, e.g. along a crease)."""
    if len(planes) < 2:
        return planes
    shape = planes[0].mask.shape
    owner = np.full(flat.shape[0], -1)
    for k, pl in enumerate(planes):
        owner[pl.mask.ravel()] = k
    idx = np.flatnonzero(owner >= 0)
    normals = np.stack([pl.normal for pl in planes])
    offsets = np.array([pl.offset for pl in planes])
    dist = np.abs(flat[idx] @ normals.T + offsets)
    dist[dist >= band[idx, None]] = np.inf
    dist[np.arange(idx.size), owner[idx]] = np.minimum(dist[np.arange(idx.size), owner[idx]], 1e9)
    owner[idx] = np.argmin(dist, axis=1)
    for k, pl in enumerate(planes):
        pl.mask = (owner == k).reshape(shape)
    return planes


def _merge(planes: list[Plane], flat: np.ndarray, p: BaselineParams, up: np.ndarray) -> list[Plane]:
    """Merge coplanar planes: normals within merge_angle_deg and offsets within merge_offset."""
    cos_tol = math.cos(math.radians(p.merge_angle_deg))
    out = list(planes)
    merged = True
    while merged:
        merged = False
        for i in range(len(out)):
            for j in range(i + 1, len(out)):
                a, b = out[i], out[j]
                if (
                    float(a.normal @ b.normal) >= cos_tol
                    and abs(a.offset - b.offset) <= p.merge_offset
                ):
                    mask = a.mask | b.mask
                    n, d = _fit(flat[mask.ravel()])
                    n, d = _orient_up(n, d, up)
                    out[i] = Plane(n, d, mask)
                    del out[j]
                    merged = True
                    break
            if merged:
                break
    return out


_CLOSE = np.ones((3, 3), np.uint8)


def _large_components(mask: np.ndarray, min_size: int) -> np.ndarray:
    """The union of the 8-connected components of ``mask`` (after a 3x3 closing) >= min_size."""
    closed = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_CLOSE, _CLOSE)
    count, lab, stats, _ = cv2.connectedComponentsWithStats(closed, connectivity=8)
    keep = np.zeros(count, bool)
    keep[1:] = stats[1:, cv2.CC_STAT_AREA] >= min_size
    return keep[lab] & mask


def _behind_share(
    pl: Plane,
    flat: np.ndarray,
    valid: np.ndarray,
    up: np.ndarray,
    ground: Plane | None,
    extent: tuple[float, float],
    p: BaselineParams,
) -> float:
    """Share of the points whose ray crosses the plane's observed patch that lie behind it.

    The patch is the plane within its inliers' 5-95 percentile extent, horizontally along
    ``pl.axis`` and vertically (height above the ground, or along ``up`` without one). A
    wall has (almost) nothing behind it; a cabinet face or chair back in front of a wall has
    the wall behind it.
    """
    pts = flat[valid]
    z = pts[:, 2]
    rays = pts / z[:, None]
    denom = rays @ pl.normal
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -pl.offset / denom  # depth of the ray's crossing with the plane
    x = rays * t[:, None]
    h = x @ up + (ground.offset if ground is not None else 0.0)
    hin = flat[pl.mask.ravel()] @ up + (ground.offset if ground is not None else 0.0)
    h_lo, h_hi = np.percentile(hin, [5.0, 95.0])
    along = x @ pl.axis
    crosses = (
        np.isfinite(t)
        & (t > 0)
        & (along >= extent[0])
        & (along <= extent[1])
        & (h >= h_lo)
        & (h <= h_hi)
    )
    behind = crosses & (z > t + _band(t, p))
    return float(np.count_nonzero(behind)) / max(1, pl.support + int(np.count_nonzero(behind)))


def classify(planes: list[Plane], flat: np.ndarray, p: BaselineParams) -> list[Plane]:
    """Steps 4-5: keep large components, pick the ground and the walls; return structure."""
    if not planes:
        return []
    valid = flat[:, 2] > 0
    grid = planes[0].mask.size
    if p.components:
        min_size = max(1, int(p.min_component_share * grid))
        for pl in planes:
            pl.mask = _large_components(pl.mask, min_size)
    up = np.array([0.0, -1.0, 0.0])
    cos_up = math.cos(math.radians(p.up_angle_deg))
    ground: Plane | None = None
    for pl in planes:
        if (
            float(pl.normal @ up) >= cos_up
            and pl.offset > 0
            and pl.support >= p.min_ground_share * grid
        ):
            if ground is None or pl.offset > ground.offset:  # offset = camera height
                ground = pl
    structure: list[Plane] = []
    if ground is not None:
        ground.kind = GROUND
        up = ground.normal
        structure.append(ground)
    sin_vert = math.sin(math.radians(p.vertical_angle_deg))
    walls: list[Plane] = []
    for pl in planes:
        if pl is ground or abs(float(pl.normal @ up)) > sin_vert:
            continue
        if pl.support < p.min_wall_share * grid:
            continue
        axis = np.cross(up, pl.normal)
        axis /= np.linalg.norm(axis)
        s = flat[pl.mask.ravel()] @ axis
        lo, hi = np.percentile(s, [5.0, 95.0])
        if hi - lo < p.min_wall_width:
            continue
        pl.axis = axis
        pl.extent = (float(s.min()), float(s.max()))
        if p.max_behind_share is not None:
            if _behind_share(pl, flat, valid, up, ground, (lo, hi), p) > p.max_behind_share:
                continue
        walls.append(pl)
    walls.sort(key=lambda w: -w.support)
    for k, w in enumerate(walls):
        w.kind = WALL_BASE + k
    return structure + walls


def _grid_neighbours(
    labels_grid: np.ndarray, shape: tuple[int, int], stride: int
) -> list[np.ndarray]:
    """The grid labels at the (up to 4) grid points surrounding each full-resolution pixel."""
    h, w = shape
    gh, gw = labels_grid.shape
    r = np.arange(h)
    c = np.arange(w)
    r0, r1 = np.minimum(r // stride, gh - 1), np.minimum(-(-r // stride), gh - 1)
    c0, c1 = np.minimum(c // stride, gw - 1), np.minimum(-(-c // stride), gw - 1)
    return [labels_grid[np.ix_(rr, cc)] for rr in (r0, r1) for cc in (c0, c1)]


def label_frame(
    depth: np.ndarray, camera: CameraIntrinsics, p: BaselineParams
) -> tuple[np.ndarray, np.ndarray]:
    """(labels/plane, labels/scene) uint16 images of one frame, interpreted on its own."""
    s = p.stride
    h, w = depth.shape
    rx, ry = cached_pixel_rays(camera, 1)
    zg = depth[::s, ::s]
    validg = zg > 0
    pts = np.stack([rx[::s, ::s] * zg, ry[::s, ::s] * zg, zg], axis=-1)
    planes = extract_planes(pts, validg, p)
    structure = classify(planes, pts.reshape(-1, 3).astype(np.float64), p)
    scene = np.where(depth > 0, CLUTTER, UNLABELLED).astype(np.uint16)
    plane = scene.copy()
    if not structure:
        plane[depth > 0] = UNLABELLED
        return plane, scene
    grid_lab = np.zeros(zg.shape, np.uint16)
    for pl in structure:
        grid_lab[pl.mask] = pl.kind
    neighbours = _grid_neighbours(grid_lab, (h, w), s)
    # full resolution: nearest structural plane within the band
    valid = depth > 0
    z = depth[valid].astype(np.float64)
    X = np.stack([rx[valid] * z, ry[valid] * z, z], axis=1)
    normals = np.stack([pl.normal for pl in structure])
    offsets = np.array([pl.offset for pl in structure])
    kinds_all = np.array([pl.kind for pl in structure], np.uint16)
    # a plane may take a pixel within its band if it holds one of the surrounding grid points
    covered = np.zeros((z.size, kinds_all.size), bool)
    for nb in neighbours:
        covered |= nb[valid][:, None] == kinds_all[None, :]
    dist = np.abs(X @ normals.T + offsets)
    dist[~covered | (dist >= _band(z, p)[:, None])] = np.inf
    best = np.argmin(dist, axis=1)
    ok = np.isfinite(dist[np.arange(best.size), best])
    lab = np.where(ok, kinds_all[best], CLUTTER).astype(np.uint16)
    scene[valid] = lab
    plane[valid] = lab
    # labels/plane: structure behind clutter, along the pixel's ray
    cl = lab == CLUTTER
    if cl.any():
        rays = np.stack([rx[valid][cl], ry[valid][cl], np.ones(int(cl.sum()))], axis=1)
        zc = z[cl]
        denom = rays @ normals.T  # (M, K)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -offsets / denom  # depth (z) of the intersection
        hit = np.isfinite(t) & (t > zc[:, None] - p.behind_margin) & (t > 0)
        if p.wall_extent_margin is not None:
            for k, pl in enumerate(structure):
                if pl.kind < WALL_BASE:
                    continue
                along = (rays @ pl.axis) * t[:, k]
                lo, hi = pl.extent
                m = p.wall_extent_margin
                hit[:, k] &= (along >= lo - m) & (along <= hi + m)
        t = np.where(hit, t, np.inf)
        first = np.argmin(t, axis=1)
        met = np.isfinite(t[np.arange(first.size), first])
        behind = np.where(met, kinds_all[first], 0)
        if structure[0].kind == GROUND:  # nothing met: the ground if the ray points down
            behind[~met & (denom[:, 0] < 0)] = GROUND
        sub = plane[valid]
        sub[cl] = behind.astype(np.uint16)
        plane[valid] = sub
    return plane, scene


def pin_one_core() -> int | None:
    """Pin the process to one CPU (before Open3D starts its worker thread); the CPU or None.

    Open3D's segment_plane runs a second thread even with OMP_NUM_THREADS=1; pinning makes
    the per-frame figures one-core figures, as the project quotes them.
    """
    if not hasattr(os, "sched_setaffinity"):
        return None
    cpu = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpu})
    return cpu


@dataclass(slots=True)
class RunResult:
    """Scores and per-frame timings of one sequence."""

    metrics: Metrics
    wall_ms: list[float]  # wall-clock per labelled frame (label_frame only, no I/O)
    cpu_ms: list[float]  # process CPU time per labelled frame (all threads)

    @property
    def median_ms(self) -> float:
        return float(np.median(self.wall_ms)) if self.wall_ms else math.nan

    @property
    def median_cpu_ms(self) -> float:
        return float(np.median(self.cpu_ms)) if self.cpu_ms else math.nan


def run_sequence(
    seq_dir: str | Path,
    out_dir: str | Path,
    params: BaselineParams | None = None,
    label_every: int = 10,
    name: str | None = None,
) -> RunResult:
    """Label frames i % label_every == 0 of ``seq_dir`` into ``out_dir``; score if gt/ exists."""
    p = params or BaselineParams()
    seq_path = Path(seq_dir)
    out = Path(out_dir)
    seq = open_sequence(seq_path)
    wall_ms: list[float] = []
    cpu_ms: list[float] = []
    for frame in seq.frames(range(0, len(seq), label_every)):
        t0, c0 = time.perf_counter(), time.process_time()
        plane, scene = label_frame(frame.depth, frame.camera, p)
        wall_ms.append(1e3 * (time.perf_counter() - t0))
        cpu_ms.append(1e3 * (time.process_time() - c0))
        write_label_png(out / "labels" / "plane" / f"{frame.stem}.png", plane)
        write_label_png(out / "labels" / "scene" / f"{frame.stem}.png", scene)
    gt = seq_path / "gt"
    if gt.is_dir():
        metrics = score_sequence(sequence_stems(seq_path), gt, out, label_every, name=name)
        write_metrics(out / "metrics.json", metrics)
    else:
        metrics = Metrics(frames=())
    return RunResult(metrics, wall_ms, cpu_ms)


def add_params_arguments(ap: argparse.ArgumentParser) -> None:
    """The --set and --all-cores options shared by the baseline scripts."""
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a BaselineParams field (repeatable)",
    )
    ap.add_argument("--all-cores", action="store_true", help="do not pin to one CPU")


def params_from_arguments(args: argparse.Namespace) -> BaselineParams:
    """BaselineParams from --set; pins the process to one CPU unless --all-cores."""
    params = BaselineParams().with_overrides(args.set)
    if not args.all_cores:
        pin_one_core()
    return params


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("seq", type=Path, help="TUM-layout sequence folder")
    ap.add_argument("out", type=Path, help="output folder (labels/, metrics.json)")
    ap.add_argument("--label-every", type=int, default=10, metavar="N")
    add_params_arguments(ap)
    args = ap.parse_args(argv)
    p = params_from_arguments(args)
    res = run_sequence(args.seq, args.out, p, args.label_every)
    m = res.metrics
    print(json.dumps(asdict(p)))
    print(
        f"plane {m.plane_accuracy:.4f}  scene {m.scene_accuracy:.4f}  frames {m.frames_scored}  "
        f"median {res.median_ms:.1f} ms/frame (CPU {res.median_cpu_ms:.1f})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Speed and quality of J-linkage vs sequential RANSAC on generated ground-plane map cells.

Run:  /work/venv/bin/python benchmarks/bench_jlinkage.py [--scenes 20] [--repeats 15]
      /work/venv/bin/python benchmarks/bench_jlinkage.py --startup   (numba compile / cache)

Times: per scene the median of ``--repeats`` calls after warm-up (wall clock and thread CPU,
the latter steadier on a shared machine), then the median over the level's scenes. One
core: numba and BLAS single-threaded.

Scenes: a camera at the origin looking along +x (57 deg field of view, 0.8 m above the
ground, 320 columns: the working grid of a 640x480 camera at stride 2) in a room of 1-3
walls (0.5-4.5 m away, sometimes with a doorway), boxes (0.3-0.8 m faces, tops visible),
clutter blobs and scattered stray cells. Each column is ray-cast to the nearest surface; its
pixels become points with RGB-D depth noise (sigma = 1.2 mm + 1.9e-3 (r - 0.4)^2 along the
ray), binned into 3 cm map cells weighted by point count, cells with < 3 points dropped (the
pipeline's min_cell_points). Truth: every visible run of a wall or box face >= 0.4 m long.

Quality: a segment matches a truth piece when their angles differ by < 5 deg, the
segment's midpoint is < 0.1 m from the truth line and projects inside the piece (+-0.1 m).
found = truth pieces matched, missed = the others, spurious = segments matching nothing
(truth pieces of 0.2-0.4 m are optional: neither missed nor spurious). Errors are over
matched pairs: angle (deg) and offset (|distance of the truth line to the segment midpoint|).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import math  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from psmscene.config import FeatureConfig  # noqa: E402
from psmscene.features.jlinkage import JLinkageParams, fit_line_segments  # noqa: E402
from psmscene.features.line_ransac import (  # noqa: E402
    RansacLineParams,
    fit_line_segments_ransac,
)

CELL = 0.03
CAM_HEIGHT = 0.8
HFOV = math.radians(57.0)
VFOV = math.radians(43.0)
COLUMNS = 320
FY = 525.0 / 2.0  # working-grid focal length, px
MIN_CELL_POINTS = 3
MAX_HEIGHT = 2.2
MIN_HEIGHT = 0.05


@dataclass
class Surface:
    p0: np.ndarray
    p1: np.ndarray
    height: float
    kind: str  # "wall" | "box" (a vertical face)
    solid: int = -1  # faces of one box share an id: the box's top hides its far faces


@dataclass
class TruthPiece:
    alpha: float
    d: float
    t0: float
    t1: float
    kind: str

    @property
    def length(self) -> float:
        return self.t1 - self.t0


def _line_of(p0: np.ndarray, p1: np.ndarray) -> tuple[float, float]:
    dx, dy = p1 - p0
    alpha = math.atan2(dx, -dy)
    d = p0[0] * math.cos(alpha) + p0[1] * math.sin(alpha)
    if alpha > math.pi / 2:
        alpha, d = alpha - math.pi, -d
    elif alpha <= -math.pi / 2:
        alpha, d = alpha + math.pi, -d
    return alpha, d


def _rot(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def make_scene(
    level: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, list[TruthPiece]]:
    """Map cells (centres, weights) and truth pieces of one random scene; level 0..3."""
    n_walls = (1, 2, 3, 3)[level]
    n_boxes = (1, 2, 3, 4)[level]
    n_blobs = (0, 1, 4, 8)[level]
    n_scatter = (10, 30, 80, 200)[level]
    theta = rng.uniform(-0.5, 0.5)
    rot = _rot(theta)
    back = rng.uniform(1.8, 3.0) if level == 0 else rng.uniform(2.0, 4.5)
    left = rng.uniform(0.6, 2.0) if level >= 2 else rng.uniform(1.5, 2.5)
    right = rng.uniform(0.6, 2.5)
    corners = {
        "bl": np.array([back, left]),
        "br": np.array([back, -right]),
        "fl": np.array([-1.0, left]),
        "fr": np.array([-1.0, -right]),
    }
    walls = [("bl", "br"), ("fl", "bl"), ("br", "fr")][:n_walls]
    surfaces: list[Surface] = []
    for a, b in walls:
        p0, p1 = rot @ corners[a], rot @ corners[b]
        length = float(np.linalg.norm(p1 - p0))
        if rng.random() < 0.3 and length > 2.5:  # a doorway
            u = (p1 - p0) / length
            s0 = rng.uniform(0.5, length - 1.4)
            surfaces.append(Surface(p0, p0 + s0 * u, MAX_HEIGHT + 1, "wall"))
            surfaces.append(Surface(p0 + (s0 + 0.9) * u, p1, MAX_HEIGHT + 1, "wall"))
        else:
            surfaces.append(Surface(p0, p1, MAX_HEIGHT + 1, "wall"))
    boxes: list[tuple[np.ndarray, float]] = []
    top_points: list[np.ndarray] = []
    for _ in range(n_boxes):
        for _attempt in range(20):
            r = rng.uniform(0.8, min(back - 0.6, 3.0))
            bearing = rng.uniform(-0.4 * HFOV, 0.4 * HFOV)
            centre = r * np.array([math.cos(bearing), math.sin(bearing)])
            half = rng.uniform(0.15, 0.3 if level <= 1 else 0.4, size=2)
            local = rot.T @ centre
            if (
                all(np.linalg.norm(centre - c) > 1.2 for c, _ in boxes)
                and -right + 0.6 < local[1] < left - 0.6
                and local[0] < back - 0.6
            ):
                break
        else:
            continue  # no room for another box
        corners_b = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half
        corners_b = corners_b @ _rot(rng.uniform(0, math.pi)).T + centre
        h = rng.uniform(0.3, 0.9) if level else rng.uniform(0.85, 1.1)  # level 0: no top
        boxes.append((centre, h))
        for k in range(4):
            surfaces.append(
                Surface(corners_b[k], corners_b[(k + 1) % 4], h, "box", solid=len(boxes))
            )
        # the top face: visible when lower than the camera
        if h < CAM_HEIGHT:
            m = 80
            uv = rng.random((m * m, 2))
            top = (
                corners_b[0]
                + uv[:, :1] * (corners_b[1] - corners_b[0])
                + uv[:, 1:] * (corners_b[3] - corners_b[0])
            )
            rng_top = np.linalg.norm(top, axis=1)
            # pixels per m^2 of a horizontal surface: (f / r)^2 * sin(grazing angle)
            density = (FY / rng_top) ** 2 * (CAM_HEIGHT - h) / rng_top
            area = 4 * half[0] * half[1]
            keep = rng.random(top.shape[0]) < np.minimum(1.0, density * area / (m * m))
            top_points.append(top[keep])
    return _render(surfaces, top_points, n_blobs, n_scatter, rng)


def _render(
    faces: list[Surface],
    top_points: list[np.ndarray],
    n_blobs: int,
    n_scatter: int,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, list[TruthPiece]]:
    bearings = np.linspace(-HFOV / 2, HFOV / 2, COLUMNS)
    dirs = np.stack([np.cos(bearings), np.sin(bearings)], axis=1)
    ranges = np.full((len(faces), COLUMNS), np.inf)
    for k, f in enumerate(faces):
        e = f.p1 - f.p0
        # solve r * dir = p0 + s * e
        den = dirs[:, 0] * (-e[1]) - dirs[:, 1] * (-e[0])
        with np.errstate(divide="ignore", invalid="ignore"):
            r = (f.p0[0] * (-e[1]) - f.p0[1] * (-e[0])) / den
            s = (dirs[:, 0] * f.p0[1] - dirs[:, 1] * f.p0[0]) / den
        ok = (np.abs(den) > 1e-12) & (r > 0.3) & (s >= 0) & (s <= 1)
        ranges[k, ok] = r[ok]
    pts: list[np.ndarray] = []
    seen = np.zeros((len(faces), COLUMNS), dtype=bool)  # >= 5 pixels of face k in column c
    tan_v = math.tan(VFOV / 2)
    for c in range(COLUMNS):
        block = -tan_v  # tan of the elevation below which nearer surfaces hide everything
        for k in np.argsort(ranges[:, c]):
            r = ranges[k, c]
            if not np.isfinite(r) or block >= tan_v:
                break
            f = faces[k]
            lo = max(block, (MIN_HEIGHT - CAM_HEIGHT) / r)
            hi = min(tan_v, (min(f.height, MAX_HEIGHT) - CAM_HEIGHT) / r)
            # a solid hides what is behind it up to its top edge, near or far side
            same = [j for j, g in enumerate(faces) if f.solid >= 0 and g.solid == f.solid]
            far = [ranges[j, c] for j in same if np.isfinite(ranges[j, c])] or [r]
            block = max(block, *((f.height - CAM_HEIGHT) / q for q in far))
            rows = np.arange(math.ceil(FY * lo), math.floor(FY * hi) + 1)
            if rows.size < 5:
                continue
            seen[k, c] = True
            sigma = 0.0012 + 0.0019 * (r - 0.4) ** 2
            rr = r + sigma * rng.standard_normal(rows.size)
            pts.append(rr[:, None] * dirs[c])
    pts.extend(top_points)
    for _ in range(n_blobs):
        r = rng.uniform(0.8, 3.5)
        b = rng.uniform(-0.45 * HFOV, 0.45 * HFOV)
        centre = r * np.array([math.cos(b), math.sin(b)])
        rad = rng.uniform(0.08, 0.25)
        m = int(rng.uniform(200, 1200))
        ang = rng.uniform(0, 2 * math.pi, m)
        rad_s = rad * np.sqrt(rng.random(m))
        pts.append(centre + rad_s[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1))
    all_pts = np.concatenate(pts) if pts else np.zeros((0, 2))
    cells, counts = np.unique(np.floor(all_pts / CELL).astype(np.int64), axis=0, return_counts=True)
    keep = counts >= MIN_CELL_POINTS
    centres = (cells[keep] + 0.5) * CELL
    weights = counts[keep].astype(np.float64)
    # stray cells: flying pixels and small things, a few points each
    r = rng.uniform(0.5, 4.5, n_scatter)
    b = rng.uniform(-HFOV / 2, HFOV / 2, n_scatter)
    stray = (np.floor(np.stack([r * np.cos(b), r * np.sin(b)], 1) / CELL) + 0.5) * CELL
    centres = np.concatenate([centres, stray])
    weights = np.concatenate([weights, rng.integers(3, 7, n_scatter).astype(np.float64)])
    _, first = np.unique(np.floor(centres / CELL).astype(np.int64), axis=0, return_index=True)
    centres, weights = centres[np.sort(first)], weights[np.sort(first)]
    # truth pieces: runs of consecutive columns in which a face is seen
    truth: list[TruthPiece] = []
    for k, f in enumerate(faces):
        alpha, d = _line_of(f.p0, f.p1)
        u = np.array([-math.sin(alpha), math.cos(alpha)])
        cols = np.flatnonzero(seen[k])
        if cols.size == 0:
            continue
        runs = np.split(cols, np.flatnonzero(np.diff(cols) > 1) + 1)
        for run in runs:
            p_a, p_b = ranges[k, run[0]] * dirs[run[0]], ranges[k, run[-1]] * dirs[run[-1]]
            t0, t1 = sorted((float(p_a @ u), float(p_b @ u)))
            truth.append(TruthPiece(alpha, d, t0, t1, f.kind))
    return centres, weights, truth


def score(segments: list, truth: list[TruthPiece]) -> dict[str, float]:
    """found / missed / spurious counts and matched angle / offset errors (module doc)."""
    expected = [p for p in truth if p.length >= 0.4]
    optional = [p for p in truth if 0.2 <= p.length < 0.4]
    matched_truth: set[int] = set()
    spurious = 0
    ang_err: list[float] = []
    off_err: list[float] = []

    def match(seg, piece: TruthPiece) -> tuple[float, float] | None:
        da = abs(math.remainder(seg.alpha - piece.alpha, math.pi))
        mid = 0.5 * (seg.start + seg.end)
        off = abs(mid[0] * math.cos(piece.alpha) + mid[1] * math.sin(piece.alpha) - piece.d)
        t = -mid[0] * math.sin(piece.alpha) + mid[1] * math.cos(piece.alpha)
        if da < math.radians(5) and off < 0.1 and piece.t0 - 0.1 <= t <= piece.t1 + 0.1:
            return da, off
        return None

    for seg in segments:
        hit = False
        for i, piece in enumerate(expected):
            m = match(seg, piece)
            if m is not None:
                hit = True
                if i not in matched_truth:
                    ang_err.append(math.degrees(m[0]))
                    off_err.append(m[1])
                matched_truth.add(i)
        if not hit and not any(match(seg, p) is not None for p in optional):
            spurious += 1
    return {
        "expected": len(expected),
        "found": len(matched_truth),
        "missed": len(expected) - len(matched_truth),
        "spurious": spurious,
        "ang": ang_err,
        "off": off_err,
    }


def _median_ms(fn, repeats: int) -> tuple[float, float]:
    """Median wall-clock and thread-CPU milliseconds of ``repeats`` calls."""
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.thread_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
    return 1e3 * float(np.median(wall)), 1e3 * float(np.median(cpu))


def run(n_scenes: int, repeats: int) -> None:
    jp = JLinkageParams.from_config(FeatureConfig())
    rp = RansacLineParams.from_config(FeatureConfig())
    origin = np.zeros(2)
    warm_pts, warm_w, _ = make_scene(1, np.random.default_rng(123))
    t0 = time.perf_counter()
    fit_line_segments(warm_pts, warm_w, jp, np.random.default_rng(0), origin=origin)
    fit_line_segments_ransac(warm_pts, warm_w, rp, np.random.default_rng(0), origin=origin)
    print(f"warm-up (compile or cache load) {1e3 * (time.perf_counter() - t0):.0f} ms")
    header = (
        f"{'level':>5} {'cells':>6} {'method':>8} {'wall ms':>8} {'cpu ms':>7} {'exp':>4} "
        f"{'found':>5} {'miss':>4} {'spur':>4} {'ang deg':>8} {'off cm':>7}"
    )
    print(header)
    for level in range(4):
        rng = np.random.default_rng(1000 + level)
        scenes = [make_scene(level, rng) for _ in range(n_scenes)]
        cells = int(np.median([s[0].shape[0] for s in scenes]))
        for name, fn, params in (
            ("jlinkage", fit_line_segments, jp),
            ("ransac", fit_line_segments_ransac, rp),
        ):
            times, stats = [], []
            for k, (pts, w, truth) in enumerate(scenes):

                def call(fn=fn, params=params, pts=pts, w=w, k=k):  # type: ignore[no-untyped-def]
                    return fn(pts, w, params, np.random.default_rng(k), origin=origin)

                times.append(_median_ms(call, repeats))
                fit = call()
                stats.append(score(fit.segments, truth))
            ang = np.concatenate([s["ang"] for s in stats] + [[]])
            off = np.concatenate([s["off"] for s in stats] + [[]])
            wall_ms = np.median([t[0] for t in times])
            cpu_ms = np.median([t[1] for t in times])
            print(
                f"{level:>5} {cells:>6} {name:>8} {wall_ms:>8.2f} {cpu_ms:>7.2f} "
                f"{sum(s['expected'] for s in stats):>4} {sum(s['found'] for s in stats):>5} "
                f"{sum(s['missed'] for s in stats):>4} {sum(s['spurious'] for s in stats):>4} "
                f"{np.median(ang) if ang.size else float('nan'):>8.2f} "
                f"{100 * np.median(off) if off.size else float('nan'):>7.2f}"
            )


STARTUP = """
import time, sys
t0 = time.perf_counter()
sys.path.insert(0, {src!r})
import numpy as np
from psmscene.config import FeatureConfig
from psmscene.features.jlinkage import JLinkageParams, fit_line_segments
from psmscene.features.line_ransac import RansacLineParams, fit_line_segments_ransac
t1 = time.perf_counter()
unit = FeatureConfig(min_line_weight=0.0)  # unit weights
rng = np.random.default_rng(0)
pts = rng.uniform(0, 2, (300, 2)); pts[:150, 1] = 1.0
fit_line_segments(pts, None, JLinkageParams.from_config(unit), rng)
t2 = time.perf_counter()
fit_line_segments_ransac(pts, None, RansacLineParams.from_config(unit), rng)
t3 = time.perf_counter()
print(f"import {{1e3*(t1-t0):.0f}} ms, first J-linkage call {{1e3*(t2-t1):.0f}} ms, "
      f"first RANSAC call {{1e3*(t3-t2):.0f}} ms (process CPU {{time.process_time():.1f}} s)")
"""


def startup() -> None:
    """Fresh processes: the first builds numba's on-disk cache, the second loads it."""
    import shutil

    cache = ROOT / "src" / "psmscene" / "features" / "__pycache__"
    for f in cache.glob("*.nb*"):
        f.unlink()
    code = STARTUP.format(src=str(ROOT / "src"))
    for label in ("cold (compiles, writes cache)", "warm (loads cache)", "warm again"):
        out = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        ).stdout.strip()
        print(f"{label:32s} {out}")
    del shutil


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=20, help="scenes per size level")
    ap.add_argument("--repeats", type=int, default=15, help="timed runs per scene")
    ap.add_argument("--startup", action="store_true", help="measure compile / cache times")
    args = ap.parse_args()
    if args.startup:
        startup()
    else:
        run(args.scenes, args.repeats)


if __name__ == "__main__":
    main()

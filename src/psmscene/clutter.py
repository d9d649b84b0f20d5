"""Clutter: the observations the MAP model does not explain, accumulated in the world frame
and clustered into 3-D regions (paper III: "we further cluster these unexplained
observations into a set of 3D regions based on their Euclidean distances").

Points are kept in a voxel grid (one averaged point per voxel), so memory is bounded by
the explored volume, not by the number of frames.
"""

from __future__ import annotations

import numpy as np

from psmscene.config import LikelihoodConfig, OutputConfig
from psmscene.features.unionfind import find_root
from psmscene.frames import ClutterRegion
from psmscene.jit import nb
from psmscene.psm.explain import points_explained_by_wall
from psmscene.psm.model import PSMHypothesis

_OFFSET = 1 << 20  # voxel index offset so packed keys are non-negative


#: cubes of side r * _CLIQUE_SIDE hold points all within r of each other (a little under
#: r / sqrt(3), so rounding cannot push a pair of one cube over r)
_CLIQUE_SIDE = 0.999 / 3**0.5
#: cubes whose index differs by at most this in each axis may hold points within r
_CLIQUE_REACH = 2


@nb.njit(cache=True)
def _cell_keys(pts: np.ndarray, side: float, margin: int) -> tuple[np.ndarray, int, int]:
    """Packed index of each point's cube of side ``side`` (``margin`` cells all round, so
    neighbours up to ``margin`` cells away never wrap) and the key strides of x and y."""
    n = pts.shape[0]
    cell = np.empty((n, 3), dtype=np.int64)
    lo = np.full(3, np.iinfo(np.int64).max, dtype=np.int64)
    hi = np.full(3, np.iinfo(np.int64).min, dtype=np.int64)
    for i in range(n):
        for k in range(3):
            c = np.int64(np.floor(pts[i, k] / side))
            cell[i, k] = c
            lo[k] = min(lo[k], c)
            hi[k] = max(hi[k], c)
    nz = hi[2] - lo[2] + 1 + 2 * margin
    ny = hi[1] - lo[1] + 1 + 2 * margin
    keys = np.empty(n, dtype=np.int64)
    for i in range(n):
        keys[i] = ((cell[i, 0] - lo[0] + margin) * ny + (cell[i, 1] - lo[1] + margin)) * nz + (
            cell[i, 2] - lo[2] + margin
        )
    return keys, ny * nz, nz


@nb.njit(cache=True)
def _cubes_touch(sp: np.ndarray, starts: np.ndarray, c: int, d: int, r2: float) -> bool:
    """Some point of cube ``c`` is at most sqrt(r2) from some point of cube ``d``."""
    for a in range(starts[c], starts[c + 1]):
        xa, ya, za = sp[a, 0], sp[a, 1], sp[a, 2]
        for b in range(starts[d], starts[d + 1]):
            dx = xa - sp[b, 0]
            dy = ya - sp[b, 1]
            dz = za - sp[b, 2]
            if dx * dx + dy * dy + dz * dz <= r2:
                return True
    return False


@nb.njit(cache=True)
def _components(pts: np.ndarray, r: float) -> np.ndarray:
    """Connected components of the graph joining points at most ``r`` apart (Euclidean):
    labels 0, 1, ... numbered in the order of each component's first point.

    Points are sorted into cubes of side ``r * _CLIQUE_SIDE``: the points of one cube are
    all within ``r`` of each other, so a cube is one node of the graph, and two cubes (up
    to ``_CLIQUE_REACH`` apart) are joined as soon as one pair of their points is within
    ``r``; cubes already in one component are not compared again."""
    n = pts.shape[0]
    labels = np.empty(n, dtype=np.int64)
    if n == 0:
        return labels
    reach = _CLIQUE_REACH
    keys, sx, sy = _cell_keys(pts, r * _CLIQUE_SIDE, reach)
    order = np.argsort(keys, kind="mergesort")
    sk = keys[order]
    sp = pts[order]
    # the runs of equal keys: cube c holds sorted positions starts[c] .. starts[c + 1] - 1
    starts_buf = np.empty(n + 1, dtype=np.int64)
    cube_of_sorted = np.empty(n, dtype=np.int64)
    m = 0
    for a in range(n):
        if a == 0 or sk[a] != sk[a - 1]:
            starts_buf[m] = a
            m += 1
        cube_of_sorted[a] = m - 1
    starts_buf[m] = n
    starts = starts_buf[: m + 1]
    cube_keys = sk[starts[:m]]
    parent = np.arange(m)  # over cubes
    r2 = r * r
    for c in range(m):
        key = cube_keys[c]
        for ox in range(-reach, reach + 1):
            for oy in range(-reach, reach + 1):
                for oz in range(-reach, reach + 1):
                    nkey = key + ox * sx + oy * sy + oz
                    if nkey <= key:
                        continue  # each pair of cubes once; a cube is joined already
                    d = np.searchsorted(cube_keys, nkey)
                    if d >= m or cube_keys[d] != nkey:
                        continue
                    rc = find_root(parent, c)
                    rd = find_root(parent, d)
                    if rc != rd and _cubes_touch(sp, starts, c, d, r2):
                        parent[rd] = rc
    label_of_root = np.full(m, -1, dtype=np.int64)
    cube_of = np.empty(n, dtype=np.int64)
    for a in range(n):
        cube_of[order[a]] = cube_of_sorted[a]
    count = 0
    for i in range(n):
        root = find_root(parent, cube_of[i])
        if label_of_root[root] < 0:
            label_of_root[root] = count
            count += 1
        labels[i] = label_of_root[root]
    return labels


class ClutterMap:
    """Voxel-grid accumulator of unexplained world points."""

    def __init__(self, voxel: float) -> None:
        self.voxel = voxel
        self._keys = np.zeros(0, dtype=np.int64)
        self._sums = np.zeros((0, 3), dtype=np.float64)
        self._counts = np.zeros(0, dtype=np.int64)
        self._pending: list[np.ndarray] = []
        self._pending_size = 0

    def _pack(self, points: np.ndarray) -> np.ndarray:
        idx = np.floor(points / self.voxel).astype(np.int64) + _OFFSET
        return (idx[:, 0] << 42) | (idx[:, 1] << 21) | idx[:, 2]

    def add(self, points: np.ndarray, max_points: int = 0) -> None:
        """Add (N, 3) world points; with ``max_points`` an even subsample of at most that many
        (a frame's points are far denser than the voxel grid)."""
        if len(points):
            if max_points and len(points) > max_points:
                points = points[:: -(-len(points) // max_points)]
            self._pending.append(np.asarray(points, dtype=np.float64))
            self._pending_size += len(points)
            if self._pending_size > 200_000:
                self._consolidate()

    def _consolidate(self) -> None:
        if not self._pending:
            return
        pts = np.concatenate(self._pending)
        self._pending, self._pending_size = [], 0
        keys = np.concatenate([self._keys, self._pack(pts)])
        sums = np.concatenate([self._sums, pts])
        counts = np.concatenate([self._counts, np.ones(len(pts), dtype=np.int64)])
        uniq, inv = np.unique(keys, return_inverse=True)
        # per coordinate, the sums in the order of the points (as np.add.at, but faster)
        new_sums = np.empty((len(uniq), 3))
        for k in range(3):
            new_sums[:, k] = np.bincount(inv, weights=sums[:, k], minlength=len(uniq))
        self._keys = uniq
        self._sums = new_sums
        self._counts = np.bincount(inv, weights=counts, minlength=len(uniq)).astype(np.int64)

    @property
    def voxel_count(self) -> int:
        self._consolidate()
        return int(self._keys.size)

    def points(self) -> np.ndarray:
        """(M, 3) one averaged point per occupied voxel."""
        self._consolidate()
        return (self._sums / self._counts[:, None]).astype(np.float32)

    def regions(
        self,
        model: PSMHypothesis,
        out_cfg: OutputConfig,
        lik_cfg: LikelihoodConfig,
        ground_tolerance: float,
    ) -> list[ClutterRegion]:
        """Cluster the voxels the final model does not explain into regions (largest first)."""
        pts = self.points()
        if pts.size == 0:
            return []
        keep = pts[:, 2] > ground_tolerance
        if model.walls and keep.any():
            wall_of = points_explained_by_wall(model, pts[:, :2].astype(np.float64), lik_cfg)
            keep &= wall_of < 0
        pts = pts[keep]
        if len(pts) == 0:
            return []
        labels = _components(pts.astype(np.float64), float(out_cfg.clutter_cluster_distance))
        sizes = np.bincount(labels)
        order = np.argsort(-sizes, kind="stable")
        regions: list[ClutterRegion] = []
        for lab in order:
            if sizes[lab] < out_cfg.clutter_min_points:
                break
            regions.append(ClutterRegion(len(regions), pts[labels == lab]))
        return regions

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


@nb.njit(cache=True)
def _shift(table: np.ndarray) -> np.uint64:
    """64 - log2 of the table's size: the shift of :func:`_slot`'s multiplicative hash."""
    bits = 0
    while (1 << bits) < table.shape[0]:
        bits += 1
    return np.uint64(64 - bits)


@nb.njit(cache=True)
def _slot(key: int, table: np.ndarray, shift: np.uint64) -> int:
    """The slot of ``key`` in the open-addressing ``table`` ((size, 2): key, voxel index or
    -1 when empty; size a power of 2): where it is, or the empty slot where it goes. The
    hash is the top bits of the key times 2^64 / golden ratio (every bit of the key counts)."""
    mask = table.shape[0] - 1
    h = np.int64((np.uint64(key) * np.uint64(0x9E3779B97F4A7C15)) >> shift)
    while table[h, 1] >= 0 and table[h, 0] != key:
        h = (h + 1) & mask
    return h


@nb.njit(cache=True)
def _accumulate(
    keys: np.ndarray,
    pts: np.ndarray,
    table: np.ndarray,
    vkeys: np.ndarray,
    sums: np.ndarray,
    counts: np.ndarray,
    m: int,
) -> int:
    """Add the points ``pts`` (voxel keys ``keys``) to the first ``m`` voxels (``vkeys``,
    ``sums``, ``counts``, found through ``table``), new voxels after them, in the order of
    the points: each voxel's sum is its points' float64 sum in their order, from 0.0.
    Returns the new number of voxels (the caller leaves room for every point)."""
    shift = _shift(table)
    for i in range(keys.size):
        k = keys[i]
        h = _slot(k, table, shift)
        v = table[h, 1]
        if v < 0:
            v = m
            m += 1
            table[h, 0] = k
            table[h, 1] = v
            vkeys[v] = k
            sums[v, 0] = 0.0
            sums[v, 1] = 0.0
            sums[v, 2] = 0.0
            counts[v] = 0
        sums[v, 0] += pts[i, 0]
        sums[v, 1] += pts[i, 1]
        sums[v, 2] += pts[i, 2]
        counts[v] += 1
    return m


@nb.njit(cache=True)
def _rehash(vkeys: np.ndarray, m: int, size: int) -> np.ndarray:
    """A table of ``size`` slots holding the first ``m`` voxels of ``vkeys``."""
    table = np.full((size, 2), -1, dtype=np.int64)
    shift = _shift(table)
    for v in range(m):
        h = _slot(vkeys[v], table, shift)
        table[h, 0] = vkeys[v]
        table[h, 1] = v
    return table


class ClutterMap:
    """Voxel-grid accumulator of unexplained world points: per voxel the sum and the number
    of its points, found by a hash table of the voxel keys as the points come in. The
    points of a voxel are summed in the order they were added, from 0.0 -- the sums (and
    so the averaged points) of ``np.unique`` over the keys and ``np.bincount`` of the
    coordinates, which this replaced (issue 13: that re-sorted every voxel each time)."""

    def __init__(self, voxel: float) -> None:
        self.voxel = voxel
        self._m = 0  # voxels so far: the first _m entries of _keys, _sums, _counts
        self._keys = np.zeros(0, dtype=np.int64)
        self._sums = np.zeros((0, 3), dtype=np.float64)
        self._counts = np.zeros(0, dtype=np.int64)
        self._table = np.full((16, 2), -1, dtype=np.int64)

    def _pack(self, points: np.ndarray) -> np.ndarray:
        idx = np.floor(points / self.voxel).astype(np.int64) + _OFFSET
        return (idx[:, 0] << 42) | (idx[:, 1] << 21) | idx[:, 2]

    def add(self, points: np.ndarray, max_points: int = 0) -> None:
        """Add (N, 3) world points; with ``max_points`` an even subsample of at most that many
        (a frame's points are far denser than the voxel grid)."""
        if not len(points):
            return
        if max_points and len(points) > max_points:
            points = points[:: -(-len(points) // max_points)]
        pts = np.ascontiguousarray(points, dtype=np.float64)
        need = self._m + len(pts)  # at most one new voxel per point
        if need > len(self._keys):
            cap = max(need, 2 * len(self._keys))
            self._keys = np.resize(self._keys, cap)
            self._sums = np.resize(self._sums, (cap, 3))
            self._counts = np.resize(self._counts, cap)
        if 2 * need > len(self._table):  # at most half full
            size = len(self._table)
            while 2 * need > size:
                size *= 2
            self._table = _rehash(self._keys, self._m, size)
        self._m = _accumulate(
            self._pack(pts), pts, self._table, self._keys, self._sums, self._counts, self._m
        )

    @property
    def voxel_count(self) -> int:
        return self._m

    def points(self) -> np.ndarray:
        """(M, 3) one averaged point per occupied voxel, in the order of the voxel keys."""
        m = self._m
        order = np.argsort(self._keys[:m])  # the keys are distinct: any sort gives this order
        return (self._sums[:m][order] / self._counts[:m][order][:, None]).astype(np.float32)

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

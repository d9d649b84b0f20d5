"""Euclidean clustering of an organised point cloud on its image grid (paper II-D).

The paper clusters the points that no vertical plane explains "based on their 3D Euclidean
distances". For an organised cloud (one point per pixel of a depth image) Euclidean
clustering amounts to connected components of the graph whose edges join *neighbouring
pixels* whose 3-D points are closer than a distance: two surfaces that touch in 3-D but
are far apart in the image are joined through the pixels between them, while a
depth discontinuity (an occlusion boundary) cuts the edge. This module computes those
components with a two-pass union-find over the grid (numba), O(pixels): about 0.2 ms for
a 320x240 working grid.

Differences from a k-d-tree Euclidean clustering of the unorganised cloud: points are only
linked through image neighbours, so one object seen in two pieces separated *in the image*
by a nearer object is two clusters; and the neighbour spacing grows with range (at
stride s a neighbour is ``s * z / f`` metres away on a fronto-parallel surface), so a
surface seen at grazing incidence far away can break into pieces. Both are what an
organised-cloud clustering (e.g. PCL's OrganizedConnectedComponentSegmentation) does.
"""

from __future__ import annotations

import numpy as np

from psmscene.features.unionfind import find_root
from psmscene.jit import nb

__all__ = ["cluster_grid", "full_resolution_count"]


@nb.njit(cache=True)
def _close(points: np.ndarray, r0: int, c0: int, r1: int, c1: int, d2: float) -> bool:
    dx = points[r0, c0, 0] - points[r1, c1, 0]
    dy = points[r0, c0, 1] - points[r1, c1, 1]
    dz = points[r0, c0, 2] - points[r1, c1, 2]
    return dx * dx + dy * dy + dz * dz <= d2


@nb.njit(cache=True)
def _link(parent: np.ndarray, cur: int, j: int) -> int:
    """Union of the set of root ``cur`` (or none: -1) with pixel j's set; the new root."""
    pj = parent[j]
    if pj == cur:  # the common case: j already points at the current root
        return cur
    rj = pj if parent[pj] == pj else find_root(parent, pj)
    if cur < 0 or rj == cur:
        return rj
    if rj < cur:  # the smaller index is the root: labels follow raster order
        parent[cur] = rj
        return rj
    parent[rj] = cur
    return cur


@nb.njit(cache=True)
def _components(
    points: np.ndarray, mask: np.ndarray, d2: float, eight: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Union-find in raster order. Each pixel points straight at the root of its earlier
    neighbours' set, and a root is always its set's smallest pixel index, so
    ``parent[i] <= i`` and one more raster pass resolves every pixel to its root."""
    h, w = mask.shape
    parent = np.empty(h * w, dtype=np.int64)
    for r in range(h):
        for c in range(w):
            if not mask[r, c]:
                continue
            i = r * w + c
            cur = -1
            if c > 0 and mask[r, c - 1] and _close(points, r, c, r, c - 1, d2):
                cur = _link(parent, cur, i - 1)
            if r > 0:
                if (
                    eight
                    and c > 0
                    and mask[r - 1, c - 1]
                    and _close(points, r, c, r - 1, c - 1, d2)
                ):
                    cur = _link(parent, cur, i - w - 1)
                if mask[r - 1, c] and _close(points, r, c, r - 1, c, d2):
                    cur = _link(parent, cur, i - w)
                if (
                    eight
                    and c + 1 < w
                    and mask[r - 1, c + 1]
                    and _close(points, r, c, r - 1, c + 1, d2)
                ):
                    cur = _link(parent, cur, i - w + 1)
            parent[i] = i if cur < 0 else cur
    labels = np.full((h, w), -1, dtype=np.int32)
    flat = labels.reshape(-1)
    sizes = np.zeros(h * w, dtype=np.int64)
    n = 0
    for r in range(h):
        for c in range(w):
            if not mask[r, c]:
                continue
            i = r * w + c
            root = parent[parent[i]]  # parent[i] <= i is already resolved
            parent[i] = root
            if root == i:
                flat[i] = n
                n += 1
            else:
                flat[i] = flat[root]
            sizes[flat[i]] += 1
    return labels, sizes[:n].copy()


def cluster_grid(
    points: np.ndarray, mask: np.ndarray, distance: float, connectivity: int = 8
) -> tuple[np.ndarray, np.ndarray]:
    """Euclidean clusters of the masked pixels of an organised cloud.

    Args:
        points: (h, w, 3) float32 points (any rigid frame: distances do not depend on it).
        mask: (h, w) bool, the pixels to cluster.
        distance: neighbouring pixels whose points are at most this far apart (metres) are
            in one cluster.
        connectivity: 4 or 8 image neighbours.

    Returns:
        ``labels`` (h, w) int32: cluster index, numbered in raster order of each cluster's
        first pixel, -1 outside the mask; ``sizes`` (K,) int64 pixels per cluster.
    """
    pts = np.asarray(points)
    m = np.asarray(mask, dtype=bool)
    if pts.ndim != 3 or pts.shape[2] != 3 or pts.shape[:2] != m.shape:
        raise ValueError(f"points must be (h, w, 3) matching mask {m.shape}, got {pts.shape}")
    if connectivity not in (4, 8):
        raise ValueError(f"connectivity must be 4 or 8, got {connectivity}")
    if not distance > 0:
        raise ValueError(f"distance must be positive, got {distance}")
    pts = np.ascontiguousarray(pts, dtype=np.float32)
    return _components(pts, np.ascontiguousarray(m), float(distance) ** 2, connectivity == 8)


def full_resolution_count(grid_points: np.ndarray | int, stride: int) -> np.ndarray | int:
    """Full-resolution pixels a cluster of ``grid_points`` working-grid points stands for.

    On a stride-s grid each point samples an s x s block of the image, so a cluster of n
    grid points covers about ``n * s**2`` pixels. The paper's "more than 100 points"
    (II-D) is counted at full resolution this way, independent of the working stride.
    """
    return grid_points * stride * stride

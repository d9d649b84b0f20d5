"""Clutter: the observations the MAP model does not explain, accumulated in the world frame
and clustered into 3-D regions (paper III: "we further cluster these unexplained
observations into a set of 3D regions based on their Euclidean distances").

Points are kept in a voxel grid (one averaged point per voxel), so memory is bounded by
the explored volume, not by the number of frames.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from psmscene.config import LikelihoodConfig, OutputConfig
from psmscene.frames import ClutterRegion
from psmscene.psm.explain import points_explained_by_wall
from psmscene.psm.model import PSMHypothesis

_OFFSET = 1 << 20  # voxel index offset so packed keys are non-negative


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
        new_sums = np.zeros((len(uniq), 3))
        np.add.at(new_sums, inv, sums)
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
        tree = cKDTree(pts)
        pairs = tree.query_pairs(out_cfg.clutter_cluster_distance, output_type="ndarray")
        n = len(pts)
        graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
        _, labels = connected_components(graph, directed=False)
        sizes = np.bincount(labels)
        order = np.argsort(-sizes, kind="stable")
        regions: list[ClutterRegion] = []
        for lab in order:
            if sizes[lab] < out_cfg.clutter_min_points:
                break
            regions.append(ClutterRegion(len(regions), pts[labels == lab]))
        return regions

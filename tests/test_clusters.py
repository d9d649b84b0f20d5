"""Tests of features.clusters: Euclidean clustering of an organised cloud on its grid."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from psmscene.features.clusters import cluster_grid, full_resolution_count


def _reference(points: np.ndarray, mask: np.ndarray, distance: float, eight: bool) -> np.ndarray:
    """Connected components of the explicit neighbour graph (scipy)."""
    h, w = mask.shape
    idx = np.arange(h * w).reshape(h, w)
    offsets = [(0, 1), (1, 0)] + ([(1, 1), (1, -1)] if eight else [])
    rows, cols = [], []
    for dr, dc in offsets:
        r0, r1 = max(0, -dr), h - max(0, dr)
        c0, c1 = max(0, -dc), w - max(0, dc)
        a = idx[r0:r1, c0:c1]
        b = idx[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
        pa = points.reshape(-1, 3)[a.ravel()]
        pb = points.reshape(-1, 3)[b.ravel()]
        ok = mask.ravel()[a.ravel()] & mask.ravel()[b.ravel()]
        ok &= np.sum((pa - pb) ** 2, axis=1) <= distance**2
        rows.append(a.ravel()[ok])
        cols.append(b.ravel()[ok])
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    g = coo_matrix((np.ones(r.size), (r, c)), shape=(h * w, h * w))
    _, lab = connected_components(g, directed=False)
    return lab.reshape(h, w)


def _same_partition(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> bool:
    pairs = set(zip(a[mask].tolist(), b[mask].tolist(), strict=True))
    return len(pairs) == len(set(a[mask].tolist())) == len(set(b[mask].tolist()))


@pytest.mark.parametrize("connectivity", [4, 8])
def test_matches_connected_components_of_the_neighbour_graph(connectivity: int) -> None:
    rng = np.random.default_rng(0)
    for _ in range(30):
        h, w = rng.integers(5, 40, size=2)
        # piecewise-smooth depth with random jumps, like an organised cloud
        z = 1.0 + 0.02 * np.cumsum(rng.normal(size=(h, w)), axis=1)
        z += (rng.random((h, w)) < 0.1) * rng.uniform(0.1, 0.5, size=(h, w))
        pts = np.stack(np.meshgrid(np.arange(w) * 0.01, np.arange(h) * 0.01), -1)
        pts = np.concatenate([pts, z[..., None]], -1).astype(np.float32)
        mask = rng.random((h, w)) < 0.8
        labels, sizes = cluster_grid(pts, mask, 0.05, connectivity)
        ref = _reference(pts, mask, 0.05, connectivity == 8)
        assert np.all(labels[~mask] == -1)
        assert _same_partition(labels, ref, mask)
        assert sizes.sum() == mask.sum()
        assert np.array_equal(np.bincount(labels[mask], minlength=sizes.size), sizes)


def test_depth_jump_separates_clusters_and_labels_follow_raster_order() -> None:
    h, w = 10, 20
    z = np.where(np.arange(w) < 10, 1.0, 1.5)[None, :].repeat(h, 0)  # a 0.5 m jump
    pts = np.stack([np.tile(np.arange(w) * 0.005, (h, 1)), np.zeros((h, w)), z], -1)
    labels, sizes = cluster_grid(pts.astype(np.float32), np.ones((h, w), bool), 0.06)
    assert labels[0, 0] == 0 and labels[0, -1] == 1
    assert np.all(labels[:, :10] == 0) and np.all(labels[:, 10:] == 1)
    assert sizes.tolist() == [100, 100]


def test_diagonal_neighbours_link_only_with_connectivity_8() -> None:
    pts = np.zeros((2, 2, 3), np.float32)
    mask = np.array([[True, False], [False, True]])
    assert cluster_grid(pts, mask, 0.1, 8)[1].tolist() == [2]
    assert cluster_grid(pts, mask, 0.1, 4)[1].tolist() == [1, 1]


def test_empty_mask_and_bad_arguments() -> None:
    pts = np.zeros((3, 4, 3), np.float32)
    labels, sizes = cluster_grid(pts, np.zeros((3, 4), bool), 0.05)
    assert np.all(labels == -1) and sizes.size == 0
    with pytest.raises(ValueError):
        cluster_grid(pts, np.zeros((4, 3), bool), 0.05)
    with pytest.raises(ValueError):
        cluster_grid(pts, np.zeros((3, 4), bool), 0.05, connectivity=6)
    with pytest.raises(ValueError):
        cluster_grid(pts, np.zeros((3, 4), bool), 0.0)


def test_full_resolution_count() -> None:
    # a stride-2 grid point stands for a 2x2 block: 26 grid points > 100 pixels, 25 are not
    assert full_resolution_count(26, 2) == 104
    assert full_resolution_count(25, 2) == 100
    assert np.array_equal(full_resolution_count(np.array([1, 3]), 1), [1, 3])

import numpy as np

from psmscene.clutter import ClutterMap
from psmscene.config import LikelihoodConfig, OutputConfig
from psmscene.psm.model import EndpointType, PSMHypothesis, Wall


def _blob(rng, centre, n=2000, size=0.2):
    return centre + rng.uniform(-size, size, (n, 3))


def test_regions_are_clustered_and_wall_points_dropped() -> None:
    rng = np.random.default_rng(0)
    cm = ClutterMap(0.02)
    a = _blob(rng, np.array([1.0, 0.0, 0.4]))
    b = _blob(rng, np.array([2.5, 1.0, 0.4]))
    on_wall = np.column_stack([np.full(500, 3.0), rng.uniform(-1, 1, 500), rng.uniform(0, 2, 500)])
    for chunk in np.array_split(np.vstack([a, b, on_wall]), 10):
        cm.add(chunk)
    wall = Wall.through(
        0,
        np.array([3.0, -2.0]),
        np.array([3.0, 2.0]),
        EndpointType.INDEFINITE,
        EndpointType.INDEFINITE,
    )
    regions = cm.regions(PSMHypothesis(0, [wall]), OutputConfig(), LikelihoodConfig(), 0.05)
    assert len(regions) == 2
    cents = sorted(r.centroid[0] for r in regions)
    assert abs(cents[0] - 1.0) < 0.05 and abs(cents[1] - 2.5) < 0.05


def test_voxel_grid_bounds_memory() -> None:
    rng = np.random.default_rng(1)
    cm = ClutterMap(0.05)
    for _ in range(50):  # the same object seen in 50 frames
        cm.add(_blob(rng, np.array([1.0, 0.0, 0.5]), 3000, 0.25))
    assert cm.voxel_count <= 11**3


def test_components_join_exactly_the_points_within_the_distance() -> None:
    """The grid-bucketed clustering finds the connected components of the graph 'at most
    r apart' (brute force on all pairs), numbered in the order of their first point."""
    from psmscene.clutter import _components

    rng = np.random.default_rng(5)
    lattice = np.round(rng.uniform(-0.5, 0.5, (400, 3)), 1)  # pairs at exactly r apart
    for n, size in ((300, 2.0), (400, 0.6), (50, 10.0), (400, 0.0)):
        pts = rng.uniform(-size, size, (n, 3)) if size else lattice
        r = 0.1
        d2 = ((pts[:, None, :] - pts[None, :, :]) ** 2).sum(axis=2)
        parent = list(range(n))

        def find(i: int, parent: list[int] = parent) -> int:
            while parent[i] != i:
                i = parent[i]
            return i

        for i, j in zip(*np.nonzero(d2 <= r * r), strict=True):
            a, b = find(int(i)), find(int(j))
            if a != b:
                parent[max(a, b)] = min(a, b)
        roots = [find(i) for i in range(n)]
        first = {root: k for k, root in enumerate(dict.fromkeys(roots))}
        want = np.array([first[root] for root in roots])
        assert np.array_equal(_components(pts, r), want)


def _voxel_means_by_sorting(chunks: list[np.ndarray], voxel: float) -> np.ndarray:
    """The voxel averages as ClutterMap computed them before issue 13: np.unique over the
    packed keys, np.bincount of each coordinate (the reference)."""
    pts = np.concatenate([np.asarray(c, dtype=np.float64) for c in chunks])
    idx = np.floor(pts / voxel).astype(np.int64) + (1 << 20)
    keys = (idx[:, 0] << 42) | (idx[:, 1] << 21) | idx[:, 2]
    uniq, inv = np.unique(keys, return_inverse=True)
    sums = np.column_stack(
        [np.bincount(inv, weights=pts[:, k], minlength=len(uniq)) for k in range(3)]
    )
    counts = np.bincount(inv, minlength=len(uniq))
    return (sums / counts[:, None]).astype(np.float32)


def test_voxel_means_are_those_of_sorting_the_keys_bit_for_bit() -> None:
    rng = np.random.default_rng(7)
    for voxel, n_chunks in ((0.02, 40), (0.05, 3), (0.3, 25)):
        chunks = [
            _blob(rng, rng.uniform(-3, 3, 3), int(rng.integers(1, 4000)), rng.uniform(0.01, 1.0))
            for _ in range(n_chunks)
        ]
        chunks.append(-np.abs(chunks[0][:7]) * 0.0)  # signed zeros
        chunks.append(chunks[1].astype(np.float32))
        cm = ClutterMap(voxel)
        for c in chunks:
            cm.add(c)
        want = _voxel_means_by_sorting(chunks, voxel)
        got = cm.points()
        assert cm.voxel_count == len(want)
        assert got.dtype == want.dtype and np.array_equal(got.view(np.uint32), want.view(np.uint32))
    assert ClutterMap(0.1).points().shape == (0, 3)

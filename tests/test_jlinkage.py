"""J-linkage line segments on synthetic map cells with known lines (paper II-D)."""

import dataclasses
import math

import numpy as np
import pytest

from psmscene.config import FeatureConfig
from psmscene.features import JLinkageParams, LineFit, fit_line_segments
from psmscene.geometry import angle_difference, line_through, signed_distance

CELL = 0.03


def jl_params(**changes: float) -> JLinkageParams:
    """The config's J-linkage parameters for unit weights (min_line_weight 0), with changes."""
    base = JLinkageParams.from_config(FeatureConfig(min_line_weight=0.0))
    return dataclasses.replace(base, **changes)


PARAMS = jl_params()  # unit weights unless a test says otherwise: min_line_weight = 0


def cells(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bin 2-D points into 3 cm map cells: (cell centres, point counts)."""
    if len(points) == 0:
        return np.zeros((0, 2)), np.zeros(0)
    idx, counts = np.unique(np.floor(points / CELL).astype(np.int64), axis=0, return_counts=True)
    return (idx + 0.5) * CELL, counts.astype(np.float64)


def wall(p0, p1, rng, noise=0.005, per_m=2000) -> np.ndarray:
    """Points along the segment p0-p1 with Gaussian noise across it."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    length = float(np.linalg.norm(p1 - p0))
    t = rng.uniform(0, 1, int(per_m * length))
    normal = np.array([-(p1 - p0)[1], (p1 - p0)[0]]) / length
    return p0 + t[:, None] * (p1 - p0) + rng.normal(0, noise, t.size)[:, None] * normal


def fit(points, weights=None, params=PARAMS, seed=0, **kw) -> LineFit:
    return fit_line_segments(points, weights, params, np.random.default_rng(seed), **kw)


def assert_consistent(result: LineFit, n: int) -> None:
    """What every LineFit promises: labels match indices, normalised lines, heaviest first."""
    assert result.labels.shape == (n,)
    for k, seg in enumerate(result.segments):
        assert -math.pi / 2 < seg.alpha <= math.pi / 2
        assert np.array_equal(np.flatnonzero(result.labels == k), seg.indices)
        for p in (seg.start, seg.end):
            assert abs(signed_distance(seg.alpha, seg.d, p[None])[0]) < 1e-9
    weights = [s.weight for s in result.segments]
    assert weights == sorted(weights, reverse=True)
    assert set(np.unique(result.labels)) <= {-1, *range(len(result.segments))}


ONE_DEGREE = math.radians(1.0)


def matches(seg, p0, p1, tol_angle=ONE_DEGREE, tol_d=0.01) -> bool:
    alpha, d = line_through(np.asarray(p0, float), np.asarray(p1, float))
    mid = 0.5 * (seg.start + seg.end)
    return (
        angle_difference(seg.alpha, alpha) < tol_angle
        and abs(signed_distance(alpha, d, mid[None])[0]) < tol_d
    )


def test_one_noisy_line_recovers_alpha_and_d() -> None:
    rng = np.random.default_rng(1)
    for _ in range(5):
        angle = rng.uniform(-math.pi, math.pi)
        p0 = rng.uniform(-2, 2, 2)
        p1 = p0 + rng.uniform(1.0, 3.0) * np.array([math.cos(angle), math.sin(angle)])
        pts, w = cells(wall(p0, p1, rng))
        result = fit(pts, w, seed=int(rng.integers(1000)))
        assert_consistent(result, len(pts))
        assert len(result.segments) == 1
        seg = result.segments[0]
        alpha, d = line_through(p0, p1)
        assert angle_difference(seg.alpha, alpha) < math.radians(1.0)
        assert abs(seg.d - d) < 0.01  # both normalised: the same sign convention
        ends = sorted([seg.start, seg.end], key=lambda p: float(np.linalg.norm(p - p0)))
        assert np.linalg.norm(ends[0] - p0) < 2 * CELL
        assert np.linalg.norm(ends[1] - p1) < 2 * CELL
        assert np.mean(result.labels >= 0) > 0.95
        assert seg.rms < 0.02


def test_l_corner_two_walls_corner_cells_assigned_no_third_line() -> None:
    rng = np.random.default_rng(2)
    pts, w = cells(np.vstack([wall((0, 2), (2, 2), rng), wall((2, 2), (2, 0), rng)]))
    result = fit(pts, w)
    assert_consistent(result, len(pts))
    assert len(result.segments) == 2
    assert any(matches(s, (0, 2), (2, 2)) for s in result.segments)
    assert any(matches(s, (2, 2), (2, 0)) for s in result.segments)
    # the corner's cells (not the stray 1-2 point cells of the noise tail: end_trim_ratio)
    corner = (np.linalg.norm(pts - [2, 2], axis=1) < 0.05) & (w >= 0.1 * np.median(w))
    assert corner.sum() >= 3
    assert np.all(result.labels[corner] >= 0)
    for seg in result.segments:  # each wall reaches the corner (less the other's inlier band)
        gap = min(np.linalg.norm(seg.start - [2, 2]), np.linalg.norm(seg.end - [2, 2]))
        assert gap < PARAMS.inlier_distance + 1.5 * CELL


def test_parallel_lines_30cm_apart_are_not_merged() -> None:
    rng = np.random.default_rng(3)
    pts, w = cells(np.vstack([wall((0, 1.0), (2, 1.0), rng), wall((0, 1.3), (2, 1.3), rng)]))
    result = fit(pts, w)
    assert_consistent(result, len(pts))
    assert len(result.segments) == 2
    assert any(matches(s, (0, 1.0), (2, 1.0)) for s in result.segments)
    assert any(matches(s, (0, 1.3), (2, 1.3)) for s in result.segments)
    for seg in result.segments:  # each segment holds the cells of one line only
        ys = pts[seg.indices, 1]
        assert np.ptp(ys) < 0.1


def _ends_along_x(result: LineFit) -> list[tuple[float, float]]:
    return sorted(tuple(sorted((s.start[0], s.end[0]))) for s in result.segments)


def test_line_with_60cm_gap_is_split_at_the_right_ends() -> None:
    rng = np.random.default_rng(4)
    pts, w = cells(np.vstack([wall((0, 1), (1.0, 1), rng), wall((1.6, 1), (2.6, 1), rng)]))
    result = fit(pts, w)
    assert_consistent(result, len(pts))
    assert len(result.segments) == 2
    for (x0, x1), (t0, t1) in zip(_ends_along_x(result), [(0.0, 1.0), (1.6, 2.6)], strict=True):
        assert abs(x0 - t0) <= CELL and abs(x1 - t1) <= CELL
    for seg in result.segments:
        assert abs(seg.d - 1.0) < 0.01 or abs(seg.d + 1.0) < 0.01


def test_line_with_10cm_gap_is_not_split() -> None:
    rng = np.random.default_rng(5)
    pts, w = cells(np.vstack([wall((0, 1), (1.0, 1), rng), wall((1.1, 1), (2.1, 1), rng)]))
    result = fit(pts, w)
    assert len(result.segments) == 1
    ((x0, x1),) = _ends_along_x(result)
    assert abs(x0 - 0.0) <= CELL and abs(x1 - 2.1) <= CELL


def test_lines_survive_30_percent_uniform_outliers() -> None:
    rng = np.random.default_rng(6)
    pts, w = cells(np.vstack([wall((0, 0.5), (3, 0.5), rng), wall((0.5, 0), (0.5, 2.5), rng)]))
    n_out = int(0.3 / 0.7 * len(pts))
    out = (np.floor(rng.uniform([0, 0], [3, 2.5], (n_out, 2)) / CELL) + 0.5) * CELL
    out = out[np.min(np.abs(out[:, None, :] - pts[None]).sum(axis=2), axis=1) > 1e-9]
    out = np.unique(out, axis=0)
    all_pts = np.vstack([pts, out])
    all_w = np.concatenate([w, np.ones(len(out))])
    is_out = np.arange(len(all_pts)) >= len(pts)
    result = fit(all_pts, all_w)
    assert_consistent(result, len(all_pts))
    assert any(matches(s, (0, 0.5), (3, 0.5)) for s in result.segments)
    assert any(matches(s, (0.5, 0), (0.5, 2.5)) for s in result.segments)
    assert len(result.segments) <= 3
    # outliers away from both lines (beyond the inlier distance) are left unlabelled
    far = is_out & (np.abs(all_pts[:, 1] - 0.5) > 0.05) & (np.abs(all_pts[:, 0] - 0.5) > 0.05)
    assert np.mean(result.labels[far] < 0) > 0.9


def test_blob_of_clutter_cells_gives_no_segment() -> None:
    rng = np.random.default_rng(7)
    for radius in (0.15, 0.3, 0.5):
        ang = rng.uniform(0, 2 * math.pi, 20000)
        r = radius * np.sqrt(rng.random(20000))
        pts, w = cells(np.stack([2 + r * np.cos(ang), r * np.sin(ang)], axis=1))
        result = fit(pts, w)
        assert result.segments == []
        assert np.all(result.labels == -1)


@pytest.mark.parametrize("n", [0, 1, 2, 5, 7])
def test_empty_and_tiny_inputs(n: int) -> None:
    pts = np.random.default_rng(8).uniform(0, 1, (n, 2))
    result = fit(pts, None)
    assert result.segments == []
    assert result.labels.shape == (n,) and np.all(result.labels == -1)


def test_degenerate_inputs_do_not_crash() -> None:
    same = np.ones((50, 2))
    assert fit(same).segments == []
    zero_weight = fit(np.c_[np.linspace(0, 2, 60), np.ones(60)], np.zeros(60))
    assert zero_weight.segments == []


def test_heavy_cells_beat_many_light_stray_cells() -> None:
    rng = np.random.default_rng(9)
    # a short wall of heavy cells and a longer line of light stray cells
    heavy = np.c_[np.arange(0.015, 0.45, CELL), np.full(15, 1.015)]
    light = np.c_[np.arange(0.015, 1.5, CELL), np.full(50, 2.015)]
    pts = np.vstack([heavy, light])
    w = np.concatenate([np.full(len(heavy), 100.0), np.ones(len(light))])
    params = jl_params(min_line_weight=200.0)
    result = fit(pts, w, params)
    assert len(result.segments) == 1
    assert abs(abs(result.segments[0].d) - 1.015) < 0.005
    # the fit follows the heavy cells: light cells 3 cm off the wall do not pull it
    stray = np.c_[rng.uniform(0, 0.45, 40), np.full(40, 1.045)]
    pts2 = np.vstack([heavy, stray])
    w2 = np.concatenate([np.full(len(heavy), 100.0), np.ones(len(stray))])
    weighted = fit(pts2, w2, params).segments[0]
    unweighted = fit(pts2, None).segments[0]
    assert abs(abs(weighted.d) - 1.015) < 0.002
    assert abs(abs(unweighted.d) - 1.015) > 0.01


def test_same_seed_same_result_other_seed_same_lines() -> None:
    rng = np.random.default_rng(10)
    pts, w = cells(np.vstack([wall((0, 2), (2, 2), rng), wall((2, 2), (2, 0), rng)]))
    a, b = fit(pts, w, seed=3), fit(pts, w, seed=3)
    assert np.array_equal(a.labels, b.labels)
    assert [(s.alpha, s.d) for s in a.segments] == [(s.alpha, s.d) for s in b.segments]
    for seed in range(4):
        c = fit(pts, w, seed=seed)
        assert len(c.segments) == 2
        assert all(
            any(matches(s, *e) for s in c.segments) for e in [((0, 2), (2, 2)), ((2, 2), (2, 0))]
        )


def test_paper_full_matrix_clustering_finds_the_same_lines() -> None:
    rng = np.random.default_rng(11)
    pts, w = cells(
        np.vstack(
            [wall((0, 2), (2, 2), rng), wall((2, 2), (2, 0), rng), wall((0, 1), (1.5, 1.3), rng)]
        )
    )
    for params in (jl_params(link_radius=math.inf), jl_params(merge_rms_ratio=0.0)):
        result = fit(pts, w, params)
        assert_consistent(result, len(pts))
        for ends in [((0, 2), (2, 2)), ((2, 2), (2, 0)), ((0, 1), (1.5, 1.3))]:
            assert any(matches(s, *ends) for s in result.segments)
        assert len(result.segments) == 3


def test_range_dependent_threshold_keeps_a_noisy_far_wall_whole() -> None:
    """Depth noise grows with range: a wall 4.5 m away is ~10 cm thick on the map."""
    rng = np.random.default_rng(12)
    pts, w = cells(wall((4.5, -1.5), (4.5, 1.5), rng, noise=0.03))
    near = jl_params(inlier_distance_per_m2=0.003)
    result = fit(pts, w, near, origin=np.zeros(2))
    assert len(result.segments) == 1
    assert matches(result.segments[0], (4.5, -1.5), (4.5, 1.5), tol_d=0.02)
    assert np.mean(result.labels >= 0) > 0.9


def test_a_far_wall_with_the_sensors_noise_passes_the_band_test() -> None:
    """At 6.5 m the depth model's noise (pose.depth_sigma_per_m2 r^2 = 8 cm) is more than
    the band test allows of the inlier distance there (0.4 x 0.17 m): the wall is a line
    only when the test allows for that noise. Near the camera the noise is far below that
    allowance: blobs 2 m away give what they gave without it."""
    from psmscene.config import PoseConfig

    sigma_per_m2 = PoseConfig().depth_sigma_per_m2
    rng = np.random.default_rng(21)
    r = 6.5
    pts, w = cells(wall((r, -1.5), (r, 1.5), rng, noise=sigma_per_m2 * r * r))
    strict = fit(pts, w, PARAMS, origin=np.zeros(2))
    assert strict.segments == []  # the band test alone drops it (the far-wall failure)
    noisy = jl_params(noise_per_m2=sigma_per_m2)
    result = fit(pts, w, noisy, origin=np.zeros(2))
    assert len(result.segments) == 1
    assert matches(result.segments[0], (r, -1.5), (r, 1.5), tol_d=0.03)
    for radius in (0.15, 0.3, 0.5):
        ang = rng.uniform(0, 2 * math.pi, 20000)
        rad = radius * np.sqrt(rng.random(20000))
        pts, w = cells(np.stack([2 + rad * np.cos(ang), rad * np.sin(ang)], axis=1))
        with_noise = fit(pts, w, noisy, origin=np.zeros(2))
        without = fit(pts, w, PARAMS, origin=np.zeros(2))
        key = [(g.alpha, g.d, g.weight) for g in with_noise.segments]
        assert key == [(g.alpha, g.d, g.weight) for g in without.segments]
        assert np.array_equal(with_noise.labels, without.labels)


def test_shorter_than_min_length_is_dropped() -> None:
    rng = np.random.default_rng(13)
    short = 0.75 * FeatureConfig().min_segment_length
    pts, w = cells(np.vstack([wall((0, 1), (short, 1), rng), wall((1, 2), (2, 2), rng)]))
    result = fit(pts, w)
    assert len(result.segments) == 1
    assert matches(result.segments[0], (1, 2), (2, 2))
    short = pts[:, 1] < 1.5
    assert np.all(result.labels[short] == -1)


def test_bad_input_raises_value_error() -> None:
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        fit(np.zeros((5, 3)))
    with pytest.raises(ValueError, match="weights"):
        fit(np.zeros((5, 2)), np.ones(4))
    with pytest.raises(ValueError, match="weights"):
        fit(np.zeros((5, 2)), -np.ones(5))
    with pytest.raises(ValueError, match="finite"):
        fit(np.full((5, 2), np.nan))
    with pytest.raises(ValueError, match="inlier_distance"):
        jl_params(inlier_distance=0.0)
    with pytest.raises(ValueError, match="noise_per_m2"):
        jl_params(noise_per_m2=-0.001)


def test_params_from_config() -> None:
    cfg = FeatureConfig()
    p = JLinkageParams.from_config(cfg)
    assert p.inlier_distance == cfg.line_inlier_distance
    assert p.samples == cfg.jlinkage_samples
    assert p.min_line_weight == cfg.min_line_weight
    assert p.max_segment_gap == cfg.max_segment_gap

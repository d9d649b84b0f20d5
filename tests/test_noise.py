"""noise: a frame's depth noise from the second difference of inverse depth (issue 11)."""

from __future__ import annotations

import math

import numpy as np

from psmscene.camera import backproject
from psmscene.frames import CameraIntrinsics
from psmscene.noise import DepthNoise, NoiseMonitor, depth_noise, smoothed_depth

CAM = CameraIntrinsics(160, 120, 130.0, 130.0, 79.5, 59.5)
S0, S2 = 0.0012, 0.0019  # the pose section's sensor model


def _wall_depth(distance: float = 2.0) -> np.ndarray:
    """Depth of a plane slanted across the view (not fronto-parallel: 1/z linear in u, v)."""
    v, u = np.mgrid[0 : CAM.height, 0 : CAM.width].astype(np.float64)
    inv = (1.0 + 0.3 * (u - CAM.cx) / CAM.fx + 0.2 * (v - CAM.cy) / CAM.fy) / distance
    return (1.0 / inv).astype(np.float32)


def test_a_plane_without_noise_has_none_and_added_noise_is_measured() -> None:
    z = _wall_depth()
    assert depth_noise(z, S0, S2).metres < 1e-5
    rng = np.random.default_rng(0)
    for sigma in (0.005, 0.02, 0.05):
        noisy = (z + rng.normal(0.0, sigma, z.shape)).astype(np.float32)
        assert abs(depth_noise(noisy, S0, S2).metres - sigma) < 0.15 * sigma


def test_relative_noise_does_not_depend_on_the_distances_in_view() -> None:
    rng = np.random.default_rng(1)
    got = []
    for distance in (1.0, 4.0):  # a sensor that follows the model, near and far
        z = _wall_depth(distance).astype(np.float64)
        z += rng.normal(0.0, 1.0, z.shape) * (S0 + S2 * z * z)
        got.append(depth_noise(z, S0, S2))
    assert got[1].metres > 4 * got[0].metres  # the noise in metres grows with distance
    assert all(abs(n.relative - 1.0) < 0.1 for n in got)  # relative to the model it does not


def test_edges_holes_and_empty_frames() -> None:
    z = _wall_depth()
    z[:, 80:] = 4.0  # a depth edge: a minority of the triples, the median ignores it
    z[::7] = 0.0  # rows without readings are skipped
    assert depth_noise(z, S0, S2).metres < 1e-4
    assert math.isnan(depth_noise(np.zeros((50, 50), np.float32), S0, S2).relative)
    pts = backproject(_wall_depth(), CAM, 2)  # the working grid works the same way
    assert depth_noise(pts[..., 2], S0, S2).metres < 1e-5


def test_the_monitor_flags_a_burst_and_accepts_a_lasting_change() -> None:
    m = NoiseMonitor(ratio=2.5, window=10, accept_after=5)
    assert m.add(DepthNoise(math.nan, math.nan)) == (False, 0.0)  # nothing to judge by
    for _ in range(10):
        assert m.add(DepthNoise(0.01, 1.0)) == (False, 0.0)
    noisy, extra = m.add(DepthNoise(0.05, 5.0))
    assert noisy and math.isclose(extra, 0.05 * math.sqrt(1 - 0.2**2))
    assert m.level == 1.0  # a noisy frame does not move the recent level
    assert m.add(DepthNoise(0.03, 1.2))[0] is False  # ordinary variation
    for _ in range(4):
        assert m.add(DepthNoise(0.05, 5.0))[0]
    assert m.add(DepthNoise(0.05, 5.0)) == (False, 0.0)  # the 5th in a row: the new normal
    assert m.level == 5.0
    assert NoiseMonitor(0.0, 10, 5).add(DepthNoise(1.0, 100.0)) == (False, 0.0)  # 0: off


def test_the_compiled_noise_is_the_array_formula_to_the_bit() -> None:
    """depth_noise (one compiled pass, medians by one partition) against the formula of the
    module doc written with arrays and np.median, on holes and odd / even counts."""
    rng = np.random.default_rng(3)
    scale = 0.6744897501960817 * math.sqrt(6.0)
    for keep, width in ((1.0, 160), (0.8, 160), (0.5, 159), (0.95, 7)):
        z = _wall_depth()[:, :width] + rng.normal(0.0, 0.01, (CAM.height, width))
        z = np.where(rng.random(z.shape) < keep, z, 0).astype(np.float32)
        z64 = z.astype(np.float64)
        left, mid, right = z64[:, :-2], z64[:, 1:-1], z64[:, 2:]
        ok = (left > 0) & (mid > 0) & (right > 0)
        zm = mid[ok]
        d2 = np.abs((1.0 / left[ok] - 2.0 / zm + 1.0 / right[ok]) * zm * zm)
        want = (
            float(np.median(d2)) / scale,
            float(np.median(d2 / (S0 + S2 * zm * zm))) / scale,
        )
        got = depth_noise(z, S0, S2)
        assert (got.metres, got.relative) == want


def test_smoothing_a_noisy_frame_leaves_little_of_uncorrelated_noise() -> None:
    """The noisy frame's labels are made from the 5 x 5 median of its depth: uncorrelated
    noise shrinks to well under half and the clutter margins follow; noise that is the same
    over blocks larger than the kernel hardly shrinks, so neither do the margins; pixels
    without a reading stay without."""
    rng = np.random.default_rng(3)
    z = _wall_depth(2.0)
    iid = (z + rng.normal(0.0, 0.05, z.shape)).astype(np.float32)
    iid[50:60, 40:100] = 0.0
    smooth, left = smoothed_depth(iid, 0.05, 5)
    assert left < 0.4 * 0.05
    assert np.all(smooth[50:60, 40:100] == 0) and np.all(smooth[iid > 0] > 0)
    inner = (slice(70, 110), slice(10, -10))  # away from the hole and the image border
    assert np.std(smooth[inner] - z[inner]) < 0.4 * np.std(iid[inner] - z[inner])
    blocks = rng.normal(0.0, 0.05, (z.shape[0] // 16 + 1, z.shape[1] // 16 + 1))
    correlated = (z + np.kron(blocks, np.ones((16, 16)))[: z.shape[0], : z.shape[1]]).astype(
        np.float32
    )
    _, left_c = smoothed_depth(correlated, 0.05, 5)
    assert left_c > 0.6 * 0.05
    same, kept = smoothed_depth(iid, 0.05, 1)  # off
    assert same is iid or np.array_equal(same, iid)
    assert kept == 0.05

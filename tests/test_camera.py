import numpy as np

from psmscene.camera import backproject, project
from psmscene.frames import CameraIntrinsics

CAM = CameraIntrinsics(640, 480, 525.0, 525.0, 319.5, 239.5)


def test_backproject_then_project_is_identity() -> None:
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.5, 4.5, (480, 640)).astype(np.float32)
    for stride in (1, 2, 4):
        pts = backproject(depth, CAM, stride)
        u, v = project(pts.reshape(-1, 3), CAM)
        rows, cols = np.mgrid[0:480:stride, 0:640:stride]
        assert np.allclose(u, cols.ravel(), atol=1e-3)
        assert np.allclose(v, rows.ravel(), atol=1e-3)
        assert np.allclose(pts[..., 2], depth[::stride, ::stride])


def test_subsampled_intrinsics_match_grid() -> None:
    sub = CAM.subsampled(4)
    assert (sub.width, sub.height) == (160, 120)
    depth = np.full((480, 640), 2.0, np.float32)
    pts = backproject(depth, CAM, 4)
    u, v = project(pts.reshape(-1, 3), sub)
    rows, cols = np.mgrid[0:120, 0:160]
    assert np.allclose(u, cols.ravel(), atol=1e-3) and np.allclose(v, rows.ravel(), atol=1e-3)


def test_grid_points_are_the_boolean_index_of_the_strided_grid() -> None:
    from psmscene.camera import grid_points

    rng = np.random.default_rng(1)
    depth = np.where(rng.random((480, 640)) < 0.7, rng.uniform(0.5, 4.5, (480, 640)), 0)
    pts = backproject(depth.astype(np.float32), CAM, 2)
    mask = pts[..., 2] > 0
    for step in (1, 2, 3, 4):
        want = pts[::step, ::step][mask[::step, ::step]]
        got = grid_points(pts, mask, step)
        assert got.dtype == want.dtype and np.array_equal(got, want)
    assert grid_points(pts, np.zeros_like(mask), 2).shape == (0, 3)

import math

import numpy as np
from map_scenes import Surface, observe

from psmscene.config import Config
from psmscene.frames import VerticalPlaneFeature
from psmscene.geometry import along_line, line_through, point_on_line
from psmscene.psm.freespace import build_profile
from psmscene.psm.model import Endpoint, EndpointType, PSMHypothesis, Wall, WallSegment
from psmscene.psm.refine import ekf_update_wall, refine_hypothesis

CFG = Config()
G, FS = CFG.hypotheses, CFG.freespace


def _noisy_feature(rng, alpha, d, t0, t1, sigma=0.01) -> VerticalPlaneFeature:
    ts = np.linspace(t0, t1, 40)
    pts = point_on_line(alpha, d, ts) + rng.normal(0, sigma, (40, 2))
    # total least squares line of the noisy points, like the feature stage
    c = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - c)
    direction = vt[0]
    p0, p1 = c + direction * (t0 - t1) / 2, c + direction * (t1 - t0) / 2
    a, dd = line_through(p0, p1)
    cols = np.column_stack([pts, np.full(40, 1.0)]).astype(np.float32)
    return VerticalPlaneFeature(a, dd, p0, p1, cols)


def test_ekf_converges_on_a_known_wall() -> None:
    rng = np.random.default_rng(0)
    alpha, d = 0.4, 3.0
    wall = Wall(
        0,
        alpha + math.radians(3),
        d + 0.2,
        np.diag([0.05**2, 0.2**2]),
        [
            WallSegment(
                Endpoint(-1.0, EndpointType.INDEFINITE), Endpoint(1.0, EndpointType.INDEFINITE)
            )
        ],
    )
    var0 = np.trace(wall.cov)
    for _ in range(30):
        t0 = rng.uniform(-1.5, -0.5)
        ekf_update_wall(wall, _noisy_feature(rng, alpha, d, t0, t0 + 1.5), G)
    assert abs(wall.alpha - alpha) < math.radians(0.5)
    assert abs(wall.d - d) < 0.01
    assert np.trace(wall.cov) < var0 / 50


def test_ekf_handles_the_alpha_wrap() -> None:
    rng = np.random.default_rng(1)
    # a wall at alpha ~ +pi/2 measured by features normalised to alpha ~ -pi/2
    true_alpha, true_d = math.pi / 2 - 0.005, 2.0
    wall = Wall(
        0,
        math.pi / 2 - 0.02,
        2.05,
        np.diag([0.03**2, 0.05**2]),
        [
            WallSegment(
                Endpoint(-1.0, EndpointType.INDEFINITE), Endpoint(1.0, EndpointType.INDEFINITE)
            )
        ],
    )
    for _ in range(20):
        f = _noisy_feature(rng, true_alpha + 0.01, true_d, -1.0, 1.0, 0.005)
        ekf_update_wall(wall, f, G)
    p = point_on_line(true_alpha, true_d, np.array([-1.0, 1.0]))
    assert np.all(
        np.abs(p @ np.array([math.cos(wall.alpha), math.sin(wall.alpha)]) - wall.d) < 0.02
    )


def test_occluding_endpoint_moves_to_the_observed_end() -> None:
    # a wall ending (occluding) at x = 0.6, in view; the hypothesis has its end at x = 0.45
    surfaces = [Surface(np.array([-3.0, 2.0]), np.array([0.6, 2.0]), 2.5)]
    cam = np.array([0.0, 0.0])
    pts, feats = observe(surfaces, cam, math.pi / 2)
    prof = build_profile(pts, cam, math.pi / 2, math.radians(57), CFG.freespace)
    w = Wall.through(
        0,
        np.array([-1.0, 2.0]),
        np.array([0.45, 2.0]),
        EndpointType.INDEFINITE,
        EndpointType.OCCLUDING,
    )
    w.cov = np.diag([1e-4, 1e-3])
    h = PSMHypothesis(0, [w])
    for _ in range(10):
        refine_hypothesis(h, feats, [0], prof, G, FS)
    ends = [
        h.walls[0].point(e.t)
        for s in h.walls[0].segments
        for e in (s.start, s.end)
        if e.type is EndpointType.OCCLUDING
    ]
    assert ends and abs(ends[0][0] - 0.6) < 0.05
    t = along_line(h.walls[0].alpha, h.walls[0].d, np.array([[0.6, 2.0]]))
    assert h.walls[0].segment_containing(float(t[0]), 0.06) is not None


def test_occluding_endpoint_does_not_follow_the_edge_of_view() -> None:
    # the far side of a doorway (x = 2.9) on the wall y = 1: as the robot drives past, the
    # image border sweeps along the wall; feature ends cut by the border are no measurement
    surfaces = [
        Surface(np.array([-4.0, 1.0]), np.array([2.0, 1.0]), 2.5),
        Surface(np.array([2.9, 1.0]), np.array([9.0, 1.0]), 2.5),
    ]
    w = Wall.through(
        0,
        np.array([2.9, 1.0]),
        np.array([8.0, 1.0]),
        EndpointType.OCCLUDING,
        EndpointType.INDEFINITE,
    )
    w.cov = np.diag([1e-4, 1e-3])
    h = PSMHypothesis(0, [w])
    fov = math.radians(57)
    for x in np.arange(0.0, 3.0, 0.02):  # 2 cm a frame, like a robot at 0.3 m/s, 15 Hz
        cam = np.array([x, 0.0])
        pts, feats = observe(surfaces, cam, 0.0, n_rays=200)
        refine_hypothesis(h, feats, [0], build_profile(pts, cam, 0.0, fov, CFG.freespace), G, FS)
    occ = [
        e for s in h.walls[0].segments for e in (s.start, s.end) if e.type is EndpointType.OCCLUDING
    ]
    assert occ
    assert min(abs(h.walls[0].point(e.t)[0] - 2.9) for e in occ) < 0.1

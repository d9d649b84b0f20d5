import math

import numpy as np
import pytest

from psmscene.config import LikelihoodConfig
from psmscene.frames import PointSetFeature, VerticalPlaneFeature
from psmscene.geometry import line_through
from psmscene.psm.explain import (
    _spreads,
    explain,
    explain_prepared,
    points_explained_by_wall,
    prepare_features,
)
from psmscene.psm.model import Endpoint, EndpointType, PSMHypothesis, Wall, WallSegment

D, O, I = EndpointType.DIHEDRAL, EndpointType.OCCLUDING, EndpointType.INDEFINITE
CFG = LikelihoodConfig()


def vf(p0: tuple[float, float], p1: tuple[float, float]) -> VerticalPlaneFeature:
    a, b = np.array(p0, float), np.array(p1, float)
    alpha, d = line_through(a, b)
    return VerticalPlaneFeature(alpha, d, a, b, np.zeros((0, 3), np.float32))


def ps(points_xy: np.ndarray, xy: tuple[float, float] | None = None) -> PointSetFeature:
    pts = np.column_stack([points_xy, np.full(len(points_xy), 0.5)]).astype(np.float32)
    x, y = (pts[:, 0].mean(), pts[:, 1].mean()) if xy is None else xy
    return PointSetFeature(float(x), float(y), pts)


def hyp(*walls: Wall) -> PSMHypothesis:
    return PSMHypothesis(0, list(walls))


def horizontal(wall_id: int, y: float, x0: float, x1: float, t0=O, t1=O) -> Wall:
    """Wall on y = const from x0 to x1 (types given for the x0 and x1 ends)."""
    return Wall.through(wall_id, (x0, y), (x1, y), t0, t1)


@pytest.mark.parametrize(("offset", "explained"), [(0.0, True), (0.09, True), (0.11, False)])
def test_parallel_offset_is_the_error(offset: float, explained: bool) -> None:
    h = hyp(horizontal(3, 2.0, -3.0, 3.0))
    e = explain(h, [vf((-1.0, 2.0 + offset), (1.0, 2.0 + offset))], [], CFG)
    assert e.v_error[0] == pytest.approx(offset, abs=1e-12)
    assert bool(e.v_explained[0]) is explained
    assert e.v_match[0] == 3
    assert e.v_wall[0] == (3 if explained else -1)


def test_displacement_of_crossing_lines_in_the_weighted_frame() -> None:
    """Equal lengths L crossing at their centres with angle phi: the frame's x axis is the
    bisector and the largest y difference is L sin(phi / 2); a far longer wall sets the
    frame alone and the difference is v's own tilt, (L / 2) sin(phi)."""
    length = 2.0
    wall = Wall.through(0, (-1.0, 0.0), (1.0, 0.0), O, O)  # length 2 on the x axis
    long_wall = Wall.through(0, (-500.0, 0.0), (500.0, 0.0), O, O)
    no_gate = LikelihoodConfig(use_clutter=False)  # same metric, no angle gate
    for phi in (math.radians(4.0), math.radians(30.0)):
        half = 0.5 * length * np.array([math.cos(phi), math.sin(phi)])
        v = vf(tuple(-half), tuple(half))
        e = explain(hyp(wall), [v], [], no_gate)
        assert e.v_error[0] == pytest.approx(length * math.sin(phi / 2.0), rel=1e-9)
        e = explain(hyp(long_wall), [v], [], no_gate)
        assert e.v_error[0] == pytest.approx(0.5 * length * math.sin(phi), rel=1e-3)
    e = explain(hyp(wall), [v], [], CFG)
    assert not e.v_explained[0]  # 30 degrees: outside the angle gate
    half = 0.5 * length * np.array([math.cos(0.07), math.sin(0.07)])
    e = explain(hyp(wall), [vf(tuple(-half), tuple(half))], [], CFG)
    assert e.v_explained[0] and e.v_error[0] == pytest.approx(length * math.sin(0.035))


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize(("degrees", "explained"), [(4.9, True), (5.1, False)])
def test_angle_gate_across_the_alpha_wrap(sign: float, degrees: float, explained: bool) -> None:
    # wall y = 2 has alpha = pi/2; rotating the feature either way crosses the wrap
    h = hyp(horizontal(0, 2.0, -3.0, 3.0))
    phi = sign * math.radians(degrees)
    half = 0.5 * np.array([math.cos(phi), math.sin(phi)])
    v = vf((-half[0], 2.0 - half[1]), (half[0], 2.0 + half[1]))
    e = explain(h, [v], [], CFG)
    assert bool(e.v_explained[0]) is explained
    if not explained:
        assert e.v_match[0] == -1 and np.isinf(e.v_error[0])  # no candidate wall at all
    else:
        assert e.v_error[0] < 0.05


@pytest.mark.parametrize(
    ("end_type", "x_end", "explained"),
    [
        (O, 2.5, False),  # runs 0.5 m past an occluding end
        (D, 2.5, False),  # ... or a dihedral end
        (I, 2.5, True),  # past an indefinite end: the wall may continue
        (O, 2.08, True),  # within epsilon of the end
    ],
)
def test_feature_past_an_endpoint(end_type: EndpointType, x_end: float, explained: bool) -> None:
    h = hyp(horizontal(0, 2.0, -1.0, 2.0, O, end_type))
    e = explain(h, [vf((0.5, 2.02), (x_end, 2.02))], [], CFG)
    assert bool(e.v_explained[0]) is explained
    assert e.v_error[0] == pytest.approx(0.02)


def test_feature_across_an_opening_is_not_explained() -> None:
    w = horizontal(0, 2.0, -3.0, 3.0)
    t0, t1 = w.extent
    w.segments = [
        WallSegment(Endpoint(t0, O), Endpoint(-0.5, O)),
        WallSegment(Endpoint(0.5, O), Endpoint(t1, O)),
    ]
    e = explain(hyp(w), [vf((-1.0, 2.0), (1.0, 2.0)), vf((1.0, 2.0), (2.5, 2.0))], [], CFG)
    assert e.v_explained.tolist() == [False, True]


def test_the_nearest_wall_is_the_match_even_if_its_segment_does_not_hold_v() -> None:
    near = horizontal(0, 2.03, 2.0, 4.0)  # closer line, but its segment is elsewhere
    far = horizontal(1, 2.07, -3.0, 3.0)
    e = explain(hyp(near, far), [vf((-1.0, 2.0), (1.0, 2.0))], [], CFG)
    assert e.v_match[0] == 0 and not e.v_explained[0]  # the appendix's rule, literally
    e = explain(hyp(far), [vf((-1.0, 2.0), (1.0, 2.0))], [], CFG)
    assert e.v_wall[0] == 1 and e.v_error[0] == pytest.approx(0.07)


def blob(rng: np.random.Generator, n: int, near_share: float, y_wall: float) -> np.ndarray:
    """n points around x in [0, 0.4]: near_share of them within 3 cm of y_wall, the rest
    0.2-0.4 m in front of it."""
    k = round(n * near_share)
    near = np.column_stack([rng.uniform(0, 0.4, k), y_wall - rng.uniform(0, 0.03, k)])
    far = np.column_stack([rng.uniform(0, 0.4, n - k), y_wall - rng.uniform(0.2, 0.4, n - k)])
    return np.concatenate([near, far])


def test_point_set_needs_seventy_percent_of_its_points_near_the_wall() -> None:
    rng = np.random.default_rng(0)
    h = hyp(horizontal(4, 2.0, -3.0, 3.0))
    sixty = ps(blob(rng, 2000, 0.6, 2.0), xy=(0.2, 1.95))
    eighty = ps(blob(rng, 2000, 0.8, 2.0), xy=(0.2, 1.95))
    e = explain(h, [], [sixty, eighty], CFG)
    assert e.c_error == pytest.approx([0.05, 0.05])
    assert e.c_fraction[0] == pytest.approx(0.6, abs=0.03)  # subsampled to 256 points
    assert e.c_fraction[1] == pytest.approx(0.8, abs=0.03)
    assert e.c_explained.tolist() == [False, True]
    assert e.c_wall.tolist() == [-1, 4] and e.c_match.tolist() == [4, 4]


def test_point_set_centroid_farther_than_epsilon_or_outside_the_bounds() -> None:
    pts = np.column_stack([np.linspace(0, 0.3, 200), np.full(200, 2.0)])
    h_occ = hyp(horizontal(0, 2.0, -3.0, 0.0, O, O))
    h_ind = hyp(horizontal(0, 2.0, -3.0, 0.0, O, I))
    far = ps(pts, xy=(0.15, 1.85))  # centroid 0.15 m from the wall
    past = ps(pts, xy=(0.15, 2.0))  # projection 0.15 m past the x = 0 end
    e = explain(h_ind, [], [far], CFG)
    assert not e.c_explained[0] and e.c_error[0] == pytest.approx(0.15)
    e = explain(h_occ, [], [past], CFG)
    assert not e.c_explained[0] and e.c_match[0] == -1
    e = explain(h_ind, [], [past], CFG)
    assert e.c_explained[0] and e.c_error[0] == pytest.approx(0.0)


def test_without_clutter_every_feature_is_explained_with_its_best_error() -> None:
    cfg = LikelihoodConfig(use_clutter=False)
    h = hyp(horizontal(0, 2.0, -1.0, 0.0), Wall.through(1, (3.0, -1.0), (3.0, 5.0), O, O))
    feats = [vf((0.5, 1.5), (2.0, 1.5)), vf((2.8, 0.0), (2.8, 1.0)), vf((0.0, 1.0), (1.0, 0.0))]
    pts = np.ones((150, 2))
    e = explain(h, feats, [ps(pts)], cfg)
    assert e.v_explained.all() and e.c_explained.all()
    # the first lies outside wall 0's segment and still gets its line offset
    assert e.v_error[0] == pytest.approx(0.5) and e.v_wall[0] == 0
    assert e.v_error[1] == pytest.approx(0.2) and e.v_wall[1] == 1
    # the 45-degree feature is matched too (no angle gate), error capped at 1 m
    assert 0.0 < e.v_error[2] <= cfg.ablation_max_error
    assert e.c_error[0] == pytest.approx(1.0) and e.c_wall[0] == 0
    # with clutter, none of these is explained
    e = explain(h, feats, [ps(pts)], CFG)
    assert not e.v_explained.any() and not e.c_explained.any()
    # no walls at all: every error is the cap
    e = explain(hyp(), feats, [ps(pts)], cfg)
    assert e.v_explained.all() and np.all(e.v_error == cfg.ablation_max_error)
    assert np.all(e.c_error == cfg.ablation_max_error) and np.all(e.v_wall == -1)


def test_no_walls_or_no_features() -> None:
    e = explain(hyp(), [vf((0, 1), (1, 1))], [ps(np.zeros((120, 2)))], CFG)
    assert not e.v_explained.any() and not e.c_explained.any()
    assert e.v_match.tolist() == [-1] and np.isinf(e.v_error[0])
    e = explain(hyp(horizontal(0, 2.0, -1.0, 1.0)), [], [], CFG)
    assert e.n_v == 0 and e.n_c == 0


def test_prepare_features_subsamples_to_the_cap() -> None:
    cfg = LikelihoodConfig(point_set_sample=100)
    pf = prepare_features([], [ps(np.zeros((2000, 2))), ps(np.zeros((50, 2)))], cfg)
    assert pf.c_count.tolist() == [100, 50]
    assert len(pf.c_points) == 150


def test_points_explained_by_wall() -> None:
    w0 = horizontal(5, 2.0, -1.0, 1.0, I, O)  # indefinite at x = -1, occluding at x = 1
    w1 = Wall.through(6, (1.0, 2.0), (1.0, 4.0), D, O)
    pts = np.array(
        [
            [0.0, 2.05],  # on wall 5
            [0.0, 2.2],  # too far from any line
            [-4.0, 1.98],  # far past the indefinite end: still wall 5
            [1.5, 2.0],  # past the occluding end by more than epsilon
            [1.08, 2.0],  # near the corner: nearest line (wall 6 at 0.08 vs wall 5 at 0.0)
            [1.02, 3.0],  # on wall 6
        ]
    )
    ids = points_explained_by_wall(hyp(w0, w1), pts, CFG)
    assert ids.tolist() == [5, -1, 5, -1, 5, 6]
    assert points_explained_by_wall(hyp(), pts, CFG).tolist() == [-1] * 6
    pts3 = np.column_stack([pts, np.ones(len(pts))])
    assert points_explained_by_wall(hyp(w0, w1), pts3, CFG).tolist() == ids.tolist()


@pytest.mark.parametrize(
    ("camera", "past", "explained"),
    [
        ((0.0, 0.0), 0.2, False),  # 1 m away, 0.2 m past the corner is beyond epsilon
        ((-6.0, 0.0), 0.2, True),  # the same end 6.3 m away: depth noise allows 0.49 m
        ((-6.0, 0.0), 0.7, False),  # ... but not 0.7 m (0.56 m allowed there)
    ],
)
def test_a_far_plane_end_past_a_corner_is_explained_within_its_depth_noise(
    camera: tuple[float, float], past: float, explained: bool
) -> None:
    """A side wall seen along its length towards a corner: its far end, at the range of the
    corner, is as uncertain as the depth there (epsilon_end_per_m2 * range^2)."""
    wall = horizontal(1, 1.0, -8.0, 0.0, I, D)  # ends at a corner at x = 0
    v = vf((-3.0, 1.0), (past, 1.0))
    cam = np.array(camera)
    pf = prepare_features([v], [], CFG, camera_xy=cam)
    e = explain_prepared(hyp(wall), pf, CFG)
    assert bool(e.v_explained[0]) is explained
    paper = prepare_features([v], [], LikelihoodConfig(epsilon_end_per_m2=0.0), camera_xy=cam)
    assert not explain_prepared(hyp(wall), paper, CFG).v_explained[0]


def test_a_point_set_s_seen_length_is_its_extent_along_its_main_axis() -> None:
    """Pooled coverage weighs a point set by its seen length: 2 m of points along a line at
    30 degrees measure 2 m (with 2 cm of scatter across it); a single point measures 0."""
    rng = np.random.default_rng(0)
    t = np.linspace(-1.0, 1.0, 200)
    line = np.column_stack([3.0 + t * np.cos(0.52), -1.0 + t * np.sin(0.52)])
    line += rng.normal(0.0, 0.01, line.shape) * np.array([-np.sin(0.52), np.cos(0.52)])
    xy = np.vstack([line, [[5.0, 5.0]]])
    owner = np.array([0] * 200 + [1])
    got = _spreads(xy, owner, np.array([200, 1]))
    assert got[0] == pytest.approx(2.0, abs=0.01)
    assert got[1] == 0.0

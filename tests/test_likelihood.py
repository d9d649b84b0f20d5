import itertools
import math
from dataclasses import replace

import numpy as np
import pytest

from psmscene.config import LikelihoodConfig, VisibilityConfig
from psmscene.frames import FrameFeatures, PointSetFeature, VerticalPlaneFeature
from psmscene.geometry import line_through
from psmscene.psm.explain import Explanation, explain, prepare_features
from psmscene.psm.likelihood import (
    accuracy,
    bayes_update,
    coverage,
    likelihood,
    normalise,
    prune,
    rms_error,
    simplicity,
)
from psmscene.psm.model import EndpointType, PSMHypothesis, Wall
from psmscene.psm.visibility import visible_walls

O = EndpointType.OCCLUDING
FOV = math.radians(57.0)
CFG = LikelihoodConfig()  # the paper's defaults
N_RAYS = VisibilityConfig().n_rays


def vf(p0: tuple[float, float], p1: tuple[float, float]) -> VerticalPlaneFeature:
    a, b = np.array(p0, float), np.array(p1, float)
    alpha, d = line_through(a, b)
    return VerticalPlaneFeature(alpha, d, a, b, np.zeros((0, 3), np.float32))


def ps(xy: tuple[float, float], rng: np.random.Generator, n: int = 300) -> PointSetFeature:
    pts = np.column_stack(
        [rng.normal(xy[0], 0.05, n), rng.normal(xy[1], 0.05, n), rng.uniform(0.1, 0.6, n)]
    ).astype(np.float32)
    return PointSetFeature(float(xy[0]), float(xy[1]), pts)


# ----------------------------------------------------------------------------- Fig. 4
# Camera at (0, -1) looking along +y. Four vertical-plane features about 4 m ahead: A and C
# on y = 3.0 (C tilted by 4 mm over its 0.7 m), B and D on y = 3.198 (D tilted by -4 mm).
FIG4_V = [
    vf((-1.55, 3.0), (-0.85, 3.0)),
    vf((-0.75, 3.198), (-0.05, 3.198)),
    vf((0.05, 3.0), (0.75, 3.004)),
    vf((0.85, 3.198), (1.55, 3.194)),
]
FIG4_CAMERA = np.array([0.0, -1.0])


def _on_feature(wall_id: int, v: VerticalPlaneFeature, margin: float = 0.04) -> Wall:
    u = (v.end - v.start) / v.length
    return Wall.through(wall_id, v.start - margin * u, v.end + margin * u, O, O)


FIG4_M = {
    # one wall through A and C: explains them (almost) perfectly, B and D are 0.198 m off
    "M1": PSMHypothesis(1, [Wall.through(0, (-1.8, 3.0), (1.8, 3.0), O, O)]),
    # one wall half-way: explains all four, each with an error of 0.099 m
    "M2": PSMHypothesis(2, [Wall.through(0, (-1.8, 3.099), (1.8, 3.099), O, O)]),
    # four walls, one on each feature
    "M3": PSMHypothesis(3, [_on_feature(i, v) for i, v in enumerate(FIG4_V)]),
}
# Fig. 4(f) of the paper
FIG4_TABLE = {
    "coverage": [0.50, 1.00, 1.00],
    "accuracy sigma=0.2": [1.00, 0.88, 1.00],
    "accuracy sigma=0.05": [1.00, 0.14, 1.00],
    "simplicity gamma=0": [0.50, 0.50, 0.50],
    "simplicity gamma=1": [0.88, 0.88, 0.27],
    "CASE 1": [0.25, 0.44, 0.50],
    "CASE 2": [0.44, 0.77, 0.27],
    "CASE 3": [0.25, 0.07, 0.50],
    "CASE 4": [0.44, 0.12, 0.27],
}
FIG4_CASES = {
    "CASE 1": (0.2, 0.0),
    "CASE 2": (0.2, 1.0),
    "CASE 3": (0.05, 0.0),
    "CASE 4": (0.05, 1.0),
}


def fig4_terms(sigma: float, gamma: float) -> list:
    cfg = LikelihoodConfig(sigma2=sigma**2, gamma=gamma, n_max=3.0)  # n_max = 3 as in Fig. 5
    pf = prepare_features(FIG4_V, [], cfg)
    out = []
    for h in FIG4_M.values():
        vis = visible_walls(h, FIG4_CAMERA, math.pi / 2, FOV, 8.0, N_RAYS)
        out.append(likelihood(h, pf, vis.count, cfg))
    return out


def test_fig4_geometry_is_as_the_paper_describes() -> None:
    terms = fig4_terms(0.2, 0.0)
    m1, m2, m3 = (t.explanation for t in terms)
    assert m1.v_explained.tolist() == [True, False, True, False]
    assert m1.v_error[m1.v_explained].max() < 0.005  # "perfectly"
    assert m2.v_explained.all() and np.all(m2.v_error < 0.1)
    assert terms[1].error == pytest.approx(0.099, abs=5e-4)
    assert m3.v_explained.all() and m3.v_error.max() < 1e-9
    assert m3.v_wall.tolist() == [0, 1, 2, 3]
    counts = [
        visible_walls(h, FIG4_CAMERA, math.pi / 2, FOV, 8.0, N_RAYS).count for h in FIG4_M.values()
    ]
    assert counts == [1, 1, 4]


def test_fig4_table() -> None:
    """Each term of Fig. 4(f) to two decimals. The paper's CASE rows are products of its
    two-decimal terms: with the exact terms, CASE 2 for M2 is 0.8847 * 0.8808 = 0.779, which
    the paper prints as 0.88 * 0.88 = 0.77 (no single RMS error gives 0.88 and 0.14 at
    sigma = 0.2 and 0.05 *and* 0.77, so the table cannot be matched more closely)."""
    rows = {
        "coverage": [t.coverage for t in fig4_terms(0.2, 0.0)],
        "accuracy sigma=0.2": [t.accuracy for t in fig4_terms(0.2, 0.0)],
        "accuracy sigma=0.05": [t.accuracy for t in fig4_terms(0.05, 0.0)],
        "simplicity gamma=0": [t.simplicity for t in fig4_terms(0.2, 0.0)],
        "simplicity gamma=1": [t.simplicity for t in fig4_terms(0.2, 1.0)],
    }
    for name, values in rows.items():
        assert [round(x, 2) for x in values] == FIG4_TABLE[name], name
    for name, (sigma, gamma) in FIG4_CASES.items():
        terms = fig4_terms(sigma, gamma)
        exact = [t.value for t in terms]
        for t in terms:
            assert t.value == pytest.approx(t.coverage * t.accuracy * t.simplicity)
        rounded = [
            round(round(t.coverage, 2) * round(t.accuracy, 2) * round(t.simplicity, 2), 2)
            for t in terms
        ]
        assert rounded == FIG4_TABLE[name], name
        assert exact == pytest.approx(FIG4_TABLE[name], abs=0.01), name
    # which hypothesis wins in each case, as the caption says
    best = {n: int(np.argmax([t.value for t in fig4_terms(*sg)])) for n, sg in FIG4_CASES.items()}
    assert best == {"CASE 1": 2, "CASE 2": 1, "CASE 3": 2, "CASE 4": 0}


# ----------------------------------------------------------------------------- Fig. 6
def test_fig6_partial_explanation_beats_a_mediocre_complete_one() -> None:
    """A wall at y = 2 seen behind clutter (a box face at y = 1.4 and two point sets)."""
    rng = np.random.default_rng(0)
    vertical = [
        vf((-1.5, 2.0), (-0.5, 2.0)),  # wall
        vf((0.8, 2.02), (1.5, 2.02)),  # wall, a little noisy
        vf((-0.3, 1.4), (0.3, 1.4)),  # front of a box
    ]
    point_sets = [ps((0.6, 1.5), rng), ps((-0.8, 1.3), rng)]
    feats = FrameFeatures(
        vertical, point_sets, np.zeros((1, 1), np.uint8), np.zeros((1, 1), np.int32), 2
    )
    m4 = PSMHypothesis(4, [Wall.through(0, (-3.0, 2.0), (3.0, 2.0), O, O)])
    m5 = PSMHypothesis(5, [Wall.through(0, (-3.0, 1.92), (3.0, 1.92), O, O)])
    cfg = LikelihoodConfig(sigma2=0.2**2)  # sigma = 0.2 as in the caption
    l4, l5 = (likelihood(h, feats, 1, cfg) for h in (m4, m5))
    assert l4.explanation.v_explained.tolist() == [True, True, False]
    assert not l4.explanation.c_explained.any()
    assert l5.explanation.v_explained.tolist() == [True, False, False]
    assert l4.value > l5.value
    off = replace(cfg, use_clutter=False)
    l4, l5 = (likelihood(h, feats, 1, off) for h in (m4, m5))
    assert l4.coverage == l5.coverage == 1.0
    assert l5.error < l4.error
    assert l5.value > l4.value


# ----------------------------------------------------------------------------- terms
def expl(v: list[bool], ev: list[float], c: list[bool], ec: list[float]) -> Explanation:
    nv, nc = len(v), len(c)
    return Explanation(
        np.array(v, bool),
        np.array(ev, float),
        np.where(v, 0, -1),
        np.zeros(nv, np.int64),
        np.array(c, bool),
        np.array(ec, float),
        np.where(c, 0, -1),
        np.zeros(nc, np.int64),
        np.ones(nc),
    )


def test_coverage_renormalises_a_missing_feature_kind() -> None:
    assert coverage(
        expl([True, False], [0, 0], [True, False, False], [0] * 3), CFG
    ) == pytest.approx(0.7 * 0.5 + 0.3 / 3)
    assert coverage(expl([True, False, True, False], [0] * 4, [], []), CFG) == pytest.approx(0.5)
    assert coverage(expl([], [], [True, False], [0, 0]), CFG) == pytest.approx(0.5)
    assert coverage(expl([], [], [], []), CFG) == 1.0


def test_rms_error_and_accuracy() -> None:
    e = expl([True, True, False], [0.03, 0.06, 0.5], [True], [0.09])
    expected = math.sqrt((0.7 * (0.03**2 + 0.06**2) + 0.3 * 0.09**2) / (0.7 * 2 + 0.3))
    assert rms_error(e, CFG) == pytest.approx(expected)
    assert accuracy(e, CFG) == pytest.approx(math.exp(-(expected**2) / (2 * 0.04)))
    none = expl([False], [0.01], [False], [0.01])
    assert math.isnan(rms_error(none, CFG)) and accuracy(none, CFG) == 0.0


def test_simplicity() -> None:
    cfg = LikelihoodConfig()
    assert simplicity(10, cfg) == pytest.approx(0.5)
    # the paper's footnote 6: one to five walls have similar simplicity
    values = [simplicity(n, cfg) for n in range(1, 6)]
    assert min(values) > 0.8 and max(values) - min(values) < 0.15
    assert all(a > b for a, b in itertools.pairwise(values))
    assert 0.0 <= simplicity(10**6, cfg) < 1e-12 and simplicity(-(10**6), cfg) == 1.0
    assert simplicity(7, replace(cfg, gamma=0.0)) == 0.5


def test_no_features_means_no_evidence_and_nothing_explained_means_zero() -> None:
    h = PSMHypothesis(0, [Wall.through(0, (-1, 2), (1, 2), O, O)])
    empty = prepare_features([], [], CFG)
    t = likelihood(h, empty, 1, CFG)
    assert (t.value, t.coverage, t.accuracy, t.simplicity, t.has_evidence) == (1, 1, 1, 1, False)
    t = likelihood(h, prepare_features([vf((-1, 5), (1, 5))], [], CFG), 1, CFG)
    assert t.value == 0.0 and t.coverage == 0.0 and t.accuracy == 0.0 and t.has_evidence


def test_bayes_update_and_prune() -> None:
    prior = np.log(np.full(3, 1 / 3))
    r = bayes_update(prior, np.array([0.2, 0.6, 0.0]))
    assert not r.all_zero
    np.testing.assert_allclose(np.exp(r.log_posterior), [0.25, 0.75, 0.0])
    assert r.log_posterior[2] == -np.inf
    # again: the dead one stays dead, the others keep being multiplied
    r2 = bayes_update(r.log_posterior, np.array([0.5, 0.5, 0.9]))
    np.testing.assert_allclose(np.exp(r2.log_posterior), [0.25, 0.75, 0.0])
    kept = bayes_update(np.array([-1.0, -2.0]), np.zeros(2))
    assert kept.all_zero
    np.testing.assert_allclose(np.exp(kept.log_posterior).sum(), 1.0)
    np.testing.assert_allclose(np.diff(kept.log_posterior), [-1.0])
    # tiny likelihoods do not underflow in log space
    r3 = bayes_update(np.zeros(2), np.array([1e-300, 1e-301]))
    np.testing.assert_allclose(np.exp(r3.log_posterior), [10 / 11, 1 / 11])
    with pytest.raises(ValueError, match="shapes"):
        bayes_update(np.zeros(2), np.zeros(3))
    lp = np.array([math.log(0.5), math.log(0.4999), math.log(1e-5), -np.inf])
    assert prune(lp, 1e-4).tolist() == [True, True, False, False]
    assert prune(np.full(2, -np.inf), 1e-4).tolist() == [False, False]


def test_normalise_keeps_the_dead_and_sums_to_one() -> None:
    lp = normalise(np.array([3.0, 1.0, -np.inf, 2.0]))
    assert lp[2] == -np.inf
    assert math.isclose(float(np.exp(lp).sum()), 1.0, rel_tol=1e-15)
    np.testing.assert_allclose(np.diff(lp[[0, 1]]), [-2.0])
    dead = np.full(2, -np.inf)
    assert normalise(dead).tolist() == dead.tolist()  # nothing alive: unchanged


def test_accuracy_takes_a_known_error_and_is_zero_without_one() -> None:
    e = expl([True, False], [0.05, 0.5], [True], [0.02])
    err = rms_error(e, CFG)
    assert accuracy(e, CFG, err) == accuracy(e, CFG) == math.exp(-(err * err) / (2 * CFG.sigma2))
    # explained features of a kind with zero weight: the error is undefined, accuracy 0
    only_v = expl([True], [0.05], [], [])
    assert accuracy(only_v, replace(CFG, w_v=0.0)) == 0.0


# ----------------------------------------------------------------------------- properties
def random_scene(rng: np.random.Generator) -> tuple[PSMHypothesis, list, list]:
    walls = []
    for i in range(rng.integers(0, 6)):
        p0 = rng.uniform(-4, 4, 2)
        p1 = p0 + rng.uniform(0.3, 4.0) * np.array(
            [math.cos(a := rng.uniform(0, np.pi)), math.sin(a)]
        )
        types = rng.choice(list(EndpointType), 2)
        walls.append(Wall.through(i, p0, p1, types[0], types[1]))
    vertical = []
    for _ in range(rng.integers(0, 8)):
        if walls and rng.random() < 0.7:  # near a wall
            w = walls[rng.integers(len(walls))]
            t0, t1 = w.extent
            t = np.sort(rng.uniform(t0 - 0.5, t1 + 0.5, 2))
            p = w.point(t) + rng.normal(0, 0.05, (2, 2))
        else:
            p = rng.uniform(-4, 4, (2, 2))
        if np.linalg.norm(p[1] - p[0]) > 0.05:
            vertical.append(vf(tuple(p[0]), tuple(p[1])))
    point_sets = [ps(tuple(rng.uniform(-4, 4, 2)), rng, 150) for _ in range(rng.integers(0, 5))]
    return PSMHypothesis(0, walls), vertical, point_sets


@pytest.mark.parametrize("use_clutter", [True, False])
def test_terms_are_probabilities(use_clutter: bool) -> None:
    rng = np.random.default_rng(0)
    cfg = LikelihoodConfig(use_clutter=use_clutter)
    for _ in range(300):
        h, vertical, point_sets = random_scene(rng)
        t = likelihood(
            h, prepare_features(vertical, point_sets, cfg), int(rng.integers(0, 12)), cfg
        )
        if not vertical and not point_sets:
            assert not t.has_evidence and t.value == 1.0
            continue
        for x in (t.coverage, t.accuracy, t.simplicity, t.value):
            assert 0.0 <= x <= 1.0
        assert t.value == pytest.approx(t.coverage * t.accuracy * t.simplicity)
        e = t.explanation
        n_expl = e.n_v_explained + e.n_c_explained
        assert t.has_evidence and math.isnan(t.error) == (n_expl == 0)
        if use_clutter:
            assert np.all(e.v_error[e.v_explained] < cfg.epsilon)
            assert np.all(e.c_error[e.c_explained] <= cfg.epsilon)
            assert t.error < cfg.epsilon or n_expl == 0
        else:
            assert t.coverage == 1.0 and e.v_explained.all() and e.c_explained.all()


def test_explaining_a_superset_never_lowers_coverage() -> None:
    rng = np.random.default_rng(0)
    for _ in range(500):
        nv, nc = rng.integers(0, 8), rng.integers(0, 8)
        ev, ec = rng.uniform(0, 0.1, nv), rng.uniform(0, 0.1, nc)
        va, ca = rng.random(nv) < 0.5, rng.random(nc) < 0.5
        vb, cb = va | (rng.random(nv) < 0.3), ca | (rng.random(nc) < 0.3)
        a = expl(va.tolist(), ev.tolist(), ca.tolist(), ec.tolist())
        b = expl(vb.tolist(), ev.tolist(), cb.tolist(), ec.tolist())
        assert coverage(b, CFG) >= coverage(a, CFG) - 1e-15


def test_a_wall_out_of_everyone_s_way_changes_nothing_but_simplicity() -> None:
    rng = np.random.default_rng(0)
    for _ in range(100):
        h, vertical, point_sets = random_scene(rng)
        if not vertical and not point_sets:
            continue
        pf = prepare_features(vertical, point_sets, CFG)
        more = h.copy()
        more.walls.append(Wall.through(99, (100.0, 100.0), (101.0, 103.0), O, O))
        a, b = explain(h, vertical, point_sets, CFG), explain(more, vertical, point_sets, CFG)
        assert a.v_explained.tolist() == b.v_explained.tolist()
        assert coverage(b, CFG) == coverage(a, CFG)
        ta, tb = likelihood(h, pf, 2, CFG), likelihood(more, pf, 3, CFG)
        assert tb.accuracy == ta.accuracy and tb.simplicity < ta.simplicity


def test_coverage_weighted_by_length_prefers_the_long_face() -> None:
    """With coverage_length_power = 1 a feature counts by its seen length: explaining a 3 m
    wall and not a 1 m pillar face is coverage 0.75; each counts 1 in the paper's eq. 5."""
    feats = [vf((0.0, 2.0), (3.0, 2.0)), vf((4.0, 1.0), (5.0, 1.0))]
    h = PSMHypothesis(0, [_on_feature(0, feats[0])], 0.0)
    by_length = LikelihoodConfig(coverage_length_power=1.0)
    by_count = LikelihoodConfig(coverage_length_power=0.0)
    assert likelihood(h, prepare_features(feats, [], by_length), 1, by_length).coverage == (
        pytest.approx(0.75)
    )
    assert likelihood(h, prepare_features(feats, [], by_count), 1, by_count).coverage == (
        pytest.approx(0.5)
    )


def test_pooled_coverage_weighs_a_point_set_by_its_length() -> None:
    """One small point set is w_c = 30 % of the paper's coverage whatever its size: a model
    that explains it (a wall's line run on past its corner) beats the one that explains a
    1.2 m side wall instead. Pooled over both kinds by seen length, the side wall counts
    for more than the 0.3 m point set; with no point sets it is the length-weighted share."""
    rng = np.random.default_rng(3)
    planes = [vf((0.0, 2.0), (5.0, 2.0)), vf((5.1, 2.0), (5.1, 3.2))]
    points = [ps((7.0, 2.0), rng)]
    run_on = PSMHypothesis(0, [Wall.through(0, (-0.1, 2.0), (7.5, 2.0), O, O)])
    corner = PSMHypothesis(
        1,
        [Wall.through(0, (-0.1, 2.0), (5.1, 2.0), O, O), Wall.through(1, (5.1, 2.0), (5.1, 3.3))],
    )
    paper = LikelihoodConfig(pooled_coverage=False)
    pooled = LikelihoodConfig(pooled_coverage=True)
    cov = {}
    for name, cfg in (("paper", paper), ("pooled", pooled)):
        pf = prepare_features(planes, points, cfg)
        cov[name] = [likelihood(h, pf, 1, cfg).coverage for h in (run_on, corner)]
    assert cov["paper"][0] > cov["paper"][1]  # the point set outweighs the side wall
    assert cov["pooled"][1] > cov["pooled"][0]  # the side wall outweighs the point set
    assert cov["pooled"][1] > 0.95
    pf = prepare_features(planes, [], pooled)
    assert likelihood(run_on, pf, 1, pooled).coverage == pytest.approx(5.0 / 6.2)


def test_a_weighted_update_is_the_same_observation_made_that_many_times() -> None:
    """A frame after lost ones weighs as the frames it stands for (gap_weight_max): the
    update with weight k is k updates with the same likelihoods."""
    prior = np.log(np.array([0.5, 0.3, 0.2]))
    lik = np.array([0.2, 0.6, 0.3])
    once = bayes_update(prior, lik, 3.0).log_posterior
    thrice = prior
    for _ in range(3):
        thrice = bayes_update(thrice, lik).log_posterior
    np.testing.assert_allclose(once, thrice, atol=1e-12)
    np.testing.assert_array_equal(bayes_update(prior, lik, 1.0).log_posterior,
                                  bayes_update(prior, lik).log_posterior)  # fmt: skip

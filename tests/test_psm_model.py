import json
import math

import numpy as np
import pytest

from psmscene.config import HypothesisConfig, VisibilityConfig
from psmscene.errors import InputError
from psmscene.geometry import along_line, signed_distance
from psmscene.io.psm_json import walls_from_json, walls_to_json
from psmscene.psm.model import (
    Endpoint,
    EndpointType,
    PSMHypothesis,
    Wall,
    WallSegment,
    is_physically_valid,
    validity_problems,
)

D, O, I = EndpointType.DIHEDRAL, EndpointType.OCCLUDING, EndpointType.INDEFINITE
VIS = VisibilityConfig()  # the defaults
_G = HypothesisConfig()
SIG = (_G.duplicate_angle_step, _G.duplicate_offset_step, _G.duplicate_t_step)


def corner() -> PSMHypothesis:
    """An L: wall 0 along y = 2 from x = -1 to the corner (2, 2), wall 1 along x = 2 down to
    y = -1, meeting at a dihedral corner."""
    w0 = Wall.through(0, (-1.0, 2.0), (2.0, 2.0), O, D)
    w1 = Wall.through(1, (2.0, 2.0), (2.0, -1.0), D, I)
    for w, other in ((w0, 1), (w1, 0)):
        for s in w.segments:
            for e in (s.start, s.end):
                if e.type is D:
                    e.partner = other
    return PSMHypothesis(7, [w0, w1], log_posterior=-1.5, parent=3, born=20)


def test_endpoint_types_are_the_contract_strings() -> None:
    assert [t.value for t in EndpointType] == ["dihedral", "occluding", "indefinite"]
    assert EndpointType("occluding") is O
    assert Endpoint(1.0, "indefinite").type is I  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        Endpoint(1.0, "door")  # type: ignore[arg-type]


def test_wall_through_and_helpers() -> None:
    w = Wall.through(4, (3.0, 1.0), (-1.0, 1.0), D, O)  # given end-first along the line
    assert w.segments[0].start.t < w.segments[0].end.t
    ends = w.endpoints_xy()
    assert ends.shape == (1, 2, 2)
    # types follow their points
    by_type = {w.segments[0].start.type: ends[0, 0], w.segments[0].end.type: ends[0, 1]}
    np.testing.assert_allclose(by_type[D], [3.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(by_type[O], [-1.0, 1.0], atol=1e-12)
    assert w.length == pytest.approx(4.0)
    t0, t1 = w.extent
    assert t1 - t0 == pytest.approx(4.0)
    tm = 0.5 * (t0 + t1)
    assert w.segment_containing(tm) == 0
    assert w.segment_containing(t1 + 0.05) is None
    assert w.segment_containing(t1 + 0.05, tol=0.1) == 0


def test_segment_containing_with_an_opening_and_indefinite_end() -> None:
    w = Wall(
        0,
        0.0,
        1.0,
        np.zeros((2, 2)),
        [
            WallSegment(Endpoint(-2.0, I), Endpoint(-0.5, O)),
            WallSegment(Endpoint(0.5, O), Endpoint(2.0, O)),
        ],
    )
    assert w.segment_containing(0.0) is None  # in the opening
    assert w.segment_containing(1.0) == 1
    assert w.segment_containing(-5.0) is None
    assert w.segment_containing(-5.0, open_indefinite=True) == 0
    assert w.length == pytest.approx(3.0)
    assert w.extent == (-2.0, 2.0)


def test_set_line_across_the_wrap_keeps_endpoints_on_the_map() -> None:
    w = Wall.through(0, (0.0, 1.0), (2.0, 1.0), O, I)  # alpha = pi/2
    before = {s.type: w.point(s.t) for s in (w.segments[0].start, w.segments[0].end)}
    # rotate the line slightly past pi/2 about the origin: normalisation flips direction
    w.set_line(w.alpha + 0.01, w.d)
    assert -math.pi / 2 < w.alpha <= math.pi / 2
    s = w.segments[0]
    assert s.start.t < s.end.t
    after = {e.type: w.point(e.t) for e in (s.start, s.end)}
    for typ in (O, I):
        assert np.linalg.norm(after[typ] - before[typ]) < 0.03  # moved by the tiny rotation


def test_copy_is_independent_and_signature_detects_duplicates() -> None:
    h = corner()
    c = h.copy()
    assert c.signature(*SIG) == h.signature(*SIG)
    assert (c.id, c.log_posterior, c.parent, c.born) == (7, -1.5, 3, 20)
    c.walls[0].segments[0].start.t += 1.0
    c.walls[1].cov[0, 0] = 5.0
    assert h.walls[1].cov[0, 0] == 0.0
    assert c.signature(*SIG) != h.signature(*SIG)
    # tiny numerical differences do not change the signature
    d = h.copy()
    d.walls[0].d += 1e-4
    assert d.signature(*SIG) == h.signature(*SIG)
    # wall order and ids do not matter
    e = h.copy()
    e.walls.reverse()
    e.walls[0].id = 99
    assert e.signature(*SIG) == h.signature(*SIG)
    assert h.wall(1) is h.walls[1]
    with pytest.raises(KeyError):
        h.wall(5)


def test_update_dihedral_endpoints_follows_the_corner() -> None:
    h = corner()
    w1 = h.wall(1)
    w1.set_line(w1.alpha, w1.d + 0.3)  # wall x = 2 moves to x = 2.3
    assert h.update_dihedral_endpoints() == 2
    w0 = h.wall(0)
    d0 = next(e for e in (w0.segments[0].start, w0.segments[0].end) if e.type is D)
    np.testing.assert_allclose(w0.point(d0.t), [2.3, 2.0], atol=1e-9)
    d1 = next(e for e in (w1.segments[0].start, w1.segments[0].end) if e.type is D)
    np.testing.assert_allclose(w1.point(d1.t), [2.3, 2.0], atol=1e-9)


def test_json_round_trip() -> None:
    h = corner()
    h.walls[0].cov = np.array([[1e-4, 2e-5], [2e-5, 3e-3]])
    h.walls[0].segments[0].start.var = 0.0025
    data = json.loads(json.dumps(walls_to_json(h.walls)))
    # the contract's keys are there
    seg = data[0]["segments"][0]
    assert set(seg) >= {"start", "start_type", "end", "end_type"}
    assert set(data[0]) >= {"id", "alpha", "d", "segments"}
    back = walls_from_json(data)
    assert len(back) == 2
    for a, b in zip(h.walls, back, strict=True):
        assert a.id == b.id
        assert a.alpha == pytest.approx(b.alpha) and a.d == pytest.approx(b.d)
        np.testing.assert_allclose(a.cov, b.cov)
        for sa, sb in zip(a.segments, b.segments, strict=True):
            for ea, eb in ((sa.start, sb.start), (sa.end, sb.end)):
                assert ea.t == pytest.approx(eb.t, abs=1e-12)
                assert (ea.type, ea.var, ea.partner) == (eb.type, eb.var, eb.partner)


def test_json_contract_example_and_partner_inference() -> None:
    data = [
        {
            "id": 3,
            "alpha": 1.5708,
            "d": 1.20,
            "segments": [
                # given end-first: the reader turns it round
                {
                    "start": [4.8, 1.2],
                    "start_type": "occluding",
                    "end": [0.4, 1.2],
                    "end_type": "dihedral",
                }
            ],
        },
        {
            "id": 5,
            "alpha": 0.0,
            "d": 0.4,
            "segments": [
                {
                    "start": [0.4, -2.0],
                    "start_type": "indefinite",
                    "end": [0.4, 1.2],
                    "end_type": "dihedral",
                }
            ],
        },
    ]
    walls = walls_from_json(data, "gt/psm.json")
    w3 = walls[0]
    s = w3.segments[0]
    assert s.start.t < s.end.t
    ends = {s.start.type: w3.point(s.start.t), s.end.type: w3.point(s.end.t)}
    np.testing.assert_allclose(ends[D], [0.4, 1.2], atol=1e-3)
    np.testing.assert_allclose(ends[O], [4.8, 1.2], atol=1e-3)
    dih3 = s.start if s.start.type is D else s.end
    assert dih3.partner == 5
    dih5 = next(e for e in (walls[1].segments[0].start, walls[1].segments[0].end) if e.type is D)
    assert dih5.partner == 3
    # points are projected on the (alpha, d) line
    assert abs(signed_distance(w3.alpha, w3.d, w3.endpoints_xy().reshape(-1, 2))).max() < 1e-9


@pytest.mark.parametrize(
    ("data", "problem"),
    [
        ({"walls": []}, "must be a list"),
        ([{"id": 1, "alpha": 0.0, "segments": []}], "missing 'd'"),
        ([{"id": 1, "alpha": "x", "d": 0.0, "segments": []}], "alpha must be a finite number"),
        ([{"id": -1, "alpha": 0.0, "d": 0.0, "segments": []}], "id must be an integer"),
        (
            [
                {
                    "id": 1,
                    "alpha": 0.0,
                    "d": 0.0,
                    "segments": [
                        {
                            "start": [0, 0],
                            "start_type": "door",
                            "end": [0, 1],
                            "end_type": "occluding",
                        }
                    ],
                }
            ],
            "start_type must be dihedral, occluding or indefinite",
        ),
        (
            [
                {"id": 1, "alpha": 0.0, "d": 0.0, "segments": []},
                {"id": 1, "alpha": 0.0, "d": 1.0, "segments": []},
            ],
            "ids must be unique",
        ),
    ],
)
def test_json_errors_name_the_file_and_problem(data: object, problem: str) -> None:
    with pytest.raises(InputError, match=problem) as info:
        walls_from_json(data, "gt/psm.json")
    assert str(info.value).startswith("gt/psm.json: ")


def test_validity_corner_and_t_junction_are_valid() -> None:
    h = corner()
    assert validity_problems(h, np.zeros(2), VIS) == []
    # T-junction: a wall ending on the middle of another
    t = PSMHypothesis(
        0,
        [Wall.through(0, (-2, 2), (2, 2), I, I), Wall.through(1, (0.5, 2), (0.5, 4), D, O)],
    )
    assert is_physically_valid(t, np.zeros(2), VIS)


def test_validity_rejects_crossings_clearance_degenerate_and_overlap() -> None:
    cross = PSMHypothesis(
        0, [Wall.through(0, (-2, 2), (2, 2), O, O), Wall.through(1, (0, 1), (0, 3), O, O)]
    )
    problems = validity_problems(cross, np.array([0.0, -1.0]), VIS)
    assert problems == ["walls 0 and 1 cross"]
    near = PSMHypothesis(0, [Wall.through(0, (-2, 0.15), (2, 0.15), O, O)])
    assert not is_physically_valid(near, np.zeros(2), VIS)
    assert is_physically_valid(near, np.array([0.0, -0.2]), VIS)
    degenerate = PSMHypothesis(0, [Wall.through(0, (1, 2), (1.005, 2), O, O)])
    assert not is_physically_valid(degenerate, np.zeros(2), VIS)
    overlap = PSMHypothesis(
        0, [Wall.through(0, (-2, 2), (1, 2), O, O), Wall.through(1, (0, 2.01), (2, 2.01), O, O)]
    )
    assert any("overlap" in p for p in validity_problems(overlap, np.zeros(2), VIS))
    unsorted = corner()
    w = unsorted.walls[0]
    t0 = w.extent[0]
    w.segments.append(WallSegment(Endpoint(t0 + 0.5, O), Endpoint(t0 + 1.0, O)))
    assert not is_physically_valid(unsorted, np.zeros(2), VIS)


def test_validity_random_walls_agree_with_brute_force() -> None:
    """Crossing detection against a direct segment-intersection test."""
    rng = np.random.default_rng(0)

    def segs_cross(a0, a1, b0, b1, tol=0.05) -> bool:
        da, db = a1 - a0, b1 - b0
        den = da[0] * db[1] - da[1] * db[0]
        if abs(den) < 1e-12:
            return False
        q = b0 - a0
        s = (q[0] * db[1] - q[1] * db[0]) / den
        u = (q[0] * da[1] - q[1] * da[0]) / den
        la, lb = np.linalg.norm(da), np.linalg.norm(db)
        return tol < s * la < la - tol and tol < u * lb < lb - tol

    for _ in range(100):
        pts = rng.uniform(-3, 3, size=(2, 2, 2))
        h = PSMHypothesis(0, [Wall.through(i, pts[i, 0], pts[i, 1], O, O) for i in range(2)])
        far = np.array([50.0, 50.0])
        expected = segs_cross(pts[0, 0], pts[0, 1], pts[1, 0], pts[1, 1])
        problems = [p for p in validity_problems(h, far, VIS) if "cross" in p]
        assert bool(problems) == expected
        # along_line keeps endpoints on the map
        w = h.walls[0]
        assert along_line(w.alpha, w.d, pts[0, :1]).shape == (1,)

import math

import numpy as np
from map_scenes import Surface, observe

from psmscene.config import Config
from psmscene.geometry import angle_difference
from psmscene.psm.floormap import FloorMap
from psmscene.psm.freespace import build_profile
from psmscene.psm.generate import (
    IdSource,
    combine,
    observed_walls,
    repair_violations,
    simple_hypotheses,
    stacked_walls,
    wall_candidates,
)
from psmscene.psm.model import EndpointType, PSMHypothesis, Wall
from psmscene.psm.refine import refine_hypothesis

CFG = Config()
G, FS, VIS = CFG.hypotheses, CFG.freespace, CFG.visibility
MAX_H = CFG.features.max_height
FOV = math.radians(57)


def _frame(surfaces, cam, heading):
    pts, feats = observe(surfaces, np.asarray(cam, float), heading)
    return build_profile(pts, np.asarray(cam, float), heading, FOV, CFG.freespace), feats


def _has_wall(h, alpha, d, tol_a=0.03, tol_d=0.05) -> bool:
    return any(
        angle_difference(w.alpha, alpha) < tol_a
        and abs(w.d * math.cos(w.alpha - alpha) - d) < tol_d
        for w in h.walls
    )


def test_corner_gives_a_dihedral_hypothesis() -> None:
    # walls y = 2 (x < 1.5) and x = 1.5 (y < 2) meeting at (1.5, 2); camera looks at the corner
    surfaces = [
        Surface(np.array([-4.0, 2.0]), np.array([1.5, 2.0]), 2.5),
        Surface(np.array([1.5, -4.0]), np.array([1.5, 2.0]), 2.5),
    ]
    profile, feats = _frame(surfaces, (0.0, 0.0), math.radians(50))
    cands = wall_candidates(feats, G, MAX_H)
    assert len(cands) == 2
    hyps = simple_hypotheses(cands, profile, None, IdSource(), 0, G, FS, VIS)
    corner = [h for h in hyps if len(h.walls) == 2]
    assert corner, "no two-wall hypothesis"
    h = corner[0]
    assert _has_wall(h, math.pi / 2, 2.0) and _has_wall(h, 0.0, 1.5)
    ends = [e for w in h.walls for s in w.segments for e in (s.start, s.end)]
    dihedral = [e for e in ends if e.type is EndpointType.DIHEDRAL]
    assert len(dihedral) == 2
    for w in h.walls:
        p = w.point(
            next(
                e.t for s in w.segments for e in (s.start, s.end) if e.type is EndpointType.DIHEDRAL
            )
        )
        assert np.hypot(p[0] - 1.5, p[1] - 2.0) < 0.03


def test_corridor_gives_a_parallel_pair_and_no_wall_across_it() -> None:
    surfaces = [
        Surface(np.array([-2.0, 1.0]), np.array([8.0, 1.0]), 2.5),
        Surface(np.array([-2.0, -1.0]), np.array([8.0, -1.0]), 2.5),
    ]
    profile, feats = _frame(surfaces, (0.0, 0.0), 0.0)
    hyps = simple_hypotheses(
        wall_candidates(feats, G, MAX_H), profile, None, IdSource(), 0, G, FS, VIS
    )
    pairs = [h for h in hyps if len(h.walls) == 2]
    assert any(_has_wall(h, math.pi / 2, 1.0) and _has_wall(h, math.pi / 2, -1.0) for h in pairs)
    # the two corridor walls can never be joined at a corner
    for h in hyps:
        for w in h.walls:
            assert all(
                e.type is not EndpointType.DIHEDRAL for s in w.segments for e in (s.start, s.end)
            )


def test_box_front_wall_is_rejected() -> None:
    # a box (0.6 m high) in front of a wall; the camera sees the wall above the box
    surfaces = [
        Surface(np.array([-0.5, 1.5]), np.array([0.5, 1.5]), 0.6),
        Surface(np.array([-4.0, 3.0]), np.array([4.0, 3.0]), 2.5),
    ]
    cam = np.zeros(2)
    pts, feats = observe(surfaces, cam, math.pi / 2)
    above = [[x, 3.0, z] for x in np.linspace(-1.0, 1.0, 600) for z in np.arange(0.7, 1.2, 0.05)]
    profile = build_profile(np.vstack([pts, above]), cam, math.pi / 2, FOV, CFG.freespace)
    hyps = simple_hypotheses(
        wall_candidates(feats, G, MAX_H), profile, None, IdSource(), 0, G, FS, VIS
    )
    assert hyps
    for h in hyps:
        assert not _has_wall(h, math.pi / 2, 1.5, tol_d=0.1), "a wall at the box front survived"
    assert any(_has_wall(h, math.pi / 2, 3.0) for h in hyps)


def test_seeing_through_a_wall_opens_a_doorway() -> None:
    walls_seen = [
        Surface(np.array([-4.0, 2.0]), np.array([-0.2, 2.0]), 2.5),
        Surface(np.array([0.7, 2.0]), np.array([4.0, 2.0]), 2.5),
    ]
    # a hypothesis made without seeing the doorway: one continuous wall
    profile0, feats0 = _frame(
        [Surface(np.array([-4.0, 2.0]), np.array([4.0, 2.0]), 2.5)], (0.0, 0.0), math.pi / 2
    )
    ids = IdSource()
    h = next(
        h
        for h in simple_hypotheses(
            wall_candidates(feats0, G, MAX_H), profile0, None, ids, 0, G, FS, VIS
        )
        if len(h.walls) == 1
    )
    profile1, _ = _frame(walls_seen, (0.0, 0.0), math.pi / 2)
    child = repair_violations(h, profile1, None, ids, 1, G, FS)
    assert child is not None
    w = child.walls[0]
    assert len(w.segments) == 2
    inner = [w.segments[0].end, w.segments[1].start]
    assert all(e.type is EndpointType.OCCLUDING for e in inner)
    xs = sorted(float(w.point(e.t)[0]) for e in inner)
    assert abs(xs[0] + 0.2) < 0.12 and abs(xs[1] - 0.7) < 0.12


def test_combine_adds_the_far_wall_with_corners() -> None:
    side = [
        Surface(np.array([-2.0, 1.0]), np.array([4.5, 1.0]), 2.5),
        Surface(np.array([-2.0, -1.0]), np.array([4.5, -1.0]), 2.5),
    ]
    far = Surface(np.array([4.5, -1.0]), np.array([4.5, 1.0]), 2.5)
    ids = IdSource()
    p0, f0 = _frame(side, (-1.0, 0.0), 0.0)  # far wall out of range
    parent = next(
        h
        for h in simple_hypotheses(wall_candidates(f0, G, MAX_H), p0, None, ids, 0, G, FS, VIS)
        if len(h.walls) == 2
    )
    p1, f1 = _frame([*side, far], (1.0, 0.0), 0.0)
    refine_hypothesis(parent, f1, parent.wall_ids(), p1, G, FS)  # as the filter does first
    simple = simple_hypotheses(wall_candidates(f1, G, MAX_H), p1, None, ids, 1, G, FS, VIS)
    children = [
        c for s in simple if (c := combine(parent, s, p1, None, ids, 1, G, FS, VIS)) is not None
    ]
    best = [c for c in children if len(c.walls) == 3 and _has_wall(c, 0.0, 4.5)]
    assert best
    c = best[0]
    n_dihedral = sum(
        e.type is EndpointType.DIHEDRAL
        for w in c.walls
        for s in w.segments
        for e in (s.start, s.end)
    )
    assert n_dihedral == 4


def test_pillar_faces_are_not_walls() -> None:
    # a 0.5 m square pillar against the wall y = 2 (its front face at y = 1.5): its faces are
    # short walls with both ends known, which the model leaves to clutter
    surfaces = [
        Surface(np.array([-4.0, 2.0]), np.array([-0.25, 2.0]), 2.5),
        Surface(np.array([0.25, 2.0]), np.array([4.0, 2.0]), 2.5),
        Surface(np.array([-0.25, 1.5]), np.array([0.25, 1.5]), 2.5),
        Surface(np.array([-0.25, 1.5]), np.array([-0.25, 2.0]), 2.5),
        Surface(np.array([0.25, 1.5]), np.array([0.25, 2.0]), 2.5),
    ]
    profile, feats = _frame(surfaces, (0.1, 0.0), math.pi / 2)
    hyps = simple_hypotheses(
        wall_candidates(feats, G, MAX_H), profile, None, IdSource(), 0, G, FS, VIS
    )
    assert any(_has_wall(h, math.pi / 2, 2.0) for h in hyps)
    assert not any(_has_wall(h, math.pi / 2, 1.5) for h in hyps)


def test_wardrobe_in_front_of_a_wall_is_not_a_wall() -> None:
    # a tall (2 m) wardrobe 0.4 m in front of the wall y = 2.5: its front can't be told from a
    # wall by what is seen above it, but a wall standing 0.4 m in front of another is furniture
    surfaces = [
        Surface(np.array([-4.0, 2.5]), np.array([4.0, 2.5]), 2.5),
        Surface(np.array([-1.5, 2.1]), np.array([-0.3, 2.1]), 2.4),
    ]
    profile, feats = _frame(surfaces, (0.0, 0.0), math.pi / 2)
    hyps = simple_hypotheses(
        wall_candidates(feats, G, MAX_H), profile, None, IdSource(), 0, G, FS, VIS
    )
    both = [h for h in hyps if _has_wall(h, math.pi / 2, 2.5) and _has_wall(h, math.pi / 2, 2.1)]
    assert not both
    assert any(_has_wall(h, math.pi / 2, 2.5) for h in hyps)


def test_wardrobe_beside_a_wall_end_is_not_a_wall() -> None:
    # the wall y = 2.5 is hidden behind the wardrobe from x = -0.3 on: its end there is
    # indefinite, so it may continue behind the wardrobe, which then stands in front of it
    surfaces = [
        Surface(np.array([-4.0, 2.5]), np.array([4.0, 2.5]), 2.5),
        Surface(np.array([-0.3, 2.1]), np.array([1.5, 2.1]), 2.4),
    ]
    profile, feats = _frame(surfaces, (0.0, 0.0), math.pi / 2)
    hyps = simple_hypotheses(
        wall_candidates(feats, G, MAX_H), profile, None, IdSource(), 0, G, FS, VIS
    )
    assert not [
        h for h in hyps if _has_wall(h, math.pi / 2, 2.5) and _has_wall(h, math.pi / 2, 2.1)
    ]


def test_pillar_side_abutting_a_wall_is_not_a_wall() -> None:
    from psmscene.psm.generate import is_short_and_bounded
    from psmscene.psm.model import Wall

    wall = Wall.through(0, np.array([4.2, -7.0]), np.array([4.2, 1.0]))
    side = Wall.through(
        1,
        np.array([3.7, -1.25]),
        np.array([4.2, -1.25]),
        EndpointType.OCCLUDING,
        EndpointType.INDEFINITE,
    )
    assert is_short_and_bounded(side, G, FS, [wall, side])
    assert not is_short_and_bounded(side, G, FS, [side])  # free end: may go on


def test_pillar_side_with_open_floor_beyond_is_not_a_wall() -> None:
    from psmscene.psm.floormap import FloorMap
    from psmscene.psm.generate import is_short_and_bounded
    from psmscene.psm.model import Wall

    wall = Wall.through(0, np.array([4.2, -7.0]), np.array([4.2, 1.0]))
    # the pillar's side y = -1.25 from x = 3.6 (end hidden: indefinite) to the wall
    side = Wall.through(
        1,
        np.array([3.6, -1.25]),
        np.array([4.2, -1.25]),
        EndpointType.INDEFINITE,
        EndpointType.INDEFINITE,
    )
    profile, _ = _frame(
        [Surface(np.array([4.2, -7.0]), np.array([4.2, 1.0]), 2.5)], (0.0, 3.0), 0.0
    )
    assert not is_short_and_bounded(side, G, FS, [wall, side], profile)  # nothing known yet
    floor = FloorMap(0.05, 2)
    rng = np.random.default_rng(0)
    floor.add(np.column_stack([rng.uniform(2.0, 3.5, 30000), rng.uniform(-2.0, -0.5, 30000)]))
    # floor was seen where the side would have to go on
    assert is_short_and_bounded(side, G, FS, [wall, side], profile, floor)


def test_wall_ids_never_recycle() -> None:
    """Corner partners and duplicate signatures key on wall ids: no wrap within a run."""
    ids = IdSource()
    walls = [ids.wall() for _ in range(70_000)]
    assert walls == list(range(70_000))  # monotone, unique past the old 65000 wrap
    late = IdSource(next_hypothesis=0, next_wall=2**40)
    assert [late.wall(), late.wall()] == [2**40, 2**40 + 1]
    hyps = [ids.hypothesis() for _ in range(3)]
    assert hyps == [0, 1, 2]


def test_a_wall_found_behind_a_parents_wall_replaces_it_as_furniture_in_front() -> None:
    # frame 0: a tall shelf face 0.42 m in front of the wall y = 1.1 hides it: the parent
    # takes the face (y = 0.68) for the wall; frame 1: the wall beyond the shelf is seen
    ids = IdSource()
    shelf = [Surface(np.array([2.5, 0.68]), np.array([3.9, 0.68]), 1.9)]
    profile0, feats0 = _frame(shelf, (0.0, 0.0), math.radians(20))
    parent = next(
        h
        for h in simple_hypotheses(
            wall_candidates(feats0, G, MAX_H), profile0, None, ids, 0, G, FS, VIS
        )
        if _has_wall(h, math.pi / 2, 0.68)
    )
    beyond = [Surface(np.array([3.0, 1.1]), np.array([8.0, 1.1]), 2.6)]
    profile1, feats1 = _frame(shelf + beyond, (3.0, 0.0), math.radians(15))
    simple = [
        h
        for h in simple_hypotheses(
            wall_candidates(feats1, G, MAX_H), profile1, None, ids, 1, G, FS, VIS
        )
        if _has_wall(h, math.pi / 2, 1.1)
    ]
    assert simple
    child = combine(parent, simple[0], profile1, None, ids, 1, G, FS, VIS)
    assert child is not None
    assert _has_wall(child, math.pi / 2, 1.1)
    assert not _has_wall(child, math.pi / 2, 0.68, tol_d=0.1)
    # the rule switched off: the child is rejected (stacked walls), as before
    g = Config().hypotheses
    g.furniture_in_front = False
    assert combine(parent, simple[0], profile1, None, ids, 1, g, FS, VIS) is None


def test_a_wall_cornered_with_furniture_goes_on_behind_it() -> None:
    # corridor-68 of the development range: the wall y = 1.1 and, at x = 4.3, the 0.6 m side
    # face of a wardrobe standing against it, taken at first for a jog (a corner). Once the
    # face is known for furniture, the wall runs on behind the wardrobe, out of sight: its
    # end there is indefinite (the next frame types it occluding if the camera sees past
    # it), not occluding as if the wall were seen to end at the wardrobe
    from psmscene.psm.generate import _drop_walls

    I, O, D = EndpointType.INDEFINITE, EndpointType.OCCLUDING, EndpointType.DIHEDRAL
    for g, kind in ((G, I), (Config().hypotheses, O)):
        if kind is O:
            g.furniture_corner_indefinite = False
        wall = Wall.through(0, (1.9, 1.1), (4.3, 1.1), I, D)
        side = Wall.through(2, (4.3, 1.1), (4.3, 0.5), D, I)
        (corner,) = [e for s in wall.segments for e in (s.start, s.end) if e.type is D]
        corner.partner = 2
        (other,) = [e for s in side.segments for e in (s.start, s.end) if e.type is D]
        other.partner = 0
        h = PSMHypothesis(0, [wall, side], 0.0)
        _drop_walls(h, {2}, g)
        assert [w.id for w in h.walls] == [0] and corner.type is kind and corner.partner is None
        assert abs(float(wall.point(corner.t)[0]) - 4.3) < 1e-9


def test_collinear_pieces_either_side_of_a_seen_through_gap_are_one_wall_with_an_opening() -> None:
    # the far side of a junction: wall x = 3.5 for |y| > 1.2, and the corridor beyond the gap
    # seen up to its end wall x = 6; the two pieces make one candidate line
    surfaces = [
        Surface(np.array([3.5, -2.4]), np.array([3.5, -1.2]), 2.5),
        Surface(np.array([3.5, 1.2]), np.array([3.5, 2.4]), 2.5),
        Surface(np.array([6.0, -1.2]), np.array([6.0, 1.2]), 2.5),
    ]
    profile, feats = _frame(surfaces, (0.0, 0.0), 0.0)
    cands = [c for c in wall_candidates(feats, G, MAX_H) if len(c.members) == 2]
    assert len(cands) == 1
    hyps = simple_hypotheses(cands, profile, None, IdSource(), 0, G, FS, VIS)
    assert len(hyps) == 1, "the line with its opening is consistent"
    (w,) = hyps[0].walls
    assert abs(w.d * math.cos(w.alpha) - 3.5) < 0.05
    assert len(w.segments) == 2
    inner = [w.segments[0].end, w.segments[1].start]
    assert all(e.type is EndpointType.OCCLUDING for e in inner)
    ys = sorted(abs(float(w.point(e.t)[1])) for e in inner)
    assert all(abs(y - 1.2) < 0.15 for y in ys)


def test_walls_either_side_of_a_seen_through_gap_are_not_stacked() -> None:
    # two walls nearly in line (x = 3.6 north of a corridor, x = 3.78 south of it) and the
    # corridor seen through the gap between them up to its end wall x = 6: neither open end
    # can run on across the gap, so neither stands in front of the other (no furniture)
    I = EndpointType.INDEFINITE
    north = Wall.through(0, (3.6, 0.97), (3.6, 1.7), I, I)
    south = Wall.through(1, (3.78, -1.9), (3.78, -0.85), I, I)
    cam = np.array([0.2, 0.0])
    h = PSMHypothesis(0, [north, south], 0.0)
    assert stacked_walls(h.walls, cam, G) == [0]  # without evidence the open ends may meet
    surfaces = [
        Surface(np.array([3.6, 0.97]), np.array([3.6, 1.7]), 2.5),
        Surface(np.array([3.78, -1.9]), np.array([3.78, -0.85]), 2.5),
        Surface(np.array([6.0, -0.85]), np.array([6.0, 0.97]), 2.5),
    ]
    profile, _ = _frame(surfaces, cam, 0.0)
    assert stacked_walls(h.walls, cam, G, None, FS, profile) == []


def test_parallel_walls_with_floor_seen_between_them_are_not_stacked() -> None:
    # nearly in line, open ends facing each other, floor seen across both lines between them
    I = EndpointType.INDEFINITE
    a = Wall.through(0, (3.0, -3.0), (3.0, -1.0), I, I)
    b = Wall.through(1, (2.8, 1.0), (2.8, 3.0), I, I)
    cam = np.array([0.0, 0.0])
    h = PSMHypothesis(0, [a, b], 0.0)
    assert stacked_walls(h.walls, cam, G) == [1]
    floor = FloorMap(FS.floor_cell, 1)
    xs, ys = np.meshgrid(np.arange(0.0, 4.0, 0.02), np.arange(-0.9, 0.9, 0.02))
    floor.add(np.stack([xs.ravel(), ys.ravel()], axis=1))
    assert stacked_walls(h.walls, cam, G, floor, FS) == []


def _with_opening(wall_id: int, y: float, x0: float, x1: float, x2: float, x3: float) -> Wall:
    """The wall y = ``y`` from x0 to x3 with an opening (occluding ends) from x1 to x2."""
    I, O = EndpointType.INDEFINITE, EndpointType.OCCLUDING
    w = Wall.through(wall_id, (x0, y), (x1, y), I, O)
    more = Wall.through(wall_id, (x2, y), (x3, y), O, I).segments[0]  # on the same line
    w.segments = sorted([*w.segments, more], key=lambda s: s.start.t)
    return w


def test_the_back_of_a_recess_is_not_a_wall_behind_furniture() -> None:
    # a corridor wall y = 1.57 with a recess from x = 5.4 to 7.6 whose back wall y = 2.2 is
    # seen through the opening (near-far-near): both are architecture, neither is furniture
    I = EndpointType.INDEFINITE
    side = _with_opening(0, 1.57, 2.7, 5.4, 7.6, 10.0)
    back = Wall.through(1, (6.1, 2.2), (7.6, 2.2), I, I)
    cam = np.array([2.0, 0.0])
    h = PSMHypothesis(0, [side, back], 0.0)
    assert stacked_walls(h.walls, cam, G) == []
    g = Config().hypotheses
    g.furniture_max_length = 100.0  # the near wall's 7.3 m alone would tell (a jog)
    assert stacked_walls(h.walls, cam, g) == []
    g.recess_not_stacked = False
    assert stacked_walls(h.walls, cam, g) == []  # the side is seen first, and is the longer
    g.recess_past_wall = False
    assert stacked_walls(h.walls, cam, g) == [0]  # the old rule: the near wall is furniture


def test_a_corridor_wall_seen_before_the_recess_past_its_end_is_not_furniture() -> None:
    # corridor-38 of the development range: the corridor wall y = -0.9 seen from x = 1.8 to
    # 4.0, then past its end the back y = -1.5 of a recess, seen from 5.2 to 6.1 at the edge
    # of the range (the corridor wall beyond the recess is out of range). The nearer line is
    # the longer and the one seen first: a wall with a recess, not a wardrobe before a wall.
    I = EndpointType.INDEFINITE
    wall = Wall.through(0, (1.8, -0.9), (4.0, -0.9), I, I)
    back = Wall.through(1, (5.2, -1.5), (6.1, -1.5), I, I)
    cam = np.array([1.6, 0.2])
    h = PSMHypothesis(0, [wall, back], 0.0)
    assert stacked_walls(h.walls, cam, G) == []
    g = Config().hypotheses
    g.recess_past_wall = False
    assert stacked_walls(h.walls, cam, g) == [0]  # the rule off: the wall is furniture


def _shelf_before_a_wall_end(
    side_to_y: float, joined: bool = True
) -> tuple[list[Wall], np.ndarray]:
    """The built-in corner at frame 18: a shelf face y = -0.62 seen from x = 1.4 to 2.5
    (its top out of view), past its end the wall y = -1.0 behind it seen from 2.65 to 3.6,
    where it meets (a dihedral corner; with ``joined`` False, both seen to 3.5 only and not
    joined) the wall x = 3.6, which runs from y = -1.0 to ``side_to_y``."""
    I, O, D = EndpointType.INDEFINITE, EndpointType.OCCLUDING, EndpointType.DIHEDRAL
    face = Wall.through(0, (1.4, -0.62), (2.5, -0.62), I, O)
    if not joined:
        wall = Wall.through(1, (2.65, -1.0), (3.5, -1.0), I, I)
        end = Wall.through(2, (3.6, -0.9), (3.6, side_to_y), I, I)
        return [face, wall, end], np.array([0.0, 0.0])
    wall = Wall.through(1, (2.65, -1.0), (3.6, -1.0), I, D)
    end = Wall.through(2, (3.6, -1.0), (3.6, side_to_y), D, I)
    for w, other in ((wall, 2), (end, 1)):  # Wall.through may run the line either way
        for e in (w.segments[0].start, w.segments[-1].end):
            if e.type is D:
                e.partner = other
    return [face, wall, end], np.array([0.0, 0.0])


def test_a_shelf_face_before_a_room_corner_is_furniture_not_a_wall_with_a_recess() -> None:
    # seen longer than the wall behind it, and before it: recess_past_wall alone takes the
    # wall for the back of a recess. But the wall meets, at its far end, the room's end
    # wall, which goes on 3 m past the face's line into the room: no recess closes there.
    walls, cam = _shelf_before_a_wall_end(3.0)
    assert stacked_walls(walls, cam, G) == [0]
    g = Config().hypotheses
    g.recess_must_close = False
    assert stacked_walls(walls, cam, g) == []
    # a hypothesis that leaves the corner open (both walls end short of it, indefinite)
    # holds the same furniture face (seed 5 of the built-in corner, frame 34)
    walls, cam = _shelf_before_a_wall_end(3.0, joined=False)
    assert stacked_walls(walls, cam, G) == [0]
    assert stacked_walls(walls, cam, g) == []
    # without the room's end wall nothing says the far wall is not a recess's back
    assert stacked_walls(walls[:2], cam, G) == []


def test_a_recess_closed_by_its_side_wall_is_still_a_recess() -> None:
    # the same lines, but the far wall's end meets a side that comes back only to the near
    # line (y = -0.62): the back of a recess past a corridor wall's end, not furniture
    walls, cam = _shelf_before_a_wall_end(-0.62)
    assert stacked_walls(walls, cam, G) == []
    walls, cam = _shelf_before_a_wall_end(-0.62, joined=False)
    assert stacked_walls(walls, cam, G) == []


def test_a_shelf_seen_after_its_wall_is_furniture_though_longer_than_the_wall_seen() -> None:
    # corridor-1 of the development range: the wall y = -0.95 seen from 1.45 to 3.1, then a
    # 1.86 m shelf face y = -0.54 standing against it: the wall is seen before the face, so
    # the face is furniture although it is seen over more length than the wall
    I = EndpointType.INDEFINITE
    wall = Wall.through(0, (1.45, -0.95), (3.1, -0.95), I, I)
    face = Wall.through(1, (3.14, -0.54), (5.0, -0.54), I, I)
    h = PSMHypothesis(0, [wall, face], 0.0)
    assert stacked_walls(h.walls, np.array([0.0, 0.0]), G) == [1]


def test_a_wardrobe_between_two_stretches_of_its_wall_is_still_furniture() -> None:
    # far-near-far: the wall y = -1.0 seen either side of a wardrobe face y = -0.57
    I = EndpointType.INDEFINITE
    wall = _with_opening(0, -1.0, 0.0, 3.1, 5.1, 8.0)
    face = Wall.through(1, (3.1, -0.57), (5.1, -0.57), I, I)
    h = PSMHypothesis(0, [wall, face], 0.0)
    assert stacked_walls(h.walls, np.array([1.0, 0.0]), G) == [1]


def test_a_face_seen_taller_than_furniture_is_no_furniture_in_front_of_a_wall() -> None:
    # far-near-far like the wardrobe above, but the near face was seen going on above the
    # tallest furniture (VerticalPlaneFeature.tall): a jog in the wall, not a wardrobe
    I = EndpointType.INDEFINITE
    wall = _with_opening(0, -1.0, 0.0, 3.1, 5.1, 8.0)
    face = Wall.through(1, (3.1, -0.57), (5.1, -0.57), I, I)
    face.tall_width = 2.0
    h = PSMHypothesis(0, [wall, face], 0.0)
    assert stacked_walls(h.walls, np.array([1.0, 0.0]), G) == []
    assert h.copy().walls[1].tall and h.copy().walls[1].tall_width == 2.0  # copies keep it
    g = Config().hypotheses
    g.tall_not_furniture = False
    assert stacked_walls(h.walls, np.array([1.0, 0.0]), g) == [1]
    # a floor-to-ceiling pillar's 0.5 m face is as tall, but narrower than a wall
    pillar = Wall.through(1, (3.85, -0.57), (4.35, -0.57), I, I)
    pillar.tall_width = 0.5
    h = PSMHypothesis(0, [wall, pillar], 0.0)
    assert stacked_walls(h.walls, np.array([1.0, 0.0]), G) == [1]


def test_a_pillar_face_on_a_shelf_front_line_lends_the_shelf_no_height() -> None:
    # corridor-1 of the development range with 30 % of its frames dropped: a 1.87 m shelf
    # front (top seen) and, 3 m further on its line, a floor-to-ceiling pillar's 0.5 m face,
    # both 0.43 m in front of the wall y = -1.0: one line, seen tall only over the pillar's
    # 0.5 m. The height is the pillar's, the width the shelf's: furniture, not a jog
    I = EndpointType.INDEFINITE
    wall = Wall.through(0, (1.6, -1.0), (8.4, -1.0), I, I)
    near = _with_opening(1, -0.57, 3.18, 5.04, 8.12, 8.63)
    near.tall_width = 0.51
    cam = np.array([0.0, 0.0])
    assert stacked_walls([wall, near], cam, G) == [1]
    g = Config().hypotheses
    g.tall_by_width = False  # the rule off: any tall member makes the whole line tall
    assert stacked_walls([wall, near], cam, g) == []
    near.tall_width = 1.87  # had the shelf front itself been seen tall: a jog in the wall
    assert stacked_walls([wall, near], cam, G) == []


def test_a_long_jog_in_a_wall_line_is_not_furniture() -> None:
    # the wall y = -1.0 up to x = 3, then (after a 0.45 m step in) y = -0.55 for 7 m: the near
    # stretch is far longer than furniture, so both are walls
    I = EndpointType.INDEFINITE
    far = Wall.through(0, (0.2, -1.0), (3.0, -1.0), I, I)
    near = Wall.through(1, (3.0, -0.55), (10.4, -0.55), I, I)
    h = PSMHypothesis(0, [far, near], 0.0)
    cam = np.array([0.0, 0.0])
    assert stacked_walls(h.walls, cam, G) == []
    g = Config().hypotheses
    g.furniture_max_length = 2.0
    near.segments[0].end.t = near.segments[0].start.t + 1.9  # a 1.9 m face: furniture
    assert stacked_walls(h.walls, cam, g) == [1]


def test_a_face_seen_close_in_front_of_its_wall_proposes_no_wall() -> None:
    # one frame sees the wall y = 1.1 and, further on, the face of a cupboard 0.5 m in front
    # of it, as tall as the room (its top unseen: the capped-plane rule cannot tell)
    wall = Surface(np.array([0.5, 1.1]), np.array([3.0, 1.1]), 2.6)
    face = Surface(np.array([3.0, 0.6]), np.array([4.6, 0.6]), 2.6)
    side = Surface(np.array([3.0, 0.6]), np.array([3.0, 1.1]), 2.6)
    profile, feats = _frame([wall, face, side], (0.0, 0.0), math.radians(15))
    cands = wall_candidates(feats, G, MAX_H)
    hyps = simple_hypotheses(cands, profile, None, IdSource(), 0, G, FS, VIS)
    assert any(_has_wall(h, math.pi / 2, 1.1) for h in hyps)
    assert not any(_has_wall(h, math.pi / 2, 0.6, tol_d=0.1) for h in hyps)
    g = Config().hypotheses
    g.furniture_candidates = False  # the rule off: the face is proposed as a wall too
    hyps = simple_hypotheses(cands, profile, None, IdSource(), 0, g, FS, VIS)
    assert any(_has_wall(h, math.pi / 2, 0.6, tol_d=0.1) for h in hyps)


def test_two_shelves_with_a_gap_are_furniture_though_they_span_more_than_one() -> None:
    # two shelf faces 0.45 m in front of the wall y = 1.0, 1.3 m and 0.7 m long with 1.1 m
    # between them: the line spans 3.1 m but no stretch of it is longer than furniture
    I = EndpointType.INDEFINITE
    wall = Wall.through(0, (-2.0, 1.0), (6.0, 1.0), I, I)
    shelves = _with_opening(1, 0.55, 0.0, 1.3, 2.4, 3.1)
    h = PSMHypothesis(0, [wall, shelves], 0.0)
    assert stacked_walls(h.walls, np.array([1.0, -1.0]), G) == [1]


def test_a_hypothesis_cannot_keep_a_furniture_face_by_leaving_out_the_wall_seen_beside_it() -> None:
    # corridor-49 of the development range: the wall y = -1.8 seen from x = 2 to 4.4, then a
    # cabinet standing 0.65 m out of it (front y = -1.15 from x = 4.4 to 5.1). A hypothesis
    # holding the front but not the wall passed the stacked-wall test (it compared only the
    # hypothesis's own walls) and won on coverage; the wall seen this frame now counts.
    surfaces = [
        Surface(np.array([2.0, -1.8]), np.array([4.4, -1.8]), 2.5),
        Surface(np.array([4.4, -1.8]), np.array([4.4, -1.15]), 2.5),
        Surface(np.array([4.4, -1.15]), np.array([5.1, -1.15]), 2.5),
    ]
    cam = np.array([0.0, 0.0])
    profile, feats = _frame(surfaces, cam, math.radians(-15))
    I = EndpointType.INDEFINITE
    front = Wall.through(0, (4.4, -1.15), (5.1, -1.15), I, I)
    seen = observed_walls(wall_candidates(feats, G, MAX_H), profile, G, FS, [front])
    assert len(seen) == 1  # only the plane that could stand behind the front is made
    assert abs(seen[0].d * math.cos(seen[0].alpha - math.pi / 2) + 1.8) < 0.05
    h = PSMHypothesis(0, [front], 0.0)
    assert repair_violations(h, profile, None, IdSource(), 1, G, FS) is None  # alone: kept
    child = repair_violations(h, profile, None, IdSource(), 1, G, FS, seen)
    assert child is not None and not child.walls  # against what the frame sees: furniture
    # the wall itself is the plane seen: never furniture in front of itself
    wall = Wall.through(1, (2.0, -1.8), (4.4, -1.8), I, I)
    keep = PSMHypothesis(1, [wall], 0.0)
    assert repair_violations(keep, profile, None, IdSource(), 1, G, FS, seen) is None


def test_a_short_plane_seen_past_a_walls_end_does_not_make_the_wall_furniture() -> None:
    # junction-7 of the development range: the corridor wall y = 0.64 seen from x = 3.6 to
    # 5.4 and, through the side corridor's opening before it, a 0.3 m face y = 1.35 (a
    # partition in the side corridor). The face is shorter than the wall: no proof that the
    # wall is furniture in front of it. A plane seen longer than the wall is (the box case).
    I = EndpointType.INDEFINITE
    wall = Wall.through(0, (3.6, 0.64), (5.4, 0.64), I, I)
    face = Wall.through(-1, (3.27, 1.35), (3.58, 1.35), I, I)
    cam = np.array([0.0, 0.0])
    assert stacked_walls([wall], cam, G, behind=[face]) == []
    longer = Wall.through(-1, (1.5, 1.35), (3.58, 1.35), I, I)
    assert stacked_walls([wall], cam, G, behind=[longer]) == [0]
    assert stacked_walls([wall], cam, G) == []  # alone it is never furniture


def test_a_new_wall_that_bounds_a_short_parent_wall_replaces_it() -> None:
    # room-3 of the development range: a wardrobe's 0.6 m side face y = 1.0 (x = 3.4 to 4.0)
    # held as a wall, its far end open; the wall x = 4.0 it stands against is found later.
    # The child with both is inconsistent (the face becomes short and bounded), so it was
    # rejected and the face kept the wall out; the child now drops the face instead.
    surfaces = [
        Surface(np.array([4.0, -2.0]), np.array([4.0, 2.0]), 2.5),
        Surface(np.array([3.4, 1.0]), np.array([4.0, 1.0]), 2.5),
    ]
    cam = np.array([0.0, 0.0])
    profile, _ = _frame(surfaces, cam, 0.0)
    I, O = EndpointType.INDEFINITE, EndpointType.OCCLUDING
    face = Wall.through(0, (3.4, 1.0), (4.0, 1.0), O, I)
    parent = PSMHypothesis(0, [face], 0.0)
    simple = PSMHypothesis(1, [Wall.through(1, (4.0, -2.0), (4.0, 2.0), I, I)], 0.0)
    ids = IdSource()
    ids.next_wall = 2
    child = combine(parent, simple, profile, None, ids, 1, G, FS, VIS)
    assert child is not None
    assert [w.id for w in child.walls] == [1]
    g = Config().hypotheses
    g.bounded_in_child = False  # the rule off: the child is rejected, the face stays
    assert combine(parent, simple, profile, None, IdSource(), 1, g, FS, VIS) is None


def test_the_side_of_a_recess_between_two_walls_is_a_wall() -> None:
    """A 0.37 m face between the wall y = 1.13 and the back of a recess at y = 1.5 (both
    seen well over a metre and taller than furniture) is the recess's side
    (``hypotheses.jog_sides``); a pillar's side between the wall and a 0.5 m front face stays
    a pillar face, and so does a cabinet's side whose 2 m front is seen topped."""
    from dataclasses import replace

    from psmscene.psm.generate import is_short_and_bounded

    d = EndpointType.DIHEDRAL
    wall = Wall.through(
        0, np.array([4.52, 1.13]), np.array([7.0, 1.13]), d, EndpointType.INDEFINITE
    )
    back = Wall.through(1, np.array([2.4, 1.5]), np.array([4.52, 1.5]), EndpointType.OCCLUDING, d)
    side = Wall.through(2, np.array([4.52, 1.13]), np.array([4.52, 1.5]), d, d)
    wall.tall_width, back.tall_width = 2.48, 2.12
    on, off = replace(G, jog_sides=True), replace(G, jog_sides=False)
    assert not is_short_and_bounded(side, on, FS, [wall, back, side])
    assert is_short_and_bounded(side, off, FS, [wall, back, side])
    front = Wall.through(3, np.array([4.52, 1.5]), np.array([5.02, 1.5]), d, d)
    front.tall_width = 0.5
    assert is_short_and_bounded(side, on, FS, [wall, front, side])
    cabinet = Wall.through(4, np.array([2.52, 1.5]), np.array([4.52, 1.5]), d, d)
    assert is_short_and_bounded(side, on, FS, [wall, cabinet, side])

import copy
import math
from dataclasses import replace

import numpy as np
from map_scenes import Surface, observe

from psmscene.config import Config
from psmscene.geometry import angle_difference
from psmscene.psm.filter import HypothesisFilter
from psmscene.psm.freespace import build_profile
from psmscene.psm.generate import duplicate_key
from psmscene.psm.model import EndpointType

FOV = math.radians(57)


def _corridor() -> list[Surface]:
    """A 2 m wide corridor along +x, a doorway x in [2.0, 2.9] on the left wall, far wall x = 6."""
    return [
        Surface(np.array([-4.0, 1.0]), np.array([2.0, 1.0]), 2.5),
        Surface(np.array([2.9, 1.0]), np.array([6.0, 1.0]), 2.5),
        Surface(np.array([-4.0, -1.0]), np.array([6.0, -1.0]), 2.5),
        Surface(np.array([6.0, -1.0]), np.array([6.0, 1.0]), 2.5),
    ]


def _run(cfg: Config, surfaces, poses):
    f = HypothesisFilter.from_config(cfg)
    step = None
    for i, (x, y, th) in enumerate(poses):
        step = f.step(i, *_frame(cfg, surfaces, (x, y, th)))
    return f, step


def _frame(cfg: Config, surfaces, pose):
    """The filter's input for one pose: features, point sets, profile, floor, heading, fov."""
    x, y, th = pose
    pts, feats = observe(surfaces, np.array([x, y]), th)
    prof = build_profile(pts, np.array([x, y]), th, FOV, cfg.freespace)
    return feats, [], prof, None, th, FOV


def _wall(h, alpha, d, tol_a=0.03, tol_d=0.06):
    for w in h.walls:
        if (
            angle_difference(w.alpha, alpha) < tol_a
            and abs(w.d * math.cos(w.alpha - alpha) - d) < tol_d
        ):
            return w
    return None


def test_corridor_map_has_side_walls_doorway_and_far_wall() -> None:
    cfg = Config()
    poses = [(-2.0 + 0.1 * i, 0.0, 0.0) for i in range(40)]  # 4 m along the corridor
    _, step = _run(cfg, _corridor(), poses)
    h = step.map_hypothesis
    left, right, far = _wall(h, math.pi / 2, 1.0), _wall(h, math.pi / 2, -1.0), _wall(h, 0.0, 6.0)
    assert left is not None and right is not None and far is not None, [
        (w.alpha, w.d) for w in h.walls
    ]
    assert len(h.walls) == 3
    # the doorway is an opening of the left wall with occluding endpoints near x = 2.0 and 2.9
    assert len(left.segments) == 2
    xs = sorted(float(left.point(e.t)[0]) for e in (left.segments[0].end, left.segments[1].start))
    assert abs(xs[0] - 2.0) < 0.15 and abs(xs[1] - 2.9) < 0.15
    assert left.segments[0].end.type is EndpointType.OCCLUDING
    # the far wall meets both side walls at dihedral corners
    types = [e.type for s in far.segments for e in (s.start, s.end)]
    assert types.count(EndpointType.DIHEDRAL) == 2
    assert step.hypotheses <= cfg.hypotheses.max_hypotheses


def test_the_cap_keeps_exactly_the_most_probable_survivors() -> None:
    """The same filter state stepped with an unbounded cap and with a small one: the small
    set is the top k of the large one by posterior, MAP first, renormalised."""
    cfg = Config()
    cfg.hypotheses = replace(cfg.hypotheses, max_hypotheses=10**6, prune_ratio=1e-12)
    poses = [(-2.0 + 0.1 * i, 0.0, 0.0) for i in range(21)]
    big, _ = _run(cfg, _corridor(), poses[:20])  # frame 20 generates children
    k = 3
    small = copy.deepcopy(big)
    small.params = replace(big.params, hypotheses=replace(cfg.hypotheses, max_hypotheses=k))
    frame = _frame(cfg, _corridor(), poses[20])
    big_step, small_step = big.step(20, *frame), small.step(20, *frame)
    assert big_step.hypotheses > k and small_step.hypotheses == k == len(small.hypotheses)
    lp_big = np.array([h.log_posterior for h in big.hypotheses])
    lp_small = np.array([h.log_posterior for h in small.hypotheses])
    assert np.all(np.diff(lp_big) <= 0) and np.all(np.diff(lp_small) <= 0)  # MAP first
    top = sorted(big.hypotheses, key=lambda h: -h.log_posterior)[:k]
    g = cfg.hypotheses
    assert [duplicate_key(h, g) for h in small.hypotheses] == [duplicate_key(h, g) for h in top]
    assert duplicate_key(small_step.map_hypothesis, g) == duplicate_key(big_step.map_hypothesis, g)
    for lp in (lp_big, lp_small):
        assert math.isclose(float(np.exp(lp).sum()), 1.0, rel_tol=1e-12)
    np.testing.assert_allclose(np.exp(lp_small), np.exp(lp_big[:k]) / np.exp(lp_big[:k]).sum())
    assert small_step.posterior == math.exp(lp_small[0]) > big_step.posterior


def test_a_child_made_twice_does_not_add_up_its_parents_probability() -> None:
    """Children start with their parent's probability: the same child from two simple
    hypotheses is one child (the more probable), and a child equal to a held hypothesis is
    not added, so copies never outweigh the parent they came from."""
    from psmscene.psm.model import PSMHypothesis, Wall

    f = HypothesisFilter.from_config(Config())
    held = PSMHypothesis(0, [Wall.through(0, (0.0, 2.0), (3.0, 2.0))], math.log(0.6))
    f.hypotheses = [held]
    same_as_held = PSMHypothesis(1, [Wall.through(5, (0.0, 2.0), (3.0, 2.0))], math.log(0.6))
    walls = [Wall.through(0, (0.0, 2.0), (3.0, 2.0)), Wall.through(1, (3.0, -1.0), (3.0, 2.0))]
    child_a = PSMHypothesis(2, [w.copy() for w in walls], math.log(0.6))
    child_b = PSMHypothesis(3, [w.copy() for w in walls], math.log(0.3))
    new = f._new_children([same_as_held, child_b, child_a])
    assert [h.id for h in new] == [2]


def _corridor_with_a_room_seen_through_a_doorway() -> list[Surface]:
    """A 2.4 m corridor along +x; the right wall has a doorway x in [2.4, 3.6] and through it
    the camera sees 0.8 m of the room's far side wall x = 4.6 (no corner with either corridor
    wall that a simple hypothesis could join)."""
    return [
        Surface(np.array([-1.0, 1.2]), np.array([8.0, 1.2]), 2.5),
        Surface(np.array([-1.0, -1.2]), np.array([2.4, -1.2]), 2.5),
        Surface(np.array([3.6, -1.2]), np.array([8.0, -1.2]), 2.5),
        Surface(np.array([4.6, -3.0]), np.array([4.6, -1.2]), 2.5),
    ]


def test_the_first_frame_models_every_wall_it_sees() -> None:
    """With ``first_children`` (on by default): simple hypotheses hold at most three walls,
    joined at corners; the first frame's MAP is their best child, tested on the same frame."""
    surfaces = _corridor_with_a_room_seen_through_a_doorway()
    base = Config()
    cfg = replace(base, hypotheses=replace(base.hypotheses, first_children=True))
    pts, feats = observe(surfaces, np.zeros(2), 0.0, max_range=6.0)
    assert any(abs(f.alpha) < 0.05 and abs(f.d - 4.6) < 0.05 for f in feats)  # it is seen
    prof = build_profile(pts, np.zeros(2), 0.0, FOV, cfg.freespace)
    step = HypothesisFilter.from_config(cfg).step(0, feats, [], prof, None, 0.0, FOV)
    h = step.map_hypothesis
    found = [_wall(h, math.pi / 2, 1.2), _wall(h, math.pi / 2, -1.2), _wall(h, 0.0, 4.6)]
    assert all(w is not None for w in found), [(w.alpha, w.d) for w in h.walls]
    paper = replace(cfg, hypotheses=replace(cfg.hypotheses, first_children=False))
    step = HypothesisFilter.from_config(paper).step(0, feats, [], prof, None, 0.0, FOV)
    assert len(step.map_hypothesis.walls) < 3  # simple hypotheses alone: a wall is missing


def _room_corner() -> list[Surface]:
    """A wall 3 m ahead (x = 3) and one 2.5 m to the left (y = 2.5) meeting at a corner."""
    return [
        Surface(np.array([3.0, -3.0]), np.array([3.0, 3.0]), 2.5),
        Surface(np.array([3.0, 2.5]), np.array([-3.0, 2.5]), 2.5),
    ]


def _first_frame_with_the_left_wall(keep: int, with_periods: bool) -> int | None:
    """Turn in place towards the left wall, 2.5 degrees a frame of the stream, the filter
    given every ``keep``-th frame; the first stream frame whose MAP has the left wall."""
    cfg = Config()
    f = HypothesisFilter.from_config(cfg)
    for i in range(0, 40, keep):
        periods = keep if with_periods and i else 1
        step = f.step(i, *_frame(cfg, _room_corner(), (0.0, 0.0, math.radians(2.5 * i))), periods)
        if _wall(step.map_hypothesis, math.pi / 2, 2.5) is not None:
            return i
    return None


def test_a_wall_coming_into_view_is_modelled_as_soon_when_frames_are_lost() -> None:
    """Lost frames count towards ``children_every`` (FrameClock periods): with every second
    or third frame of the stream lost, the wall that comes into view is in the MAP as soon
    (in stream frames, so in time) as with every frame; counting only the frames that arrive
    delays it."""
    clean = _first_frame_with_the_left_wall(1, True)
    assert clean is not None
    for keep in (2, 3):
        lossy = _first_frame_with_the_left_wall(keep, True)
        assert lossy is not None and lossy <= clean + keep - 1, (keep, lossy, clean)
        counted = _first_frame_with_the_left_wall(keep, False)
        assert counted is None or counted > lossy


def test_a_frame_without_depth_does_not_cancel_a_wanted_generation() -> None:
    """A long feature the MAP leaves unexplained asks for generation at once; a frame with
    no depth at all (a blackout) in between carries no evidence and does not cancel it."""
    cfg = Config()
    f = HypothesisFilter.from_config(cfg)
    f.step(0, *_frame(cfg, _room_corner(), (0.0, 0.0, 0.0)))
    f._wanted = True  # as after a frame whose MAP left a long feature unexplained
    pose = (0.0, 0.0, 0.0)
    *_, floor, th, fov = _frame(cfg, _room_corner(), pose)
    dark = build_profile(np.empty((0, 3)), np.zeros(2), th, fov, cfg.freespace)
    step = f.step(1, [], [], dark, floor, th, fov)
    assert step.map_terms is None and f._wanted
    f.step(2, *_frame(cfg, _room_corner(), pose))
    assert not f._wanted  # a frame that sees the walls decides again


def test_a_restart_forgets_the_walls_and_models_the_new_view_with_new_ids() -> None:
    """After ``restart`` (a new view) the set is empty and the next frame models the new
    view's walls alone, with ids the old view never used."""
    cfg = Config()
    f, step = _run(cfg, _corridor(), [(0.0, 0.0, 0.0), (0.1, 0.0, 0.0)])
    old = {w.id for h in f.hypotheses for w in h.walls}
    assert _wall(step.map_hypothesis, math.pi / 2, 1.0) is not None
    f.restart(2)
    assert f.hypotheses == [] and f.map.walls == []
    step = f.step(3, *_frame(cfg, _room_corner(), (0.0, 0.0, 0.0)))
    h = step.map_hypothesis
    assert _wall(h, 0.0, 3.0) is not None  # the new view's front wall
    assert _wall(h, math.pi / 2, 1.0) is None and _wall(h, math.pi / 2, -1.0) is None
    assert not old & {w.id for w in h.walls}

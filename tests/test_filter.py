import math

import numpy as np
from map_scenes import Surface, observe

from psmscene.config import Config
from psmscene.geometry import angle_difference
from psmscene.psm.filter import HypothesisFilter
from psmscene.psm.freespace import build_profile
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
    f = HypothesisFilter(cfg)
    step = None
    for i, (x, y, th) in enumerate(poses):
        pts, feats = observe(surfaces, np.array([x, y]), th)
        prof = build_profile(pts, np.array([x, y]), th, FOV, cfg.freespace)
        step = f.step(i, feats, [], prof, th, FOV)
    return f, step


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


def test_hypothesis_count_stays_bounded() -> None:
    cfg = Config()
    poses = [(0.05 * (i % 60), 0.0, 0.0) for i in range(150)]
    f = HypothesisFilter(cfg)
    counts = []
    for i, (x, y, th) in enumerate(poses):
        pts, feats = observe(_corridor(), np.array([x, y]), th)
        prof = build_profile(pts, np.array([x, y]), th, FOV, cfg.freespace)
        counts.append(f.step(i, feats, [], prof, th, FOV).hypotheses)
    assert max(counts) <= cfg.hypotheses.max_hypotheses

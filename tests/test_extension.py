import math

import numpy as np

from psmscene.psm.extension import extension_stops, open_cells, spans_of_cells, wall_extensions
from psmscene.psm.floormap import FloorMap
from psmscene.psm.model import Endpoint, EndpointType, PSMHypothesis, Wall, WallSegment


def _open_low(w: Wall) -> Wall:
    """``w`` with an indefinite first start and a dihedral last end."""
    s, e = w.segments[0], w.segments[-1]
    w.segments[0] = WallSegment(Endpoint(s.start.t, EndpointType.INDEFINITE), s.end)
    w.segments[-1] = WallSegment(w.segments[-1].start, Endpoint(e.end.t, EndpointType.DIHEDRAL))
    return w


def _along(w: Wall, xy: tuple[float, float]) -> float:
    return -math.sin(w.alpha) * xy[0] + math.cos(w.alpha) * xy[1]


def test_extension_stops_at_the_first_wall_its_line_meets() -> None:
    # the wall x = 3 from y = 1 to y = 6, open at y = 1; walls y = 0.5 and y = -1 cross x = 3
    w = _open_low(Wall.through(0, np.array([3.0, 1.0]), np.array([3.0, 6.0])))
    near = Wall.through(1, np.array([2.0, 0.5]), np.array([4.0, 0.5]))
    far = Wall.through(2, np.array([0.0, -1.0]), np.array([9.0, -1.0]))
    stops = extension_stops(PSMHypothesis(0, [w, near, far]))
    lo, hi = stops[0]
    assert w.segments[0].start.t < w.segments[0].end.t
    assert math.isclose(lo, _along(w, (3.0, 0.5)), abs_tol=1e-9)  # the nearer crossing
    assert hi == math.inf  # the end at y = 6 is dihedral: no extension there


def test_a_wall_the_line_misses_does_not_stop_it() -> None:
    w = _open_low(Wall.through(0, np.array([3.0, 1.0]), np.array([3.0, 6.0])))
    beside = Wall.through(1, np.array([4.0, 0.5]), np.array([6.0, 0.5]))  # ends short of x = 3
    parallel = Wall.through(2, np.array([5.0, -4.0]), np.array([5.0, 4.0]))
    assert extension_stops(PSMHypothesis(0, [w, beside, parallel]))[0] == (-math.inf, math.inf)


def test_floor_seen_on_both_sides_of_the_line_is_open() -> None:
    # floor seen on both sides of x = 3 for y in [-1, 0] only
    floor = FloorMap(0.05, 2)
    ys = np.arange(-1.0, 0.0, 0.01)
    pts = [np.column_stack([np.full_like(ys, x), ys]) for x in (2.8, 2.85, 3.15, 3.2)]
    floor.add(np.vstack(pts + pts))
    w = _open_low(Wall.through(0, np.array([3.0, 1.0]), np.array([3.0, 6.0])))
    cells = open_cells(PSMHypothesis(0, [w]), floor, 0.15)[0]
    assert not cells[1].any()  # the dihedral end is not extended
    t_end = w.segments[0].start.t
    k = np.flatnonzero(cells[0])
    centres = t_end - (k + 0.5) * floor.cell  # along-line coordinates of the open cells
    y = w.d * math.sin(w.alpha) + centres * math.cos(w.alpha)  # their y on the line x = 3
    assert len(k) >= 15 and y.min() >= -1.05 and y.max() <= 0.05


def test_without_a_floor_map_only_the_stops_apply() -> None:
    w = _open_low(Wall.through(0, np.array([3.0, 1.0]), np.array([3.0, 6.0])))
    ext = wall_extensions(PSMHypothesis(0, [w]), None, 0.15)
    assert ext.open_spans == {} and ext.stops == {0: (-math.inf, math.inf)}


def test_open_cells_make_merged_spans_past_each_end() -> None:
    cells = np.zeros((2, 10), dtype=bool)
    cells[0, 2:5] = True  # 0.10-0.25 m below the low end at t = 1
    cells[1, [0, 1, 7]] = True  # 0-0.10 and 0.35-0.40 m past the high end at t = 3
    spans = spans_of_cells(cells, 1.0, 3.0, 0.05)
    want = [(0.75, 0.9), (3.0, 3.1), (3.35, 3.4)]
    assert len(spans) == 3
    assert all(
        math.isclose(a, c) and math.isclose(b, d)
        for (a, b), (c, d) in zip(spans, want, strict=True)
    )


def test_stops_agree_with_segment_intersection_at_any_orientation() -> None:
    """The stop of each indefinite end is the nearest crossing, past that end, of its line
    with another wall's segment, found here by solving the two segments' equations."""
    from psmscene.geometry import point_on_line

    rng = np.random.default_rng(0)
    for _ in range(100):
        walls = [
            Wall.through(
                k,
                rng.uniform(-5, 5, 2),
                rng.uniform(-5, 5, 2),
                EndpointType.INDEFINITE,
                EndpointType.INDEFINITE,
            )
            for k in range(4)
        ]
        stops = extension_stops(PSMHypothesis(0, walls))
        for w in walls:
            t_lo, t_hi = w.segments[0].start.t, w.segments[-1].end.t
            p0, p1 = point_on_line(w.alpha, w.d, np.array([t_lo, t_hi]))
            u = (p1 - p0) / np.linalg.norm(p1 - p0)
            want = [-math.inf, math.inf]
            for o in walls:
                if o is w:
                    continue
                q0, q1 = point_on_line(
                    o.alpha, o.d, np.array([o.segments[0].start.t, o.segments[0].end.t])
                )
                a = np.column_stack([u, q0 - q1])
                if abs(np.linalg.det(a)) < 1e-12:
                    continue
                s, r = np.linalg.solve(a, q0 - p0)
                if 0.0 <= r <= 1.0 and t_lo + s < t_lo:
                    want[0] = max(want[0], t_lo + s)
                elif 0.0 <= r <= 1.0 and t_lo + s > t_hi:
                    want[1] = min(want[1], t_lo + s)
            for got, expected in zip(stops[w.id], want, strict=True):
                assert got == expected or math.isclose(got, expected, abs_tol=1e-6)

"""psm.passages: a wall line is parted where a passage opens off it, not at a doorway or a
niche."""

import numpy as np
import pytest

from psmscene.psm.generate import IdSource
from psmscene.psm.model import Endpoint, EndpointType, PSMHypothesis, Wall, WallSegment
from psmscene.psm.passages import PassageIds, parted_at_passages

D, O, I = EndpointType.DIHEDRAL, EndpointType.OCCLUDING, EndpointType.INDEFINITE
CAMERA = np.array([0.0, 0.0])  # in front of the wall line x = 3 (looking along +x)


def far_wall(gap: tuple[float, float]) -> Wall:
    """Wall on x = 3 with a gap in y between ``gap``; the camera is on its x < 3 side."""
    w = Wall.through(0, (3.0, -4.0), (3.0, gap[0]), I, O)
    s2 = Wall.through(0, (3.0, gap[1]), (3.0, 4.0), O, I).segments[0]
    w.segments.append(s2)
    w.sort_segments()
    return w


def side(wall_id: int, y: float, depth: float, far: EndpointType = I) -> Wall:
    """A wall on y = const from the far wall's line back to x = 3 + depth (behind it), its
    far end of type ``far`` (indefinite: not seen to end)."""
    w = Wall.through(wall_id, (3.0, y), (3.0 + depth, y), D, far)
    w.segments[0].start.partner = 0 if w.segments[0].start.t < w.segments[0].end.t else None
    return w


def parted(*walls: Wall) -> PSMHypothesis:
    return parted_at_passages(
        PSMHypothesis(0, list(walls)), CAMERA, PassageIds(IdSource(0, 100)), 1.0, 0.3, 0.3
    )


def test_a_corridor_opening_off_a_wall_parts_it_in_two() -> None:
    out = parted(far_wall((-1.0, 1.0)), side(1, -1.0, 3.0), side(2, 1.0, 3.0))
    lines = [w for w in out.walls if abs(w.alpha) < 0.1]  # the x = 3 pieces
    assert len(lines) == 2
    assert sorted(len(w.segments) for w in lines) == [1, 1]
    assert len({w.id for w in out.walls}) == 4  # every piece has an id of its own
    assert 0 in {w.id for w in lines}  # the first piece keeps the wall's id


@pytest.mark.parametrize(
    "others",
    [
        [],  # a doorway: nothing runs on behind its sides
        [side(1, -1.0, 0.5, D), side(2, 1.0, 0.5, D)],  # a niche 0.5 m deep, its back seen
        [side(1, -1.0, 0.2), side(2, 1.0, 0.2)],  # sides seen 0.2 m deep, not seen to end
    ],
)
def test_a_doorway_or_a_niche_does_not_part_the_wall(others: list[Wall]) -> None:
    out = parted(far_wall((-1.0, 1.0)), *others)
    lines = [w for w in out.walls if abs(w.alpha) < 0.1]
    assert len(lines) == 1 and len(lines[0].segments) == 2


def test_a_passage_seen_shallower_than_its_depth_parts_the_wall_if_its_sides_run_on() -> None:
    """Side walls seen 0.6 m deep that were not seen to end (the sensor's range ends there):
    a passage, not a niche (whose sides end at its back wall)."""
    out = parted(far_wall((-1.0, 1.0)), side(1, -1.0, 0.6), side(2, 1.0, 0.6))
    assert len([w for w in out.walls if abs(w.alpha) < 0.1]) == 2


def test_walls_running_on_in_front_of_the_line_do_not_part_it() -> None:
    """Side walls on the camera's side meet the wall at concave corners: no passage."""
    out = parted(far_wall((-1.0, 1.0)), side(1, -1.0, -2.5), side(2, 1.0, -2.5))
    assert len([w for w in out.walls if abs(w.alpha) < 0.1]) == 1


def test_piece_ids_are_stable_over_frames() -> None:
    ids = PassageIds(IdSource(0, 100))
    walls = [far_wall((-1.0, 1.0)), side(1, -1.0, 3.0), side(2, 1.0, 3.0)]
    a = parted_at_passages(PSMHypothesis(0, walls), CAMERA, ids, 1.0, 0.3)
    b = parted_at_passages(PSMHypothesis(0, walls), CAMERA, ids, 1.0, 0.3)
    assert [w.id for w in a.walls] == [w.id for w in b.walls]


def test_corner_partners_follow_the_piece_that_holds_the_corner() -> None:
    wall = far_wall((-1.0, 1.0))
    left, right = side(1, -1.0, 3.0), side(2, 1.0, 3.0)
    for w in (left, right):
        w.segments[0] = WallSegment(Endpoint(w.segments[0].start.t, D, 0.0, 0), w.segments[0].end)
    out = parted(wall, left, right)
    pieces = {w.id: w for w in out.walls if abs(w.alpha) < 0.1}
    for w in out.walls:
        if w.id in pieces:
            continue
        partner = w.segments[0].start.partner
        corner = w.point(w.segments[0].start.t)
        piece = pieces[partner]
        t = piece.along(corner[None, :])[0]
        assert (
            min(abs(t - s.start.t) for s in piece.segments) < 0.01
            or min(abs(t - s.end.t) for s in piece.segments) < 0.01
        )

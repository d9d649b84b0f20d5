"""Output wall ids (psm/labelids.py): stable, unique, inside the label range for any run length."""

from __future__ import annotations

import numpy as np

from psmscene.frames import MAX_WALL_ID
from psmscene.psm.labelids import WallLabelIds, relabelled
from psmscene.psm.model import Endpoint, EndpointType, PSMHypothesis, Wall, WallSegment


def test_ids_below_the_limit_are_kept() -> None:
    ids = WallLabelIds()
    assert [ids.get(k, live=[]) for k in (0, 7, 64999)] == [0, 7, 64999]
    assert ids.get(7, live=[]) == 7  # stable


def test_past_the_limit_a_wall_takes_a_retired_id_never_a_live_or_used_one() -> None:
    ids = WallLabelIds(limit=10)
    shown = {ids.get(k, live=[]) for k in (0, 1, 3)}  # walls 0, 1, 3 were in an output
    live = [2, 4, 11]  # walls still in some hypothesis (they may be output later)
    new = [ids.get(k, live) for k in (10, 11, 12)]
    assert new == [5, 6, 7]  # 0-4 used or live: the lowest retired ids
    assert len(set(new) | shown) == 6
    assert ids.get(2, live) == 2 and ids.get(4, live) == 4  # live walls keep their own
    assert ids.get(11, live) == 6  # stable


def test_a_long_run_stays_inside_the_label_range() -> None:
    """200000 walls allocated, a few shown at a time: every output id < MAX_WALL_ID,
    distinct walls get distinct output ids."""
    ids = WallLabelIds()
    seen: dict[int, int] = {}
    rng = np.random.default_rng(0)
    for start in range(0, 200_000, 1000):
        live = list(range(start, start + 1000))
        for k in rng.choice(live, 3, replace=False):
            seen[int(k)] = ids.get(int(k), live)
    values = list(seen.values())
    assert max(values) < MAX_WALL_ID
    assert len(set(values)) == len(values)


def test_relabelled_maps_walls_and_corner_partners() -> None:
    def wall(k: int, partner: int | None) -> Wall:
        seg = WallSegment(Endpoint(0.0, EndpointType.DIHEDRAL, partner=partner),
                          Endpoint(1.0, EndpointType.INDEFINITE))  # fmt: skip
        return Wall(k, 0.0, 1.0, segments=[seg])

    h = PSMHypothesis(0, [wall(70000, 70001), wall(70001, 70000)])
    ids = WallLabelIds().of_model(h, live=[70000, 70001])
    out = relabelled(h, ids)
    assert [w.id for w in out.walls] == [0, 1]
    assert [w.segments[0].start.partner for w in out.walls] == [1, 0]
    assert [w.id for w in h.walls] == [70000, 70001]  # the filter's own model is untouched

import math

import numpy as np

from psmscene.psm.floormap import FloorMap


def test_floor_seen_on_both_sides_means_open() -> None:
    rng = np.random.default_rng(0)
    fm = FloorMap(0.05, 2)
    # floor seen over x in [0, 3], y in [-1, 1] (a corridor), in several frames
    for _ in range(3):
        fm.add(np.column_stack([rng.uniform(0, 3, 20000), rng.uniform(-1, 1, 20000)]))
    # the line y = 0 across the corridor floor: open
    assert fm.open_across(math.pi / 2, 0.0, -2.5, -0.5, 0.15, 0.5)
    # the line y = 1 (the corridor wall): floor on one side only, not open
    assert not fm.open_across(math.pi / 2, 1.0, -2.5, -0.5, 0.15, 0.5)
    # beyond what was seen: not open
    assert not fm.open_across(math.pi / 2, 0.0, -6.0, -4.0, 0.15, 0.5)


def test_grid_grows_and_keeps_counts() -> None:
    fm = FloorMap(0.1, min_count=1)
    fm.add(np.array([[0.05, 0.05]]))
    fm.add(np.array([[10.05, -7.95]]))  # far away: the grid grows
    assert fm.seen(np.array([[0.05, 0.05], [10.05, -7.95], [5.0, 5.0]])).tolist() == [
        True,
        True,
        False,
    ]

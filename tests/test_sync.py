"""sync: which depth image belongs to a colour image when the two streams are out of step."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from psmscene.config import GridConfig
from psmscene.io.sequence import open_sequence
from psmscene.sync import LagVotes, realign, vote
from psmscene.synth.cache import cached_scene


def _frames():
    # 60 frames: from about frame 33 on, the corner's clutter gives depth edges to vote by
    return list(open_sequence(cached_scene("corner", seed=0, frames=60)))


def test_a_vote_needs_a_clear_winner() -> None:
    assert vote([1.0, 2.0, 1.0]) == 0
    assert vote([3.0, 2.0, 1.0]) == -1
    assert vote([1.0, 1.0, 1.0]) is None  # a frozen or still camera: no evidence
    assert vote([1.0, 1.02, 0.5]) is None  # within the margin
    assert vote([float("nan"), 1.0, 2.0]) == 1  # a missing score does not compete
    assert vote([float("nan"), 1.0, float("nan")]) is None


def test_the_lag_changes_only_on_a_clear_majority_of_recent_votes() -> None:
    v = LagVotes(window=30, min_votes=15, ratio=2.0)
    for _ in range(20):
        v.add(0)
    for _ in range(14):
        assert v.add(-1) == 0  # 14 votes: not enough
    assert v.add(-1) == 0  # 15 votes but 15 of 0 remain in the window: not twice as many
    for _ in range(4):
        assert v.add(-1) == 0  # 19 against 11 of the last 30
    assert v.add(-1) == -1  # 20 against 10
    assert v.add(None) == -1  # no evidence changes nothing


def test_depth_one_frame_late_is_paired_with_its_colour_image() -> None:
    frames = _frames()
    # the driver lists the depth image of frame i + 1 with colour image i
    late = [replace(f, depth=frames[i + 1].depth) for i, f in enumerate(frames[:-1])]
    changes: list[tuple[int, int]] = []
    out = list(realign(late, GridConfig(), changes))
    assert [f.stem for f in out] == [f.stem for f in late]  # every frame, in order
    fixed = [i for i, f in enumerate(out) if np.array_equal(f.depth, frames[i].depth)]
    assert fixed and fixed == list(range(fixed[0], len(out)))  # from the decision on
    assert fixed[0] <= 52
    # the switch is reported (the run summary says so): one change, to the previous slot
    assert changes == [(out[fixed[0]].index, -1)]
    # in step: unchanged; and a frozen camera (the same images) gives no evidence
    assert all(a is b for a, b in zip(realign(frames, GridConfig()), frames, strict=True))
    frozen = [replace(frames[3], index=f.index, stem=f.stem) for f in frames]
    assert all(np.array_equal(a.depth, frames[3].depth) for a in realign(frozen, GridConfig()))
    off = GridConfig(sync_window=0)
    assert all(a is b for a, b in zip(realign(late, off), late, strict=True))

"""sync: which depth image belongs to a colour image when the two streams are out of step."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from psmscene.config import GridConfig
from psmscene.frames import CameraIntrinsics, Frame
from psmscene.io.sequence import open_sequence
from psmscene.sync import LagVotes, alignment, colour_gradient, depth_edges, realign, vote
from psmscene.synth.cache import cached_scene


def _frames():
    # 60 frames: from about frame 33 on, the corner's clutter gives depth edges to vote by
    return list(open_sequence(cached_scene("corner", seed=0, frames=60)))


def _panning(n: int, px_per_frame: float) -> list[Frame]:
    """``n`` frames of four near panels (1 m) before a far wall (3 m) whose boundaries move
    ``px_per_frame`` to the right per frame: colour antialiased by pixel coverage, depth by
    pixel centre, as a renderer (or a registered sensor) gives them."""
    w, h = 320, 240
    cam = CameraIntrinsics(w, h, 300.0, 300.0, w / 2 - 0.5, h / 2 - 0.5, 1000.0)
    x = np.arange(w) + 0.5
    frames = []
    for i in range(n):
        starts = np.array([30.0, 110.0, 190.0, 270.0]) + px_per_frame * i
        cover = np.zeros(w)
        near = np.zeros(w, dtype=bool)
        for b in starts:
            cover += np.clip(np.minimum(x + 0.5 - b, b + 40 - (x - 0.5)), 0, 1)
            near |= (x >= b) & (x < b + 40)
        grey = np.round(40 + 170 * np.clip(cover, 0, 1)).astype(np.uint8)
        rgb = np.repeat(np.repeat(grey[None, :, None], h, 0), 3, 2)
        depth = np.repeat(np.where(near, 1.0, 3.0).astype(np.float32)[None, :], h, 0)
        frames.append(Frame(i, f"{i}", i / 30, rgb, depth, cam))
    return frames


@pytest.mark.parametrize("speed", [0.7, 1.3, 2.0])
def test_slowly_moving_edges_keep_in_step_streams_and_find_late_depth(speed: float) -> None:
    # Edges marked on one side of each depth jump sat half a pixel off their boundary: at
    # these speeds in-step streams were switched out of step (0.7, 1.3 px a frame) and
    # depth one frame late was never found in 60 frames.
    frames = _panning(60, speed)
    changes: list[tuple[int, int]] = []
    assert all(a is b for a, b in zip(realign(frames, GridConfig(), changes), frames, strict=True))
    assert changes == []
    late = [replace(f, depth=frames[i + 1].depth) for i, f in enumerate(frames[:-1])]
    out = list(realign(late, GridConfig(), changes))
    assert len(changes) == 1 and changes[0][1] == -1 and changes[0][0] <= 50
    assert all(np.array_equal(f.depth, frames[f.index].depth) for f in out[changes[0][0] :])


def test_a_vote_needs_fifty_depth_jumps() -> None:
    # a step between a near and a far surface over ``rows`` half-resolution rows (no
    # readings elsewhere): two edge pixels per jump
    def score(rows: int) -> float:
        depth = np.zeros((240, 320), dtype=np.float32)
        depth[: 2 * rows, :160] = 3.0
        depth[: 2 * rows, 160:] = 1.0
        edges = depth_edges(depth)
        assert int(edges.sum()) == 2 * rows
        return alignment(colour_gradient((depth * 60).astype(np.uint8)), edges)

    assert np.isnan(score(49))  # 49 jumps: no vote
    assert score(50) > 0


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
    assert fixed[0] <= 55
    # the switch is reported (the run summary says so): one change, to the previous slot
    assert changes == [(out[fixed[0]].index, -1)]
    # in step: unchanged; and a frozen camera (the same images) gives no evidence
    assert all(a is b for a, b in zip(realign(frames, GridConfig()), frames, strict=True))
    frozen = [replace(frames[3], index=f.index, stem=f.stem) for f in frames]
    assert all(np.array_equal(a.depth, frames[3].depth) for a in realign(frozen, GridConfig()))
    off = GridConfig(sync_window=0)
    assert all(a is b for a, b in zip(realign(late, off), late, strict=True))

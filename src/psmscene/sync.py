"""Colour and depth out of step: which depth image belongs to a colour image (issue 11).

A driver can list a depth image with the stamp of the colour image before or after the one
it was taken with (a dropped or doubled frame in one stream), and the stamps then say the
pair is simultaneous when it is not. The images themselves say otherwise: depth edges (a
jump of ``EDGE_JUMP`` of the depth between neighbouring pixels) lie on colour edges in the
image taken at the same instant, and off them, by the motion between frames, in the others.
Both pixels of a jump are edge pixels, so an edge lies centred on the boundary, where the
colour gradient peaks. (Marking only the pixel left of or above a jump put every edge half a
pixel to one side of its boundary; a camera whose boundaries moved that way then found the
next frame's edges on the gradient peak, and in step streams were switched out of step:
development corridor-18 -3.1 / -3.1 points.)

:func:`realign` votes, for every colour frame of a moving camera, for the depth image among
those listed with the previous, the same and the next colour frame whose edges fall on the
strongest colour gradient (a vote only when one is ``VOTE_MARGIN`` better than the others:
a still or frozen camera gives no evidence). The stream's lag is switched from the current
one to another when, among the last ``grid.sync_window`` votes, that one has at least
``grid.sync_min_votes`` and ``grid.sync_ratio`` times the current one's; from then on each
colour image is paired with the depth image that lag names. The decision is the stream's,
not the frame's: a lag is a property of the driver, and one frame's vote is noisy. The
frames come out one frame late (the next depth image must be seen first).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Iterator
from dataclasses import replace

import cv2
import numpy as np

from psmscene.config import GridConfig
from psmscene.frames import Frame
from psmscene.jit import nb

#: a depth edge: neighbouring readings differ by more than this share of the depth
EDGE_JUMP = 0.1
#: a vote needs the best alignment this much (relative) above the second best
VOTE_MARGIN = 0.08
#: fewer depth-edge pixels than this (on the half-resolution grid; two per depth jump,
#: so 50 jumps): no vote
MIN_EDGE_PIXELS = 100


def depth_edges(depth: np.ndarray) -> np.ndarray:
    """(h, w) bool on the half-resolution grid: pixels at a depth edge (module doc)."""
    return _edges(np.asarray(depth, dtype=np.float32)[::2, ::2], np.float32(EDGE_JUMP))


@nb.njit(cache=True)
def _edges(z: np.ndarray, jump: np.float32) -> np.ndarray:
    """Both pixels of every pair of horizontal or vertical neighbours with readings that
    differ by more than ``jump`` times the smaller of the two (float32 throughout)."""
    h, w = z.shape
    edge = np.zeros((h, w), dtype=np.bool_)
    for i in range(h):
        for j in range(w):
            a = z[i, j]
            if not a > 0:
                continue
            if j + 1 < w:
                b = z[i, j + 1]
                if b > 0 and abs(a - b) > jump * min(a, b):
                    edge[i, j] = True
                    edge[i, j + 1] = True
            if i + 1 < h:
                b = z[i + 1, j]
                if b > 0 and abs(a - b) > jump * min(a, b):
                    edge[i, j] = True
                    edge[i + 1, j] = True
    return edge


def colour_gradient(image: np.ndarray) -> np.ndarray:
    """(h, w) float32 gradient magnitude of the grey image (``Frame.grey``, or an RGB image
    converted) on the half-resolution grid (the grey image is subsampled before it is made
    float: a quarter of the conversion)."""
    grey = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    g = grey[::2, ::2].astype(np.float32)
    return cv2.magnitude(cv2.Sobel(g, cv2.CV_32F, 1, 0), cv2.Sobel(g, cv2.CV_32F, 0, 1))


def alignment(gradient: np.ndarray, edges: np.ndarray) -> float:
    """Mean colour gradient on the depth edges (NaN with too few edges or another shape)."""
    if edges.shape != gradient.shape or int(np.count_nonzero(edges)) < MIN_EDGE_PIXELS:
        return float("nan")
    return float(gradient[edges].mean())


def vote(scores: list[float]) -> int | None:
    """The lag (-1, 0, +1) of the best of three alignment scores, or None when it is not
    ``VOTE_MARGIN`` better than each of the others (missing scores do not compete)."""
    ok = [(s, lag) for s, lag in zip(scores, (-1, 0, 1), strict=True) if s == s]
    if len(ok) < 2:
        return None
    ok.sort(reverse=True)
    best, second = ok[0][0], ok[1][0]
    return ok[0][1] if best > (1.0 + VOTE_MARGIN) * second else None


class LagVotes:
    """The stream's colour-to-depth lag from the frames' votes (module doc)."""

    def __init__(self, window: int, min_votes: int, ratio: float) -> None:
        self.votes: deque[int] = deque(maxlen=max(1, int(window)))
        self.min_votes = int(min_votes)
        self.ratio = float(ratio)
        self.lag = 0

    def add(self, lag: int | None) -> int:
        """Count one frame's vote (None: no evidence); the stream's lag after it."""
        if lag is not None:
            self.votes.append(lag)
            count = {k: self.votes.count(k) for k in (-1, 0, 1)}
            for k in (-1, 0, 1):
                if (
                    k != self.lag
                    and count[k] >= self.min_votes
                    and count[k] >= self.ratio * count[self.lag]
                ):
                    self.lag = k
                    break
        return self.lag


def realign(
    frames: Iterable[Frame], cfg: GridConfig, changes: list[tuple[int, int]] | None = None
) -> Iterator[Frame]:
    """The frames with each colour image paired with the depth image the stream's lag
    names (module doc); unchanged while the lag is 0, and with ``grid.sync_window`` 0.
    ``changes`` (if given) collects (frame index, new lag) each time the lag changes, so
    the run can say so."""
    if cfg.sync_window <= 0:
        yield from frames
        return
    votes = LagVotes(cfg.sync_window, cfg.sync_min_votes, cfg.sync_ratio)
    prev: tuple[Frame, np.ndarray] | None = None
    cur: tuple[Frame, np.ndarray] | None = None
    for frame in frames:
        nxt = (frame, depth_edges(frame.depth))
        if cur is not None:
            yield _emit(prev, cur, nxt, votes, changes)
        prev, cur = cur, nxt
    if cur is not None:
        yield _emit(prev, cur, None, votes, changes)


def _emit(
    prev: tuple[Frame, np.ndarray] | None,
    cur: tuple[Frame, np.ndarray],
    nxt: tuple[Frame, np.ndarray] | None,
    votes: LagVotes,
    changes: list[tuple[int, int]] | None = None,
) -> Frame:
    frame = cur[0]
    # neighbours only when they are the adjacent frames of the same camera
    before = prev if prev is not None and prev[0].index == frame.index - 1 else None
    after = nxt if nxt is not None and nxt[0].index == frame.index + 1 else None
    before = before if before is not None and before[0].camera == frame.camera else None
    after = after if after is not None and after[0].camera == frame.camera else None
    if before is not None and after is not None:
        grad = colour_gradient(frame.grey)
        lag = votes.lag
        votes.add(vote([alignment(grad, x[1]) for x in (before, cur, after)]))
        if changes is not None and votes.lag != lag:
            changes.append((frame.index, votes.lag))
    partner = {-1: before, 0: cur, 1: after}[votes.lag]
    if partner is None or partner is cur:
        return frame
    return replace(frame, depth=partner[0].depth)

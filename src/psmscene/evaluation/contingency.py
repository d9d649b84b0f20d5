"""The pixel counts a frame's score is made of (CONTRACT.md section 3), in two passes over the
label images instead of a dozen array operations (issue 13: scoring was 4 ms a frame,
0.1 s of a built-in scene's run). Integer counts: the same as the array formulation of
:func:`psmscene.evaluation.scores.frame_accuracy` had, exactly (tests/test_contingency.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from psmscene.frames import CLUTTER, WALL_BASE
from psmscene.jit import nb

_VALUES = 1 << 16  # uint16 labels


@dataclass(frozen=True, slots=True)
class LabelTally:
    """Counts of one predicted label image against its ground truth."""

    scored: int  # pixels whose true label is non-zero
    clutter: int  # ... and is clutter
    correct_below: int  # scored pixels below WALL_BASE whose predicted label is the same
    pred_walls: np.ndarray  # (n,) predicted wall labels on true wall pixels, ascending
    true_walls: np.ndarray  # (m,) true wall labels under predicted wall pixels, ascending
    table: np.ndarray  # (n, m) int64: pixels of predicted wall i on true wall j


def label_tally(pred: np.ndarray, gt: np.ndarray) -> LabelTally:
    """The counts of ``pred`` against ``gt``: two uint16 label images of one shape."""
    p = np.ascontiguousarray(pred, dtype=np.uint16).reshape(-1)
    g = np.ascontiguousarray(gt, dtype=np.uint16).reshape(-1)
    p_seen = np.zeros(_VALUES, dtype=np.bool_)
    g_seen = np.zeros(_VALUES, dtype=np.bool_)
    counts = _first_pass(p, g, p_seen, g_seen)
    pred_walls = np.flatnonzero(p_seen)
    true_walls = np.flatnonzero(g_seen)
    table = np.zeros((pred_walls.size, true_walls.size), dtype=np.int64)
    if table.size:
        p_index = np.full(_VALUES, -1, dtype=np.int64)
        g_index = np.full(_VALUES, -1, dtype=np.int64)
        p_index[pred_walls] = np.arange(pred_walls.size)
        g_index[true_walls] = np.arange(true_walls.size)
        _fill_table(p, g, p_index, g_index, table)
    return LabelTally(int(counts[0]), int(counts[1]), int(counts[2]), pred_walls, true_walls, table)


@nb.njit(cache=True)
def _first_pass(p: np.ndarray, g: np.ndarray, p_seen: np.ndarray, g_seen: np.ndarray) -> np.ndarray:
    """(scored, clutter, correct below WALL_BASE); marks the wall labels met on both sides.
    Two loops: the counts without a branch (vectorised), the marks where both are walls."""
    scored = 0
    clutter = 0
    correct = 0
    for i in range(g.shape[0]):
        t = g[i]
        scored += t != 0
        clutter += t == CLUTTER
        correct += (t != 0) & (t < WALL_BASE) & (p[i] == t)
    for i in range(g.shape[0]):
        t = g[i]
        q = p[i]
        if t >= WALL_BASE and q >= WALL_BASE:
            p_seen[q] = True
            g_seen[t] = True
    out = np.zeros(3, dtype=np.int64)
    out[0], out[1], out[2] = scored, clutter, correct
    return out


@nb.njit(cache=True)
def _fill_table(
    p: np.ndarray, g: np.ndarray, p_index: np.ndarray, g_index: np.ndarray, table: np.ndarray
) -> None:
    """Count the pixels of each (predicted wall, true wall) pair."""
    for i in range(g.shape[0]):
        t = g[i]
        q = p[i]
        if t >= WALL_BASE and q >= WALL_BASE:
            table[p_index[q], g_index[t]] += 1

"""psmscene.evaluation.contingency: the counts of a frame's score, exactly as the array
formulation they replaced computes them (kept here as the reference)."""

from __future__ import annotations

import numpy as np

from psmscene.evaluation.contingency import label_tally
from psmscene.evaluation.scores import frame_accuracy
from psmscene.frames import CLUTTER, WALL_BASE


def reference(
    pred: np.ndarray, gt: np.ndarray
) -> tuple[int, int, int, np.ndarray, np.ndarray, np.ndarray]:
    """The array formulation of the counts (frame_accuracy before the kernel)."""
    g = gt.astype(np.uint16, copy=False).ravel()
    p = pred.astype(np.uint16, copy=False).ravel()
    scored = int(np.count_nonzero(g))
    clutter = int(np.count_nonzero(g == CLUTTER))
    below = (g - np.uint16(1)) < np.uint16(WALL_BASE - 1)
    correct = int(np.count_nonzero((p == g) & below))
    both = (g >= WALL_BASE) & (p >= WALL_BASE)
    p_ids = np.unique(p[both])
    g_ids = np.unique(g[both])
    table = np.zeros((p_ids.size, g_ids.size), dtype=np.int64)
    np.add.at(table, (np.searchsorted(p_ids, p[both]), np.searchsorted(g_ids, g[both])), 1)
    return scored, clutter, correct, p_ids, g_ids, table


def random_labels(rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    """Label images with every kind of value: none, ground, clutter, ceiling, other low
    values, walls with small and large ids (up to the top of the uint16 range)."""
    values = np.array([0, 1, 2, 3, 7, 99, 100, 101, 105, 140, 3000, 65000, 65535], np.uint16)
    img = rng.choice(values, size=shape).astype(np.uint16)
    img[: shape[0] // 3] = rng.choice(values[:4], size=(shape[0] // 3, shape[1]))  # flat part
    return img


def test_counts_are_those_of_the_array_formulation() -> None:
    rng = np.random.default_rng(0)
    for shape in ((1, 1), (3, 5), (48, 64), (480, 640)):
        for _ in range(5):
            pred, gt = random_labels(rng, shape), random_labels(rng, shape)
            t = label_tally(pred, gt)
            scored, clutter, correct, p_ids, g_ids, table = reference(pred, gt)
            assert (t.scored, t.clutter, t.correct_below) == (scored, clutter, correct)
            np.testing.assert_array_equal(t.pred_walls, p_ids)
            np.testing.assert_array_equal(t.true_walls, g_ids)
            np.testing.assert_array_equal(t.table, table)


def test_signed_and_wider_inputs_are_read_as_uint16() -> None:
    rng = np.random.default_rng(1)
    pred, gt = random_labels(rng, (20, 30)), random_labels(rng, (20, 30))
    a = label_tally(pred, gt)
    b = label_tally(pred.astype(np.int64), gt.astype(np.int32))
    assert (a.scored, a.clutter, a.correct_below) == (b.scored, b.clutter, b.correct_below)
    np.testing.assert_array_equal(a.table, b.table)


def test_a_perfect_prediction_with_renumbered_walls_scores_one() -> None:
    gt = np.zeros((40, 60), np.uint16)
    gt[:, :20], gt[:, 20:40], gt[:, 40:] = 101, 1, 102
    gt[30:, 25:35] = CLUTTER
    pred = gt.copy()
    pred[gt == 101], pred[gt == 102] = 117, 140  # other ids: matched one-to-one
    score = frame_accuracy(pred, gt)
    assert score.accuracy == 1.0
    assert score.wall_matches == {117: 101, 140: 102}
    pred[:, :10] = 140  # half of wall 101 labelled as the other wall: wrong
    assert frame_accuracy(pred, gt).accuracy == (gt.size - 400) / gt.size

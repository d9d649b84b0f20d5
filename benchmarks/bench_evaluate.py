"""Time frame_accuracy on 640x480 label images (median ms per call).

/work/venv/bin/python benchmarks/bench_evaluate.py
"""

from __future__ import annotations

import time

import numpy as np

from psmscene.evaluation import frame_accuracy


def make_labels(rng: np.random.Generator, h: int = 480, w: int = 640) -> np.ndarray:
    """A plausible frame: ceiling (0) on top, four walls, ground below, clutter blobs."""
    lab = np.zeros((h, w), np.uint16)
    lab[h // 6 : h // 2] = 100 + np.repeat(np.arange(4), w // 4)[None, :]
    lab[h // 2 :] = 1
    for _ in range(6):
        y, x = rng.integers(h // 4, h - 40), rng.integers(0, w - 60)
        lab[y : y + 40, x : x + 60] = 2
    invalid = rng.random((h, w)) < 0.05
    lab[invalid] = 0
    return lab


def main() -> None:
    rng = np.random.default_rng(0)
    gt = make_labels(rng)
    pred = make_labels(rng)
    pred[pred >= 100] = (pred[pred >= 100] - 100 + 3) % 4 + 107  # renumbered walls
    times = []
    for _ in range(50):
        t0 = time.perf_counter()
        frame_accuracy(pred, gt)
        times.append(time.perf_counter() - t0)
    score = frame_accuracy(pred, gt)
    print(
        f"frame_accuracy 640x480: median {1e3 * np.median(times):.2f} ms "
        f"(min {1e3 * min(times):.2f}), accuracy {score.accuracy:.4f}, "
        f"matches {score.wall_matches}"
    )


if __name__ == "__main__":
    main()

"""A burst of depth noise (issue 11's fault sweep): the noisy frames keep their clutter."""

from __future__ import annotations

import itertools
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from psmscene.config import Config
from psmscene.interpret import Interpreter
from psmscene.io.labels import read_label_png
from psmscene.io.sequence import open_sequence
from psmscene.synth.cache import cached_scene

BURST = range(16, 21)  # frames with 5 cm of depth noise
LABELLED = 20


@pytest.fixture(scope="module")
def seq_path() -> Path:
    return cached_scene("corner", seed=0, frames=30)


def _clutter_recall(path: Path, cfg: Config, noisy: bool) -> tuple[float, bool]:
    """Share of the true clutter pixels of frame LABELLED labelled clutter, and whether the
    frame was taken for a noisy one."""
    rng = np.random.default_rng(0)
    interp = Interpreter(cfg)
    for f in itertools.takewhile(lambda f: f.index <= LABELLED, open_sequence(path)):
        if noisy and f.index in BURST:
            z = f.depth + rng.normal(0.0, 0.05, f.depth.shape).astype(np.float32)
            f = replace(f, depth=np.where(f.depth > 0, np.maximum(z, 0.01), 0).astype(np.float32))
        r = interp.step(f, labels=f.index == LABELLED)
    assert r.scene_labels is not None
    gt = read_label_png(path / "gt" / "scene" / f"{r.stem}.png")
    clutter = gt == 2
    return float(np.mean(r.scene_labels[clutter] == 2)), r.noisy


def test_a_noisy_frame_still_labels_the_clutter(seq_path: Path) -> None:
    """Labels of a frame with 5 cm of depth noise find nearly all the clutter the clean frame
    finds (its depth is smoothed before the clutter test, so the margins need not grow by
    the whole noise); without the smoothing a box near the floor or a wall is lost."""
    cfg = Config()
    clean, was_noisy = _clutter_recall(seq_path, cfg, noisy=False)
    assert not was_noisy and clean > 0.8
    noisy, was_noisy = _clutter_recall(seq_path, cfg, noisy=True)
    assert was_noisy
    assert noisy > clean - 0.05, (noisy, clean)
    off = replace(cfg, grid=replace(cfg.grid, noise_smoothing=1))
    unsmoothed, _ = _clutter_recall(seq_path, off, noisy=True)
    assert unsmoothed < noisy - 0.05, (unsmoothed, noisy)

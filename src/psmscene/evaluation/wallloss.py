"""Wall loss: true walls in view that the labels do not show as walls (issue 10).

Over the labelled frames of a run, a true wall (ground-truth id >= 100) is *eligible* in a
frame when the camera sees at least ``min_share`` of the image of it and has seen it in at
least ``min_frames`` frames so far; it is *lost* there when fewer than ``labelled`` of its
pixels in ``gt/plane`` carry a wall label (any id >= 100) in ``labels/plane``.

"Sees" counts the wall's own surface, its pixels in ``gt/scene`` (``in_view="visible"``,
the default): in ``gt/plane`` a wall also owns the pixels of the clutter standing in front
of it, even where the wall itself lies beyond the sensor's range and no pixel of it has
depth. Such a wall is known to the renderer, never to the camera (development halls: a
far wall seen only "behind" a pillar). ``in_view="plane"`` counts ``gt/plane`` pixels
instead, as the first version of this measure did. Scoring only: reads gt.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

WALL_SHARE = 0.10
WALL_FRAMES = 10
WALL_LABELLED = 0.90


@dataclass(frozen=True, slots=True)
class WallInView:
    """One true wall in one labelled frame: how much of it the labels call wall."""

    frame: int  # index in rgb.txt
    stem: str
    wall: int  # ground-truth wall id
    pixels: int  # its pixels in gt/plane (its own and those of clutter before it)
    walled: int  # of which labelled as a wall
    eligible: bool  # large enough and seen long enough (see the module docstring)
    visible: int = 0  # its own pixels, in gt/scene (0 with in_view="plane": not read)

    @property
    def share(self) -> float:
        return self.walled / self.pixels if self.pixels else 1.0

    @property
    def lost(self) -> bool:
        return self.eligible and self.share < WALL_LABELLED


def rgb_stems(seq: Path) -> list[str]:
    """The stems of a sequence's colour frames in rgb.txt order (frame i is line i)."""
    lines = (seq / "rgb.txt").read_text().splitlines()
    return [ln.split()[1].rsplit("/", 1)[-1].rsplit(".", 1)[0]
            for ln in lines if ln.strip() and not ln.startswith("#")]  # fmt: skip


def read_truth(path: Path) -> np.ndarray:
    """A ground-truth label image; a missing or unreadable one is a FileNotFoundError
    naming it."""
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED) if path.is_file() else None
    if img is None:
        raise FileNotFoundError(f"{path}: missing or unreadable ground-truth label image")
    return img


def walls_in_view(
    seq: str | Path,
    out: str | Path,
    label_every: int = 10,
    min_share: float = WALL_SHARE,
    min_frames: int = WALL_FRAMES,
    in_view: str = "visible",
) -> list[WallInView]:
    """Every (labelled frame, true wall in ``gt/plane``) of a run of ``seq`` written to
    ``out``; ``in_view`` ("visible" or "plane") says which pixels make a wall in view (the
    module docstring)."""
    if in_view not in ("visible", "plane"):
        raise ValueError(f"in_view must be 'visible' or 'plane', not {in_view!r}")
    seq, out = Path(seq), Path(out)
    seen: dict[int, int] = {}
    rows: list[WallInView] = []
    for i, stem in enumerate(rgb_stems(seq)):
        gt = read_truth(seq / "gt" / "plane" / f"{stem}.png")
        ids, counts = np.unique(gt[gt >= 100], return_counts=True)
        visible: dict[int, int] = {}
        if in_view == "visible":
            scene = read_truth(seq / "gt" / "scene" / f"{stem}.png")
            vis_ids, vis_counts = np.unique(scene[scene >= 100], return_counts=True)
            visible = dict(zip(vis_ids.tolist(), vis_counts.tolist(), strict=True))
        for k in visible if in_view == "visible" else ids.tolist():
            seen[int(k)] = seen.get(int(k), 0) + 1
        if i % label_every:
            continue
        path = out / "labels" / "plane" / f"{stem}.png"
        pred = cv2.imread(str(path), cv2.IMREAD_UNCHANGED) if path.is_file() else None
        for k, n in zip(ids.tolist(), counts.tolist(), strict=True):
            walled = 0 if pred is None else int(np.count_nonzero(pred[gt == k] >= 100))
            v = visible.get(k, 0)
            size = v if in_view == "visible" else n
            ok = bool(size >= min_share * gt.size and seen.get(k, 0) >= min_frames)
            rows.append(WallInView(i, stem, k, n, walled, ok, v))
    return rows


def wall_loss(rows: list[WallInView]) -> tuple[int, int]:
    """(lost, eligible) wall-frames."""
    eligible = [r for r in rows if r.eligible]
    return sum(r.lost for r in eligible), len(eligible)

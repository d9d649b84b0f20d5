"""Scores of an interpretation against ground truth (CONTRACT.md section 3; paper III, Fig. 7).

Plane Accuracy compares ``OUT/labels/plane`` with ``gt/plane``, Scene Accuracy
``OUT/labels/scene`` with ``gt/scene``. Only pixels whose ground-truth label is non-zero
are scored. Predicted wall ids are matched one-to-one to true wall ids (Hungarian
matching on the pixel contingency table) to maximise agreement in each frame; ground,
clutter and any other value below 100 must be equal on both sides. A frame's accuracy
is the share of its scored pixels labelled right; a sequence's accuracy is the mean over
its scored frames (0-based index i with i % label_every == 0); a frame whose predicted
labels are missing scores 0. Clutterness is the mean over scored frames of the share of
scored ``gt/scene`` pixels that are clutter (2).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from psmscene.errors import ConfigError, InputError, PsmSceneError
from psmscene.evaluation.assignment import max_weight_assignment
from psmscene.evaluation.ate import (
    MIN_ATE_POSES,
    AteResult,
    absolute_trajectory_error,
    pooled_ate,
)
from psmscene.evaluation.contingency import label_tally
from psmscene.evaluation.walls import WallMatch, compare_walls
from psmscene.io.atomic import write_json_atomic
from psmscene.io.labels import read_label_png
from psmscene.io.psm_json import read_walls
from psmscene.io.trajectory import read_tum_trajectory
from psmscene.io.tum_lists import associate, read_tum_list, stem_of
from psmscene.psm.model import Wall


@dataclass(frozen=True, slots=True)
class FrameScore:
    """Agreement of one predicted label image with its ground truth."""

    correct: int  # scored pixels labelled right (after wall matching)
    scored: int  # pixels whose ground-truth label is non-zero
    clutter: int  # scored pixels whose ground-truth label is clutter (2)
    wall_matches: dict[int, int] = field(default_factory=dict)  # pred label -> true label

    @property
    def accuracy(self) -> float:
        """correct / scored; 1.0 (nothing to get wrong) when no pixel is scored."""
        return self.correct / self.scored if self.scored else 1.0

    @property
    def clutterness(self) -> float:
        """Share of scored pixels that are clutter in the ground truth."""
        return self.clutter / self.scored if self.scored else 0.0


def frame_accuracy(pred: np.ndarray, gt: np.ndarray) -> FrameScore:
    """Score a predicted label image against ground truth (CONTRACT.md section 3).

    Both are (H, W) label images (0, 1 ground, 2 clutter, 100 + k wall k). Raises
    ValueError if the shapes differ. Ground, clutter and any other value below 100 must be
    equal on both sides; predicted walls are matched one-to-one to true walls on the
    pixel contingency table (:mod:`psmscene.evaluation.contingency`).
    """
    p_img = np.asarray(pred)
    g_img = np.asarray(gt)
    if p_img.shape != g_img.shape:
        raise ValueError(f"prediction shape {p_img.shape} != ground-truth shape {g_img.shape}")
    tally = label_tally(p_img, g_img)
    correct = tally.correct_below
    matches: dict[int, int] = {}
    if tally.table.size:
        rows, cols = max_weight_assignment(tally.table)
        agree = tally.table[rows, cols]
        correct += int(agree.sum())
        p_ids, g_ids = tally.pred_walls, tally.true_walls
        matches = {
            int(p_ids[r]): int(g_ids[c]) for r, c, n in zip(rows, cols, agree, strict=True) if n
        }
    return FrameScore(
        correct=correct, scored=tally.scored, clutter=tally.clutter, wall_matches=matches
    )


@dataclass(frozen=True, slots=True)
class FrameResult:
    """The scores of one scored frame of a sequence."""

    stem: str
    plane: FrameScore
    scene: FrameScore
    plane_missing: bool  # OUT/labels/plane/STEM.png was absent: plane accuracy 0
    scene_missing: bool  # OUT/labels/scene/STEM.png was absent: scene accuracy 0
    sequence: str | None = None

    @property
    def plane_accuracy(self) -> float:
        return 0.0 if self.plane_missing else self.plane.accuracy

    @property
    def scene_accuracy(self) -> float:
        return 0.0 if self.scene_missing else self.scene.accuracy

    @property
    def clutterness(self) -> float:
        return self.scene.clutterness

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "stem": self.stem,
            "plane_accuracy": self.plane_accuracy,
            "scene_accuracy": self.scene_accuracy,
            "clutterness": self.clutterness,
            "missing": self.plane_missing or self.scene_missing,
        }
        if self.sequence is not None:
            out["sequence"] = self.sequence
        return out


@dataclass(frozen=True, slots=True)
class Metrics:
    """Scores of one sequence or, after :func:`combine`, of several."""

    frames: tuple[FrameResult, ...]
    ate: AteResult | None = None
    sequences: int = 1
    frames_empty: int = 0  # frames due for scoring whose ground truth has no labelled pixel
    walls: tuple[WallMatch, ...] | None = None  # true walls vs the final model (if both known)

    @property
    def frames_scored(self) -> int:
        return len(self.frames)

    @property
    def frames_missing(self) -> int:
        """Scored frames with a missing predicted label image (plane or scene)."""
        return sum(1 for f in self.frames if f.plane_missing or f.scene_missing)

    def _mean(self, values: list[float]) -> float:
        return float(np.mean(values)) if values else 0.0

    @property
    def plane_accuracy(self) -> float:
        return self._mean([f.plane_accuracy for f in self.frames])

    @property
    def scene_accuracy(self) -> float:
        return self._mean([f.scene_accuracy for f in self.frames])

    @property
    def clutterness(self) -> float:
        return self._mean([f.clutterness for f in self.frames])

    @property
    def ate_rmse(self) -> float | None:
        return None if self.ate is None else self.ate.rmse

    def to_json(self) -> dict[str, Any]:
        """The metrics.json object of CONTRACT.md section 3 (plus extra fields)."""
        return {
            "plane_accuracy": self.plane_accuracy,
            "scene_accuracy": self.scene_accuracy,
            "clutterness": self.clutterness,
            "ate_rmse": self.ate_rmse,
            "frames_scored": self.frames_scored,
            "per_frame": [f.to_json() for f in self.frames],
            "frames_missing": self.frames_missing,
            "frames_empty": self.frames_empty,
            "sequences": self.sequences,
            "ate": None if self.ate is None else self.ate.to_json(),
            "walls": None if self.walls is None else [w.to_json() for w in self.walls],
        }


def combine(metrics: Sequence[Metrics]) -> Metrics:
    """The overall figure: means over all scored frames of all sequences (CONTRACT.md 3).

    ATE statistics are pooled over all associated poses (each sequence aligned on its own).
    """
    frames = tuple(f for m in metrics for f in m.frames)
    ates = [m.ate for m in metrics if m.ate is not None]
    return Metrics(
        frames=frames,
        ate=pooled_ate(ates),
        sequences=sum(m.sequences for m in metrics),
        frames_empty=sum(m.frames_empty for m in metrics),
    )


def sequence_stems(seq_dir: str | Path) -> list[str]:
    """Stems of a sequence's frames in order: rgb.txt paired with depth.txt (CONTRACT.md 1)."""
    seq = Path(seq_dir)
    rgb = read_tum_list(seq / "rgb.txt")
    depth = read_tum_list(seq / "depth.txt")
    pairs = associate(rgb, depth)
    return [stem_of(c.path) for c, _ in pairs]


def _read_pred(path: Path, gt: np.ndarray) -> np.ndarray | None:
    if not path.is_file():
        return None
    return _check_shape(path, read_label_png(path), gt)


def _check_shape(path: Path, pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    if pred.shape != gt.shape:
        raise InputError(
            path,
            f"label image is {pred.shape[1]}x{pred.shape[0]}, "
            f"ground truth is {gt.shape[1]}x{gt.shape[0]}",
        )
    return pred


def _score_one(
    pred_path: Path, gt: np.ndarray, in_memory: np.ndarray | None = None
) -> tuple[FrameScore, bool]:
    """The score of ``pred_path`` (missing: all wrong), or of ``in_memory``, the image the
    caller wrote there and still has, instead of reading it back."""
    pred = (
        _read_pred(pred_path, gt) if in_memory is None else _check_shape(pred_path, in_memory, gt)
    )
    if pred is None:
        return frame_accuracy(np.zeros_like(gt), gt), True
    return frame_accuracy(pred, gt), False


def score_sequence(
    stems_in_order: Sequence[str],
    gt_dir: str | Path,
    out_dir: str | Path,
    label_every: int = 10,
    groundtruth: str | Path | None = None,
    name: str | None = None,
    model_walls: Sequence[Wall] | None = None,
    predicted: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
) -> Metrics:
    """Score ``out_dir`` (CONTRACT.md section 2 layout) against ``gt_dir`` (section 3).

    Frames at 0-based positions i with i % label_every == 0 are scored; their ground-truth
    images must exist (InputError otherwise). ATE is computed when ``groundtruth`` is given
    and ``out_dir/trajectory.txt`` exists. ``name`` tags the per-frame records (for
    :func:`combine`). ``predicted`` maps stems to the (plane, scene) label images the
    caller wrote to ``out_dir/labels`` and still has in memory: they are scored instead of
    being read back (the same values; ``psmscene run`` scores its own labels so).
    """
    if label_every < 1:
        raise ConfigError(None, f"label_every must be >= 1, got {label_every}")
    gt_root = Path(gt_dir)
    out_root = Path(out_dir)
    if not gt_root.is_dir():
        raise InputError(gt_root, "no ground-truth folder")
    frames: list[FrameResult] = []
    empty: list[str] = []
    for i, stem in enumerate(stems_in_order):
        if i % label_every:
            continue
        gt_plane = read_label_png(gt_root / "plane" / f"{stem}.png")
        gt_scene = read_label_png(gt_root / "scene" / f"{stem}.png")
        if gt_plane.shape != gt_scene.shape:
            raise InputError(gt_root / "scene" / f"{stem}.png", "size differs from gt/plane")
        if not gt_plane.any() and not gt_scene.any():
            empty.append(stem)  # no pixel to score: not a scored frame
            continue
        mine = predicted.get(stem) if predicted is not None else None
        plane_mine, scene_mine = (None, None) if mine is None else mine
        plane, plane_missing = _score_one(
            out_root / "labels" / "plane" / f"{stem}.png", gt_plane, plane_mine
        )
        scene, scene_missing = _score_one(
            out_root / "labels" / "scene" / f"{stem}.png", gt_scene, scene_mine
        )
        frames.append(FrameResult(stem, plane, scene, plane_missing, scene_missing, name))
    ate: AteResult | None = None
    estimate_path = out_root / "trajectory.txt"
    if groundtruth is not None and Path(groundtruth).is_file() and estimate_path.is_file():
        estimate = read_tum_trajectory(estimate_path)
        reference = read_tum_trajectory(groundtruth)
        try:
            # a run of one or two frames has no trajectory to align: no ATE, not an error
            if len(estimate.timestamps) >= MIN_ATE_POSES:
                ate = absolute_trajectory_error(estimate, reference)
        except PsmSceneError as exc:
            raise InputError(estimate_path, exc.problem) from None
    if empty:
        warnings.warn(
            f"{gt_root}: {len(empty)} frame(s) without any labelled pixel skipped "
            f"(first: {empty[0]})",
            stacklevel=2,
        )
    walls = None
    truth_psm = gt_root / "psm.json"
    ours = out_root / "interpretation.json"
    if truth_psm.is_file() and (model_walls is not None or ours.is_file()):
        truth_walls, observed = read_walls(truth_psm)
        pred_walls = list(model_walls) if model_walls is not None else read_walls(ours)[0]
        walls = tuple(
            compare_walls(pred_walls, truth_walls, None if ate is None else ate.alignment, observed)
        )
    return Metrics(frames=tuple(frames), ate=ate, frames_empty=len(empty), walls=walls)


def write_metrics(path: str | Path, metrics: Metrics) -> None:
    """Write metrics.json atomically."""
    write_json_atomic(path, metrics.to_json())

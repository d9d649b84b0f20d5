"""Evaluation against ground truth (CONTRACT.md section 3; paper III, Fig. 7).

* :mod:`psmscene.evaluation.scores` -- Plane / Scene Accuracy and clutterness of label images,
  per frame and per sequence, and metrics.json;
* :mod:`psmscene.evaluation.ate` -- the absolute trajectory error (``evo_ape --align``);
* :mod:`psmscene.evaluation.walls` -- angle and offset error of the model's walls against
  gt/psm.json.

The method never imports this package: it only reads outputs and ground truth.
"""

from psmscene.evaluation.ate import (
    AteResult,
    absolute_trajectory_error,
    associate_stamps,
    pooled_ate,
    rigid_alignment,
)
from psmscene.evaluation.scores import (
    FrameResult,
    FrameScore,
    Metrics,
    combine,
    frame_accuracy,
    score_sequence,
    sequence_stems,
    write_metrics,
)
from psmscene.evaluation.walls import WallMatch, compare_walls, planar_alignment

__all__ = [
    "AteResult",
    "FrameResult",
    "FrameScore",
    "Metrics",
    "WallMatch",
    "absolute_trajectory_error",
    "associate_stamps",
    "combine",
    "compare_walls",
    "frame_accuracy",
    "planar_alignment",
    "pooled_ate",
    "rigid_alignment",
    "score_sequence",
    "sequence_stems",
    "write_metrics",
]

"""How well the final model's walls match the true walls (issue target: angle <= 2 deg,
offset <= 5 cm against gt/psm.json after aligning the trajectory).

Each true wall that the camera observed is matched to the predicted wall of most similar
line (angle within ``max_angle``, then the smallest offset); the offset is the distance
between the two lines at the middle of the true wall's observed extent. The estimate is
first moved by the planar part (yaw and x-y translation) of the trajectory alignment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from psmscene.geometry import Pose2, angle_difference, signed_distance, transform_line
from psmscene.psm.model import Wall


@dataclass(frozen=True, slots=True)
class WallMatch:
    """A true wall and its best predicted counterpart."""

    truth_id: int
    pred_id: int | None
    angle_error: float  # radians (nan if unmatched)
    offset_error: float  # metres (nan if unmatched)

    def to_json(self) -> dict[str, Any]:
        return {
            "truth_id": self.truth_id,
            "pred_id": self.pred_id,
            "angle_error_deg": None if self.pred_id is None else math.degrees(self.angle_error),
            "offset_error": None if self.pred_id is None else self.offset_error,
        }


def planar_alignment(alignment: np.ndarray | None) -> Pose2:
    """The yaw and x-y translation of a 4x4 rigid alignment (identity if None)."""
    if alignment is None:
        return Pose2.identity()
    return Pose2(
        float(alignment[0, 3]),
        float(alignment[1, 3]),
        math.atan2(float(alignment[1, 0]), float(alignment[0, 0])),
    )


def compare_walls(
    pred: list[Wall],
    truth: list[Wall],
    alignment: np.ndarray | None = None,
    observed: set[int] | None = None,
    max_angle: float = math.radians(10.0),
) -> list[WallMatch]:
    """Match every (observed) true wall to a predicted wall; see the module docstring."""
    move = planar_alignment(alignment)
    moved = [(w.id, *transform_line(w.alpha, w.d, move)) for w in pred]
    out: list[WallMatch] = []
    for t in truth:
        if observed is not None and t.id not in observed:
            continue
        lo, hi = t.extent
        centre = t.point(0.5 * (lo + hi))
        best: tuple[float, float, int] | None = None
        for pid, a, d in moved:
            da = angle_difference(a, t.alpha)
            if da > max_angle:
                continue
            off = abs(float(signed_distance(a, d, centre[None])[0]))
            if best is None or off < best[0]:
                best = (off, da, pid)
        if best is None:
            out.append(WallMatch(t.id, None, math.nan, math.nan))
        else:
            out.append(WallMatch(t.id, best[2], best[1], best[0]))
    return out

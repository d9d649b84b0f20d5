"""The best Plane Accuracy a method could score that labels only walls it has seen (issue 10).

``gt/plane`` gives every pixel the plane its ray meets, clutter ignored, so a pixel of a
cabinet is scored by the wall behind it, even where no frame so far has shown any of that
wall: a wall wholly hidden behind furniture, or beyond the sensor's range in a hall. No
input up to that frame tells a method such a wall is there. A true wall counts as *seen* by
a frame once ``gt/scene`` (its own visible surface) has shown any pixel of it in that frame
or an earlier one. :func:`seen_wall_bound` is the mean over the labelled frames of the
share of scored pixels whose true plane is not an unseen wall: the best Plane Accuracy of
CONTRACT.md section 3 of a method that labels the walls it has seen perfectly and guesses
none (generous: a wall seen by one pixel counts as known). It is not a bound on every
method: pixels of an unseen wall can still come out right by extrapolation, e.g. a seen
wall carried on behind clutter onto a collinear true wall that the truth counts as another
(``val_tjunction``: ours 98.79 % against a bound of 97.94 %). Scoring only: reads gt.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from psmscene.evaluation.wallloss import read_truth, rgb_stems


def seen_wall_bound(seq: str | Path, label_every: int = 10) -> float:
    """The mean over the frames ``i % label_every == 0`` of ``seq`` (with scored pixels)
    of the share of their scored ``gt/plane`` pixels that do not belong to a true wall no
    frame up to then has shown (module doc); NaN without such frames."""
    seq = Path(seq)
    seen: set[int] = set()
    shares: list[float] = []
    for i, stem in enumerate(rgb_stems(seq)):
        scene = read_truth(seq / "gt" / "scene" / f"{stem}.png")
        seen.update(np.unique(scene[scene >= 100]).tolist())
        if i % label_every:
            continue
        plane = read_truth(seq / "gt" / "plane" / f"{stem}.png")
        scored = int(np.count_nonzero(plane))
        if not scored:
            continue
        unseen = [k for k in np.unique(plane[plane >= 100]).tolist() if k not in seen]
        hidden = int(np.count_nonzero(np.isin(plane, unseen))) if unseen else 0
        shares.append(1.0 - hidden / scored)
    return float(np.mean(shares)) if shares else math.nan

"""The ceiling of the model: its height, from the frames that found it (issue 10; the paper's
PSM has only ground and walls, its frames seldom see the ceiling).

A ceiling is one horizontal plane over the whole scene, so its height is estimated as the
median of the detections (:func:`psmscene.features.extract.detect_ceiling`) of the last
frames; it is known once enough frames have found it. Label images paint 3 where the
observation lies on it (:func:`psmscene.render.label_images`).
"""

from __future__ import annotations

from collections import deque

import numpy as np


class CeilingEstimate:
    """The ceiling's height (world z) from per-frame detections."""

    def __init__(self, min_detections: int, window: int = 50) -> None:
        self.min_detections = min_detections
        self.detections: deque[float] = deque(maxlen=window)

    def add(self, height: float | None) -> None:
        """One frame's detection (None: that frame found no ceiling)."""
        if height is not None:
            self.detections.append(float(height))

    @property
    def height(self) -> float | None:
        """The median of the recent detections, or None until enough frames found one."""
        if len(self.detections) < max(self.min_detections, 1):
            return None
        return float(np.median(np.fromiter(self.detections, dtype=np.float64)))

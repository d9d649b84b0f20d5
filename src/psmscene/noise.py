"""How noisy a frame's depth is, relative to the sensor model (issue 11).

On any plane not through the camera centre the inverse depth is linear in the image
coordinates, so its second difference along a row is zero; what is left is noise. A depth
error e at depth z is an inverse-depth error e / z^2, and the second difference of three
independent readings has sqrt(6) times their noise. :func:`depth_noise` is the robust
(median absolute) scale of ``d2(1/z) * z^2 / sqrt(6)`` over the pixels where the three
readings exist: the typical depth noise of the frame in metres. Depth edges and creases
are a minority of the pixels, so the median is not moved by them.
"""

from __future__ import annotations

import math

import numpy as np

#: median |N(0, 1)| = 0.6745: the median absolute value of a standard normal
_MAD_NORMAL = 0.6744897501960817


def depth_noise(z: np.ndarray, min_pixels: int = 100) -> float:
    """The typical depth noise of a frame, metres (module doc).

    ``z`` is an (h, w) depth grid in metres, 0 where there is no reading. NaN when fewer than
    ``min_pixels`` triples of neighbouring readings exist (nothing to judge by)."""
    z = np.asarray(z, dtype=np.float64)
    left, mid, right = z[:, :-2], z[:, 1:-1], z[:, 2:]
    ok = (left > 0) & (mid > 0) & (right > 0)
    if int(np.count_nonzero(ok)) < min_pixels:
        return math.nan
    zm = mid[ok]
    d2 = (1.0 / left[ok] - 2.0 / zm + 1.0 / right[ok]) * zm * zm
    return float(np.median(np.abs(d2)) / (_MAD_NORMAL * math.sqrt(6.0)))


class NoiseMonitor:
    """Flags frames whose depth is far noisier than the recent frames' (issue 11).

    ``ratio`` is how many times the recent level a frame's noise must be to be *noisy*
    (0: never); the recent level is the median over the last ``window`` frames that were
    not noisy. ``accept_after`` noisy frames in a row make the new level the normal one (the
    sensor or the scene changed for good, not a burst)."""

    def __init__(self, ratio: float, window: int, accept_after: int) -> None:
        self.ratio = ratio
        self.window = max(1, int(window))
        self.accept_after = max(1, int(accept_after))
        self._recent: list[float] = []
        self._noisy_run: list[float] = []

    @property
    def level(self) -> float:
        """The recent frames' depth noise, metres (NaN before any frame)."""
        return float(np.median(self._recent)) if self._recent else math.nan

    def add(self, noise: float) -> tuple[bool, float]:
        """Judge a frame of depth noise ``noise`` (metres): (noisy, its noise beyond the
        recent level in metres, 0 unless noisy)."""
        if not math.isfinite(noise):
            return False, 0.0
        level = self.level
        if self.ratio > 0 and math.isfinite(level) and noise > self.ratio * level:
            self._noisy_run.append(noise)
            if len(self._noisy_run) < self.accept_after:
                return True, math.sqrt(max(noise * noise - level * level, 0.0))
            self._recent, self._noisy_run = self._noisy_run[-self.window :], []
            return False, 0.0
        self._noisy_run = []
        self._recent = [*self._recent, noise][-self.window :]
        return False, 0.0

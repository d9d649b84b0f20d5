"""How noisy a frame's depth is, in metres and relative to the sensor model (issue 11).

On any plane not through the camera centre the inverse depth is linear in the image
coordinates, so its second difference along a row is zero; what is left is noise. A depth
error e at depth z is an inverse-depth error e / z^2, and the second difference of three
independent readings has sqrt(6) times their noise. :func:`depth_noise` gives the robust
(median absolute) scale of ``d2(1/z) * z^2 / sqrt(6)`` over the pixels where the three
readings exist (the typical depth noise of the frame, metres) and the same scale of that
residual over the sensor model's ``sigma(z) = sigma0 + sigma_per_m2 z^2`` (about 1 for a
sensor that follows the model, whatever the distances in view: a frame is judged noisy by
this one, so a turn from a near wall to a far corridor is not taken for noise). Depth edges
and creases are a minority of the pixels, so the medians are not moved by them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from psmscene.jit import nb

#: median |N(0, 1)| = 0.6745: the median absolute value of a standard normal
_MAD_NORMAL = 0.6744897501960817


@dataclass(frozen=True, slots=True)
class DepthNoise:
    """The depth noise of a frame (module doc); NaN when there was nothing to judge by."""

    metres: float
    relative: float  # in units of the sensor model sigma(z)


def depth_noise(
    z: np.ndarray, sigma0: float, sigma_per_m2: float, min_pixels: int = 100
) -> DepthNoise:
    """The typical depth noise of a frame, metres and relative to ``sigma0 + sigma_per_m2
    z^2`` (module doc). ``z`` is an (h, w) depth grid in metres, 0 where there is no
    reading; NaN when fewer than ``min_pixels`` triples of neighbouring readings exist."""
    d2, rel = _second_differences(np.asarray(z), float(sigma0), float(sigma_per_m2))
    if d2.size < min_pixels:
        return DepthNoise(math.nan, math.nan)
    scale = _MAD_NORMAL * math.sqrt(6.0)
    return DepthNoise(_median(d2) / scale, _median(rel) / scale)


@nb.njit(cache=True)
def _second_differences(
    z: np.ndarray, sigma0: float, sigma_per_m2: float
) -> tuple[np.ndarray, np.ndarray]:
    """Over the row triples of readings (left, mid, right all > 0), in row-major order:
    ``|d2(1/z)| * mid^2`` and that over ``sigma0 + sigma_per_m2 * mid^2`` (float64)."""
    h, w = z.shape
    n_max = h * max(w - 2, 0)
    d2 = np.empty(n_max, dtype=np.float64)
    rel = np.empty(n_max, dtype=np.float64)
    n = 0
    for i in range(h):
        for j in range(1, w - 1):
            left = np.float64(z[i, j - 1])
            mid = np.float64(z[i, j])
            right = np.float64(z[i, j + 1])
            if left > 0 and mid > 0 and right > 0:
                d = abs((1.0 / left - 2.0 / mid + 1.0 / right) * mid * mid)
                d2[n] = d
                rel[n] = d / (sigma0 + sigma_per_m2 * mid * mid)
                n += 1
    return d2[:n], rel[:n]


def _median(x: np.ndarray) -> float:
    """``np.median`` of a non-empty 1-d array without NaNs, by one partition."""
    k = x.size // 2
    part = np.partition(x, k)
    if x.size % 2:
        return float(part[k])
    return float((part[:k].max() + part[k]) / 2.0)


class NoiseMonitor:
    """Flags frames whose depth is far noisier than the recent frames' (issue 11).

    ``ratio`` is how many times the recent level a frame's relative noise (in units of the
    sensor model) must be to be *noisy* (0: never); the recent level is the median over the
    last ``window`` frames that were not noisy. ``accept_after`` noisy frames in a row make
    the new level the normal one (the sensor changed for good, not a burst)."""

    def __init__(self, ratio: float, window: int, accept_after: int) -> None:
        self.ratio = ratio
        self.window = max(1, int(window))
        self.accept_after = max(1, int(accept_after))
        self._recent: list[float] = []
        self._noisy_run: list[float] = []

    @property
    def level(self) -> float:
        """The recent frames' relative depth noise (NaN before any frame)."""
        return float(np.median(self._recent)) if self._recent else math.nan

    def add(self, noise: DepthNoise) -> tuple[bool, float]:
        """Judge a frame: (noisy, its depth noise beyond the recent level in metres, 0 unless
        noisy): of the frame's ``noise.metres``, the part beyond what the recent level
        accounts for, ``metres * sqrt(1 - (level / relative)^2)``."""
        rel = noise.relative
        if not math.isfinite(rel):
            return False, 0.0
        level = self.level
        if self.ratio > 0 and math.isfinite(level) and rel > self.ratio * level:
            self._noisy_run.append(rel)
            if len(self._noisy_run) < self.accept_after:
                metres = noise.metres if math.isfinite(noise.metres) else 0.0
                return True, metres * math.sqrt(max(1.0 - (level / rel) ** 2, 0.0))
            self._recent, self._noisy_run = self._noisy_run[-self.window :], []
            return False, 0.0
        self._noisy_run = []
        self._recent = [*self._recent, rel][-self.window :]
        return False, 0.0


def smoothed_depth(depth: np.ndarray, extra: float, size: int) -> tuple[np.ndarray, float]:
    """A noisy frame's depth for its labels: the ``size`` x ``size`` (3 or 5) median of the readings
    (pixels without one stay without), and what is left of its ``extra`` noise (metres).

    The noise left is ``extra`` scaled by how much the median lowered the noise measured on
    the pixels ``size`` apart (where the smoothed readings share no input, so the second
    difference of :func:`depth_noise` still sees independent readings): uncorrelated noise
    shrinks by about the kernel's width, noise correlated over the kernel hardly, and the
    clutter margins of the labels (``grid.noise_sigmas`` times the noise left) follow it."""
    z = np.asarray(depth, dtype=np.float32)
    k = 5 if size >= 5 else 3  # OpenCV's float median takes 3 and 5
    if size < 3 or not math.isfinite(extra) or extra <= 0 or min(z.shape) < 2 * k:
        return z, extra
    smooth = cv2.medianBlur(z, k)
    smooth = np.where(z > 0, smooth, np.float32(0))
    before = depth_noise(z[::k, ::k], 1.0, 0.0).metres
    after = depth_noise(smooth[::k, ::k], 1.0, 0.0).metres
    if not (math.isfinite(before) and math.isfinite(after)) or before <= 0:
        return z, extra
    return smooth, extra * min(after / before, 1.0)

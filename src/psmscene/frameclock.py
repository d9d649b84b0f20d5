"""How many frame periods of the stream a frame stands for (frames lost before it included).

The hypothesis filter counts frames: children every ``hypotheses.children_every`` frames,
triggered generation at most every ``need_cooldown`` frames (paper II-F). When a recording
loses frames (a busy driver drops 30 % of them, a kidnap loses 20 at once) or the filter
skips some (frozen or noisy frames, :mod:`psmscene.interpret`), counting the frames that
arrive would stretch those periods in time, and a wall that comes into view would wait
longer for its hypotheses. :class:`FrameClock` counts frame periods of the stream instead:
the frame interval is a low quantile of the recent intervals between timestamps (so random
drops, even half the frames, do not stretch it, and timestamp jitter does not shrink it
much), and a frame arriving k intervals after the last one counts k. At the stream's
steady rate every frame counts 1, so a run without losses is unchanged.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np


class FrameClock:
    """Frame periods elapsed between timestamps of one stream (module doc)."""

    def __init__(self, window: int, quantile: float) -> None:
        """``window``: the frame interval is estimated from the last this many intervals;
        ``quantile``: the quantile of them taken (low: robust to dropped frames)."""
        self.quantile = quantile
        self._intervals: deque[float] = deque(maxlen=max(int(window), 1))
        self._last: float | None = None

    def add(self, timestamp: float) -> None:
        """Record the timestamp (seconds) of the next frame of the stream (every frame,
        including the ones the filter skips)."""
        t = float(timestamp)
        if not math.isfinite(t):
            return
        if self._last is not None and t > self._last:
            self._intervals.append(t - self._last)
        self._last = t

    @property
    def interval(self) -> float:
        """The stream's frame interval (s): nan until two frames were seen."""
        if not self._intervals:
            return math.nan
        return float(np.quantile(np.fromiter(self._intervals, float), self.quantile))

    def periods(self, timestamp: float, since: float | None) -> int:
        """Frame periods from ``since`` to ``timestamp`` (seconds), at least 1; 1 when either
        is unknown or no interval has been seen."""
        dt = self.interval
        if since is None or not (math.isfinite(timestamp) and math.isfinite(since)):
            return 1
        if not math.isfinite(dt) or dt <= 0:
            return 1
        return max(1, round((float(timestamp) - float(since)) / dt))

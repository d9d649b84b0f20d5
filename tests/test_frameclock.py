import itertools
import math

import numpy as np

from psmscene.frameclock import FrameClock

RATE = 15.0


def _periods(stamps: list[float]) -> list[int]:
    clock = FrameClock(30, 0.25)
    out, last = [], None
    for t in stamps:
        clock.add(t)
        out.append(clock.periods(t, last))
        last = t
    return out


def test_a_steady_stream_counts_one_period_a_frame_even_with_jitter() -> None:
    stamps = [i / RATE for i in range(100)]
    assert _periods(stamps) == [1] * 100
    rng = np.random.default_rng(0)
    jittered = sorted(t + float(rng.normal(0.0, 0.005)) for t in stamps)  # 5 ms
    assert _periods(jittered) == [1] * 100


def test_lost_frames_count_as_the_periods_they_leave_out() -> None:
    """Half the frames lost at random: each frame counts the frames lost before it, so the
    periods add up to the stream's length in frames (the interval is not stretched)."""
    rng = np.random.default_rng(1)
    kept = sorted(rng.choice(np.arange(1, 200), size=100, replace=False).tolist())
    kept = [0, *kept]
    periods = _periods([i / RATE for i in kept])
    gaps = [1] + [b - a for a, b in itertools.pairwise(kept)]
    assert periods[30:] == gaps[30:]  # once the interval is known, exactly the gaps
    assert sum(periods[30:]) == kept[-1] - kept[29]


def test_a_kidnap_or_a_freeze_counts_the_whole_gap() -> None:
    stamps = [i / RATE for i in range(40)] + [i / RATE for i in range(60, 80)]
    periods = _periods(stamps)
    assert periods[40] == 21 and periods[41:] == [1] * 19


def test_unknown_times_count_one() -> None:
    clock = FrameClock(30, 0.25)
    assert clock.periods(1.0, None) == 1  # no interval yet
    clock.add(0.0)
    clock.add(math.nan)
    clock.add(0.1)
    assert math.isclose(clock.interval, 0.1)
    assert clock.periods(math.nan, 0.0) == 1 and clock.periods(0.5, 0.0) == 5
    assert clock.periods(0.0, 0.5) == 1  # time going back: one period

"""How long this process has run, by the wall clock, from the moment the OS started it.

A run's whole-process time (issue 13) includes what happens before any of our code runs:
the interpreter's start and the imports. Python has no clock for that, but Linux records
each process's start time in ``/proc/self/stat`` (field 22, clock ticks since boot), and
``CLOCK_BOOTTIME`` is the same clock now. Elsewhere the age is unknown (None).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

#: ``/proc/[pid]/stat``'s start time is field 22 (1-based); fields 3 onwards follow the
#: command name, which is in parentheses and may itself contain spaces or parentheses
_STARTTIME_AFTER_NAME = 22 - 3


def process_age(stat_path: Path = Path("/proc/self/stat")) -> float | None:
    """Seconds since the OS started this process (10 ms resolution on most kernels), or
    None where the start time cannot be read (not Linux, no ``/proc``)."""
    try:
        text = stat_path.read_text()
        ticks = os.sysconf("SC_CLK_TCK")
        now = time.clock_gettime(time.CLOCK_BOOTTIME)
    except (OSError, ValueError, AttributeError):
        return None
    return age_from_stat(text, now, ticks)


def age_from_stat(text: str, boot_seconds_now: float, ticks_per_second: int) -> float | None:
    """The age a ``/proc/[pid]/stat`` line gives at ``boot_seconds_now`` (module doc); None
    for a malformed line."""
    _, sep, rest = text.rpartition(")")
    fields = rest.split()
    if not sep or len(fields) <= _STARTTIME_AFTER_NAME or ticks_per_second <= 0:
        return None
    try:
        started = int(fields[_STARTTIME_AFTER_NAME]) / ticks_per_second
    except ValueError:
        return None
    return max(0.0, boot_seconds_now - started)

"""How long this process has run, by the wall clock, counting the interpreter's own start.

A run's whole-process time (issue 13) includes what happens before any of our code runs:
the interpreter's start and the first imports. Python has no clock for that. The OS's
record of the process's start (Linux ``/proc/self/stat``) is no answer either: a program
that the process ``exec``'d into keeps that start time, so a shell whose last command is
``psmscene`` (``bash -c '... && psmscene demo'``), or ``taskset``, would count the shell's
whole life, the commands it waited for included. What the process did before our first
line is the interpreter starting, which is CPU-bound work, so its CPU time then stands for
it (a wrapper that only ``exec``'d adds its own few milliseconds, not its waiting):
``psmscene.IMPORTED_AT`` records that CPU time and the wall clock when the package is first
imported, and the age is that CPU time plus the wall time since.
"""

from __future__ import annotations

import time

from psmscene import IMPORTED_AT


def process_age() -> float:
    """Seconds this process has run (module doc): its CPU seconds when psmscene was first
    imported, plus the wall-clock seconds since."""
    cpu_before, wall_at_import = IMPORTED_AT
    return cpu_before + (time.perf_counter() - wall_at_import)

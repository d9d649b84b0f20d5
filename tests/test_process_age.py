"""psmscene.process_age: the process's wall time, the interpreter's own start included
(issue 13)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time

import pytest

from psmscene.process_age import process_age

CODE = "import psmscene.process_age as p; print(p.process_age())"


def test_the_age_of_a_process_is_its_wall_time_since_it_started() -> None:
    """A child that imports psmscene, then waits half a second: its age is the caller's
    measure of it, less the exit (the interpreter's start counted by its CPU time)."""
    code = "import psmscene, time; time.sleep(0.5); " + CODE
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    outer = time.perf_counter() - start
    age = float(out.stdout)
    assert outer - 0.25 <= age <= outer


@pytest.mark.skipif(shutil.which("sh") is None, reason="needs a POSIX shell")
def test_a_shell_that_execs_the_interpreter_lends_it_none_of_its_waiting() -> None:
    """``sh -c 'sleep 1; exec python ...'``: the same process, whose OS start time is the
    shell's, but whose age counts from the interpreter's start."""
    cmd = f"sleep 1; exec '{sys.executable}' -c '{CODE}'"
    out = subprocess.run(["sh", "-c", cmd], capture_output=True, text=True, check=True)
    assert 0.0 < float(out.stdout) < 0.8


def test_the_age_grows_with_the_wall_clock() -> None:
    a = process_age()
    time.sleep(0.05)
    assert 0.05 <= process_age() - a < 0.5

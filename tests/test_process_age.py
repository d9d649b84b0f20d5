"""psmscene.process_age: the process's age from the OS's record of its start (issue 13)."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from psmscene.process_age import age_from_stat, process_age

LINUX_PROC = Path("/proc/self/stat").exists()


def _stat(name: str, starttime: int) -> str:
    # pid (comm) state ppid pgrp session tty tpgid flags minflt cminflt majflt cmajflt utime
    # stime cutime cstime priority nice num_threads itrealvalue starttime vsize ...
    rest = ["S", "1", "1", "1", "0", "-1", "0"] + ["0"] * 8 + ["20", "0", "1", "0"]
    return f"1234 ({name}) " + " ".join([*rest, str(starttime), "1000", "50"]) + "\n"


@pytest.mark.parametrize("name", ["python", "my prog", "a) (b", "x)"])
def test_the_start_time_is_read_past_any_command_name(name: str) -> None:
    assert age_from_stat(_stat(name, 12_345), 200.0, 100) == pytest.approx(200.0 - 123.45)


@pytest.mark.parametrize("text", ["", "1234 (python) S 1 1", "1234 python S", _stat("p", 0)[:-40]])
def test_a_malformed_stat_line_gives_no_age(text: str) -> None:
    assert age_from_stat(text, 10.0, 100) is None


def test_a_start_in_the_future_is_no_negative_age() -> None:
    assert age_from_stat(_stat("p", 5_000), 10.0, 100) == 0.0


@pytest.mark.skipif(not LINUX_PROC, reason="needs Linux /proc")
def test_the_age_of_a_process_is_its_wall_time_since_it_started() -> None:
    code = "import time; time.sleep(0.5); from psmscene.process_age import process_age; print(process_age())"
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    outer = time.perf_counter() - start
    age = float(out.stdout)
    assert 0.5 <= age <= outer + 0.02  # clock ticks: 10 ms resolution


def test_without_proc_the_age_is_unknown(tmp_path: Path) -> None:
    assert process_age(tmp_path / "missing") is None
    if LINUX_PROC:
        assert process_age() is not None

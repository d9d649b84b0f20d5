"""The program's exit: ``main()`` as the program ends the process itself (no interpreter
teardown) after the atexit handlers and with the streams flushed; with a list it returns."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from psmscene.cli import main
from psmscene.synth.cache import cached_scene


def _program(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)


def test_the_program_flushes_runs_atexit_and_keeps_the_exit_code(tmp_path: Path) -> None:
    seq = cached_scene("corner", seed=0, frames=3)
    code = (
        "import atexit, sys\n"
        "atexit.register(lambda: print('atexit ran', file=sys.stderr))\n"
        "from psmscene.cli import main\n"
        f"sys.argv = ['psmscene', 'info', {str(seq)!r}]\n"
        "print('buffered before', end='')\n"
        "sys.exit(main())\n"
    )
    r = _program(code)
    assert r.returncode == 0
    assert r.stdout.startswith("buffered before") and "frames" in r.stdout
    assert "atexit ran" in r.stderr
    bad = _program(
        "import sys\nfrom psmscene.cli import main\n"
        f"sys.argv = ['psmscene', 'info', {str(tmp_path / 'nope')!r}]\nsys.exit(main())\n"
    )
    assert bad.returncode == 2 and "nope" in bad.stderr


def test_a_live_thread_gets_a_normal_exit() -> None:
    code = (
        "import sys, threading, time\n"
        "from psmscene.cli import exit_now\n"
        "t = threading.Thread(target=lambda: (time.sleep(0.3), print('thread done')))\n"
        "t.start()\n"
        "exit_now(0)\n"
        "print('returned')\n"
    )
    r = _program(code)
    assert r.returncode == 0 and "returned" in r.stdout and "thread done" in r.stdout


def test_main_with_a_list_returns(tmp_path: Path) -> None:
    assert main(["info", str(tmp_path / "nope")]) == 2


def test_the_allocator_setting_is_accepted_here() -> None:
    """keep_freed_memory sets glibc's thresholds (Linux) and says whether it could."""
    import sys

    from psmscene.allocator import keep_freed_memory

    assert keep_freed_memory() is sys.platform.startswith("linux")

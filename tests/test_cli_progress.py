"""Progress bars: a tqdm bar on a terminal, nothing when stderr is not one or with --quiet."""

from __future__ import annotations

import io
import sys
from pathlib import Path

import pytest

from psmscene.cli import main
from psmscene.cli.progress import progress_bar
from psmscene.synth.cache import cached_scene


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_bar_only_on_a_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    with progress_bar(3, "seq") as bar:
        bar.update(3)
    assert "3/3" in term.getvalue()
    pipe = io.StringIO()  # isatty() is False
    monkeypatch.setattr(sys, "stderr", pipe)
    with progress_bar(3, "seq") as bar:
        bar.update(3)
    assert pipe.getvalue() == ""
    monkeypatch.setattr(sys, "stderr", term)
    before = term.getvalue()
    with progress_bar(3, "seq", quiet=True) as bar:
        bar.update(3)
    assert term.getvalue() == before


@pytest.mark.parametrize("quiet", [False, True])
def test_run_shows_a_bar_on_a_terminal_unless_quiet(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, quiet: bool
) -> None:
    seq = cached_scene("corner", seed=0, frames=10)
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    args = ["run", str(seq), "--out", str(tmp_path / "o"), "--no-overlays"]
    assert main(args + (["--quiet"] if quiet else [])) == 0
    shown = "10/10" in term.getvalue()
    assert shown != quiet


def test_no_bar_does_not_import_tqdm() -> None:
    import subprocess

    code = (
        "import sys\n"
        "from psmscene.cli.progress import progress_bar\n"
        "with progress_bar(3, 'x') as bar:\n"
        "    bar.update(2); bar.set_postfix_str('h', refresh=False)\n"
        "assert bar.n == 2 and bar.total == 3\n"
        "assert 'tqdm' not in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, stderr=subprocess.PIPE)

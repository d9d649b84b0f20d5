"""`psmscene demo` runs the main job end to end and leaves the pictures a new user looks at."""

from __future__ import annotations

from pathlib import Path

import pytest

from psmscene.cli import main


def test_demo_writes_the_pictures(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "demo"
    assert main(["demo", "--frames", "10", "--out", str(out)]) == 0
    said = capsys.readouterr().out
    assert "scores" in said
    # the start-up names the scene's rendering in it
    (line,) = [s for s in said.splitlines() if s.strip().startswith("whole process")]
    assert "(finding or rendering the scene" in line
    for name in ("map.png", "occupancy.png", "occupancy.yaml", "interpretation.json"):
        assert (out / name).is_file(), name
    assert [p.name for p in (out / "overlays").glob("*.png")] == ["0.000000.png"]

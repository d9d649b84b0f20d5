"""`psmscene bench`: honest timing (wall clock, one core, one thread) with the whole process."""

import json
import os
from pathlib import Path

import pytest

from psmscene.cli import main
from psmscene.synth.cache import cached_scene


@pytest.mark.slow
def test_bench_times_by_the_wall_clock_on_one_core_with_the_whole_process(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tiny_seq = cached_scene("corner", seed=0, frames=30)
    out = tmp_path / "bench.json"
    affinity = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    try:
        args = ["bench", str(tiny_seq), "--frames", "3", "--json", str(out)]
        assert main([*args, "--process-runs", "2"]) == 0
        if affinity is not None:
            assert len(os.sched_getaffinity(0)) == 1  # pinned
    finally:
        if affinity is not None:
            os.sched_setaffinity(0, affinity)
    said = capsys.readouterr().out
    assert "wall clock" in said and "OpenCV threads 1" in said and "median of 2 runs" in said
    doc = json.loads(out.read_text())
    assert doc["summary"]["clock"] == "wall"
    seq = doc["sequences"][0]
    assert seq["frames"] == 3
    proc = seq["process"]
    assert (
        proc["frames"] == 3
        and proc["wall_s"] > 0
        and proc["fps"] == pytest.approx(3 / proc["wall_s"])
    )
    assert proc["runs"] == 2 and len(proc["wall_s_runs"]) == 2
    assert min(proc["wall_s_runs"]) <= proc["wall_s"] <= max(proc["wall_s_runs"])
    # the whole process includes start-up and writing: slower than the sum of its frames
    assert proc["wall_s"] > 3 * seq["total"]["median_ms"] / 1000.0
    parts = proc["parts_s"]  # the runs say where their time went
    assert set(parts) == {"total", "startup", "first_frame", "frames", "outputs"}
    assert parts["startup"] > 0 and parts["first_frame"] > 0
    assert parts["total"] <= proc["wall_s"] + 0.02
    assert "of which start-up" in said


def test_bench_process_runs_below_one_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "--process-runs", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--process-runs" in err[0] and "at least 1" in err[0]

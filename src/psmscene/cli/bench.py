"""`psmscene bench [SEQ ...]`: per-stage timing of the pipeline, one core, JSON to compare.

For every sequence (default: the five built-in synthetic scenes, rendered and cached on
first use) it runs the whole pipeline frame by frame (:class:`psmscene.interpret.Interpreter`, whose
stage 1 is :class:`psmscene.perceive.Perception`), labels painted every ``--label-every``
frames as `psmscene run` does, and reports per stage the median and 95th percentile
milliseconds per frame, frames per second end to end (decoding included), the hypothesis
count, peak memory and the machine. ``--json PATH`` writes the same as JSON.

Honest by default: the process is pinned to one core (the first of its allowed CPUs;
``--no-pin`` keeps the affinity it was given), OpenCV and numba run one thread, stages are
timed by the wall clock (``--clock cpu``: this thread's CPU time, which under-counts work
on other threads but is robust to other load), and the whole process of ``psmscene run``
(start-up, decoding, outputs written) is timed too: a child process on the same core, by
the wall clock (``--no-process`` skips it).
"""

from __future__ import annotations

import os

# one core: set before numpy / OpenCV load their thread pools. Not NUMBA_NUM_THREADS: numba
# re-reads it at every compilation and refuses a change once its threads run (this module is
# also imported in-process, by the CLI and the tests); one_thread() sets numba's count.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import resource  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

from psmscene.cli.common import (  # noqa: E402
    add_config_option,
    command_parser,
    load_config,
    require_at_least,
)

SCENES = ("corner", "lab", "corridor", "intersection", "empty_room")
STAGES = ("decode", "backproject", "ground", "pose", "features", "hypotheses", "labels")


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = command_parser(
        sub,
        "bench",
        description="Time every stage of the pipeline, one core, on sequences (default: the "
        "five built-in synthetic scenes). Medians and p95 in ms per 640x480 frame.",
    )
    p.add_argument("seqs", nargs="*", type=Path, metavar="SEQ", help="sequence folders")
    p.add_argument("--frames", type=int, default=None, help="at most N frames per sequence")
    p.add_argument("--label-every", type=int, default=10, help="paint labels every N frames")
    p.add_argument("--json", type=Path, default=None, help="also write the results as JSON")
    add_config_option(p)
    p.add_argument(
        "--pipelined",
        action="store_true",
        help="also time the two-core pipelined mode (frame t+1 perceived during frame t)",
    )
    p.add_argument(
        "--clock",
        choices=("wall", "cpu"),
        default="wall",
        help="time stages by the wall clock (default) or by this thread's CPU time (robust "
        "to other load on a shared machine, but blind to work on other threads)",
    )
    p.add_argument("--no-pin", action="store_true", help="do not pin the process to one core")
    p.add_argument(
        "--no-process",
        action="store_true",
        help="skip the whole-process timing of `psmscene run` (a child process per sequence)",
    )
    p.add_argument(
        "--process-runs",
        type=int,
        default=1,
        metavar="N",
        help="whole-process runs per sequence; the median is reported with the range "
        "(a shared machine's speed drifts by 20-40 %% between runs)",
    )
    return p


def pin_one_core() -> int | None:
    """Pin this process (and the children it starts) to the first core it may run on;
    returns that core, or None where the platform cannot pin."""
    if not hasattr(os, "sched_setaffinity"):
        return None
    core = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {core})
    return core


def one_thread() -> str:
    """OpenCV and numba on one thread; says what was set."""
    import cv2

    cv2.setNumThreads(1)
    said = [f"OpenCV threads {cv2.getNumThreads()}"]
    try:
        import numba

        numba.set_num_threads(1)
        said.append(f"numba threads {numba.get_num_threads()}")
    except (ImportError, ValueError):
        pass
    return ", ".join(said)


def bench_process(
    path: Path, frames: int | None, label_every: int, config: Path | None, runs: int = 1
) -> dict[str, Any]:
    """Wall-clock seconds and frames per second of the whole ``psmscene run`` process on
    ``path`` (start-up, decoding, every output written), in a child on this process's
    cores; also the child's CPU seconds (user + system). With ``runs`` > 1 the figures
    are the medians of that many runs, and ``wall_s_runs`` holds each run's wall time."""
    import subprocess
    import sys
    import tempfile

    import numpy as np

    from psmscene.cli.run import WHOLE_PROCESS_PARTS, parse_whole_process
    from psmscene.io.sequence import open_sequence

    n = len(open_sequence(path))
    n = n if frames is None else min(frames, n)
    walls: list[float] = []
    cpus: list[float] = []
    parts: list[dict[str, float]] = []
    for _ in range(max(1, runs)):
        with tempfile.TemporaryDirectory(prefix="psmscene-bench-") as tmp:
            # not --quiet: the summary says where the time went (the progress bar is drawn
            # only on a terminal, so a captured run has none)
            cmd = [sys.executable, "-m", "psmscene", "run", str(path), "--out", tmp]
            cmd += ["--label-every", str(label_every)]
            if frames is not None:
                cmd += ["--max-frames", str(frames)]
            if config is not None:
                cmd += ["--config", str(config)]
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            start = time.perf_counter()
            proc = subprocess.run(cmd, capture_output=True, text=True)
            elapsed = time.perf_counter() - start
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if proc.returncode != 0:
            lines = proc.stderr.strip().splitlines()
            return {"error": lines[-1] if lines else f"exit code {proc.returncode}"}
        walls.append(elapsed)
        cpus.append((after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime))
        part = parse_whole_process(proc.stdout)
        if part is not None:
            parts.append(part)
    wall = float(np.median(walls))
    out: dict[str, Any] = {
        "frames": n,
        "wall_s": wall,
        "cpu_s": float(np.median(cpus)),
        "fps": n / wall,
        "runs": len(walls),
        "wall_s_runs": walls,
    }
    if len(parts) == len(walls):  # each run said where its time went
        out["parts_s"] = {k: float(np.median([p[k] for p in parts])) for k in WHOLE_PROCESS_PARTS}
    return out


def _percentiles(values: list[float]) -> dict[str, float]:
    import numpy as np

    if not values:
        return {"median_ms": float("nan"), "p95_ms": float("nan")}
    arr = 1000.0 * np.asarray(values)
    return {"median_ms": float(np.median(arr)), "p95_ms": float(np.percentile(arr, 95))}


def bench_sequence(
    path: Path, cfg: Any, frames: int | None, label_every: int, clock: Any = time.perf_counter
) -> dict[str, Any]:
    """Time the pipeline on one sequence; returns the per-stage statistics (``clock``)."""
    import numpy as np

    from psmscene.interpret import Interpreter
    from psmscene.io.sequence import open_sequence

    seq = open_sequence(path)
    n = len(seq) if frames is None else min(frames, len(seq))
    interp = Interpreter(cfg, clock=clock)
    per_stage: dict[str, list[float]] = {s: [] for s in STAGES}
    totals: list[float] = []
    hyps: list[int] = []
    start = time.perf_counter()
    for i in range(n):
        t0 = clock()
        labels = i % label_every == 0
        frame = seq.read(i, colour=labels and cfg.output.overlays)  # as `psmscene run` reads
        t1 = clock()
        result = interp.step(frame, labels=labels)
        t2 = clock()
        per_stage["decode"].append(t1 - t0)
        for k, v in result.timings.items():
            per_stage[k].append(v)
        totals.append(t2 - t0)
        hyps.append(result.hypotheses)
    elapsed = time.perf_counter() - start
    stats = {k: _percentiles(v) for k, v in per_stage.items()}
    stats["labels"]["per_frame_ms"] = 1000.0 * sum(per_stage["labels"]) / max(n, 1)
    total = _percentiles(totals)
    return {
        "sequence": str(path),
        "frames": n,
        "stages": stats,
        "total": total,
        "fps_wall": n / elapsed if elapsed > 0 else float("nan"),
        "fps_median": 1000.0 / total["median_ms"] if total["median_ms"] > 0 else float("nan"),
        "hypotheses_median": float(np.median(hyps)) if hyps else 0.0,
        "hypotheses_max": int(max(hyps)) if hyps else 0,
    }


def bench_pipelined(path: Path, cfg: Any, frames: int | None, label_every: int) -> dict[str, Any]:
    """Wall-clock frames per second of the whole run, sequential against pipelined (two
    processes, :mod:`psmscene.pipeline`), in the same run."""
    from psmscene.interpret import Interpreter
    from psmscene.io.sequence import open_sequence
    from psmscene.pipeline import run_pipelined

    seq = open_sequence(path)
    n = len(seq) if frames is None else min(frames, len(seq))
    start = time.perf_counter()
    interp = Interpreter(cfg)
    for _ in interp.run((seq.read(i) for i in range(n)), lambda f: f.index % label_every == 0):
        pass
    sequential = n / (time.perf_counter() - start)
    start = time.perf_counter()
    frames = (seq.read(i) for i in range(n))
    _, results = run_pipelined(frames, cfg, lambda i: i % label_every == 0)
    count = sum(1 for _ in results)
    pipelined = count / (time.perf_counter() - start)
    return {
        "sequential_fps": sequential,
        "pipelined_fps": pipelined,
        "gain": pipelined / sequential,
    }


def machine() -> dict[str, Any]:
    import cv2
    import numpy as np

    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "numpy": np.__version__,
        "opencv": cv2.__version__,
        "load_average": os.getloadavg() if hasattr(os, "getloadavg") else None,
    }


def run(args: argparse.Namespace) -> int:
    require_at_least("--process-runs", args.process_runs, 1)
    core = None if args.no_pin else pin_one_core()
    threads = one_thread()
    where = "not pinned" if core is None else f"pinned to core {core}"
    print(f"bench: {where}, {threads}, stages timed by the {args.clock} clock")
    cfg = load_config(args.config)
    seqs: list[Path] = list(args.seqs)
    if not seqs:
        from psmscene.synth.cache import cached_scene

        seqs = [cached_scene(name) for name in SCENES]
    results = []
    for path in seqs:
        clock = time.thread_time if args.clock == "cpu" else time.perf_counter
        r = bench_sequence(path, cfg, args.frames, args.label_every, clock)
        r["clock"] = args.clock
        results.append(r)
        st = r["stages"]
        line = "  ".join(f"{k} {st[k]['median_ms']:.1f}" for k in STAGES)
        print(
            f"{Path(r['sequence']).name}: {r['frames']} frames, median frame "
            f"{r['total']['median_ms']:.1f} ms {args.clock} ({r['fps_median']:.1f} fps), p95 "
            f"{r['total']['p95_ms']:.1f}; wall-clock {r['fps_wall']:.1f} fps, "
            f"hypotheses {r['hypotheses_median']:.0f} (max {r['hypotheses_max']})"
        )
        print(f"  median ms: {line}  (labels amortised {st['labels']['per_frame_ms']:.1f})")
        if not args.no_process:
            r["process"] = pr = bench_process(
                path, args.frames, args.label_every, args.config, args.process_runs
            )
            if "error" in pr:
                print(f"  whole process: psmscene run failed: {pr['error']}")
            else:
                spread = (
                    f", median of {pr['runs']} runs ({min(pr['wall_s_runs']):.2f}-"
                    f"{max(pr['wall_s_runs']):.2f} s)"
                    if pr["runs"] > 1
                    else ""
                )
                print(
                    f"  whole process: psmscene run {pr['frames']} frames in {pr['wall_s']:.2f} s "
                    f"wall ({pr['fps']:.1f} fps), {pr['cpu_s']:.2f} s CPU{spread}"
                )
                if "parts_s" in pr:
                    ps = pr["parts_s"]
                    print(
                        f"    of which start-up {ps['startup']:.2f} s, first frame "
                        f"{ps['first_frame']:.2f} s, the other frames {ps['frames']:.2f} s, "
                        f"outputs {ps['outputs']:.2f} s (as the run says, median)"
                    )
        if args.pipelined:
            r["pipelined"] = bench_pipelined(path, cfg, args.frames, args.label_every)
            pl = r["pipelined"]
            print(
                f"  two cores: sequential {pl['sequential_fps']:.1f} fps, pipelined "
                f"{pl['pipelined_fps']:.1f} fps (x{pl['gain']:.2f}, wall clock)"
            )
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    import numpy as np

    medians = [r["total"]["median_ms"] for r in results]
    summary = {
        "median_frame_ms": float(np.median(medians)),
        "fps_of_median": 1000.0 / float(np.median(medians)),
        "peak_memory_mb": peak_mb,
        "clock": args.clock,
        "pinned_core": core,
        "threads": threads,
    }
    procs = [r["process"]["fps"] for r in results if "fps" in r.get("process", {})]
    if procs:
        summary["process_fps_min"] = float(min(procs))
    print(
        f"overall: median of the sequences' median frame {summary['median_frame_ms']:.1f} ms "
        f"({summary['fps_of_median']:.1f} fps), peak memory {peak_mb:.0f} MB"
        + (f"; whole process at least {min(procs):.1f} fps" if procs else "")
    )
    if args.json:
        from psmscene.io.atomic import write_json_atomic

        write_json_atomic(
            args.json, {"machine": machine(), "summary": summary, "sequences": results}
        )
        print(f"wrote {args.json}")
    return 0

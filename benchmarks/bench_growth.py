"""Cost growth over a long run: time per frame, hypothesis count and memory at frame ~50
against frame ~950 of a 1,000-frame synthetic run (the robot drives the corridor back
and forth). One thread; times are thread CPU time (robust on a shared machine).

    PYTHONPATH=src python benchmarks/bench_growth.py [--frames 1000] [--window 50]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import resource  # noqa: E402
import time  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from psmscene.config import Config  # noqa: E402
from psmscene.interpret import STAGES, Interpreter  # noqa: E402
from psmscene.io.sequence import open_sequence  # noqa: E402
from psmscene.synth.cache import cached_scene  # noqa: E402


def rss_mb() -> float:
    """Current resident set size, MB (Linux /proc)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except OSError:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scene", default="corridor")
    ap.add_argument("--frames", type=int, default=1000)
    ap.add_argument("--window", type=int, default=50, help="frames around 50 and N-50")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    seq = open_sequence(cached_scene(args.scene, frames=args.frames))
    interp = Interpreter(Config(), clock=time.thread_time)
    rows = []
    stages: list[list[float]] = []
    for frame in seq:
        t0 = time.thread_time()
        r = interp.step(frame, labels=frame.index % 10 == 0)
        rows.append(
            (frame.index, time.thread_time() - t0, r.hypotheses, len(r.model.walls), rss_mb())
        )
        stages.append([r.timings.get(k, 0.0) for k in STAGES])
    a = np.array(rows)
    st = np.array(stages)
    half = args.window // 2
    for centre in (50, args.frames - 50):
        m = (a[:, 0] >= centre - half) & (a[:, 0] < centre + half)
        print(
            f"frames {centre - half}-{centre + half - 1}: median {1000 * np.median(a[m, 1]):.1f} ms "
            f"cpu, hypotheses median {np.median(a[m, 2]):.0f} max {a[m, 2].max():.0f}, "
            f"walls {np.median(a[m, 3]):.0f}, RSS {np.median(a[m, 4]):.0f} MB"
        )
        print(
            "   stages (median ms): "
            + "  ".join(f"{k} {1000 * np.median(st[m, j]):.1f}" for j, k in enumerate(STAGES))
        )
    early = (a[:, 0] >= 50 - half) & (a[:, 0] < 50 + half)
    late = (a[:, 0] >= args.frames - 50 - half) & (a[:, 0] < args.frames - 50 + half)
    ratio = np.median(a[late, 1]) / np.median(a[early, 1])
    print(
        f"late / early time per frame: {ratio:.2f}; hypotheses max over the run {a[:, 2].max():.0f}"
    )
    print(f"RSS at frame 100 {a[100, 4]:.0f} MB, at the end {a[-1, 4]:.0f} MB")


if __name__ == "__main__":
    main()

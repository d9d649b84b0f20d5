"""Render the synthetic scenes and report speed, size and the measured statistics.

    /work/venv/bin/python benchmarks/bench_synth.py                 # every scene, full length
    /work/venv/bin/python benchmarks/bench_synth.py --scenes corner --frames 40 --stages

Per scene: frames, rate, travel, wall-clock and CPU seconds (total and per frame), size on
disk, clutterness (mean over frames i % 10 == 0 of clutter / scored pixels) and the share of
valid depth. ``--stages`` adds the median CPU milliseconds of each per-frame stage. For
one-core figures run it under ``taskset -c 0``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from psmscene.synth import Synthesizer, get_scene, scene_names, write_sequence
from psmscene.synth.render import sample_surfaces


def stage_times(name: str, frames: int = 12) -> dict[str, float]:
    """Median CPU milliseconds of the per-frame stages over ``frames`` frames."""
    sc = get_scene(name)
    syn = Synthesizer(sc.world, sc.camera, sc.sensor, 0)
    acc: dict[str, list[float]] = {}

    def clock(key: str, t0: float) -> float:
        t = time.process_time()
        acc.setdefault(key, []).append(1000 * (t - t0))
        return t

    for i in np.linspace(0, sc.frames - 1, frames).astype(int):
        rng = np.random.default_rng([0, int(i)])
        t = time.process_time()
        hits = syn.renderer.cast(sc.world_from_camera(int(i)))
        t = clock("cast", t)
        sample = sample_surfaces(hits, syn.renderer.table)
        t = clock("surfaces", t)
        depth = syn.sensor.measure_depth(hits.depth, sample.cos_incidence, rng)
        t = clock("depth noise", t)
        color = syn.shader.shade(sample, hits.surface, hits.depth)
        t = clock("shade", t)
        rgb = syn.sensor.measure_color(color, rng)
        t = clock("colour noise", t)
        cv2.imencode(".jpg", rgb, [cv2.IMWRITE_JPEG_QUALITY, 95])
        t = clock("jpeg", t)
        cv2.imencode(
            ".png", np.rint(depth * 5000).astype(np.uint16), [cv2.IMWRITE_PNG_COMPRESSION, 1]
        )
        t = clock("depth png", t)
        labels = syn.renderer.table.label[hits.surface]
        cv2.imencode(".png", labels, [cv2.IMWRITE_PNG_COMPRESSION, 3])
        clock("label png (x1)", t)
    return {k: statistics.median(v) for k, v in acc.items()}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", nargs="*", default=scene_names())
    ap.add_argument("--frames", type=int, default=None, help="default: each scene's own")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None, help="keep the sequences here")
    ap.add_argument("--stages", action="store_true", help="also time the per-frame stages")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    header = (
        f"{'scene':<13}{'frames':>7}{'Hz':>5}{'travel m':>9}{'wall s':>8}{'cpu s':>7}"
        f"{'cpu s/fr':>9}{'MB':>7}{'clutter':>8}{'target':>7}{'valid':>7}"
    )
    print(header)
    with tempfile.TemporaryDirectory() as tmp:
        root = args.out or Path(tmp)
        for name in args.scenes:
            cpu0 = time.process_time()
            s = write_sequence(name, root / name, seed=args.seed, frames=args.frames, force=True)
            cpu = time.process_time() - cpu0
            sc = get_scene(name)
            print(
                f"{name:<13}{s.frames:>7}{s.rate:>5.0f}{s.travel:>9.2f}{s.seconds:>8.1f}{cpu:>7.1f}"
                f"{cpu / s.frames:>9.3f}{s.bytes / 1e6:>7.1f}{s.clutterness:>8.1%}"
                f"{sc.target_clutterness:>7.1%}{s.valid_share:>7.1%}",
                flush=True,
            )
    if args.stages:
        for name in args.scenes:
            times = stage_times(name)
            total = sum(times.values())
            parts = ", ".join(f"{k} {v:.0f}" for k, v in times.items())
            print(f"{name}: median CPU ms per frame: {parts}; sum {total:.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

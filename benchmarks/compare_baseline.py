"""The multi-plane RANSAC baseline on the synthetic scenes, optionally beside psmscene's scores.

    /work/venv/bin/python benchmarks/compare_baseline.py [--scenes corner lab ...]
        [--ours DIR] [--json PATH] [--out DIR] [--set key=value ...] [--all-cores]

Runs benchmarks/baseline_ransac.py on each scene (psmscene.synth.cache.cached_scene: reused
if already rendered) and prints, per scene and overall (the mean over all scored frames of
all scenes, psmscene.evaluation.combine), Plane and Scene Accuracy and the median wall-clock
and CPU milliseconds per labelled frame (labelling only, no image I/O), pinned to one CPU
unless ``--all-cores`` (the machine is shared: times are noisy, medians are quoted).
With ``--ours DIR``, DIR/SCENE/metrics.json (written by ``psmscene run``) is read and
printed alongside; its overall figure is the mean over the per-frame records of all
scenes, as combine computes it. ``--json PATH`` writes the table.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # per-frame figures are quoted for one core

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from dataclasses import asdict  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from baseline_ransac import (  # noqa: E402
    RunResult,
    add_params_arguments,
    params_from_arguments,
    run_sequence,
)

from psmscene.evaluation import combine  # noqa: E402
from psmscene.io.atomic import write_json_atomic  # noqa: E402
from psmscene.synth.cache import cached_scene  # noqa: E402

SCENES = ("corner", "lab", "corridor", "intersection", "empty_room")


def read_ours(root: Path, scene: str) -> dict[str, Any] | None:
    """DIR/SCENE/metrics.json of ``psmscene run``, or None when absent."""
    path = root / scene / "metrics.json"
    if not path.is_file():
        return None
    return json.loads(path.read_text())


def _ours_overall(ours: list[dict[str, Any]]) -> dict[str, float] | None:
    frames = [f for m in ours for f in m.get("per_frame", [])]
    if not frames:
        return None
    return {
        "plane_accuracy": float(np.mean([f["plane_accuracy"] for f in frames])),
        "scene_accuracy": float(np.mean([f["scene_accuracy"] for f in frames])),
        "frames_scored": len(frames),
    }


def _row(name: str, res: dict[str, Any], ours: dict[str, Any] | None, with_ours: bool) -> str:
    line = (
        f"{name:14s} {res['frames_scored']:6d} {res['plane_accuracy']:7.4f} "
        f"{res['scene_accuracy']:7.4f} {res['ms_per_frame']:9.1f} {res['cpu_ms_per_frame']:8.1f}"
    )
    if with_ours:
        if ours is None:
            line += f" {'-':>8s} {'-':>8s}"
        else:
            line += f" {ours['plane_accuracy']:8.4f} {ours['scene_accuracy']:8.4f}"
    return line


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", nargs="+", default=list(SCENES), choices=SCENES, metavar="NAME")
    ap.add_argument("--ours", type=Path, metavar="DIR", help="DIR/SCENE/metrics.json of ours")
    ap.add_argument("--json", type=Path, metavar="PATH", help="write the table as JSON")
    ap.add_argument("--out", type=Path, metavar="DIR", help="keep the baseline's outputs here")
    add_params_arguments(ap)
    args = ap.parse_args(argv)
    params = params_from_arguments(args)
    tmp = None
    if args.out is None:
        tmp = tempfile.TemporaryDirectory(prefix="psm-baseline-")
        out_root = Path(tmp.name)
    else:
        out_root = args.out
    results: dict[str, RunResult] = {}
    rows: dict[str, dict[str, Any]] = {}
    ours: dict[str, dict[str, Any] | None] = {}
    for scene in args.scenes:
        res = run_sequence(cached_scene(scene), out_root / scene, params, name=scene)
        results[scene] = res
        m = res.metrics
        rows[scene] = {
            "plane_accuracy": m.plane_accuracy,
            "scene_accuracy": m.scene_accuracy,
            "frames_scored": m.frames_scored,
            "ms_per_frame": res.median_ms,
            "cpu_ms_per_frame": res.median_cpu_ms,
        }
        ours[scene] = read_ours(args.ours, scene) if args.ours else None
    overall = combine([r.metrics for r in results.values()])
    all_ms = [t for r in results.values() for t in r.wall_ms]
    all_cpu = [t for r in results.values() for t in r.cpu_ms]
    rows["overall"] = {
        "plane_accuracy": overall.plane_accuracy,
        "scene_accuracy": overall.scene_accuracy,
        "frames_scored": overall.frames_scored,
        "ms_per_frame": float(np.median(all_ms)) if all_ms else float("nan"),
        "cpu_ms_per_frame": float(np.median(all_cpu)) if all_cpu else float("nan"),
    }
    ours_all = [m for m in ours.values() if m is not None]
    ours["overall"] = _ours_overall(ours_all)
    with_ours = args.ours is not None
    head = (
        f"{'scene':14s} {'frames':>6s} {'plane':>7s} {'scene':>7s} {'ms/frame':>9s} {'CPU ms':>8s}"
    )
    if with_ours:
        head += f" {'ours pl':>8s} {'ours sc':>8s}"
    print("baseline: multi-plane RANSAC (Open3D segment_plane), per frame")
    print(head)
    for name, res in rows.items():
        print(_row(name, res, ours.get(name), with_ours))
    if args.json:
        doc: dict[str, Any] = {"params": asdict(params), "baseline": rows}
        if with_ours:
            doc["ours"] = {
                k: None
                if v is None
                else {key: v[key] for key in ("plane_accuracy", "scene_accuracy") if key in v}
                for k, v in ours.items()
            }
        write_json_atomic(args.json, doc)
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

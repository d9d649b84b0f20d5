"""The suite benchmark: accuracy on randomised scenes the method was not tuned on (issue 10).

    PYTHONPATH=src python benchmarks/suite.py --range validation --out /tmp/suite
        [--per-family 10] [--frames 60] [--methods ours no_clutter no_priors ransac] [--jobs 2]
        [--engine local|ray] [--set section.key=value ...]

Seeds are split once, here, into a development range (``DEVELOPMENT``: seeds 0-9999 of each
family, for tuning) and a validation range (``VALIDATION``: seeds 10000-19999, never looked
at while tuning). ``--per-family N`` takes the first N seeds of the range for each family
(corridor, junction, room, hall). Each scene is rendered once into ``OUT/seq`` (the first
``--frames`` frames of its 120), then every method runs on it into ``OUT/runs/METHOD``,
through the engine of ``psmscene batch`` (``psmscene.batch.run_batch``: a local process
pool by default, ``--engine ray`` for Ray; complete runs are reused):

* ``ours``: what ``psmscene run`` does, with the default configuration;
* ``no_clutter``: as ``psmscene run --no-clutter`` (the paper's ablation, III);
* ``no_priors``: ``[hypotheses] physical_priors = false`` (our validity priors off);
* ``ransac``: ``benchmarks/baseline_ransac.py``, the per-frame Open3D RANSAC labeller
  (needs the ``open3d`` extra; skipped with a note when it is missing).

The table (``OUT/suite.md`` and ``OUT/suite.json``) gives per family and overall the mean,
5th percentile and worst Plane / Scene Accuracy over scenes (CONTRACT.md section 3) and the
**wall-loss rate**: over the scored frames where the camera sees a true wall over at least
10 % of the image (its own pixels, in gt/scene) and has seen it in at least 10 frames so
far, the share where under 90 % of its pixels in gt/plane are labelled as a wall (any wall
id) in labels/plane. The last column counts a wall in view by its gt/plane pixels instead
(the first version of the measure): there a wall beyond the sensor's range owns the pixels
of the clutter before it, and is "in view" though the camera never sees it
(``psmscene.evaluation.wallloss``). Per family, a last row, *bound: walls seen so far*,
gives the best Plane Accuracy of a method that labels the walls it has seen perfectly and
guesses none: gt/plane scores a clutter pixel by the wall behind it even where no frame so
far has shown that wall (``psmscene.evaluation.seen_bound``; the same for every method; a
method that extrapolates walls can beat it on some scenes).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

FAMILIES = ("corridor", "junction", "room", "hall")
DEVELOPMENT = range(0, 10_000)
VALIDATION = range(10_000, 20_000)
METHODS = ("ours", "no_clutter", "no_priors", "ransac")
# the psmscene methods as `psmscene batch` grid values (section.key, preset, no_clutter)
BATCH_VALUES: dict[str, tuple[tuple[str, Any], ...]] = {
    "ours": (),
    "no_clutter": (("no_clutter", True),),
    "no_priors": (("hypotheses.physical_priors", False),),
}
HERE = Path(__file__).resolve().parent


@dataclass(frozen=True)
class Scene:
    family: str
    seed: int
    frames: int
    root: Path

    @property
    def name(self) -> str:
        return f"{self.family}-{self.seed}"

    @property
    def seq(self) -> Path:
        return self.root / "seq" / self.name

    def out(self, method: str) -> Path:
        return self.root / "runs" / method / self.name


def _render(scene: Scene) -> None:
    if (scene.seq / "gt" / "synth.json").is_file():
        return
    from psmscene.synth.random_scenes import random_scene
    from psmscene.synth.writer import write_sequence

    write_sequence(random_scene(scene.seed, scene.family), scene.seq, frames=scene.frames,
                   force=True)  # fmt: skip


def _ransac(task: tuple[Path, Path]) -> str:
    """Run the RANSAC baseline on (seq, out) unless done; '' or its one-line error."""
    seq, out = task
    if (out / "metrics.json").is_file():
        return ""
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    src = str(HERE.parent / "src")
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.run([sys.executable, str(HERE / "baseline_ransac.py"), str(seq), str(out)],
                          capture_output=True, text=True, env=env)  # fmt: skip
    if proc.returncode != 0 or not (out / "metrics.json").is_file():
        return (proc.stderr.strip().splitlines() or ["no output"])[-1]
    return ""


def _row(task: tuple[Scene, str, str, float, bool]) -> dict[str, Any]:
    """The table row of one finished (scene, method): its scores and wall loss; with the
    last element true (the scene's first method), also the scene's bound of walls seen so
    far, which is the same for every method."""
    from psmscene.evaluation.seen_bound import seen_wall_bound
    from psmscene.evaluation.wallloss import wall_loss, walls_in_view

    scene, method, error, seconds, with_bound = task
    row: dict[str, Any] = {"family": scene.family, "seed": scene.seed, "method": method}
    if error:
        return {**row, "error": error}
    out = scene.out(method)
    m = json.loads((out / "metrics.json").read_text())
    lost, eligible = wall_loss(walls_in_view(scene.seq, out))
    lost_p, eligible_p = wall_loss(walls_in_view(scene.seq, out, in_view="plane"))
    if with_bound:
        row["plane_bound"] = seen_wall_bound(scene.seq)
    return {**row, "plane": m["plane_accuracy"], "scene": m["scene_accuracy"],
            "clutterness": m.get("clutterness"), "lost": lost, "eligible": eligible,
            "lost_plane_px": lost_p, "eligible_plane_px": eligible_p,
            "seconds": seconds}  # fmt: skip


def run_suite(
    scenes: list[Scene],
    methods: tuple[str, ...],
    engine: str,
    jobs: int,
    extra: tuple[tuple[str, Any], ...] = (),
) -> list[dict[str, Any]]:
    """Render the scenes, run every method on every scene through the batch engine
    (``psmscene.batch.run_batch``; the RANSAC baseline as a task of the same engine), and
    return the rows, scene-major in method order."""
    from psmscene.batch import Pair, run_batch, run_tasks

    run_tasks(_render, scenes, engine, jobs)
    ours = [m for m in methods if m in BATCH_VALUES]
    pairs = [Pair(s.seq, s.out(m), BATCH_VALUES[m] + extra) for s in scenes for m in ours]

    def progress(i: int, _: object) -> None:
        print(f"\r{i + 1}/{len(pairs)} runs", end="", file=sys.stderr, flush=True)

    done: dict[tuple[str, str], tuple[str, float]] = {}
    for pair, r in zip(pairs, run_batch(pairs, engine, jobs, on_done=progress), strict=True):
        done[(pair.seq.name, pair.out.parent.name)] = (r.error, r.seconds)
    print(file=sys.stderr)
    if "ransac" in methods:
        tasks = [(s.seq, s.out("ransac")) for s in scenes]
        for s, err in zip(scenes, run_tasks(_ransac, tasks, engine, jobs), strict=True):
            done[(s.name, "ransac")] = (err, 0.0)
    rows = [(s, m, *done[(s.name, m)], m == methods[0]) for s in scenes for m in methods]
    return run_tasks(_row, rows, engine, jobs)


def _stats(values: list[float]) -> tuple[float, float, float]:
    a = np.array(values, dtype=np.float64)
    return float(a.mean()), float(np.percentile(a, 5)), float(a.min())


def summarise(rows: list[dict[str, Any]], methods: tuple[str, ...]) -> tuple[str, dict[str, Any]]:
    """The markdown table and its JSON form."""
    ok = [r for r in rows if "error" not in r]
    table: dict[str, Any] = {}
    lines = [
        "| family | method | scenes | Plane mean | p5 | worst | Scene mean | p5 | worst "
        "| wall loss | (by gt/plane) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for family in (*FAMILIES, "all"):
        for method in methods:
            sel = [r for r in ok if r["method"] == method and family in ("all", r["family"])]
            if not sel:
                continue
            p = _stats([r["plane"] for r in sel])
            s = _stats([r["scene"] for r in sel])
            lost = sum(r["lost"] for r in sel)
            eligible = sum(r["eligible"] for r in sel)
            loss = lost / eligible if eligible else 0.0
            lost_p = sum(r.get("lost_plane_px", 0) for r in sel)
            eligible_p = sum(r.get("eligible_plane_px", 0) for r in sel)
            loss_p = lost_p / eligible_p if eligible_p else 0.0
            table[f"{family}/{method}"] = {"scenes": len(sel), "plane": p, "scene": s,
                                           "wall_loss": loss, "wall_frames": eligible,
                                           "wall_loss_plane_px": loss_p,
                                           "wall_frames_plane_px": eligible_p}  # fmt: skip
            lines.append(
                f"| {family} | {method} | {len(sel)} | {100 * p[0]:.2f} | {100 * p[1]:.2f} | "
                f"{100 * p[2]:.2f} | {100 * s[0]:.2f} | {100 * s[1]:.2f} | {100 * s[2]:.2f} | "
                f"{100 * loss:.1f} % of {eligible} | {100 * loss_p:.1f} % of {eligible_p} |"
            )
        # the best Plane Accuracy of a method that labels the walls it has seen and guesses
        # none (a property of the scenes, the same for every method; seen_bound)
        sel = [r for r in ok if r["method"] == methods[0] and family in ("all", r["family"])]
        bounds = [r["plane_bound"] for r in sel if not math.isnan(r.get("plane_bound", math.nan))]
        if bounds:
            b = _stats(bounds)
            table[f"{family}/seen_wall_bound"] = {"scenes": len(bounds), "plane": b}
            lines.append(
                f"| {family} | *bound: walls seen so far* | {len(bounds)} | {100 * b[0]:.2f} | "
                f"{100 * b[1]:.2f} | {100 * b[2]:.2f} | | | | | |"
            )
    errors = [r for r in rows if "error" in r]
    for r in errors:
        lines.append(f"\nfailed: {r['method']} on {r['family']}-{r['seed']}: {r['error']}")
    return "\n".join(lines) + "\n", table


def _setting(text: str) -> tuple[str, Any]:
    """``section.key=value`` as a batch grid value (the value parsed as TOML)."""
    import tomllib

    key, sep, value = text.partition("=")
    if not sep or "." not in key:
        raise SystemExit(f"--set {text!r}: expected SECTION.KEY=VALUE")
    return key.strip(), tomllib.loads(f"v = {value.strip()}")["v"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--range", choices=("development", "validation"), default="validation")
    ap.add_argument("--per-family", type=int, default=10, metavar="N")
    ap.add_argument("--skip", type=int, default=0, metavar="K",
                    help="start at the range's K-th seed of each family (fresh development "
                    "scenes, not yet looked at)")  # fmt: skip
    ap.add_argument("--families", nargs="+", default=list(FAMILIES), choices=FAMILIES)
    ap.add_argument("--frames", type=int, default=60, metavar="N")
    ap.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, metavar="N")
    ap.add_argument("--engine", choices=("local", "ray"), default="local",
                    help="the psmscene batch engine (default: a local process pool)")  # fmt: skip
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="a config value for the psmscene methods (a TOML value), for "
                    "ablations on the development range")  # fmt: skip
    ap.add_argument("--out", type=Path, required=True, metavar="DIR")
    args = ap.parse_args(argv)
    extra = tuple(_setting(s) for s in args.set)
    methods = tuple(args.methods)
    if "ransac" in methods:
        try:
            import open3d  # noqa: F401
        except ImportError:
            print("open3d is not installed: the RANSAC baseline is left out", file=sys.stderr)
            methods = tuple(m for m in methods if m != "ransac")
    seeds = DEVELOPMENT if args.range == "development" else VALIDATION
    root: Path = args.out.resolve()
    root.mkdir(parents=True, exist_ok=True)
    first = range(args.skip, args.skip + args.per_family)
    scenes = [Scene(f, seeds[k], args.frames, root) for f in args.families for k in first]
    t0 = time.perf_counter()
    rows = run_suite(scenes, methods, args.engine, max(args.jobs, 1), extra)
    md, table = summarise(rows, methods)
    elapsed = time.perf_counter() - t0
    header = (f"Suite, {args.range} range, {len(scenes)} scenes x {args.frames} frames, "
              f"{elapsed / 60:.1f} min with {args.jobs} jobs ({args.engine})\n\n")  # fmt: skip
    (root / "suite.md").write_text(header + md)
    (root / "suite.json").write_text(json.dumps({"rows": rows, "table": table}, indent=1))
    print(header + md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

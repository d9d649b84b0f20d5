"""Fault sweep: what real recordings do to a clean synthetic scene, scored against the clean run.

    PYTHONPATH=src python benchmarks/faults.py --scenes corner,corridor,room:0,corridor:1 \\
        --frames 60 --jobs 2 [--engine local|ray] --out /tmp/faults

Each scene (a built-in name, or ``FAMILY:SEED`` for a randomised scene of the development
range, ``benchmarks/suite.py``) is rendered once; every fault writes a perturbed copy of it
(symlinks where a file is unchanged) and ``psmscene run`` interprets it. The copy's ``gt/``
is the ground truth of the frames that remain: for perturbations of the images, the
unperturbed ground truth of the same frames, except that a pixel whose depth the fault
removed is 0 (CONTRACT.md section 3: ground truth is 0 wherever the input depth is invalid);
for a frozen frame, the truth of the frame whose images it repeats (``frozen_true``: of
the frame where the camera really was, which no input shows).
The table gives Plane and Scene Accuracy over all scored frames of all scenes, the change
against the clean run, and whether any run crashed (an exception or a non-zero exit code).
The last row, ``reseed``, changes no input: it is the clean copy run with another seed of
J-linkage's sampler, so its change is what another random draw alone does, the noise
floor of the other rows.

The perturbations are small pure functions on frame plans and images (tested in
``tests/test_faults.py``); a :class:`Plan` lists the output frames, each naming the source
frame of its colour, depth and ground truth.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import traceback
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np

RATE = 15.0  # Hz, the synthetic scenes' frame rate
SIGMA_JITTER = 0.005  # s, timestamp jitter
FREEZE_SECONDS = 1.0
STOP_SECONDS = 2.0
KIDNAP_FRAMES = 20
BLACKOUT_FRACTION = 0.10


@dataclass(frozen=True, slots=True)
class Out:
    """One output frame: its stem and timestamps, and the source frames it is made of."""

    stem: str
    t_rgb: float
    t_depth: float
    rgb: int  # source frame of the colour image
    depth: int  # source frame of the depth image
    gt: int  # source frame of the ground truth (labels and pose)
    rgb_op: str = ""  # image operation on the colour image ("" = unchanged)
    depth_op: str = ""  # image operation on the depth image ("" = unchanged)


Plan = list[Out]


def clean_plan(stamps: list[float]) -> Plan:
    """The identity plan of a sequence whose frame i has colour and depth stamp stamps[i]."""
    return [Out(f"{t:.6f}", t, t, i, i, i) for i, t in enumerate(stamps)]


# ---------------------------------------------------------------------- plan perturbations


def drop_random(plan: Plan, fraction: float, rng: np.random.Generator) -> Plan:
    """Drop ``fraction`` of the frames at random (colour and depth together)."""
    n = len(plan)
    drop = set(rng.choice(n, size=round(fraction * n), replace=False).tolist())
    return [o for i, o in enumerate(plan) if i not in drop]


def kidnap(plan: Plan, start: int, length: int) -> Plan:
    """``length`` consecutive frames from ``start`` missing at once (the robot is 'kidnapped')."""
    return plan[:start] + plan[start + length :]


def blackout(plan: Plan, fraction: float, rng: np.random.Generator) -> Plan:
    """``fraction`` of the frames, at random, have no depth reading at all."""
    n = len(plan)
    dark = set(rng.choice(n, size=round(fraction * n), replace=False).tolist())
    return [replace(o, depth_op="blackout") if i in dark else o for i, o in enumerate(plan)]


def jitter(plan: Plan, sigma: float, rng: np.random.Generator) -> Plan:
    """Gaussian noise of ``sigma`` seconds on every colour and depth timestamp (stems kept)."""
    noise = rng.normal(0.0, sigma, size=(len(plan), 2))
    return [
        replace(o, t_rgb=o.t_rgb + float(a), t_depth=o.t_depth + float(b))
        for o, (a, b) in zip(plan, noise, strict=True)
    ]


def freeze(plan: Plan, start: int, length: int, true_truth: bool = False) -> Plan:
    """The camera repeats frame ``start``'s images for ``length`` frames while the robot moves
    on. The ground truth of a repeated frame is that of the images it carries (labels
    describe the pixels delivered; no method can label the view it was not given), or with
    ``true_truth`` that of where the camera really was (fault ``frozen_true``: the stale
    frames then score what no input shows, the same for every method)."""
    src = plan[start]
    return [
        replace(o, rgb=src.rgb, depth=src.depth, gt=o.gt if true_truth else src.gt)
        if start <= i < start + length
        else o
        for i, o in enumerate(plan)
    ]


def stop(plan: Plan, at: int, count: int, rate: float) -> Plan:
    """The robot stands still for ``count`` frames after frame ``at``: its frame repeated with
    new timestamps, everything after it ``count / rate`` seconds later (new stems)."""
    dt = 1.0 / rate
    shift = count * dt
    out = plan[: at + 1]
    src = plan[at]
    for k in range(1, count + 1):
        t = src.t_rgb + k * dt
        out.append(replace(src, stem=f"{t:.6f}", t_rgb=t, t_depth=src.t_depth + k * dt))
    for o in plan[at + 1 :]:
        t = o.t_rgb + shift
        out.append(replace(o, stem=f"{t:.6f}", t_rgb=t, t_depth=o.t_depth + shift))
    return out


def out_of_step(plan: Plan) -> Plan:
    """Depth one frame late: colour i is listed with the depth image of frame i + 1 at its own
    timestamp (the last colour frame has no depth partner)."""
    out = [replace(o, depth=plan[i + 1].depth) for i, o in enumerate(plan[:-1])]
    last = plan[-1]
    return [*out, replace(last, t_depth=math.nan)]  # nan: not listed in depth.txt


def every_image(plan: Plan, op: str, which: str, frames: set[int] | None = None) -> Plan:
    """Apply image operation ``op`` to the colour or depth image of ``frames`` (default all)."""
    key = "rgb_op" if which == "rgb" else "depth_op"
    return [
        replace(o, **{key: op}) if frames is None or i in frames else o for i, o in enumerate(plan)
    ]


# ---------------------------------------------------------------------- image perturbations


def exposure(rgb: np.ndarray, gain: float) -> np.ndarray:
    """An exposure jump: intensities times ``gain``, saturating at 255."""
    return np.clip(rgb.astype(np.float32) * gain, 0, 255).round().astype(np.uint8)


def motion_blur(rgb: np.ndarray, length: int) -> np.ndarray:
    """Horizontal motion blur over ``length`` pixels (a fast turn)."""
    kernel = np.full((1, length), 1.0 / length, dtype=np.float32)
    return cv2.filter2D(rgb, -1, kernel, borderType=cv2.BORDER_REFLECT)


def depth_noise(raw: np.ndarray, sigma_raw: float, rng: np.random.Generator) -> np.ndarray:
    """Gaussian noise of ``sigma_raw`` depth units on every reading; no reading stays 0."""
    noisy = raw.astype(np.float64) + rng.normal(0.0, sigma_raw, raw.shape)
    out = np.clip(noisy, 1, 65535).round().astype(np.uint16)
    out[raw == 0] = 0
    return out


# ---------------------------------------------------------------------- the catalogue


@dataclass(frozen=True, slots=True)
class Source:
    """A clean sequence folder, by the facts the perturbations need."""

    path: Path
    stamps: list[float]
    rgb_files: list[str]  # paths relative to the folder, as listed
    depth_files: list[str]
    depth_scale: float


def _window(n: int, length: int) -> int:
    """Start of a ``length``-frame window a third of the way in (clipped to fit)."""
    return max(1, min(n // 3, n - length - 1))


def fault_plan(name: str, n: int, stamps: list[float], rng: np.random.Generator) -> Plan:
    """The plan of fault ``name`` on a clean sequence of ``n`` frames at ``stamps``."""
    plan = clean_plan(stamps)
    freeze_len = round(FREEZE_SECONDS * RATE)
    if name in ("clean", "reseed"):
        return plan
    if name.startswith("drop"):
        return drop_random(plan, int(name[4:]) / 100, rng)
    if name == "blackout":
        return blackout(plan, BLACKOUT_FRACTION, rng)
    if name == "exposure":  # 5-frame jumps, alternately darker and brighter, every 2 s
        ops = {}
        for k, start in enumerate(range(10, n, 30)):
            for i in range(start, min(start + 5, n)):
                ops[i] = "dark" if k % 2 == 0 else "bright"
        return [replace(o, rgb_op=ops.get(i, "")) for i, o in enumerate(plan)]
    if name == "blur":  # a third of the frames, at random
        frames = set(rng.choice(n, size=n // 3, replace=False).tolist())
        return every_image(plan, "blur", "rgb", frames)
    if name == "jitter":
        return jitter(plan, SIGMA_JITTER, rng)
    if name == "kidnap":
        return kidnap(plan, _window(n, KIDNAP_FRAMES), KIDNAP_FRAMES)
    if name in ("frozen", "frozen_true"):
        return freeze(plan, _window(n, freeze_len), freeze_len, name == "frozen_true")
    if name == "out_of_step":
        return out_of_step(plan)
    if name == "stop":
        return stop(plan, n // 2, round(STOP_SECONDS * RATE), RATE)
    if name == "depth_noise":  # a 1-second burst
        start = _window(n, freeze_len)
        return every_image(plan, "noise", "depth", set(range(start, start + freeze_len)))
    raise SystemExit(f"unknown fault {name!r}")


FAULTS = (
    "clean",
    "drop10",
    "drop30",
    "drop50",
    "blackout",
    "exposure",
    "blur",
    "jitter",
    "kidnap",
    "frozen",
    "frozen_true",
    "out_of_step",
    "stop",
    "depth_noise",
    "reseed",
)

#: faults that are a configuration of the run, not a change of its input: ``reseed`` is the
#: clean copy run with another seed of J-linkage's sampler, the change that another random
#: draw alone makes (the noise floor of every row's change against the clean run)
FAULT_CONFIG: dict[str, tuple[tuple[str, Any], ...]] = {
    "reseed": (("features.jlinkage_seed", 1),),
}

RGB_OPS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "dark": lambda im: exposure(im, 0.4),
    "bright": lambda im: exposure(im, 2.0),
    "blur": lambda im: motion_blur(im, 15),
}


# ---------------------------------------------------------------------- writing a copy


def _read_list(path: Path) -> list[tuple[float, str]]:
    rows = []
    for line in path.read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            t, f = line.split()[:2]
            rows.append((float(t), f))
    return rows


def read_source(path: Path) -> Source:
    rgb = _read_list(path / "rgb.txt")
    depth = _read_list(path / "depth.txt")
    assert [t for t, _ in rgb] == [t for t, _ in depth], "synthetic scenes pair exactly"
    for t, f in rgb:
        assert Path(f).stem == f"{t:.6f}", "synthetic stems are the timestamps"
    cam = json.loads((path / "camera.json").read_text())
    return Source(
        path, [t for t, _ in rgb], [f for _, f in rgb], [f for _, f in depth], cam["depth_scale"]
    )


def _link(src: Path, dst: Path) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.symlink_to(src.resolve())


def _write_png(path: Path, img: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    ok, buf = cv2.imencode(".png", img)
    assert ok
    path.write_bytes(buf.tobytes())


def write_plan(src: Source, plan: Plan, dst: Path, seed: int) -> None:
    """Write the perturbed copy of ``src`` that ``plan`` describes into ``dst``."""
    rng = np.random.default_rng(seed)
    if dst.exists():
        shutil.rmtree(dst)
    (dst / "gt").mkdir(parents=True)
    for f in ("camera.json",):
        shutil.copy(src.path / f, dst / f)
    for f in (src.path / "gt").iterdir():
        if f.is_file():
            shutil.copy(f, dst / "gt" / f.name)
    poses = {}
    for line in (src.path / "groundtruth.txt").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            t, *rest = line.split()
            poses[f"{float(t):.6f}"] = " ".join(rest)
    rgb_lines, depth_lines, gt_lines = [], [], []
    for o in plan:
        rgb_src = src.path / src.rgb_files[o.rgb]
        if o.rgb_op:
            img = cv2.imread(str(rgb_src), cv2.IMREAD_COLOR)
            rgb_rel = f"rgb/{o.stem}.png"
            _write_png(dst / rgb_rel, RGB_OPS[o.rgb_op](img))
        else:
            rgb_rel = f"rgb/{o.stem}{rgb_src.suffix}"
            _link(rgb_src, dst / rgb_rel)
        rgb_lines.append(f"{o.t_rgb:.6f} {rgb_rel}")
        depth_src = src.path / src.depth_files[o.depth]
        depth_rel = f"depth/{o.stem}.png"
        gt_stem = f"{src.stamps[o.gt]:.6f}"
        invalid = None
        if o.depth_op:
            raw = cv2.imread(str(depth_src), cv2.IMREAD_UNCHANGED)
            if o.depth_op == "blackout":
                raw = np.zeros_like(raw)
            elif o.depth_op == "noise":
                raw = depth_noise(raw, 0.05 * src.depth_scale, rng)  # 5 cm
            _write_png(dst / depth_rel, raw)
            invalid = raw == 0
        else:
            _link(depth_src, dst / depth_rel)
        if not math.isnan(o.t_depth):
            depth_lines.append(f"{o.t_depth:.6f} {depth_rel}")
        for kind in ("plane", "scene"):
            gt_src = src.path / "gt" / kind / f"{gt_stem}.png"
            if invalid is None:
                _link(gt_src, dst / "gt" / kind / f"{o.stem}.png")
            else:
                gt = cv2.imread(str(gt_src), cv2.IMREAD_UNCHANGED)
                gt[invalid] = 0
                _write_png(dst / "gt" / kind / f"{o.stem}.png", gt)
        gt_lines.append(f"{o.t_rgb:.6f} {poses[gt_stem]}")
    head = "# timestamp filename\n"
    (dst / "rgb.txt").write_text(head + "\n".join(rgb_lines) + "\n")
    (dst / "depth.txt").write_text(head + "\n".join(depth_lines) + "\n")
    (dst / "groundtruth.txt").write_text(
        "# timestamp tx ty tz qx qy qz qw\n" + "\n".join(gt_lines) + "\n"
    )


# ---------------------------------------------------------------------- running


def scene_path(spec: str, frames: int) -> Path:
    """A built-in scene name, or FAMILY:SEED of the development range."""
    from psmscene.synth.cache import cached_random_scene, cached_scene

    if ":" in spec:
        family, seed = spec.split(":")
        if not 0 <= int(seed) < 10_000:
            raise SystemExit(f"{spec}: only development seeds (0-9999) may be used here")
        return cached_random_scene(int(seed), family, frames)
    return cached_scene(spec, 0, frames)


def planned(spec: str, fault: str, frames: int) -> tuple[Source, Plan, int]:
    """The clean source of scene ``spec``, the plan of ``fault`` on it and the seed of both
    (the same for the copy written, the same-frames reference and the bound)."""
    src = read_source(scene_path(spec, frames))
    seed = sum(map(ord, f"{spec}/{fault}"))
    return src, fault_plan(fault, len(src.stamps), src.stamps, np.random.default_rng(seed)), seed


def _prepare(job: tuple[str, str, int, Path]) -> str:
    """Write the perturbed copy of one (scene, fault); '' or the error (never raises)."""
    spec, fault, frames, root = job
    try:
        src, plan, seed = planned(spec, fault, frames)
        write_plan(src, plan, root / "seq" / spec.replace(":", "-") / fault, seed)
    except Exception:  # a crash is a result of the sweep
        return traceback.format_exc(limit=3)
    return ""


def _rows(jobs: list[tuple[str, str, int, Path]], engine: str, n_jobs: int) -> list[dict[str, Any]]:
    """Perturb, run and score every (scene, fault) through the batch engine (issue 14):
    the copies are written as batch tasks, the runs are batch pairs."""
    from psmscene.batch import Pair, run_batch, run_tasks

    prepared = run_tasks(_prepare, jobs, engine, n_jobs)
    pairs = [Pair(root / "seq" / s.replace(":", "-") / f, root / "out" / s.replace(":", "-") / f,
                  FAULT_CONFIG.get(f, ()))
             for s, f, _, root in jobs]  # fmt: skip
    ready = [i for i, err in enumerate(prepared) if not err]
    results = dict(zip(ready, run_batch([pairs[i] for i in ready], engine, n_jobs, force=True),
                       strict=True))  # fmt: skip
    rows: list[dict[str, Any]] = []
    for i, (spec, fault, _, _) in enumerate(jobs):
        row: dict[str, Any] = {"scene": spec, "fault": fault, "crashed": False}
        r = results.get(i)
        if r is None or r.status == "failed":
            row.update(crashed=True, error=prepared[i] or (r.error if r else "not run"))
        else:
            metrics = json.loads((Path(r.out) / "metrics.json").read_text())
            row.update(frames=r.frames, per_frame=metrics["per_frame"],
                       plane=metrics["plane_accuracy"], scene_acc=metrics["scene_accuracy"],
                       ate=metrics["ate_rmse"])  # fmt: skip
        rows.append(row)
    return rows


def _pooled(rows: list[dict[str, Any]]) -> tuple[float, float]:
    """Plane and Scene Accuracy over all scored frames of all rows (CONTRACT.md 3)."""
    frames = [f for r in rows for f in r.get("per_frame", [])]
    if not frames:
        return math.nan, math.nan
    return (
        float(np.mean([f["plane_accuracy"] for f in frames])),
        float(np.mean([f["scene_accuracy"] for f in frames])),
    )


def table(rows: list[dict[str, Any]], faults: list[str], scenes: list[str]) -> str:
    """One line per fault: pooled Plane / Scene %, change vs clean, crashes, worst scene."""
    by_fault = {f: [r for r in rows if r["fault"] == f] for f in faults}
    clean = _pooled(by_fault.get("clean", []))
    lines = [
        f"Fault sweep: {len(scenes)} scenes ({', '.join(scenes)})",
        f"{'fault':<12} {'Plane %':>8} {'Scene %':>8} {'dPlane':>7} {'dScene':>7}  crashed",
    ]
    for f in faults:
        rs = by_fault[f]
        plane, scene = _pooled(rs)
        crashed = [r["scene"] for r in rs if r["crashed"]]
        lines.append(
            f"{f:<12} {100 * plane:8.2f} {100 * scene:8.2f} {100 * (plane - clean[0]):+7.2f} "
            f"{100 * (scene - clean[1]):+7.2f}  {', '.join(crashed) if crashed else 'no'}"
        )
    return "\n".join(lines)


def per_scene_table(rows: list[dict[str, Any]], faults: list[str], scenes: list[str]) -> str:
    """Scene Accuracy per (fault, scene) and its change against that scene's clean run."""
    get = {(r["scene"], r["fault"]): r for r in rows}
    lines = [f"{'fault':<12} " + " ".join(f"{s:>18}" for s in scenes)]
    for f in faults:
        cells = []
        for s in scenes:
            r, c = get.get((s, f)), get.get((s, "clean"))
            if r is None or r["crashed"]:
                cells.append(f"{'CRASH':>18}")
                continue
            d = (
                ""
                if c is None or c["crashed"]
                else f"({100 * (r['scene_acc'] - c['scene_acc']):+.1f})"
            )
            cells.append(f"{100 * r['plane']:6.1f}/{100 * r['scene_acc']:5.1f}{d:>7}")
        lines.append(f"{f:<12} " + " ".join(cells))
    return "\n".join(lines)


def _clean_every_frame(spec: str, frames: int, root: Path) -> dict[int, tuple[float, float]]:
    """The clean copy of ``spec`` run with labels on every frame: source frame -> (Plane,
    Scene) of that frame (the reference of :func:`same_frames`)."""
    seq = root / "seq" / spec.replace(":", "-") / "clean"
    out = root / "out" / spec.replace(":", "-") / "clean_every_frame"
    cmd = [sys.executable, "-m", "psmscene", "run", str(seq), "--out", str(out),
           "--label-every", "1", "--no-overlays", "--quiet"]  # fmt: skip
    subprocess.run(cmd, check=True)
    stamps = read_source(scene_path(spec, frames)).stamps
    index = {f"{t:.6f}": i for i, t in enumerate(stamps)}
    metrics = json.loads((out / "metrics.json").read_text())
    return {
        index[f["stem"]]: (f["plane_accuracy"], f["scene_accuracy"]) for f in metrics["per_frame"]
    }


def same_frames(
    rows: list[dict[str, Any]], frames: int, clean: dict[str, dict[int, tuple[float, float]]]
) -> None:
    """Add to each row ``ref_plane`` / ``ref_scene``: the clean run's accuracy on the same
    source frames as the row's scored frames (a fault that drops frames scores other frames
    than the clean run's i % 10 == 0; this separates what the fault did from which frames
    were scored)."""
    for r in rows:
        if r["crashed"] or r["scene"] not in clean:
            continue
        _, plan, _ = planned(r["scene"], r["fault"], frames)
        gt_of = {o.stem: o.gt for o in plan}
        ref = [clean[r["scene"]][gt_of[f["stem"]]] for f in r["per_frame"]]
        r["ref_plane"] = float(np.mean([p for p, _ in ref]))
        r["ref_scene"] = float(np.mean([s for _, s in ref]))


def delivered_truth_bound(src: Source, plan: Plan, stems: list[str]) -> tuple[float, float]:
    """Plane and Scene Accuracy on the scored frames ``stems`` of ``plan`` of a method that
    labels the images it is given perfectly and nothing else: where neither the colour nor
    the depth image of a frame shows the view it is scored by (``frozen_true``), the truth of
    the view shown scored against that truth; 1 elsewhere. A method that predicts its pose
    through a stalled stream could do better; one that labels what it sees cannot."""
    from psmscene.evaluation.scores import frame_accuracy

    by_stem = {o.stem: o for o in plan}
    plane, scene = [], []
    for stem in stems:
        o = by_stem[stem]
        if o.depth == o.gt or o.rgb == o.gt:
            plane.append(1.0)
            scene.append(1.0)
            continue
        for kind, acc in (("plane", plane), ("scene", scene)):
            shown, scored = (
                cv2.imread(str(src.path / "gt" / kind / f"{src.stamps[i]:.6f}.png"),
                           cv2.IMREAD_UNCHANGED)
                for i in (o.depth, o.gt)
            )  # fmt: skip
            s = frame_accuracy(shown, scored)
            acc.append(s.correct / s.scored if s.scored else 1.0)
    return float(np.mean(plane)), float(np.mean(scene))


def add_bounds(rows: list[dict[str, Any]], frames: int) -> None:
    """Add to each row ``bound_plane`` / ``bound_scene`` (:func:`delivered_truth_bound`)."""
    for r in rows:
        if r["crashed"]:
            continue
        src, plan, _ = planned(r["scene"], r["fault"], frames)
        bp, bs = delivered_truth_bound(src, plan, [f["stem"] for f in r["per_frame"]])
        r["bound_plane"], r["bound_scene"] = bp, bs


def bound_table(rows: list[dict[str, Any]], faults: list[str]) -> str:
    """Per fault whose frames are scored by a view no input shows: the change against a
    perfect clean run of a method that labels the images it is given perfectly (pooled over
    the scored frames of all scenes)."""
    lines = [f"{'fault':<12} {'dPlane':>7} {'dScene':>7}   (perfect labels of the images "
             "given, scored as the fault scores)"]  # fmt: skip
    for f in faults:
        rs = [r for r in rows if r["fault"] == f and "bound_plane" in r]
        n = sum(len(r["per_frame"]) for r in rs)
        if not n:
            continue
        bp = sum(r["bound_plane"] * len(r["per_frame"]) for r in rs) / n
        bs = sum(r["bound_scene"] * len(r["per_frame"]) for r in rs) / n
        if bp < 1.0 or bs < 1.0:
            lines.append(f"{f:<12} {100 * (bp - 1):+7.2f} {100 * (bs - 1):+7.2f}")
    return "\n".join(lines)


def same_frames_table(rows: list[dict[str, Any]], faults: list[str]) -> str:
    """Per fault: the change against the clean run on the same source frames (pooled over
    the scored frames of all scenes, each frame weighed alike)."""
    lines = [f"{'fault':<12} {'dPlane':>7} {'dScene':>7}   (vs the clean run on the same frames)"]
    for f in faults:
        rs = [r for r in rows if r["fault"] == f and "ref_plane" in r]
        n = sum(len(r["per_frame"]) for r in rs)
        if not n:
            continue
        dp = sum((r["plane"] - r["ref_plane"]) * len(r["per_frame"]) for r in rs) / n
        ds = sum((r["scene_acc"] - r["ref_scene"]) * len(r["per_frame"]) for r in rs) / n
        lines.append(f"{f:<12} {100 * dp:+7.2f} {100 * ds:+7.2f}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", default="corner,corridor,room:0,corridor:1")
    ap.add_argument("--faults", default=",".join(FAULTS))
    ap.add_argument("--frames", type=int, default=60, help="frames per clean scene")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--engine", choices=("local", "ray"), default="local",
                    help="batch engine (psmscene batch) of the runs")  # fmt: skip
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--per-scene", action="store_true", help="also print a per-scene table")
    ap.add_argument("--same-frames", action="store_true",
                    help="also run each clean scene with labels on every frame and compare each "
                    "fault with it on the same source frames")  # fmt: skip
    args = ap.parse_args(argv)
    scenes = args.scenes.split(",")
    faults = args.faults.split(",")
    if "clean" not in faults:
        faults.insert(0, "clean")
    for f in faults:
        fault_plan(f, 60, [i / RATE for i in range(60)], np.random.default_rng(0))  # validates
    for s in scenes:  # render once, before the workers start
        scene_path(s, args.frames)
    args.out.mkdir(parents=True, exist_ok=True)
    jobs = [(s, f, args.frames, args.out) for s in scenes for f in faults]
    rows = _rows(jobs, args.engine, args.jobs)
    if args.same_frames:
        clean = {s: _clean_every_frame(s, args.frames, args.out) for s in scenes}
        same_frames(rows, args.frames, clean)
    add_bounds(rows, args.frames)
    (args.out / "faults.json").write_text(json.dumps(rows, indent=1) + "\n")
    text = table(rows, faults, scenes)
    if args.per_scene:
        text += "\n\nper scene: Plane/Scene % (dScene vs clean)\n" + per_scene_table(
            rows, faults, scenes
        )
    if args.same_frames:
        text += "\n\n" + same_frames_table(rows, faults)
    text += "\n\n" + bound_table(rows, faults)
    (args.out / "faults.txt").write_text(text + "\n")
    print(text)
    for r in rows:
        if r["crashed"]:
            print(f"\n{r['scene']} {r['fault']} crashed:\n{r['error']}", file=sys.stderr)
    return 1 if any(r["crashed"] for r in rows) else 0


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    sys.exit(main())

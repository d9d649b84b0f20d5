"""Did a change alter the results? Run the five built-in scenes, then diff two output roots.

    # before the change (a worktree at the old commit), then after it:
    PYTHONPATH=OLD/src python benchmarks/diff_outputs.py run /tmp/before
    PYTHONPATH=src python benchmarks/diff_outputs.py run /tmp/after
    python benchmarks/diff_outputs.py diff /tmp/before /tmp/after

``run ROOT`` writes ``ROOT/SCENE`` (``psmscene run``) and ``ROOT/track_SCENE``
(``psmscene track``) for each built-in scene (rendered once into the scene cache,
``$PSMSCENE_CACHE``). ``diff A B`` compares every file of A with its namesake in B: label
PNGs pixel by pixel, trajectories and PLYs byte by byte, JSON value by value, and
``track.csv`` without its timing column; files only on one side are differences too. With
``--wall-bijection`` two label images (and interpretation.json ids) that differ only by a
consistent renumbering of wall ids over the whole run count as equal. Exit code 1 when
anything differs.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np

SCENES = ("corner", "lab", "corridor", "intersection", "empty_room")
TIMING_FIELDS = {"ms"}  # track.csv columns that are timings, not results


def run(root: Path, scenes: list[str], seq_root: Path | None) -> int:
    from psmscene.synth.cache import cached_scene

    root.mkdir(parents=True, exist_ok=True)
    for scene in scenes:
        seq = seq_root / scene if seq_root is not None else cached_scene(scene)
        for cmd, out in (("run", root / scene), ("track", root / f"track_{scene}")):
            subprocess.run(["rm", "-rf", str(out)], check=True)
            args = [sys.executable, "-m", "psmscene", cmd, str(seq), "--out", str(out), "--quiet"]
            proc = subprocess.run(args, capture_output=True, text=True)
            if proc.returncode != 0:
                print(f"{scene}: psmscene {cmd} failed: {proc.stderr.strip()}")
                return 1
        print(f"{scene}: done")
    return 0


class WallMap:
    """A consistent bijection between the wall ids of run A and run B."""

    def __init__(self) -> None:
        self.a_to_b: dict[int, int] = {}
        self.b_to_a: dict[int, int] = {}

    def pair(self, a: int, b: int) -> bool:
        if self.a_to_b.setdefault(a, b) != b or self.b_to_a.setdefault(b, a) != a:
            return False
        return True


def _labels_equal(a: np.ndarray, b: np.ndarray, walls: WallMap | None) -> bool:
    if a.shape != b.shape:
        return False
    if walls is None:
        return bool(np.array_equal(a, b))
    fixed_a, fixed_b = a < 100, b < 100
    if not np.array_equal(fixed_a, fixed_b) or not np.array_equal(a[fixed_a], b[fixed_b]):
        return False
    pairs = np.unique(np.stack([a[~fixed_a], b[~fixed_b]], axis=1), axis=0)
    return all(walls.pair(int(x) - 100, int(y) - 100) for x, y in pairs)


def _json_equal(a: Any, b: Any, walls: WallMap | None, key: str = "") -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        if set(a) != set(b):
            return False
        return all(_json_equal(a[k], b[k], walls, k) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(
            _json_equal(x, y, walls, key) for x, y in zip(a, b, strict=True)
        )
    if walls is not None and key in {"id", "start_partner", "end_partner"} and a is not None:
        return isinstance(b, int) and walls.pair(int(a), int(b))
    return a == b


def _csv_equal(a: str, b: str) -> bool:
    la, lb = a.splitlines(), b.splitlines()
    if len(la) != len(lb) or not la:
        return la == lb
    header = la[0].split(",")
    keep = [i for i, h in enumerate(header) if h not in TIMING_FIELDS]
    return all(
        [x.split(",")[i] for i in keep] == [y.split(",")[i] for i in keep]
        for x, y in zip(la, lb, strict=True)
    )


def diff(a_root: Path, b_root: Path, bijection: bool) -> int:
    bad = 0
    for out_a in sorted(p for p in a_root.iterdir() if p.is_dir()):
        out_b = b_root / out_a.name
        walls = WallMap() if bijection else None
        files_a = {p.relative_to(out_a) for p in out_a.rglob("*") if p.is_file()}
        files_b = {p.relative_to(out_b) for p in out_b.rglob("*") if p.is_file()}
        for rel in sorted(files_a ^ files_b):
            print(f"{out_a.name}/{rel}: only in {'A' if rel in files_a else 'B'}")
            bad += 1
        for rel in sorted(files_a & files_b):
            fa, fb = out_a / rel, out_b / rel
            if rel.parts[0] == "labels":
                la = cv2.imread(str(fa), cv2.IMREAD_UNCHANGED)
                lb = cv2.imread(str(fb), cv2.IMREAD_UNCHANGED)
                same = _labels_equal(la, lb, walls)
            elif rel.suffix == ".json":
                ja, jb = json.loads(fa.read_text()), json.loads(fb.read_text())
                same = _json_equal(ja, jb, walls if rel.name == "interpretation.json" else None)
            elif rel.suffix == ".csv":
                same = _csv_equal(fa.read_text(), fb.read_text())
            else:
                same = fa.read_bytes() == fb.read_bytes()
            if not same:
                print(f"{out_a.name}/{rel}: differs")
                bad += 1
    print("identical" if bad == 0 else f"{bad} differences")
    return 1 if bad else 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run + track the built-in scenes into ROOT")
    r.add_argument("root", type=Path)
    r.add_argument("--scenes", nargs="+", default=list(SCENES))
    r.add_argument("--seq-root", type=Path, help="SEQ_ROOT/SCENE instead of the scene cache")
    d = sub.add_parser("diff", help="compare two output roots")
    d.add_argument("a", type=Path)
    d.add_argument("b", type=Path)
    d.add_argument("--wall-bijection", action="store_true", help="wall ids may be renumbered")
    args = ap.parse_args()
    if args.cmd == "run":
        return run(args.root, args.scenes, args.seq_root)
    return diff(args.a, args.b, args.wall_bijection)


if __name__ == "__main__":
    raise SystemExit(main())

"""`psmscene demo`: render the built-in synthetic scene (cached) and run the main job on it."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from psmscene.cli.common import command_parser


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = command_parser(
        sub,
        "demo",
        description="Render a built-in synthetic scene (cached under ~/.cache/psmscene, or "
        "$PSMSCENE_CACHE) and run `psmscene run` on it; the scores against its exact ground "
        "truth are printed at the end.",
    )
    p.add_argument("--scene", default="corridor", help="scene name (default: corridor)")
    p.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder")
    p.add_argument("--frames", type=int, default=None, help="render only N frames")
    return p


def run(args: argparse.Namespace) -> int:
    from psmscene.cli import run as run_cmd
    from psmscene.synth.cache import cached_scene

    start = time.perf_counter()
    seq = cached_scene(args.scene, frames=args.frames)
    rendering = time.perf_counter() - start
    print(f"psmscene demo: scene '{args.scene}' at {seq}")
    print(
        f"  equivalent to: psmscene synth --scene {args.scene} --out {seq} && "
        f"psmscene run {seq} --out {args.out}"
    )
    # the arguments of `psmscene run SEQ --out OUT`, every other option at its default
    parser = argparse.ArgumentParser(prog="psmscene")
    run_cmd.add_parser(parser.add_subparsers(dest="command"))
    ns = parser.parse_args(["run", str(seq), "--out", str(args.out)])
    ns.prior_work = ("finding or rendering the scene", rendering)  # part of the start-up
    return run_cmd.run(ns)

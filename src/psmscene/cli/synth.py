"""``psmscene synth``: render a built-in synthetic scene into a sequence folder."""

from __future__ import annotations

import argparse
import sys

from psmscene.cli.common import command_parser
from psmscene.synth.scenes import get_scene, scene_names
from psmscene.synth.writer import write_sequence


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = command_parser(
        sub,
        "synth",
        description=(
            "Render a built-in synthetic scene (a TUM-style folder with camera.json, "
            "groundtruth.txt and gt/) for tests, benchmarks and demos. "
            f"Scenes: {', '.join(scene_names())}."
        ),
    )
    p.add_argument(
        "--scene", required=True, metavar="NAME", help="one of: " + ", ".join(scene_names())
    )
    p.add_argument("--out", required=True, metavar="DIR", help="sequence folder to write")
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        metavar="N",
        help="seed of the noise and textures (default 0)",
    )
    p.add_argument(
        "--frames",
        type=int,
        default=None,
        metavar="N",
        help="frames to render (default: the scene's)",
    )
    p.add_argument("--force", action="store_true", help="replace DIR if it is not empty")
    return p


def run(args: argparse.Namespace) -> int:
    scene = get_scene(args.scene)  # unknown name: one-line ConfigError listing the scenes
    n = scene.frames if args.frames is None else args.frames
    tty = sys.stderr.isatty()

    def progress(done: int, total: int) -> None:
        if tty and (done % 10 == 0 or done == total):
            print(f"\rrendering {scene.name}: {done}/{total}", end="", file=sys.stderr, flush=True)

    summary = write_sequence(
        scene, args.out, seed=args.seed, frames=n, force=args.force, progress=progress
    )
    if tty:
        print(file=sys.stderr)
    print(
        f"wrote {summary.frames} frames of '{summary.scene}' (seed {summary.seed}, "
        f"{summary.rate:g} Hz, {summary.travel:.2f} m) to {summary.path}: "
        f"{summary.bytes / 1e6:.1f} MB in {summary.seconds:.1f} s "
        f"({summary.seconds_per_frame:.2f} s/frame); clutterness {summary.clutterness:.1%}, "
        f"valid depth {summary.valid_share:.1%}"
    )
    return 0

"""The `psmscene` command line: one module per subcommand, each with ``add_parser`` and ``run``.

User mistakes (a :class:`~psmscene.errors.PsmSceneError`) become one line on stderr and
exit code 2; Ctrl-C exits with 130. Tracebacks are reserved for real bugs.
"""

from __future__ import annotations

import argparse
import atexit
import importlib
import os
import sys
import threading
from collections.abc import Sequence

from psmscene import __version__
from psmscene.errors import PsmSceneError

# subcommand name -> (module under psmscene.cli, one-line help); each module defines
# ``add_parser(subparsers) -> argparse.ArgumentParser`` and ``run(args) -> int``. Only the
# module of the command being run is imported, so start-up stays fast.
COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("psmscene.cli.run", "interpret a sequence: PSM + clutter (CONTRACT.md section 2)"),
    "demo": ("psmscene.cli.demo", "render a built-in synthetic scene and interpret it"),
    "info": ("psmscene.cli.info", "summarise a recording: frames, rate, camera, valid depth"),
    "synth": ("psmscene.cli.synth", "render a synthetic sequence with exact ground truth"),
    "score": ("psmscene.cli.score", "score an output folder against SEQ/gt (CONTRACT.md 3)"),
    "track": ("psmscene.cli.track", "ground plane and 3-DoF pose per frame: trajectory.txt"),
    "features": ("psmscene.cli.features", "picture of one frame's features (paper Fig. 3)"),
    "bench": ("psmscene.cli.bench", "per-stage timing of the pipeline on sequences"),
    "live": (
        "psmscene.cli.live",
        "interpret a live RealSense camera on-line (psmscene[realsense])",
    ),
    "batch": ("psmscene.cli.batch", "many sequences x a grid of configurations, local or Ray"),
}


def _command_in(argv: Sequence[str]) -> str | None:
    for arg in argv:
        if not arg.startswith("-"):
            return arg if arg in COMMANDS else None
    return None


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser; the full sub-parser of ``only`` (or of every command if None)."""
    parser = argparse.ArgumentParser(
        prog="psmscene",
        description="On-line scene understanding for an indoor robot with an RGB-D camera.",
    )
    parser.add_argument("--version", action="version", version=f"psmscene {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, (module_name, help_text) in COMMANDS.items():
        if only is not None and name != only:
            sub.add_parser(name, help=help_text)
            continue
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name != module_name:
                raise
            continue  # a command still being written
        p = module.add_parser(sub)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command of ``argv`` (default: ``sys.argv[1:]``) and return its exit code.

    Called without ``argv`` -- as the program, by the ``psmscene`` script or ``python -m
    psmscene`` -- it ends the process itself when the command is done (:func:`exit_now`):
    the interpreter's teardown of numba's and LLVM's objects takes about 0.3 s, a tenth of
    a short run; and it first keeps freed memory in the process for reuse
    (:func:`psmscene.allocator.keep_freed_memory`: fewer page faults per frame). Called
    with a list (tests, notebooks) it returns and leaves the allocator as it is."""
    if argv is None:
        from psmscene.allocator import keep_freed_memory

        keep_freed_memory()
    code = _run_command(list(sys.argv[1:] if argv is None else argv))
    if argv is None:
        exit_now(code)
    return code


def _run_command(args_list: list[str]) -> int:
    command = _command_in(args_list)
    parser = build_parser(only=command if command is not None else "")
    args = parser.parse_args(args_list)
    try:
        return int(args._run(args) or 0)
    except PsmSceneError as exc:
        print(f"psmscene: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("psmscene: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 141


def exit_now(code: int) -> None:
    """End the process with ``code`` without the interpreter's teardown of its modules:
    the ``atexit`` handlers run and the standard streams are flushed first, as at a normal
    exit. While another Python thread is alive this returns instead (a normal exit joins
    it). Every output file of the commands is complete before they return (written under
    a temporary name and renamed), so nothing is left to the teardown."""
    if threading.active_count() > 1:
        return
    run_exitfuncs = getattr(atexit, "_run_exitfuncs", None)
    if run_exitfuncs is None:  # pragma: no cover - not CPython
        return
    try:
        run_exitfuncs()
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):  # a closed pipe or stream: as Python's exit does
                code = code or 120
        os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

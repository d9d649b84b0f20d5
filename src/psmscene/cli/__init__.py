"""The `psmscene` command line: one module per subcommand, each with ``add_parser`` and ``run``.

User mistakes (a :class:`~psmscene.errors.PsmSceneError`) become one line on stderr and
exit code 2; Ctrl-C exits with 130. Tracebacks are reserved for real bugs.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from psmscene import __version__
from psmscene.errors import PsmSceneError

# subcommand name -> module under psmscene.cli; each module defines
# ``add_parser(subparsers) -> argparse.ArgumentParser`` and ``run(args) -> int``.
COMMANDS: dict[str, str] = {
    "info": "psmscene.cli.info",
    "synth": "psmscene.cli.synth",
    "score": "psmscene.cli.score",
    "run": "psmscene.cli.run",
    "demo": "psmscene.cli.demo",
    "track": "psmscene.cli.track",
    "features": "psmscene.cli.features",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="psmscene",
        description="On-line scene understanding for an indoor robot with an RGB-D camera.",
    )
    parser.add_argument("--version", action="version", version=f"psmscene {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for module_name in COMMANDS.values():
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
    parser = build_parser()
    args = parser.parse_args(argv)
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


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

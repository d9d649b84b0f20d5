"""Options and helpers shared by the subcommands: --config, --camera, --quiet, and the
configuration they build (one place, so every command reads a TOML file the same way)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from psmscene.config import Config
from psmscene.errors import ConfigError


def command_parser(sub: Any, name: str, description: str) -> argparse.ArgumentParser:
    """The sub-parser of command ``name``, its one-line help from :data:`COMMANDS`."""
    from psmscene.cli import COMMANDS

    return sub.add_parser(name, help=COMMANDS[name][1], description=description)


def add_config_option(p: argparse.ArgumentParser) -> None:
    """``--config TOML``: a file overriding parameters (CONTRACT.md, psmscene.config)."""
    p.add_argument("--config", type=Path, metavar="TOML", help="TOML file overriding parameters")


def add_camera_option(p: argparse.ArgumentParser) -> None:
    """``--camera CAM``: TUM intrinsics preset or a camera.json (default SEQ/camera.json)."""
    p.add_argument(
        "--camera",
        metavar="CAM",
        help="fr1, fr2 or fr3 (published TUM intrinsics) or a camera.json path; "
        "default: SEQ/camera.json",
    )


def add_quiet_option(p: argparse.ArgumentParser, what: str = "no progress line") -> None:
    """``--quiet``: no progress on stderr (and, where ``what`` says so, no summary)."""
    p.add_argument("--quiet", action="store_true", help=what)


def load_config(path: Path | str | None) -> Config:
    """The configuration tree: the paper's values, overridden by the TOML file if given."""
    return Config.load(path) if path else Config()


def require_at_least(option: str, value: int | None, minimum: int) -> None:
    """A one-line ConfigError unless ``value`` is None or at least ``minimum``."""
    if value is not None and value < minimum:
        raise ConfigError(option, f"must be at least {minimum}, got {value}")

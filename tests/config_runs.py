"""Test helper: run ``psmscene run`` on a sequence with a TOML config and return the scores
of its scored frames (metrics.json ``per_frame``)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from psmscene.cli import main


def per_frame_scores(seq: Path, root: Path, name: str, config: str) -> list[dict[str, Any]]:
    """Run ``seq`` into ``root/name`` with the config text ``config`` (no overlays)."""
    cfg = root / f"{name}.toml"
    cfg.write_text(config)
    out = root / name
    args = ["run", str(seq), "--out", str(out), "--quiet", "--no-overlays", "--config", str(cfg)]
    assert main(args) == 0
    return json.loads((out / "metrics.json").read_text())["per_frame"]

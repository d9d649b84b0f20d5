"""interpretation.json and the clutter PLYs (CONTRACT.md section 2)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from psmscene.frames import ClutterRegion, GroundPlane
from psmscene.io.atomic import write_json_atomic
from psmscene.io.ply import write_ply
from psmscene.io.psm_json import ground_json, walls_to_json
from psmscene.psm.model import PSMHypothesis


def interpretation_dict(
    frames: int,
    model: PSMHypothesis,
    ground: GroundPlane | None,
    clutter: list[ClutterRegion],
    hypotheses: int,
    posterior: float,
    extra: dict[str, Any] | None = None,
    ceiling: float | None = None,
) -> dict[str, Any]:
    """The interpretation.json document (CONTRACT.md section 2); ``extra`` adds fields."""
    doc: dict[str, Any] = {
        "frames": int(frames),
        "ground": None if ground is None else ground_json(ground.normal_camera, ground.height),
        "walls": walls_to_json(model.walls),
        "clutter": [
            {
                "id": r.id,
                "points": len(r.points),
                "centroid": [float(v) for v in r.centroid],
                "ply": f"clutter/{r.id}.ply",
            }
            for r in clutter
        ],
        "hypotheses": int(hypotheses),
        "posterior": float(posterior),
        "ceiling": None if ceiling is None else {"height": float(ceiling)},
    }
    if extra:
        doc.update(extra)
    return doc


def write_clutter(out_dir: Path, clutter: list[ClutterRegion]) -> None:
    """clutter/ID.ply for every region (world frame), atomically; stale files removed."""
    folder = Path(out_dir) / "clutter"
    folder.mkdir(parents=True, exist_ok=True)
    keep = {f"{r.id}.ply" for r in clutter}
    for old in folder.glob("*.ply"):
        if old.name not in keep:
            old.unlink()
    for r in clutter:
        write_ply(folder / f"{r.id}.ply", r.points)


def write_interpretation(path: Path, doc: dict[str, Any]) -> None:
    write_json_atomic(path, doc)

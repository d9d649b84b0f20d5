"""The wall JSON of interpretation.json and gt/psm.json (CONTRACT.md section 2; paper II-C).

The one writer (:func:`walls_to_json`, and :func:`wall_json` / :func:`segment_json` /
:func:`ground_json` for the synthetic ground truth) and the one reader (:func:`walls_from_json`,
:func:`read_walls`) of the ``walls`` list. The optional extra keys ``cov``,
``start_var``/``end_var`` and ``start_partner``/``end_partner`` make a model round-trip
exactly; readers that do not know them ignore them. This module imports the model, never
the reverse.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from psmscene.errors import InputError
from psmscene.geometry import along_line, normalize_line
from psmscene.psm.model import PARTNER_TOLERANCE, Endpoint, EndpointType, Wall, WallSegment


def segment_json(
    start: Sequence[float], start_type: str, end: Sequence[float], end_type: str
) -> dict[str, Any]:
    """One segment of the ``walls`` list: its two map points and endpoint types."""
    return {
        "start": [float(start[0]), float(start[1])],
        "start_type": start_type,
        "end": [float(end[0]), float(end[1])],
        "end_type": end_type,
    }


def wall_json(
    wall_id: int, alpha: float, d: float, segments: list[dict[str, Any]]
) -> dict[str, Any]:
    """One wall of the ``walls`` list: id, line (alpha, d) and its segments."""
    return {"id": int(wall_id), "alpha": float(alpha), "d": float(d), "segments": segments}


def ground_json(normal_camera: Sequence[float], height: float) -> dict[str, Any]:
    """The ``ground`` object: the up normal in camera coordinates and the camera height."""
    return {"normal_camera": [float(v) for v in normal_camera], "height": float(height)}


def walls_to_json(walls: list[Wall]) -> list[dict[str, Any]]:
    """The ``walls`` list of interpretation.json (CONTRACT.md section 2), with the extra keys
    ``start_var``/``end_var``, ``start_partner``/``end_partner`` and ``cov``."""
    out: list[dict[str, Any]] = []
    for w in walls:
        segs = []
        for s in w.segments:
            seg = segment_json(
                w.point(s.start.t), s.start.type.value, w.point(s.end.t), s.end.type.value
            )
            seg["start_var"] = float(s.start.var)
            seg["end_var"] = float(s.end.var)
            if s.start.partner is not None:
                seg["start_partner"] = int(s.start.partner)
            if s.end.partner is not None:
                seg["end_partner"] = int(s.end.partner)
            segs.append(seg)
        doc = wall_json(w.id, w.alpha, w.d, segs)
        doc["cov"] = np.asarray(w.cov, dtype=float).tolist()
        out.append(doc)
    return out


def _num(value: Any, where: str, source: str | None) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InputError(source, f"{where} must be a finite number, got {value!r}")
    return float(value)


def _point(value: Any, where: str, source: str | None) -> np.ndarray:
    if not isinstance(value, list) or len(value) != 2:
        raise InputError(source, f"{where} must be [x, y], got {value!r}")
    return np.array([_num(value[0], where, source), _num(value[1], where, source)])


def _etype(value: Any, where: str, source: str | None) -> EndpointType:
    try:
        return EndpointType(value)
    except ValueError:
        raise InputError(
            source, f"{where} must be dihedral, occluding or indefinite, got {value!r}"
        ) from None


def _endpoint_from_json(
    sd: dict[str, Any], side: str, alpha: float, d: float, sw: str, source: str | None
) -> tuple[Endpoint, np.ndarray]:
    """The ``side`` ("start" or "end") endpoint of segment object ``sd`` and its map point."""
    if side not in sd or f"{side}_type" not in sd:
        raise InputError(source, f"{sw}: missing '{side}' or '{side}_type'")
    p = _point(sd[side], f"{sw}.{side}", source)
    etype = _etype(sd[f"{side}_type"], f"{sw}.{side}_type", source)
    var = _num(sd.get(f"{side}_var", 0.0), f"{sw}.{side}_var", source)
    partner = sd.get(f"{side}_partner")
    if partner is not None and (isinstance(partner, bool) or not isinstance(partner, int)):
        raise InputError(source, f"{sw}.{side}_partner must be a wall id")
    return Endpoint(float(along_line(alpha, d, p)), etype, var, partner), p


def _wall_from_json(
    item: Any, where: str, source: str | None
) -> tuple[Wall, list[tuple[Endpoint, np.ndarray]]]:
    """One wall object, and its endpoints with their map points."""
    if not isinstance(item, dict):
        raise InputError(source, f"{where} must be an object")
    for key in ("id", "alpha", "d", "segments"):
        if key not in item:
            raise InputError(source, f"{where}: missing '{key}'")
    wid = item["id"]
    if isinstance(wid, bool) or not isinstance(wid, int) or not 0 <= wid < 65000:
        raise InputError(source, f"{where}.id must be an integer in [0, 65000), got {wid!r}")
    alpha, d = normalize_line(
        _num(item["alpha"], f"{where}.alpha", source), _num(item["d"], f"{where}.d", source)
    )
    cov = np.zeros((2, 2))
    if "cov" in item:
        try:
            cov = np.asarray(item["cov"], dtype=float).reshape(2, 2)
        except (ValueError, TypeError):
            raise InputError(source, f"{where}.cov must be a 2x2 list") from None
    if not isinstance(item["segments"], list):
        raise InputError(source, f"{where}.segments must be a list")
    segments: list[WallSegment] = []
    pending: list[tuple[Endpoint, np.ndarray]] = []
    for j, sd in enumerate(item["segments"]):
        sw = f"{where}.segments[{j}]"
        if not isinstance(sd, dict):
            raise InputError(source, f"{sw} must be an object")
        (e0, p0), (e1, p1) = (
            _endpoint_from_json(sd, k, alpha, d, sw, source) for k in ("start", "end")
        )
        if e0.t > e1.t:
            (e0, p0), (e1, p1) = (e1, p1), (e0, p0)
        segments.append(WallSegment(e0, e1))
        pending.extend((e, p) for e, p in ((e0, p0), (e1, p1)))
    segments.sort(key=lambda s: s.start.t)
    return Wall(int(wid), alpha, d, cov, segments), pending


def walls_from_json(data: Any, source: str | None = None) -> list[Wall]:
    """Walls from the ``walls`` list of interpretation.json or gt/psm.json.

    (alpha, d) are normalised; each segment's points are projected on the line, and a
    segment given end-first is turned round (types follow their points). A dihedral
    endpoint without ``*_partner`` takes the other wall whose line passes within
    PARTNER_TOLERANCE of it (nearest), else None. Malformed content raises
    InputError(source, problem).
    """
    if not isinstance(data, list):
        raise InputError(source, f"'walls' must be a list, got {type(data).__name__}")
    walls: list[Wall] = []
    inferred: list[tuple[Wall, Endpoint, np.ndarray]] = []
    for i, item in enumerate(data):
        wall, pending = _wall_from_json(item, f"walls[{i}]", source)
        inferred.extend(
            (wall, e, p)
            for e, p in pending
            if e.type is EndpointType.DIHEDRAL and e.partner is None
        )
        walls.append(wall)
    ids = [w.id for w in walls]
    if len(set(ids)) != len(ids):
        raise InputError(source, f"wall ids must be unique, got {ids}")
    for wall, e, p in inferred:
        best, best_dist = None, PARTNER_TOLERANCE
        for other in walls:
            if other is wall:
                continue
            dist = abs(p[0] * math.cos(other.alpha) + p[1] * math.sin(other.alpha) - other.d)
            if dist <= best_dist:
                best, best_dist = other.id, dist
        e.partner = best
    return walls


def read_psm_document(path: Path) -> dict[str, Any]:
    """The JSON object of an interpretation.json or gt/psm.json, checked to have a ``walls``
    list; a missing or malformed file is an InputError."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(path, "no such file") from None
    except json.JSONDecodeError as exc:
        raise InputError(path, f"not valid JSON: {exc.msg}") from None
    if not isinstance(doc, dict) or "walls" not in doc:
        raise InputError(path, "has no 'walls' list")
    return doc


def read_walls(path: Path) -> tuple[list[Wall], set[int] | None]:
    """Walls of an interpretation.json or gt/psm.json, and the ids the camera observed (gt
    files that carry ``observed_pixels``), else None."""
    doc = read_psm_document(path)
    walls = walls_from_json(doc["walls"], str(path))
    seen = {
        int(w["id"])
        for w in doc["walls"]
        if isinstance(w, dict) and w.get("observed_pixels", 1) > 0
    }
    has_counts = any(isinstance(w, dict) and "observed_pixels" in w for w in doc["walls"])
    return walls, (seen if has_counts else None)

"""PLY point clouds (CONTRACT.md section 2: ``clutter/ID.ply``, world frame, metres).

:func:`write_ply` writes binary little-endian PLY with float32 ``x y z`` and, with colours,
uchar ``red green blue`` per vertex, atomically; Open3D, MeshLab and CloudCompare read it.
:func:`read_ply` reads the vertices of our own files and of other simple PLY files (ASCII,
binary little- or big-endian; extra vertex properties and non-vertex elements are
skipped where the layout allows). A bad file is an :class:`~psmscene.errors.InputError`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from psmscene.errors import InputError
from psmscene.io.atomic import write_bytes_atomic

_TYPES: dict[str, str] = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}
_FORMATS = {"ascii": "", "binary_little_endian": "<", "binary_big_endian": ">"}
_COLOR_NAMES = (("red", "green", "blue"), ("diffuse_red", "diffuse_green", "diffuse_blue"))


def write_ply(path: str | Path, points: np.ndarray, colors: np.ndarray | None = None) -> None:
    """Write (N, 3) points (metres) and optional (N, 3) uint8 RGB colours as binary PLY.

    Atomic: a crash never leaves a half-written file under ``path``.
    """
    pts = np.asarray(points)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must be (N, 3), got shape {pts.shape}")
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    props = ["property float x", "property float y", "property float z"]
    col = None
    if colors is not None:
        col = np.asarray(colors)
        if col.shape != pts.shape:
            raise ValueError(f"colors must be (N, 3) like points {pts.shape}, got {col.shape}")
        if col.dtype != np.uint8:
            if col.size and (
                not np.issubdtype(col.dtype, np.integer) or col.min() < 0 or col.max() > 255
            ):
                raise ValueError("colors must be uint8 (integers 0..255)")
            col = col.astype(np.uint8)
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
        props += ["property uchar red", "property uchar green", "property uchar blue"]
    data = np.empty(len(pts), dtype=np.dtype(fields))
    data["x"], data["y"], data["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
    if col is not None:
        data["red"], data["green"], data["blue"] = col[:, 0], col[:, 1], col[:, 2]
    header = "\n".join(
        [
            "ply",
            "format binary_little_endian 1.0",
            "comment psmscene",
            f"element vertex {len(pts)}",
            *props,
            "end_header",
            "",
        ]
    )
    write_bytes_atomic(path, header.encode("ascii") + data.tobytes())


@dataclass
class _Element:
    name: str
    count: int
    props: list[tuple[str, str]]  # (name, numpy type code)
    has_list: bool = False


def _parse_header(p: Path, raw: bytes) -> tuple[str, list[_Element], int]:
    """(format, elements, offset of the body) of a PLY file."""
    if not raw.startswith(b"ply"):
        raise InputError(p, "not a PLY file (no 'ply' magic)")
    end = raw.find(b"end_header")
    if end < 0:
        raise InputError(p, "PLY header has no end_header line")
    body = raw.find(b"\n", end)
    if body < 0:
        raise InputError(p, "PLY file ends inside its header")
    try:
        lines = raw[:end].decode("ascii").splitlines()
    except UnicodeDecodeError:
        raise InputError(p, "PLY header is not ASCII text") from None
    fmt = None
    elements: list[_Element] = []
    for number, line in enumerate(lines[1:], 2):
        parts = line.split()
        if not parts or parts[0] in ("comment", "obj_info"):
            continue
        try:
            if parts[0] == "format":
                fmt = parts[1]
                if fmt not in _FORMATS:
                    raise InputError(p, f"unsupported PLY format {fmt!r}")
            elif parts[0] == "element":
                elements.append(_Element(parts[1], int(parts[2]), []))
                if elements[-1].count < 0:
                    raise ValueError
            elif parts[0] == "property":
                if not elements:
                    raise ValueError
                if parts[1] == "list":
                    elements[-1].has_list = True
                    elements[-1].props.append((parts[4], "list"))
                else:
                    if parts[1] not in _TYPES:
                        raise InputError(p, f"header line {number}: unknown type {parts[1]!r}")
                    elements[-1].props.append((parts[2], _TYPES[parts[1]]))
            else:
                raise ValueError
        except (IndexError, ValueError):
            raise InputError(p, f"header line {number}: cannot parse {line!r}") from None
    if fmt is None:
        raise InputError(p, "PLY header has no format line")
    return fmt, elements, body + 1


def read_ply(path: str | Path) -> tuple[np.ndarray, np.ndarray | None]:
    """Read the vertices of a PLY file: ``(points (N, 3), colors (N, 3) uint8 or None)``.

    Points are float32 unless the file stores doubles (then float64). Float colour
    properties in [0, 1] are scaled to 0..255. Any problem is an InputError.
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise InputError(p, "no such PLY file") from None
    except OSError as exc:
        raise InputError(p, f"cannot read: {exc.strerror or exc}") from None
    fmt, elements, offset = _parse_header(p, raw)
    vertex = next((e for e in elements if e.name == "vertex"), None)
    if vertex is None:
        raise InputError(p, "PLY file has no vertex element")
    names = [n for n, _ in vertex.props]
    for axis in "xyz":
        if axis not in names:
            raise InputError(p, f"PLY vertices have no '{axis}' property")
    if vertex.has_list:
        raise InputError(p, "PLY vertex element has list properties (not supported)")
    if fmt == "ascii":
        table = _read_ascii(p, raw[offset:], elements, vertex)
    else:
        table = _read_binary(p, raw, offset, _FORMATS[fmt], elements, vertex)
    xyz_type = np.result_type(*(table[a].dtype for a in "xyz"), np.float32)
    points = np.stack([table[a] for a in "xyz"], axis=1).astype(
        np.float64 if xyz_type == np.float64 else np.float32
    )
    colors = None
    for trio in _COLOR_NAMES:
        if all(c in names for c in trio):
            cols = np.stack([table[c] for c in trio], axis=1)
            if np.issubdtype(cols.dtype, np.floating):
                cols = np.rint(np.clip(cols, 0.0, 1.0) * 255.0)
            colors = np.clip(cols, 0, 255).astype(np.uint8)
            break
    return points, colors


def _read_binary(
    p: Path, raw: bytes, offset: int, endian: str, elements: list[_Element], vertex: _Element
) -> np.ndarray:
    for e in elements:
        if e is vertex:
            break
        if e.has_list:
            raise InputError(p, f"PLY element '{e.name}' before the vertices has list properties")
        offset += e.count * np.dtype([(n, endian + t) for n, t in e.props]).itemsize
    dtype = np.dtype([(n, endian + t) for n, t in vertex.props])
    need = offset + vertex.count * dtype.itemsize
    if len(raw) < need:
        raise InputError(
            p, f"truncated PLY: {vertex.count} vertices need {need} bytes, file has {len(raw)}"
        )
    return np.frombuffer(raw, dtype=dtype, count=vertex.count, offset=offset)


def _read_ascii(p: Path, body: bytes, elements: list[_Element], vertex: _Element) -> np.ndarray:
    lines = body.decode("ascii", errors="replace").splitlines()
    lines = [ln for ln in lines if ln.strip()]
    start = 0
    for e in elements:
        if e is vertex:
            break
        start += e.count
    rows = lines[start : start + vertex.count]
    if len(rows) < vertex.count:
        raise InputError(p, f"truncated PLY: {vertex.count} vertices declared, {len(rows)} found")
    k = len(vertex.props)
    try:
        values = np.array(" ".join(rows).split(), dtype=np.float64)
    except ValueError:
        raise InputError(p, "PLY vertex data holds a value that is not a number") from None
    if values.size != vertex.count * k:
        raise InputError(p, f"PLY vertex rows must have {k} values each")
    values = values.reshape(vertex.count, k)
    table = np.empty(vertex.count, dtype=np.dtype(list(vertex.props)))
    for j, (name, _) in enumerate(vertex.props):
        table[name] = values[:, j]
    return table

"""PNG for the run's hot paths (issue 13): the 16-bit depth and label images read, the label
images and the overlays written.

OpenCV's PNG codec runs zlib a row at a time; at 640x480 it takes 2.5 ms to read one of
our depth images, 3.7 ms to write a label image and 13 ms to write an overlay
(``benchmarks/bench_io.py``), a large part of a frame at 30 frames per second on one core.
The formats here are the plain cases (a 16-bit grey image, an 8-bit colour image, no
interlacing), so this module reads and writes them itself, with ISA-L's deflate (the
``isal`` package: about twice as fast as zlib to inflate, four times to deflate at its
level 1) or, without it, Python's own zlib (reading only). The files are standard PNGs,
and what is read is exactly what OpenCV reads (tests/test_png.py compares the two on PNGs
of every row filter).

:func:`decode_grey16` takes only a well-formed 16-bit grey PNG and returns None for
anything else -- another format, a truncated or corrupt file, a transparency chunk, a
checksum that does not match -- so the caller falls back to OpenCV, whose answer (and
error) is then the same as before this module existed.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Sequence
from types import ModuleType

import numpy as np

try:  # pragma: no branch - which one depends on the install
    from isal import isal_zlib as _isal
except ImportError:  # pragma: no cover - isal is a dependency on the common platforms
    _isal = None

__all__ = ["DEFLATE", "decode_grey16", "decode_png", "encode_png", "has_fast_deflate", "png_bytes"]

#: the inflate / crc32 implementation in use: ISA-L's when installed, else Python's zlib
DEFLATE: ModuleType = _isal if _isal is not None else zlib

_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_IHDR_GREY16 = (16, 0, 0, 0, 0)  # bit depth, colour type (grey), compression, filter, interlace
_FILTER_UP = 2
#: the ISA-L deflate levels (0-3); a larger zlib level goes to OpenCV's zlib
MAX_FAST_LEVEL = 3


def has_fast_deflate() -> bool:
    """Whether ISA-L's deflate is installed (:func:`encode_png` needs it)."""
    return _isal is not None


def decode_grey16(data: bytes | bytearray | memoryview | np.ndarray) -> np.ndarray | None:
    """A 16-bit single-channel, non-interlaced PNG -> (H, W) uint16 (native byte order);
    None for any other input, well-formed or not (module doc: the caller asks OpenCV).

    The critical chunks' CRCs are checked, the zlib stream must end exactly where the image
    data does, and a ``tRNS`` chunk (which OpenCV would turn into an alpha channel) or any
    unknown critical chunk gives None."""
    try:
        mv = memoryview(data).cast("B")
    except TypeError:  # not C-contiguous
        mv = memoryview(bytes(memoryview(data)))
    if mv[:8] != _SIGNATURE:
        return None
    pos, end = 8, len(mv)
    header: tuple[int, ...] | None = None
    idat: list[memoryview] = []
    while True:
        if pos + 12 > end:
            return None  # truncated: no IEND
        (length,) = struct.unpack_from(">I", mv, pos)
        kind = bytes(mv[pos + 4 : pos + 8])
        stop = pos + 12 + length
        if stop > end:
            return None
        critical = not kind[0] & 0x20
        if critical or kind == b"tRNS":
            if kind not in (b"IHDR", b"IDAT", b"IEND"):
                return None  # PLTE, tRNS or a critical chunk we do not know
            (crc,) = struct.unpack_from(">I", mv, stop - 4)
            if DEFLATE.crc32(mv[pos + 4 : stop - 4]) & 0xFFFFFFFF != crc:
                return None
        if kind == b"IHDR":
            if header is not None or pos != 8 or length != 13:
                return None
            header = struct.unpack_from(">IIBBBBB", mv, pos + 8)
        elif header is None:
            return None  # IHDR must come first
        elif kind == b"IDAT":
            idat.append(mv[pos + 8 : stop - 4])
        elif kind == b"IEND":
            break
        pos = stop
    width, height = header[0], header[1]
    if tuple(header[2:]) != _IHDR_GREY16 or not idat or width == 0 or height == 0:
        return None
    stride = 2 * width + 1
    stream = idat[0] if len(idat) == 1 else b"".join(idat)
    try:
        inflater = DEFLATE.decompressobj()
        raw = inflater.decompress(stream, stride * height + 1)
        if (
            len(raw) != stride * height
            or not inflater.eof
            or inflater.unconsumed_tail
            or inflater.unused_data
        ):
            return None
    except (zlib.error, ValueError, OSError):
        return None
    rows = np.frombuffer(raw, dtype=np.uint8).reshape(height, stride)
    if rows[:, 0].any():
        from psmscene.io.png_filters import unfilter

        body = unfilter(rows, 2)
        if body is None:
            return None  # a filter type above 4
    else:
        body = rows[:, 1:]
    return body.view(">u2").astype(np.uint16)


def decode_png(data: np.ndarray) -> np.ndarray | None:
    """Encoded image bytes (a uint8 array) -> the image as OpenCV's ``IMREAD_UNCHANGED``
    gives it: :func:`decode_grey16` where it can, else OpenCV; None if neither can."""
    img = decode_grey16(data)
    if img is None and data.size:
        import cv2

        img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    return img


def encode_png(image: np.ndarray, level: int = 1) -> bytes:
    """An (H, W) uint8 / uint16 grey or (H, W, 3) uint8 BGR image (OpenCV's order) -> PNG
    bytes, rows filtered "up" (the difference to the row above), deflated by ISA-L at
    ``level`` (0-3; 1: fast). Needs :func:`has_fast_deflate`."""
    if _isal is None:  # pragma: no cover - see has_fast_deflate
        raise RuntimeError("encode_png needs the isal package")
    if not 0 <= level <= MAX_FAST_LEVEL:
        raise ValueError(f"level must be 0-{MAX_FAST_LEVEL}, got {level}")
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8:
        colour_type, depth = 2, 8
        body = img[:, :, ::-1].reshape(img.shape[0], -1)  # BGR -> RGB
    elif img.ndim == 2 and img.dtype == np.uint16:
        colour_type, depth = 0, 16
        body = img.astype(">u2").view(np.uint8)
    elif img.ndim == 2 and img.dtype == np.uint8:
        colour_type, depth = 0, 8
        body = img
    else:
        raise ValueError(f"cannot write a {img.dtype} image of shape {img.shape} as PNG")
    height, width = img.shape[:2]
    if height == 0 or width == 0:
        raise ValueError("cannot write an empty image as PNG")
    rows = np.empty((height, body.shape[1] + 1), dtype=np.uint8)
    rows[:, 0] = _FILTER_UP
    rows[0, 1:] = body[0]
    np.subtract(body[1:], body[:-1], out=rows[1:, 1:])  # uint8: modulo 256, as PNG's filter
    header = struct.pack(">IIBBBBB", width, height, depth, colour_type, 0, 0, 0)
    return b"".join(
        (
            _SIGNATURE,
            _chunk(b"IHDR", header),
            _chunk(b"IDAT", _isal.compress(rows, level)),
            _chunk(b"IEND", b""),
        )
    )


def png_bytes(image: np.ndarray, opencv_params: Sequence[int] = ()) -> bytes:
    """PNG bytes of an image (as :func:`encode_png` takes it): :func:`encode_png` at level 1
    with isal, else OpenCV's encoder with ``opencv_params``."""
    if _isal is not None:
        return encode_png(image, 1)
    import cv2

    ok, buf = cv2.imencode(".png", np.asarray(image), list(opencv_params))
    if not ok:  # pragma: no cover - OpenCV encodes any image encode_png takes
        raise ValueError(f"could not encode a {image.dtype} image of shape {image.shape} as PNG")
    return buf.tobytes()


def _chunk(kind: bytes, payload: bytes) -> bytes:
    crc = DEFLATE.crc32(payload, DEFLATE.crc32(kind)) & 0xFFFFFFFF
    return b"".join((struct.pack(">I", len(payload)), kind, payload, struct.pack(">I", crc)))

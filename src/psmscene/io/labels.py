"""uint16 label PNG I/O (CONTRACT.md section 2); the label values are in :mod:`psmscene.frames`."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from psmscene.errors import InputError
from psmscene.io.atomic import write_bytes_atomic
from psmscene.io.png import decode_png, png_bytes

# OpenCV's parameters, used without isal (psmscene.io.png). Label images are large flat
# regions: without PNG row filtering zlib alone packs them as tightly, and encoding takes a
# third of the time (2.5 ms against 7 ms, 640x480)
_PNG_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 3]
if hasattr(cv2, "IMWRITE_PNG_FILTER"):
    _PNG_PARAMS += [cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_NONE]


def write_label_png(path: str | Path, labels: np.ndarray) -> None:
    """Write an (H, W) label image as a 16-bit PNG, atomically."""
    arr = np.asarray(labels)
    if arr.ndim != 2:
        raise ValueError(f"label image must be 2-D, got shape {arr.shape}")
    if arr.dtype != np.uint16:
        if arr.size and (arr.min() < 0 or arr.max() > 65535):
            raise ValueError("label values must fit in uint16")
        arr = arr.astype(np.uint16)
    write_bytes_atomic(path, png_bytes(arr, _PNG_PARAMS))  # with isal a seventh of OpenCV's time


def read_label_png(path: str | Path) -> np.ndarray:
    """Read a 16-bit label PNG as (H, W) uint16; a bad file is an InputError."""
    p = Path(path)
    if not p.is_file():
        raise InputError(p, "no such label image")
    data = np.fromfile(p, dtype=np.uint8)
    img = decode_png(data)
    if img is None:
        raise InputError(p, "not a readable PNG (truncated or corrupt)")
    if img.ndim != 2 or img.dtype != np.uint16:
        raise InputError(
            p, f"label image must be single-channel 16-bit, got {img.dtype} {img.shape}"
        )
    return img

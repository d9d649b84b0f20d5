"""PNG row filters undone (the PNG specification, section 9): for :mod:`psmscene.io.png`.

A module of its own so that reading an unfiltered PNG (our synthetic depth) never loads
numba's kernel; real recordings' depth PNGs filter most rows (OpenCV writes them so).
"""

from __future__ import annotations

import numpy as np

from psmscene.jit import nb


def unfilter(rows: np.ndarray, bpp: int) -> np.ndarray | None:
    """(H, 1 + N) uint8 filtered scanlines (type byte first) -> (H, N) uint8 image bytes;
    ``bpp`` bytes per pixel (at least 1); None if a row has an unknown filter type."""
    out = np.empty((rows.shape[0], rows.shape[1] - 1), dtype=np.uint8)
    ok = _unfilter(np.ascontiguousarray(rows), int(bpp), out)
    return out if ok else None


@nb.njit(cache=True)
def _unfilter(rows: np.ndarray, bpp: int, out: np.ndarray) -> bool:
    """Undo filter types 0 (none), 1 (sub), 2 (up), 3 (average) and 4 (Paeth) row by row;
    the row above the first and the bytes left of the first pixel are zero."""
    h, n = out.shape
    zero = np.zeros(n, dtype=np.uint8)
    for y in range(h):
        f = rows[y, 0]
        src = rows[y, 1:]
        dst = out[y]
        up = out[y - 1] if y > 0 else zero
        if f == 0:
            dst[:] = src
        elif f == 1:
            for x in range(min(bpp, n)):
                dst[x] = src[x]
            for x in range(bpp, n):
                dst[x] = (np.int32(src[x]) + dst[x - bpp]) & 0xFF
        elif f == 2:
            for x in range(n):
                dst[x] = (np.int32(src[x]) + up[x]) & 0xFF
        elif f == 3:
            for x in range(min(bpp, n)):
                dst[x] = (np.int32(src[x]) + (np.int32(up[x]) >> 1)) & 0xFF
            for x in range(bpp, n):
                dst[x] = (np.int32(src[x]) + ((np.int32(dst[x - bpp]) + up[x]) >> 1)) & 0xFF
        elif f == 4:
            for x in range(min(bpp, n)):  # a = c = 0: the predictor is b
                dst[x] = (np.int32(src[x]) + up[x]) & 0xFF
            for x in range(bpp, n):
                a = np.int32(dst[x - bpp])
                b = np.int32(up[x])
                c = np.int32(up[x - bpp])
                pa = abs(b - c)  # |p - a| with p = a + b - c
                pb = abs(a - c)
                pc = abs(a + b - 2 * c)
                if pa <= pb and pa <= pc:
                    pred = a
                elif pb <= pc:
                    pred = b
                else:
                    pred = c
                dst[x] = (np.int32(src[x]) + pred) & 0xFF
        else:
            return False
    return True

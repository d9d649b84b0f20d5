"""``OUT/overlays/STEM.png``: a frame's scene labels blended over its colour image, with a
small legend (the paper's Fig. 7: ground, each wall in its own colour, clutter, ceiling).

Cheap by construction (a few ms at 640x480): one table look-up, one weighted sum, a copy
of the unlabelled pixels, a handful of text boxes.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from psmscene.frames import CEILING, CLUTTER, GROUND, WALL_BASE
from psmscene.viz.palette import CEILING_RGB, CLUTTER_RGB, GROUND_RGB, label_lut_bgr, wall_rgb

MAX_LEGEND_WALLS = 8  # more walls in one frame: the legend lists the first ones and "..."


def overlay_bgr(rgb: np.ndarray, labels: np.ndarray, alpha: float = 0.45) -> np.ndarray:
    """(H, W, 3) uint8 BGR: ``labels`` (uint16, CONTRACT.md values) blended with weight
    ``alpha`` over the RGB image ``rgb``; unlabelled pixels keep the image; a legend of the
    labels present is drawn in the top-left corner."""
    if rgb.shape[:2] != labels.shape:
        raise ValueError(f"colour image {rgb.shape[:2]} and labels {labels.shape} differ")
    image = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    colours = np.take(label_lut_bgr(), labels, axis=0)
    out = cv2.addWeighted(image, 1.0 - alpha, colours, alpha, 0.0)
    cv2.copyTo(image, (labels == 0).view(np.uint8), out)
    draw_legend(out, legend_entries(labels))
    return out


def legend_entries(labels: np.ndarray) -> list[tuple[str, tuple[int, int, int]]]:
    """(text, RGB) of the label values present in ``labels``, fixed classes first."""
    hist = np.bincount(labels[::4, ::4].ravel(), minlength=WALL_BASE)  # subsampled: cheap
    entries: list[tuple[str, tuple[int, int, int]]] = []
    for value, name, colour in (
        (GROUND, "ground", GROUND_RGB),
        (CLUTTER, "clutter", CLUTTER_RGB),
        (CEILING, "ceiling", CEILING_RGB),
    ):
        if hist[value]:
            entries.append((name, colour))
    walls = np.flatnonzero(hist[WALL_BASE:])
    for k in walls[:MAX_LEGEND_WALLS]:
        entries.append((f"wall {int(k)}", wall_rgb(int(k))))
    if len(walls) > MAX_LEGEND_WALLS:
        entries.append(("...", (255, 255, 255)))
    return entries


def draw_legend(image: np.ndarray, entries: list[tuple[str, tuple[int, int, int]]]) -> None:
    """Draw ``entries`` (text, RGB swatch) on a dark box in the top-left corner of the BGR
    ``image``, scaled to its height."""
    if not entries:
        return
    scale = max(image.shape[0] / 480.0, 0.5)
    row = round(16 * scale)
    font = 0.4 * scale
    width = round(90 * scale)
    h = row * len(entries) + row // 2
    box = image[: min(h, image.shape[0]), : min(width, image.shape[1])]
    box[:] = (box * 0.35).astype(np.uint8)
    for i, (text, rgb) in enumerate(entries):
        y = row // 2 + i * row
        sw = row - max(2, row // 4)
        cv2.rectangle(image, (4, y + 2), (4 + sw, y + 2 + sw), rgb[::-1], -1)
        cv2.putText(
            image,
            text,
            (8 + sw, y + sw),
            cv2.FONT_HERSHEY_SIMPLEX,
            font,
            (255, 255, 255),
            1,
            cv2.LINE_AA,
        )


def write_overlay(path: str | Path, image_bgr: np.ndarray, compression: int) -> None:
    """Write a BGR overlay as a PNG atomically. Levels 0-3 deflate with ISA-L
    (:func:`psmscene.io.png.encode_png`, "up" row filter: at level 1 a third of OpenCV's
    time for a smaller file); higher levels, or without isal, OpenCV's zlib at level
    ``compression`` (0-9) without row filter (the adaptive filter choice costs more than
    the deflate)."""
    from psmscene.io.atomic import write_bytes_atomic
    from psmscene.io.png import MAX_FAST_LEVEL, encode_png, has_fast_deflate

    if has_fast_deflate() and 0 <= compression <= MAX_FAST_LEVEL:
        write_bytes_atomic(path, encode_png(image_bgr, compression))
        return
    params = [
        cv2.IMWRITE_PNG_COMPRESSION,
        compression,
        cv2.IMWRITE_PNG_FILTER,
        cv2.IMWRITE_PNG_FILTER_NONE,
    ]
    ok, buf = cv2.imencode(".png", image_bgr, params)
    if not ok:
        raise OSError(f"could not encode {path}")
    write_bytes_atomic(path, buf.tobytes())

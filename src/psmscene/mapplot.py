"""map.png: the ground-plane map of the paper's Fig. 8 — walls (blue), endpoints coloured by
type (green dihedral, yellow occluding, red indefinite), clutter points (small red dots)
and the robot's path; equal axes cropped to the content, grid and ticks in metres, the
legend outside the drawing, on its right.

Drawn with OpenCV (about 10 ms; matplotlib took about a second of every run, most of it
importing itself). Text uses OpenCV's Hershey font, which has ASCII glyphs only: other
characters of the title are shown as ``?``.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

from psmscene.io.atomic import write_bytes_atomic
from psmscene.io.png import png_bytes
from psmscene.psm.model import EndpointType, PSMHypothesis

ENDPOINT_COLOURS = {
    EndpointType.DIHEDRAL: "#2ca02c",
    EndpointType.OCCLUDING: "#f2c40f",
    EndpointType.INDEFINITE: "#d62728",
}

WALL_COLOUR = "#1f4fd0"
CLUTTER_COLOUR = "#e05050"
DRAWING_WIDTH = 715  # pixels of the drawing (6.5 in at 110 dpi, as the map always was)
DRAWING_HEIGHT = (220, 990)  # bounds of the drawing's height (2 to 9 in)
_FONT = cv2.FONT_HERSHEY_SIMPLEX
_TICK_FONT = 0.42
_SMALL_FONT = 0.36
_BLACK = (0, 0, 0)
_SHIFT = 4  # fractional bits of the coordinates of what is drawn on the map
_WHITE = (255, 255, 255)


def bgr(hex_colour: str) -> tuple[int, int, int]:
    """OpenCV's (b, g, r) of a ``#rrggbb`` colour."""
    v = int(hex_colour.lstrip("#"), 16)
    return (v & 255, (v >> 8) & 255, v >> 16)


def draw_map(
    path: str | Path,
    model: PSMHypothesis,
    trajectory_xy: np.ndarray,
    clutter_xyz: np.ndarray,
    title: str = "",
    truth: PSMHypothesis | None = None,
    max_clutter_points: int = 20000,
    margin: float = 0.5,
) -> None:
    """Write the ground-plane map to ``path`` (PNG, atomically): equal axes cropped to what is
    drawn plus ``margin`` metres, the legend outside the drawing, on its right; ``truth``
    (a model) is drawn under the walls in grey."""
    image = render_map(model, trajectory_xy, clutter_xyz, title, truth, max_clutter_points, margin)
    write_bytes_atomic(path, png_bytes(image))


def nice_ticks(lo: float, hi: float, pixels: float, min_gap: float = 60.0) -> np.ndarray:
    """Tick values in [lo, hi]: the smallest step of 1, 2, 2.5 or 5 times a power of ten
    that keeps ticks at least ``min_gap`` pixels apart on an axis ``pixels`` long."""
    span = max(hi - lo, 1e-9)
    want = span * min_gap / max(pixels, 1.0)  # smallest step in metres
    base = 10.0 ** math.floor(math.log10(want))
    step = next(m * base for m in (1.0, 2.0, 2.5, 5.0, 10.0) if m * base >= want)
    first = math.ceil(lo / step - 1e-9)
    last = math.floor(hi / step + 1e-9)
    return np.arange(first, last + 1) * step


def _tick_text(v: float) -> str:
    text = f"{v:.2f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def _ascii(text: str) -> str:
    return "".join(c if 32 <= ord(c) < 127 else "?" for c in text)


def _text_size(text: str, scale: float) -> tuple[int, int, int]:
    (w, h), base = cv2.getTextSize(text, _FONT, scale, 1)
    return w, h, base


def _put(img: np.ndarray, text: str, org: tuple[int, int], scale: float, colour=_BLACK) -> None:
    cv2.putText(img, text, org, _FONT, scale, colour, 1, cv2.LINE_AA)


def _marker_right(img: np.ndarray, centre: tuple[int, int], size: int, colour) -> None:
    """matplotlib's ``>`` marker: a triangle pointing along +x."""
    x, y = centre
    tri = np.array([[x + size, y], [x - size, y - size], [x - size, y + size]], dtype=np.int32)
    cv2.fillConvexPoly(img, tri, colour, cv2.LINE_AA)


def _endpoint(img: np.ndarray, centre: tuple[int, int], colour, shift: int = 0) -> None:
    """An endpoint marker at ``centre`` (in units of 2**-shift pixels)."""
    r = 6 << shift
    cv2.circle(img, centre, r, colour, -1, cv2.LINE_AA, shift)
    cv2.circle(img, centre, r, _BLACK, 1, cv2.LINE_AA, shift)


def render_map(
    model: PSMHypothesis,
    trajectory_xy: np.ndarray,
    clutter_xyz: np.ndarray,
    title: str = "",
    truth: PSMHypothesis | None = None,
    max_clutter_points: int = 20000,
    margin: float = 0.5,
) -> np.ndarray:
    """The map as an (H, W, 3) uint8 BGR image (see :func:`draw_map`)."""
    traj = np.asarray(trajectory_xy, dtype=np.float64).reshape(-1, 2)
    clutter = np.asarray(clutter_xyz, dtype=np.float64).reshape(-1, 3)
    lo, hi = _extent(model, traj, clutter, truth, margin)
    span = np.maximum(hi - lo, 1e-6)
    aspect = max(span[1], 1.0) / max(span[0], 1.0)
    box_h = float(np.clip(DRAWING_WIDTH * aspect, *DRAWING_HEIGHT))
    scale = min(DRAWING_WIDTH / span[0], box_h / span[1])  # pixels per metre, equal axes
    w, h = round(span[0] * scale), round(span[1] * scale)

    tick_h = _text_size("0", _TICK_FONT)[1]
    xt = nice_ticks(lo[0], hi[0], w)
    yt = nice_ticks(lo[1], hi[1], h)
    ylabels = [_tick_text(v) for v in yt]
    ytw = max((_text_size(s, _TICK_FONT)[0] for s in ylabels), default=0)
    left = 12 + tick_h + 10 + ytw + 10  # y label, tick labels, ticks
    top = 12 + (_text_size("Ag", _TICK_FONT)[1] + 14 if title else 0)
    legend = _legend_entries(len(clutter) > 0, len(traj) > 0)
    row = 20
    legend_w = 28 + max(_text_size(t, _SMALL_FONT)[0] for t, _ in legend) + 10
    width = left + w + 12 + legend_w + 12
    height = top + max(h, row * len(legend) + 10) + 10 + tick_h + 10 + tick_h + 16
    img = np.full((height, width, 3), 255, dtype=np.uint8)

    def px(p: np.ndarray, shift: int = 0) -> np.ndarray:
        """Pixel coordinates (x right, y down) of map points, rounded; with ``shift`` in
        units of 2**-shift pixels (OpenCV's sub-pixel drawing)."""
        q = np.asarray(p, dtype=np.float64).reshape(-1, 2)
        u = left + (q[:, 0] - lo[0]) * scale
        v = top + h - (q[:, 1] - lo[1]) * scale
        return np.rint(np.stack([u, v], axis=1) * (1 << shift)).astype(np.int32)

    def sub(p: np.ndarray) -> np.ndarray:
        return px(p, _SHIFT)

    plot = img[top : top + h + 1, left : left + w + 1]  # a view: drawn into directly
    for v in xt:
        u = int(px(np.array([v, lo[1]]))[0, 0]) - left
        cv2.line(plot, (u, 0), (u, h), (224, 224, 224), 1)
    for v in yt:
        r = int(px(np.array([lo[0], v]))[0, 1]) - top
        cv2.line(plot, (0, r), (w, r), (224, 224, 224), 1)
    if len(clutter):
        pts = clutter
        if len(pts) > max_clutter_points:
            pts = pts[np.random.default_rng(0).choice(len(pts), max_clutter_points, replace=False)]
        _dots(img, px(pts[:, :2]), bgr(CLUTTER_COLOUR), 0.5)
    if truth is not None:
        layer = img.copy()
        for wall in truth.walls:
            for seg in wall.endpoints_xy():
                a, b = sub(seg)
                cv2.line(layer, tuple(a), tuple(b), (153, 153, 153), 5, cv2.LINE_AA, _SHIFT)
        cv2.addWeighted(layer, 0.5, img, 0.5, 0.0, dst=img)
    if len(traj):
        cv2.polylines(img, [sub(traj)], False, _BLACK, 2, cv2.LINE_AA, _SHIFT)
        _marker_right(img, tuple(px(traj[-1])[0]), 6, _BLACK)
    wall_bgr = bgr(WALL_COLOUR)
    for wall in model.walls:
        for seg in wall.endpoints_xy():
            a, b = sub(seg)
            cv2.line(img, tuple(a), tuple(b), wall_bgr, 3, cv2.LINE_AA, _SHIFT)
    for wall in model.walls:
        for s, seg in zip(wall.segments, wall.endpoints_xy(), strict=True):
            for e, p in ((s.start, seg[0]), (s.end, seg[1])):
                _endpoint(img, tuple(sub(p)[0]), bgr(ENDPOINT_COLOURS[e.type]), _SHIFT)
        mid = px(wall.endpoints_xy().reshape(-1, 2).mean(axis=0))[0]
        _put(img, str(wall.id), (int(mid[0]) + 4, int(mid[1]) - 4), _SMALL_FONT, wall_bgr)
    # the frame is drawn last: nothing drawn near the edge shows outside it
    img[:top, :] = 255
    img[top + h + 1 :, :] = 255
    img[:, :left] = 255
    img[:, left + w + 1 :] = 255
    cv2.rectangle(img, (left, top), (left + w, top + h), _BLACK, 1)
    for v, text in zip(xt, (_tick_text(v) for v in xt), strict=True):
        u = int(px(np.array([v, lo[1]]))[0, 0])
        cv2.line(img, (u, top + h), (u, top + h + 4), _BLACK, 1)
        tw = _text_size(text, _TICK_FONT)[0]
        _put(img, text, (u - tw // 2, top + h + 8 + tick_h), _TICK_FONT)
    for v, text in zip(yt, ylabels, strict=True):
        r = int(px(np.array([lo[0], v]))[0, 1])
        cv2.line(img, (left - 4, r), (left, r), _BLACK, 1)
        tw = _text_size(text, _TICK_FONT)[0]
        _put(img, text, (left - 8 - tw, r + tick_h // 2), _TICK_FONT)
    xl = "x (m)"
    _put(
        img,
        xl,
        (left + (w - _text_size(xl, _TICK_FONT)[0]) // 2, top + h + 18 + 2 * tick_h + 4),
        _TICK_FONT,
    )
    _vertical_text(img, "y (m)", 10, top + h // 2)
    if title:
        text = _ascii(title)
        tw, th, _ = _text_size(text, _TICK_FONT)
        _put(img, text, (left + max((w - tw) // 2, 0), 12 + th), _TICK_FONT)
    _draw_legend(img, legend, left + w + 12, top, legend_w, row)
    return _crop(img)


def _dots(img: np.ndarray, uv: np.ndarray, colour: tuple[int, int, int], alpha: float) -> None:
    """Blend one ``alpha`` dot of ``colour`` per point into ``img``: a pixel hit n times
    keeps ``(1 - alpha) ** n`` of what was there."""
    hgt, wid = img.shape[:2]
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < wid) & (uv[:, 1] >= 0) & (uv[:, 1] < hgt)
    flat = uv[inside, 1].astype(np.int64) * wid + uv[inside, 0]
    pixels, hits = np.unique(flat, return_counts=True)
    keep = ((1.0 - alpha) ** hits)[:, None]
    view = img.reshape(-1, 3)
    c = np.array(colour, dtype=np.float64)
    view[pixels] = np.rint(view[pixels] * keep + c * (1.0 - keep)).astype(np.uint8)


def _legend_entries(clutter: bool, path: bool) -> list[tuple[str, str]]:
    entries = [("clutter", "clutter")] if clutter else []
    entries += [("path", "path")] if path else []
    entries += [(f"{t.value} endpoint", t.value) for t in ENDPOINT_COLOURS]
    return entries


def _draw_legend(
    img: np.ndarray, entries: list[tuple[str, str]], x: int, y: int, width: int, row: int
) -> None:
    cv2.rectangle(img, (x, y), (x + width, y + row * len(entries) + 8), (200, 200, 200), 1)
    for i, (text, kind) in enumerate(entries):
        cy = y + 4 + row // 2 + i * row
        cx = x + 13
        if kind == "clutter":
            cv2.circle(img, (cx, cy), 3, bgr(CLUTTER_COLOUR), -1, cv2.LINE_AA)
        elif kind == "path":
            cv2.line(img, (cx - 8, cy), (cx + 8, cy), _BLACK, 2, cv2.LINE_AA)
        else:
            _endpoint(img, (cx, cy), bgr(ENDPOINT_COLOURS[EndpointType(kind)]))
        th = _text_size(text, _SMALL_FONT)[1]
        _put(img, text, (x + 28, cy + th // 2), _SMALL_FONT)


def _vertical_text(img: np.ndarray, text: str, x: int, centre_y: int) -> None:
    """``text`` read bottom to top, its left edge at column ``x``, centred on ``centre_y``."""
    tw, th, base = _text_size(text, _TICK_FONT)
    patch = np.full((th + base + 2, tw + 2, 3), 255, dtype=np.uint8)
    _put(patch, text, (1, th + 1), _TICK_FONT)
    patch = cv2.rotate(patch, cv2.ROTATE_90_COUNTERCLOCKWISE)
    y0 = max(centre_y - patch.shape[0] // 2, 0)
    y1 = min(y0 + patch.shape[0], img.shape[0])
    x1 = min(x + patch.shape[1], img.shape[1])
    img[y0:y1, x:x1] = np.minimum(img[y0:y1, x:x1], patch[: y1 - y0, : x1 - x])


def _crop(img: np.ndarray, pad: int = 10) -> np.ndarray:
    """``img`` cropped to its non-white content plus ``pad`` pixels."""
    darkest = np.minimum(np.minimum(img[..., 0], img[..., 1]), img[..., 2])
    x, y, w, h = cv2.boundingRect((darkest < 250).view(np.uint8))
    if w == 0 or h == 0:
        return img
    x0, x1 = max(x - pad, 0), min(x + w + pad, img.shape[1])
    y0, y1 = max(y - pad, 0), min(y + h + pad, img.shape[0])
    return img[y0:y1, x0:x1]


def _extent(
    model: PSMHypothesis,
    trajectory_xy: np.ndarray,
    clutter_xyz: np.ndarray,
    truth: PSMHypothesis | None,
    margin: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper corner of everything drawn, with ``margin`` metres around it."""
    parts = [np.asarray(trajectory_xy).reshape(-1, 2), np.asarray(clutter_xyz)[:, :2]]
    for m in (model, truth):
        if m is not None:
            parts += [w.endpoints_xy().reshape(-1, 2) for w in m.walls]
    pts = np.concatenate([*parts, np.zeros((1, 2))])  # the world origin, where the run starts
    return pts.min(axis=0) - margin, pts.max(axis=0) + margin

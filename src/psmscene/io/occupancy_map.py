"""``OUT/occupancy.pgm`` + ``OUT/occupancy.yaml`` (the ROS ``map_server`` map format, trinary
mode) and ``OUT/occupancy.png`` (the same grid for people), from an
:class:`psmscene.occupancy.OccupancyGrid`. All written atomically."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from psmscene.config import OccupancyConfig
from psmscene.io.atomic import write_bytes_atomic, write_text_atomic
from psmscene.io.png import png_bytes
from psmscene.occupancy import FREE, OCCUPIED, OccupancyGrid, pgm_image

PGM = "occupancy.pgm"
YAML = "occupancy.yaml"
PNG = "occupancy.png"


def pgm_bytes(image: np.ndarray) -> bytes:
    """A binary (P5) 8-bit PGM of a (rows, cols) uint8 image."""
    rows, cols = image.shape
    return f"P5\n{cols} {rows}\n255\n".encode("ascii") + np.ascontiguousarray(image).tobytes()


def map_yaml(grid: OccupancyGrid, cfg: OccupancyConfig, image: str = PGM) -> str:
    """The map_server YAML of the grid: origin is the world pose of the lower-left pixel."""
    x, y = grid.origin
    return (
        f"image: {image}\n"
        "mode: trinary\n"
        f"resolution: {grid.resolution:.6g}\n"
        f"origin: [{x:.6f}, {y:.6f}, 0.0]\n"
        "negate: 0\n"
        f"occupied_thresh: {cfg.occupied_thresh:.6g}\n"
        f"free_thresh: {cfg.free_thresh:.6g}\n"
    )


def picture(grid: OccupancyGrid, path_xy: np.ndarray, min_side: int = 600) -> np.ndarray:
    """BGR picture of the grid: free white, occupied black, unknown grey, the robot's path in
    blue, the world origin's x (red) and y (green) axes, a 1 m scale bar."""
    cells = grid.cells[::-1]  # row 0 = highest y, as in the PGM
    img = np.full((*cells.shape, 3), 160, dtype=np.uint8)
    img[cells == FREE] = 255
    img[cells == OCCUPIED] = 0
    scale = max(1, int(np.ceil(min_side / max(cells.shape))))
    img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    px_per_m = scale / grid.resolution
    top = grid.origin[1] + cells.shape[0] * grid.resolution

    def px(xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        u = (xy[:, 0] - grid.origin[0]) * px_per_m
        v = (top - xy[:, 1]) * px_per_m
        return np.round(np.stack([u, v], axis=1)).astype(np.int32)

    if len(path_xy) > 1:
        cv2.polylines(img, [px(path_xy)], False, (200, 90, 20), 2, cv2.LINE_AA)
    o = px(np.zeros(2))[0]
    for axis, colour in (((0.5, 0.0), (0, 0, 220)), ((0.0, 0.5), (0, 160, 0))):
        cv2.arrowedLine(img, tuple(o.tolist()), tuple(px(axis)[0].tolist()), colour, 2)
    h = img.shape[0]
    bar = round(px_per_m)
    cv2.line(img, (10, h - 12), (10 + bar, h - 12), (0, 0, 0), 3)
    cv2.putText(img, "1 m", (14 + bar, h - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)
    return img


def write_occupancy(
    out_dir: Path, grid: OccupancyGrid, cfg: OccupancyConfig, path_xy: np.ndarray
) -> None:
    """Write occupancy.pgm, occupancy.yaml and occupancy.png into ``out_dir``."""
    write_bytes_atomic(out_dir / PGM, pgm_bytes(pgm_image(grid)))
    write_text_atomic(out_dir / YAML, map_yaml(grid, cfg))
    write_bytes_atomic(out_dir / PNG, png_bytes(picture(grid, path_xy)))

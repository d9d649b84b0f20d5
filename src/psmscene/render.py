"""Painting a PSM hypothesis into a frame: the label images of CONTRACT.md section 2 (paper III).

``labels/plane`` is the projection of the model alone: every pixel's ray is cast against
the ground plane (z = 0) and the wall segments (vertical planes from the floor up), and
takes the label of the nearest hit: 1 ground, 100 + k wall k, 0 no hit. ``labels/scene``
is the same with clutter (2) painted where the observation is not explained by the model:
pixels of features the hypothesis leaves unexplained (and of noise clusters) whose
observed depth lies in front of the model's surface. Pixels without a depth reading are 0
in both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from psmscene.camera import cached_pixel_rays
from psmscene.config import OutputConfig
from psmscene.frames import (
    CEILING,
    CLUTTER,
    GROUND,
    UNLABELLED,
    WALL_BASE,
    CameraIntrinsics,
    FrameFeatures,
    PixelKind,
)
from psmscene.psm.model import EndpointType, PSMHypothesis


@dataclass(slots=True)
class ModelProjection:
    """The model seen from a camera: label and depth of the first surface along each ray."""

    labels: np.ndarray  # (H, W) uint16
    depth: np.ndarray  # (H, W) float32 camera-frame z of the hit, inf where nothing is hit
    origin_height: float = 0.0  # the camera centre's height above the ground
    height_rate: np.ndarray | None = None  # (H, W) world-z change per metre of camera depth


def project_model(
    h: PSMHypothesis,
    world_from_camera: np.ndarray,
    camera: CameraIntrinsics,
    stride: int = 1,
    observed_depth: np.ndarray | None = None,
    margin: float = 0.1,
    wall_ids: dict[int, int] | None = None,
) -> ModelProjection:
    """Ray-cast the ground and the walls of ``h`` for every pixel of the (strided) image.
    Wall k is painted ``WALL_BASE + wall_ids[k]`` (the output id, psm.labelids), or
    ``WALL_BASE + k`` without ``wall_ids``.

    With ``observed_depth``, a wall also continues past its *indefinite* ends (its end has
    not been seen, so it may go on) wherever the observation does not contradict it: where
    the pixel's observed point lies in front of the extension (clutter hides the wall
    there), not behind it (the camera sees past the wall's end).
    """
    rx, ry = cached_pixel_rays(camera, stride)
    r = world_from_camera[:3, :3].astype(np.float32)
    o = world_from_camera[:3, 3]
    # direction with camera z = 1: the ray parameter is the camera-frame depth
    dx = r[0, 0] * rx + r[0, 1] * ry + r[0, 2]
    dy = r[1, 0] * rx + r[1, 1] * ry + r[1, 2]
    dz = r[2, 0] * rx + r[2, 1] * ry + r[2, 2]
    best = np.full(rx.shape, np.inf, dtype=np.float32)
    labels = np.zeros(rx.shape, dtype=np.uint16)
    with np.errstate(divide="ignore", invalid="ignore"):
        tg = np.float32(-o[2]) / dz
    hit = (dz < 0) & (tg > 0)
    best[hit] = tg[hit]
    labels[hit] = GROUND
    for w in h.walls:
        ca, sa = math.cos(w.alpha), math.sin(w.alpha)
        denom = ca * dx + sa * dy
        with np.errstate(divide="ignore", invalid="ignore"):
            tw = np.float32(w.d - (ca * o[0] + sa * o[1])) / denom
        ok = (tw > 0) & (tw < best)
        if not ok.any():
            continue
        along = np.float32(-sa * o[0] + ca * o[1]) + tw * (-sa * dx + ca * dy)
        inside = np.zeros_like(ok)
        for s in w.segments:
            inside |= (along >= s.start.t) & (along <= s.end.t)
        ok &= inside
        best[ok] = tw[ok]
        labels[ok] = WALL_BASE + (w.id if wall_ids is None else wall_ids[w.id])
    if observed_depth is not None:
        z_obs = observed_depth[::stride, ::stride]
        for w in h.walls:
            first, last = w.segments[0].start, w.segments[-1].end
            open_lo = first.type is EndpointType.INDEFINITE
            open_hi = last.type is EndpointType.INDEFINITE
            if not (open_lo or open_hi):
                continue
            ca, sa = math.cos(w.alpha), math.sin(w.alpha)
            denom = ca * dx + sa * dy
            with np.errstate(divide="ignore", invalid="ignore"):
                tw = np.float32(w.d - (ca * o[0] + sa * o[1])) / denom
            along = np.float32(-sa * o[0] + ca * o[1]) + tw * (-sa * dx + ca * dy)
            beyond = np.zeros(tw.shape, dtype=bool)
            if open_lo:
                beyond |= along < first.t
            if open_hi:
                beyond |= along > last.t
            ok = beyond & (tw > 0) & (tw < best) & (z_obs > 0) & (z_obs <= tw + margin)
            best[ok] = tw[ok]
            labels[ok] = WALL_BASE + (w.id if wall_ids is None else wall_ids[w.id])
    return ModelProjection(labels, best, float(o[2]), dz)


def upsample(grid: np.ndarray, stride: int, shape: tuple[int, int]) -> np.ndarray:
    """Nearest-neighbour upsampling of a working-grid array to the full image."""
    if stride == 1:
        return grid
    full = np.repeat(np.repeat(grid, stride, axis=0), stride, axis=1)
    return full[: shape[0], : shape[1]]


def unexplained_pixels(
    features: FrameFeatures, v_explained: np.ndarray, c_explained: np.ndarray
) -> np.ndarray:
    """(h, w) bool on the working grid: pixels of unexplained features and of noise."""
    kind = features.pixel_kind
    idx = features.pixel_feature
    out = kind == PixelKind.NOISE
    if v_explained.size:
        vert = kind == PixelKind.VERTICAL
        out |= vert & ~v_explained[np.where(vert, idx, 0)]
    if c_explained.size:
        pts = kind == PixelKind.POINT_SET
        out |= pts & ~c_explained[np.where(pts, idx, 0)]
    return out


def label_images(
    projection: ModelProjection,
    depth: np.ndarray,
    features: FrameFeatures,
    v_explained: np.ndarray,
    c_explained: np.ndarray,
    cfg: OutputConfig,
    ceiling_height: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(labels/plane, labels/scene) at full resolution (uint16). With ``ceiling_height``
    (the model's ceiling, psm.ceiling), observations on the ceiling are labelled 3 in both."""
    valid = depth > 0
    plane = projection.labels.copy()
    plane[~valid] = UNLABELLED
    candidates = upsample(
        unexplained_pixels(features, v_explained, c_explained), features.stride, depth.shape
    )
    margin = cfg.clutter_margin + cfg.clutter_margin_per_m2 * depth * depth
    in_front = depth < projection.depth - margin
    clutter = candidates & valid & in_front
    if projection.height_rate is not None:
        # where the model sees floor, an observation clearly above it is clutter (the feet
        # of furniture, the bottom of a box), whatever the feature stage made of it
        height = projection.origin_height + depth * projection.height_rate
        above = height > cfg.clutter_height + cfg.clutter_height_per_m2 * depth * depth
        clutter |= valid & (plane == GROUND) & above
    scene = plane.copy()
    scene[clutter] = CLUTTER
    if ceiling_height is not None and projection.height_rate is not None:
        # on the ceiling: the observation is at its height, and no wall of the model stands
        # in front of where the ray meets it (the top rows of a wall stay wall)
        rate = projection.height_rate
        height = projection.origin_height + depth * rate
        below = cfg.ceiling_margin + cfg.ceiling_margin_per_m2 * depth * depth
        with np.errstate(divide="ignore", invalid="ignore"):
            t_ceiling = (ceiling_height - projection.origin_height) / rate
        wall_first = (plane >= WALL_BASE) & (projection.depth < t_ceiling)
        ceiling = valid & (rate > 0) & (height >= ceiling_height - below) & ~wall_first
        plane[ceiling] = CEILING
        scene[ceiling] = CEILING
    return plane, scene

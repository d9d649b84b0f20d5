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
from psmscene.jit import nb
from psmscene.psm.extension import WallExtensions
from psmscene.psm.model import EndpointType, PSMHypothesis


@dataclass(slots=True)
class ModelProjection:
    """The model seen from a camera: label and depth of the first surface along each ray."""

    labels: np.ndarray  # (H, W) uint16
    depth: np.ndarray  # (H, W) float32 camera-frame z of the hit, inf where nothing is hit
    origin_height: float = 0.0  # the camera centre's height above the ground
    height_rate: np.ndarray | None = None  # (H, W) world-z change per metre of camera depth


def _weak(value: object) -> bool:
    """Whether NumPy treats ``value`` as a weak scalar (a Python number: cast to the array's
    float32) rather than a strong float64 one (NEP 50); the kernel compares alike."""
    return type(value) in (float, int, bool)


def project_model(
    h: PSMHypothesis,
    world_from_camera: np.ndarray,
    camera: CameraIntrinsics,
    stride: int = 1,
    observed_depth: np.ndarray | None = None,
    margin: float = 0.1,
    wall_ids: dict[int, int] | None = None,
    extensions: WallExtensions | None = None,
) -> ModelProjection:
    """Ray-cast the ground and the walls of ``h`` for every pixel of the (strided) image.
    Wall k is painted ``WALL_BASE + wall_ids[k]`` (the output id, psm.labelids), or
    ``WALL_BASE + k`` without ``wall_ids``.

    With ``observed_depth``, a wall also continues past its *indefinite* ends (its end has
    not been seen, so it may go on) wherever the observation does not contradict it: where
    the pixel's observed point lies in front of the extension (clutter hides the wall
    there), not behind it (the camera sees past the wall's end), and is nearer to it than
    to the surface the ray meets behind it (the floor just past the extension's foot stays
    floor: with only the margin, it was a thin band of wall across the floor).
    ``extensions`` (:func:`psmscene.psm.extension.wall_extensions`) stops an extension at
    the first wall its line meets and skips the stretches over floor seen open.

    One pass over the pixels (numba, :func:`_cast_rays`), in float32 as NumPy would compute
    the same expressions (bit-identical to the array formulation it replaced).
    """
    rx, ry = cached_pixel_rays(camera, stride)
    r = np.ascontiguousarray(world_from_camera[:3, :3], dtype=np.float32)
    o = np.ascontiguousarray(world_from_camera[:3, 3], dtype=np.float64)
    nw = len(h.walls)
    # per wall: cos, sin (as float32), the float32 numerators of the ray parameter and of the
    # along-line origin, its label; per segment: start, end and whether they compare in float32
    trig = np.zeros((nw, 2), dtype=np.float32)
    num = np.zeros((nw, 2), dtype=np.float32)
    label = np.zeros(nw, dtype=np.uint16)
    seg_start = np.zeros(nw + 1, dtype=np.int64)
    bounds: list[tuple[float, float]] = []
    weak: list[tuple[bool, bool]] = []
    # the indefinite extensions: open low / high, the first start and last end (and weakness)
    ext = np.zeros((nw, 2), dtype=np.bool_)
    ext_t = np.zeros((nw, 2), dtype=np.float64)
    ext_weak = np.zeros((nw, 2), dtype=np.bool_)
    ext_stop = np.empty((nw, 2), dtype=np.float64)
    ext_stop[:, 0], ext_stop[:, 1] = -np.inf, np.inf
    open_start = np.zeros(nw + 1, dtype=np.int64)
    spans: list[tuple[float, float]] = []
    for k, w in enumerate(h.walls):
        if extensions is not None:
            ext_stop[k] = extensions.stops.get(w.id, (-np.inf, np.inf))
            spans.extend(extensions.open_spans.get(w.id, ()))
        open_start[k + 1] = len(spans)
        ca, sa = math.cos(w.alpha), math.sin(w.alpha)
        trig[k] = ca, sa
        num[k, 0] = np.float32(w.d - (ca * o[0] + sa * o[1]))
        num[k, 1] = np.float32(-sa * o[0] + ca * o[1])
        label[k] = WALL_BASE + (w.id if wall_ids is None else wall_ids[w.id])
        for sg in w.segments:
            bounds.append((sg.start.t, sg.end.t))
            weak.append((_weak(sg.start.t), _weak(sg.end.t)))
        seg_start[k + 1] = len(bounds)
        first, last = w.segments[0].start, w.segments[-1].end
        ext[k] = first.type is EndpointType.INDEFINITE, last.type is EndpointType.INDEFINITE
        ext_t[k] = first.t, last.t
        ext_weak[k] = _weak(first.t), _weak(last.t)
    open_t = np.array(spans, dtype=np.float64).reshape(-1, 2)
    seg_t = np.array(bounds, dtype=np.float64).reshape(-1, 2)
    seg_weak = np.array(weak, dtype=np.bool_).reshape(-1, 2)
    shape = rx.shape
    best = np.empty(shape, dtype=np.float32)
    labels = np.empty(shape, dtype=np.uint16)
    dz = np.empty(shape, dtype=np.float32)
    extend = observed_depth is not None
    z_obs = observed_depth[::stride, ::stride] if extend else np.zeros((1, 1), np.float32)
    z_obs = z_obs.astype(np.float32, copy=False)
    _cast_rays(
        np.ascontiguousarray(rx[0]),
        np.ascontiguousarray(ry[:, 0]),
        r,
        o,
        trig,
        num,
        label,
        seg_start,
        seg_t,
        seg_weak,
        ext,
        ext_t,
        ext_weak,
        ext_stop,
        open_start,
        open_t,
        extend,
        z_obs,
        np.float32(margin) if _weak(margin) else np.float32(0),
        float(margin),
        _weak(margin),
        best,
        labels,
        dz,
    )
    return ModelProjection(labels, best, float(o[2]), dz)


@nb.njit(cache=True)
def _at_least(x: np.float32, t: float, weak: bool) -> bool:
    return x >= np.float32(t) if weak else np.float64(x) >= t


@nb.njit(cache=True)
def _at_most(x: np.float32, t: float, weak: bool) -> bool:
    return x <= np.float32(t) if weak else np.float64(x) <= t


@nb.njit(cache=True, error_model="numpy")
def _cast_rays(
    rx: np.ndarray,
    ry: np.ndarray,
    r: np.ndarray,
    o: np.ndarray,
    trig: np.ndarray,
    num: np.ndarray,
    label: np.ndarray,
    seg_start: np.ndarray,
    seg_t: np.ndarray,
    seg_weak: np.ndarray,
    ext: np.ndarray,
    ext_t: np.ndarray,
    ext_weak: np.ndarray,
    ext_stop: np.ndarray,
    open_start: np.ndarray,
    open_t: np.ndarray,
    extend: bool,
    z_obs: np.ndarray,
    margin32: np.float32,
    margin64: float,
    margin_weak: bool,
    best: np.ndarray,
    labels: np.ndarray,
    dz_out: np.ndarray,
) -> None:
    """The ray cast of :func:`project_model`, pixel by pixel."""
    nw = trig.shape[0]
    og = np.float32(-o[2])
    zero = np.float32(0)
    for v in range(ry.shape[0]):
        y = ry[v]
        for u in range(rx.shape[0]):
            x = rx[u]
            dx = r[0, 0] * x + r[0, 1] * y + r[0, 2]
            dy = r[1, 0] * x + r[1, 1] * y + r[1, 2]
            dz = r[2, 0] * x + r[2, 1] * y + r[2, 2]
            dz_out[v, u] = dz
            b = np.float32(np.inf)
            lab = np.uint16(0)
            tg = og / dz
            if dz < zero and tg > zero:
                b = tg
                lab = np.uint16(GROUND)
            for k in range(nw):
                ca, sa = trig[k, 0], trig[k, 1]
                tw = num[k, 0] / (ca * dx + sa * dy)
                if not (tw > zero and tw < b):
                    continue
                along = num[k, 1] + tw * (-sa * dx + ca * dy)
                inside = False
                for j in range(seg_start[k], seg_start[k + 1]):
                    if _at_least(along, seg_t[j, 0], seg_weak[j, 0]) and _at_most(
                        along, seg_t[j, 1], seg_weak[j, 1]
                    ):
                        inside = True
                        break
                if inside:
                    b = tw
                    lab = label[k]
            if extend:
                zo = z_obs[v, u]
                for k in range(nw):
                    if not (ext[k, 0] or ext[k, 1]):
                        continue
                    ca, sa = trig[k, 0], trig[k, 1]
                    tw = num[k, 0] / (ca * dx + sa * dy)
                    along = num[k, 1] + tw * (-sa * dx + ca * dy)
                    beyond = False
                    if ext[k, 0] and not _at_least(along, ext_t[k, 0], ext_weak[k, 0]):
                        beyond = along == along  # along < t (False when along is NaN)
                    if ext[k, 1] and not _at_most(along, ext_t[k, 1], ext_weak[k, 1]):
                        beyond = beyond or along == along
                    if not beyond or not (tw > zero and tw < b and zo > zero):
                        continue
                    if margin_weak:
                        close = zo <= tw + margin32
                    else:
                        close = np.float64(zo) <= np.float64(tw) + margin64
                    # and nearer to the extension than to the surface behind it: a floor
                    # point just past the extension's foot is floor, not a band of wall
                    if not (close and (zo - tw) < (b - zo)):
                        continue
                    # short of the end's stop and not over floor seen open
                    if along < ext_stop[k, 0] or along > ext_stop[k, 1]:
                        continue
                    seen_open = False
                    for j in range(open_start[k], open_start[k + 1]):
                        if open_t[j, 0] <= along <= open_t[j, 1]:
                            seen_open = True
                            break
                    if seen_open:
                        continue
                    b = tw
                    lab = label[k]
            best[v, u] = b
            labels[v, u] = lab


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
    extra_margin: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """(labels/plane, labels/scene) at full resolution (uint16). With ``ceiling_height``
    (the model's ceiling, psm.ceiling), observations on the ceiling are labelled 3 in both.
    ``extra_margin`` (metres) is added to the clutter margins in front of the model and above
    its floor: a frame whose depth is noisier than the sensor model's (issue 11)."""
    valid = depth > 0
    plane = projection.labels.copy()
    plane[~valid] = UNLABELLED
    candidates = upsample(
        unexplained_pixels(features, v_explained, c_explained), features.stride, depth.shape
    )
    margin = cfg.clutter_margin + cfg.clutter_margin_per_m2 * depth * depth + extra_margin
    in_front = depth < projection.depth - margin
    clutter = candidates & valid & in_front
    if projection.height_rate is not None:
        # where the model sees floor, an observation clearly above it is clutter (the feet
        # of furniture, the bottom of a box), whatever the feature stage made of it
        height = projection.origin_height + depth * projection.height_rate
        above = (
            height > cfg.clutter_height + cfg.clutter_height_per_m2 * depth * depth + extra_margin
        )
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

"""``psmscene features SEQ --frame STEM --out DIR``: the features of one frame (paper Fig. 3).

Runs the ground stage of :class:`psmscene.perceive.Perception` (the stage-1 path of
``psmscene run``, depth limited to ``grid.max_depth``) over the ``--warmup`` frames before
STEM and STEM itself (its temporal filter needs a few frames), then its features on STEM
with the robot pose set to the identity: the features are in **the frame's own local frame** (ground plane z = 0, x along
the camera's forward direction, origin under the camera), not in a world frame. Writes
``DIR/features_STEM.png`` with three panels, like the paper's Fig. 3:

(a) the ground-plane map: the non-ground, non-ceiling points coloured by the vertical-plane
    feature they form (black: no feature), each feature's segment drawn over them;
(b) the point-set features on the map (each cluster its colour, its (x, y) marked; noise
    grey; the vertical-plane segments in grey for reference);
(c) the image with each working-grid pixel coloured by its kind: ground green, each
    vertical-plane feature and each point set its colour, noise grey, ceiling dark.
"""

from __future__ import annotations

import argparse
import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from psmscene.cli.common import (
    add_camera_option,
    add_config_option,
    command_parser,
    load_config,
    require_at_least,
)
from psmscene.config import Config
from psmscene.errors import InputError
from psmscene.frames import Frame, FrameFeatures, GroundPlane, PixelKind, world_from_camera
from psmscene.geometry import Pose2, transform_points
from psmscene.io.atomic import atomic_path
from psmscene.io.sources import FrameSource, add_source_options, open_source, options_from_args
from psmscene.perceive import Perception

DEFAULT_WARMUP = 10  # frames of ground filtering before STEM
MAX_PLOT_POINTS = 40_000  # map points drawn per panel (random subset, seeded)

GROUND_RGB = (0.20, 0.75, 0.25)
NOISE_RGB = (0.55, 0.55, 0.55)
CEILING_RGB = (0.12, 0.12, 0.20)


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = command_parser(
        sub,
        "features",
        description="Run the ground stage up to frame STEM and extract its vertical-plane and "
        "point-set features (paper II-D). Writes DIR/features_STEM.png: the ground-plane map "
        "coloured by vertical-plane feature, the point-set features, and the image coloured "
        "by pixel kind. The robot pose is the identity: the map is the frame's local frame.",
    )
    p.add_argument(
        "seq", metavar="SEQ", help="TUM-layout folder, ROS 1 .bag, ROS 2 folder or .mcap"
    )
    p.add_argument("--frame", required=True, metavar="STEM", help="stem of the frame to show")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    add_camera_option(p)
    add_source_options(p)
    add_config_option(p)
    p.add_argument(
        "--warmup",
        type=int,
        default=DEFAULT_WARMUP,
        metavar="N",
        help=f"frames before STEM run through the ground filter first (default {DEFAULT_WARMUP})",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        help="seed of J-linkage's sampler (overrides features.jlinkage_seed)",
    )
    return p


def find_stem(seq: FrameSource, stem: str) -> int:
    """Index of the pair whose stem is ``stem``; an unknown stem is a one-line InputError."""
    for pair in seq.pairs:
        if pair.stem == stem:
            return pair.index
    first, last = seq.pairs[0].stem, seq.pairs[-1].stem
    raise InputError(
        seq.path, f"no frame with stem {stem!r} ({len(seq)} frames, {first} .. {last})"
    )


def frame_features(
    seq: FrameSource, index: int, cfg: Config, warmup: int
) -> tuple[Frame, GroundPlane, np.ndarray, FrameFeatures]:
    """(frame, ground, working-grid points, features) of frame ``index``, pose = identity:
    the ground and features of :class:`psmscene.perceive.Perception`, as ``run`` has them."""
    perception = Perception(cfg)
    for frame in seq.frames(range(max(0, index - warmup), index)):
        perception.measure_line_noise(perception.locate(frame))
    located = perception.locate(seq.read(index))
    perception.measure_line_noise(located)  # the depth noise the line fit allows for
    local = world_from_camera(located.ground, Pose2.identity())
    feats = perception.features(located, local)
    return located.frame, located.ground, located.points, feats


def _palette(n: int, offset: int = 0) -> np.ndarray:
    """n distinct RGB colours (tab10 then tab20b / tab20c), skipping greens and greys."""
    from matplotlib import colormaps

    base = [colormaps["tab10"](i)[:3] for i in (0, 1, 3, 4, 5, 6, 8, 9)]
    base += [colormaps["tab20b"](i)[:3] for i in range(20)]
    base += [colormaps["tab20c"](i)[:3] for i in range(12)]
    return np.array([base[(offset + i) % len(base)] for i in range(n)], dtype=np.float64)


def kind_image(feats: FrameFeatures) -> np.ndarray:
    """(h, w, 4) RGBA of the working grid: colour by pixel kind / feature (alpha 0: invalid)."""
    kind = feats.pixel_kind
    fid = feats.pixel_feature
    out = np.zeros((*kind.shape, 4))
    vcol = _palette(len(feats.vertical))
    pcol = _palette(len(feats.point_sets), offset=len(feats.vertical))
    out[kind == PixelKind.GROUND, :3] = GROUND_RGB
    out[kind == PixelKind.CEILING, :3] = CEILING_RGB
    out[kind == PixelKind.NOISE, :3] = NOISE_RGB
    v = kind == PixelKind.VERTICAL
    if v.any():
        out[v, :3] = vcol[fid[v]]
    p = kind == PixelKind.POINT_SET
    if p.any():
        out[p, :3] = pcol[fid[p]]
    out[..., 3] = (kind != PixelKind.INVALID).astype(np.float64)
    return out


@dataclass(slots=True)
class _MapView:
    """The map points drawn in panels (a) and (b) and the axes' common extent."""

    xy: np.ndarray  # (n, 2) local map points (a seeded random subset)
    kind: np.ndarray  # (n,) PixelKind of each
    feature: np.ndarray  # (n,) feature index of each
    lo: np.ndarray  # (2,) lower axis limits before padding
    hi: np.ndarray
    pad: float
    reach: float  # radius of the field-of-view rays
    half_fov: float

    @staticmethod
    def of(frame: Frame, ground: GroundPlane, points: np.ndarray, feats: FrameFeatures) -> _MapView:
        kind = feats.pixel_kind
        local = transform_points(ground.local_from_camera, points.astype(np.float64))
        map_px = (kind == PixelKind.VERTICAL) | (kind == PixelKind.POINT_SET)
        map_px |= kind == PixelKind.NOISE
        sel = np.flatnonzero(map_px.ravel())
        if sel.size > MAX_PLOT_POINTS:
            sel = np.sort(np.random.default_rng(0).choice(sel, MAX_PLOT_POINTS, replace=False))
        xy = local.reshape(-1, 3)[sel, :2]
        reach = float(np.percentile(np.hypot(xy[:, 0], xy[:, 1]), 99)) if xy.size else 3.0
        # robust limits: far stray readings must not shrink the picture
        if xy.size:
            lo = np.minimum(np.percentile(xy, 0.5, axis=0), 0.0)
            hi = np.maximum(np.percentile(xy, 99.5, axis=0), 0.0)
        else:
            lo, hi = np.array([0.0, -1.0]), np.array([2.0, 1.0])
        pad = 0.05 * float(np.max(hi - lo)) + 0.1
        k = kind.ravel()[sel]
        f = feats.pixel_feature.ravel()[sel]
        return _MapView(xy, k, f, lo, hi, pad, reach, 0.5 * frame.camera.horizontal_fov)

    def axes(self, ax: Any, name: str) -> None:
        """Title, the camera's field of view and position, grid and limits of a map panel."""
        ax.set_title(name, fontsize=10)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m, forward)")
        ax.set_ylabel("y (m, left)")
        fov, reach = self.half_fov, self.reach
        for s in (-1, 1):
            ax.plot([0, reach * math.cos(fov)], [0, s * reach * math.sin(fov)], ":", c="0.6")
        ax.plot(0, 0, marker="^", c="k", ms=8)
        ax.grid(alpha=0.3)
        ax.set_xlim(self.lo[0] - self.pad, self.hi[0] + self.pad)
        ax.set_ylim(self.lo[1] - self.pad, self.hi[1] + self.pad)


def _panel_vertical(ax: Any, view: _MapView, feats: FrameFeatures, vcol: np.ndarray) -> None:
    """(a) the map points coloured by vertical-plane feature, each segment drawn over them."""
    colours = np.zeros((view.xy.shape[0], 3))
    vert = view.kind == PixelKind.VERTICAL
    if vert.any():
        colours[vert] = vcol[view.feature[vert]]
    ax.scatter(view.xy[:, 0], view.xy[:, 1], s=0.6, c=colours, linewidths=0)
    for i, v in enumerate(feats.vertical):
        ax.plot([v.start[0], v.end[0]], [v.start[1], v.end[1]], c=vcol[i], lw=3.0)
        ax.plot([v.start[0], v.end[0]], [v.start[1], v.end[1]], c="k", lw=0.8)
    view.axes(ax, f"(a) {len(feats.vertical)} vertical-plane features (black: no feature)")


def _panel_point_sets(ax: Any, view: _MapView, feats: FrameFeatures, pcol: np.ndarray) -> None:
    """(b) the point-set features, noise grey, the vertical-plane segments for reference."""
    xy, k = view.xy, view.kind
    for v in feats.vertical:
        ax.plot([v.start[0], v.end[0]], [v.start[1], v.end[1]], c="0.75", lw=2.0)
    noise = k == PixelKind.NOISE
    ax.scatter(xy[noise, 0], xy[noise, 1], s=0.6, c=[NOISE_RGB], linewidths=0)
    pset = k == PixelKind.POINT_SET
    if pset.any():
        ax.scatter(xy[pset, 0], xy[pset, 1], s=0.8, c=pcol[view.feature[pset]], linewidths=0)
    for i, c in enumerate(feats.point_sets):
        ax.plot(c.x, c.y, marker="x", c="k", ms=7, mew=2)
        ax.plot(c.x, c.y, marker="x", c=pcol[i], ms=5, mew=1)
    view.axes(
        ax,
        f"(b) {len(feats.point_sets)} point-set features, "
        f"{feats.noise_clusters} noise clusters (grey)",
    )


def _panel_pixels(ax: Any, frame: Frame, feats: FrameFeatures) -> None:
    """(c) the image with each working-grid pixel coloured by its kind."""
    s = feats.stride
    over = kind_image(feats)
    over = np.repeat(np.repeat(over, s, axis=0), s, axis=1)[
        : frame.rgb.shape[0], : frame.rgb.shape[1]
    ]
    img = frame.rgb.astype(np.float64) / 255.0
    a = 0.65 * over[..., 3:4]
    ax.imshow(img * (1 - a) + over[..., :3] * a, interpolation="nearest")
    ax.set_axis_off()
    ax.set_title(
        "(c) pixels: ground green, features their colour, noise grey, ceiling dark", fontsize=10
    )


def render_figure(
    frame: Frame, ground: GroundPlane, points: np.ndarray, feats: FrameFeatures, title: str
) -> Any:
    """The three-panel matplotlib Figure of the paper's Fig. 3 (Agg canvas, no pyplot)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(18, 6.4), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 3, gridspec_kw={"width_ratios": [1, 1, 1.25]})
    fig.suptitle(title, fontsize=11)
    view = _MapView.of(frame, ground, points, feats)
    vcol = _palette(len(feats.vertical))
    pcol = _palette(len(feats.point_sets), offset=len(feats.vertical))
    _panel_vertical(axes[0], view, feats, vcol)
    _panel_point_sets(axes[1], view, feats, pcol)
    _panel_pixels(axes[2], frame, feats)
    fig.tight_layout()
    return fig


def run(args: argparse.Namespace) -> int:
    require_at_least("--warmup", args.warmup, 0)
    cfg = load_config(args.config)
    if args.seed is not None:
        cfg.features.jlinkage_seed = args.seed
    from psmscene.cli.info import warnings_to_stderr

    with warnings_to_stderr():
        seq = open_source(args.seq, options_from_args(args))
        index = find_stem(seq, args.frame)
        frame, ground, points, feats = frame_features(seq, index, cfg, args.warmup)
    measured = "measured" if ground.measured else "filtered (too little ground in view)"
    title = (
        f"{seq.path.name} frame {frame.stem} (#{index}) - local frame of this frame "
        f"(robot pose = identity); ground {measured}, camera {ground.height:.2f} m high, "
        f"pitch {math.degrees(ground.pitch):.1f} deg"
    )
    fig = render_figure(frame, ground, points, feats, title)
    out = Path(args.out) / f"features_{frame.stem}.png"
    with atomic_path(out) as tmp:
        fig.savefig(tmp, format="png")
    logging.getLogger("psmscene.cli.features").debug("wrote %s", out)
    print(
        f"{len(feats.vertical)} vertical-plane features, {len(feats.point_sets)} point sets, "
        f"{feats.noise_clusters} noise clusters -> {out}"
    )
    return 0

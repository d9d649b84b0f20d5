"""Sequential RANSAC line-segment fitting: the baseline for J-linkage (paper II-D).

Repeatedly: sample ``iterations`` point pairs among the points not yet explained (the same
locality-biased sampler as J-linkage), keep the line of largest inlier weight, refit it by
weighted total least squares and take its inliers again; stop when that best line has fewer
than ``min_line_inliers`` inliers or less than ``min_line_weight`` (the stopping threshold),
or after ``max_lines`` lines. Each line's inliers are removed before the next round. The
lines' points are then split into segments at gaps and filtered exactly as in J-linkage
(:func:`psmscene.features.jlinkage.split_segments`: gap split, refit, length, count,
weight and flank tests), so the two methods differ only in how lines are found.

Unlike J-linkage, the result depends on the stopping threshold (or a line count): a line is
accepted on the support of an infinite line through all remaining points, so a threshold
low enough for a short box face also accepts chance alignments of clutter, and removing a
line's inliers removes the cells of other structures where they cross it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from psmscene.config import FeatureConfig
from psmscene.features.jlinkage import (
    JLinkageParams,
    LineFit,
    check_points,
    fit_lines,
    point_thresholds,
    sample_pairs,
    segment_checks,
    split_segments,
)
from psmscene.jit import nb

__all__ = ["RansacLineParams", "fit_line_segments_ransac"]


@dataclass(frozen=True, slots=True)
class RansacLineParams:
    """Parameters of :func:`fit_line_segments_ransac`; shared ones mean what they do in
    :class:`~psmscene.features.jlinkage.JLinkageParams`.

    No defaults of its own: :meth:`from_config` builds it from the FeatureConfig section
    (the same thresholds as J-linkage, paper II-D).
    """

    inlier_distance: float  # m
    inlier_distance_per_m2: float  # m/m^2 (with an origin)
    iterations: int  # hypotheses per round (per line found)
    max_lines: int  # hard cap on rounds
    neighbour_scale: float  # m: locality bias of the pair sampler
    sample_weight_power: float
    min_line_inliers: int  # stopping threshold: best line has fewer inliers -> stop
    min_line_weight: float  # stopping threshold on the inlier weight
    min_segment_length: float  # m
    max_segment_gap: float  # m
    max_rms_ratio: float
    end_trim_ratio: float
    flank_width: float  # m
    max_flank_ratio: float

    def __post_init__(self) -> None:
        checks = segment_checks(self) | {
            "iterations": self.iterations >= 0,
            "max_lines": self.max_lines >= 0,
        }
        bad = [name for name, ok in checks.items() if not ok]
        if bad:
            raise ValueError(f"RansacLineParams: invalid {', '.join(bad)}")

    @staticmethod
    def from_config(features: FeatureConfig) -> RansacLineParams:
        """The baseline with the thresholds of a FeatureConfig section (the one place)."""
        return RansacLineParams.from_jlinkage(
            JLinkageParams.from_config(features),
            iterations=features.line_ransac_iterations,
            max_lines=features.line_ransac_max_lines,
        )

    @staticmethod
    def from_jlinkage(params: JLinkageParams, iterations: int, max_lines: int) -> RansacLineParams:
        """The baseline with the same thresholds as a J-linkage setting."""
        return RansacLineParams(
            inlier_distance=params.inlier_distance,
            inlier_distance_per_m2=params.inlier_distance_per_m2,
            iterations=iterations,
            max_lines=max_lines,
            neighbour_scale=params.neighbour_scale,
            sample_weight_power=params.sample_weight_power,
            min_line_inliers=params.min_line_inliers,
            min_line_weight=params.min_line_weight,
            min_segment_length=params.min_segment_length,
            max_segment_gap=params.max_segment_gap,
            flank_width=params.flank_width,
            max_flank_ratio=params.max_flank_ratio,
            max_rms_ratio=params.max_rms_ratio,
            end_trim_ratio=params.end_trim_ratio,
        )


@nb.njit(cache=True)
def _best_pair_line(
    pts: np.ndarray,
    w: np.ndarray,
    thr: np.ndarray,
    alive: np.ndarray,
    first: np.ndarray,
    second: np.ndarray,
) -> int:
    """Index of the pair whose line has the largest inlier weight among alive points."""
    best = -1
    best_w = -1.0
    n = pts.shape[0]
    for k in range(first.shape[0]):
        i = first[k]
        j = second[k]
        dx = pts[j, 0] - pts[i, 0]
        dy = pts[j, 1] - pts[i, 1]
        norm = np.sqrt(dx * dx + dy * dy)
        if norm < 1e-12:
            continue
        nx = -dy / norm
        ny = dx / norm
        d = nx * pts[i, 0] + ny * pts[i, 1]
        s = 0.0
        for p in range(n):
            if alive[p] and abs(nx * pts[p, 0] + ny * pts[p, 1] - d) <= thr[p]:
                s += w[p]
        if s > best_w:
            best_w = s
            best = k
    return best


def fit_line_segments_ransac(
    points: np.ndarray,
    weights: np.ndarray | None,
    params: RansacLineParams,
    rng: np.random.Generator,
    *,
    origin: np.ndarray | None = None,
) -> LineFit:
    """Fit line segments by sequential RANSAC; same arguments and result as
    :func:`psmscene.features.jlinkage.fit_line_segments` (see the module doc)."""
    pts, w = check_points(points, weights)
    n = pts.shape[0]
    if n < params.min_line_inliers or n < 2:
        return LineFit.empty(n)
    thr = point_thresholds(pts, params.inlier_distance, params.inlier_distance_per_m2, origin)
    alive = np.ones(n, dtype=bool)
    labels = np.full(n, -1, dtype=np.int64)
    alphas: list[float] = []
    ds: list[float] = []
    for line in range(params.max_lines):
        cand = np.flatnonzero(alive)
        if cand.size < params.min_line_inliers:
            break
        first, second = sample_pairs(
            pts,
            w,
            params.iterations,
            params.neighbour_scale,
            params.sample_weight_power,
            rng,
            candidates=cand,
        )
        if first.size == 0:
            break
        k = _best_pair_line(pts, w, thr, alive, first, second)
        if k < 0:
            break
        p1, p2 = pts[first[k]], pts[second[k]]
        e = (p2 - p1) / np.linalg.norm(p2 - p1)
        alpha = np.arctan2(e[0], -e[1])
        d = float(p1 @ np.array([np.cos(alpha), np.sin(alpha)]))
        inl = alive & (np.abs(pts @ np.array([np.cos(alpha), np.sin(alpha)]) - d) <= thr)
        # local optimisation: refit on the inliers and take them again
        one = np.where(inl, 0, -1)
        a_fit, d_fit, _, _, _ = fit_lines(pts, w, one, 1)
        alpha, d = float(a_fit[0]), float(d_fit[0])
        inl = alive & (np.abs(pts @ np.array([np.cos(alpha), np.sin(alpha)]) - d) <= thr)
        if inl.sum() < params.min_line_inliers or w[inl].sum() < params.min_line_weight:
            break  # the stopping threshold
        labels[inl] = line
        alive &= ~inl
        alphas.append(alpha)
        ds.append(d)
    if not alphas:
        return LineFit.empty(n)
    return split_segments(pts, w, thr, labels, np.array(alphas), np.array(ds), params)

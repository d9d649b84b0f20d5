"""Absolute trajectory error (CONTRACT.md section 3), as ``evo_ape tum REF EST --align`` computes it.

Poses are associated by nearest timestamp, one-to-one, within ``max_diff`` (the TUM
``associate`` rule); the estimated positions are aligned to the reference by the rigid
least-squares transform of Umeyama (1991) without scale; the error of a pose is the
Euclidean distance of the aligned estimated position to the reference position.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from psmscene.errors import InputError
from psmscene.io.trajectory import Trajectory
from psmscene.io.tum_lists import ASSOCIATION_MAX_DIFF

MIN_ATE_POSES = 3  # a rigid alignment in 3D needs at least three associated positions


@dataclass(frozen=True, slots=True)
class AteResult:
    """Position errors after alignment; metres."""

    rmse: float
    mean: float
    median: float
    max: float
    poses: int  # number of associated pose pairs
    errors: np.ndarray  # (poses,) per-pair position error, in estimate time order
    alignment: np.ndarray  # 4x4 rigid transform mapping estimate positions onto the reference

    def to_json(self) -> dict[str, float | int]:
        return {
            "rmse": self.rmse,
            "mean": self.mean,
            "median": self.median,
            "max": self.max,
            "poses": self.poses,
        }


def associate_stamps(
    first: np.ndarray, second: np.ndarray, max_diff: float = ASSOCIATION_MAX_DIFF
) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j) with |first[i] - second[j]| <= max_diff, one-to-one.

    Candidate pairs are taken greedily in order of increasing time difference (TUM
    ``associate.py``); the result is sorted by ``first``'s timestamps.
    """
    a = np.asarray(first, dtype=np.float64)
    b = np.asarray(second, dtype=np.float64)
    order_b = np.argsort(b, kind="stable")
    sb = b[order_b]
    lo = np.searchsorted(sb, a - max_diff, side="left")
    hi = np.searchsorted(sb, a + max_diff, side="right")
    counts = np.maximum(hi - lo, 0)
    if counts.sum() == 0:
        return np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp)
    ci = np.repeat(np.arange(len(a)), counts)
    starts = np.repeat(lo, counts)
    offsets = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    ck = starts + offsets
    diff = np.abs(sb[ck] - a[ci])
    keep = diff <= max_diff
    ci, ck, diff = ci[keep], ck[keep], diff[keep]
    cand = np.lexsort((ck, ci, diff))
    used_a = np.zeros(len(a), dtype=bool)
    used_b = np.zeros(len(b), dtype=bool)
    out_a: list[int] = []
    out_b: list[int] = []
    for c in cand.tolist():
        i, j = int(ci[c]), int(order_b[ck[c]])
        if used_a[i] or used_b[j]:
            continue
        used_a[i] = used_b[j] = True
        out_a.append(i)
        out_b.append(j)
    ia = np.array(out_a, dtype=np.intp)
    ib = np.array(out_b, dtype=np.intp)
    order = np.lexsort((ia, a[ia]))
    return ia[order], ib[order]


def rigid_alignment(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """4x4 rigid transform T minimising sum |target - T source|^2 (Umeyama 1991, no scale).

    ``source`` and ``target`` are (N, 3) corresponding points.
    """
    x = np.asarray(source, dtype=np.float64)
    y = np.asarray(target, dtype=np.float64)
    mx, my = x.mean(axis=0), y.mean(axis=0)
    cov = (y - my).T @ (x - mx) / len(x)
    u, _, vt = np.linalg.svd(cov)
    s = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0.0:
        s[2, 2] = -1.0
    r = u @ s @ vt
    t = my - r @ mx
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = t
    return m


def absolute_trajectory_error(
    estimate: Trajectory, reference: Trajectory, max_diff: float = ASSOCIATION_MAX_DIFF
) -> AteResult:
    """ATE of ``estimate`` against ``reference`` after a rigid alignment (CONTRACT.md 3).

    Raises InputError (without a path; callers add it) when fewer than three poses associate.
    """
    ie, ir = associate_stamps(estimate.timestamps, reference.timestamps, max_diff)
    if len(ie) < MIN_ATE_POSES:
        raise InputError(
            None,
            f"only {len(ie)} estimated poses match a reference pose within {max_diff} s; "
            f"ATE needs at least {MIN_ATE_POSES}",
        )
    pe = estimate.positions[ie]
    pr = reference.positions[ir]
    align = rigid_alignment(pe, pr)
    aligned = pe @ align[:3, :3].T + align[:3, 3]
    return _statistics(np.linalg.norm(aligned - pr, axis=1), align)


def pooled_ate(results: list[AteResult]) -> AteResult | None:
    """One figure over several sequences: statistics of all their (separately aligned) errors."""
    if not results:
        return None
    errors = np.concatenate([r.errors for r in results])
    return _statistics(errors, np.full((4, 4), np.nan))


def _statistics(errors: np.ndarray, alignment: np.ndarray) -> AteResult:
    """RMSE, mean, median and max of per-pose position errors (CONTRACT.md 3)."""
    return AteResult(
        rmse=float(np.sqrt(np.mean(errors**2))),
        mean=float(np.mean(errors)),
        median=float(np.median(errors)),
        max=float(np.max(errors)),
        poses=len(errors),
        errors=errors,
        alignment=alignment,
    )

"""Time of the likelihood test (paper II-G): 40 hypotheses x 8 walls against 10 vertical-plane
and 10 point-set features of ~2000 points each (subsampled to
LikelihoodConfig.point_set_sample for the 70 % test).

    PYTHONPATH=src /work/venv/bin/python benchmarks/bench_likelihood.py [--repeats 30]

Prints medians over repeats, one core.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from psmscene.config import LikelihoodConfig, VisibilityConfig
from psmscene.frames import PointSetFeature, VerticalPlaneFeature
from psmscene.geometry import line_through
from psmscene.psm.explain import prepare_features
from psmscene.psm.likelihood import bayes_update, likelihood
from psmscene.psm.model import Endpoint, EndpointType, PSMHypothesis, Wall, WallSegment
from psmscene.psm.visibility import visible_walls


def scene(
    rng: np.random.Generator,
) -> tuple[list[PSMHypothesis], list[VerticalPlaneFeature], list[PointSetFeature]]:
    types = list(EndpointType)
    hyps = []
    for k in range(40):
        walls = []
        for i in range(8):
            a = rng.uniform(-math.pi / 2, math.pi / 2)
            d = rng.uniform(0.5, 5.0)
            w = Wall(i, a, d, np.eye(2) * 1e-3, [])
            t = np.sort(rng.uniform(-4, 4, 2 * rng.integers(1, 3)))
            for j in range(0, len(t), 2):
                ends = [_end(float(t[j + m]), types[rng.integers(3)], i) for m in (0, 1)]
                w.segments.append(WallSegment(ends[0], ends[1]))
            walls.append(w)
        hyps.append(PSMHypothesis(k, walls))
    vertical = []
    for _ in range(10):
        w = hyps[0].walls[rng.integers(8)]
        t0, t1 = w.extent
        p = w.point(np.sort(rng.uniform(t0, t1, 2))) + rng.normal(0, 0.03, (2, 2))
        alpha, d = line_through(p[0], p[1])
        vertical.append(VerticalPlaneFeature(alpha, d, p[0], p[1], np.zeros((0, 3), np.float32)))
    point_sets = []
    for _ in range(10):
        c = rng.uniform(-3, 3, 2)
        pts = np.column_stack(
            [rng.normal(c[0], 0.1, 2000), rng.normal(c[1], 0.1, 2000), rng.uniform(0, 1, 2000)]
        ).astype(np.float32)
        point_sets.append(PointSetFeature(float(c[0]), float(c[1]), pts))
    return hyps, vertical, point_sets


def _end(t: float, typ: EndpointType, wall: int) -> Endpoint:
    return Endpoint(t, typ, 0.0, (wall + 1) % 8 if typ is EndpointType.DIHEDRAL else None)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=30)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    hyps, vertical, point_sets = scene(rng)
    cfg = LikelihoodConfig()
    vcfg = VisibilityConfig()
    fov = math.radians(57.0)
    cam = np.zeros(2)
    t_prep, t_vis, t_lik, t_frame = [], [], [], []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        pf = prepare_features(vertical, point_sets, cfg)
        t1 = time.perf_counter()
        counts = [visible_walls(h, cam, 0.0, fov, vcfg.max_range, vcfg.n_rays).count for h in hyps]
        t2 = time.perf_counter()
        values = np.array(
            [likelihood(h, pf, n, cfg).value for h, n in zip(hyps, counts, strict=True)]
        )
        t3 = time.perf_counter()
        bayes_update(np.zeros(len(hyps)), values)
        t4 = time.perf_counter()
        t_prep.append(t1 - t0)
        t_vis.append((t2 - t1) / len(hyps))
        t_lik.append((t3 - t2) / len(hyps))
        t_frame.append(t4 - t0)
    med = lambda xs: 1e3 * float(np.median(xs))  # noqa: E731
    print(
        f"hypotheses {len(hyps)} x 8 walls, features {len(vertical)} V + {len(point_sets)} C "
        f"(2000 points each, {cfg.point_set_sample} sampled)"
    )
    print(f"prepare_features (once per frame): {med(t_prep):.3f} ms")
    print(f"visible_walls per hypothesis ({vcfg.n_rays} rays): {med(t_vis):.3f} ms")
    print(f"likelihood per hypothesis: {med(t_lik):.3f} ms")
    print(
        f"whole test of the frame (prepare + 40 x (visibility + likelihood) + Bayes): {med(t_frame):.2f} ms"
    )


if __name__ == "__main__":
    main()

"""Map-level test scenes: what a camera at a pose observes of a few vertical walls.

Rays are cast on the map from the camera across the field of view; each ray stops at the
first wall segment (or box face) it meets. Observed points: floor points along the ray up
to the hit and a vertical column of points at the hit (heights 0..top). Vertical-plane
features are made from the visible stretches of each surface. No images: these test the
hypothesis machinery on its own, with exactly known truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from psmscene.frames import VerticalPlaneFeature
from psmscene.geometry import line_through


@dataclass
class Surface:
    p0: np.ndarray
    p1: np.ndarray
    top: float  # height of the surface (walls: the ceiling)


def observe(
    surfaces: list[Surface],
    cam: np.ndarray,
    heading: float,
    fov: float = math.radians(57),
    n_rays: int = 400,
    max_range: float = 4.5,
    camera_height: float = 0.8,
    pitch_up: float = math.radians(7),
) -> tuple[np.ndarray, list[VerticalPlaneFeature]]:
    """(observed world points (N, 3), vertical-plane features) seen from ``cam``."""
    angles = heading + np.linspace(-fov / 2, fov / 2, n_rays)
    pts: list[np.ndarray] = []
    hits: list[tuple[int, np.ndarray]] = []
    for a in angles:
        r = np.array([math.cos(a), math.sin(a)])
        best, best_k = max_range, -1
        for k, s in enumerate(surfaces):
            e = s.p1 - s.p0
            den = r[0] * e[1] - r[1] * e[0]
            if abs(den) < 1e-12:
                continue
            q = s.p0 - cam
            lam = (q[0] * e[1] - q[1] * e[0]) / den
            mu = (q[0] * r[1] - q[1] * r[0]) / den
            if 0 < lam < best and 0 <= mu <= 1:
                best, best_k = lam, k
        # floor seen from 0.6 m up to the hit (or max range)
        for dist in np.arange(0.6, best, 0.1):
            pts.append(np.array([*(cam + dist * r), 0.0]))
        if best_k >= 0:
            p = cam + best * r
            top = min(surfaces[best_k].top, camera_height + best * math.tan(pitch_up))
            for z in np.arange(0.05, top, 0.1):
                pts.append(np.array([*p, z]))
            hits.append((best_k, p))
    features: list[VerticalPlaneFeature] = []
    # consecutive rays on the same surface form one feature
    run: list[np.ndarray] = []
    run_k = -2
    for k, p in [*hits, (-3, np.zeros(2))]:
        if k != run_k and run:
            if len(run) >= 4:
                a, d = line_through(run[0], run[-1])
                col = np.array([[*q, z] for q in run for z in (0.3, 0.9)], dtype=np.float32)
                features.append(VerticalPlaneFeature(a, d, run[0], run[-1], col))
            run = []
        run_k = k
        run.append(p)
    return np.array(pts), features

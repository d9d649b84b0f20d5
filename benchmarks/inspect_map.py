"""Draw a run's map over the synthetic truth: true walls (grey), clutter footprints
(tan), our walls and endpoints, the path. Usage: inspect_map.py SEQ OUT [PNG]."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from psmscene.io.psm_json import read_walls
from psmscene.io.trajectory import read_tum_trajectory
from psmscene.mapplot import ENDPOINT_COLOURS


def main() -> None:
    seq, out = Path(sys.argv[1]), Path(sys.argv[2])
    png = Path(sys.argv[3]) if len(sys.argv) > 3 else out / "inspect.png"
    truth, _ = read_walls(seq / "gt" / "psm.json")
    ours, _ = read_walls(out / "interpretation.json")
    world = json.loads((seq / "gt" / "world.json").read_text())
    fig, ax = plt.subplots(figsize=(8, 8), dpi=100)
    for w in truth:
        for seg in w.endpoints_xy():
            ax.plot(seg[:, 0], seg[:, 1], color="0.6", lw=6, alpha=0.6, solid_capstyle="butt")
    for c in world.get("clutter", []):
        for part in c["parts"]:
            if part["type"] == "box":
                cx, cy = part["center"]
                sx, sy = part["size"]
                yaw = part.get("yaw", 0.0)
                corners = np.array([[-sx, -sy], [sx, -sy], [sx, sy], [-sx, sy], [-sx, -sy]]) / 2
                r = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
                p = corners @ r.T + [cx, cy]
                ax.fill(p[:, 0], p[:, 1], color="tan", alpha=0.5)
                ax.annotate(f"{part['z'][1]:.1f}", (cx, cy), fontsize=6)
            elif part["type"] == "cylinder":
                ax.add_patch(plt.Circle(part["center"], part["radius"], color="tan", alpha=0.5))
    for w in ours:
        for s, seg in zip(w.segments, w.endpoints_xy(), strict=True):
            ax.plot(seg[:, 0], seg[:, 1], color="#1f4fd0", lw=2)
            for e, p in ((s.start, seg[0]), (s.end, seg[1])):
                ax.scatter(
                    [p[0]], [p[1]], s=30, c=ENDPOINT_COLOURS[e.type], edgecolors="k", zorder=5
                )
        ax.annotate(str(w.id), w.endpoints_xy().reshape(-1, 2).mean(axis=0), color="#1f4fd0")
    est = out / "trajectory.txt"
    if est.exists():
        xy = read_tum_trajectory(est).positions[:, :2]
        ax.plot(xy[:, 0], xy[:, 1], "k-", lw=1)
    ax.set_aspect("equal")
    ax.grid(True, lw=0.3)
    fig.tight_layout()
    fig.savefig(png)
    print(png)


if __name__ == "__main__":
    main()

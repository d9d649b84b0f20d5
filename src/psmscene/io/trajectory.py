"""TUM trajectories: ``timestamp tx ty tz qx qy qz qw`` per line, camera-to-world (CONTRACT.md 1)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from psmscene.errors import InputError
from psmscene.geometry import matrix_to_tum, tum_to_matrix
from psmscene.io.atomic import write_text_atomic


@dataclass(slots=True)
class Trajectory:
    """Timestamped camera-to-world poses."""

    timestamps: np.ndarray  # (N,) float64 seconds
    poses: np.ndarray  # (N, 4, 4) float64 camera-to-world

    def __len__(self) -> int:
        return len(self.timestamps)

    @property
    def positions(self) -> np.ndarray:
        return self.poses[:, :3, 3]


def format_tum(timestamps: Sequence[float], poses: Sequence[np.ndarray]) -> str:
    """TUM text for the given camera-to-world 4x4 poses."""
    lines = ["# timestamp tx ty tz qx qy qz qw (camera-to-world)"]
    for stamp, pose in zip(timestamps, poses, strict=True):
        values = " ".join(
            f"{v:.6f}" if i < 3 else f"{v:.8f}" for i, v in enumerate(matrix_to_tum(pose))
        )
        lines.append(f"{stamp:.6f} {values}")
    return "\n".join(lines) + "\n"


def write_tum_trajectory(
    path: str | Path, timestamps: Sequence[float], poses: Sequence[np.ndarray]
) -> None:
    """Write a TUM trajectory file atomically."""
    write_text_atomic(path, format_tum(timestamps, poses))


def read_tum_trajectory(path: str | Path) -> Trajectory:
    """Read a TUM trajectory; malformed lines are an InputError naming the line."""
    p = Path(path)
    if not p.is_file():
        raise InputError(p, "no such trajectory file")
    stamps: list[float] = []
    poses: list[np.ndarray] = []
    for number, raw in enumerate(p.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.replace(",", " ").split()
        if len(parts) != 8:
            raise InputError(p, f"line {number}: expected 8 values, got {len(parts)}")
        try:
            values = np.array([float(v) for v in parts])
        except ValueError:
            raise InputError(p, f"line {number}: not a number") from None
        q = values[4:8]
        norm = float(np.linalg.norm(q))
        if not np.isfinite(values).all() or norm < 1e-6:
            raise InputError(p, f"line {number}: invalid pose")
        stamps.append(float(values[0]))
        poses.append(tum_to_matrix(values[1:]))
    if not stamps:
        raise InputError(p, "trajectory is empty")
    order = np.argsort(np.array(stamps), kind="stable")
    return Trajectory(np.array(stamps)[order], np.array(poses)[order])

"""Write a synthetic scene as a sequence folder (CONTRACT.md sections 1 and 3).

```
SEQ/
  rgb.txt, depth.txt        TUM lists, the same timestamps i / rate, stems "%.6f"
  rgb/STEM.jpg              colour, JPEG quality 95 (fast to decode)
  depth/STEM.png            16-bit depth, 5000 units per metre, 0 = no reading
  camera.json               width, height, fx, fy, cx, cy, depth_scale
  groundtruth.txt           TUM trajectory, camera-to-world; frame 0 is the identity pose
  gt/psm.json               true walls (interpretation.json schema) and the ground
  gt/plane/STEM.png         structure-only labels, every frame
  gt/scene/STEM.png         what the camera sees (clutter = 2), every frame
  gt/mount.json             {"height", "pitch", "roll"} of the camera mount
  gt/world.json             the whole world: walls, clutter parts, ceiling height
  gt/synth.json             scene, seed, frames, rate, render version, measured statistics
```

The folder is rendered under a temporary name beside ``out`` and renamed into place at the
end, so an interrupted render never looks complete.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from psmscene.errors import ConfigError, InputError
from psmscene.frames import CLUTTER
from psmscene.io.atomic import write_json_atomic, write_text_atomic
from psmscene.io.labels import write_label_png
from psmscene.io.psm_json import ground_json
from psmscene.io.trajectory import write_tum_trajectory
from psmscene.synth.frame import Synthesizer
from psmscene.synth.scenes import Scene, get_scene

#: Bump when the rendered data of any scene changes: it names the cache folders.
RENDER_VERSION = 2
# zlib level 1 without PNG row filters: for noisy 16-bit depth this is both smaller (about
# 145 KB a frame, against 182 KB with filters) and faster to decode (5 ms against 7 ms)
DEPTH_PNG_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 1]
if hasattr(cv2, "IMWRITE_PNG_FILTER"):
    DEPTH_PNG_PARAMS += [cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_NONE]
JPEG_QUALITY = 95
SCORE_EVERY = 10  # CONTRACT.md 3: frames i % 10 == 0 are scored


@dataclass(frozen=True, slots=True)
class SequenceSummary:
    """What :func:`write_sequence` wrote, with the measured statistics."""

    path: Path
    scene: str
    seed: int
    frames: int
    rate: float
    travel: float  # metres travelled over the written frames
    seconds: float  # wall-clock render + write time
    bytes: int  # size on disk
    clutterness: float  # mean over frames i % 10 == 0 of clutter / scored pixels
    valid_share: float  # mean share of pixels with a depth reading

    @property
    def seconds_per_frame(self) -> float:
        return self.seconds / max(self.frames, 1)


def stem_for(timestamp: float) -> str:
    """The file stem of a frame: its timestamp as "%.6f"."""
    return f"{timestamp:.6f}"


def _is_nonempty_dir(path: Path) -> bool:
    return path.is_dir() and any(path.iterdir())


def folder_size(path: Path) -> int:
    """Bytes of all files under ``path``."""
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


def write_sequence(
    scene: Scene | str,
    out: str | Path,
    *,
    seed: int = 0,
    frames: int | None = None,
    force: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> SequenceSummary:
    """Render ``scene`` (a Scene or a built-in name) into the sequence folder ``out``.

    ``frames`` defaults to the scene's frame count; fewer frames give a prefix of the full
    sequence. An existing non-empty ``out`` is an InputError unless ``force``.
    """
    sc = get_scene(scene) if isinstance(scene, str) else scene
    n = sc.frames if frames is None else int(frames)
    if n < 1:
        raise ConfigError(None, f"--frames must be at least 1, got {n}")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(out, "exists and is not a folder")
    if _is_nonempty_dir(out) and not force:
        raise InputError(out, "exists and is not empty; use --force to replace it")
    out.parent.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))
    try:
        stats = _render_into(sc, tmp, seed, n, progress)
        seconds = time.perf_counter() - started
        meta = {
            "scene": sc.name,
            "description": sc.description,
            "seed": seed,
            "frames": n,
            "rate": sc.rate,
            "render_version": RENDER_VERSION,
            "travel": stats["travel"],
            "clutterness": stats["clutterness"],
            "target_clutterness": sc.target_clutterness,
            "valid_share": stats["valid_share"],
            "seconds": seconds,
            "scored_frames": stats["scored"],
            "sensor": asdict(sc.sensor),
        }
        write_json_atomic(tmp / "gt" / "synth.json", meta)
        _move_into_place(tmp, out, force)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return SequenceSummary(
        out, sc.name, seed, n, sc.rate, stats["travel"], seconds, folder_size(out),
        stats["clutterness"], stats["valid_share"],
    )  # fmt: skip


def _move_into_place(tmp: Path, out: Path, force: bool) -> None:
    """Rename the finished folder onto ``out``; with ``force`` an old folder is replaced.

    Without ``force`` a folder that appeared meanwhile (another process) is kept and the
    rename fails with an OSError.
    """
    if force and _is_nonempty_dir(out):
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
        os.replace(out, old / "seq")
        os.replace(tmp, out)
        shutil.rmtree(old, ignore_errors=True)
        return
    os.rename(tmp, out)  # onto a missing or empty folder only (POSIX rename(2))


def _render_into(
    sc: Scene, root: Path, seed: int, n: int, progress: Callable[[int, int], None] | None
) -> dict[str, Any]:
    cam = sc.camera
    for sub in ("rgb", "depth", "gt/plane", "gt/scene"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    write_json_atomic(
        root / "camera.json",
        {
            "width": cam.width,
            "height": cam.height,
            "fx": cam.fx,
            "fy": cam.fy,
            "cx": cam.cx,
            "cy": cam.cy,
            "depth_scale": cam.depth_scale,
        },
    )
    write_json_atomic(root / "gt" / "mount.json", sc.mount.to_json())
    write_json_atomic(root / "gt" / "world.json", sc.world.to_json())

    synth = Synthesizer(sc.world, cam, sc.sensor, seed)
    stamps: list[float] = []
    poses: list[np.ndarray] = []
    wall_pixels = {w.id: 0 for w in sc.world.walls}
    clutter_shares: list[float] = []
    valid_shares: list[float] = []
    for i in range(n):
        stamp = sc.timestamp(i)
        stem = stem_for(stamp)
        pose = sc.world_from_camera(i)
        f = synth.frame(pose, i)
        _write_image(root / "rgb" / f"{stem}.jpg", cv2.cvtColor(f.rgb, cv2.COLOR_RGB2BGR),
                     [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])  # fmt: skip
        raw = np.rint(f.depth * np.float32(cam.depth_scale)).astype(np.uint16)
        _write_image(root / "depth" / f"{stem}.png", raw, DEPTH_PNG_PARAMS)
        write_label_png(root / "gt" / "plane" / f"{stem}.png", f.plane_labels)
        write_label_png(root / "gt" / "scene" / f"{stem}.png", f.scene_labels)
        stamps.append(stamp)
        poses.append(pose)
        counts = np.bincount(f.plane_labels.ravel(), minlength=1)
        for wid in wall_pixels:
            if 100 + wid < counts.size:
                wall_pixels[wid] += int(counts[100 + wid])
        valid_shares.append(float((f.depth > 0).mean()))
        if i % SCORE_EVERY == 0:
            scored = int(np.count_nonzero(f.scene_labels))
            clutter = int(np.count_nonzero(f.scene_labels == CLUTTER))
            clutter_shares.append(clutter / scored if scored else 0.0)
        if progress is not None:
            progress(i + 1, n)

    def tum_list(kind: str, ext: str) -> str:
        lines = [
            f"# {kind} images of synthetic scene {sc.name} (seed {seed})",
            "# timestamp filename",
        ]
        lines += [f"{s:.6f} {kind}/{stem_for(s)}.{ext}" for s in stamps]
        return "\n".join(lines) + "\n"

    write_text_atomic(root / "rgb.txt", tum_list("rgb", "jpg"))
    write_text_atomic(root / "depth.txt", tum_list("depth", "png"))
    write_tum_trajectory(root / "groundtruth.txt", stamps, poses)
    psm = {
        "frames": n,
        "ground": ground_json(sc.mount.normal_camera, sc.mount.height),
        "walls": [{**w.to_json(), "observed_pixels": wall_pixels[w.id]} for w in sc.world.walls],
    }
    write_json_atomic(root / "gt" / "psm.json", psm)
    return {
        "travel": sc.path.arc_length(sc.timestamp(n - 1)),
        "clutterness": float(np.mean(clutter_shares)),
        "valid_share": float(np.mean(valid_shares)),
        "scored": len(clutter_shares),
    }


def _write_image(path: Path, img: np.ndarray, params: list[int]) -> None:
    ok, buf = cv2.imencode(path.suffix, img, params)
    if not ok:
        raise OSError(f"could not encode {path}")
    path.write_bytes(buf.tobytes())  # the whole folder is renamed into place at the end

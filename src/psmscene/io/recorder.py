"""The output folder of a run (CONTRACT.md section 2), written as the results stream in.

``psmscene run`` is this loop; a notebook or a ROS node writes the same files with::

    rec = Recorder(out, cfg, name="my_run")
    for frame in frames:
        rec.add(interp.step(frame, labels=frame.index % cfg.output.label_every == 0))
    recording = rec.close(interp.finish())

:meth:`Recorder.add` writes the label images of the frames that have them (paper III);
:meth:`Recorder.close` writes ``trajectory.txt``, ``clutter/ID.ply``, ``map.png``,
``metrics.json`` when a :class:`Truth` is given, the overlays, video and occupancy grid of
:class:`psmscene.io.pictures.Pictures`, and ``interpretation.json`` last (a stale
one is removed when the recorder is created, so its presence means the run completed).
Scoring reads the ground truth only there, after the last frame; the method never sees it.

Crash safety: every file is written under a temporary name and renamed (``io/atomic.py``),
so a run killed at any point leaves no half-written file under a final name and no
``interpretation.json``. A run into an existing ``OUT`` replaces the old outputs cleanly:
just before ``interpretation.json``, :meth:`Recorder.close` removes the outputs this run did
not write (label images and clutter PLYs of an earlier, longer run, a ``metrics.json``
without ground truth now) and temporary files left by a killed run. Only names matching
:data:`OUTPUT_PATTERNS` are touched: any other file in ``OUT`` is the user's and is kept.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from psmscene.config import Config
from psmscene.errors import OutputError
from psmscene.frames import PoseQuality
from psmscene.io.atomic import write_text_atomic
from psmscene.io.interpretation import interpretation_dict, write_clutter, write_interpretation
from psmscene.io.labels import write_label_png
from psmscene.io.pictures import OCCUPANCY_FILES, OVERLAYS, Pictures
from psmscene.io.trajectory import format_tum

if TYPE_CHECKING:
    from psmscene.evaluation import Metrics
    from psmscene.interpret import FrameResult, Interpretation


# Files of CONTRACT.md section 2 that a run may leave stale, as globs relative to OUT.
OUTPUT_PATTERNS = (
    "labels/plane/*.png",
    "labels/scene/*.png",
    "clutter/*.ply",
    "metrics.json",
    "overlays/*.png",
    *OCCUPANCY_FILES,
)
# With ``keep_labels``, label images kept in memory for scoring, at most this many bytes
# (about 50 frames of 640x480): scoring the rest reads them back from OUT/labels.
KEEP_LABEL_BYTES = 64 << 20
# Folders where a killed run may leave atomic_path's temporaries (".NAME.tmpPID.SUFFIX").
_TEMP_FOLDERS = (".", "labels/plane", "labels/scene", "clutter", OVERLAYS)
_TEMP_GLOB = ".*.tmp[0-9]*"


def prepare_out_dir(out: Path) -> None:
    """Create ``out`` if needed; an OutputError if it is a file or cannot be created."""
    if out.exists() and not out.is_dir():
        raise OutputError(out, "exists and is not a folder (--out must name a folder)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise OutputError(out, "a parent of the output folder is a file") from None
    except OSError as exc:
        raise OutputError(out, f"cannot create the output folder: {exc.strerror or exc}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise OutputError(out, "the output folder is not writable")


def remove_stale_outputs(out: Path, written: set[Path]) -> list[Path]:
    """Remove the files under ``out`` matching :data:`OUTPUT_PATTERNS` that are not in
    ``written`` (paths relative to ``out``), and leftover temporaries; return what went."""
    removed: list[Path] = []
    for pattern in OUTPUT_PATTERNS:
        for p in sorted(out.glob(pattern)):
            if p.is_file() and p.relative_to(out) not in written:
                p.unlink(missing_ok=True)
                removed.append(p)
    for folder in _TEMP_FOLDERS:
        for p in sorted((out / folder).glob(_TEMP_GLOB)):
            if p.is_file():
                p.unlink(missing_ok=True)
                removed.append(p)
    return removed


@dataclass(frozen=True, slots=True)
class Truth:
    """What scoring needs (CONTRACT.md section 3), passed explicitly by the caller."""

    stems: Sequence[str]  # stems of the sequence's frames in order, unreadable ones included
    gt_dir: Path  # SEQ/gt
    groundtruth: Path | None = None  # SEQ/groundtruth.txt, for the ATE


@dataclass(slots=True)
class Recording:
    """What a closed recorder wrote and counted (the summary of ``psmscene run``)."""

    out_dir: Path
    frames: int
    timings: dict[str, list[float]]  # seconds per stage, one entry per frame that ran it
    poor_poses: int  # frames whose pose quality is not good
    predicted_poses: int  # frames whose pose is the constant-motion prediction
    ground_fallbacks: int  # frames that used the filtered ground plane
    clutter_points: int  # voxels in all clutter regions
    metrics: Metrics | None = None  # when a Truth was given
    noisy_frames: int = 0  # frames whose depth was far noisier than the recent frames'
    repeated_stems: list[str] = field(default_factory=list)  # frames repeating the one before
    new_view_stems: list[str] = field(default_factory=list)  # frames that started a new view


@dataclass(slots=True)
class _Track:
    stems: list[str] = field(default_factory=list)
    stamps: list[float] = field(default_factory=list)
    poses: list[np.ndarray] = field(default_factory=list)
    timings: dict[str, list[float]] = field(default_factory=dict)
    poor: int = 0
    predicted: int = 0
    fallbacks: int = 0
    noisy: int = 0
    repeated: list[str] = field(default_factory=list)
    new_views: list[str] = field(default_factory=list)


class Recorder:
    """Writes CONTRACT.md section 2 into ``out_dir`` from a stream of FrameResults."""

    def __init__(
        self,
        out_dir: str | Path,
        config: Config,
        name: str = "",
        video: Path | None = None,
        video_fps: float | None = None,
        keep_labels: bool = False,
    ) -> None:
        """``config`` is the run's (label_every and use_clutter are recorded); ``name``
        titles map.png (the sequence folder's name); ``video`` is the ``--video`` file,
        played at ``video_fps`` (the sequence's rate). With ``keep_labels`` (the run will
        be scored: :meth:`close` with a :class:`Truth`) the label images written are also
        kept in memory, up to :data:`KEEP_LABEL_BYTES`, so scoring need not read them back."""
        self.out = Path(out_dir)
        self.cfg = config
        self.name = name
        prepare_out_dir(self.out)
        (self.out / "interpretation.json").unlink(missing_ok=True)  # present only when complete
        self._track = _Track()
        self._written: set[Path] = set()  # label files of this run, relative to out
        self._keep_labels = keep_labels
        self._kept: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # stem -> (plane, scene)
        self._kept_bytes = 0
        self.pictures = Pictures(self.out, config, video, video_fps)

    @property
    def frames(self) -> int:
        """Frames added so far."""
        return len(self._track.stems)

    def add(self, result: FrameResult) -> None:
        """Record one frame: its pose, timings and counters; its label images if it has them."""
        t = self._track
        t.stems.append(result.stem)
        t.stamps.append(result.timestamp)
        t.poses.append(result.world_from_camera)
        for k, v in result.timings.items():
            t.timings.setdefault(k, []).append(v)
        t.poor += result.pose.quality != PoseQuality.GOOD
        t.predicted += result.pose.predicted
        t.fallbacks += not result.ground.measured
        t.noisy += result.noisy
        if result.repeated:
            t.repeated.append(result.stem)
        if result.new_view:
            t.new_views.append(result.stem)
        if result.plane_labels is not None and result.scene_labels is not None:
            for kind, image in (("plane", result.plane_labels), ("scene", result.scene_labels)):
                rel = Path("labels") / kind / f"{result.stem}.png"
                write_label_png(self.out / rel, image)
                self._written.add(rel)
            self._keep(result.stem, result.plane_labels, result.scene_labels)
        self.pictures.add(result)  # overlays/STEM.png, the --video frame

    def _keep(self, stem: str, plane: np.ndarray, scene: np.ndarray) -> None:
        """Keep copies of a frame's label images for scoring (``keep_labels``), as the
        files hold them (uint16; any other type is read back instead)."""
        old = self._kept.pop(stem, None)  # the file, written again, is what counts
        if old is not None:
            self._kept_bytes -= old[0].nbytes + old[1].nbytes
        size = plane.nbytes + scene.nbytes
        if (
            self._keep_labels
            and plane.dtype == np.uint16
            and scene.dtype == np.uint16
            and self._kept_bytes + size <= KEEP_LABEL_BYTES
        ):
            self._kept[stem] = (plane.copy(), scene.copy())
            self._kept_bytes += size

    def close(
        self, final: Interpretation, skipped: int = 0, truth: Truth | None = None
    ) -> Recording:
        """Write the end-of-run files, ``interpretation.json`` last; ``skipped`` is the number
        of unreadable frames (recorded in interpretation.json)."""
        t = self._track
        write_text_atomic(self.out / "trajectory.txt", format_tum(t.stamps, t.poses))
        write_clutter(self.out, final.clutter)
        clutter_pts = self._draw_map(final)
        path_xy = np.array([p[:2, 3] for p in t.poses]).reshape(-1, 2)
        self.pictures.close(final, clutter_pts, path_xy)  # video, occupancy.pgm/yaml/png
        metrics = None if truth is None else self._score(final, truth)
        doc = interpretation_dict(
            final.frames,
            final.model,
            final.ground,
            final.clutter,
            final.hypotheses,
            final.posterior,
            extra={
                "trajectory": "trajectory.txt",
                "label_every": self.cfg.output.label_every,
                "skipped_frames": skipped,
                "use_clutter": self.cfg.likelihood.use_clutter,
            },
            ceiling=final.ceiling,
        )
        written = self._written | self.pictures.written
        written |= {Path("clutter") / f"{r.id}.ply" for r in final.clutter}
        if metrics is not None:
            written.add(Path("metrics.json"))
        remove_stale_outputs(self.out, written)
        write_interpretation(self.out / "interpretation.json", doc)
        return Recording(
            self.out,
            len(t.stems),
            t.timings,
            t.poor,
            t.predicted,
            t.fallbacks,
            len(clutter_pts),
            metrics,
            t.noisy,
            list(t.repeated),
            list(t.new_views),
        )

    def _draw_map(self, final: Interpretation) -> np.ndarray:
        """map.png (paper Fig. 8); returns the clutter points drawn."""
        from psmscene.mapplot import draw_map

        clutter = final.clutter
        clutter_pts = np.concatenate([r.points for r in clutter]) if clutter else np.zeros((0, 3))
        path_xy = [p[:2, 3].copy() for p in self._track.poses]
        draw_map(
            self.out / "map.png",
            final.model,
            np.array(path_xy) if path_xy else np.zeros((0, 2)),
            clutter_pts,
            title=f"{self.name}: {len(final.model.walls)} walls, {len(clutter)} clutter regions",
        )
        return clutter_pts

    def _score(self, final: Interpretation, truth: Truth) -> Metrics:
        """metrics.json against the ground truth (CONTRACT.md section 3)."""
        from psmscene.evaluation import score_sequence, write_metrics

        metrics = score_sequence(
            list(truth.stems),
            truth.gt_dir,
            self.out,
            self.cfg.output.label_every,
            truth.groundtruth,
            model_walls=final.model.walls,  # interpretation.json is written last
            predicted=self._kept,
        )
        write_metrics(self.out / "metrics.json", metrics)
        return metrics

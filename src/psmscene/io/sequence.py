"""RGB-D sequences in the TUM layout (CONTRACT.md section 1): open, validate, read frames.

:func:`open_sequence` pairs ``rgb.txt`` with ``depth.txt`` by the TUM associate rule
(nearest timestamp within 0.02 s, one-to-one) and returns an :class:`RGBDSequence` that
decodes :class:`~psmscene.frames.Frame` values lazily, one at a time.

Validation policy (every problem is an :class:`~psmscene.errors.InputError`: one line that
names the file and the problem):

* ``open_sequence`` checks up front: the folder exists; ``rgb.txt`` and ``depth.txt`` exist,
  parse and list at least one frame; **every listed file exists** (one that exists but
  cannot be opened, a symlink loop or no permission, is left to the reader); the camera
  (camera.json, or the ``camera`` argument) is valid; at least one colour frame pairs with
  a depth frame;
  and it **decodes the first frame**, so a truncated or corrupt first image, a depth image
  that is not 16-bit single-channel, colour and depth of different sizes, or images whose
  size differs from the camera's are errors at open time.
* Unpaired colour or depth frames are skipped and counted (:attr:`RGBDSequence.unpaired`),
  with one warning on the ``psmscene.io.sequence`` logger (the CLI prints it as one line).
* :meth:`RGBDSequence.read` raises the InputError of a bad frame. Iterating
  (:meth:`RGBDSequence.frames`, ``for frame in seq``) instead skips an unreadable later
  frame with a warning and counts it (:attr:`RGBDSequence.skipped`, the reasons in
  :attr:`RGBDSequence.skip_reasons`); but if no frame at all could be read, the
  iteration ends with an InputError.

Conversions (frames.py conventions):

* ``Frame.depth`` is float32 metres, ``raw / depth_scale``; **0.0 means no reading**. A
  16-bit PNG holds neither NaN nor negative values, so raw 0 is the only "no reading". The
  reader keeps every reading: ``grid.max_depth`` is applied by the method
  (:meth:`psmscene.perceive.Perception.limit_depth`).
* ``Frame.rgb`` is uint8 (H, W, 3) in RGB order: converted from OpenCV's BGR by the
  decoder; grayscale images become 3 equal channels, alpha is dropped, 16-bit colour is
  reduced to 8 bits.
* ``Frame.luma`` of a JPEG colour image is the file's own luminance (Y) channel, decoded
  without the colour; ``Frame.grey`` (what the tracker and the colour / depth sync see) is
  it. ``read(i, colour=False)`` skips the colour itself (``Frame.rgb`` is
  :data:`NO_COLOUR`): about a third of the decoding time of a 640x480 JPEG; ``psmscene
  run`` decodes colour only for the frames it shows (issue 13). A PNG's colour is always
  decoded and its grey converted from it.

Images are read with ``np.fromfile`` + ``cv2.imdecode`` (robust to non-ASCII paths). While
decoding, the C-level stderr is silenced: libpng and libjpeg print their own messages on
corrupt files, and the user must see one line, ours.
"""

from __future__ import annotations

import logging
import os
import stat
import sys
import threading
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from psmscene.errors import InputError
from psmscene.frames import CameraIntrinsics, Frame
from psmscene.io.camera_file import resolve_camera
from psmscene.io.png import decode_png
from psmscene.io.tum_lists import ASSOCIATION_MAX_DIFF, ListEntry, associate, read_tum_list, stem_of

log = logging.getLogger(__name__)

RGB_LIST = "rgb.txt"
DEPTH_LIST = "depth.txt"
GROUNDTRUTH = "groundtruth.txt"
GT_DIR = "gt"

_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
_PNG_END = b"IEND\xaeB`\x82"  # the IEND chunk type and its CRC: the last 8 bytes of a PNG
_JPEG_MAGIC = b"\xff\xd8\xff"
_JPEG_END = b"\xff\xd9"
_IMREAD_RGB = getattr(cv2, "IMREAD_COLOR_RGB", None)  # OpenCV >= 4.10


@dataclass(frozen=True, slots=True)
class FramePair:
    """One associated colour + depth pair, by its 0-based position after association."""

    index: int
    stem: str  # colour file name without folder and suffix
    rgb_timestamp: float  # seconds
    rgb_path: Path
    depth_timestamp: float  # seconds
    depth_path: Path


@dataclass(frozen=True, slots=True)
class Unpaired:
    """Listed frames without a partner within the association tolerance (skipped)."""

    rgb: int
    depth: int
    rgb_stamps: tuple[float, ...] = ()  # colour timestamps without a depth partner, in order
    depth_stamps: tuple[float, ...] = ()  # depth timestamps without a colour partner, in order

    @property
    def total(self) -> int:
        return self.rgb + self.depth


# ---------------------------------------------------------------------------- decoding


class _QuietStderr:
    """Reference-counted redirection of file descriptor 2 to /dev/null (thread-safe)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._users = 0
        self._saved: int | None = None

    @contextmanager
    def __call__(self) -> Iterator[None]:
        self._enter()
        try:
            yield
        finally:
            self._exit()

    def _enter(self) -> None:
        with self._lock:
            self._users += 1
            if self._users > 1:
                return
            try:
                sys.stderr.flush()
                saved = os.dup(2)
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, 2)
                os.close(devnull)
                self._saved = saved
            except (OSError, AttributeError, ValueError):
                self._saved = None  # no usable fd 2: nothing to silence

    def _exit(self) -> None:
        with self._lock:
            self._users -= 1
            if self._users > 0 or self._saved is None:
                return
            os.dup2(self._saved, 2)
            os.close(self._saved)
            self._saved = None


_quiet_stderr = _QuietStderr()


def read_image_bytes(path: Path) -> np.ndarray:
    """The bytes of an image file as a uint8 array; a missing or empty file is an InputError."""
    try:
        data = np.fromfile(path, dtype=np.uint8)
    except FileNotFoundError:
        raise InputError(path, "no such file") from None
    except IsADirectoryError:
        raise InputError(path, "is a folder, not an image") from None
    except OSError as exc:
        raise InputError(path, f"cannot read: {exc.strerror or exc}") from None
    if data.size == 0:
        raise InputError(path, "empty file")
    return data


def _undecodable(path: Path, data: np.ndarray) -> InputError:
    """The InputError for image bytes OpenCV could not decode: say why as well as we can."""
    head = data[:8].tobytes()
    if head.startswith(_PNG_MAGIC):
        if data[-8:].tobytes() != _PNG_END:
            return InputError(path, "truncated PNG (the file ends before its IEND chunk)")
        return InputError(path, "corrupt PNG (cannot be decoded)")
    if head.startswith(_JPEG_MAGIC):
        if not data.tobytes().rstrip(b"\x00").endswith(_JPEG_END):
            return InputError(path, "truncated JPEG (the file ends before its EOI marker)")
        return InputError(path, "corrupt JPEG (cannot be decoded)")
    return InputError(path, "corrupt image: not a PNG or JPEG file (cannot be decoded)")


def decode_color(data: np.ndarray, path: Path, quiet: bool = True) -> np.ndarray:
    """Encoded colour image bytes -> (H, W, 3) uint8 RGB; failure is an InputError."""
    with _quiet_stderr() if quiet else _nullcontext():
        if _IMREAD_RGB is not None:
            img = cv2.imdecode(data, _IMREAD_RGB)
        else:  # pragma: no cover - old OpenCV
            img = cv2.imdecode(data, cv2.IMREAD_COLOR)
            if img is not None:
                img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    if img is None:
        raise _undecodable(path, data)
    return img


#: ``Frame.rgb`` of a frame read without its colour (only the luminance was decoded)
NO_COLOUR = np.zeros((0, 0, 3), dtype=np.uint8)
NO_COLOUR.setflags(write=False)


def is_jpeg(data: np.ndarray) -> bool:
    """The bytes start as a JPEG does."""
    return data[:3].tobytes() == _JPEG_MAGIC


def decode_luma(data: np.ndarray, path: Path, quiet: bool = True) -> np.ndarray:
    """Encoded JPEG bytes -> (H, W) uint8 luminance: the file's own Y channel, decoded
    without its colour (no chroma upsampling, no colour conversion: about a third of the
    time of :func:`decode_color` at 640x480); failure is an InputError."""
    with _quiet_stderr() if quiet else _nullcontext():
        img = cv2.imdecode(data, cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise _undecodable(path, data)
    return img


def decode_depth_raw(data: np.ndarray, path: Path, quiet: bool = True) -> np.ndarray:
    """Encoded depth PNG bytes -> (H, W) uint16 raw units; anything else is an InputError.
    A well-formed 16-bit grey PNG is read by :func:`psmscene.io.png.decode_grey16` (the same
    pixels, in about half the time); everything else by OpenCV
    (:func:`~psmscene.io.png.decode_png`)."""
    with _quiet_stderr() if quiet else _nullcontext():
        raw = decode_png(data)
    if raw is None:
        raise _undecodable(path, data)
    if raw.dtype != np.uint16 or raw.ndim != 2:
        bits = {np.dtype(np.uint8): "8-bit", np.dtype(np.uint16): "16-bit"}.get(
            raw.dtype, str(raw.dtype)
        )
        channels = 1 if raw.ndim == 2 else raw.shape[2]
        raise InputError(
            path,
            f"depth must be a 16-bit single-channel PNG, got {bits} with {channels} channel(s)",
        )
    return raw


def depth_to_metres(raw: np.ndarray, depth_scale: float) -> np.ndarray:
    """Raw depth units -> float32 metres; raw 0 stays 0.0 (no reading)."""
    return np.multiply(raw, np.float32(1.0 / depth_scale), dtype=np.float32)


def _always(_: int) -> bool:
    return True


@contextmanager
def _nullcontext() -> Iterator[None]:
    yield


def _size(img: np.ndarray) -> str:
    return f"{img.shape[1]}x{img.shape[0]}"


# ---------------------------------------------------------------------------- sequence


class PairedFrames:
    """What every paired colour/depth source shares (RGBDSequence, the bag reader): its
    length, the pairs' timestamps, duration and rate, and the frames it skipped. Needs
    ``path``, ``camera``, ``pairs`` (with ``rgb_timestamp``) and ``_skipped``."""

    path: Path
    camera: CameraIntrinsics
    pairs: Sequence[Any]
    _skipped: set[int]

    def __len__(self) -> int:
        return len(self.pairs)

    def __repr__(self) -> str:
        c = self.camera
        return f"{type(self).__name__}('{self.path}', {len(self)} frames, {c.width}x{c.height})"

    @property
    def timestamps(self) -> np.ndarray:
        """(N,) float64 colour timestamps of the pairs, seconds."""
        return np.array([p.rgb_timestamp for p in self.pairs], dtype=np.float64)

    @property
    def duration(self) -> float:
        """Seconds from the first to the last pair's colour timestamp (0.0 for one frame)."""
        return self.pairs[-1].rgb_timestamp - self.pairs[0].rgb_timestamp if self.pairs else 0.0

    @property
    def rate(self) -> float | None:
        """Median frame rate, Hz (1 / median gap between pairs); None below two frames."""
        if len(self.pairs) < 2:
            return None
        gap = float(np.median(np.diff(self.timestamps)))
        return 1.0 / gap if gap > 0 else None

    @property
    def skipped(self) -> int:
        """Number of distinct frames skipped as unreadable while iterating."""
        return len(self._skipped)

    @property
    def skipped_indices(self) -> tuple[int, ...]:
        return tuple(sorted(self._skipped))


class RGBDSequence(PairedFrames):
    """An opened, validated TUM-layout sequence; frames are decoded on demand.

    Build it with :func:`open_sequence`. ``len(seq)`` is the number of associated pairs;
    ``seq.read(i)`` decodes pair i; ``for frame in seq`` decodes them in order, skipping
    (and counting in :attr:`skipped`) frames that cannot be read.
    """

    def __init__(
        self,
        path: Path,
        camera: CameraIntrinsics,
        camera_source: str,
        pairs: list[FramePair],
        unpaired: Unpaired,
    ) -> None:
        self.path = path
        self.camera = camera
        self.camera_source = camera_source  # "camera.json", "preset fr1", "argument" or a path
        self.pairs = pairs
        self.unpaired = unpaired
        self._skipped: set[int] = set()
        self._skip_reasons: dict[int, str] = {}

    # -- metadata (timestamps, duration, rate: PairedFrames)

    @property
    def groundtruth(self) -> Path | None:
        """``groundtruth.txt`` if present (scoring and tests only; the pipeline never reads it)."""
        p = self.path / GROUNDTRUTH
        return p if p.is_file() else None

    @property
    def gt_dir(self) -> Path | None:
        """``gt/`` if present (CONTRACT.md section 3; scoring only)."""
        p = self.path / GT_DIR
        return p if p.is_dir() else None

    @property
    def skip_reasons(self) -> dict[int, str]:
        """Pair index -> why that frame was skipped (the InputError's one line)."""
        return dict(sorted(self._skip_reasons.items()))

    # -- reading

    def _pair(self, i: int) -> FramePair:
        if not -len(self.pairs) <= i < len(self.pairs):
            raise IndexError(f"frame {i} out of range for a sequence of {len(self.pairs)}")
        return self.pairs[i]

    def _color(
        self, pair: FramePair, quiet: bool = True, colour: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """(rgb, luma) of the pair's colour file. A JPEG's luminance is always its own Y
        channel (``Frame.luma``), whether or not the colour is decoded too, so the grey
        image the method sees does not depend on ``colour``; without ``colour`` a JPEG's
        rgb is :data:`NO_COLOUR`. Other formats decode in colour."""
        data = read_image_bytes(pair.rgb_path)
        luma = decode_luma(data, pair.rgb_path, quiet) if is_jpeg(data) else None
        if colour or luma is None:
            rgb = decode_color(data, pair.rgb_path, quiet)
            if luma is not None and luma.shape != rgb.shape[:2]:  # pragma: no cover - libjpeg
                raise InputError(pair.rgb_path, "corrupt JPEG (grey and colour sizes differ)")
        else:
            rgb = NO_COLOUR
        img = rgb if luma is None else luma
        c = self.camera
        if img.shape[0] != c.height or img.shape[1] != c.width:
            raise InputError(
                pair.rgb_path,
                f"image is {_size(img)} but the camera ({self.camera_source}) is "
                f"{c.width}x{c.height}",
            )
        return rgb, luma

    def _depth_raw(self, pair: FramePair, quiet: bool = True) -> np.ndarray:
        return decode_depth_raw(read_image_bytes(pair.depth_path), pair.depth_path, quiet)

    def read_depth(self, i: int) -> np.ndarray:
        """Depth of pair i only, float32 metres (0.0 = no reading); InputError if unreadable."""
        pair = self._pair(i)
        raw = self._depth_raw(pair)
        c = self.camera
        if raw.shape != (c.height, c.width):
            raise InputError(
                pair.depth_path,
                f"depth image is {_size(raw)} but the camera ({self.camera_source}) is "
                f"{c.width}x{c.height}",
            )
        return depth_to_metres(raw, c.depth_scale)

    def read(self, i: int, *, quiet: bool = True, colour: bool = True) -> Frame:
        """Decode pair i into a Frame; an unreadable or inconsistent image is an InputError.
        ``colour=False``: a JPEG's colour is not decoded (``Frame.rgb`` is
        :data:`NO_COLOUR`; ``Frame.grey`` is the same either way)."""
        pair = self._pair(i)
        rgb, luma = self._color(pair, quiet, colour)
        raw = self._depth_raw(pair, quiet)
        img = rgb if luma is None else luma
        if raw.shape != img.shape[:2]:
            raise InputError(
                pair.depth_path,
                f"depth image is {_size(raw)} but its colour image "
                f"{pair.rgb_path.name} is {_size(img)}",
            )
        return Frame(
            index=pair.index,
            stem=pair.stem,
            timestamp=pair.rgb_timestamp,
            rgb=rgb,
            depth=depth_to_metres(raw, self.camera.depth_scale),
            camera=self.camera,
            luma=luma,
        )

    def frames(
        self,
        indices: Iterable[int] | None = None,
        prefetch: int = 0,
        colour: Callable[[int], bool] | None = None,
    ) -> Iterator[Frame]:
        """Yield the Frames of ``indices`` (default: all, in order), decoding lazily.

        An unreadable frame is skipped with a warning and counted in :attr:`skipped`; if
        none of the requested frames could be read, an InputError ends the iteration.
        ``prefetch > 0`` decodes up to that many frames ahead on one background thread
        (OpenCV releases the GIL), overlapping decoding with the caller's work; decoder
        messages on corrupt files are then not silenced. ``colour(index)`` (default:
        always) says which frames need their colour decoded (:meth:`read`).
        """
        order = list(range(len(self.pairs))) if indices is None else [int(i) for i in indices]
        want = colour if colour is not None else _always
        read_any = False
        if prefetch <= 0:
            for i in order:
                try:
                    frame = self.read(i, colour=want(i))
                except InputError as exc:
                    self._skip(i, exc)
                    continue
                read_any = True
                yield frame
        else:
            with ThreadPoolExecutor(max_workers=1, thread_name_prefix="psmscene-read") as pool:
                pending: deque[tuple[int, Future[Frame]]] = deque()
                todo = iter(order)

                def submit_next() -> None:
                    for j in todo:
                        pending.append((j, pool.submit(self.read, j, quiet=False, colour=want(j))))
                        return

                try:
                    for _ in range(prefetch):
                        submit_next()
                    while pending:
                        i, future = pending.popleft()
                        submit_next()
                        try:
                            frame = future.result()
                        except InputError as exc:
                            self._skip(i, exc)
                            continue
                        read_any = True
                        yield frame
                finally:
                    for _, future in pending:
                        future.cancel()
        if order and not read_any:
            raise InputError(self.path, f"none of the {len(order)} frames could be read")

    def __iter__(self) -> Iterator[Frame]:
        return self.frames()

    def _skip(self, i: int, exc: InputError) -> None:
        self._skipped.add(i)
        self._skip_reasons[i] = str(exc)
        log.warning("%s (frame %d skipped)", exc, i)


# ---------------------------------------------------------------------------- opening


def _check_listed_files(folder: Path, list_name: str, entries: list[ListEntry]) -> None:
    """Every listed file must exist and not be a folder. A file that exists but cannot be
    examined (a symlink loop, no permission) is left to the reader, which skips it."""
    for e in entries:
        p = folder / e.path
        try:
            st = p.stat()
        except FileNotFoundError:
            raise InputError(p, f"no such file (listed in {list_name} line {e.line})") from None
        except OSError:
            continue  # exists but cannot be examined: skipped with a warning when read
        if stat.S_ISDIR(st.st_mode):
            raise InputError(p, f"is a folder, not an image (listed in {list_name} line {e.line})")


def open_sequence(
    path: str | Path,
    camera: str | CameraIntrinsics | None = None,
    *,
    max_time_diff: float = ASSOCIATION_MAX_DIFF,
) -> RGBDSequence:
    """Open and validate a TUM-layout RGB-D folder (CONTRACT.md section 1).

    ``camera``: None reads ``camera.json``; "fr1", "fr2" or "fr3" uses the published TUM
    intrinsics; a CameraIntrinsics or the path of a camera.json file overrides the folder's.
    Raises InputError on every problem listed in the module docstring.
    """
    folder = Path(path)
    if not folder.exists():
        raise InputError(folder, "no such folder")
    if not folder.is_dir():
        raise InputError(folder, "not a folder (expected a TUM-layout sequence folder)")
    rgb_entries = read_tum_list(folder / RGB_LIST)
    depth_entries = read_tum_list(folder / DEPTH_LIST)
    for name, entries in ((RGB_LIST, rgb_entries), (DEPTH_LIST, depth_entries)):
        if not entries:
            raise InputError(folder / name, "lists no frames (empty sequence)")
    intrinsics, source = resolve_camera(folder, camera)
    _check_listed_files(folder, RGB_LIST, rgb_entries)
    _check_listed_files(folder, DEPTH_LIST, depth_entries)

    matched = associate(rgb_entries, depth_entries, max_time_diff)
    if not matched:
        raise InputError(
            folder,
            f"empty sequence: none of the {len(rgb_entries)} colour frames has a depth frame "
            f"within {max_time_diff} s",
        )
    pairs = [
        FramePair(
            index=k,
            stem=stem_of(c.path),
            rgb_timestamp=c.timestamp,
            rgb_path=folder / c.path,
            depth_timestamp=d.timestamp,
            depth_path=folder / d.path,
        )
        for k, (c, d) in enumerate(matched)
    ]
    paired_rgb = {id(c) for c, _ in matched}
    paired_depth = {id(d) for _, d in matched}
    unpaired = Unpaired(
        len(rgb_entries) - len(pairs),
        len(depth_entries) - len(pairs),
        tuple(e.timestamp for e in rgb_entries if id(e) not in paired_rgb),
        tuple(e.timestamp for e in depth_entries if id(e) not in paired_depth),
    )
    if unpaired.total:
        log.warning(
            "%s: %d colour and %d depth frames have no partner within %g s; skipped",
            folder,
            unpaired.rgb,
            unpaired.depth,
            max_time_diff,
        )
    seq = RGBDSequence(folder, intrinsics, source, pairs, unpaired)
    seq.read(0)  # a broken first frame is an error, not a skipped frame
    return seq

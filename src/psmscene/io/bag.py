"""RGB-D frames from ROS bags: ROS 1 ``.bag``, ROS 2 bag folders and ``.mcap`` files.

Read with ``rosbags`` (optional extra ``ros``; pure Python, no ROS installation), which
reads the message definitions the bag carries. :func:`open_bag` indexes the colour and
depth topics once (header stamps only), pairs colour with depth by nearest stamp within
0.02 s (the TUM rule, :func:`psmscene.io.tum_lists.associate`) and returns a
:class:`BagSequence` that behaves like :class:`~psmscene.io.sequence.RGBDSequence`: ``len``,
``read(i)``, ``read_depth(i)``, ``for frame in seq`` (one pass through the bag), ``camera``,
``rate``, ``duration``, ``skipped``.

* ``sensor_msgs/Image`` colour in ``rgb8``, ``bgr8``, ``rgba8``, ``bgra8`` or ``mono8``;
  depth in ``16UC1`` / ``mono16`` (millimetres, the ROS convention, or the RealSense
  recording's ``Depth Units``) or ``32FC1`` (metres; NaN and non-positive = no reading);
  ``sensor_msgs/CompressedImage`` (JPEG/PNG colour, 16-bit PNG depth including the
  ``compressedDepth`` variant).
* Intrinsics from ``sensor_msgs/CameraInfo`` (its ``K``) unless ``camera`` (``--camera``)
  overrides them.
* Topics are found automatically when not given: the TUM benchmark's bags
  (``/camera/rgb/image_color``, ``/camera/depth/image``), RealSense viewer recordings
  (``/device_0/sensor_*/Color_0/image/data``, ``.../Depth_0/image/data``), and the usual
  ``color|rgb`` / ``depth`` names; several candidates is an error listing them.
* RealSense viewer recordings keep depth in the depth camera's own frame; their
  ``.../info/camera_info`` and ``.../tf/0`` extrinsics (each stream's transform from the
  reference stream, p_stream = R p_ref + t) give a :class:`~psmscene.registration.
  DepthRegistration`, applied to every depth image.

Every problem (a corrupt or truncated bag, a missing topic, an unsupported encoding) is an
:class:`~psmscene.errors.InputError` naming the bag and the problem.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from psmscene.errors import ConfigError, InputError
from psmscene.frames import CameraIntrinsics, Frame
from psmscene.io.camera_file import resolve_camera
from psmscene.io.png import decode_png
from psmscene.io.sequence import PairedFrames, Unpaired, decode_color, decode_luma, is_jpeg
from psmscene.io.tum_lists import ASSOCIATION_MAX_DIFF, ListEntry, associate
from psmscene.registration import DepthRegistration, check_rigid, quaternion_matrix, register_depth

log = logging.getLogger(__name__)

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
TRANSFORM = "geometry_msgs/msg/Transform"
FLOAT32 = "std_msgs/msg/Float32"
IMAGE_TYPES = (IMAGE, COMPRESSED)

COLOR_ENCODINGS = ("rgb8", "bgr8", "rgba8", "bgra8", "mono8")
DEPTH_ENCODINGS = ("16UC1", "mono16", "32FC1")
ROS_DEPTH_UNIT = 0.001  # metres per 16UC1 unit (REP 118)
_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
_REALSENSE = re.compile(r"^/device_(\d+)/sensor_(\d+)/(Color|Depth)_(\d+)/image/data$")


def require_rosbags() -> Any:
    """The ``rosbags.highlevel`` module, or a one-line error naming the extra to install."""
    try:
        import rosbags.highlevel as highlevel
    except ImportError:
        raise ConfigError(
            None, "reading ROS bags needs rosbags: pip install 'psmscene[ros]'"
        ) from None
    return highlevel


def is_bag(path: Path) -> bool:
    """True for a ROS 1 ``.bag``, an ``.mcap`` file or a ROS 2 bag folder."""
    if path.suffix.lower() in (".bag", ".mcap", ".db3"):
        return True
    return path.is_dir() and (path / "metadata.yaml").is_file()


@dataclass(frozen=True, slots=True)
class TopicSummary:
    """One topic of a bag: its type, message count and rate (by record time)."""

    topic: str
    msgtype: str
    count: int
    rate: float | None  # Hz


@dataclass(frozen=True, slots=True)
class BagTopics:
    """The topics a bag sequence reads (None: not present / not needed)."""

    rgb: str
    depth: str
    camera_info: str | None
    depth_info: str | None


@dataclass(frozen=True, slots=True)
class BagPair:
    """One associated colour + depth message pair (record time ns locates each message)."""

    index: int
    stem: str
    rgb_timestamp: float
    depth_timestamp: float
    rgb_time: int
    depth_time: int


@dataclass(slots=True)
class _Msg:
    stamp: float
    stem: str
    time: int


class BagSequence(PairedFrames):
    """An opened ROS bag seen as an RGB-D sequence; frames are decoded on demand."""

    def __init__(
        self,
        path: Path,
        reader: Any,
        topics: BagTopics,
        camera: CameraIntrinsics,
        camera_source: str,
        pairs: list[BagPair],
        unpaired: Unpaired,
        depth_unit: float,
        registration: DepthRegistration | None,
        summary: list[TopicSummary],
    ) -> None:
        self.path = path
        self._reader = reader
        self.topics = topics
        self.camera = camera
        self.camera_source = camera_source
        self.pairs = pairs
        self.unpaired = unpaired
        self.depth_unit = depth_unit
        self.registration = registration
        self.summary = summary
        self._conn = {
            c.topic: c for c in reader.connections if c.topic in (topics.rgb, topics.depth)
        }
        self._skipped: set[int] = set()

    # -- metadata: length, timestamps, duration, rate, skipped (PairedFrames)

    groundtruth = None  # a bag carries no ground truth in CONTRACT.md's sense
    gt_dir = None

    def close(self) -> None:
        self._reader.close()

    # -- reading

    def _raw_at(self, topic: str, time: int) -> tuple[Any, bytes]:
        conn = self._conn[topic]
        try:
            for c, _, raw in self._reader.messages([conn], start=time, stop=time + 1):
                return c, raw
        except Exception as exc:  # rosbags raises several types on a damaged bag
            raise InputError(self.path, f"corrupt bag: {exc}") from None
        raise InputError(self.path, f"topic {topic}: message at {time} ns is missing")

    def _depth(self, conn: Any, raw: bytes) -> np.ndarray:
        msg = _deserialize(self._reader, self.path, raw, conn.msgtype)
        return decode_depth_msg(msg, conn.msgtype, self.depth_unit, self.path, conn.topic)

    def _colour(self, conn: Any, raw: bytes) -> tuple[np.ndarray, np.ndarray | None]:
        """(rgb, luma): a JPEG-compressed colour message also gives its own luminance, as a
        JPEG file of a folder does (``Frame.luma``), so both give the method the same grey."""
        msg = _deserialize(self._reader, self.path, raw, conn.msgtype)
        rgb = decode_color_msg(msg, conn.msgtype, self.path, conn.topic)
        luma = None
        if conn.msgtype == COMPRESSED:
            data = np.asarray(msg.data, dtype=np.uint8)
            if is_jpeg(data):
                luma = decode_luma(data, Path(f"{self.path}:{conn.topic}"))
        return rgb, luma

    def _frame(
        self, pair: BagPair, colour: tuple[np.ndarray, np.ndarray | None], depth: np.ndarray
    ) -> Frame:
        rgb, luma = colour
        c = self.camera
        if rgb.shape[:2] != (c.height, c.width):
            raise InputError(
                self.path,
                f"topic {self.topics.rgb}: image is {rgb.shape[1]}x{rgb.shape[0]} but the camera "
                f"({self.camera_source}) is {c.width}x{c.height}",
            )
        depth = self._registered(depth)
        return Frame(
            index=pair.index,
            stem=pair.stem,
            timestamp=pair.rgb_timestamp,
            rgb=rgb,
            depth=depth,
            camera=c,
            luma=luma,
        )

    def _registered(self, depth: np.ndarray) -> np.ndarray:
        reg = self.registration
        c = self.camera
        if reg is not None:
            if depth.shape != (reg.depth.height, reg.depth.width):
                raise InputError(
                    self.path,
                    f"topic {self.topics.depth}: depth is {depth.shape[1]}x{depth.shape[0]} but "
                    f"its camera_info says {reg.depth.width}x{reg.depth.height}",
                )
            return register_depth(depth, reg)
        if depth.shape != (c.height, c.width):
            raise InputError(
                self.path,
                f"topic {self.topics.depth}: depth is {depth.shape[1]}x{depth.shape[0]} but the "
                f"colour camera is {c.width}x{c.height}, and the bag records no depth-to-colour "
                "extrinsics to register it",
            )
        return depth

    def read(self, i: int) -> Frame:
        """Decode pair i into a Frame; a bad message is an InputError."""
        pair = self.pairs[i]
        c, raw = self._raw_at(self.topics.rgb, pair.rgb_time)
        colour = self._colour(c, raw)
        c, raw = self._raw_at(self.topics.depth, pair.depth_time)
        return self._frame(pair, colour, self._depth(c, raw))

    def read_depth(self, i: int) -> np.ndarray:
        """Depth of pair i only (registered to colour when the bag needs it)."""
        pair = self.pairs[i]
        c, raw = self._raw_at(self.topics.depth, pair.depth_time)
        return self._registered(self._depth(c, raw))

    def frames(
        self,
        indices: Iterable[int] | None = None,
        prefetch: int = 0,
        colour: Callable[[int], bool] | None = None,
    ) -> Iterator[Frame]:
        """Yield the Frames of ``indices`` (default all, in order) in one pass through the bag;
        an unreadable frame is skipped with a warning and counted in :attr:`skipped`. Every
        frame comes with its colour (``colour`` is accepted for the FrameSource protocol)."""
        del prefetch, colour  # one sequential pass; decoding is cheap next to reading the bag
        wanted = list(range(len(self.pairs))) if indices is None else [int(i) for i in indices]
        if indices is not None and wanted != sorted(wanted):
            for i in wanted:
                try:
                    yield self.read(i)
                except InputError as exc:
                    self._skip(i, exc)
            return
        by_msg: dict[tuple[str, int], list[int]] = {}
        for i in wanted:
            p = self.pairs[i]
            by_msg.setdefault((self.topics.rgb, p.rgb_time), []).append(i)
            by_msg.setdefault((self.topics.depth, p.depth_time), []).append(i)
        got: dict[int, dict[str, tuple[Any, bytes]]] = {}
        pos = 0
        read_any = False
        try:
            stream = self._reader.messages(list(self._conn.values()))
            for conn, time, raw in stream:
                part = "d" if conn.topic == self.topics.depth else "c"
                for i in by_msg.get((conn.topic, time), ()):
                    got.setdefault(i, {}).setdefault(part, (conn, raw))
                while pos < len(wanted) and len(got.get(wanted[pos], {})) == 2:
                    i = wanted[pos]
                    parts = got.pop(i)
                    pos += 1
                    try:
                        frame = self._frame(
                            self.pairs[i],
                            self._colour(*parts["c"]),
                            self._depth(*parts["d"]),
                        )
                    except InputError as exc:
                        self._skip(i, exc)
                        continue
                    read_any = True
                    yield frame
        except InputError:
            raise
        except Exception as exc:  # a damaged chunk part-way through the bag
            raise InputError(self.path, f"corrupt bag: {exc}") from None
        if wanted and not read_any:
            raise InputError(self.path, f"none of the {len(wanted)} frames could be read")

    def __iter__(self) -> Iterator[Frame]:
        return self.frames()

    def _skip(self, i: int, exc: InputError) -> None:
        self._skipped.add(i)
        log.warning("%s (frame %d skipped)", exc, i)


# ---------------------------------------------------------------------------- decoding


def _deserialize(reader: Any, path: Path, raw: bytes, msgtype: str) -> Any:
    try:
        return reader.deserialize(raw, msgtype)
    except Exception as exc:
        raise InputError(path, f"cannot decode a {msgtype} message: {exc}") from None


def _image_array(msg: Any, channels: int, dtype: np.dtype, path: Path, topic: str) -> np.ndarray:
    """The pixels of a sensor_msgs/Image as (H, W[, C]) of ``dtype`` (row stride honoured)."""
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    item = np.dtype(dtype).itemsize
    row = w * channels * item
    data = np.asarray(msg.data, dtype=np.uint8)
    if h <= 0 or w <= 0 or step < row or data.size < step * h:
        raise InputError(
            path,
            f"topic {topic}: image data is {data.size} bytes, too short for "
            f"{w}x{h} {msg.encoding} with step {step}",
        )
    rows = data[: step * h].reshape(h, step)[:, :row]
    big = bool(msg.is_bigendian)
    dt = np.dtype(dtype).newbyteorder(">" if big else "<") if item > 1 else np.dtype(dtype)
    arr = np.ascontiguousarray(rows).view(dt).reshape((h, w, channels) if channels > 1 else (h, w))
    return arr.astype(dtype, copy=False) if item > 1 else arr


def decode_color_msg(msg: Any, msgtype: str, path: Path, topic: str) -> np.ndarray:
    """A colour Image / CompressedImage message -> (H, W, 3) uint8 RGB."""
    if msgtype == COMPRESSED:
        data = np.asarray(msg.data, dtype=np.uint8)
        return decode_color(data, Path(f"{path}:{topic}"))
    enc = str(msg.encoding)
    if enc not in COLOR_ENCODINGS:
        raise InputError(
            path,
            f"topic {topic}: unsupported colour encoding {enc!r} "
            f"(supported: {', '.join(COLOR_ENCODINGS)})",
        )
    if enc == "mono8":
        gray = _image_array(msg, 1, np.dtype(np.uint8), path, topic)
        return np.repeat(gray[:, :, None], 3, axis=2)
    img = _image_array(msg, 4 if enc.endswith("a8") else 3, np.dtype(np.uint8), path, topic)
    if enc.startswith("bgr"):
        img = img[:, :, 2::-1]
    elif enc == "rgba8":
        img = img[:, :, :3]
    return np.ascontiguousarray(img)


def decode_depth_msg(msg: Any, msgtype: str, unit: float, path: Path, topic: str) -> np.ndarray:
    """A depth Image / CompressedImage message -> (H, W) float32 metres, 0 = no reading."""
    if msgtype == COMPRESSED:
        data = np.asarray(msg.data, dtype=np.uint8).tobytes()
        start = data.find(_PNG_MAGIC)  # compressedDepth prepends a 12-byte header
        if start < 0:
            raise InputError(
                path, f"topic {topic}: compressed depth must be a 16-bit PNG ({msg.format!r})"
            )
        raw = decode_png(np.frombuffer(data, np.uint8)[start:])
        if raw is None or raw.dtype != np.uint16 or raw.ndim != 2:
            raise InputError(path, f"topic {topic}: compressed depth is not a 16-bit PNG")
        return np.multiply(raw, np.float32(unit), dtype=np.float32)
    enc = str(msg.encoding)
    if enc in ("16UC1", "mono16"):
        raw = _image_array(msg, 1, np.dtype(np.uint16), path, topic)
        return np.multiply(raw, np.float32(unit), dtype=np.float32)
    if enc == "32FC1":
        depth = _image_array(msg, 1, np.dtype(np.float32), path, topic).copy()
        depth[~(np.isfinite(depth) & (depth > 0))] = 0.0
        return depth
    raise InputError(
        path,
        f"topic {topic}: unsupported depth encoding {enc!r} "
        f"(supported: {', '.join(DEPTH_ENCODINGS)})",
    )


def _stamp(sec: int, nsec: int) -> tuple[float, str]:
    """A stamp in seconds and as the TUM-style stem "sec.usec" (the float parses the same
    decimal digits a TUM list holds, so both give the same value)."""
    return float(f"{sec}.{nsec:09d}"), f"{sec}.{nsec // 1000:06d}"


def _header_stamp(msg: Any) -> tuple[int, int]:
    stamp = getattr(getattr(msg, "header", None), "stamp", None)
    return (int(stamp.sec), int(stamp.nanosec)) if stamp is not None else (0, 0)


# ---------------------------------------------------------------------------- opening


def _candidates(types: dict[str, str], kinds: tuple[str, ...]) -> list[str]:
    return sorted(t for t, ty in types.items() if ty in kinds)


def find_topics(
    types: dict[str, str],
    path: Path,
    rgb: str | None = None,
    depth: str | None = None,
    camera_info: str | None = None,
) -> BagTopics:
    """The colour, depth and camera_info topics: those given, else found by their names."""
    images = _candidates(types, IMAGE_TYPES)
    infos = _candidates(types, (CAMERA_INFO,))
    for name, topic in (("--rgb-topic", rgb), ("--depth-topic", depth)):
        if topic is not None and topic not in types:
            raise InputError(
                path, f"no topic {topic} ({name}); image topics: {', '.join(images) or 'none'}"
            )
        if topic is not None and types[topic] not in IMAGE_TYPES:
            raise InputError(path, f"topic {topic} ({name}) is a {types[topic]}, not an image")
    if camera_info is not None:
        if camera_info not in types:
            raise InputError(
                path,
                f"no topic {camera_info} (--camera-info-topic); "
                f"camera_info topics: {', '.join(infos) or 'none'}",
            )
        if types[camera_info] != CAMERA_INFO:
            raise InputError(path, f"topic {camera_info} is a {types[camera_info]}, not CameraInfo")
    if depth is None:
        depth = _pick(path, "depth", [t for t in images if "depth" in t.lower()], "--depth-topic")
    if rgb is None:
        colour = [
            t
            for t in images
            if t != depth
            and "depth" not in t.lower()
            and any(k in t.lower() for k in ("rgb", "color", "colour", "image_color"))
        ]
        rgb = _pick(path, "colour", colour, "--rgb-topic")
    return BagTopics(
        rgb=rgb,
        depth=depth,
        camera_info=camera_info or _info_for(rgb, infos),
        depth_info=_info_for(depth, infos),
    )


def _pick(path: Path, what: str, found: list[str], option: str) -> str:
    if len(found) > 1:
        # prefer registered/aligned depth and uncompressed images
        for better in (
            lambda t: "aligned" in t or "registered" in t,
            lambda t: not t.endswith("compressed") and not t.endswith("compressedDepth"),
        ):
            narrowed = [t for t in found if better(t)]
            if narrowed:
                found = narrowed
            if len(found) == 1:
                break
    if not found:
        raise InputError(path, f"no {what} image topic found; give it with {option}")
    if len(found) > 1:
        raise InputError(
            path, f"several {what} image topics ({', '.join(found)}); choose one with {option}"
        )
    return found[0]


def _info_for(image_topic: str, infos: list[str]) -> str | None:
    """The CameraInfo topic that belongs to an image topic (longest common namespace)."""
    m = _REALSENSE.match(image_topic)
    if m is not None:
        exact = image_topic.removesuffix("/image/data") + "/info/camera_info"
        return exact if exact in infos else None
    best, best_len = None, 0
    parts = image_topic.split("/")
    for info in infos:
        ip = info.split("/")
        n = 0
        while n < min(len(parts), len(ip)) - 1 and parts[n] == ip[n]:
            n += 1
        if n > best_len:
            best, best_len = info, n
    return best if best_len >= 2 else None  # share at least one namespace level


def _camera_from_info(msg: Any, depth_scale: float) -> CameraIntrinsics:
    k = np.asarray(getattr(msg, "K", None) if hasattr(msg, "K") else msg.k, dtype=np.float64)
    return CameraIntrinsics(
        width=int(msg.width),
        height=int(msg.height),
        fx=float(k[0]),
        fy=float(k[4]),
        cx=float(k[2]),
        cy=float(k[5]),
        depth_scale=depth_scale,
    )


def _first(reader: Any, path: Path, topic: str | None) -> Any | None:
    if topic is None:
        return None
    conns = [c for c in reader.connections if c.topic == topic]
    for conn, _, raw in reader.messages(conns):
        return _deserialize(reader, path, raw, conn.msgtype)
    return None


def _transform(msg: Any) -> np.ndarray:
    m = np.eye(4)
    r = msg.rotation
    m[:3, :3] = quaternion_matrix(float(r.x), float(r.y), float(r.z), float(r.w))
    t = msg.translation
    m[:3, 3] = [float(t.x), float(t.y), float(t.z)]
    return m


def _realsense_registration(
    reader: Any, path: Path, types: dict[str, str], topics: BagTopics, color: CameraIntrinsics
) -> tuple[DepthRegistration | None, float | None]:
    """Depth intrinsics + extrinsics (and the depth unit) of a RealSense viewer recording."""
    md = _REALSENSE.match(topics.depth)
    mc = _REALSENSE.match(topics.rgb)
    if md is None:
        return None, None
    unit = None
    units_topic = f"/device_{md.group(1)}/sensor_{md.group(2)}/option/Depth Units/value"
    if units_topic in types:
        msg = _first(reader, path, units_topic)
        if msg is not None and float(msg.data) > 0:
            unit = float(msg.data)
    if mc is None:
        return None, unit
    tf_c = topics.rgb.removesuffix("/image/data") + "/tf/0"
    tf_d = topics.depth.removesuffix("/image/data") + "/tf/0"
    if tf_c not in types or topics.depth_info is None:
        return None, unit
    ref_to_c = _transform(_first(reader, path, tf_c))
    ref_to_d = _transform(_first(reader, path, tf_d)) if tf_d in types else np.eye(4)
    color_from_depth = ref_to_c @ np.linalg.inv(ref_to_d)
    problem = check_rigid(color_from_depth)
    if problem is not None:
        raise InputError(path, f"depth-to-colour extrinsics ({tf_c}) {problem}")
    depth_cam = _camera_from_info(_first(reader, path, topics.depth_info), color.depth_scale)
    reg = DepthRegistration(depth_cam, color, color_from_depth)
    return (None if reg.is_identity else reg), unit


def _open_reader(path: Path) -> Any:
    highlevel = require_rosbags()
    if not path.exists():
        raise InputError(path, "no such bag")
    target = path.parent if path.suffix.lower() == ".db3" else path
    try:
        reader = highlevel.AnyReader([target])
        reader.open()
    except Exception as exc:  # AnyReaderError, ReaderError, struct errors on damaged files
        detail = str(exc).strip() or type(exc).__name__
        raise InputError(path, f"corrupt or truncated bag (cannot be opened: {detail})") from None
    return reader


def topic_summary(reader: Any) -> list[TopicSummary]:
    """Every topic with its type, count and rate (record times; reads the whole bag)."""
    times: dict[str, list[int]] = {}
    for conn, t, _ in reader.messages():
        times.setdefault(conn.topic, []).append(t)
    out = []
    for topic, info in reader.topics.items():
        ts = times.get(topic, [])
        span = (max(ts) - min(ts)) * 1e-9 if len(ts) > 1 else 0.0
        rate = (len(ts) - 1) / span if span > 0 else None
        out.append(TopicSummary(topic, info.msgtype, len(ts), rate))
    return out


def open_bag(
    path: str | Path,
    camera: str | CameraIntrinsics | None = None,
    *,
    rgb_topic: str | None = None,
    depth_topic: str | None = None,
    camera_info_topic: str | None = None,
    max_time_diff: float = ASSOCIATION_MAX_DIFF,
    summarise: bool = False,
) -> BagSequence:
    """Open a ROS 1/2 bag or MCAP file as an RGB-D sequence (see the module docstring)."""
    p = Path(path)
    reader = _open_reader(p)
    try:
        return _index(
            p, reader, camera, rgb_topic, depth_topic, camera_info_topic, max_time_diff, summarise
        )
    except BaseException:
        reader.close()
        raise


def _index(
    p: Path,
    reader: Any,
    camera: str | CameraIntrinsics | None,
    rgb_topic: str | None,
    depth_topic: str | None,
    camera_info_topic: str | None,
    max_time_diff: float,
    summarise: bool,
) -> BagSequence:
    types = {c.topic: c.msgtype for c in reader.connections}
    topics = find_topics(types, p, rgb_topic, depth_topic, camera_info_topic)
    try:
        summary = topic_summary(reader) if summarise else []
        info = _first(reader, p, topics.camera_info)
        rgb_msgs, depth_msgs = _index_messages(reader, p, topics)
    except InputError:
        raise
    except Exception as exc:
        raise InputError(p, f"corrupt or truncated bag: {exc}") from None
    for topic, msgs in ((topics.rgb, rgb_msgs), (topics.depth, depth_msgs)):
        if not msgs:
            raise InputError(p, f"topic {topic} has no messages (empty sequence)")
    if camera is not None:
        intrinsics, source = resolve_camera(p.parent, camera)
    elif info is not None:
        intrinsics, source = _camera_from_info(info, 1.0 / ROS_DEPTH_UNIT), topics.camera_info
    else:
        raise InputError(
            p,
            f"no CameraInfo for {topics.rgb}: give --camera-info-topic, or --camera "
            "(fr1, fr2, fr3 or a camera.json)",
        )
    registration, unit = _realsense_registration(reader, p, types, topics, intrinsics)
    if registration is None and topics.depth_info is not None and camera is None:
        dinfo = _first(reader, p, topics.depth_info)
        if dinfo is not None:
            dcam = _camera_from_info(dinfo, intrinsics.depth_scale)
            if dcam.matrix().tolist() != intrinsics.matrix().tolist():
                log.warning(
                    "%s: %s has other intrinsics than %s and the bag records no extrinsics: "
                    "the depth is used as if registered to colour (prefer an aligned depth topic)",
                    p,
                    topics.depth_info,
                    topics.camera_info,
                )
    depth_unit = unit if unit is not None else ROS_DEPTH_UNIT
    rgb_entries = [ListEntry(m.stamp, m.stem, k) for k, m in enumerate(rgb_msgs)]
    depth_entries = [ListEntry(m.stamp, m.stem, k) for k, m in enumerate(depth_msgs)]
    matched = associate(rgb_entries, depth_entries, max_time_diff)
    if not matched:
        raise InputError(
            p,
            f"empty sequence: none of the {len(rgb_msgs)} colour messages has a depth message "
            f"within {max_time_diff} s",
        )
    pairs = [
        BagPair(
            index=k,
            stem=c.path,
            rgb_timestamp=c.timestamp,
            depth_timestamp=d.timestamp,
            rgb_time=rgb_msgs[c.line].time,
            depth_time=depth_msgs[d.line].time,
        )
        for k, (c, d) in enumerate(matched)
    ]
    used_rgb = {c.line for c, _ in matched}
    used_depth = {d.line for _, d in matched}
    unpaired = Unpaired(
        len(rgb_msgs) - len(pairs),
        len(depth_msgs) - len(pairs),
        tuple(m.stamp for k, m in enumerate(rgb_msgs) if k not in used_rgb),
        tuple(m.stamp for k, m in enumerate(depth_msgs) if k not in used_depth),
    )
    if unpaired.total:
        log.warning(
            "%s: %d colour and %d depth messages have no partner within %g s; skipped",
            p,
            unpaired.rgb,
            unpaired.depth,
            max_time_diff,
        )
    seq = BagSequence(
        p, reader, topics, intrinsics, source, pairs, unpaired, depth_unit, registration, summary
    )
    seq.read(0)  # a broken first frame (bad encoding, wrong size) is an error at open
    return seq


def _index_messages(reader: Any, p: Path, topics: BagTopics) -> tuple[list[_Msg], list[_Msg]]:
    """Header stamps and record times of the colour and depth messages, in bag order; a
    topic whose headers are all empty (stamp 0) is timed by its record times instead."""
    conns = [c for c in reader.connections if c.topic in (topics.rgb, topics.depth)]
    found: dict[str, list[tuple[int, int, int]]] = {topics.rgb: [], topics.depth: []}
    seen: set[tuple[str, int]] = set()
    for conn, time, raw in reader.messages(conns):
        key = (conn.topic, time)
        if key in seen:
            continue  # two messages recorded in the same nanosecond: keep the first
        seen.add(key)
        sec, nsec = _header_stamp(_deserialize(reader, p, raw, conn.msgtype))
        found[conn.topic].append((sec, nsec, time))
    out: list[list[_Msg]] = []
    for topic in (topics.rgb, topics.depth):
        rows = found[topic]
        if rows and all(s == 0 and n == 0 for s, n, _ in rows):
            log.warning("%s: topic %s has no header stamps; using record times", p, topic)
            rows = [(*divmod(t, 1_000_000_000), t) for _, _, t in rows]
        out.append([_Msg(*_stamp(s, n), t) for s, n, t in rows])
    return out[0], out[1]

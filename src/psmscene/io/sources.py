"""One way in for every input: a TUM folder, a ROS bag, a RealSense recording.

:func:`open_source` returns a frame source the pipeline consumes the same way whatever
the input (:class:`FrameSource`: ``len``, ``read(i)``, ``read_depth(i)``, iteration yields
:class:`~psmscene.frames.Frame`, ``camera``, ``rate``, ``duration``, ``skipped``):

* a folder with ``metadata.yaml``, a ``.bag``, ``.mcap`` or ``.db3`` file: a ROS bag
  (:func:`psmscene.io.bag.open_bag`, optional extra ``ros``);
* any other folder: the TUM layout (:func:`psmscene.io.sequence.open_sequence`); when its
  camera.json has ``depth_intrinsics`` and ``depth_to_color``, a
  :class:`RegisteredSequence` whose depth is registered to colour
  (:mod:`psmscene.registration`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from psmscene.errors import ConfigError, InputError
from psmscene.frames import CameraIntrinsics, Frame
from psmscene.io.camera_file import CAMERA_FILE, read_registration
from psmscene.io.sequence import RGBDSequence, Unpaired, open_sequence
from psmscene.registration import DepthRegistration, register_depth


class FrameSource(Protocol):
    """What the commands need of an input (RGBDSequence, BagSequence, a live camera)."""

    path: Path
    camera: CameraIntrinsics
    camera_source: str
    unpaired: Unpaired
    pairs: Sequence[Any]  # per frame: .index, .stem, .rgb_timestamp, .depth_timestamp

    def __len__(self) -> int: ...
    def __iter__(self) -> Iterator[Frame]: ...
    def read(self, i: int) -> Frame: ...
    def read_depth(self, i: int) -> np.ndarray: ...
    def frames(
        self,
        indices: Iterable[int] | None = None,
        prefetch: int = 0,
        colour: Callable[[int], bool] | None = None,
    ) -> Iterator[Frame]: ...

    @property
    def skipped(self) -> int: ...


@dataclass(frozen=True, slots=True)
class SourceOptions:
    """Input options of the commands: ``--camera`` and the bag topics."""

    camera: str | CameraIntrinsics | None = None
    rgb_topic: str | None = None
    depth_topic: str | None = None
    camera_info_topic: str | None = None

    @property
    def bag_only(self) -> list[str]:
        names = ("--rgb-topic", "--depth-topic", "--camera-info-topic")
        values = (self.rgb_topic, self.depth_topic, self.camera_info_topic)
        return [n for n, v in zip(names, values, strict=True) if v is not None]


class RegisteredSequence(RGBDSequence):
    """A TUM-layout sequence whose depth images are in a separate depth camera: each depth
    image is registered to the colour camera as it is read."""

    registration: DepthRegistration

    @classmethod
    def wrap(cls, seq: RGBDSequence, registration: DepthRegistration) -> RegisteredSequence:
        out = cls(seq.path, seq.camera, seq.camera_source, seq.pairs, seq.unpaired)
        out.registration = registration
        return out

    def _registered(self, depth: np.ndarray, i: int) -> np.ndarray:
        d = self.registration.depth
        if depth.shape != (d.height, d.width):
            raise InputError(
                self.pairs[i].depth_path,
                f"depth image is {depth.shape[1]}x{depth.shape[0]} but depth_intrinsics in "
                f"{CAMERA_FILE} say {d.width}x{d.height}",
            )
        return register_depth(depth, self.registration)

    def read(self, i: int, *, quiet: bool = True, colour: bool = True) -> Frame:
        frame = super().read(i, quiet=quiet, colour=colour)
        frame.depth = self._registered(frame.depth, i)
        return frame

    def read_depth(self, i: int) -> np.ndarray:
        return self._registered(super().read_depth(i), i)


def open_source(path: str | Path, options: SourceOptions | None = None) -> FrameSource:
    """Open any supported input as a frame source (see the module docstring)."""
    from psmscene.io.bag import is_bag, open_bag

    opts = options or SourceOptions()
    p = Path(path)
    if (p.exists() and is_bag(p)) or p.suffix.lower() in (".bag", ".mcap", ".db3"):
        return open_bag(
            p,
            camera=opts.camera,
            rgb_topic=opts.rgb_topic,
            depth_topic=opts.depth_topic,
            camera_info_topic=opts.camera_info_topic,
        )
    if opts.bag_only:
        raise ConfigError(
            ", ".join(opts.bag_only),
            f"only for ROS bags, and {p} is not a bag (.bag, .mcap or a ROS 2 bag folder)",
        )
    if p.is_file():
        raise InputError(p, "not a sequence: expected a TUM-layout folder, a .bag or a .mcap")
    seq = open_sequence(p, camera=opts.camera)
    given = opts.camera if isinstance(opts.camera, str) else None
    if given is not None and given.lower().endswith(".json"):
        cam_file = Path(given)  # --camera FILE.json may carry the depth keys too
    else:
        cam_file = p / CAMERA_FILE if opts.camera is None else Path()
    if cam_file.is_file():
        reg = read_registration(cam_file)
        if reg is not None and not reg.is_identity:
            return RegisteredSequence.wrap(seq, reg)
    return seq


def add_source_options(parser: object) -> None:
    """``--rgb-topic``, ``--depth-topic``, ``--camera-info-topic`` (ROS bags)."""
    import argparse

    assert isinstance(parser, argparse.ArgumentParser)
    g = parser.add_argument_group("ROS bags (.bag, ROS 2 folder, .mcap)")
    g.add_argument("--rgb-topic", metavar="TOPIC", help="colour image topic (default: found)")
    g.add_argument("--depth-topic", metavar="TOPIC", help="depth image topic (default: found)")
    g.add_argument(
        "--camera-info-topic",
        metavar="TOPIC",
        help="CameraInfo of the colour camera (default: the one beside --rgb-topic)",
    )


def options_from_args(args: object) -> SourceOptions:
    """The SourceOptions of parsed command-line arguments."""
    return SourceOptions(
        camera=getattr(args, "camera", None),
        rgb_topic=getattr(args, "rgb_topic", None),
        depth_topic=getattr(args, "depth_topic", None),
        camera_info_topic=getattr(args, "camera_info_topic", None),
    )

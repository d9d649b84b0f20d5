"""Frames from a connected Intel RealSense camera (optional extra ``realsense``).

A thin frame source over ``pyrealsense2``: colour (rgb8) and depth (z16) streams, depth
aligned to the colour camera by ``rs.align(rs.stream.color)``, intrinsics from the colour
stream's profile and the depth unit from the depth sensor. The ``rs`` module and the
pipeline are injectable, so the wrapper is tested with a fake pipeline; the live camera
itself cannot be tested without hardware. Recordings of the RealSense viewer (``.bag``)
are read by :mod:`psmscene.io.bag` instead.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from psmscene.errors import ConfigError, InputError
from psmscene.frames import CameraIntrinsics, Frame
from psmscene.io.sequence import Unpaired

log = logging.getLogger(__name__)


def require_pyrealsense2() -> Any:
    """The ``pyrealsense2`` module, or a one-line error naming the extra to install."""
    try:
        import pyrealsense2 as rs
    except ImportError:
        raise ConfigError(
            "--realsense", "a live RealSense needs pyrealsense2: pip install 'psmscene[realsense]'"
        ) from None
    return rs


class RealSenseSource:
    """A connected RealSense as a frame source: iterate to get aligned Frames.

    ``max_frames`` bounds the run (None: until Ctrl-C, which ends the stream cleanly so the
    run still writes its outputs). ``rs`` and ``pipeline`` default to ``pyrealsense2`` and a
    new ``rs.pipeline()``.
    """

    def __init__(
        self,
        *,
        width: int = 640,
        height: int = 480,
        fps: int = 30,
        max_frames: int | None = None,
        rs: Any = None,
        pipeline: Any = None,
    ) -> None:
        self.rs = rs if rs is not None else require_pyrealsense2()
        rs = self.rs
        self.path = Path("realsense")
        self.camera_source = "RealSense colour stream"
        self.unpaired = Unpaired(0, 0)
        self.pairs: list[Any] = []
        self.max_frames = max_frames
        self._skipped = 0
        self.pipeline = pipeline if pipeline is not None else rs.pipeline()
        config = rs.config()
        config.enable_stream(rs.stream.color, width, height, rs.format.rgb8, fps)
        config.enable_stream(rs.stream.depth, width, height, rs.format.z16, fps)
        try:
            profile = self.pipeline.start(config)
        except RuntimeError as exc:
            raise InputError("realsense", f"cannot start the camera: {exc}") from None
        self.depth_unit = float(profile.get_device().first_depth_sensor().get_depth_scale())
        intr = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
        self.camera = CameraIntrinsics(
            int(intr.width),
            int(intr.height),
            float(intr.fx),
            float(intr.fy),
            float(intr.ppx),
            float(intr.ppy),
            1.0 / self.depth_unit,
        )
        self.align = rs.align(rs.stream.color)

    def __len__(self) -> int:
        return self.max_frames if self.max_frames is not None else 2**31 - 1

    @property
    def skipped(self) -> int:
        return self._skipped

    def read(self, i: int) -> Frame:
        raise InputError(self.path, "a live camera cannot be read at random")

    def read_depth(self, i: int) -> np.ndarray:
        raise InputError(self.path, "a live camera cannot be read at random")

    def frames(
        self,
        indices: Iterable[int] | None = None,
        prefetch: int = 0,
        colour: Callable[[int], bool] | None = None,
    ) -> Iterator[Frame]:
        del indices, prefetch, colour  # a live camera delivers decoded colour
        return iter(self)

    def __iter__(self) -> Iterator[Frame]:
        k = 0
        try:
            while self.max_frames is None or k < self.max_frames:
                frames = self.align.process(self.pipeline.wait_for_frames())
                color = frames.get_color_frame()
                depth = frames.get_depth_frame()
                if not color or not depth:
                    self._skipped += 1
                    continue
                rgb = np.asanyarray(color.get_data()).copy()
                raw = np.asanyarray(depth.get_data())
                t = float(frames.get_timestamp()) / 1000.0  # ms -> s
                yield Frame(
                    index=k,
                    stem=f"{t:.6f}",
                    timestamp=t,
                    rgb=rgb,
                    depth=np.multiply(raw, np.float32(self.depth_unit), dtype=np.float32),
                    camera=self.camera,
                )
                k += 1
        except KeyboardInterrupt:
            log.warning("interrupted: stopping the camera after %d frames", k)
        finally:
            self.pipeline.stop()

"""Per-frame cost of reading a TUM sequence: file read, decode, convert (one core).

    PYTHONPATH=src /work/venv/bin/python benchmarks/bench_io.py [SEQ] [--frames N]

Prints median milliseconds per frame (page cache warm: one untimed pass first) for:
the file reads, colour decode (to RGB), a JPEG's luminance alone (``Frame.luma``), depth
decode (and OpenCV's time for it: psmscene.io.png), the label and overlay PNG writes
(ours against OpenCV's), depth conversion to metres, and ``RGBDSequence.read`` end to end, with and without
the colour (``colour=False``: what ``psmscene run`` reads for a frame it does not show);
then ``open_sequence`` and a whole iteration with and
without ``prefetch`` while the caller does ~20 ms of OpenCV work per frame.
``cv2.setNumThreads(1)``: the figures are for one core.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import cv2
import numpy as np

from psmscene.io.png import encode_png, has_fast_deflate
from psmscene.io.sequence import (
    decode_color,
    decode_depth_raw,
    decode_luma,
    depth_to_metres,
    open_sequence,
    read_image_bytes,
)

DEFAULT_SEQ = "/work/shared/data/real/tum_fr1_rpy"
_NO_FILTER = [cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_NONE]
LABEL_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 3, *_NO_FILTER]
OVERLAY_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 1, *_NO_FILTER]


def median_ms(fn: Callable[[int], object], indices: list[int]) -> float:
    times = []
    for i in indices:
        t0 = time.perf_counter()
        fn(i)
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def consumer_work(frame_rgb: np.ndarray) -> None:
    """Stand-in for the pipeline: OpenCV work (releases the GIL), about 20 ms."""
    gray = cv2.cvtColor(frame_rgb, cv2.COLOR_RGB2GRAY)
    for _ in range(6):
        cv2.goodFeaturesToTrack(gray, 300, 0.01, 8, useHarrisDetector=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("seq", nargs="?", default=DEFAULT_SEQ)
    ap.add_argument("--frames", type=int, default=60, help="frames timed")
    args = ap.parse_args()
    cv2.setNumThreads(1)

    t0 = time.perf_counter()
    seq = open_sequence(args.seq)
    t_open = time.perf_counter() - t0
    idx = list(range(min(args.frames, len(seq))))
    for i in idx:  # warm the page cache
        seq.read(i)
    cam = seq.camera
    rgb_bytes = {i: read_image_bytes(seq.pairs[i].rgb_path) for i in idx}
    depth_bytes = {i: read_image_bytes(seq.pairs[i].depth_path) for i in idx}
    raws = {i: decode_depth_raw(depth_bytes[i], seq.pairs[i].depth_path) for i in idx}

    rows = [
        (
            "file reads (colour + depth)",
            median_ms(
                lambda i: (
                    read_image_bytes(seq.pairs[i].rgb_path),
                    read_image_bytes(seq.pairs[i].depth_path),
                ),
                idx,
            ),
        ),
        (
            "colour decode -> RGB",
            median_ms(lambda i: decode_color(rgb_bytes[i], seq.pairs[i].rgb_path), idx),
        ),
        (
            "JPEG luminance only",
            median_ms(lambda i: decode_luma(rgb_bytes[i], seq.pairs[i].rgb_path), idx)
            if rgb_bytes[idx[0]][:3].tobytes() == b"\xff\xd8\xff"
            else float("nan"),
        ),
        (
            "depth decode (uint16)",
            median_ms(lambda i: decode_depth_raw(depth_bytes[i], seq.pairs[i].depth_path), idx),
        ),
        (
            "  of which OpenCV would take",
            median_ms(lambda i: cv2.imdecode(depth_bytes[i], cv2.IMREAD_UNCHANGED), idx),
        ),
        (
            "depth -> float32 metres",
            median_ms(lambda i: depth_to_metres(raws[i], cam.depth_scale), idx),
        ),
        ("RGBDSequence.read (all)", median_ms(seq.read, idx)),
        ("RGBDSequence.read, colour=False", median_ms(lambda i: seq.read(i, colour=False), idx)),
    ]
    if has_fast_deflate():  # the writes of a labelled frame (psmscene.io.png against OpenCV)
        labels = {i: (raws[i] // 1000).astype(np.uint16) for i in idx}  # flat regions
        colour = {i: decode_color(rgb_bytes[i], seq.pairs[i].rgb_path) for i in idx}
        rows += [
            ("label PNG encode", median_ms(lambda i: encode_png(labels[i]), idx)),
            (
                "  OpenCV (level 3, no filter)",
                median_ms(lambda i: cv2.imencode(".png", labels[i], LABEL_PARAMS), idx),
            ),
            ("overlay PNG encode", median_ms(lambda i: encode_png(colour[i], 1), idx)),
            (
                "  OpenCV (level 1, no filter)",
                median_ms(lambda i: cv2.imencode(".png", colour[i], OVERLAY_PARAMS), idx),
            ),
        ]
    print(f"{args.seq}: {len(seq)} frames, {cam.width}x{cam.height}, timing {len(idx)} frames")
    print(f"open_sequence (lists, file checks, camera, first frame): {1e3 * t_open:.1f} ms")
    for name, ms in rows:
        print(f"  {name:30s} {ms:7.2f} ms/frame (median)")

    frames = [seq.read(i) for i in idx[:10]]
    t0 = time.perf_counter()
    for frame in frames:
        consumer_work(frame.rgb)
    work = (time.perf_counter() - t0) / len(frames)
    print(f"  consumer work alone: {1e3 * work:.2f} ms/frame")
    for prefetch in (0, 2):
        t0 = time.perf_counter()
        for frame in seq.frames(idx, prefetch=prefetch):
            consumer_work(frame.rgb)
        per = (time.perf_counter() - t0) / len(idx)
        print(f"  iterate + ~20 ms work, prefetch={prefetch}: {1e3 * per:7.2f} ms/frame (mean)")


if __name__ == "__main__":
    main()

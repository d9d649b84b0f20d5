"""psmscene.io.png: our PNG reader gives exactly OpenCV's pixels or None, never other
pixels; what we write, OpenCV reads back exactly."""

from __future__ import annotations

import itertools
import struct
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from psmscene.io.png import decode_grey16, encode_png, has_fast_deflate
from psmscene.io.png_filters import unfilter

SIGNATURE = b"\x89PNG\r\n\x1a\n"


def depth_like(h: int = 48, w: int = 64, seed: int = 0) -> np.ndarray:
    """A depth image as a sensor gives it: smooth ramps, steps, holes, noise (uint16 mm)."""
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0:h, 0:w]
    z = 1500 + 9 * u + 5 * v + rng.integers(0, 7, (h, w))
    z[:, w // 2 :] += 900  # a step
    z[rng.random((h, w)) < 0.05] = 0  # holes
    z[0, 0], z[-1, -1] = 65535, 1  # the extremes
    return z.astype(np.uint16)


def chunk(kind: bytes, payload: bytes) -> bytes:
    return (
        struct.pack(">I", len(payload))
        + kind
        + payload
        + struct.pack(">I", zlib.crc32(kind + payload) & 0xFFFFFFFF)
    )


def filtered_rows(img: np.ndarray, filters: list[int]) -> bytes:
    """A reference PNG filter (the specification's formulas, pixel by pixel) of a 16-bit
    grey image: row y filtered with type ``filters[y % len(filters)]``."""
    data = img.astype(">u2").view(np.uint8).astype(np.int64)
    h, n = data.shape
    bpp = 2
    out = bytearray()
    for y in range(h):
        f = filters[y % len(filters)]
        out.append(f)
        for x in range(n):
            a = data[y, x - bpp] if x >= bpp else 0
            b = data[y - 1, x] if y > 0 else 0
            c = data[y - 1, x - bpp] if y > 0 and x >= bpp else 0
            if f == 0:
                pred = 0
            elif f == 1:
                pred = a
            elif f == 2:
                pred = b
            elif f == 3:
                pred = (a + b) // 2
            else:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                pred = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
            out.append((int(data[y, x]) - int(pred)) % 256)
    return bytes(out)


def grey16_png(
    img: np.ndarray,
    filters: list[int] | None = None,
    *,
    idat_parts: int = 1,
    interlace: int = 0,
    extra_chunks: tuple[bytes, ...] = (),
    trailing: bytes = b"",
) -> bytes:
    """A 16-bit grey PNG built by hand (optionally split IDAT, extra chunks before IDAT)."""
    h, w = img.shape
    raw = filtered_rows(img, filters or [0])
    z = zlib.compress(raw, 6) + trailing
    cut = np.linspace(0, len(z), idat_parts + 1).astype(int)
    idat = b"".join(chunk(b"IDAT", z[a:b]) for a, b in itertools.pairwise(cut))
    ihdr = chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 16, 0, 0, 0, interlace))
    return SIGNATURE + ihdr + b"".join(extra_chunks) + idat + chunk(b"IEND", b"")


def cv2_reads(data: bytes) -> np.ndarray | None:
    return cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)


@pytest.mark.parametrize("filters", [[0], [1], [2], [3], [4], [0, 1, 2, 3, 4], [4, 3, 2, 1]])
def test_every_row_filter_reads_as_opencv_reads_it(filters: list[int]) -> None:
    img = depth_like()
    data = grey16_png(img, filters)
    ours = decode_grey16(data)
    assert ours is not None and ours.dtype == np.uint16
    np.testing.assert_array_equal(ours, img)
    np.testing.assert_array_equal(ours, cv2_reads(data))


def test_opencv_written_depth_reads_the_same_at_every_level() -> None:
    img = depth_like(120, 160, seed=3)
    for level in (0, 1, 3, 9):
        ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, level])
        assert ok
        ours = decode_grey16(buf)
        assert ours is not None
        np.testing.assert_array_equal(ours, img)


def test_odd_sizes_and_split_image_data() -> None:
    for h, w in ((1, 1), (1, 37), (29, 1), (7, 641)):
        img = depth_like(h, w, seed=h + w)
        data = grey16_png(img, [4, 1, 3], idat_parts=3)
        ours = decode_grey16(data)
        assert ours is not None and ours.shape == (h, w)
        np.testing.assert_array_equal(ours, cv2_reads(data))


def test_bytes_array_and_memoryview_inputs_agree() -> None:
    img = depth_like()
    data = grey16_png(img, [1])
    for given in (data, bytearray(data), memoryview(data), np.frombuffer(data, np.uint8)):
        out = decode_grey16(given)
        assert out is not None
        np.testing.assert_array_equal(out, img)


def test_anything_but_a_well_formed_16_bit_grey_png_is_left_to_opencv() -> None:
    img = depth_like()
    good = grey16_png(img, [2])
    assert decode_grey16(good) is not None
    ihdr_at = len(SIGNATURE)
    bad_crc = bytearray(good)
    bad_crc[ihdr_at + 8 + 13 + 1] ^= 0xFF  # a byte of IHDR's CRC
    flipped = bytearray(good)
    flipped[-30] ^= 0x01  # inside the IDAT data: its CRC no longer matches
    cases = {
        "truncated": good[:-12],
        "no IEND": good[: good.rindex(b"IEND") - 4],
        "IHDR CRC": bytes(bad_crc),
        "IDAT CRC": bytes(flipped),
        "interlaced": grey16_png(img, interlace=1),
        "tRNS": grey16_png(img, extra_chunks=(chunk(b"tRNS", b"\x00\x00"),)),
        "unknown critical chunk": grey16_png(img, extra_chunks=(chunk(b"ZZZZ", b"x"),)),
        "data after the zlib stream": grey16_png(img, trailing=b"\x00\x01"),
        "8-bit grey": cv2.imencode(".png", (img >> 8).astype(np.uint8))[1].tobytes(),
        "16-bit colour": cv2.imencode(".png", np.dstack([img] * 3))[1].tobytes(),
        "JPEG": cv2.imencode(".jpg", (img >> 8).astype(np.uint8))[1].tobytes(),
        "empty": b"",
        "signature only": SIGNATURE,
    }
    for name, data in cases.items():
        assert decode_grey16(data) is None, name
    # an ancillary chunk (a text comment) is read past, as OpenCV does
    text = grey16_png(img, extra_chunks=(chunk(b"tEXt", b"Comment\x00depth"),))
    np.testing.assert_array_equal(decode_grey16(text), cv2_reads(text))


def test_too_little_or_too_much_image_data_is_left_to_opencv() -> None:
    img = depth_like(8, 8)
    raw = filtered_rows(img, [0])
    ihdr = chunk(b"IHDR", struct.pack(">IIBBBBB", 8, 8, 16, 0, 0, 0, 0))
    for payload in (raw[:-3], raw + b"\x00" * 17):
        data = SIGNATURE + ihdr + chunk(b"IDAT", zlib.compress(payload)) + chunk(b"IEND", b"")
        assert decode_grey16(data) is None


def test_unfilter_rejects_an_unknown_filter_type() -> None:
    rows = np.zeros((2, 5), np.uint8)
    rows[1, 0] = 5
    assert unfilter(rows, 2) is None


needs_isal = pytest.mark.skipif(not has_fast_deflate(), reason="isal not installed")


@needs_isal
def test_what_we_write_opencv_reads_back_exactly() -> None:
    rng = np.random.default_rng(1)
    images = [
        depth_like(480, 640),
        rng.integers(0, 256, (33, 47), dtype=np.uint8),
        rng.integers(0, 256, (480, 640, 3), dtype=np.uint8),  # BGR, as OpenCV's own
        np.zeros((1, 1, 3), np.uint8),
    ]
    for img in images:
        for level in (0, 1, 3):
            data = encode_png(img, level)
            back = cv2_reads(data)
            assert back is not None and back.dtype == img.dtype
            np.testing.assert_array_equal(back, img)
            assert encode_png(img, level) == data  # deterministic
    assert decode_grey16(encode_png(images[0])) is not None


@needs_isal
def test_encode_refuses_what_it_cannot_write() -> None:
    with pytest.raises(ValueError, match="level"):
        encode_png(np.zeros((2, 2), np.uint16), 4)
    with pytest.raises(ValueError, match="cannot write"):
        encode_png(np.zeros((2, 2), np.float32))
    with pytest.raises(ValueError, match="empty"):
        encode_png(np.zeros((0, 4), np.uint16))


def test_without_isal_the_writers_fall_back_to_opencv(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import psmscene.io.png as png
    from psmscene.io.labels import read_label_png, write_label_png
    from psmscene.viz.overlay import write_overlay

    monkeypatch.setattr(png, "_isal", None)
    assert not png.has_fast_deflate()
    labels = depth_like(30, 40) % 120
    write_label_png(tmp_path / "l.png", labels)
    np.testing.assert_array_equal(read_label_png(tmp_path / "l.png"), labels)
    image = np.random.default_rng(2).integers(0, 256, (30, 40, 3), dtype=np.uint8)
    write_overlay(tmp_path / "o.png", image, 1)
    np.testing.assert_array_equal(cv2.imread(str(tmp_path / "o.png")), image)


def test_a_strided_byte_array_is_read_too() -> None:
    img = depth_like()
    data = np.frombuffer(grey16_png(img, [1]), np.uint8)
    spread = np.zeros(2 * data.size, np.uint8)
    spread[::2] = data
    out = decode_grey16(spread[::2])  # not contiguous
    assert out is not None
    np.testing.assert_array_equal(out, img)

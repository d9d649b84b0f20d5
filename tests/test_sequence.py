import json
import logging
import os
import shutil
import struct
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest

from psmscene.errors import InputError, PsmSceneError
from psmscene.frames import CameraIntrinsics
from psmscene.io.camera_file import TUM_PRESETS, read_camera_json, write_camera_json
from psmscene.io.sequence import FramePair, open_sequence

W, H = 8, 6
CAM = {"width": W, "height": H, "fx": 10.0, "fy": 11.0, "cx": 4.0, "cy": 3.0, "depth_scale": 1000.0}


def write_image(path: Path, img: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    ok, buf = cv2.imencode(path.suffix, img)
    assert ok
    path.write_bytes(buf.tobytes())


def make_sequence(
    root: Path,
    n: int = 3,
    *,
    rgb_stamps: list[float] | None = None,
    depth_stamps: list[float] | None = None,
    size: tuple[int, int] = (W, H),
    camera: dict | None = CAM,
    suffix: str = ".png",
) -> Path:
    """A tiny valid TUM-layout sequence: n frames, 10 Hz, depth 1 mm units."""
    rng = np.random.default_rng(0)
    w, h = size
    rgb_stamps = rgb_stamps if rgb_stamps is not None else [0.1 * i for i in range(n)]
    depth_stamps = depth_stamps if depth_stamps is not None else [t + 0.005 for t in rgb_stamps]
    rgb_lines, depth_lines = ["# timestamp filename"], ["# timestamp filename"]
    for t in rgb_stamps:
        write_image(root / "rgb" / f"{t:.6f}{suffix}", rng.integers(0, 256, (h, w, 3), np.uint8))
        rgb_lines.append(f"{t:.6f} rgb/{t:.6f}{suffix}")
    for t in depth_stamps:
        depth = rng.integers(1, 8000, (h, w)).astype(np.uint16)
        depth[0, :3] = 0
        write_image(root / "depth" / f"{t:.6f}.png", depth)
        depth_lines.append(f"{t:.6f} depth/{t:.6f}.png")
    (root / "rgb.txt").write_text("\n".join(rgb_lines) + "\n")
    (root / "depth.txt").write_text("\n".join(depth_lines) + "\n")
    if camera is not None:
        (root / "camera.json").write_text(json.dumps(camera))
    return root


def test_frames_hold_metres_and_rgb_order(tmp_path: Path) -> None:
    seq = open_sequence(make_sequence(tmp_path))
    assert len(seq) == 3
    assert seq.camera == CameraIntrinsics(**CAM)
    assert seq.camera_source == "camera.json"
    frames = list(seq)
    for i, (frame, pair) in enumerate(zip(frames, seq.pairs, strict=True)):
        assert isinstance(pair, FramePair) and pair.index == i == frame.index
        assert frame.stem == pair.stem == f"{0.1 * i:.6f}"
        assert frame.timestamp == pytest.approx(0.1 * i)
        bgr = cv2.imread(str(pair.rgb_path), cv2.IMREAD_UNCHANGED)
        raw = cv2.imread(str(pair.depth_path), cv2.IMREAD_UNCHANGED)
        assert frame.rgb.dtype == np.uint8 and frame.rgb.shape == (H, W, 3)
        assert np.array_equal(frame.rgb, bgr[..., ::-1])  # RGB, not OpenCV's BGR
        assert frame.depth.dtype == np.float32 and frame.depth.shape == (H, W)
        assert np.allclose(frame.depth, raw / 1000.0, rtol=1e-6, atol=0)
        assert (frame.depth[0, :3] == 0).all() and frame.valid.sum() == W * H - 3
    assert seq.skipped == 0


def test_grayscale_and_jpeg_colour_become_three_channels(tmp_path: Path) -> None:
    root = make_sequence(tmp_path, n=2, suffix=".jpg")
    gray = np.arange(W * H, dtype=np.uint8).reshape(H, W) * 5
    write_image(root / "rgb" / "0.000000.jpg", gray)
    seq = open_sequence(root)
    frame = seq.read(0)
    assert frame.rgb.shape == (H, W, 3) and frame.stem == "0.000000"
    assert (frame.rgb[..., 0] == frame.rgb[..., 1]).all()
    assert np.abs(frame.rgb[..., 0].astype(int) - gray).max() <= 8  # JPEG is lossy
    assert seq.read(1).rgb.shape == (H, W, 3)


CAM64 = {**CAM, "width": 64, "height": 48}


def test_a_jpeg_frame_read_without_colour_has_the_same_grey(tmp_path: Path) -> None:
    """Issue 13: a JPEG's grey image is the file's own luminance, the same whether or not
    its colour is decoded too, so which frames the run decodes in colour (the labelled ones,
    for the overlays) cannot change what the tracker sees."""
    root = make_sequence(tmp_path, n=2, size=(64, 48), camera=CAM64, suffix=".jpg")
    seq = open_sequence(root)
    both, grey_only = seq.read(1), seq.read(1, colour=False)
    assert both.has_colour and both.rgb.shape == (48, 64, 3)
    assert not grey_only.has_colour and grey_only.rgb.shape == (0, 0, 3)
    expect = cv2.imread(str(seq.pairs[1].rgb_path), cv2.IMREAD_GRAYSCALE)
    assert grey_only.grey.dtype == np.uint8 and np.array_equal(grey_only.grey, expect)
    assert np.array_equal(both.grey, grey_only.grey)
    assert np.array_equal(both.depth, grey_only.depth)
    # the luminance is the colour image's grey up to the decoder's rounding (and, on this
    # noise image, colours clipped to 0 or 255)
    own = cv2.cvtColor(both.rgb, cv2.COLOR_RGB2GRAY).astype(int)
    assert np.abs(own - both.grey.astype(int)).mean() <= 1.0
    by_frame = list(seq.frames(colour=lambda i: i == 0))
    assert [f.has_colour for f in by_frame] == [True, False]
    assert np.array_equal(by_frame[1].grey, grey_only.grey)


def test_png_colour_is_always_decoded_and_its_grey_converted(tmp_path: Path) -> None:
    seq = open_sequence(make_sequence(tmp_path, n=1))
    frame = seq.read(0, colour=False)  # a PNG has no cheaper grey: colour is decoded
    assert frame.has_colour and frame.luma is None
    assert np.array_equal(frame.grey, cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2GRAY))


def test_a_truncated_jpeg_read_without_colour_is_one_line(tmp_path: Path) -> None:
    root = make_sequence(tmp_path, n=2, size=(64, 48), camera=CAM64, suffix=".jpg")
    seq = open_sequence(root)
    path = seq.pairs[1].rgb_path
    path.write_bytes(path.read_bytes()[:40])
    with pytest.raises(InputError, match=r"0\.100000\.jpg: (truncated|corrupt) JPEG"):
        seq.read(1, colour=False)


def test_unpaired_frames_are_counted_and_warned(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    # colour at 0.0, 0.1, 0.2, 0.3; depth at 0.005, 0.1, 0.25 (0.05 s from 0.2 and 0.3), 0.9
    root = make_sequence(
        tmp_path, rgb_stamps=[0.0, 0.1, 0.2, 0.3], depth_stamps=[0.005, 0.1, 0.25, 0.9]
    )
    with caplog.at_level(logging.WARNING, logger="psmscene"):
        seq = open_sequence(root)
    assert [p.rgb_timestamp for p in seq.pairs] == [0.0, 0.1]
    assert [p.index for p in seq.pairs] == [0, 1]
    assert (seq.unpaired.rgb, seq.unpaired.depth, seq.unpaired.total) == (2, 2, 4)
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1 and "2 colour and 2 depth frames" in warnings[0]
    assert "\n" not in warnings[0]
    # which ones, for the run summary
    assert seq.unpaired.rgb_stamps == (0.2, 0.3)
    assert seq.unpaired.depth_stamps == (0.25, 0.9)


def test_rate_duration_and_ground_truth_presence(tmp_path: Path) -> None:
    root = make_sequence(tmp_path, n=5)
    seq = open_sequence(root)
    assert seq.rate == pytest.approx(10.0)
    assert seq.duration == pytest.approx(0.4)
    assert seq.groundtruth is None and seq.gt_dir is None
    (root / "groundtruth.txt").write_text("0.0 0 0 0 0 0 0 1\n")
    (root / "gt").mkdir()
    assert seq.groundtruth == root / "groundtruth.txt" and seq.gt_dir == root / "gt"
    one = open_sequence(make_sequence(tmp_path / "one", n=1))
    assert one.rate is None and one.duration == 0.0


def test_presets_and_explicit_camera(tmp_path: Path) -> None:
    root = make_sequence(tmp_path, n=1, size=(640, 480), camera=None)
    with pytest.raises(InputError, match=r"camera.json: no such file; .*--camera fr1"):
        open_sequence(root)
    seq = open_sequence(root, camera="fr2")
    assert seq.camera == TUM_PRESETS["fr2"] and seq.camera_source == "preset fr2"
    assert (seq.camera.fx, seq.camera.depth_scale) == (520.9, 5000.0)
    assert TUM_PRESETS["fr1"].cx == 318.6 and TUM_PRESETS["fr3"].fy == 539.2
    # depth scale 5000 of the preset
    frame = seq.read(0)
    raw = cv2.imread(str(seq.pairs[0].depth_path), cv2.IMREAD_UNCHANGED)
    assert np.allclose(frame.depth, raw / 5000.0, rtol=1e-6)
    mine = CameraIntrinsics(640, 480, 500.0, 500.0, 320.0, 240.0, 1000.0)
    assert open_sequence(root, camera=mine).camera == mine
    write_camera_json(tmp_path / "cam.json", mine)
    assert read_camera_json(tmp_path / "cam.json") == mine
    assert open_sequence(root, camera=str(tmp_path / "cam.json")).camera == mine
    with pytest.raises(PsmSceneError, match="unknown camera 'fr4'"):
        open_sequence(root, camera="fr4")


def test_grid_max_depth_clears_far_readings_in_perception(tmp_path: Path) -> None:
    from psmscene.config import Config
    from psmscene.perceive import Perception

    seq = open_sequence(make_sequence(tmp_path, n=1))
    raw = cv2.imread(str(seq.pairs[0].depth_path), cv2.IMREAD_UNCHANGED)
    frame = seq.read(0)
    assert np.array_equal(frame.depth > 0, raw > 0)  # the reader keeps every reading
    cfg = Config()
    cfg.grid.max_depth = 4.0
    depth = Perception(cfg).limit_depth(frame).depth
    assert (depth <= 4.0).all()
    assert np.array_equal(depth > 0, (raw > 0) & (raw <= 4000))
    cfg.grid.max_depth = 0.0  # 0: keep all
    assert Perception(cfg).limit_depth(frame) is frame


def _corrupt_crc(p: Path) -> None:
    data = bytearray(p.read_bytes())
    idat = data.find(b"IDAT")
    data[idat + 6] ^= 0xFF  # inside the compressed data: the chunk CRC no longer matches
    p.write_bytes(bytes(data))


def _truncate(p: Path) -> None:
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])


def _garbage(p: Path) -> None:
    p.write_bytes(np.random.default_rng(1).integers(0, 256, 300, dtype=np.uint8).tobytes())


def _edit_camera(**changes: object) -> Callable[[Path], None]:
    def edit(root: Path) -> None:
        cam = dict(CAM)
        for key, value in changes.items():
            if value is KeyError:
                del cam[key]
            else:
                cam[key] = value
        (root / "camera.json").write_text(json.dumps(cam))

    return edit


RGB0 = "rgb/0.000000.png"
DEPTH0 = "depth/0.005000.png"

# name -> (break a valid sequence, regex the message must match, file it must name)
BROKEN: dict[str, tuple[Callable[[Path], None], str, str]] = {
    "missing folder": (shutil.rmtree, "no such folder", ""),
    "missing rgb.txt": (lambda r: (r / "rgb.txt").unlink(), "no such list file", "rgb.txt"),
    "missing depth.txt": (lambda r: (r / "depth.txt").unlink(), "no such list file", "depth.txt"),
    "bad list line": (
        lambda r: (r / "rgb.txt").write_text("abc rgb/x.png\n"),
        "line 1: timestamp 'abc'",
        "rgb.txt",
    ),
    "listed image missing": (
        lambda r: (r / "rgb/0.200000.png").unlink(),
        r"no such file \(listed in rgb.txt line 4\)",
        "rgb/0.200000.png",
    ),
    "listed depth missing": (
        lambda r: (r / "depth/0.105000.png").unlink(),
        r"no such file \(listed in depth.txt line 3\)",
        "depth/0.105000.png",
    ),
    "truncated colour PNG": (lambda r: _truncate(r / RGB0), "truncated PNG", RGB0),
    "truncated depth PNG": (lambda r: _truncate(r / DEPTH0), "truncated PNG", DEPTH0),
    "garbage colour PNG": (lambda r: _garbage(r / RGB0), "corrupt image", RGB0),
    "garbage depth PNG": (lambda r: _garbage(r / DEPTH0), "corrupt image", DEPTH0),
    "bad CRC depth PNG": (lambda r: _corrupt_crc(r / DEPTH0), "corrupt PNG", DEPTH0),
    "empty colour file": (lambda r: (r / RGB0).write_bytes(b""), "empty file", RGB0),
    "8-bit depth": (
        lambda r: write_image(r / DEPTH0, np.full((H, W), 7, np.uint8)),
        "depth must be a 16-bit single-channel PNG, got 8-bit with 1 channel",
        DEPTH0,
    ),
    "colour depth as depth": (
        lambda r: write_image(r / DEPTH0, np.zeros((H, W, 3), np.uint16)),
        "16-bit single-channel PNG, got 16-bit with 3 channel",
        DEPTH0,
    ),
    "colour/depth size mismatch": (
        lambda r: write_image(r / DEPTH0, np.ones((H // 2, W // 2), np.uint16)),
        f"depth image is {W // 2}x{H // 2} but its colour image 0.000000.png is {W}x{H}",
        DEPTH0,
    ),
    "colour size vs camera.json": (
        _edit_camera(width=2 * W),
        rf"image is {W}x{H} but the camera \(camera.json\) is {2 * W}x{H}",
        RGB0,
    ),
    "camera.json not JSON": (
        lambda r: (r / "camera.json").write_text("{width: 640"),
        r"not valid JSON \(line 1 column 2",
        "camera.json",
    ),
    "camera.json not an object": (
        lambda r: (r / "camera.json").write_text("[640, 480]"),
        "must be a JSON object",
        "camera.json",
    ),
    "camera.json missing key": (_edit_camera(fy=KeyError), "missing key 'fy'", "camera.json"),
    "camera.json null value": (
        _edit_camera(fx=None),
        "'fx' must be a number, got None",
        "camera.json",
    ),
    "camera.json text value": (
        _edit_camera(cy="240"),
        "'cy' must be a number, got '240'",
        "camera.json",
    ),
    "camera.json zero depth scale": (
        _edit_camera(depth_scale=0),
        "'depth_scale' must be positive, got 0",
        "camera.json",
    ),
    "camera.json negative focal length": (
        _edit_camera(fx=-500.0),
        "'fx' must be positive",
        "camera.json",
    ),
    "camera.json fractional width": (
        _edit_camera(width=8.5),
        "'width' must be a whole number",
        "camera.json",
    ),
    "camera.json missing": (lambda r: (r / "camera.json").unlink(), "--camera", "camera.json"),
    "empty rgb.txt": (
        lambda r: (r / "rgb.txt").write_text("# no frames\n"),
        r"lists no frames \(empty sequence\)",
        "rgb.txt",
    ),
    "nothing associates": (
        lambda r: (r / "depth.txt").write_text(
            "".join(f"{5 + t:.6f} depth/{t + 0.005:.6f}.png\n" for t in (0.0, 0.1, 0.2))
        ),
        "empty sequence: none of the 3 colour frames has a depth frame within 0.02 s",
        "",
    ),
}


def make_broken(root: Path, case: str) -> Path:
    """A sequence folder broken as BROKEN[case] says (used by test_cli_info too)."""
    make_sequence(root)
    BROKEN[case][0](root)
    return root


@pytest.mark.parametrize("case", list(BROKEN))
def test_bad_input_is_one_line_naming_the_file(tmp_path: Path, case: str) -> None:
    root = make_broken(tmp_path / "seq", case)
    _, pattern, name = BROKEN[case]
    with pytest.raises(InputError, match=pattern) as info:
        open_sequence(root)
    message = str(info.value)
    assert "\n" not in message
    assert str(tmp_path / "seq") in message
    assert name in message
    assert info.value.path is not None


def test_unreadable_later_frame_is_skipped_and_counted(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    root = make_sequence(tmp_path, n=4)
    _truncate(root / "rgb/0.100000.png")
    _corrupt_crc(root / "depth/0.305000.png")
    seq = open_sequence(root)  # only the first frame is decoded at open time
    with pytest.raises(InputError, match=r"0\.100000\.png: truncated PNG"):
        seq.read(1)
    with caplog.at_level(logging.WARNING, logger="psmscene"):
        frames = list(seq)
    assert [f.index for f in frames] == [0, 2]
    assert seq.skipped == 2 and seq.skipped_indices == (1, 3)
    messages = [r.getMessage() for r in caplog.records]
    assert any("0.100000.png: truncated PNG" in m and "frame 1 skipped" in m for m in messages)
    assert any("0.305000.png: corrupt PNG" in m for m in messages)
    # prefetching yields the same frames
    again = list(seq.frames(prefetch=2))
    assert [f.index for f in again] == [0, 2]
    assert all(np.array_equal(a.depth, b.depth) for a, b in zip(frames, again, strict=True))
    assert seq.skipped == 2


def test_nothing_readable_is_an_error(tmp_path: Path) -> None:
    root = make_sequence(tmp_path, n=2)
    seq = open_sequence(root)
    for p in (root / "rgb").iterdir():
        _garbage(p)
    with pytest.raises(InputError, match="none of the 2 frames could be read"):
        list(seq)
    with pytest.raises(InputError, match="none of the 1 frames could be read"):
        list(seq.frames([1], prefetch=1))


def test_corrupt_png_leaves_no_decoder_noise_on_stderr(
    tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    root = make_sequence(tmp_path, n=1)
    _corrupt_crc(root / DEPTH0)
    with pytest.raises(InputError, match="corrupt PNG"):
        open_sequence(root)
    assert capfd.readouterr().err == ""


def test_frame_subset_and_bounds(tmp_path: Path) -> None:
    seq = open_sequence(make_sequence(tmp_path, n=4))
    assert [f.index for f in seq.frames([3, 1])] == [3, 1]
    assert seq.read(-1).index == 3
    with pytest.raises(IndexError):
        seq.read(4)
    depth = seq.read_depth(2)
    assert np.array_equal(depth, seq.read(2).depth)


def test_png_structure_assumed_by_the_truncation_check() -> None:
    _, buf = cv2.imencode(".png", np.zeros((2, 2), np.uint16))
    data = buf.tobytes()
    assert data[-12:] == struct.pack(">I", 0) + b"IEND\xaeB`\x82"


def _symlink_loop(path: Path) -> None:
    path.unlink()
    path.symlink_to(path.name)  # points at itself: ELOOP on open


def _no_permission(path: Path) -> None:
    path.chmod(0)


@pytest.mark.parametrize("make_unopenable", [_symlink_loop, _no_permission])
@pytest.mark.parametrize("which", ["rgb/0.100000.png", "depth/0.205000.png"])
def test_listed_file_that_cannot_be_opened_is_skipped_and_counted(
    tmp_path: Path, caplog: pytest.LogCaptureFixture, make_unopenable: Callable, which: str
) -> None:
    if make_unopenable is _no_permission and os.geteuid() == 0:
        pytest.skip("root reads files without permission bits")
    root = make_sequence(tmp_path, n=4)
    make_unopenable(root / which)
    seq = open_sequence(root)  # exists: not an error at open time
    with caplog.at_level(logging.WARNING, logger="psmscene"):
        frames = list(seq)
    bad = 1 if which.startswith("rgb") else 2
    assert [f.index for f in frames] == [i for i in range(4) if i != bad]
    assert seq.skipped_indices == (bad,)
    assert "cannot read" in seq.skip_reasons[bad] and which in seq.skip_reasons[bad]
    assert any(f"frame {bad} skipped" in r.getMessage() for r in caplog.records)


def test_unopenable_first_frame_and_dangling_link_are_errors(tmp_path: Path) -> None:
    root = make_sequence(tmp_path, n=3)
    _symlink_loop(root / "rgb/0.000000.png")
    with pytest.raises(InputError, match=r"0\.000000\.png: cannot read"):
        open_sequence(root)  # the first frame is decoded at open time
    dangling = root / "depth/0.105000.png"
    dangling.unlink()
    dangling.symlink_to("gone.png")
    with pytest.raises(InputError, match=r"0\.105000\.png: no such file \(listed in depth.txt"):
        open_sequence(root)

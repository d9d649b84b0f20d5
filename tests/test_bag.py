"""ROS bags in: a synthetic scene written as ROS 1, ROS 2 and MCAP bags (with rosbags itself)
reads back as exactly the frames of its TUM folder, and runs to exactly the same outputs;
the image encodings decode as documented; bad bags are one-line errors."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

pytest.importorskip("rosbags")

from rosbags.rosbag1 import Writer as Writer1
from rosbags.typesys import Stores, get_typestore

from psmscene.cli import main
from psmscene.errors import InputError
from psmscene.frames import CameraIntrinsics
from psmscene.io.bag import open_bag
from psmscene.io.bag_write import write_bag
from psmscene.io.labels import read_label_png
from psmscene.io.sequence import open_sequence
from psmscene.io.sources import open_source
from psmscene.synth.cache import cached_scene

FRAMES = 8


@pytest.fixture(scope="module")
def corner() -> Path:
    return cached_scene("corner", seed=0, frames=30)


@pytest.mark.parametrize("fmt,name", [("ros1", "s.bag"), ("ros2", "s_ros2"), ("mcap", "s.mcap")])
def test_a_bag_reads_back_as_the_frames_of_its_tum_folder(
    tmp_path: Path, corner: Path, fmt: str, name: str
) -> None:
    seq = open_sequence(corner)
    frames = list(itertools.islice(seq, FRAMES))
    bag = open_source(write_bag(frames, tmp_path / name, fmt))  # type: ignore[arg-type]
    assert len(bag) == FRAMES
    assert bag.camera.matrix().tolist() == seq.camera.matrix().tolist()
    got = list(bag)
    for a, b in zip(frames, got, strict=True):
        assert (a.index, a.stem, a.timestamp) == (b.index, b.stem, b.timestamp)
        assert np.array_equal(a.rgb, b.rgb)
        assert np.array_equal(a.depth, b.depth) and b.depth.dtype == np.float32
    assert np.array_equal(bag.read(5).rgb, frames[5].rgb)
    assert np.array_equal(bag.read_depth(3), frames[3].depth)


@pytest.mark.parametrize("compression", ["bz2", "lz4"])
def test_compressed_ros1_bags_as_the_tum_benchmark_ships_them(
    tmp_path: Path, corner: Path, compression: str
) -> None:
    frames = list(itertools.islice(open_sequence(corner), 3))
    path = write_bag(frames, tmp_path / "tum.bag", "ros1", compression=compression)
    bag = open_source(path)  # topics found: /camera/rgb/image_color, /camera/depth/image
    assert bag.topics.rgb == "/camera/rgb/image_color"  # type: ignore[attr-defined]
    assert bag.topics.depth == "/camera/depth/image"  # type: ignore[attr-defined]
    assert all(np.array_equal(a.depth, b.depth) for a, b in zip(frames, bag, strict=True))


def _png_colour_copy(seq_dir: Path, out: Path, n: int) -> Path:
    """The first ``n`` frames of a TUM folder with its JPEG colour images written as PNG
    (lossless: the decoded pixels). A bag of raw images holds those pixels, and its grey
    image is converted from them; a JPEG folder's grey is the file's own luminance
    (``Frame.luma``), so the PNG copy is the folder that holds what the bag holds."""
    seq = open_sequence(seq_dir)
    rgb_lines, depth_lines = [], []
    for pair in seq.pairs[:n]:
        rgb = cv2.imread(str(pair.rgb_path), cv2.IMREAD_COLOR)
        (out / "rgb").mkdir(parents=True, exist_ok=True)
        (out / "depth").mkdir(exist_ok=True)
        cv2.imwrite(str(out / "rgb" / f"{pair.stem}.png"), rgb)
        (out / "depth" / pair.depth_path.name).write_bytes(pair.depth_path.read_bytes())
        rgb_lines.append(f"{pair.rgb_timestamp:.6f} rgb/{pair.stem}.png")
        depth_lines.append(f"{pair.depth_timestamp:.6f} depth/{pair.depth_path.name}")
    (out / "rgb.txt").write_text("\n".join(rgb_lines) + "\n")
    (out / "depth.txt").write_text("\n".join(depth_lines) + "\n")
    (out / "camera.json").write_bytes((seq_dir / "camera.json").read_bytes())
    return out


@pytest.mark.slow
def test_run_on_a_bag_gives_the_outputs_of_the_folder_run(
    tmp_path: Path, corner: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = _png_colour_copy(corner, tmp_path / "png", 12)
    frames = list(open_sequence(folder))
    bag = write_bag(frames, tmp_path / "c.bag", "ros1")
    a, b = tmp_path / "a", tmp_path / "b"
    common = ["--max-frames", "12", "--label-every", "4", "--quiet"]
    assert main(["run", str(folder), "--out", str(a), *common]) == 0
    assert main(["run", str(bag), "--out", str(b), *common]) == 0
    capsys.readouterr()
    for kind in ("plane", "scene"):
        names = sorted(p.name for p in (a / "labels" / kind).iterdir())
        assert names == sorted(p.name for p in (b / "labels" / kind).iterdir()) and names
        for n in names:
            assert np.array_equal(
                read_label_png(a / "labels" / kind / n), read_label_png(b / "labels" / kind / n)
            )
    assert (a / "trajectory.txt").read_text() == (b / "trajectory.txt").read_text()
    da = json.loads((a / "interpretation.json").read_text())
    db = json.loads((b / "interpretation.json").read_text())
    assert da["walls"] == db["walls"] and da["clutter"] == db["clutter"]


# ---------------------------------------------------------------------------- encodings

W, H = 16, 12
CAM = CameraIntrinsics(W, H, 20.0, 20.0, 7.5, 5.5, 1000.0)


def _bag(path: Path, rgb: tuple[str, object], depth: tuple[str, object], info: bool = True) -> Path:
    """A one-frame ROS 1 bag: ``rgb``/``depth`` are (encoding or 'jpeg'/'png', array)."""
    ts = get_typestore(Stores.ROS1_NOETIC)
    t = ts.types
    stamp = t["builtin_interfaces/msg/Time"](sec=5, nanosec=0)
    hdr = t["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id="cam")

    def msg(kind: str, arr: np.ndarray) -> tuple[str, object]:
        if kind in ("jpeg", "png"):
            ok, buf = cv2.imencode("." + kind.replace("jpeg", "jpg"), arr)
            assert ok
            m = t["sensor_msgs/msg/CompressedImage"](header=hdr, format=kind, data=buf.ravel())
            return "sensor_msgs/msg/CompressedImage", m
        flat = np.ascontiguousarray(arr).view(np.uint8).ravel()
        m = t["sensor_msgs/msg/Image"](
            header=hdr,
            height=arr.shape[0],
            width=arr.shape[1],
            encoding=kind,
            is_bigendian=0,
            step=flat.size // arr.shape[0],
            data=flat,
        )
        return "sensor_msgs/msg/Image", m

    with Writer1(path) as w:
        for topic, (kind, arr) in (("/cam/color/image", rgb), ("/cam/depth/image", depth)):
            typ, m = msg(kind, np.asarray(arr))
            c = w.add_connection(topic, typ, typestore=ts)
            w.write(c, 5_000_000_000, ts.serialize_ros1(m, typ))
        if info:
            k = np.array([CAM.fx, 0, CAM.cx, 0, CAM.fy, CAM.cy, 0, 0, 1.0])
            roi = t["sensor_msgs/msg/RegionOfInterest"](
                x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
            )
            ci = t["sensor_msgs/msg/CameraInfo"](
                header=hdr,
                height=H,
                width=W,
                distortion_model="plumb_bob",
                D=np.zeros(5),
                K=k,
                R=np.eye(3).ravel(),
                P=np.zeros(12),
                binning_x=0,
                binning_y=0,
                roi=roi,
            )
            c = w.add_connection(
                "/cam/color/camera_info", "sensor_msgs/msg/CameraInfo", typestore=ts
            )
            w.write(c, 5_000_000_000, ts.serialize_ros1(ci, "sensor_msgs/msg/CameraInfo"))
    return path


RGB = np.random.default_rng(0).integers(0, 255, (H, W, 3), dtype=np.uint8)
MM = np.random.default_rng(1).integers(300, 5000, (H, W)).astype(np.uint16)


def test_a_jpeg_compressed_colour_message_gives_its_own_luminance(tmp_path: Path) -> None:
    """As a JPEG file of a folder does (``Frame.luma``): the same grey for the same bytes."""
    smooth = cv2.GaussianBlur(RGB, (0, 0), 2.0)
    bag = open_bag(_bag(tmp_path / "j.bag", ("jpeg", smooth), ("16UC1", MM)))
    frame = bag.read(0)
    ok, buf = cv2.imencode(".jpg", smooth)
    assert ok and frame.luma is not None
    assert np.array_equal(frame.grey, cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE))
    raw = open_bag(_bag(tmp_path / "r.bag", ("rgb8", RGB), ("16UC1", MM))).read(0)
    assert raw.luma is None
    assert np.array_equal(raw.grey, cv2.cvtColor(RGB, cv2.COLOR_RGB2GRAY))


@pytest.mark.parametrize(
    "kind,arr,expect",
    [
        ("rgb8", RGB, RGB),
        ("bgr8", RGB[:, :, ::-1], RGB),
        ("mono8", RGB[:, :, 0], np.repeat(RGB[:, :, :1], 3, axis=2)),
        ("png", RGB[:, :, ::-1], RGB),  # CompressedImage (OpenCV encodes BGR)
    ],
)
def test_colour_encodings_decode_to_rgb(
    tmp_path: Path, kind: str, arr: np.ndarray, expect: np.ndarray
) -> None:
    bag = open_bag(_bag(tmp_path / "e.bag", (kind, arr), ("16UC1", MM)))
    frame = bag.read(0)
    assert frame.camera.matrix().tolist() == CAM.matrix().tolist()
    assert np.array_equal(frame.rgb, expect)


@pytest.mark.parametrize(
    "kind,arr",
    [("16UC1", MM), ("32FC1", MM.astype(np.float32) / 1000), ("png", MM)],
)
def test_depth_encodings_decode_to_metres(tmp_path: Path, kind: str, arr: np.ndarray) -> None:
    bag = open_bag(_bag(tmp_path / "d.bag", ("rgb8", RGB), (kind, arr)))
    depth = bag.read(0).depth
    assert depth.dtype == np.float32
    assert np.allclose(depth, MM / 1000.0, atol=1e-6)


def test_32fc1_nan_and_negative_are_no_reading(tmp_path: Path) -> None:
    d = MM.astype(np.float32) / 1000
    d[0, 0], d[1, 1], d[2, 2] = np.nan, -1.0, np.inf
    depth = open_bag(_bag(tmp_path / "n.bag", ("rgb8", RGB), ("32FC1", d))).read(0).depth
    assert depth[0, 0] == depth[1, 1] == depth[2, 2] == 0.0 and depth[3, 3] > 0


# ---------------------------------------------------------------------------- bad bags


def _one_error_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0]
    return err[0]


def test_a_truncated_bag_is_one_line(
    tmp_path: Path, corner: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = write_bag(itertools.islice(open_sequence(corner), 3), tmp_path / "t.bag", "ros1")
    data = bag.read_bytes()
    bag.write_bytes(data[: len(data) // 2])
    assert main(["run", str(bag), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    line = _one_error_line(capsys)
    assert str(bag) in line and ("corrupt" in line or "truncated" in line)
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    assert main(["info", str(junk)]) == 2
    assert str(junk) in _one_error_line(capsys)


def test_a_missing_topic_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = _bag(tmp_path / "m.bag", ("rgb8", RGB), ("16UC1", MM))
    code = main(["run", str(bag), "--out", str(tmp_path / "o"), "--rgb-topic", "/nope"])
    assert code == 2
    line = _one_error_line(capsys)
    assert str(bag) in line and "/nope" in line and "/cam/color/image" in line


def test_an_unsupported_encoding_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = _bag(tmp_path / "u.bag", ("rgb8", RGB), ("8UC1", MM.astype(np.uint8)))
    assert main(["info", str(bag)]) == 2
    line = _one_error_line(capsys)
    assert str(bag) in line and "'8UC1'" in line and "unsupported depth encoding" in line


def test_no_camera_info_needs_camera(tmp_path: Path) -> None:
    path = _bag(tmp_path / "c.bag", ("rgb8", RGB), ("16UC1", MM), info=False)
    with pytest.raises(InputError, match="--camera"):
        open_bag(path)
    cam = tmp_path / "camera.json"
    cam.write_text(
        json.dumps(
            {"width": W, "height": H, "fx": 30, "fy": 30, "cx": 8, "cy": 6, "depth_scale": 1000}
        )
    )
    assert open_bag(path, camera=str(cam)).camera.fx == 30


def test_topic_options_on_a_folder_are_an_error(
    tmp_path: Path, corner: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["run", str(corner), "--out", str(tmp_path / "o"), "--rgb-topic", "/x"])
    assert code == 2
    assert "--rgb-topic" in _one_error_line(capsys)


def test_info_lists_topics_types_and_rates(
    tmp_path: Path, corner: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = write_bag(itertools.islice(open_sequence(corner), 6), tmp_path / "i.bag", "ros1")
    assert main(["info", str(bag), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    topics = {t["topic"]: t for t in info["topics"]}
    assert topics["/camera/rgb/image_color"]["type"] == "sensor_msgs/msg/Image"
    assert topics["/camera/rgb/image_color"]["messages"] == 6
    assert topics["/camera/depth/image"]["rate_hz"] == pytest.approx(15.0, rel=1e-3)
    assert info["frames"] == 6 and info["rgb_topic"] == "/camera/rgb/image_color"


def test_track_on_a_bag_gives_the_trajectory_of_the_folder(
    tmp_path: Path, corner: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = _png_colour_copy(corner, tmp_path / "png", 6)
    bag = write_bag(open_sequence(folder), tmp_path / "k.mcap", "mcap")
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["track", str(folder), "--out", str(a), "--frames", "6", "--quiet"]) == 0
    assert main(["track", str(bag), "--out", str(b), "--quiet"]) == 0
    capsys.readouterr()
    assert (a / "trajectory.txt").read_text() == (b / "trajectory.txt").read_text()

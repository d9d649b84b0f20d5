from pathlib import Path

import numpy as np
import pytest

from psmscene.errors import InputError
from psmscene.io.ply import read_ply, write_ply


def _cloud(n: int = 500) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    pts = rng.uniform(-5, 5, (n, 3)).astype(np.float32)
    cols = rng.integers(0, 256, (n, 3), dtype=np.uint8)
    return pts, cols


def test_round_trip_with_and_without_colours(tmp_path: Path) -> None:
    pts, cols = _cloud()
    write_ply(tmp_path / "c.ply", pts, cols)
    got_pts, got_cols = read_ply(tmp_path / "c.ply")
    assert got_pts.dtype == np.float32 and np.array_equal(got_pts, pts)
    assert got_cols is not None and np.array_equal(got_cols, cols)
    write_ply(tmp_path / "p.ply", pts.astype(np.float64))
    got_pts, got_cols = read_ply(tmp_path / "p.ply")
    assert got_cols is None and np.array_equal(got_pts, pts)
    # binary little-endian float32 xyz + uchar rgb: 15 bytes per vertex after the header
    raw = (tmp_path / "c.ply").read_bytes()
    header, body = raw.split(b"end_header\n", 1)
    assert b"format binary_little_endian 1.0" in header and len(body) == 15 * len(pts)
    assert not list(tmp_path.glob(".*tmp*"))  # atomic writer left no temporary


def test_empty_cloud(tmp_path: Path) -> None:
    write_ply(tmp_path / "e.ply", np.zeros((0, 3)), np.zeros((0, 3), np.uint8))
    pts, cols = read_ply(tmp_path / "e.ply")
    assert pts.shape == (0, 3) and cols is not None and cols.shape == (0, 3)


def test_reads_ascii_and_big_endian_files(tmp_path: Path) -> None:
    ascii_ply = (
        "ply\nformat ascii 1.0\ncomment other tool\nelement vertex 2\n"
        "property double x\nproperty double y\nproperty double z\nproperty float nx\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\n"
        "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "1.5 2 3 0 255 0 10\n-1 -2 -3.25 1 1 2 3\n3 0 1 1\n"
    )
    (tmp_path / "a.ply").write_text(ascii_ply)
    pts, cols = read_ply(tmp_path / "a.ply")
    assert pts.dtype == np.float64
    assert np.array_equal(pts, [[1.5, 2, 3], [-1, -2, -3.25]])
    assert cols is not None and cols.tolist() == [[255, 0, 10], [1, 2, 3]]
    body = np.array([(1.0, 2.0, 3.0), (4.0, 5.0, 6.0)], dtype=">f4").tobytes()
    header = b"ply\nformat binary_big_endian 1.0\nelement vertex 2\n"
    header += b"property float x\nproperty float y\nproperty float z\nend_header\n"
    (tmp_path / "b.ply").write_bytes(header + body)
    pts, cols = read_ply(tmp_path / "b.ply")
    assert cols is None and pts.tolist() == [[1, 2, 3], [4, 5, 6]]


@pytest.mark.parametrize(
    ("content", "pattern"),
    [
        (None, "no such PLY file"),
        (b"not a ply file", "not a PLY file"),
        (b"ply\nformat binary_little_endian 1.0\nelement vertex 3\n", "no end_header"),
        (b"ply\nformat ascii 1.0\nelement face 0\nend_header\n", "no vertex element"),
        (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n", "'y'"),
        (
            b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
            b"property float z\nend_header\n1 a 3\n",
            "not a number",
        ),
        (b"ply\nformat ascii 1.0\nelement vertex x\nend_header\n", "header line 3"),
        (b"ply\nformat weird 1.0\nelement vertex 1\nend_header\n", "unsupported PLY format"),
    ],
)
def test_bad_file_is_input_error(tmp_path: Path, content: bytes | None, pattern: str) -> None:
    p = tmp_path / "bad.ply"
    if content is not None:
        p.write_bytes(content)
    with pytest.raises(InputError, match=pattern) as info:
        read_ply(p)
    assert "bad.ply" in str(info.value) and "\n" not in str(info.value)


def test_truncated_binary_is_input_error(tmp_path: Path) -> None:
    pts, cols = _cloud(10)
    write_ply(tmp_path / "t.ply", pts, cols)
    raw = (tmp_path / "t.ply").read_bytes()
    (tmp_path / "t.ply").write_bytes(raw[:-7])
    with pytest.raises(InputError, match="truncated PLY: 10 vertices"):
        read_ply(tmp_path / "t.ply")


def test_writer_rejects_bad_arrays(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        write_ply(tmp_path / "x.ply", np.zeros((4, 2)))
    with pytest.raises(ValueError, match="uint8"):
        write_ply(tmp_path / "x.ply", np.zeros((2, 3)), np.full((2, 3), 300))
    assert not (tmp_path / "x.ply").exists()


def test_open3d_reads_our_file(tmp_path: Path) -> None:
    o3d = pytest.importorskip("open3d")
    pts, cols = _cloud()
    write_ply(tmp_path / "c.ply", pts, cols)
    cloud = o3d.io.read_point_cloud(str(tmp_path / "c.ply"))
    assert np.allclose(np.asarray(cloud.points), pts)
    assert np.allclose(np.asarray(cloud.colors), cols / 255.0)

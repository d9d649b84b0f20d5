"""map.png drawn with OpenCV: walls, endpoints by type, clutter, path, legend, equal axes."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np

from psmscene.mapplot import (
    CLUTTER_COLOUR,
    ENDPOINT_COLOURS,
    WALL_COLOUR,
    bgr,
    draw_map,
    nice_ticks,
    render_map,
)
from psmscene.psm.model import EndpointType, PSMHypothesis, Wall


def _room() -> PSMHypothesis:
    d, o, i = EndpointType.DIHEDRAL, EndpointType.OCCLUDING, EndpointType.INDEFINITE
    return PSMHypothesis(
        0,
        walls=[
            Wall.through(0, np.array([4.0, -2.0]), np.array([4.0, 2.0]), d, i),
            Wall.through(1, np.array([4.0, -2.0]), np.array([0.0, -2.0]), d, o),
        ],
    )


def _count(img: np.ndarray, colour: tuple[int, int, int], tol: int = 12) -> int:
    return int(np.count_nonzero((np.abs(img.astype(int) - colour) <= tol).all(axis=2)))


def test_the_map_shows_walls_endpoints_clutter_and_path() -> None:
    rng = np.random.default_rng(0)
    clutter = np.column_stack(
        [rng.uniform(1.5, 2.5, 3000), rng.uniform(-1, 0, 3000), np.ones(3000)]
    )
    path = np.column_stack([np.linspace(0, 2, 50), np.zeros(50)])
    img = render_map(_room(), path, clutter, title="room: 2 walls")
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert _count(img, bgr(WALL_COLOUR)) > 500  # two walls, 3 px wide
    for t in (EndpointType.DIHEDRAL, EndpointType.OCCLUDING, EndpointType.INDEFINITE):
        assert _count(img, bgr(ENDPOINT_COLOURS[t]), 20) > 40  # map and legend markers
    # clutter dots: blends of the clutter colour with white
    reddish = (img[..., 2] > 200) & (img[..., 1] < 200) & (img[..., 0] < 200)
    assert np.count_nonzero(reddish) > 300
    assert _count(img, (0, 0, 0), 30) > 500  # path, frame, text


def test_equal_axes_a_square_looks_square() -> None:
    sq = [np.array(p, float) for p in ((0, 0), (3, 0), (3, 3), (0, 3))]
    walls = [Wall.through(k, sq[k], sq[(k + 1) % 4]) for k in range(4)]
    img = render_map(PSMHypothesis(0, walls=walls), np.zeros((0, 2)), np.zeros((0, 3)))
    ys, xs = np.nonzero((np.abs(img.astype(int) - bgr(WALL_COLOUR)) <= 12).all(axis=2))
    width, height = xs.max() - xs.min(), ys.max() - ys.min()
    assert abs(width - height) <= 2


def test_the_map_is_cropped_and_a_wide_map_is_short() -> None:
    wide = PSMHypothesis(0, walls=[Wall.through(0, np.array([0.0, 1.0]), np.array([20.0, 1.0]))])
    img = render_map(wide, np.zeros((0, 2)), np.zeros((0, 3)))
    assert img.shape[1] > img.shape[0]
    assert img.shape[0] < 400 and img.shape[1] < 1100
    # cropped: the border rows and columns are white, the ink is within a few pixels of them
    assert (img[0] == 255).all() and (img[-1] == 255).all()
    ink = np.nonzero((img < 250).any(axis=2))
    assert ink[0].min() <= 12 and ink[1].min() <= 12
    assert img.shape[0] - ink[0].max() <= 12 and img.shape[1] - ink[1].max() <= 12


def test_empty_model_no_clutter_and_non_ascii_title(tmp_path: Path) -> None:
    out = tmp_path / "map.png"
    draw_map(out, PSMHypothesis(0, walls=[]), np.zeros((0, 2)), np.zeros((0, 3)), title="ré ☃")
    img = cv2.imread(str(out))
    assert img is not None and img.shape[0] > 100 and img.shape[1] > 100
    assert not list(tmp_path.glob(".*tmp*"))  # written atomically: no temporary left


def test_truth_is_drawn_in_grey_under_the_walls() -> None:
    truth = PSMHypothesis(0, walls=[Wall.through(0, np.array([1.0, 3.0]), np.array([5.0, 3.0]))])
    img = render_map(_room(), np.zeros((0, 2)), np.zeros((0, 3)), truth=truth)
    grey = (np.abs(img.astype(int) - 204) <= 6).all(axis=2)  # 0.6 grey at alpha 0.5 on white
    assert np.count_nonzero(grey) > 200


def test_many_clutter_points_are_subsampled() -> None:
    pts = np.random.default_rng(1).uniform(0, 3, (50000, 3))
    a = render_map(_room(), np.zeros((0, 2)), pts, max_clutter_points=1000)
    b = render_map(_room(), np.zeros((0, 2)), pts, max_clutter_points=40000)
    red = bgr(CLUTTER_COLOUR)
    assert _count(a, red, 60) < _count(b, red, 60)


def test_nice_ticks() -> None:
    assert np.allclose(nice_ticks(-0.5, 5.7, 700), np.arange(0, 6))
    t = nice_ticks(-2.3, 2.3, 700)
    assert np.allclose(np.diff(t), 0.5) and t[0] >= -2.3 and t[-1] <= 2.3
    assert len(nice_ticks(0, 100, 700)) >= 3


def test_drawing_the_map_does_not_import_matplotlib(tmp_path: Path) -> None:
    code = (
        "import sys, numpy as np\n"
        "from psmscene.mapplot import draw_map\n"
        "from psmscene.psm.model import PSMHypothesis\n"
        f"draw_map({str(tmp_path / 'm.png')!r}, PSMHypothesis(0, walls=[]), np.zeros((3, 2)), "
        "np.ones((5, 3)))\n"
        "assert 'matplotlib' not in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)

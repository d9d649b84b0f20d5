"""Surface normals of an organised point cloud by the integral-image method (paper II-A).

Holz et al. 2011 ("Real-time plane segmentation using RGB-D cameras"): average the 3-D
points over a box window (a box filter is an integral-image sum), take the smoothed
horizontal and vertical tangents between the window means left/right and above/below a
pixel, and their cross product is the normal. Two guards keep the normals honest:

* invalid depth (z = 0) is left out of the averages by dividing the box sums of the
  points by the box count of valid pixels, so a hole does not drag its neighbours to 0;
* no normal is given where the support of the tangents spans a depth discontinuity
  (neighbours whose depths differ by more than ``depth_jump`` times the depth), so an
  occluding edge does not produce a fake slanted surface.

The window is fixed on the grid that is passed in (the ground stage uses a coarse grid).
"""

from __future__ import annotations

import cv2
import numpy as np

from psmscene.jit import nb


def integral_normals(
    points: np.ndarray, window: int, min_valid: float = 0.5, depth_jump: float = 0.1
) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (h, w, 3) float32 and their validity (h, w) bool for (h, w, 3) points.

    ``window`` is the half-size r of the (2r+1)^2 box and the tangent step: the horizontal
    tangent at (i, j) is mean(i, j+r) - mean(i, j-r), the vertical one mean(i+r, j) -
    mean(i-r, j). Normals point towards the camera (n . p < 0). A normal is valid where the
    pixel has depth, each of the four box windows holds at least ``min_valid`` valid depths,
    and no depth discontinuity lies within the 2r+1 box around the four sample points.
    """
    pts = np.ascontiguousarray(points, dtype=np.float32)
    h, w = pts.shape[:2]
    r = int(window)
    normals = np.zeros((h, w, 3), np.float32)
    ok = np.zeros((h, w), bool)
    if r < 1 or h <= 2 * r or w <= 2 * r:
        return normals, ok
    x, y, z = cv2.split(pts)
    valid = z > 0
    valid8 = valid.view(np.uint8)

    # Box sums over valid pixels (integral-image sums), normalised by the valid count.
    size = 2 * r + 1
    box = (size, size)
    border = cv2.BORDER_CONSTANT
    count = cv2.boxFilter(valid8, cv2.CV_32F, box, normalize=False, borderType=border)
    inv = 1.0 / np.maximum(count, np.float32(1.0))
    mx, my, mz = (
        cv2.boxFilter(c * valid, -1, box, normalize=False, borderType=border) * inv
        for c in (x, y, z)
    )
    enough = count >= np.float32(min_valid * size * size)

    # Depth discontinuities between 4-neighbours, spread over the tangents' support.
    dz_h = np.abs(z[:, 1:] - z[:, :-1])
    dz_v = np.abs(z[1:, :] - z[:-1, :])
    jh = dz_h > np.float32(depth_jump) * np.minimum(z[:, 1:], z[:, :-1])
    jv = dz_v > np.float32(depth_jump) * np.minimum(z[1:, :], z[:-1, :])
    jh &= valid[:, 1:] & valid[:, :-1]
    jv &= valid[1:, :] & valid[:-1, :]
    jump = np.zeros((h, w), np.uint8)
    jump[:, 1:] |= jh
    jump[:, :-1] |= jh
    jump[1:, :] |= jv
    jump[:-1, :] |= jv
    reach = 4 * r + 1
    near_jump = cv2.dilate(jump, np.ones((reach, reach), np.uint8))

    # Tangents on the interior, where all four sample windows exist: centre (i, j) uses
    # the window means at (i, j +- r) and (i +- r, j).
    _tangent_normals(x, y, z, mx, my, mz, enough, valid, near_jump, r, normals, ok)
    return normals, ok


@nb.njit(cache=True)
def _tangent_normals(
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray,
    mx: np.ndarray,
    my: np.ndarray,
    mz: np.ndarray,
    enough: np.ndarray,
    valid: np.ndarray,
    near_jump: np.ndarray,
    r: int,
    normals: np.ndarray,
    ok: np.ndarray,
) -> None:
    """Into ``normals`` / ``ok`` on the interior (r from each border): the cross product of
    the vertical and horizontal tangents between the window means, unit, towards the
    camera; zero where the four windows, the pixel's depth or the absence of a jump fail
    (float32 throughout, each operation as the vectorised form had it)."""
    h, w = z.shape
    one = np.float32(1.0)
    tiny = np.float32(1e-12)
    for i in range(r, h - r):
        for j in range(r, w - r):
            thx = mx[i, j + r] - mx[i, j - r]
            thy = my[i, j + r] - my[i, j - r]
            thz = mz[i, j + r] - mz[i, j - r]
            tvx = mx[i + r, j] - mx[i - r, j]
            tvy = my[i + r, j] - my[i - r, j]
            tvz = mz[i + r, j] - mz[i - r, j]
            nx = tvy * thz - tvz * thy
            ny = tvz * thx - tvx * thz
            nz = tvx * thy - tvy * thx
            norm = np.sqrt(nx * nx + ny * ny + nz * nz)
            facing = nx * x[i, j] + ny * y[i, j] + nz * z[i, j]
            scale = (-one if facing > 0 else one) / max(norm, tiny)
            good = (
                enough[i, j - r]
                and enough[i, j + r]
                and enough[i - r, j]
                and enough[i + r, j]
                and valid[i, j]
                and near_jump[i, j] == 0
                and norm > 0
            )
            scale = scale * (one if good else np.float32(0.0))
            normals[i, j, 0] = nx * scale
            normals[i, j, 1] = ny * scale
            normals[i, j, 2] = nz * scale
            ok[i, j] = good

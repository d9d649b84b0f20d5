"""Small geometry helpers shared by every stage: map lines, SE(2) poses, rigid transforms.

Conventions (DESIGN.md): camera frame x right, y down, z forward; local and world frames
have the ground plane at z = 0 with z up. A line on the ground-plane map is
``x cos(alpha) + y sin(alpha) = d`` with ``alpha`` in (-pi/2, pi/2] (paper eq. 1, 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

HALF_PI = math.pi / 2.0


def normalize_line(alpha: float, d: float) -> tuple[float, float]:
    """Return the same line with ``alpha`` in (-pi/2, pi/2]; flips the sign of ``d`` if needed."""
    a = math.remainder(alpha, 2.0 * math.pi)  # in [-pi, pi]
    if a > HALF_PI:
        a -= math.pi
        d = -d
    elif a <= -HALF_PI:
        a += math.pi
        d = -d
    return a, d


def line_normal(alpha: float) -> np.ndarray:
    """Unit normal (cos alpha, sin alpha) of a map line."""
    return np.array([math.cos(alpha), math.sin(alpha)])


def line_direction(alpha: float) -> np.ndarray:
    """Unit direction (-sin alpha, cos alpha) along a map line; positive along-line coordinate."""
    return np.array([-math.sin(alpha), math.cos(alpha)])


def line_through(p1: np.ndarray, p2: np.ndarray) -> tuple[float, float]:
    """The normalised (alpha, d) of the map line through two distinct points."""
    dx, dy = float(p2[0] - p1[0]), float(p2[1] - p1[1])
    alpha = math.atan2(dx, -dy)  # normal is perpendicular to (dx, dy)
    d = p1[0] * math.cos(alpha) + p1[1] * math.sin(alpha)
    return normalize_line(alpha, float(d))


def angle_difference(a1: float, a2: float) -> float:
    """Unsigned difference of two line orientations, in [0, pi/2] (lines are undirected)."""
    diff = abs(math.remainder(a1 - a2, math.pi))
    return diff


def signed_distance(alpha: float, d: float, points: np.ndarray) -> np.ndarray:
    """Signed distance of (N, 2) map points to the line (positive on the normal's side)."""
    pts = np.asarray(points, dtype=np.float64)
    return pts[..., 0] * math.cos(alpha) + pts[..., 1] * math.sin(alpha) - d


def along_line(alpha: float, d: float, points: np.ndarray) -> np.ndarray:
    """Along-line coordinate t of (N, 2) points: ``p = d n + t u`` with u = line_direction."""
    pts = np.asarray(points, dtype=np.float64)
    return -pts[..., 0] * math.sin(alpha) + pts[..., 1] * math.cos(alpha)


def point_on_line(alpha: float, d: float, t: float | np.ndarray) -> np.ndarray:
    """Map point(s) at along-line coordinate ``t``."""
    t_arr = np.asarray(t, dtype=np.float64)
    n = line_normal(alpha)
    u = line_direction(alpha)
    return d * n + t_arr[..., None] * u


def intersect_lines(a1: float, d1: float, a2: float, d2: float) -> np.ndarray | None:
    """Intersection point of two map lines, or None if they are (nearly) parallel."""
    c1, s1, c2, s2 = math.cos(a1), math.sin(a1), math.cos(a2), math.sin(a2)
    det = c1 * s2 - s1 * c2
    if abs(det) < 1e-9:
        return None
    return np.array([(d1 * s2 - s1 * d2) / det, (c1 * d2 - d1 * c2) / det])


def transform_line(alpha: float, d: float, pose: Pose2) -> tuple[float, float]:
    """Express a line given in the frame of ``pose`` (local) in the parent (world) frame."""
    a_world = alpha + pose.theta
    n_world = np.array([math.cos(a_world), math.sin(a_world)])
    d_world = d + float(n_world @ np.array([pose.x, pose.y]))
    return normalize_line(a_world, d_world)


@dataclass(frozen=True, slots=True)
class Pose2:
    """A planar pose (x, y, theta): the robot's local frame in the world frame (paper II-B).

    ``world_point = R(theta) @ local_point + (x, y)``.
    """

    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0

    @staticmethod
    def identity() -> Pose2:
        return Pose2(0.0, 0.0, 0.0)

    @staticmethod
    def from_matrix(m: np.ndarray) -> Pose2:
        """From a 3x3 homogeneous SE(2) matrix."""
        return Pose2(float(m[0, 2]), float(m[1, 2]), math.atan2(float(m[1, 0]), float(m[0, 0])))

    def matrix(self) -> np.ndarray:
        """The 3x3 homogeneous SE(2) matrix."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        return np.array([[c, -s, self.x], [s, c, self.y], [0.0, 0.0, 1.0]])

    def matrix4(self) -> np.ndarray:
        """The 4x4 rigid transform in 3D: rotation about z, translation in x-y."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        m = np.eye(4)
        m[:2, :2] = [[c, -s], [s, c]]
        m[0, 3], m[1, 3] = self.x, self.y
        return m

    def compose(self, other: Pose2) -> Pose2:
        """``self * other``: apply ``other`` first, then ``self``."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        return Pose2(
            self.x + c * other.x - s * other.y,
            self.y + s * other.x + c * other.y,
            math.remainder(self.theta + other.theta, 2.0 * math.pi),
        )

    def inverse(self) -> Pose2:
        c, s = math.cos(self.theta), math.sin(self.theta)
        return Pose2(-c * self.x - s * self.y, s * self.x - c * self.y, -self.theta)

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Map (N, 2) or (N, 3) local points into the parent frame (z is unchanged)."""
        pts = np.asarray(points, dtype=np.float64)
        c, s = math.cos(self.theta), math.sin(self.theta)
        out = pts.copy()
        out[..., 0] = c * pts[..., 0] - s * pts[..., 1] + self.x
        out[..., 1] = s * pts[..., 0] + c * pts[..., 1] + self.y
        return out


def rigid_matrix(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """A 4x4 homogeneous transform from a 3x3 rotation and a translation."""
    m = np.eye(4)
    m[:3, :3] = rotation
    m[:3, 3] = translation
    return m


def transform_points(transform: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a 4x4 transform to (..., 3) points."""
    pts = np.asarray(points)
    return pts @ transform[:3, :3].T.astype(pts.dtype) + transform[:3, 3].astype(pts.dtype)


def rotation_to_quaternion(rotation: np.ndarray) -> np.ndarray:
    """(x, y, z, w) unit quaternion of a 3x3 rotation matrix, as
    ``scipy.spatial.transform.Rotation.from_matrix(rotation).as_quat()`` gives it, to the bit:
    the same method (Markley's: from the largest of the diagonal and the trace) with the same
    operations in the same order. A matrix that is not orthonormal within 1e-12 goes to scipy
    (which first makes it orthonormal); importing scipy.spatial costs about 0.1 s, so the
    trajectories of a run do not."""
    m = np.asarray(rotation, dtype=np.float64)
    if m.shape != (3, 3) or not np.all(np.abs(m @ m.T - np.eye(3)) <= 1e-12):
        from scipy.spatial.transform import Rotation  # here: scipy.spatial is slow to import

        return np.asarray(Rotation.from_matrix(m).as_quat(), dtype=np.float64)
    if not np.linalg.det(m) > 0:
        from scipy.spatial.transform import Rotation  # its error for a reflection

        return np.asarray(Rotation.from_matrix(m).as_quat(), dtype=np.float64)
    e = m.tolist()  # Python floats: IEEE double arithmetic, as scipy's compiled loop
    trace = e[0][0] + e[1][1] + e[2][2]
    decision = (e[0][0], e[1][1], e[2][2], trace)
    choice = max(range(4), key=lambda k: (decision[k], -k))  # the first largest, as argmax
    q = [0.0, 0.0, 0.0, 0.0]
    if choice != 3:
        i = choice
        j = (i + 1) % 3
        k = (j + 1) % 3
        q[i] = 1 - trace + 2 * e[i][i]
        q[j] = e[j][i] + e[i][j]
        q[k] = e[k][i] + e[i][k]
        q[3] = e[k][j] - e[j][k]
    else:
        q[0] = e[2][1] - e[1][2]
        q[1] = e[0][2] - e[2][0]
        q[2] = e[1][0] - e[0][1]
        q[3] = 1 + trace
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return np.array([c / norm for c in q], dtype=np.float64)


def quaternion_to_rotation(quat: np.ndarray) -> np.ndarray:
    """3x3 rotation of an (x, y, z, w) quaternion (normalised first), as
    ``Rotation.from_quat(quat).as_matrix()`` gives it, to the bit; a zero or non-finite
    quaternion goes to scipy (for its error)."""
    v = np.asarray(quat, dtype=np.float64).reshape(-1).tolist()
    if len(v) != 4 or not all(math.isfinite(c) for c in v):
        from scipy.spatial.transform import Rotation

        return np.asarray(Rotation.from_quat(quat).as_matrix(), dtype=np.float64)
    norm = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2] + v[3] * v[3])
    if not norm > 0:
        from scipy.spatial.transform import Rotation

        return np.asarray(Rotation.from_quat(quat).as_matrix(), dtype=np.float64)
    x, y, z, w = (c / norm for c in v)
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    return np.array(
        [
            [x2 - y2 - z2 + w2, 2 * (xy - zw), 2 * (xz + yw)],
            [2 * (xy + zw), -x2 + y2 - z2 + w2, 2 * (yz - xw)],
            [2 * (xz - yw), 2 * (yz + xw), -x2 - y2 + z2 + w2],
        ],
        dtype=np.float64,
    )


def matrix_to_tum(transform: np.ndarray) -> tuple[float, ...]:
    """(tx, ty, tz, qx, qy, qz, qw) of a 4x4 transform, Hamilton quaternion as TUM writes it."""
    q = rotation_to_quaternion(transform[:3, :3])  # x, y, z, w
    if q[3] < 0:
        q = -q
    t = transform[:3, 3]
    return (
        float(t[0]),
        float(t[1]),
        float(t[2]),
        float(q[0]),
        float(q[1]),
        float(q[2]),
        float(q[3]),
    )


def tum_to_matrix(values: np.ndarray) -> np.ndarray:
    """4x4 transform from (tx, ty, tz, qx, qy, qz, qw)."""
    v = np.asarray(values, dtype=np.float64)
    return rigid_matrix(quaternion_to_rotation(v[3:7]), v[:3])

import math

import numpy as np

from psmscene.geometry import (
    Pose2,
    along_line,
    angle_difference,
    intersect_lines,
    line_through,
    matrix_to_tum,
    normalize_line,
    point_on_line,
    signed_distance,
    transform_line,
    tum_to_matrix,
)


def test_normalize_line_keeps_the_line() -> None:
    rng = np.random.default_rng(0)
    for _ in range(200):
        alpha, d = rng.uniform(-10, 10), rng.uniform(-5, 5)
        a2, d2 = normalize_line(alpha, d)
        assert -math.pi / 2 < a2 <= math.pi / 2
        p = point_on_line(alpha, d, rng.uniform(-3, 3))
        assert abs(signed_distance(a2, d2, p[None])[0]) < 1e-9


def test_line_through_and_along_line() -> None:
    p1, p2 = np.array([1.0, 2.0]), np.array([3.0, -1.0])
    a, d = line_through(p1, p2)
    assert np.allclose(signed_distance(a, d, np.stack([p1, p2])), 0.0)
    t = along_line(a, d, np.stack([p1, p2]))
    assert np.allclose(point_on_line(a, d, t), np.stack([p1, p2]))


def test_transform_line_matches_point_transform() -> None:
    rng = np.random.default_rng(1)
    for _ in range(100):
        pose = Pose2(*rng.uniform(-3, 3, 2), rng.uniform(-math.pi, math.pi))
        a, d = normalize_line(rng.uniform(-2, 2), rng.uniform(-3, 3))
        pts = point_on_line(a, d, rng.uniform(-2, 2, 5))
        aw, dw = transform_line(a, d, pose)
        assert np.allclose(signed_distance(aw, dw, pose.apply(pts)), 0.0, atol=1e-9)


def test_pose_compose_inverse() -> None:
    a = Pose2(1.0, 2.0, 0.3)
    b = Pose2(-0.5, 0.2, -1.1)
    assert np.allclose(a.compose(b).matrix(), a.matrix() @ b.matrix())
    assert np.allclose(a.compose(a.inverse()).matrix(), np.eye(3), atol=1e-12)


def test_angle_difference_is_undirected() -> None:
    assert angle_difference(math.pi / 2 - 0.01, -math.pi / 2 + 0.01) < 0.021
    assert math.isclose(angle_difference(0.0, math.pi / 2), math.pi / 2)


def test_intersection_and_tum_round_trip() -> None:
    p = intersect_lines(0.0, 1.0, math.pi / 2, 2.0)
    assert p is not None and np.allclose(p, [1.0, 2.0])
    assert intersect_lines(0.2, 1.0, 0.2, 3.0) is None
    m = Pose2(0.3, -0.4, 0.7).matrix4()
    m[2, 3] = 0.8
    assert np.allclose(tum_to_matrix(np.array(matrix_to_tum(m))), m)


def test_quaternions_are_scipys_to_the_bit() -> None:
    from scipy.spatial.transform import Rotation

    from psmscene.geometry import quaternion_to_rotation, rotation_to_quaternion

    mats = list(Rotation.random(2000, random_state=3).as_matrix())
    mats += [np.eye(3), np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])]
    for th in np.linspace(-math.pi, math.pi, 101):
        c, s = math.cos(th), math.sin(th)
        mats.append(np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]))
        mats.append(np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]]))
    for m in mats:
        assert np.array_equal(rotation_to_quaternion(m), Rotation.from_matrix(m).as_quat())
    for q in np.random.default_rng(4).normal(size=(2000, 4)):
        assert np.array_equal(quaternion_to_rotation(q), Rotation.from_quat(q).as_matrix())


def test_a_matrix_that_is_not_a_rotation_goes_to_scipy() -> None:
    import pytest
    from scipy.spatial.transform import Rotation

    from psmscene.geometry import rotation_to_quaternion

    skew = np.eye(3) + 1e-6 * np.arange(9.0).reshape(3, 3)  # orthonormalised by scipy
    assert np.array_equal(rotation_to_quaternion(skew), Rotation.from_matrix(skew).as_quat())
    with pytest.raises(ValueError):
        rotation_to_quaternion(np.diag([1.0, 1.0, -1.0]))  # a reflection

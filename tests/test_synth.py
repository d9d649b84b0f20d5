"""Synthetic scenes: world model, scenes, ray casting on known geometry, the sensor model."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from psmscene.errors import ConfigError
from psmscene.frames import CameraIntrinsics, GroundPlane
from psmscene.geometry import Pose2, signed_distance
from psmscene.synth import Mount, SensorModel, Synthesizer, Wall, World, get_scene, scene_names
from psmscene.synth.world import box

EXACT = SensorModel(noise=False, quantise=False, dropouts=False)


def one_wall(distance: float) -> World:
    """A single wall x = distance in front of a camera at the origin looking along +x."""
    wall = Wall.build(0, [((distance, -20.0), (distance, 20.0), "occluding", "occluding")])
    return World((wall,), (), 2.6, "tiles")


CENTRE = CameraIntrinsics(640, 480, 589.0, 589.0, 320.0, 240.0, 5000.0)
# a small camera with the same field of view whose centre pixel (60, 80) is the optical axis
SMALL = CameraIntrinsics(161, 121, 147.25, 147.25, 80.0, 60.0, 5000.0)


# -- the world and the scenes --------------------------------------------------------------


def test_wall_build_sorts_segments_and_rejects_off_line_points() -> None:
    w = Wall.build(
        3,
        [((0, 1), (1, 1), "dihedral", "occluding"), ((4, 1), (2, 1), "dihedral", "occluding")],
    )
    assert (w.alpha, w.d) == pytest.approx((math.pi / 2, 1.0))
    ext = w.extents()
    assert all(a < b for a, b in ext) and ext[0][1] < ext[1][0]  # sorted along the line
    along = {s.start: s.start_type for s in w.segments} | {s.end: s.end_type for s in w.segments}
    assert along == {
        (0.0, 1.0): "dihedral", (1.0, 1.0): "occluding",
        (4.0, 1.0): "dihedral", (2.0, 1.0): "occluding",
    }  # fmt: skip
    with pytest.raises(ValueError, match="not on the wall"):
        Wall.build(
            0,
            [((0, 0), (1, 0), "dihedral", "dihedral"), ((2, 0.1), (3, 0), "dihedral", "dihedral")],
        )


def test_moved_wall_keeps_its_points_on_its_line() -> None:
    w = Wall.build(0, [((1.0, -2.0), (3.0, 2.0), "dihedral", "occluding")])
    pose = Pose2(0.7, -1.2, 2.5)
    m = w.moved(pose)
    assert -math.pi / 2 < m.alpha <= math.pi / 2
    pts = pose.apply(np.array([[1.0, -2.0], [3.0, 2.0], [2.0, 0.0]]))
    assert np.abs(signed_distance(m.alpha, m.d, pts)).max() < 1e-12
    ends = {
        m.segments[0].start: m.segments[0].start_type,
        m.segments[0].end: m.segments[0].end_type,
    }
    assert ends[tuple(pts[1])] == "occluding"


@pytest.mark.parametrize("name", scene_names())
def test_scene_paths_start_at_identity_and_keep_clear_of_clutter(name: str) -> None:
    sc = get_scene(name)
    assert sc.pose(0) == Pose2(0.0, 0.0, 0.0)
    assert 150 <= sc.frames <= 300 and 15 <= sc.rate <= 30
    m = sc.mount
    assert 0.5 <= m.height <= 1.1 and math.radians(5) <= m.pitch <= math.radians(25)
    assert 0 <= m.roll <= math.radians(3)
    xy = np.array([[sc.pose(i).x, sc.pose(i).y] for i in range(sc.frames)])
    for obj in sc.world.clutter:
        assert obj.footprint_distance(xy).min() > 0.4, f"{name}: robot drives into a {obj.kind}"
    for w in sc.world.walls:
        for seg in w.segments:
            a, b = np.array(seg.start), np.array(seg.end)
            t = np.clip((xy - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
            gap = np.linalg.norm(xy - (a + t[:, None] * (b - a)), axis=1).min()
            assert gap > 0.5, f"{name}: robot within {gap:.2f} m of wall {w.id}"
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    assert step.max() < 0.05  # smooth: no jumps between frames


def test_scene_travel_matches_the_paper() -> None:
    assert get_scene("corner").travel == pytest.approx(1.5, abs=0.1)
    assert get_scene("lab").travel == pytest.approx(1.5, abs=0.1)
    assert get_scene("corridor").travel == pytest.approx(5.0, abs=0.2)
    inter = get_scene("intersection")
    assert math.degrees(inter.pose(inter.frames - 1).theta) == pytest.approx(-90.0, abs=1.0)
    assert not get_scene("empty_room").world.clutter
    assert any(obj.kind == "pillar" for obj in inter.world.clutter)
    types = {s.start_type for w in get_scene("corridor").world.walls for s in w.segments}
    assert "occluding" in types  # the doorway


def test_unknown_scene_is_a_one_line_error() -> None:
    with pytest.raises(ConfigError, match="corner, lab, corridor, intersection, empty_room"):
        get_scene("kitchen")


def test_camera_to_world_uses_the_pipeline_ground_convention() -> None:
    sc = get_scene("lab")
    m = sc.mount
    gp = GroundPlane(
        normal_camera=m.normal_camera, height=m.height, mask=np.zeros((0, 0), bool), stride=1
    )
    assert np.allclose(sc.world_from_camera(0), gp.local_from_camera)
    assert gp.pitch == pytest.approx(m.pitch) and gp.roll == pytest.approx(m.roll)


# -- the renderer and the sensor on known geometry -------------------------------------------


def test_centre_pixel_sees_the_wall_at_its_distance() -> None:
    for pitch in (0.0, math.radians(10.0)):
        T = Mount(0.8, pitch, 0.0).local_from_camera
        exact = Synthesizer(one_wall(2.0), SMALL, EXACT).frame(T)
        expected = 2.0 / math.cos(pitch)
        if pitch == 0.0:
            assert exact.depth[60, 80] == np.float32(2.0)  # noise off: exactly
        assert exact.depth[60, 80] == pytest.approx(expected, rel=1e-6)
        assert exact.scene_labels[60, 80] == 100 and exact.plane_labels[60, 80] == 100
        noisy = Synthesizer(one_wall(2.0), SMALL, SensorModel(dropouts=False), seed=3).frame(T, 5)
        assert abs(noisy.depth[60, 80] - expected) <= SensorModel().error_bound(expected)
        assert noisy.depth[60, 80] != exact.depth[60, 80]


def test_ground_depth_matches_the_mount_geometry() -> None:
    h, pitch = 0.9, math.radians(15.0)
    frame = Synthesizer(one_wall(30.0), SMALL, EXACT).frame(Mount(h, pitch, 0.0).local_from_camera)
    for row in (62, 75, 100, 120):
        ry = (row - 60.0) / 147.25
        expected = h / (ry * math.cos(pitch) + math.sin(pitch))
        if expected <= 4.5:
            assert frame.depth[row, 80] == pytest.approx(expected, rel=1e-5)
            assert frame.scene_labels[row, 80] == 1
        else:
            assert frame.depth[row, 80] == 0


def test_axial_noise_matches_the_model() -> None:
    sensor = SensorModel(quantise=False, dropouts=False)
    T = Mount(0.8, 0.0, 0.0).local_from_camera
    frame = Synthesizer(one_wall(2.5), CENTRE, sensor, seed=11).frame(T)
    resid = frame.depth[:400] - 2.5  # rows above the floor line (row ~428) see only the wall
    sigma = 0.0012 + 0.0019 * (2.5 - 0.4) ** 2
    assert resid.std() == pytest.approx(sigma, rel=0.03)
    assert abs(resid.mean()) < 0.05 * sigma
    assert np.abs(resid).max() <= 4 * sigma + 1e-6  # truncated at 4 sigma


def test_quantisation_follows_disparity_steps() -> None:
    sensor = SensorModel(dropouts=False)
    frame = Synthesizer(one_wall(3.0), CENTRE, sensor, seed=1).frame(
        Mount(0.8, 0.0, 0.0).local_from_camera
    )
    z = frame.depth[:400].astype(np.float64)
    k = (1 / 2.85e-3) / z
    assert np.abs(k - np.rint(k)).max() < 1e-3  # every reading sits on a disparity level
    levels = np.unique(np.round(z, 5))
    assert np.diff(levels).min() == pytest.approx(2.85e-3 * 3.0**2, rel=0.05)


def test_out_of_range_depth_is_zero_and_unlabelled() -> None:
    T = Mount(0.8, 0.0, 0.0).local_from_camera
    for d in (0.4, 5.0):
        f = Synthesizer(one_wall(d), SMALL, SensorModel(dropouts=False)).frame(T)
        wall = f.surface == 3  # surface ids: 1 ground, 2 ceiling, 3 the wall
        assert wall.sum() > 5000
        assert (f.depth[wall] == 0).all()
        assert (f.scene_labels[wall] == 0).all() and (f.plane_labels[wall] == 0).all()
    f = Synthesizer(one_wall(2.0), SMALL).frame(T)
    assert ((f.depth == 0) <= (f.scene_labels == 0)).all()  # 0 wherever the depth is 0
    assert ((f.depth == 0) <= (f.plane_labels == 0)).all()
    valid = f.depth[f.depth > 0]
    assert valid.min() >= 0.5 and valid.max() <= 4.5


def test_dropouts_grow_at_grazing_incidence() -> None:
    f = Synthesizer(one_wall(30.0), CENTRE, seed=2).frame(
        Mount(0.5, math.radians(20), 0.0).local_from_camera
    )
    ground = (f.true_depth < 4.3) & (f.surface == 1)
    angle = np.degrees(np.arccos(f.cos_incidence))
    lost = f.depth == 0
    steep, grazing = ground & (angle < 70), ground & (angle > 78)
    assert steep.sum() > 10000 and grazing.sum() > 10000
    assert lost[steep].mean() < 0.03 and lost[grazing].mean() > 0.1


def test_clutter_hides_structure_in_scene_labels_only() -> None:
    world = replace(one_wall(3.0), clutter=(box((2.0, 0.0), (0.4, 0.4), 1.5),))
    f = Synthesizer(world, SMALL, EXACT).frame(Mount(0.8, 0.0, 0.0).local_from_camera)
    assert f.scene_labels[60, 80] == 2 and f.plane_labels[60, 80] == 100
    assert f.depth[60, 80] == pytest.approx(1.8, rel=1e-6)  # front face at x = 1.8


# -- the scenes' clutterness (full renders of the scored frames) -------------------------


@pytest.mark.slow
@pytest.mark.parametrize("name", scene_names())
def test_clutterness_is_near_the_paper(name: str) -> None:
    sc = get_scene(name)
    synth = Synthesizer(sc.world, sc.camera, sc.sensor, 0)
    shares = []
    for i in range(0, sc.frames, 10):
        labels = synth.frame(sc.world_from_camera(i), i).scene_labels
        shares.append(np.count_nonzero(labels == 2) / np.count_nonzero(labels))
    assert np.mean(shares) == pytest.approx(sc.target_clutterness, abs=0.05)


def test_corridor_doorway_shows_ground_and_the_far_wall_comes_into_range() -> None:
    sc = get_scene("corridor")
    synth = Synthesizer(sc.world, sc.camera, sc.sensor, 0)
    far = max((w for w in sc.world.walls if abs(w.alpha) < 0.1), key=lambda w: w.d)  # the end
    first = synth.frame(sc.world_from_camera(0), 0)
    last = synth.frame(sc.world_from_camera(sc.frames - 1), sc.frames - 1)
    assert np.count_nonzero(first.plane_labels == 100 + far.id) == 0
    assert np.count_nonzero(last.plane_labels == 100 + far.id) > 5000
    # through the doorway (a gap in the left wall y = 1): ground beyond the wall's line
    mid = sc.frames * 2 // 5  # the doorway is ahead on the left
    f = synth.frame(sc.world_from_camera(mid), mid)
    rows, cols = np.nonzero(f.scene_labels == 1)
    cam = sc.camera
    z = f.depth[rows, cols]
    pts = np.stack([(cols - cam.cx) / cam.fx * z, (rows - cam.cy) / cam.fy * z, z], axis=1)
    T = sc.world_from_camera(mid)
    world_y = pts @ T[1, :3] + T[1, 3]
    left = next(w for w in sc.world.walls if len(w.segments) == 2)
    side = np.sign(left.d)  # the left wall's line, in the world frame: y ~ d (alpha ~ pi/2)
    assert np.count_nonzero(side * world_y > abs(left.d) + 0.3) > 500

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from psmscene.errors import InputError
from psmscene.evaluation import absolute_trajectory_error, associate_stamps, pooled_ate
from psmscene.io.trajectory import Trajectory


def random_trajectory(rng: np.random.Generator, n: int = 60, dt: float = 1 / 30) -> Trajectory:
    """A wandering, mostly planar robot path with a camera that yaws and bobs a little."""
    stamps = 1000.0 + dt * np.arange(n)
    steps = rng.normal(0.0, 0.05, size=(n, 3)) * [1.0, 1.0, 0.1]
    positions = np.cumsum(steps, axis=0)
    rots = Rotation.from_euler("zyx", rng.normal(0.0, 0.3, size=(n, 3))).as_matrix()
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = rots
    poses[:, :3, 3] = positions
    return Trajectory(stamps, poses)


def rigid(rng: np.random.Generator) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = Rotation.random(random_state=int(rng.integers(1 << 31))).as_matrix()
    m[:3, 3] = rng.normal(0.0, 3.0, size=3)
    return m


def transformed(
    traj: Trajectory, transform: np.ndarray, stamps: np.ndarray | None = None
) -> Trajectory:
    return Trajectory(traj.timestamps.copy() if stamps is None else stamps, transform @ traj.poses)


def test_rigidly_moved_reference_has_zero_ate() -> None:
    rng = np.random.default_rng(0)
    ref = random_trajectory(rng)
    est = transformed(ref, rigid(rng))
    res = absolute_trajectory_error(est, ref)
    assert res.poses == len(ref)
    assert res.rmse < 1e-9
    assert res.max < 1e-9


def test_alignment_recovers_the_transform_and_is_least_squares() -> None:
    rng = np.random.default_rng(1)
    ref = random_trajectory(rng)
    offset = rigid(rng)
    noisy = ref.poses.copy()
    noise = rng.normal(0.0, 0.02, size=(len(ref), 3))
    noisy[:, :3, 3] += noise
    est = transformed(Trajectory(ref.timestamps, noisy), offset)
    res = absolute_trajectory_error(est, ref)
    # the true inverse offset is one candidate alignment: the optimum can only be better
    assert res.rmse <= float(np.sqrt(np.mean(np.sum(noise**2, axis=1)))) + 1e-12
    assert res.rmse > 0.01
    np.testing.assert_allclose(res.alignment @ offset, np.eye(4), atol=0.05)


def test_matches_evo_ape_with_rigid_alignment() -> None:
    pytest.importorskip("evo")
    from evo.core import metrics, sync
    from evo.core.trajectory import PoseTrajectory3D

    def to_evo(t: Trajectory) -> PoseTrajectory3D:
        quat_xyzw = Rotation.from_matrix(t.poses[:, :3, :3]).as_quat()
        return PoseTrajectory3D(
            positions_xyz=t.positions.copy(),
            orientations_quat_wxyz=quat_xyzw[:, [3, 0, 1, 2]],
            timestamps=t.timestamps.copy(),
        )

    for seed in range(5):
        rng = np.random.default_rng(100 + seed)
        ref = random_trajectory(rng, n=80)
        noisy = ref.poses.copy()
        noisy[:, :3, 3] += rng.normal(0.0, 0.03, size=(len(ref), 3))
        jitter = ref.timestamps + rng.uniform(-0.005, 0.005, size=len(ref))
        est = transformed(Trajectory(ref.timestamps, noisy), rigid(rng), stamps=jitter)
        # drop a few estimated poses so association matters
        keep = np.ones(len(est), bool)
        keep[rng.choice(len(est), 7, replace=False)] = False
        est = Trajectory(est.timestamps[keep], est.poses[keep])

        ours = absolute_trajectory_error(est, ref, max_diff=0.02)

        evo_ref, evo_est = sync.associate_trajectories(to_evo(ref), to_evo(est), max_diff=0.02)
        evo_est.align(evo_ref, correct_scale=False)
        ape = metrics.APE(metrics.PoseRelation.translation_part)
        ape.process_data((evo_ref, evo_est))
        stats = ape.get_all_statistics()
        assert ours.poses == evo_ref.num_poses == keep.sum()
        assert ours.rmse == pytest.approx(stats["rmse"], abs=1e-6)
        assert ours.mean == pytest.approx(stats["mean"], abs=1e-6)
        assert ours.median == pytest.approx(stats["median"], abs=1e-6)
        assert ours.max == pytest.approx(stats["max"], abs=1e-6)


def test_association_is_one_to_one_within_max_diff() -> None:
    est = np.array([0.0, 0.004, 0.1, 0.2, 0.5])
    ref = np.array([0.001, 0.105, 0.23, 0.6])
    ie, ir = associate_stamps(est, ref, max_diff=0.02)
    # 0.0 and 0.004 both want 0.001: the closer (0.0) wins; 0.2 -> 0.23 is too far
    assert ie.tolist() == [0, 2]
    assert ir.tolist() == [0, 1]


def test_association_takes_the_nearest_pairs_first_in_unsorted_input() -> None:
    est = np.array([0.3, 0.1, 0.2])
    ref = np.array([0.205, 0.099, 0.31])
    ie, ir = associate_stamps(est, ref, max_diff=0.02)
    assert list(zip(ie.tolist(), ir.tolist(), strict=True)) == [(1, 1), (2, 0), (0, 2)]


def test_too_few_associated_poses_is_a_clear_error() -> None:
    rng = np.random.default_rng(3)
    ref = random_trajectory(rng, n=10)
    far = transformed(ref, np.eye(4), stamps=ref.timestamps + 5.0)
    with pytest.raises(InputError, match="only 0 estimated poses match"):
        absolute_trajectory_error(far, ref)
    two = Trajectory(ref.timestamps[:2], ref.poses[:2])
    with pytest.raises(InputError, match="at least 3"):
        absolute_trajectory_error(two, ref)


def test_pooled_ate_over_sequences() -> None:
    rng = np.random.default_rng(4)
    results = []
    for sigma in (0.01, 0.05):
        ref = random_trajectory(rng, n=40)
        noisy = ref.poses.copy()
        noisy[:, :3, 3] += rng.normal(0.0, sigma, size=(len(ref), 3))
        results.append(absolute_trajectory_error(Trajectory(ref.timestamps, noisy), ref))
    pooled = pooled_ate(results)
    assert pooled is not None
    assert pooled.poses == 80
    expected = np.sqrt((results[0].rmse ** 2 * 40 + results[1].rmse ** 2 * 40) / 80)
    assert pooled.rmse == pytest.approx(expected)
    assert pooled_ate([]) is None

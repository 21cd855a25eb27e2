"""GP-CBF baseline: published mean, gradient, saturation, motion bound; sample selection."""

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF

from dlgp_cbf_ros.barrier import BarrierStatus, GPCBF
from dlgp_cbf_ros.barrier.sampling import (downsample, gp_cbf_samples, nearest_to,
                                           voxel_downsample)


def wall(count=40, y=0.5):
    return np.column_stack([np.linspace(-1.0, 1.0, count), np.full(count, y)])


def test_mean_matches_sklearn_with_prior_mean_one_and_unsafe_labels():
    points = wall()
    cbf = GPCBF()
    cbf.fit(points)
    queries = np.random.default_rng(0).uniform(-1, 1, size=(25, 2))
    reference = GaussianProcessRegressor(kernel=RBF(0.17), alpha=1e-4, optimizer=None,
                                         normalize_y=False).fit(points, np.full(len(points), -2.0))
    expected = 1.0 + reference.predict(queries) - 0.1
    np.testing.assert_allclose(cbf.evaluate_many(queries).h, expected, rtol=1e-9)


def test_gradient_matches_central_differences():
    cbf = GPCBF()
    cbf.fit(wall())
    query = np.array([0.13, 0.31])
    step = 1e-6
    numeric = [(cbf.evaluate(query + step * e).h - cbf.evaluate(query - step * e).h) / (2 * step)
               for e in np.eye(2)]
    np.testing.assert_allclose(cbf.evaluate(query).grad, numeric, rtol=1e-6)


def test_h_is_negative_on_the_wall_and_positive_beside_it():
    cbf = GPCBF()
    cbf.fit(wall())
    assert cbf.evaluate([0.0, 0.5]).h < 0 < cbf.evaluate([0.0, 0.0]).h


def test_h_saturates_and_its_gradient_vanishes_away_from_data():
    cbf = GPCBF()
    cbf.fit(wall())
    value = cbf.evaluate([0.0, 0.5 - 0.8])
    assert value.h == pytest.approx(1.0 - 0.1, abs=1e-3)
    assert np.linalg.norm(value.grad) < 1e-2
    assert cbf.evaluate([0.0, -3.0]).h == pytest.approx(0.9, abs=1e-12)


def test_velocities_are_ignored_and_dh_dt_is_the_constant_bound():
    still, moving = GPCBF(motion_bound=0.4), GPCBF(motion_bound=0.4)
    still.fit(wall())
    moving.fit(wall(), np.ones((40, 2)))
    assert still.evaluate([0.1, 0.2]).h == moving.evaluate([0.1, 0.2]).h
    assert moving.evaluate([0.1, 0.2]).dh_dt == -0.4


def test_no_points_is_no_constraint():
    cbf = GPCBF()
    cbf.fit(np.zeros((0, 2)))
    assert cbf.evaluate([0.0, 0.0]).status is BarrierStatus.NO_CONSTRAINT


def test_gp_cbf_rejects_non_finite_points():
    with pytest.raises(ValueError):
        GPCBF().fit([[0.0, np.nan]])


def test_gp_cbf_samples_keep_close_returns_spaced_by_d_sample():
    # Returns 1/64 m apart (exact in binary) along a line 0.5 m from the robot.
    along = np.arange(-128, 129) / 64.0
    returns = np.column_stack([along, np.full(len(along), 0.5)])
    samples = gp_cbf_samples(returns, [0.0, 0.0], sensing_distance=1.0, d_sample=0.05)
    assert np.all(np.linalg.norm(samples, axis=1) < 1.0)
    spacing = np.linalg.norm(samples[:, None] - samples[None], axis=-1)
    assert spacing[~np.eye(len(samples), dtype=bool)].min() > 0.05
    # Greedy in scan order keeps every fourth return of the 1.73 m chord inside 1 m.
    np.testing.assert_allclose(np.diff(samples[:, 0]), 4 / 64.0)
    assert len(samples) == 28


def test_voxel_downsample_averages_points_and_velocities_per_voxel():
    points = np.array([[0.01, 0.01], [0.09, 0.09], [0.51, 0.01]])
    velocities = np.array([[1.0, 0.0], [0.0, 1.0], [2.0, 2.0]])
    kept, kept_velocities = voxel_downsample(points, velocities, 0.2)
    np.testing.assert_allclose(kept, [[0.05, 0.05], [0.51, 0.01]])
    np.testing.assert_allclose(kept_velocities, [[0.5, 0.5], [2.0, 2.0]])


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), count=st.integers(1, 300))
def test_voxel_means_are_sequential_sums_in_order_of_first_appearance(seed, count):
    rng = np.random.default_rng(seed)
    points = rng.uniform(-3.0, 3.0, (count, 2))
    velocities = rng.normal(size=(count, 2))
    sums = {}
    for point, velocity in zip(points, velocities):
        key = tuple(np.floor(point / 0.2).astype(np.int64))
        total = sums.setdefault(key, [np.zeros(2), np.zeros(2), 0])
        total[0] += point
        total[1] += velocity
        total[2] += 1
    kept, kept_velocities = voxel_downsample(points, velocities, 0.2)
    np.testing.assert_array_equal(kept, [p / n for p, _, n in sums.values()])
    np.testing.assert_array_equal(kept_velocities, [v / n for _, v, n in sums.values()])


def test_nearest_to_keeps_the_closest_points_with_their_velocities():
    points = np.array([[3.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    kept, kept_velocities = nearest_to(points, points * 10, [0.0, 0.0], 2)
    np.testing.assert_allclose(kept, [[1.0, 0.0], [2.0, 0.0]])
    np.testing.assert_allclose(kept_velocities, [[10.0, 0.0], [20.0, 0.0]])


def test_a_horizon_counts_a_point_nearer_by_its_speed_toward_the_robot():
    points = np.array([[0.5, 0.0], [0.0, 0.8], [2.0, 0.0], [-1.5, 0.0]])
    # The third closes in at 1 m/s, the fourth moves away at 1 m/s.
    velocities = np.array([[0.0, 0.0], [0.0, 0.0], [-1.0, 0.0], [-1.0, 0.0]])
    by_distance, _ = nearest_to(points, velocities, [0.0, 0.0], 2)
    ahead, ahead_velocities = nearest_to(points, velocities, [0.0, 0.0], 3, horizon=1.5)
    np.testing.assert_array_equal(by_distance, points[:2])
    # 2.0 - 1.5 x 1.0 = 0.5 ties with the first point (lower index first); the receding
    # point counts at its distance, 1.5, and is left out.
    np.testing.assert_array_equal(ahead, points[[0, 2, 1]])
    np.testing.assert_array_equal(ahead_velocities, velocities[[0, 2, 1]])
    same, _ = nearest_to(points, velocities, [0.0, 0.0], 4, horizon=0.0)
    np.testing.assert_array_equal(same, points[np.argsort(np.hypot(*points.T), kind='stable')])
    on_robot, _ = nearest_to(np.zeros((1, 2)), np.ones((1, 2)), [0.0, 0.0], 1, horizon=1.0)
    np.testing.assert_array_equal(on_robot, np.zeros((1, 2)))
    for horizon in (-1.0, np.nan, np.inf):
        with pytest.raises(ValueError, match='horizon'):
            nearest_to(points, velocities, [0.0, 0.0], 2, horizon=horizon)


def test_default_downsampling_bounds_the_point_count():
    points = np.random.default_rng(0).uniform(-5, 5, size=(2000, 2))
    kept, _ = downsample(points, None, [0.0, 0.0])
    assert len(kept) == 30
    assert np.linalg.norm(kept, axis=1).max() < 1.5


def test_downsample_rejects_unknown_strategy():
    with pytest.raises(ValueError):
        downsample(np.zeros((1, 2)), None, [0.0, 0.0], strategy='random')

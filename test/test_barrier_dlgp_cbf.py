"""DLGP-CBF core: agreement with scikit-learn, exact derivatives, the paper's theorem, guards."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF

from dlgp_cbf_ros.barrier import BarrierStatus, DLGPCBF


def random_scene(seed, count=25, spread=2.0):
    rng = np.random.default_rng(seed)
    points = rng.uniform(-spread, spread, size=(count, 2))
    velocities = rng.normal(scale=0.5, size=(count, 2))
    query = rng.uniform(-spread - 1.0, spread + 1.0, size=2)
    return points, velocities, query


def lidar_arc(center, radius, start, stop, count, noise, rng):
    angles = np.linspace(start, stop, count)
    radii = radius + rng.normal(scale=noise, size=count)
    return np.asarray(center) + radii[:, None] * np.column_stack([np.cos(angles),
                                                                  np.sin(angles)])


def fitted(points, velocities, **kwargs):
    cbf = DLGPCBF(**kwargs)
    cbf.fit(points, velocities)
    return cbf


@pytest.mark.parametrize('seed', range(5))
def test_mu_matches_sklearn_gaussian_process_mean(seed):
    points, _, _ = random_scene(seed)
    nugget = 1e-3
    cbf = fitted(points, None, nugget=nugget, weights='paper')
    queries = np.random.default_rng(seed + 100).uniform(-3, 3, size=(20, 2))
    reference = GaussianProcessRegressor(kernel=RBF(0.9), alpha=nugget, optimizer=None,
                                         normalize_y=False).fit(points, np.ones(len(points)))
    expected_mu = reference.predict(queries)
    mu = np.exp(-(cbf.evaluate_many(queries).h + cbf.d_shift) / cbf.c_s)
    np.testing.assert_allclose(mu, expected_mu, rtol=1e-9)


@pytest.mark.parametrize('weights', ['paper', 'positive'])
@pytest.mark.parametrize('seed', range(4))
def test_gradient_matches_central_differences(seed, weights):
    points, velocities, query = random_scene(seed)
    cbf = fitted(points, velocities, nugget=1e-3, weights=weights)
    step = 1e-6
    numeric = [(cbf.evaluate(query + step * e).h - cbf.evaluate(query - step * e).h) / (2 * step)
               for e in np.eye(2)]
    np.testing.assert_allclose(cbf.evaluate(query).grad, numeric, rtol=1e-5, atol=1e-8)


@pytest.mark.parametrize('seed', range(6))
def test_dh_dt_matches_central_difference_of_moving_points(seed):
    points, velocities, query = random_scene(seed)
    step = 1e-6

    def h_at(offset):
        return fitted(points + offset * velocities, velocities, nugget=1e-3,
                      weights='paper').evaluate(query).h

    numeric = (h_at(step) - h_at(-step)) / (2 * step)
    analytic = fitted(points, velocities, nugget=1e-3, weights='paper').evaluate(query).dh_dt
    assert abs(analytic - numeric) <= 1e-5 * abs(numeric) + 1e-9


def test_dh_dt_needs_the_inverse_kernel_term():
    points, velocities, query = random_scene(3)
    cbf = fitted(points, velocities, nugget=1e-3, weights='paper')
    value = cbf.evaluate(query)
    # The direct term alone: -(c_s / mu) sum_r a_r k_r (p - d_r) . v_r / l^2.
    kernel = np.exp(-np.sum((query - cbf.points) ** 2, axis=1) / (2 * 0.9 ** 2))
    mu = kernel @ cbf.alpha
    direct = -np.sum(cbf.alpha * kernel * np.einsum('nk,nk->n', query - cbf.points, velocities))
    direct_only = direct / (0.9 ** 2 * mu)
    assert abs(direct_only - value.dh_dt) > 0.05 * abs(value.dh_dt)


@pytest.mark.parametrize('weights', ['paper', 'positive'])
def test_rigid_translation_gives_minus_gradient_dot_velocity(weights):
    points, _, query = random_scene(7)
    velocity = np.array([0.4, -0.7])
    value = fitted(points, np.tile(velocity, (len(points), 1)), nugget=1e-3,
                   weights=weights).evaluate(query)
    assert abs(value.dh_dt + value.grad @ velocity) <= 1e-9 * max(1.0, abs(value.dh_dt))


def test_evaluate_many_equals_evaluate_in_a_loop():
    points, velocities, _ = random_scene(11)
    cbf = fitted(points, velocities)
    queries = np.random.default_rng(5).uniform(-4, 4, size=(30, 2))
    many = cbf.evaluate_many(queries)
    for index, query in enumerate(queries):
        single = cbf.evaluate(query)
        assert single.h == pytest.approx(many.h[index], rel=1e-12, abs=1e-12)
        np.testing.assert_allclose(single.grad, many.grad[index], rtol=1e-12, atol=1e-12)
        assert single.dh_dt == pytest.approx(many.dh_dt[index], rel=1e-12, abs=1e-12)


@pytest.mark.parametrize('point', [(0.0, 0.0), (3.0, -2.0)])
def test_h_is_minus_d_shift_at_a_data_point(point):
    cbf = fitted([point], None, nugget=1e-12)
    assert cbf.evaluate(point).h == pytest.approx(-0.1, abs=1e-10)


def test_h_is_minus_d_shift_at_every_point_of_a_well_spread_set():
    points = np.array([[0.0, 0.0], [1.5, 0.0], [0.0, 1.5], [2.0, 2.0]])
    cbf = fitted(points, None, nugget=1e-12)
    np.testing.assert_allclose(cbf.evaluate_many(points).h, -0.1, atol=1e-8)


def test_h_increases_with_distance_from_a_single_point():
    cbf = fitted([[1.0, 1.0]], None)
    radii = np.linspace(0.0, 20.0, 200)
    h = cbf.evaluate_many(np.column_stack([1.0 + radii, np.ones_like(radii)])).h
    assert np.all(np.diff(h) > 0)


def test_h_grows_without_bound_and_stays_finite_far_away():
    points = lidar_arc((0.0, 0.0), 0.3, -1.0, 1.0, 15, 0.008, np.random.default_rng(0))
    cbf = fitted(points, None)
    far = cbf.evaluate_many([[40.0, 0.0], [100.0, 0.0], [1000.0, 0.0]])
    assert np.all(np.isfinite(far.h)) and np.all(np.isfinite(far.grad))
    assert far.status is BarrierStatus.OK
    assert far.h[0] < far.h[1] < far.h[2]
    assert far.h[0] > 40.0 ** 2 / (2 * 0.9 ** 2) * 0.9


def test_single_point_zero_level_matches_closed_form():
    nugget = 1e-4
    cbf = fitted([[0.0, 0.0]], None, nugget=nugget)
    radius = 0.9 * np.sqrt(2 * (0.1 - np.log1p(nugget)))
    assert cbf.evaluate([radius, 0.0]).h == pytest.approx(0.0, abs=1e-12)


def test_positive_weights_keep_h_finite_where_paper_weights_fail():
    # Two sparse partial arcs (raw returns, 8 mm noise): the literal weights give mu <= 0 on
    # part of the plane a few metres away.
    rng = np.random.default_rng(1)
    points = np.vstack([lidar_arc((2.0, 0.0), 0.3, 2.2, 4.1, 10, 0.008, rng),
                        lidar_arc((0.0, 3.0), 0.4, -2.6, -0.6, 10, 0.008, rng)])
    grid = np.stack(np.meshgrid(np.linspace(-10, 10, 100), np.linspace(-10, 10, 100)), -1)
    queries = grid.reshape(-1, 2)
    paper = fitted(points, None, nugget=1e-6, weights='paper').evaluate_many(queries)
    positive = fitted(points, None, nugget=1e-6).evaluate_many(queries)
    assert paper.status is BarrierStatus.UNDEFINED and np.isnan(paper.h).any()
    assert positive.status is BarrierStatus.OK and np.all(np.isfinite(positive.h))
    # Every given point, kept or pruned, stays inside the unsafe set.
    cbf = fitted(points, None, nugget=1e-6)
    assert np.all(cbf.evaluate_many(points).h < 0)
    assert cbf.fit_status.n_used < len(points) and not cbf.fit_status.degraded


def test_no_points_is_documented_no_constraint():
    cbf = DLGPCBF()
    status = cbf.fit(np.zeros((0, 2)), np.zeros((0, 2)))
    value = cbf.evaluate([1.0, 2.0])
    assert status.n_points == 0
    assert value.status is BarrierStatus.NO_CONSTRAINT and not value.constrained
    assert value.h == np.inf and value.dh_dt == 0.0 and np.all(value.grad == 0.0)


def test_duplicated_points_factorise_with_raised_nugget():
    points = np.tile([[1.0, 0.0]], (50, 1))
    cbf = DLGPCBF(nugget=0.0, weights='paper')
    status = cbf.fit(points, None)
    assert status.nugget > 0.0 and status.degraded
    assert np.isfinite(cbf.evaluate([1.5, 0.0]).h)


@pytest.mark.parametrize('points, velocities', [
    ([[np.nan, 0.0]], None),
    ([[np.inf, 0.0]], None),
    ([[0.0, 0.0, 0.0]], None),
    ([[0.0, 0.0]], [[0.0, np.nan]]),
    ([[0.0, 0.0]], [[0.0, 0.0], [1.0, 1.0]]),
])
def test_fit_rejects_bad_input(points, velocities):
    with pytest.raises(ValueError):
        DLGPCBF().fit(points, velocities)


@pytest.mark.parametrize('position', [[np.nan, 0.0], [0.0, np.inf], [1.0, 2.0, 3.0], 1.0])
def test_evaluate_rejects_bad_position(position):
    cbf = fitted([[0.0, 0.0]], None)
    with pytest.raises(ValueError):
        cbf.evaluate(position)


@pytest.mark.parametrize('kwargs', [{'length_scale': 0.0}, {'c_s': -1.0}, {'nugget': -1e-3},
                                    {'d_shift': np.nan}, {'weights': 'other'}])
def test_constructor_rejects_bad_parameters(kwargs):
    with pytest.raises(ValueError):
        DLGPCBF(**kwargs)


coordinates = st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False)


@st.composite
def point_sets(draw):
    """Random sets, duplicated points, collinear points and single points."""
    kind = draw(st.sampled_from(['random', 'duplicates', 'collinear', 'single']))
    if kind == 'single':
        return np.array([[draw(coordinates), draw(coordinates)]])
    count = draw(st.integers(2, 40))
    if kind == 'collinear':
        start = np.array([draw(coordinates), draw(coordinates)])
        direction = np.array([draw(st.floats(-1, 1)), draw(st.floats(-1, 1))])
        steps = draw(arrays(float, count, elements=st.floats(0.0, 3.0)))
        return start + steps[:, None] * direction
    base = draw(arrays(float, (count, 2), elements=coordinates))
    if kind == 'duplicates':
        base = np.vstack([base, base[: count // 2 + 1]])
    return base


@settings(max_examples=60, deadline=None)
@given(points=point_sets(), query=st.tuples(st.floats(-60, 60), st.floats(-60, 60)),
       nugget=st.sampled_from([0.0, 1e-8, 1e-4, 1e-2]))
def test_outputs_are_finite_for_any_point_set(points, query, nugget):
    velocities = np.cos(points)
    cbf = DLGPCBF(nugget=nugget)
    cbf.fit(points, velocities)
    value = cbf.evaluate(np.array(query))
    assert value.status is BarrierStatus.OK
    assert np.isfinite(value.h) and np.all(np.isfinite(value.grad)) and np.isfinite(value.dh_dt)
    assert value.h >= -cbf.d_shift - cbf.c_s * np.log(len(points)) - 1e-9


def test_strided_and_integer_inputs_give_the_same_barrier_as_contiguous_floats():
    points, velocities, query = random_scene(21)
    reference = fitted(points, velocities)
    strided = DLGPCBF()
    strided.fit(np.asfortranarray(points), np.column_stack([velocities, velocities])[:, ::2])
    queries = np.stack([query, query + 1.0], axis=1)  # columns are the queries
    expected = reference.evaluate(query)
    assert strided.evaluate(queries[:, 0]).h == expected.h
    assert strided.evaluate_many(queries.T).h[0] == expected.h
    assert fitted([[1, 0]], [[0, 0]]).evaluate([1, 0]).h == pytest.approx(-0.1, abs=1e-4)


@pytest.mark.parametrize('weights', ['paper', 'positive'])
def test_translating_the_whole_scene_far_from_the_origin_keeps_the_barrier(weights):
    # The evaluation sums sum a k d and p sum a k separately, which must not lose precision in
    # an odom frame kilometres from its origin.
    points, velocities, query = random_scene(8)
    offset = np.array([3000.0, -2000.0])
    near = fitted(points, velocities, nugget=1e-3, weights=weights).evaluate(query)
    far = fitted(points + offset, velocities, nugget=1e-3, weights=weights).evaluate(
        query + offset)
    assert far.h == pytest.approx(near.h, rel=1e-9, abs=1e-9)
    np.testing.assert_allclose(far.grad, near.grad, rtol=1e-8, atol=1e-9)
    assert far.dh_dt == pytest.approx(near.dh_dt, rel=1e-8, abs=1e-9)

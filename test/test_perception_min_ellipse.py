"""Minimum bounding ellipse: containment, near-optimal area, degenerate clusters."""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from scipy.optimize import minimize

from dlgp_cbf_ros.perception.min_ellipse import min_bounding_ellipse


def reference_area(points):
    """Independent reference: SLSQP on the primal (max log det A s.t. |A(x - c)| <= 1).

    A = [[l0, 0], [l1, l2]] with log-parametrised diagonal; the result is rescaled to contain
    every point so that constraint tolerance cannot make it look smaller than it is.
    """
    centre = points.mean(axis=0)
    scale = np.sqrt(np.linalg.eigvalsh(np.cov(points.T)).max()) * 3.0 + 1e-3
    start = np.array([-math.log(scale), 0.0, -math.log(scale), *centre])

    def transform(z):
        return np.array([[math.exp(z[0]), 0.0], [z[1], math.exp(z[2])]]), z[3:]

    def constraints(z):
        matrix, c = transform(z)
        return 1.0 - np.sum(((points - c) @ matrix.T) ** 2, axis=1)

    # Bounds on the log-diagonal keep SLSQP's line search from overflowing exp (a cluster is
    # neither 1e-13 m nor 1e13 m wide).
    log_bounds = (-30.0, 30.0)
    solution = minimize(lambda z: -(z[0] + z[2]), start, method='SLSQP',
                        bounds=[log_bounds, (None, None), log_bounds, (None, None), (None, None)],
                        constraints=[{'type': 'ineq', 'fun': constraints}],
                        options={'ftol': 1e-12, 'maxiter': 500})
    matrix, c = transform(solution.x)
    reach = np.max(np.sum(((points - c) @ matrix.T) ** 2, axis=1))
    return math.pi * reach / abs(np.linalg.det(matrix))


clusters = st.builds(
    lambda seed, count, stretch, angle: (seed, count, stretch, angle),
    st.integers(0, 2 ** 31), st.integers(5, 80), st.floats(0.05, 1.0), st.floats(-3.2, 3.2))


def cluster_points(seed, count, stretch, angle):
    """Grid-snapped (0.1 m) Gaussian cluster, like the cell centres the pipeline fits."""
    rng = np.random.default_rng(seed)
    rotation = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    raw = rng.normal(size=(count, 2)) * [0.6, 0.6 * stretch] @ rotation.T
    return np.round(raw / 0.1) * 0.1 + 0.05


@settings(max_examples=40, deadline=None)
@given(clusters)
def test_ellipse_contains_every_point_and_is_within_one_percent_of_reference(cluster):
    points = cluster_points(*cluster)
    if len(np.unique(points, axis=0)) < 3 or np.linalg.matrix_rank(points - points[0]) < 2:
        return      # degenerate clusters are covered by the fallback tests below
    ellipse = min_bounding_ellipse(points, min_semi_axis=1e-3)
    assert np.all(ellipse.normalised_radius(points) <= 1.0 + 1e-9)
    assert ellipse.area <= 1.01 * reference_area(np.unique(points, axis=0))
    assert ellipse.a >= ellipse.b and -math.pi / 2 < ellipse.theta <= math.pi / 2


def test_ellipse_of_a_known_rectangle_is_the_scaled_circumscribed_ellipse():
    corners = np.array([[2.0, 1.0], [-2.0, 1.0], [-2.0, -1.0], [2.0, -1.0]]) + [5.0, -3.0]
    ellipse = min_bounding_ellipse(corners)
    # The minimum ellipse through a rectangle's corners has semi-axes sqrt(2) times the halves.
    assert (ellipse.cx, ellipse.cy) == pytest.approx((5.0, -3.0), abs=1e-3)
    assert (ellipse.a, ellipse.b) == pytest.approx((2.0 * math.sqrt(2), math.sqrt(2)), rel=1e-3)
    assert ellipse.theta == pytest.approx(0.0, abs=1e-3)


def test_collinear_cells_fall_back_to_a_thin_ellipse_along_the_wall():
    wall = np.column_stack([np.linspace(0.0, 2.0, 21), np.full(21, 1.05)])
    ellipse = min_bounding_ellipse(wall, min_semi_axis=0.05)
    assert np.all(ellipse.normalised_radius(wall) <= 1.0 + 1e-9)
    assert ellipse.b == pytest.approx(0.05)
    assert ellipse.a == pytest.approx(1.0, abs=1e-9)
    assert (ellipse.cx, ellipse.cy) == pytest.approx((1.0, 1.05))


def test_diagonal_collinear_points_fall_back_along_their_direction():
    line = np.column_stack([np.arange(6) * 0.1, np.arange(6) * 0.1])
    ellipse = min_bounding_ellipse(line, min_semi_axis=0.02)
    assert ellipse.theta == pytest.approx(math.pi / 4)
    assert np.all(ellipse.normalised_radius(line) <= 1.0 + 1e-9)


def test_single_point_gives_a_minimum_circle():
    ellipse = min_bounding_ellipse([[1.0, 2.0]] * 4, min_semi_axis=0.05)
    assert (ellipse.cx, ellipse.cy, ellipse.a, ellipse.b) == pytest.approx((1.0, 2.0, 0.05, 0.05))


@pytest.mark.parametrize('points', [np.zeros((0, 2)), np.zeros((3, 3)),
                                    np.array([[0.0, 0.0], [np.nan, 1.0], [1.0, 1.0]])])
def test_malformed_points_are_rejected(points):
    with pytest.raises(ValueError):
        min_bounding_ellipse(points)


def numpy_steps(gram, weights, tolerance, max_iterations):
    """The iteration as numpy code (the module's before it was compiled), in place."""
    dimension = 3.0
    for iteration in range(max_iterations):
        variances = gram.diagonal()
        up = int(variances.argmax())
        down = int(np.where(weights > 0.0, variances, np.inf).argmin())
        gain_up = variances[up] / dimension - 1.0
        gain_down = 1.0 - variances[down] / dimension
        if max(gain_up, gain_down) <= tolerance:
            return iteration
        if gain_up >= gain_down:
            index = up
            step = (variances[up] - dimension) / (dimension * (variances[up] - 1.0))
        else:
            index = down
            step = -min((dimension - variances[down]) / (dimension * (variances[down] - 1.0)),
                        weights[down] / (1.0 - weights[down]))
        ratio = step / (1.0 - step)
        column = gram[:, index].copy()
        gram /= 1.0 - step
        gram -= np.multiply.outer(column, column * (
            ratio / ((1.0 + ratio * column[index]) * (1.0 - step))))
        weights *= 1.0 - step
        weights[index] = max(weights[index] + step, 0.0)
    return max_iterations


@pytest.mark.parametrize('seed', range(4))
def test_compiled_iteration_gives_the_numpy_iterations_bits(seed):
    # Trajectories and campaign results are reproduced bit for bit across the change: the
    # compiled steps must be the numpy arithmetic, operation for operation.
    from dlgp_cbf_ros.perception.min_ellipse import _todd_yildirim_steps
    rng = np.random.default_rng(seed)
    for _ in range(200):
        count = int(rng.integers(3, 25))
        points = rng.normal(size=(count, 2)) * rng.uniform(0.05, 2.0, 2)
        lifted = np.hstack([points, np.ones((count, 1))])
        weights = np.full(count, 1.0 / count)
        gram = np.ascontiguousarray(lifted @ np.linalg.solve(lifted.T @ lifted / count,
                                                             lifted.T))
        expected_gram, expected_weights = gram.copy(), weights.copy()
        tolerance = float(rng.choice([1e-2, 1e-4, 1e-7]))
        expected = numpy_steps(expected_gram, expected_weights, tolerance, 1000)
        assert _todd_yildirim_steps(gram, weights, tolerance, 1000) == expected
        assert weights.tobytes() == expected_weights.tobytes()
        assert gram.tobytes() == expected_gram.tobytes()

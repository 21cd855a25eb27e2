"""Stop rows: the barrier at the leading point's braking stop point."""

import math

import numpy as np
import pytest

from dlgp_cbf_ros.barrier.dlgp_cbf_plus import DLGPCBFPlus
from dlgp_cbf_ros.barrier.stop_rows import stop_point, stop_rows


def post(centre, radius=0.3, count=60):
    """Cells on the outline of a round post [m]."""
    angles = np.linspace(0.0, 2.0 * math.pi, count, endpoint=False)
    return np.asarray(centre) + radius * np.column_stack([np.cos(angles), np.sin(angles)])


@pytest.mark.parametrize('speed, expected', [(0.0, (1.0, 2.0)), (0.6, (1.0, 2.12)),
                                             (-0.6, (1.0, 1.88))])
def test_the_stop_point_lies_the_braking_distance_along_the_direction_of_travel(speed, expected):
    # Heading +y, 1.5 m/s^2: 0.6 m/s stops 0.12 m further on, forwards or backwards.
    np.testing.assert_allclose(stop_point([1.0, 2.0], math.pi / 2, speed, 1.5), expected,
                               atol=1e-12)


@pytest.mark.parametrize('speed, deceleration', [(math.nan, 1.0), (math.inf, 1.0),
                                                 (0.5, 0.0), (0.5, -1.0), (0.5, math.nan)])
def test_a_non_finite_speed_or_a_non_positive_deceleration_is_a_value_error(speed,
                                                                            deceleration):
    with pytest.raises(ValueError, match='speed|deceleration'):
        stop_point([0.0, 0.0], 0.0, speed, deceleration)


def test_the_surface_ahead_binds_before_it_is_the_nearest_to_the_leading_point():
    # The leading point slides along post A (beside it, heading +x) towards post B, 0.21 m
    # from A: one cluster, so one row, which follows A. Its gradient is across the heading, so
    # the first-order braking term h + d min(0, grad h . e) adds almost nothing; at 0.65 m/s
    # the robot needs 0.21 m to stop, and the row at the stop point is B's, nearly at the
    # margin.
    barrier = DLGPCBFPlus(max_rows=4)
    cells = np.vstack([post((0.0, -0.6)), post((0.7, -0.2))])
    barrier.fit(cells, np.zeros_like(cells))
    leading, heading = np.zeros(2), np.array([1.0, 0.0])
    at_leading = barrier.evaluate_rows(leading)
    (h_leading,), (grad_leading,) = at_leading.h, at_leading.grad
    distance = 0.65 ** 2 / 2.0
    first_order = h_leading + distance * min(0.0, float(grad_leading @ heading))
    rows = stop_rows(barrier, leading, 0.0, 0.65, 1.0)
    assert len(rows.h) == 1
    assert first_order > 0.06
    assert rows.h[0] < 0.02
    assert rows.grad[0] @ heading < -0.5       # approaching B lowers h at the stop point


def test_at_rest_the_stop_rows_are_the_leading_point_rows():
    barrier = DLGPCBFPlus(max_rows=4)
    cells = np.vstack([post((1.0, 0.0)), post((-1.0, 1.0))])
    barrier.fit(cells, np.zeros_like(cells))
    at_rest, leading = stop_rows(barrier, (0.1, 0.2), 0.4, 0.0, 1.0), barrier.evaluate_rows(
        (0.1, 0.2))
    np.testing.assert_array_equal(at_rest.h, leading.h)
    np.testing.assert_array_equal(at_rest.grad, leading.grad)

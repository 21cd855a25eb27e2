"""Body rows: the barrier at the robot centre, written for the leading point's velocity."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from dlgp_cbf_ros.barrier.base import BarrierStatus
from dlgp_cbf_ros.barrier.body_rows import body_rows, stacked_rows
from dlgp_cbf_ros.barrier.dlgp_cbf_plus import DLGPCBFPlus
from dlgp_cbf_ros.control.leading_point import from_unicycle

LEADING = 0.1


def post(centre, radius=0.3, count=40):
    """Cells on the outline of a round post [m]."""
    angles = np.linspace(0.0, 2.0 * math.pi, count, endpoint=False)
    return np.asarray(centre) + radius * np.column_stack([np.cos(angles), np.sin(angles)])


def fitted(cells):
    barrier = DLGPCBFPlus(max_rows=4)
    barrier.fit(cells, np.zeros_like(cells))
    return barrier


@settings(max_examples=60, deadline=None)
@given(yaw=st.floats(-math.pi, math.pi), v=st.floats(-0.3, 0.3), w=st.floats(-2.0, 2.0),
       bearing=st.floats(-math.pi, math.pi))
def test_body_row_predicts_the_rate_of_h_at_the_centre_for_any_command(yaw, v, w, bearing):
    # The row's gradient applied to the leading point velocity of a unicycle command (v, w) is
    # the rate of change of h at the robot centre: grad h(centre) . e v, whatever w.
    centre = np.array([0.2, -0.1])
    barrier = fitted(post(centre + 0.8 * np.array([math.cos(bearing), math.sin(bearing)])))
    rows = body_rows(barrier, centre, yaw)
    (row_h,), (row_grad,) = rows.h, rows.grad
    u = from_unicycle(v, w, yaw, LEADING)
    heading = np.array([math.cos(yaw), math.sin(yaw)])
    step = 1e-6
    finite = (barrier.evaluate(centre + step * v * heading).h - barrier.evaluate(centre).h) / step
    assert row_grad @ u == pytest.approx(finite, abs=1e-6)
    assert row_h == pytest.approx(barrier.evaluate(centre).h, rel=1e-12)


def test_an_obstacle_beside_the_robot_limits_its_speed_only_when_the_flank_approaches():
    # A post 60 degrees to the left of the heading: driving on brings the flank nearer (the row
    # asks v <= ...); turning on the spot does not move the body disc (no w in the row).
    centre = np.zeros(2)
    bearing = math.radians(60.0)
    barrier = fitted(post(0.7 * np.array([math.cos(bearing), math.sin(bearing)])))
    (grad,) = body_rows(barrier, centre, 0.0).grad
    assert grad @ from_unicycle(0.2, 0.0, 0.0, LEADING) < 0.0
    assert grad @ from_unicycle(0.0, 2.0, 0.0, LEADING) == pytest.approx(0.0, abs=1e-12)
    assert grad @ from_unicycle(-0.1, 0.0, 0.0, LEADING) > 0.0


def test_without_data_there_are_no_body_rows_and_stacking_keeps_the_other_rows():
    empty = DLGPCBFPlus(max_rows=4)
    empty.fit(np.zeros((0, 2)), np.zeros((0, 2)))
    none = body_rows(empty, np.zeros(2), 0.3)
    assert len(none.h) == 0 and none.status is BarrierStatus.NO_CONSTRAINT
    barrier = fitted(np.vstack([post((1.0, 0.0)), post((-1.5, 0.5))]))
    leading = barrier.evaluate_rows((LEADING, 0.0))
    assert stacked_rows(leading, none) is leading and stacked_rows(none, leading) is leading
    both = stacked_rows(leading, body_rows(barrier, np.zeros(2), 0.0))
    assert len(both.h) == 2 * len(leading.h) == 4
    np.testing.assert_array_equal(both.h[:2], leading.h)
    assert both.status is BarrierStatus.OK


def test_the_body_margin_offset_moves_every_body_row_by_the_same_amount():
    barrier = fitted(np.vstack([post((1.0, 0.0)), post((-1.5, 0.5))]))
    plain, offset = body_rows(barrier, np.zeros(2), 0.4), body_rows(barrier, np.zeros(2), 0.4, 0.1)
    np.testing.assert_allclose(offset.h, plain.h + 0.1, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(offset.grad, plain.grad)
    np.testing.assert_array_equal(offset.dh_dt, plain.dh_dt)

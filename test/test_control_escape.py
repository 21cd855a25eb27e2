"""Boundary following out of a go-to-goal deadlock (dlgp_cbf_ros.control.escape)."""

import math

import numpy as np
import pytest

from dlgp_cbf_ros.control.cbf_qp import BarrierConstraint, CBFQP, RobotLimits
from dlgp_cbf_ros.control.escape import blocking_normal, BoundaryEscape
from dlgp_cbf_ros.control.leading_point import leading_point
from dlgp_cbf_ros.control.nominal import GoToGoal
from dlgp_cbf_ros.control.stall import StallDetector

L = 0.1
DT = 0.1
GOAL = np.array([10.0, 0.0])


def row(h, grad):
    return BarrierConstraint(h, np.asarray(grad, dtype=float), 0.0)


def test_without_a_stall_the_go_to_goal_nominal_passes_unchanged():
    escape = BoundaryEscape()
    step = escape.update([0.0, 0.0], GOAL, [0.65, 0.0], [row(0.0, [-1.0, 0.0])], False)
    np.testing.assert_array_equal(step.u, [0.65, 0.0])
    assert not step.active and not step.restarted and step.reason == ''


def test_a_head_on_stall_follows_the_tangent_counter_clockwise_at_the_nominal_speed():
    escape = BoundaryEscape()
    # Obstacle dead ahead: its gradient points straight back against the nominal.
    step = escape.update([0.0, 0.0], GOAL, [0.65, 0.0], [row(0.0, [-2.0, 0.0])], True)
    assert step.active and step.restarted
    # Gradient (-1, 0) turned by +90 degrees: (0, -1), counter-clockwise around the obstacle.
    np.testing.assert_allclose(step.u, [0.0, -0.65], atol=1e-12)
    assert 'counter-clockwise' in step.reason


def test_the_escape_takes_the_side_the_goal_lies_on():
    escape = BoundaryEscape()
    u_goal = np.array([0.6, 0.25])
    step = escape.update([0.0, 0.0], GOAL, u_goal, [row(0.01, [-1.0, 0.0])], True)
    np.testing.assert_allclose(step.u, [0.0, np.hypot(*u_goal)])
    assert 'clockwise' in step.reason and 'counter' not in step.reason


def test_the_blocking_row_is_the_one_with_the_smallest_h():
    rows = [row(0.5, [0.0, 1.0]), row(0.02, [-3.0, 4.0]), row(0.3, [1.0, 0.0])]
    np.testing.assert_allclose(blocking_normal(rows), [-0.6, 0.8])
    assert blocking_normal(None) is None
    assert blocking_normal([row(0.0, [0.0, 0.0])]) is None


def test_a_robot_held_by_a_mover_waits_and_an_escape_follows_static_rows_first():
    escape = BoundaryEscape()
    mover = BarrierConstraint(0.0, np.array([0.0, -1.0]), -0.3)
    wall = row(0.2, [-1.0, 0.0])
    assert not escape.update([0.0, 0.0], GOAL, [0.65, 0.0], [mover, wall], True).active
    started = escape.update([0.0, 0.0], GOAL, [0.65, 0.0], [mover._replace(h=0.5), wall], True)
    np.testing.assert_allclose(started.u, [0.0, -0.65], atol=1e-12)
    # Once escaping, a nearer mover is the filter's business: the wall is still followed.
    step = escape.update([0.0, -0.05], GOAL, [0.65, 0.0], [mover, wall], False)
    np.testing.assert_allclose(step.u, [0.0, -0.65], atol=1e-12)
    # With no static row (a wall reported moving) the nearest row is followed.
    step = escape.update([0.0, -0.1], GOAL, [0.65, 0.0], [mover], False)
    np.testing.assert_allclose(step.u, [0.65, 0.0], atol=1e-12)
    assert blocking_normal([mover], static_nearest=True) is None


def test_the_escape_is_done_once_leave_distance_closer_to_the_goal():
    escape = BoundaryEscape(leave_distance=0.2)
    rows = [row(0.0, [-1.0, 0.0])]
    escape.update([0.0, 0.0], GOAL, [0.65, 0.0], rows, True)
    still = escape.update([0.15, 0.0], GOAL, [0.65, 0.0], rows, False)
    assert still.active
    done = escape.update([0.21, 0.0], GOAL, [0.65, 0.0], rows, False)
    assert not done.active and done.reason.startswith('escape done')
    np.testing.assert_array_equal(done.u, [0.65, 0.0])


def test_a_stalled_escape_tries_the_other_side_once_then_gives_up():
    escape = BoundaryEscape()
    rows = [row(0.0, [-1.0, 0.0])]
    first = escape.update([0.0, 0.0], GOAL, [0.65, 0.0], rows, True)
    other = escape.update([0.0, -0.1], GOAL, [0.65, 0.0], rows, True)
    assert other.active and other.restarted
    np.testing.assert_allclose(other.u, -first.u)
    given_up = escape.update([0.0, 0.0], GOAL, [0.65, 0.0], rows, True)
    assert not given_up.active and 'both sides failed' in given_up.reason
    # The same deadlock again: no new escape, the stall stays reported by the caller.
    again = escape.update([0.0, 0.0], GOAL, [0.65, 0.0], rows, True)
    assert not again.active and again.reason == ''


def test_a_side_followed_for_side_length_changes_to_the_other():
    escape = BoundaryEscape(side_length=1.0)
    rows = [row(0.0, [-1.0, 0.0])]
    first = escape.update([0.0, 0.0], GOAL, [0.65, 0.0], rows, True)
    # Along the wall, away from the goal: 0.6 m, then 1.0 m of path.
    assert escape.update([-0.6, 0.0], GOAL, [0.65, 0.0], rows, False).u @ first.u > 0.0
    assert escape.update([-0.6, -0.4], GOAL, [0.65, 0.0], rows, False).u @ first.u > 0.0
    switched = escape.update([-0.6, -0.41], GOAL, [0.65, 0.0], rows, False)
    assert switched.restarted and switched.u @ first.u < 0.0


def test_a_new_escape_starts_only_from_a_stall_closer_than_the_last_start():
    escape = BoundaryEscape(leave_distance=0.2)
    rows = [row(0.0, [-1.0, 0.0])]
    escape.update([0.0, 0.0], GOAL, [0.65, 0.0], rows, True)
    escape.update([0.3, 0.0], GOAL, [0.65, 0.0], rows, False)     # done
    assert not escape.update([0.1, 0.0], GOAL, [0.65, 0.0], rows, True).active
    assert escape.update([0.25, 0.0], GOAL, [0.65, 0.0], rows, True).active
    escape.reset()
    assert escape.update([0.0, 0.0], GOAL, [0.65, 0.0], rows, True).active


def test_without_a_usable_row_the_escape_gives_up():
    escape = BoundaryEscape()
    assert not escape.update([0.0, 0.0], GOAL, [0.65, 0.0], None, True).active
    escape.update([0.0, 0.0], GOAL, [0.65, 0.0], [row(0.0, [-1.0, 0.0])], True)
    step = escape.update([0.0, -0.1], GOAL, [0.65, 0.0], [], False)
    assert not step.active and 'no barrier row' in step.reason


@pytest.mark.parametrize('kwargs', [{'leave_distance': 0.0}, {'leave_distance': math.inf},
                                    {'side_length': -1.0}, {'side_length': math.nan}])
def test_invalid_escape_settings_raise(kwargs):
    with pytest.raises(ValueError):
        BoundaryEscape(**kwargs)


def test_non_finite_inputs_raise():
    escape = BoundaryEscape()
    with pytest.raises(ValueError):
        escape.update([0.0, math.inf], GOAL, [0.65, 0.0], None, True)
    with pytest.raises(ValueError):
        escape.update([0.0, 0.0], GOAL, [math.nan, 0.0], None, True)
    with pytest.raises(ValueError):
        escape.update([0.0, 0.0], GOAL, [0.65, 0.0], [row(math.nan, [1.0, 0.0])], True)


def drive_head_on(escape, steps=900):
    """Unicycle through CBF-QP, go-to-goal at a disc (centre 3 m ahead, on the line to the goal).

    Returns the leading point distance to the goal at the end and the smallest clearance of the
    leading point to the disc's margin circle (h = |p - c| - radius).
    """
    centre, radius = np.array([3.0, 0.0]), 0.6
    nominal = GoToGoal(nominal_speed=0.65, goal_tolerance=0.1, slowdown_distance=0.5)
    qp = CBFQP(RobotLimits(0.8, -0.1, 2.84), L, 1.0)
    stall = StallDetector()
    pose = np.array([0.0, 0.0, 0.0])
    stalled, lowest = False, math.inf
    for step in range(steps):
        point = leading_point(pose, L)
        offset = point - centre
        h = float(np.hypot(*offset)) - radius
        lowest = min(lowest, h)
        rows = [BarrierConstraint(h, offset / np.hypot(*offset), 0.0)]
        command = nominal.command(point, GOAL)
        u_nom = command.u
        if escape is not None and not command.reached:
            decision = escape.update(point, GOAL, u_nom, rows, stalled)
            if decision.restarted:
                stall.reset()
            u_nom = decision.u
        _, status = qp.certify(pose, u_nom, rows)
        stalled = stall.update(step * DT, point, float(np.hypot(*u_nom))).stalled
        pose = pose + DT * np.array([status.v * math.cos(pose[2]),
                                     status.v * math.sin(pose[2]), status.w])
    return float(np.hypot(*(leading_point(pose, L) - GOAL))), lowest


def test_go_to_goal_stops_for_good_head_on_at_a_disc_without_the_escape():
    distance, lowest = drive_head_on(None)
    assert distance > 6.0 and lowest > -1e-3


def test_with_the_escape_go_to_goal_rounds_the_disc_and_reaches_the_goal():
    distance, lowest = drive_head_on(BoundaryEscape())
    assert distance <= 0.1 and lowest > -0.02

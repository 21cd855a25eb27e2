"""Leading point map and go-to-goal: inverse pair, point check, reaching and stopping."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dlgp_cbf_ros.control.cbf_qp import CBFQP, RobotLimits
from dlgp_cbf_ros.control.leading_point import (check_evaluation_point, from_unicycle,
                                                leading_point, to_unicycle)
from dlgp_cbf_ros.control.nominal import GoToGoal

L = 0.1
DT = 0.05


@settings(max_examples=100, deadline=None)
@given(v=st.floats(-1, 1), w=st.floats(-3, 3), theta=st.floats(-math.pi, math.pi))
def test_unicycle_map_inverts_the_leading_point_velocity(v, w, theta):
    u = from_unicycle(v, w, theta, L)
    np.testing.assert_allclose(to_unicycle(u, theta, L), (v, w), atol=1e-12)


def test_leading_point_velocity_matches_the_derivative_of_the_point():
    pose, v, w, dt = np.array([1.0, 2.0, 0.4]), 0.3, 1.1, 1e-6
    after = pose + dt * np.array([v * math.cos(pose[2]), v * math.sin(pose[2]), w])
    numeric = (leading_point(after, L) - leading_point(pose, L)) / dt
    np.testing.assert_allclose(from_unicycle(v, w, pose[2], L), numeric, atol=1e-5)


def test_constraint_from_another_leading_point_distance_is_rejected():
    pose = [1.0, 2.0, 0.4]
    check_evaluation_point(leading_point(pose, L), pose, L)
    with pytest.raises(ValueError, match='leading_point_distance'):
        check_evaluation_point(leading_point(pose, 0.06), pose, L)


def test_far_from_the_goal_the_nominal_speed_points_at_the_goal():
    command = GoToGoal(nominal_speed=0.5).command([0.0, 0.0], [3.0, 4.0])
    np.testing.assert_allclose(command.u, [0.3, 0.4])
    assert not command.reached


@pytest.mark.parametrize('start', [[-8.0, 3.0, 0.0], [0.0, 0.0, math.pi], [2.0, -1.0, -2.0]])
def test_go_to_goal_through_the_filter_reaches_the_goal_and_stops(start):
    goal = np.array([1.0, 0.5])
    nominal = GoToGoal(nominal_speed=0.65, goal_tolerance=0.05, slowdown_distance=0.5)
    qp = CBFQP(RobotLimits(0.8, -0.1, 2.84), L, 0.2)
    pose = np.array(start)
    reached_at = None
    for step in range(2000):
        command = nominal.command(leading_point(pose, L), goal)
        _, status = qp.certify(pose, command.u, None)
        if command.reached and reached_at is None:
            reached_at = step
        if reached_at is not None:
            assert (status.v, status.w) == (0.0, 0.0)
        pose = pose + DT * np.array([status.v * math.cos(pose[2]),
                                     status.v * math.sin(pose[2]), status.w])
        if reached_at is not None and step > reached_at + 20:
            break
    assert reached_at is not None
    assert np.hypot(*(leading_point(pose, L) - goal)) <= 0.05


@pytest.mark.parametrize('kwargs', [{'nominal_speed': 0.0}, {'nominal_speed': math.nan},
                                    {'nominal_speed': 0.5, 'goal_tolerance': -1.0}])
def test_invalid_nominal_settings_raise(kwargs):
    with pytest.raises(ValueError):
        GoToGoal(**kwargs)

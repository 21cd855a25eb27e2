"""MPC-DCBF baseline: prediction, barrier, references, closed loop and failure handling."""

import math

import numpy as np
import pytest

from dlgp_cbf_ros.control.cbf_qp import FALLBACK, SOLVED
from dlgp_cbf_ros.control.mpc_dcbf import (MPCDCBF, MPCSettings, ellipse_barrier,
                                           predict_ellipses, reference_points)

SETTINGS = MPCSettings(max_linear_speed=0.8, max_angular_speed=2.84, max_obstacles=3)


@pytest.fixture(scope='module')
def mpc():
    return MPCDCBF(SETTINGS)


def test_prediction_pairs_step_k_with_time_k_t_under_constant_acceleration():
    track = [[1.0, 2.0, 0.5, 0.3, 0.2, 0.4, -0.2, 0.1, 0.0]]
    prediction = predict_ellipses(track, 26, 0.1)
    t = 2.5  # step 25
    np.testing.assert_allclose(prediction[0, 0], [1.0, 2.0, 0.5, 0.3, 0.2])
    np.testing.assert_allclose(prediction[0, 25, :2],
                               [1.0 + 0.4 * t + 0.05 * t * t, 2.0 - 0.2 * t])


def test_ellipse_barrier_is_minus_the_margin_on_the_boundary_and_distance_like_outside():
    ellipse = [1.0, 1.0, 0.6, 0.3, math.pi / 2]
    on_long_axis_end = [1.0, 1.6]
    assert ellipse_barrier(on_long_axis_end, ellipse, 0.15) == pytest.approx(-0.15)
    beside = [1.5, 1.0]  # 0.5 m from the centre along the short axis (b = 0.3)
    assert ellipse_barrier(beside, ellipse, 0.0) == pytest.approx(0.2)


def test_references_follow_the_start_goal_line_at_the_spacing_and_stop_at_the_goal():
    reference = reference_points(np.array([0.95, 0.3, 3.0]), np.array([1.5, 0.0]),
                                 np.array([0.0, 0.0]), 10, 0.1)
    np.testing.assert_allclose(reference[0, :2], [0.9, 0.0])
    np.testing.assert_allclose(np.diff(reference[:7, 0]), 0.1)
    np.testing.assert_allclose(reference[-1, :2], [1.5, 0.0])
    assert abs(reference[0, 2] - 3.0) <= math.pi  # unwrapped near the robot's heading


def test_references_begin_at_the_path_point_nearest_to_the_robot():
    start, goal = np.array([0.0, 0.0]), np.array([1.05, 0.0])
    ahead = reference_points(np.array([0.37, -0.2, 0.0]), goal, start, 3, 0.1)
    np.testing.assert_allclose(ahead[:, 0], [0.4, 0.5, 0.6])
    behind = reference_points(np.array([0.33, 0.2, 0.0]), goal, start, 3, 0.1)
    np.testing.assert_allclose(behind[:, 0], [0.3, 0.4, 0.5])
    at_the_end = reference_points(np.array([1.04, 0.0, 0.0]), goal, start, 2, 0.1)
    np.testing.assert_allclose(at_the_end[:, 0], [1.05, 1.05])  # the goal is nearer than 1.0


def test_closed_loop_reaches_the_goal_around_an_obstacle_within_the_bounds(mpc):
    mpc.reset()
    pose, goal = np.array([0.0, 0.0, 0.0]), np.array([3.0, 0.0])
    obstacle = [[1.5, 0.05, 0.3, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0]]
    v_low_far, v_low_near, v_high, w_high = SETTINGS.speed_bounds
    reached = False
    for _ in range(150):
        (v, w), status = mpc.solve(pose, goal, obstacle, path_start=[0.0, 0.0])
        assert status.status == SOLVED
        assert v_low_near - 1e-6 <= v <= v_high + 1e-6 and abs(w) <= w_high + 1e-6
        assert ellipse_barrier(pose[:2], obstacle[0][:5], SETTINGS.safe_distance) > -1e-3
        if status.goal_reached:
            reached = True
            break
        pose = pose + 0.1 * np.array([v * math.cos(pose[2]), v * math.sin(pose[2]), w])
    assert reached


def test_failure_reuses_the_shifted_previous_plan_then_brakes(mpc):
    mpc.reset()
    pose, goal = np.array([0.0, 0.0, 0.0]), np.array([3.0, 0.0])
    _, status = mpc.solve(pose, goal, np.empty((0, 9)))
    assert status.status == SOLVED
    plan = mpc._plan.copy()
    real_solver = mpc._solver

    class FailingSolver:
        def __call__(self, **arguments):
            return {'x': np.full_like(arguments['x0'], np.nan), 'lam_g': np.zeros(1)}

        def stats(self):
            return {'success': False, 'return_status': 'Infeasible_Problem_Detected',
                    'iter_count': 7}

    mpc._solver = FailingSolver()
    try:
        commands = [mpc.solve(pose, goal, np.empty((0, 9))) for _ in range(SETTINGS.horizon)]
    finally:
        mpc._solver = real_solver
        mpc.reset()
    for step, (command, status) in enumerate(commands[:-1], start=1):
        assert status.status == FALLBACK
        np.testing.assert_allclose(command, plan[step])
    assert commands[-1][0] == (0.0, 0.0) and 'braking' in commands[-1][1].reason


def test_published_bounds_are_clipped_to_the_robot():
    slow = MPCSettings(max_linear_speed=0.22, max_angular_speed=1.0, min_linear_speed=0.0)
    assert slow.speed_bounds == (0.1, 0.0, 0.22, 1.0)
    assert MPCSettings().speed_bounds == (0.1, -0.1, 1.2, 1.2)


def test_non_finite_tracks_are_rejected(mpc):
    with pytest.raises(ValueError):
        mpc.solve([0.0, 0.0, 0.0], [1.0, 0.0], [[math.nan] * 9])

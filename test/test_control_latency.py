"""Known command latency: the pose at the command's effect and the barrier rows moved there."""

import math

import numpy as np
import pytest

from dlgp_cbf_ros.control.latency import advance_rows, predict_pose, rows_at_effect, SentCommand


def test_without_latency_the_pose_is_the_measured_one():
    sent = [SentCommand(0.0, 0.5, 1.0)]
    assert predict_pose([1.0, 2.0, 0.3], 0.1, sent, 0.0).tolist() == [1.0, 2.0, 0.3]


def test_each_command_in_flight_acts_from_its_time_plus_the_latency():
    # Horizon [0.2, 0.35]: 0.2 m/s over [0.2, 0.25), then 0.4 m/s over [0.25, 0.35).
    sent = [SentCommand(0.0, 0.2, 0.0), SentCommand(0.1, 0.4, 0.0)]
    predicted = predict_pose([0.0, 0.0, 0.0], 0.2, sent, 0.15)
    assert predicted == pytest.approx([0.05 * 0.2 + 0.1 * 0.4, 0.0, 0.0], abs=1e-12)


def test_commands_that_stopped_acting_before_now_do_not_move_the_robot():
    sent = [SentCommand(0.0, 0.3, 0.0), SentCommand(0.05, 0.0, 0.0)]
    assert predict_pose([0.0, 0.0, 0.0], 1.0, sent, 0.15).tolist() == [0.0, 0.0, 0.0]


def test_a_turn_in_flight_turns_the_predicted_heading():
    sent = [SentCommand(0.0, 0.0, 2.0)]
    predicted = predict_pose([0.0, 0.0, 0.0], 0.0, sent, 0.2)
    # Before the first command the robot is at rest; it acts over [0.2, 0.2): nothing.
    assert predicted.tolist() == [0.0, 0.0, 0.0]
    predicted = predict_pose([0.0, 0.0, 0.0], 0.1, sent, 0.2)
    assert predicted[2] == pytest.approx(2.0 * 0.1)


def test_rows_move_by_the_gradient_times_the_displacement_and_dh_dt_times_the_latency():
    rows = [(0.5, np.array([-1.0, 0.0]), -0.2), (1.0, np.array([0.0, 1.0]), 0.0)]
    moved = advance_rows(rows, np.array([0.1, 0.05]), 0.15)
    assert [h for h, _, _ in moved] == pytest.approx([0.5 - 0.1 - 0.2 * 0.15, 1.0 + 0.05])
    assert all(np.array_equal(a[1], b[1]) and a[2] == b[2] for a, b in zip(rows, moved))


def test_the_rows_follow_the_leading_point_of_the_predicted_pose():
    # A quarter turn in flight swings the leading point (L = 0.1) from (0.1, 0) to (0, 0.1).
    sent = [SentCommand(0.0, 0.0, math.pi / 2 / 0.1)]
    rows = [(0.5, np.array([1.0, 1.0]), 0.0)]
    predicted, moved = rows_at_effect([0.0, 0.0, 0.0], 0.1, sent, 0.1, rows, 0.1)
    assert predicted[2] == pytest.approx(math.pi / 2)
    assert moved[0][0] == pytest.approx(0.5 + (-0.1 + 0.1))
    assert rows_at_effect([0.0, 0.0, 0.0], 0.1, sent, 0.1, None, 0.1)[1] is None

"""Episode metrics and collision accounting follow their definitions; CSV round trip."""

import numpy as np
import pytest

from dlgp_cbf_ros.metrics import (compute_metrics, CONTACT_COLUMNS, METRIC_KEYS,
                                  read_trajectory_csv, write_trajectory_csv)


def _rows():
    rows = []
    for k in range(11):
        t = 0.1 * k
        rows.append({'time': t, 'x': t, 'y': 0.0, 'yaw': 0.0, 'v': 1.0 if k % 2 else 0.0,
                     'w': 0.5 * k, 'cmd_v': 1.0, 'cmd_w': 0.0, 'h': 1.0 - t, 'dh_dt': -0.1,
                     'slack': 0.0, 'status': 'solved', 'min_clearance': 1.0 - 0.05 * k,
                     'min_center_distance': 1.124 - 0.05 * k, 'collided': 0.0,
                     'step_compute_ms': 2.0 + k, 'speed_toward_obstacle': 0.5,
                     **dict.fromkeys(CONTACT_COLUMNS)})
    return rows


def _collide(rows, obstacle_velocity, approach_speed, clearance=-0.003):
    """Make the last row the step of a first contact (the robot centre at its position)."""
    last = rows[-1]
    last.update({'collided': 1.0, 'contact_time': last['time'] - 0.04,
                 'contact_clearance': clearance, 'contact_center_distance': clearance + 0.124,
                 'contact_obstacle': 'crossing_1', 'contact_obstacle_vx': obstacle_velocity[0],
                 'contact_obstacle_vy': obstacle_velocity[1], 'contact_x': last['x'] + 0.121,
                 'contact_y': 0.0, 'contact_robot_x': last['x'], 'contact_robot_y': 0.0,
                 'contact_robot_vx': approach_speed, 'contact_robot_vy': 0.0,
                 'contact_approach_speed': approach_speed})
    return rows


def test_metrics_follow_their_definitions():
    rows = _rows()
    metrics = compute_metrics(rows, 'goal_reached', 'w', 'dlgp_cbf', 4, 12.5)
    assert tuple(metrics) == METRIC_KEYS
    assert metrics['reached_goal'] and not metrics['collided']
    assert metrics['arrival_time_s'] == pytest.approx(1.0)
    assert metrics['min_clearance_m'] == pytest.approx(0.5)
    assert metrics['min_center_distance_m'] == pytest.approx(0.624)
    assert metrics['path_length_m'] == pytest.approx(1.0)
    assert metrics['linear_velocity_variance'] == pytest.approx(np.var([r['v'] for r in rows]))
    assert metrics['angular_velocity_variance'] == pytest.approx(np.var([r['w'] for r in rows]))
    assert metrics['mean_step_compute_ms'] == pytest.approx(7.0)
    assert metrics['wall_time_s'] == 12.5


def test_arrival_time_is_the_simulators_episode_time_when_given():
    metrics = compute_metrics(_rows(), 'goal_reached', 'w', 'dlgp_cbf', 0, 1.0,
                              episode_time=0.97)
    assert metrics['arrival_time_s'] == pytest.approx(0.97)
    assert metrics['sim_time_s'] == pytest.approx(1.0)


def test_collision_and_time_limit_have_no_arrival_time():
    rows = _rows()
    rows[5]['collided'] = 1.0
    metrics = compute_metrics(rows, 'time_limit', 'w', 'gp_cbf', 0, 1.0)
    assert metrics['collided'] and not metrics['reached_goal']
    assert metrics['arrival_time_s'] is None


def test_a_run_without_collision_is_neither_at_fault_nor_not():
    metrics = compute_metrics(_rows(), 'goal_reached', 'w', 'dlgp_cbf', 0, 1.0)
    assert metrics['at_fault_collision'] is False and metrics['not_at_fault_collision'] is False
    assert metrics['contact_obstacle'] is None and metrics['contact_time_s'] is None


@pytest.mark.parametrize('obstacle_velocity, approach_speed, at_fault', [
    ((0.0, 0.0), 0.0, True),     # a static obstacle is always the robot's fault
    ((0.0, -0.5), 0.3, True),    # moving obstacle, but the robot drove into it
    ((0.0, -0.5), 0.05, False),  # not faster than 0.05 m/s toward the contact point
    ((0.0, -0.5), -0.2, False),  # backing away when reached
])
def test_collision_fault_follows_obstacle_motion_and_approach_speed(
        obstacle_velocity, approach_speed, at_fault):
    rows = _collide(_rows(), obstacle_velocity, approach_speed)
    metrics = compute_metrics(rows, 'collision', 'w', 'dlgp_cbf', 0, 1.0)
    assert metrics['collided']
    assert metrics['at_fault_collision'] is at_fault
    assert metrics['not_at_fault_collision'] is (not at_fault)
    assert metrics['contact_obstacle'] == 'crossing_1'
    assert metrics['contact_time_s'] == pytest.approx(0.96)
    assert metrics['contact_approach_speed_m_s'] == approach_speed
    assert metrics['contact_obstacle_speed_m_s'] == pytest.approx(np.hypot(*obstacle_velocity))


def test_a_collision_without_contact_record_cannot_be_classified():
    rows = _rows()
    rows[-1]['collided'] = 1.0
    metrics = compute_metrics(rows, 'collision', 'w', 'dlgp_cbf', 0, 1.0)
    assert metrics['collided']
    assert metrics['at_fault_collision'] is None and metrics['not_at_fault_collision'] is None


def test_min_clearance_includes_the_contact_instant():
    # The obstacle touched the robot inside the last step and was gone by its end.
    rows = _rows()
    rows[-1]['min_clearance'], rows[-1]['min_center_distance'] = 0.012, 0.136
    metrics = compute_metrics(_collide(rows, (0.5, 0.0), 0.0, clearance=-0.002), 'collision',
                              'w', 'gp_cbf', 0, 1.0)
    assert metrics['min_clearance_m'] == pytest.approx(-0.002)
    assert metrics['min_center_distance_m'] == pytest.approx(0.122)


def _belief_rows(h, clearance, speed):
    rows = _rows()[:len(h)]
    for row, values in zip(rows, zip(h, clearance, speed)):
        row['h'], row['min_clearance'], row['speed_toward_obstacle'] = values
    return rows


def test_unsafe_belief_fraction_counts_h_below_zero_far_from_obstacles():
    h = [0.3, -0.1, -0.2, -0.1, -0.3, 0.2, np.nan, None, 0.1, -0.4]
    clearance = [2.0, 0.8, 0.51, 0.5, 0.2, 0.1, 2.0, 2.0, 1.0, 3.0]
    metrics = compute_metrics(_belief_rows(h, clearance, [0.0] * 10), 'time_limit', 'w',
                              'dlgp_cbf', 0, 1.0)
    # Steps 1, 2 and 9 of the 8 with an h (0.5 m itself is not beyond 0.5 m).
    assert metrics['unsafe_belief_fraction'] == pytest.approx(3 / 8)
    no_h = _belief_rows([None] * 3, [1.0] * 3, [0.0] * 3)
    assert compute_metrics(no_h, 'time_limit', 'w', 'mpc_dcbf', 0, 1.0)[
        'unsafe_belief_fraction'] is None


def test_max_speed_toward_obstacle_is_taken_over_the_steps_with_h_below_zero():
    h = [0.5, -0.1, -0.2, 0.1, -0.1, None]
    speed = [0.9, 0.3, 0.45, 0.8, -0.2, 1.0]
    metrics = compute_metrics(_belief_rows(h, [1.0] * 6, speed), 'time_limit', 'w',
                              'dlgp_cbf', 0, 1.0)
    assert metrics['max_speed_toward_obstacle_in_unsafe_set'] == pytest.approx(0.45)
    # Moving away inside the unsafe set is no speed toward the obstacle.
    away = _belief_rows([-0.1, -0.2], [1.0, 1.0], [-0.3, -0.1])
    assert compute_metrics(away, 'time_limit', 'w', 'dlgp_cbf', 0, 1.0)[
        'max_speed_toward_obstacle_in_unsafe_set'] == 0.0
    safe = _belief_rows([0.1, 0.2], [1.0, 1.0], [0.7, 0.7])
    assert compute_metrics(safe, 'time_limit', 'w', 'dlgp_cbf', 0, 1.0)[
        'max_speed_toward_obstacle_in_unsafe_set'] is None


def test_metrics_refuse_an_empty_episode():
    with pytest.raises(ValueError, match='no trajectory rows'):
        compute_metrics([], 'running', 'w', 'gp_cbf', 0, 1.0)


def test_trajectory_csv_round_trip_keeps_values_and_missing_cells(tmp_path):
    rows = _rows()
    rows[0]['h'] = None
    write_trajectory_csv(tmp_path / 't.csv', rows)
    back = read_trajectory_csv(tmp_path / 't.csv')
    assert back[0]['h'] is None
    assert back[3]['status'] == 'solved'
    assert back[7]['min_clearance'] == pytest.approx(rows[7]['min_clearance'])


def test_contact_columns_survive_the_csv_round_trip(tmp_path):
    rows = _collide(_rows(), (0.0, -0.5), 0.02)
    write_trajectory_csv(tmp_path / 't.csv', rows)
    back = read_trajectory_csv(tmp_path / 't.csv')
    assert back[-1]['contact_obstacle'] == 'crossing_1' and back[0]['contact_time'] is None
    assert compute_metrics(back, 'collision', 'w', 'gp_cbf', 0, 1.0) == compute_metrics(
        rows, 'collision', 'w', 'gp_cbf', 0, 1.0)

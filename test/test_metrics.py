"""Episode metrics follow their documented definitions and survive a CSV round trip."""

import numpy as np
import pytest

from dlgp_cbf_ros.metrics import (compute_metrics, METRIC_KEYS, read_trajectory_csv,
                                  write_trajectory_csv)


def _rows():
    rows = []
    for k in range(11):
        t = 0.1 * k
        rows.append({'time': t, 'x': t, 'y': 0.0, 'yaw': 0.0, 'v': 1.0 if k % 2 else 0.0,
                     'w': 0.5 * k, 'cmd_v': 1.0, 'cmd_w': 0.0, 'h': 1.0 - t, 'dh_dt': -0.1,
                     'slack': 0.0, 'status': 'solved', 'min_clearance': 1.0 - 0.05 * k,
                     'min_center_distance': 1.124 - 0.05 * k, 'collided': 0.0,
                     'step_compute_ms': 2.0 + k})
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

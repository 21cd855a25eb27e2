"""Filter-mode benchmark: its worlds have the stated geometry, its measurements read runs right."""

import numpy as np
import pytest

from dlgp_cbf_ros.bench import filter_mode
from dlgp_cbf_ros.sim.robot import MODELS
from dlgp_cbf_ros.sim.world import world_from_dict


@pytest.mark.parametrize('scene', ['wall', 'cylinder', 'gap'])
def test_the_obstacle_surface_is_start_distance_ahead_of_the_robot(scene):
    world = world_from_dict(filter_mode.world_dict(scene))
    start = np.asarray(world.robot.start[:2])
    if scene == 'gap':
        # Straight ahead is the opening; its edges are at +-GAP_WIDTH / 2 on the wall's face.
        half = filter_mode.GAP_WIDTH / 2.0
        edges = [min(world.surface_distances(np.array([filter_mode.START_DISTANCE, y]), 0.0))
                 for y in (half, -half)]
        np.testing.assert_allclose(edges, 0.0, atol=1e-9)
        centre = np.array([filter_mode.START_DISTANCE, 0.0])
        assert min(world.surface_distances(centre, 0.0)) == pytest.approx(half)
    else:
        ahead = start + [filter_mode.START_DISTANCE, 0.0]
        assert min(world.surface_distances(ahead, 0.0)) == pytest.approx(0.0, abs=1e-9)
        assert min(world.surface_distances(start, 0.0)) == pytest.approx(
            filter_mode.START_DISTANCE)


def trajectory(xs, ys, vs, clearances):
    return [{'time': 0.1 * k, 'x': x, 'y': y, 'yaw': 0.0, 'v': v, 'min_clearance': c}
            for k, (x, y, v, c) in enumerate(zip(xs, ys, vs, clearances))]


METRICS = {'collided': False, 'at_fault_collision': None, 'filter_passthrough_fraction': 0.5}


def test_a_robot_at_rest_before_the_wall_stopped_at_its_last_clearance():
    rows = trajectory([0.0, 1.0, 2.6, 2.6], [0.0] * 4, [0.8, 0.5, 0.001, 0.0],
                      [2.9, 1.9, 0.28, 0.27])
    result = filter_mode.measure({'scene': 'wall', 'speed': 0.8}, rows, METRICS)
    assert result['stopped'] and not result['went_past']
    assert result['final_clearance_m'] == 0.27
    assert 'stopped 0.27 m from it' in filter_mode.describe(result)


def test_a_robot_that_swerved_past_the_obstacle_did_not_stop():
    rows = trajectory([0.0, 2.0, 4.0], [0.0, 1.5, 3.0], [0.8, 0.8, 0.8], [2.9, 1.0, 2.0])
    result = filter_mode.measure({'scene': 'cylinder', 'speed': 0.8}, rows, METRICS)
    assert result['went_past'] and not result['stopped']
    assert result['max_sideways_m'] == 3.0
    assert filter_mode.describe(result).startswith('went past')


def test_gap_pass_time_is_when_the_centre_is_a_footprint_beyond_the_wall():
    through = (filter_mode.START_DISTANCE + filter_mode.WALL_THICKNESS
               + MODELS[filter_mode.MODEL].footprint_radius)
    rows = trajectory([0.0, 2.0, through - 0.01, through + 0.01], [0.0] * 4, [0.4] * 4,
                      [1.0] * 4)
    result = filter_mode.measure({'scene': 'gap', 'speed': 0.4}, rows, METRICS)
    assert result['pass_time_s'] == pytest.approx(0.3)
    blocked = filter_mode.measure({'scene': 'gap', 'speed': 0.4}, rows[:3], METRICS)
    assert blocked['pass_time_s'] is None
    assert filter_mode.describe(blocked).startswith('did not pass')


def test_every_cbf_method_and_policy_runs_every_case(tmp_path):
    planned = filter_mode.plan_jobs(tmp_path)
    cases = {(c['scene'], c['speed'], c['method'], c['policy']) for c, _ in planned}
    expected = (len(filter_mode.OBSTACLES) * len(filter_mode.STOP_SPEEDS)
                + len(filter_mode.GAP_SPEEDS)) * 3 * 2
    assert len(cases) == len(planned) == expected
    assert all(job.driver == 'straight' for _, job in planned)
    assert len({job.out for _, job in planned}) == len(planned)

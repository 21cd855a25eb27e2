"""Episode-speed benchmark: its cylinder worlds keep the route free, its table computes ratios."""

import numpy as np
import pytest

from dlgp_cbf_ros.bench import episode_speed
from dlgp_cbf_ros.sim.world import world_from_dict


@pytest.mark.parametrize('count', episode_speed.OBSTACLE_COUNTS)
def test_cylinder_worlds_have_the_count_beside_a_free_route(count):
    world = world_from_dict(episode_speed.cylinders_world(count))
    assert len(world.obstacles) == count
    route = np.column_stack([np.linspace(0.0, episode_speed.ROUTE_LENGTH, 200), np.zeros(200)])
    clearance = min(min(world.surface_distances(point, 0.0)) for point in route)
    assert clearance >= episode_speed.SIDE_OFFSETS[0] - episode_speed.CYLINDER_RADIUS - 1e-9
    assert episode_speed.cylinders_world(count) == episode_speed.cylinders_world(count)


def test_the_summary_reports_speed_up_and_cpu_ratio_against_the_baseline():
    row = {'case': 'paper, DLGP-CBF', 'same_trajectory': True,
           'this': {'real_time_factor': 12.0, 'cpu_per_sim_s': 0.05, 'step_p50_ms': 2.0,
                    'step_p90_ms': 3.0},
           'baseline': {'real_time_factor': 8.0, 'cpu_per_sim_s': 0.1, 'step_p50_ms': 4.0,
                        'step_p90_ms': 6.0}}
    table = episode_speed.summary_markdown([row])
    header, rule, line = table.strip().splitlines()
    assert header.count('|') == rule.count('|') == line.count('|')
    assert line.endswith('| 1.50 | 2.00 | yes |')

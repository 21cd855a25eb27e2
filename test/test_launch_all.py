"""End to end: the launcher runs each method on a short world, outputs are consistent, runs repeat.

Each run is a separate ``launch_all`` process (its own ROS domain), as users run it.
"""

import json
import os
from pathlib import Path
import signal
import subprocess
import sys

import numpy as np
import pytest

from dlgp_cbf_ros.launcher import parameters
from dlgp_cbf_ros.metrics import compute_metrics, read_trajectory_csv
from dlgp_cbf_ros.sim.robot import MODELS
from dlgp_cbf_ros.sim.world import load_world

REPO = Path(__file__).resolve().parent.parent
SHORT_WORLD = REPO / 'worlds' / 'one_static.yaml'
CROSSING_WORLD = REPO / 'worlds' / 'one_crossing.yaml'
# Metrics that measure this machine rather than the episode.
TIMING_KEYS = {'wall_time_s', 'mean_step_compute_ms', 'real_time_factor'}


def launch(*arguments, timeout=300):
    env = dict(os.environ)
    env.pop('ROS_DOMAIN_ID', None)  # the launcher must choose its own
    return subprocess.run([sys.executable, '-m', 'dlgp_cbf_ros.launch_all', *arguments],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=timeout)


def test_missing_world_is_a_usage_error():
    result = launch('--world', 'no_such_world', '--out', '/tmp/unused')
    assert result.returncode == 2
    assert 'world not found' in result.stderr


def test_unknown_method_is_a_usage_error():
    result = launch('--method', 'teleport', '--world', str(SHORT_WORLD))
    assert result.returncode == 2
    assert 'invalid choice' in result.stderr


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    """One lockstep run per method on the short world (seed 0)."""
    out = tmp_path_factory.mktemp('runs')
    results = {}
    for method in ('dlgp_cbf', 'gp_cbf', 'mpc_dcbf', 'dlgp_cbf_plus'):
        result = launch('--world', str(SHORT_WORLD), '--method', method, '--seed', '0',
                        '--out', str(out / method), '--quiet')
        assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
        results[method] = out / method
    return results


@pytest.mark.parametrize('method', ['dlgp_cbf', 'gp_cbf', 'mpc_dcbf', 'dlgp_cbf_plus'])
def test_each_method_reaches_the_goal_without_collision(runs, method):
    metrics = json.loads((runs[method] / 'metrics.json').read_text())
    assert metrics['method'] == method
    assert metrics['reached_goal'], metrics
    assert not metrics['collided'], metrics
    assert metrics['min_clearance_m'] > 0.0
    assert metrics['real_time_factor'] > 0.0
    for figure in ('trajectories.png', 'distance_dhdt.png'):
        assert (runs[method] / figure).stat().st_size > 10_000


@pytest.mark.parametrize('method', ['dlgp_cbf', 'mpc_dcbf'])
def test_metrics_agree_with_the_trajectory_csv(runs, method):
    metrics = json.loads((runs[method] / 'metrics.json').read_text())
    rows = read_trajectory_csv(runs[method] / 'trajectory.csv')
    # The simulator resolves arrival to its substep, inside the last 0.1 s step of the CSV.
    assert rows[-1]['time'] - 0.1 < metrics['arrival_time_s'] <= rows[-1]['time'] + 1e-9
    world = load_world(SHORT_WORLD)
    footprint = MODELS[world.robot.model].footprint_radius
    recomputed = min(world.surface_distances(np.array([r['x'], r['y']]), r['time']).min()
                     for r in rows) - footprint
    assert metrics['min_clearance_m'] == pytest.approx(recomputed, abs=1e-6)
    again = compute_metrics(rows, 'goal_reached', metrics['world'], method, 0,
                            metrics['wall_time_s'])
    for key in ('min_clearance_m', 'path_length_m', 'linear_velocity_variance',
                'angular_velocity_variance'):
        assert again[key] == pytest.approx(metrics[key], rel=1e-9, abs=1e-12)
    assert all(r['status'] is not None for r in rows[:-1])


def test_same_seed_gives_the_same_episode_on_either_ros_executor(tmp_path):
    # The default EventsExecutor, then the stock SingleThreadedExecutor: bit for bit the same.
    outputs = [tmp_path / 'events', tmp_path / 'single']
    for out in outputs:
        result = launch('--world', str(CROSSING_WORLD), '--method', 'dlgp_cbf', '--seed', '0',
                        '--ros-executor', out.name, '--out', str(out), '--quiet',
                        '--no-figures')
        assert result.returncode == 0, result.stderr[-3000:]
    first, second = (json.loads((out / 'metrics.json').read_text()) for out in outputs)
    assert {k: v for k, v in first.items() if k not in TIMING_KEYS} == \
        {k: v for k, v in second.items() if k not in TIMING_KEYS}
    rows_a, rows_b = (read_trajectory_csv(out / 'trajectory.csv') for out in outputs)
    assert len(rows_a) == len(rows_b)
    for a, b in zip(rows_a, rows_b):
        assert {k: v for k, v in a.items() if k != 'step_compute_ms'} == \
            {k: v for k, v in b.items() if k != 'step_compute_ms'}


def test_separate_processes_give_the_same_episode_as_one_process(runs, tmp_path):
    result = launch('--world', str(SHORT_WORLD), '--method', 'dlgp_cbf', '--processes',
                    '--out', str(tmp_path), '--quiet', '--no-figures')
    assert result.returncode == 0, result.stderr[-3000:]
    separate = json.loads((tmp_path / 'metrics.json').read_text())
    together = json.loads((runs['dlgp_cbf'] / 'metrics.json').read_text())
    assert separate['lockstep_timeouts'] == 0
    assert {k: v for k, v in separate.items() if k not in TIMING_KEYS} == \
        {k: v for k, v in together.items() if k not in TIMING_KEYS}


def test_a_node_that_fails_to_start_ends_the_run_with_an_error(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('barrier_node:\n  ros__parameters:\n    barrier: no_such_barrier\n')
    result = launch('--world', str(SHORT_WORLD), '--params', str(bad), '--out',
                    str(tmp_path / 'out'), '--quiet')
    assert result.returncode == 1
    assert 'a node crashed' in result.stderr
    assert 'no_such_barrier' in result.stderr


def test_interrupt_shuts_the_stack_down_cleanly(tmp_path):
    env = dict(os.environ)
    env.pop('ROS_DOMAIN_ID', None)
    process = subprocess.Popen(
        [sys.executable, '-m', 'dlgp_cbf_ros.launch_all', '--world', 'paper', '--processes',
         '--out', str(tmp_path)], cwd=REPO, env=env, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True)
    for line in process.stdout:  # wait until the episode is under way
        if line.startswith('[dlgp_cbf] t='):
            break
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130
    assert 'interrupted' in stderr


def test_paper_profile_loads_the_published_perception_last_among_the_packaged_files():
    import yaml
    default = parameters.parameter_files('dlgp_cbf', 'default')
    paper = parameters.parameter_files('dlgp_cbf', 'paper')
    assert paper[:-1] == default
    assert paper[-1].name == 'profile_paper.yaml'
    perception = yaml.safe_load(paper[-1].read_text())['perception_node']['ros__parameters']
    assert perception['memory'] is False and perception['cell_points'] == 'centre'


def test_unknown_profile_is_a_usage_error():
    result = launch('--profile', 'fast', '--world', str(SHORT_WORLD))
    assert result.returncode == 2
    assert 'invalid choice' in result.stderr

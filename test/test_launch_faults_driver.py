"""launch_all --faults and --driver: arguments, output directories, and lockstep runs end to end.

Each run is a separate ``launch_all`` process, as in test_launch_all.py.
"""

import json
import os
from pathlib import Path
import subprocess
import sys

import pytest
import yaml

from dlgp_cbf_ros import launch_all
from dlgp_cbf_ros.launcher import parameters, stack
from dlgp_cbf_ros.metrics import read_trajectory_csv
from dlgp_cbf_ros.sim.world import load_world

REPO = Path(__file__).resolve().parent.parent
SHORT_WORLD = REPO / 'worlds' / 'one_static.yaml'
TIMING_COLUMN = 'step_compute_ms'


def launch(*arguments, timeout=300):
    env = dict(os.environ)
    env.pop('ROS_DOMAIN_ID', None)  # the launcher must choose its own
    return subprocess.run([sys.executable, '-m', 'dlgp_cbf_ros.launch_all', *arguments],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=timeout)


def without_timing(rows):
    return [{key: value for key, value in row.items() if key != TIMING_COLUMN} for row in rows]


def test_run_names_keep_faulted_and_driven_runs_apart_from_the_plain_ones():
    assert stack.run_name('dlgp_cbf', 'goal') == 'dlgp_cbf'
    faulted = stack.run_name('dlgp_cbf', 'goal',
                             faults=['scan_latency=0.2', 'odom_noise.position=0.01'])
    assert faulted == 'dlgp_cbf_faults_odom_noise.position=0.01,scan_latency=0.2'
    assert stack.run_name('dlgp_cbf', 'goal', faults=['odom_noise.position = 0.01',
                                                      'scan_latency=0.2']) == faulted
    assert stack.run_name('gp_cbf', 'goal', 'random_walk') == 'gp_cbf_random_walk'
    assert stack.run_name('dlgp_cbf', 'planner', faults=['plant=physics']) == (
        'dlgp_cbf_planner_faults_plant=physics')


def test_a_malformed_fault_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exit_info:
        launch_all.parse_args(['--world', str(SHORT_WORLD), '--faults', 'scan_latency'])
    assert exit_info.value.code == 2
    assert "fault 'scan_latency': expected key=value" in capsys.readouterr().err


@pytest.mark.parametrize('fault, field', [('scan_latency=-1', 'faults.scan_latency'),
                                          ('no_such_fault=1', 'faults.no_such_fault'),
                                          ('odom_noise.yaw=2', 'faults.odom_noise.yaw')])
def test_a_bad_fault_value_exits_2_with_its_message_before_anything_runs(
        tmp_path, capsys, fault, field):
    out = tmp_path / 'out'
    assert launch_all.main(['--world', str(SHORT_WORLD), '--faults', fault,
                            '--out', str(out)]) == 2
    assert field in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize('arguments, message', [
    (['--driver', 'straight', '--method', 'mpc_dcbf'], '--driver needs a CBF method'),
    (['--driver', 'straight', '--nominal', 'planner'], '--driver replaces the nominal'),
    (['--respawn'], '--respawn needs --processes and --mode realtime'),
    (['--respawn', '--processes'], '--respawn needs --processes and --mode realtime'),
])
def test_impossible_combinations_are_usage_errors(capsys, arguments, message):
    with pytest.raises(SystemExit) as exit_info:
        launch_all.parse_args(['--world', str(SHORT_WORLD), *arguments])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_a_driver_puts_the_controller_in_filter_mode_behind_the_driver_node():
    args = launch_all.parse_args(['--world', str(SHORT_WORLD), '--driver', 'random_walk',
                                  '--seed', '4'])
    world = load_world(args.world)
    overrides = parameters.run_overrides(args, world, stamped=(False, True))
    controller = overrides['controller_node']['ros__parameters']
    driver = overrides['driver_node']['ros__parameters']
    assert controller['mode'] == 'filter' and controller['cmd_in_sync'] == 'answer'
    assert driver == {'use_sim_time': True, 'sync_mode': 'exact', 'driver': 'random_walk',
                      'seed': 4, 'max_linear_speed': controller['max_linear_speed'],
                      'max_angular_speed': controller['max_angular_speed'],
                      'stamped_cmd': False, 'stamped_cmd_in': True}
    # The simulator waits for the driver's odometry reader too.
    plain = parameters.run_overrides(launch_all.parse_args(['--world', str(SHORT_WORLD)]),
                                     world)
    assert 'mode' not in plain['controller_node']['ros__parameters']
    assert (overrides['sim_node']['ros__parameters']['min_odom_subscribers']
            == plain['sim_node']['ros__parameters']['min_odom_subscribers'] + 1)
    assert stack.stack_nodes('dlgp_cbf', 'straight')[-1] == 'driver_node'


def command_types(arguments, user_files=()):
    """``stamped_cmd`` of the simulator, controller and driver, and ``stamped_cmd_in``."""
    args = launch_all.parse_args(['--world', str(SHORT_WORLD), *arguments])
    files = parameters.parameter_files(args.method, args.profile) + list(user_files)
    stamped = parameters.command_types_stamped(files, parameters.lockstep_driver_defaults(args))
    overrides = parameters.run_overrides(args, load_world(args.world), stamped)
    values = {node: overrides[node]['ros__parameters'].get('stamped_cmd')
              for node in ('sim_node', 'controller_node', 'driver_node')}
    return values, overrides['driver_node']['ros__parameters']['stamped_cmd_in']


def test_a_lockstep_driver_answers_stamped_commands_unless_the_user_asks_otherwise(tmp_path):
    # The driver answers a stamped command for the step it carries, whatever the order in
    # which it hears the command and the next step's odometry (separate processes).
    assert command_types(['--driver', 'random_walk']) == (
        {'sim_node': True, 'controller_node': True, 'driver_node': True}, False)
    user = tmp_path / 'user.yaml'
    user.write_text('controller_node:\n  ros__parameters:\n    stamped_cmd: false\n'
                    '    stamped_cmd_in: true\n')
    assert command_types(['--driver', 'straight'], [user]) == (
        {'sim_node': False, 'controller_node': False, 'driver_node': False}, True)
    # Real time has no step to answer: the controller's own default.
    assert command_types(['--driver', 'straight', '--mode', 'realtime']) == (
        {'sim_node': False, 'controller_node': False, 'driver_node': False}, False)


def test_faults_run_the_merged_world_written_next_to_the_outputs(tmp_path):
    result = launch('--world', str(SHORT_WORLD), '--faults', 'scan_drop_probability=0.3',
                    'odom_noise.position=0.01', '--out', str(tmp_path), '--quiet',
                    '--no-figures')
    assert result.returncode == 0, result.stderr[-3000:]
    world = yaml.safe_load((tmp_path / parameters.FAULTED_WORLD_NAME).read_text())
    faults = {'scan_drop_probability': 0.3, 'odom_noise': {'position': 0.01}}
    assert world['faults'] == faults
    assert world['obstacles'] == yaml.safe_load(SHORT_WORLD.read_text())['obstacles']
    metrics = json.loads((tmp_path / 'metrics.json').read_text())
    assert metrics['faults'] == faults and metrics['driver'] is None
    params = yaml.safe_load((tmp_path / 'params.yaml').read_text())
    assert params['sim_node']['ros__parameters']['world'] == str(
        (tmp_path / parameters.FAULTED_WORLD_NAME).resolve())
    # The simulator ran it: a step whose scan was dropped gets no command computed for it.
    rows = read_trajectory_csv(tmp_path / 'trajectory.csv')
    assert sum(row['status'] is None for row in rows[:-1]) > 0.1 * len(rows)


@pytest.fixture(scope='module')
def random_walk_runs(tmp_path_factory):
    """The random-walk driver on the short world, twice in one process, once in processes."""
    out = tmp_path_factory.mktemp('random_walk')
    runs = {}
    for name, extra in (('first', []), ('second', []), ('processes', ['--processes'])):
        result = launch('--world', str(SHORT_WORLD), '--method', 'dlgp_cbf', '--driver',
                        'random_walk', '--seed', '3', '--out', str(out / name), '--quiet',
                        '--no-figures', *extra)
        assert result.returncode == 0, result.stderr[-3000:]
        runs[name] = out / name
    return runs


def test_lockstep_runs_behind_the_random_walk_driver_repeat_exactly(random_walk_runs):
    first, second = (without_timing(read_trajectory_csv(random_walk_runs[name] / 'trajectory.csv'))
                     for name in ('first', 'second'))
    assert first == second


def test_separate_processes_give_the_same_driven_episode_as_one_process(
        random_walk_runs):
    # The controller waits for the driver's answer (cmd_in_sync answer), so timing between
    # processes does not decide which command a step filters; the recorder files each
    # controller status in the row of its stamp.
    first, separate = (without_timing(read_trajectory_csv(random_walk_runs[name]
                                                          / 'trajectory.csv'))
                       for name in ('first', 'processes'))
    assert len(first) > 100
    assert separate == first


def test_the_filter_passes_most_random_walk_commands_and_changes_some(random_walk_runs):
    metrics = json.loads((random_walk_runs['first'] / 'metrics.json').read_text())
    assert metrics['driver'] == 'random_walk'
    assert 0.5 < metrics['filter_passthrough_fraction'] < 1.0
    rows = read_trajectory_csv(random_walk_runs['first'] / 'trajectory.csv')
    # The driver's first command reached the controller with the first step's sensors.
    assert rows[0]['status'] == 'solved'


def straight_driver_run(out, policy):
    """DLGP-CBF+ filtering the straight driver on the short world with ``filter_policy``."""
    params = out / 'policy.yaml'
    out.mkdir(parents=True, exist_ok=True)
    params.write_text(yaml.safe_dump(
        {'controller_node': {'ros__parameters': {'filter_policy': policy}}}))
    result = launch('--world', str(SHORT_WORLD), '--method', 'dlgp_cbf_plus', '--driver',
                    'straight', '--params', str(params), '--out', str(out), '--quiet',
                    '--no-figures')
    assert result.returncode == 0, result.stderr[-3000:]
    metrics = json.loads((out / 'metrics.json').read_text())
    assert not metrics['collided'] and metrics['min_clearance_m'] > 0.0
    return metrics, read_trajectory_csv(out / 'trajectory.csv')


def test_slow_down_stops_a_straight_driver_in_front_of_the_obstacle_on_its_line(tmp_path):
    metrics, rows = straight_driver_run(tmp_path, 'slow_down')
    # The cylinder (radius 0.4 m at (2.5, 0.3)) is on the driven line: the robot keeps the
    # line, slows down and comes to rest in front of it.
    assert max(row['v'] for row in rows) == pytest.approx(0.8)
    assert max(abs(row['y']) for row in rows) < 1e-6
    assert abs(rows[-1]['v']) < 0.01 and rows[-1]['x'] < 2.5 - 0.4
    assert 0.0 < metrics['filter_passthrough_fraction'] < 1.0


def test_minimal_deviation_steers_a_straight_driver_around_the_obstacle(tmp_path):
    metrics, rows = straight_driver_run(tmp_path, 'minimal_deviation')
    # Full speed straight ahead asked for all along: passed unchanged in the open, turned away
    # from the cylinder near it.
    assert max(row['v'] for row in rows) == pytest.approx(0.8)
    assert rows[-1]['x'] > 2.9 and max(-row['y'] for row in rows) > 0.5
    assert 0.0 < metrics['filter_passthrough_fraction'] < 1.0

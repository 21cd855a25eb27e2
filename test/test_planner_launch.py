"""``--nominal`` reaches the controller from the launcher, the experiment and the campaign; a
closed-loop run with the planner passes a thin wall and repeats exactly (lockstep)."""

import json
import os
from pathlib import Path
import subprocess
import sys

import pytest

from dlgp_cbf_ros import campaign, experiment, launch_all
from dlgp_cbf_ros.launcher import parameters, stack
from dlgp_cbf_ros.sim.robot import MODELS
from dlgp_cbf_ros.sim.world import load_world

REPO = Path(__file__).resolve().parent.parent
SHORT_WORLD = REPO / 'worlds' / 'one_static.yaml'
# A 3 m wall, 0.1 m thick, across the straight route (the go-to-goal deadlock of issue 12).
THIN_WALL = '''name: thin_wall
robot: {model: burger, preset: paper, start: [0.0, 0.0, 0.0]}
goal: [6.0, 0.0]
sensor: {type: vlp16, range_min: 0.1}
time_limit: 40.0
obstacles:
  - {name: wall, shape: box, size: [0.1, 3.0, 0.5], position: [3.0, 0.0]}
'''
# Until the perception node publishes obstacle_memory, plan on its memoryless grid.
GRID_MAP = '''controller_node:
  ros__parameters:
    map_topic: obstacle_grid
'''
TIMING_KEYS = {'wall_time_s', 'mean_step_compute_ms', 'real_time_factor'}


@pytest.mark.parametrize('nominal', ['goal', 'planner'])
def test_launcher_passes_the_nominal_and_the_footprint_to_the_controller(nominal):
    args = launch_all.parse_args(['--world', str(SHORT_WORLD), '--nominal', nominal])
    world = load_world(args.world)
    controller = parameters.run_overrides(args, world)['controller_node']['ros__parameters']
    assert controller['nominal'] == nominal
    assert controller['footprint_radius'] == MODELS[world.robot.model].footprint_radius
    assert stack.run_name('dlgp_cbf', nominal) == (
        'dlgp_cbf' if nominal == 'goal' else 'dlgp_cbf_planner')


def test_launcher_default_nominal_is_the_papers_go_to_goal_and_others_are_refused(capsys):
    assert launch_all.parse_args(['--world', str(SHORT_WORLD)]).nominal == 'goal'
    with pytest.raises(SystemExit) as exit_info:
        launch_all.parse_args(['--world', str(SHORT_WORLD), '--nominal', 'teleport'])
    assert exit_info.value.code == 2 and 'invalid choice' in capsys.readouterr().err


def test_experiment_runs_each_method_with_the_nominal_into_its_own_directory(tmp_path,
                                                                             monkeypatch):
    commands = []

    class FakeRun:
        def __init__(self, command, **kwargs):
            commands.append(command)
            self.stdout, self.returncode = iter(()), 0

        def wait(self):
            return 0

    monkeypatch.setattr(experiment.subprocess, 'Popen', FakeRun)
    args = experiment.parse_args(['--world', str(SHORT_WORLD), '--nominal', 'planner',
                                  '--out', str(tmp_path)])
    (tmp_path / 'mpc_dcbf_planner').mkdir()
    (tmp_path / 'mpc_dcbf_planner' / 'metrics.json').write_text('{"reached_goal": true}')
    assert experiment.run_method(args, 'mpc_dcbf') == {'reached_goal': True}
    command = commands[0]
    assert command[command.index('--nominal') + 1] == 'planner'
    assert command[command.index('--out') + 1] == str(tmp_path / 'mpc_dcbf_planner')
    assert experiment.parse_args(['--world', str(SHORT_WORLD)]).nominal == 'goal'


def test_campaign_jobs_carry_the_nominal_into_directories_and_command_lines(tmp_path,
                                                                            monkeypatch):
    submitted = []
    monkeypatch.setattr(campaign, 'run_campaign',
                        lambda jobs, executor, report, resume: submitted.extend(jobs) or [])
    assert campaign.main(['--worlds', str(SHORT_WORLD), '--methods', 'dlgp_cbf', 'mpc_dcbf',
                          '--nominal', 'planner', '--out', str(tmp_path)]) == 0
    assert [job.nominal for job in submitted] == ['planner', 'planner']
    assert [Path(job.out).relative_to(tmp_path) for job in submitted] == [
        Path('runs/one_static/dlgp_cbf_planner'), Path('runs/one_static/mpc_dcbf_planner')]
    ran = []
    monkeypatch.setattr(campaign, 'run_launch_all', lambda arguments, timeout: ran.append(
        arguments) or (1, 'stopped here'))
    campaign.run_job(submitted[0])
    assert ran[0][ran[0].index('--nominal') + 1] == 'planner'
    assert campaign.Job('w.yaml', 'gp_cbf', 0, '').nominal == 'goal'


def launch(*arguments):
    env = dict(os.environ)
    env.pop('ROS_DOMAIN_ID', None)  # the launcher must choose its own
    return subprocess.run([sys.executable, '-m', 'dlgp_cbf_ros.launch_all', *arguments],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=300)


def test_planner_passes_a_thin_wall_and_the_lockstep_run_repeats_exactly(tmp_path):
    world = tmp_path / 'thin_wall.yaml'
    world.write_text(THIN_WALL)
    grid_map = tmp_path / 'grid_map.yaml'
    grid_map.write_text(GRID_MAP)
    runs = []
    for run in ('first', 'second'):
        result = launch('--world', str(world), '--method', 'dlgp_cbf', '--nominal', 'planner',
                        '--params', str(grid_map), '--out', str(tmp_path / run), '--quiet',
                        '--no-figures')
        assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
        runs.append(tmp_path / run)
    metrics = [json.loads((run / 'metrics.json').read_text()) for run in runs]
    assert metrics[0]['reached_goal'] and not metrics[0]['collided'], metrics[0]
    assert metrics[0]['nominal'] == 'planner'
    assert ({k: v for k, v in metrics[0].items() if k not in TIMING_KEYS}
            == {k: v for k, v in metrics[1].items() if k not in TIMING_KEYS})
    trajectories = [(run / 'trajectory.csv').read_text().splitlines() for run in runs]
    compute = trajectories[0][0].split(',').index('step_compute_ms')

    def without_compute_time(rows):
        return [row.split(',')[:compute] + row.split(',')[compute + 1:] for row in rows]
    assert without_compute_time(trajectories[0]) == without_compute_time(trajectories[1])


@pytest.mark.parametrize('escape', [False, True])
def test_go_to_goal_stops_at_a_thin_wall_unless_the_stall_escape_leads_it_round(
        tmp_path, escape):
    world = tmp_path / 'thin_wall.yaml'
    world.write_text(THIN_WALL)
    params = tmp_path / 'escape.yaml'
    params.write_text('controller_node:\n  ros__parameters:\n'
                      f'    stall_escape: {str(escape).lower()}\n')
    result = launch('--world', str(world), '--method', 'dlgp_cbf_plus', '--params', str(params),
                    '--out', str(tmp_path / 'run'), '--quiet', '--no-figures')
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    metrics = json.loads((tmp_path / 'run' / 'metrics.json').read_text())
    assert not metrics['collided'], metrics
    assert metrics['reached_goal'] == escape, metrics

"""Campaign pieces: random worlds are valid and feasible, lost runs are run again, --resume.

The statistics are in test_campaign_stats.py, the engines in test_campaign_engines.py.
"""

from concurrent.futures import ThreadPoolExecutor
import json
from pathlib import Path
import threading

from campaign_results import make_result
import numpy as np
import pytest

from dlgp_cbf_ros import campaign
from dlgp_cbf_ros.sim.robot import MODELS
from dlgp_cbf_ros.sim.world import load_world
from dlgp_cbf_ros.worldgen import CLEAR_MARGIN, random_world_dict, write_random_worlds


def test_random_worlds_keep_start_and_goal_clear_over_every_obstacle_sweep(tmp_path):
    paths = write_random_worlds(25, seed=3, out_dir=tmp_path)
    footprint = MODELS['burger'].footprint_radius
    for path in paths:
        world = load_world(path)
        assert any(o.is_dynamic for o in world.obstacles)
        assert any(not o.is_dynamic for o in world.obstacles)
        start = np.array(world.robot.start[:2])
        for t in np.arange(0.0, 60.0, 0.25):
            for end in (start, world.goal):
                assert world.surface_distances(end, t).min() >= footprint + CLEAR_MARGIN - 1e-9


def test_random_world_depends_only_on_seed_and_index():
    assert random_world_dict(7, seed=1) == random_world_dict(7, seed=1)
    assert random_world_dict(7, seed=1) != random_world_dict(7, seed=2)
    assert random_world_dict(7, seed=1) != random_world_dict(8, seed=1)


def test_expand_worlds_rejects_bad_specs(tmp_path):
    with pytest.raises(ValueError, match='random:N'):
        campaign.expand_worlds(['random:M=3'], tmp_path)
    with pytest.raises(ValueError, match='not found'):
        campaign.expand_worlds(['no/such/world.yaml'], tmp_path)
    assert len(campaign.expand_worlds(['random:N=2,seed=5'], tmp_path)) == 2


def test_outcome_line_names_the_fault_and_the_contact():
    describe = campaign.describe_outcome
    assert describe(make_result('m', True, False, 0.3, 20.04)['metrics']) == 'reached in 20.0 s'
    assert describe(make_result('m', False, False, 0.3, None)['metrics']) == 'time limit'
    assert describe(make_result('m', False, True, -0.01, None, at_fault=True)['metrics']) == (
        'collision, at fault (pole: static, robot approach 0.40 m/s)')
    assert describe(make_result('m', False, True, -0.01, None, at_fault=False)['metrics']) == (
        'collision, not at fault (pole: moving at 0.50 m/s, robot approach 0.40 m/s)')
    assert 'fault unknown' in describe(make_result('m', False, True, -0.01, None)['metrics'])


def test_run_campaign_uses_any_executor_and_reports_progress(monkeypatch):
    monkeypatch.setattr(campaign, 'run_job', lambda job, resume: {
        'job': {'world': job.world, 'method': job.method}, 'error': 'skipped'})
    jobs = [campaign.Job(f'w{i}.yaml', 'gp_cbf', 0, '') for i in range(3)]
    lines = []
    with ThreadPoolExecutor(max_workers=2) as executor:
        results = campaign.run_campaign(jobs, executor, report=lines.append)
    assert len(results) == 3
    assert lines[-1].startswith(campaign.progress_bar(3, 3))
    assert campaign.progress_bar(1, 4, width=8) == '[##......] 1/4'


def test_resume_reuses_a_stored_run_instead_of_running_it(tmp_path, monkeypatch):
    (tmp_path / 'metrics.json').write_text('{"reached_goal": true}')
    monkeypatch.setattr(campaign, 'run_launch_all', lambda *a: pytest.fail('ran again'))
    job = campaign.Job('w.yaml', 'gp_cbf', 0, str(tmp_path))
    assert campaign.run_job(job, resume=True)['metrics'] == {'reached_goal': True}


REPO = Path(__file__).resolve().parent.parent
STORED_METRICS = make_result('gp_cbf', True, False, 0.3, 12.0)['metrics']


def _fake_launches(monkeypatch, return_codes):
    """Make ``launch_all`` exit with each of ``return_codes`` in turn (0: store metrics)."""
    commands = []

    def run(command, timeout):
        commands.append(command)
        code = return_codes[len(commands) - 1]
        if code == 0:
            out = Path(command[command.index('--out') + 1])
            out.mkdir(parents=True, exist_ok=True)
            (out / 'metrics.json').write_text(json.dumps(STORED_METRICS))
        return code, ''
    monkeypatch.setattr(campaign, 'run_launch_all', run)
    return commands


def test_a_failed_run_keeps_its_whole_output_and_names_its_exit_code(tmp_path, monkeypatch):
    output = ''.join(f'line {k}\n' for k in range(10))
    monkeypatch.setattr(campaign, 'run_launch_all', lambda command, timeout: (1, output))
    result = campaign.run_job(campaign.Job('w.yaml', 'mpc_dcbf', 0, str(tmp_path / 'run')))
    log = tmp_path / 'run' / campaign.FAILED_RUN_LOG
    assert result['error'] == (f'launch_all exited with code 1: line 7 | line 8 | line 9 '
                               f'(all of it: {log})')
    assert log.read_text() == output


def test_a_run_whose_process_was_killed_runs_once_more_and_is_marked_retried(tmp_path,
                                                                             monkeypatch):
    commands = _fake_launches(monkeypatch, [-9, 0])
    lines = []
    with ThreadPoolExecutor(max_workers=1) as executor:
        [result] = campaign.run_campaign([campaign.Job('w.yaml', 'gp_cbf', 0, str(tmp_path))],
                                         executor, report=lines.append)
    assert len(commands) == 2
    assert result['metrics'] == STORED_METRICS
    assert result['retried'] == 'run lost (RunKilled: launch_all killed by SIGKILL)'
    assert lines[0].endswith('w gp_cbf: run lost (RunKilled: launch_all killed by SIGKILL), '
                             'running it again')
    assert lines[1].endswith('w gp_cbf: reached in 12.0 s')


def test_a_run_lost_twice_is_recorded_as_failed_without_a_third_try(tmp_path, monkeypatch):
    commands = _fake_launches(monkeypatch, [-9, -15, 0])
    with ThreadPoolExecutor(max_workers=1) as executor:
        [result] = campaign.run_campaign([campaign.Job('w.yaml', 'gp_cbf', 0, str(tmp_path))],
                                         executor, report=lambda line: None)
    assert len(commands) == 2
    assert 'metrics' not in result
    assert result['error'] == 'run lost (RunKilled: launch_all killed by SIGTERM) twice'


def test_results_come_back_in_job_order_whatever_order_runs_end_in(monkeypatch):
    first_may_end = threading.Event()  # set once a run was reported: the second one

    def run_job(job, resume):
        if job.world == 'first.yaml':
            first_may_end.wait()
        return {'job': {'world': job.world, 'method': job.method}, 'error': 'skipped'}
    monkeypatch.setattr(campaign, 'run_job', run_job)
    jobs = [campaign.Job(world, 'gp_cbf', 0, '') for world in ('first.yaml', 'second.yaml')]
    lines = []
    with ThreadPoolExecutor(max_workers=2) as executor:
        results = campaign.run_campaign(
            jobs, executor, report=lambda line: lines.append(line) or first_may_end.set())
    assert [r['job']['world'] for r in results] == ['first.yaml', 'second.yaml']
    assert 'second' in lines[0] and 'first' in lines[1]


def test_resume_never_reruns_a_stored_run(tmp_path, monkeypatch):
    world = REPO / 'worlds' / 'one_static.yaml'
    for method in ('gp_cbf', 'mpc_dcbf'):
        run_dir = tmp_path / 'runs' / 'one_static' / method
        run_dir.mkdir(parents=True)
        (run_dir / 'metrics.json').write_text(json.dumps(STORED_METRICS))
    monkeypatch.setattr(campaign, 'run_launch_all', lambda *a: pytest.fail('ran again'))
    assert campaign.main(['--worlds', str(world), '--methods', 'gp_cbf', 'mpc_dcbf',
                          '--out', str(tmp_path), '--resume']) == 0
    lines = (tmp_path / 'runs.jsonl').read_text().splitlines()
    assert [json.loads(line)['metrics'] for line in lines] == [STORED_METRICS] * 2
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['all']['gp_cbf']['success_rate'] == 1.0
    assert summary['comparisons']['all'][0]['pairs'] == 1
    assert (tmp_path / 'figures' / 'outcomes.png').is_file()


def test_an_address_needs_a_cluster_executor(capsys):
    with pytest.raises(SystemExit) as exit_info:
        campaign.parse_args(['--worlds', 'w.yaml', '--address', 'tcp://127.0.0.1:8786'])
    assert exit_info.value.code == 2
    assert '--address needs --executor dask or ray' in capsys.readouterr().err


def test_a_missing_engine_package_is_a_usage_error_that_names_it(monkeypatch, capsys):
    def make_executor(kind, workers, address):
        raise ImportError("No module named 'ray'", name='ray')
    monkeypatch.setattr(campaign, 'make_executor', make_executor)
    world = REPO / 'worlds' / 'one_static.yaml'
    assert campaign.main(['--worlds', str(world), '--executor', 'ray']) == 2
    assert 'needs ray (Ray: pip install -r requirements-ray.txt)' in capsys.readouterr().err

"""Campaign pieces: random worlds are valid and feasible, summaries are correct statistics."""

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from scipy import stats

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


def test_mean_interval_matches_student_t():
    values = [1.0, 2.0, 4.0, 7.0]
    mean, low, high = campaign.mean_interval(values)
    half = stats.t.ppf(0.975, 3) * np.std(values, ddof=1) / 2.0
    assert mean == pytest.approx(3.5)
    assert (low, high) == pytest.approx((3.5 - half, 3.5 + half))
    assert campaign.mean_interval([None]) == (None, None, None)


def _result(method, reached, collided, clearance, arrival, at_fault=None, unsafe=0.0,
            speed=None):
    """One run's result; a collision with ``at_fault`` None was stored without a contact."""
    if not collided or at_fault is None:
        fault = dict.fromkeys(('at_fault_collision', 'not_at_fault_collision'),
                              None if collided else False)
    else:
        fault = {'at_fault_collision': at_fault, 'not_at_fault_collision': not at_fault,
                 'contact_obstacle': 'pole', 'contact_approach_speed_m_s': 0.4,
                 'contact_obstacle_speed_m_s': 0.0 if at_fault else 0.5}
    return {'job': {'world': 'w.yaml', 'method': method, 'seed': 0, 'out': ''},
            'metrics': {'reached_goal': reached, 'collided': collided, **fault,
                        'unsafe_belief_fraction': unsafe,
                        'max_speed_toward_obstacle_in_unsafe_set': speed,
                        'min_clearance_m': clearance, 'arrival_time_s': arrival}}


def test_summary_counts_success_collision_and_failed_runs():
    results = [_result('dlgp_cbf', True, False, 0.3, 20.0),
               _result('dlgp_cbf', False, True, -0.01, None, at_fault=True),
               {'job': {'world': 'w.yaml', 'method': 'dlgp_cbf', 'seed': 0, 'out': ''},
                'error': 'crashed'},
               _result('gp_cbf', True, False, 0.2, 25.0)]
    summary = campaign.summarise(results, ['dlgp_cbf', 'gp_cbf'])
    assert summary['dlgp_cbf']['runs'] == 3
    assert summary['dlgp_cbf']['failed_runs'] == 1
    assert summary['dlgp_cbf']['success_rate'] == pytest.approx(1 / 3)
    assert summary['dlgp_cbf']['collision_rate'] == pytest.approx(1 / 3)
    assert summary['dlgp_cbf']['arrival_time_s'][0] == pytest.approx(20.0)
    assert summary['gp_cbf']['success_rate'] == 1.0
    assert '| dlgp_cbf | 3 | 33% | 33% |' in campaign.format_summary(summary)


def test_summary_splits_collisions_by_fault_and_counts_time_outs():
    results = [_result('gp_cbf', False, True, -0.01, None, at_fault=True, unsafe=0.1),
               _result('gp_cbf', False, True, -0.02, None, at_fault=True, unsafe=0.3,
                       speed=0.8),
               _result('gp_cbf', False, True, -0.01, None, at_fault=False, unsafe=0.2,
                       speed=0.1),
               _result('gp_cbf', False, True, -0.01, None),  # stored without a contact record
               _result('gp_cbf', False, False, 0.4, None, unsafe=0.0),
               _result('gp_cbf', True, False, 0.3, 20.0, unsafe=0.0)]
    row = campaign.summarise(results, ['gp_cbf'])['gp_cbf']
    assert (row['at_fault_collisions'], row['not_at_fault_collisions']) == (2, 1)
    assert row['collision_rate'] == pytest.approx(4 / 6)
    assert row['time_limit_rate'] == pytest.approx(1 / 6)
    assert row['unsafe_belief_fraction'][0] == pytest.approx(0.1)
    assert row['max_speed_toward_obstacle_in_unsafe_set'] == 0.8
    table = campaign.format_summary({'gp_cbf': row})
    assert '| gp_cbf | 6 | 17% | 67% | 2 | 1 | 17% | 10.0 [' in table
    assert '| 0.80 |' in table


def test_outcome_line_names_the_fault_and_the_contact():
    describe = campaign.describe_outcome
    assert describe(_result('m', True, False, 0.3, 20.04)['metrics']) == 'reached in 20.0 s'
    assert describe(_result('m', False, False, 0.3, None)['metrics']) == 'time limit'
    assert describe(_result('m', False, True, -0.01, None, at_fault=True)['metrics']) == (
        'collision, at fault (pole: static, robot approach 0.40 m/s)')
    assert describe(_result('m', False, True, -0.01, None, at_fault=False)['metrics']) == (
        'collision, not at fault (pole: moving at 0.50 m/s, robot approach 0.40 m/s)')
    assert 'fault unknown' in describe(_result('m', False, True, -0.01, None)['metrics'])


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
    monkeypatch.setattr(campaign.subprocess, 'run', lambda *a, **k: pytest.fail('ran again'))
    job = campaign.Job('w.yaml', 'gp_cbf', 0, str(tmp_path))
    assert campaign.run_job(job, resume=True)['metrics'] == {'reached_goal': True}


def test_generated_worlds_are_grouped_by_family_and_other_worlds_by_name():
    assert campaign.world_family('/tmp/out/worlds/clutter_0_017.yaml') == 'clutter'
    assert campaign.world_family('runs/random_3_120.yaml') == 'random'
    assert campaign.world_family('worlds/paper.yaml') == 'paper'
    results = []
    for world, reached in (('a/clutter_0_000.yaml', True), ('a/clutter_0_001.yaml', False),
                           ('a/walls_0_000.yaml', True)):
        result = _result('dlgp_cbf', reached, False, 0.3, 20.0 if reached else None)
        result['job']['world'] = world
        results.append(result)
    families = campaign.summarise_by_family(results, ['dlgp_cbf'])
    assert list(families) == ['clutter', 'walls']
    assert families['clutter']['dlgp_cbf']['runs'] == 2
    assert families['clutter']['dlgp_cbf']['success_rate'] == pytest.approx(0.5)
    assert families['walls']['dlgp_cbf']['success_rate'] == 1.0

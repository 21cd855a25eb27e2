"""Campaign statistics: Wilson and Student-t intervals, summaries, McNemar's exact test."""

from campaign_results import crashed_result, make_result
import numpy as np
import pytest
from scipy import stats

from dlgp_cbf_ros import campaign_stats


def test_mean_interval_matches_student_t():
    values = [1.0, 2.0, 4.0, 7.0]
    mean, low, high = campaign_stats.mean_interval(values)
    half = stats.t.ppf(0.975, 3) * np.std(values, ddof=1) / 2.0
    assert mean == pytest.approx(3.5)
    assert (low, high) == pytest.approx((3.5 - half, 3.5 + half))
    assert campaign_stats.mean_interval([None]) == (None, None, None)


def test_mean_interval_of_a_bounded_quantity_stays_within_its_bounds():
    mostly_zero = [0.0] * 9 + [0.05]
    mean, low, high = campaign_stats.mean_interval(mostly_zero, bounds=(0.0, 1.0))
    assert campaign_stats.mean_interval(mostly_zero)[1] < 0.0
    assert mean == pytest.approx(0.005) and low == 0.0 and 0.005 < high < 1.0


def test_a_campaign_of_one_method_says_there_is_no_paired_comparison():
    assert campaign_stats.format_comparisons([]) == '(One method: no paired comparison.)'


def test_rate_interval_is_the_wilson_score_interval():
    # Wilson 95 % bounds, z = 1.959964: (p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n).
    assert campaign_stats.rate_interval(5, 10) == pytest.approx([0.236593, 0.763407], abs=1e-6)
    assert campaign_stats.rate_interval(0, 10) == pytest.approx([0.0, 0.277533], abs=1e-6)
    assert campaign_stats.rate_interval(10, 10) == pytest.approx([0.722467, 1.0], abs=1e-6)
    assert campaign_stats.rate_interval(1, 3) == pytest.approx([0.061492, 0.792340], abs=1e-6)
    assert campaign_stats.rate_interval(0, 0) is None


def test_mcnemar_exact_p_is_the_binomial_test_of_the_discordant_pairs():
    # Two-sided: 2 * P(X <= min(b, c)) for X ~ Binomial(b + c, 1/2), capped at 1.
    assert campaign_stats.mcnemar_exact_p(1, 6) == pytest.approx(16 / 128)
    assert campaign_stats.mcnemar_exact_p(0, 5) == pytest.approx(2 / 32)
    assert campaign_stats.mcnemar_exact_p(8, 2) == pytest.approx(112 / 1024)
    assert campaign_stats.mcnemar_exact_p(3, 3) == 1.0
    assert campaign_stats.mcnemar_exact_p(0, 0) == 1.0


def test_summary_counts_success_collision_and_failed_runs():
    results = [make_result('dlgp_cbf', True, False, 0.3, 20.0),
               make_result('dlgp_cbf', False, True, -0.01, None, at_fault=True),
               crashed_result('dlgp_cbf'),
               make_result('gp_cbf', True, False, 0.2, 25.0)]
    summary = campaign_stats.summarise(results, ['dlgp_cbf', 'gp_cbf'])
    row = summary['dlgp_cbf']
    assert row['runs'] == 3
    assert row['failed_runs'] == 1
    assert row['success_rate'] == pytest.approx(1 / 3)
    assert row['success_rate_ci95'] == pytest.approx(campaign_stats.rate_interval(1, 3))
    assert row['collision_rate'] == pytest.approx(1 / 3)
    assert row['arrival_time_s'][0] == pytest.approx(20.0)
    assert summary['gp_cbf']['success_rate'] == 1.0
    assert '| dlgp_cbf | 3 | 33% [6, 79] | 33% [6, 79] |' in campaign_stats.format_summary(
        summary)


def test_summary_splits_collisions_by_fault_and_counts_time_outs():
    results = [make_result('gp_cbf', False, True, -0.01, None, at_fault=True, unsafe=0.1),
               make_result('gp_cbf', False, True, -0.02, None, at_fault=True, unsafe=0.3,
                           speed=0.8),
               make_result('gp_cbf', False, True, -0.01, None, at_fault=False, unsafe=0.2,
                           speed=0.1),
               make_result('gp_cbf', False, True, -0.01, None),  # stored without a contact
               make_result('gp_cbf', False, False, 0.4, None, unsafe=0.0),
               make_result('gp_cbf', True, False, 0.3, 20.0, unsafe=0.0)]
    row = campaign_stats.summarise(results, ['gp_cbf'])['gp_cbf']
    assert (row['at_fault_collisions'], row['not_at_fault_collisions']) == (2, 1)
    assert row['at_fault_collision_rate_ci95'] == pytest.approx(
        campaign_stats.rate_interval(2, 6))
    assert row['collision_rate'] == pytest.approx(4 / 6)
    assert row['time_limit_rate'] == pytest.approx(1 / 6)
    assert row['unsafe_belief_fraction'][0] == pytest.approx(0.1)
    assert row['max_speed_toward_obstacle_in_unsafe_set'] == 0.8
    table = campaign_stats.format_summary({'gp_cbf': row})
    assert '| gp_cbf | 6 | 17% [3, 56] | 67% [30, 90] | 2 | 1 | 17% [3, 56] | 10.0 [' in table
    assert '| 0.80 |' in table


def test_generated_worlds_are_grouped_by_family_and_other_worlds_by_name():
    assert campaign_stats.world_family('/tmp/out/worlds/clutter_0_017.yaml') == 'clutter'
    assert campaign_stats.world_family('runs/random_3_120.yaml') == 'random'
    assert campaign_stats.world_family('worlds/paper.yaml') == 'paper'
    results = [make_result('dlgp_cbf', reached, False, 0.3, 20.0 if reached else None,
                           world=world)
               for world, reached in (('a/clutter_0_000.yaml', True),
                                      ('a/clutter_0_001.yaml', False),
                                      ('a/walls_0_000.yaml', True))]
    families = campaign_stats.summarise_by_family(results, ['dlgp_cbf'])
    assert list(families) == ['clutter', 'walls']
    assert families['clutter']['dlgp_cbf']['runs'] == 2
    assert families['clutter']['dlgp_cbf']['success_rate'] == pytest.approx(0.5)
    assert families['walls']['dlgp_cbf']['success_rate'] == 1.0


def _paired_results():
    """Return runs of three methods on eight worlds (a crashed run of b on the last one).

    a succeeds on every world, b on the first two, c on the first three and the last.
    """
    results = []
    for index in range(8):
        world = f'w/clutter_0_{index:03d}.yaml'
        results.append(make_result('a', True, False, 0.3, 20.0, world=world))
        if index == 7:
            results.append(crashed_result('b', world=world))
        else:
            results.append(make_result('b', index < 2, index >= 5, 0.2, None, world=world))
        results.append(make_result('c', index < 3 or index == 7, False, 0.2, None, world=world))
    return results


def test_paired_comparison_counts_discordant_worlds_and_skips_crashed_runs():
    rows = {tuple(row['methods']): row
            for row in campaign_stats.compare_pairs(_paired_results(), ['a', 'b', 'c'])}
    assert list(rows) == [('a', 'b'), ('a', 'c'), ('b', 'c')]
    a_b = rows[('a', 'b')]
    assert (a_b['pairs'], a_b['both_succeeded'], a_b['only_first_succeeded'],
            a_b['only_second_succeeded'], a_b['neither_succeeded']) == (7, 2, 5, 0, 0)
    assert a_b['mcnemar_p'] == pytest.approx(2 / 32)
    assert rows[('a', 'c')]['pairs'] == 8
    assert rows[('a', 'c')]['only_first_succeeded'] == 4
    assert rows[('a', 'c')]['mcnemar_p'] == pytest.approx(2 / 16)
    b_c = rows[('b', 'c')]
    assert (b_c['only_first_succeeded'], b_c['only_second_succeeded']) == (0, 1)
    assert b_c['mcnemar_p'] == 1.0


def test_statistics_have_comparisons_per_family_and_count_retried_runs():
    results = _paired_results()
    results[0]['job']['world'] = 'w/walls_0_000.yaml'
    results[1]['job']['world'] = 'w/walls_0_000.yaml'
    results[2]['retried'] = 'run lost (KilledWorker: ...)'
    statistics = campaign_stats.campaign_statistics(results, ['a', 'b'])
    assert list(statistics['families']) == ['walls', 'clutter']
    assert statistics['comparisons']['families']['walls'][0]['pairs'] == 1
    assert statistics['comparisons']['all'][0]['pairs'] == 7
    assert statistics['retried_runs'] == 1
    text = campaign_stats.format_statistics(statistics)
    assert '| a vs b | 7 | 2 | 5 | 0 | 0 | 0.0625 |' in text
    assert '### walls' in text and '### clutter' in text
    assert 'Runs run again after they were lost (their worker died): 1 (' in text

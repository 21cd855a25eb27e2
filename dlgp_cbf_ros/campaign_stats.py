"""Statistics of a campaign's results (pure), per family and method, and paired by world.

Rates have Wilson score intervals, means Student-t intervals (both 95 %), and every two methods
are compared on the worlds both ran with McNemar's exact test on success.

A *result* is one line of ``runs.jsonl``: ``{'job': {'world', 'method', 'seed', ...},
'metrics': {...}}`` for a finished run, ``'error'`` instead of ``'metrics'`` for a run that
crashed. *Success* is the goal reached without a collision; a crashed run counts as a run that
did not succeed (in the rates) and is left out of the paired comparisons.
"""

from itertools import combinations
import math
from pathlib import Path
import re

import numpy as np
from scipy import stats

CONFIDENCE = 0.95
# Names of generated worlds: <family>_<seed>_<index> (dlgp_cbf_ros.worldgen).
GENERATED_WORLD = re.compile(r'^(.+)_\d+_\d{3,}$')


def mean_interval(values, confidence=CONFIDENCE, bounds=(-math.inf, math.inf)):
    """Mean and two-sided Student-t confidence interval; (None, None, None) when empty.

    ``bounds`` is the range the quantity can take (a fraction: (0, 1)); the interval is cut
    to it, so that a share that is mostly zero does not get a negative lower end.
    """
    values = np.asarray([v for v in values if v is not None], dtype=float)
    if len(values) == 0:
        return None, None, None
    mean = float(values.mean())
    if len(values) == 1:
        return mean, None, None
    half = float(stats.t.ppf(0.5 + confidence / 2, len(values) - 1)
                 * values.std(ddof=1) / math.sqrt(len(values)))
    return mean, max(mean - half, bounds[0]), min(mean + half, bounds[1])


def rate_interval(count, trials, confidence=CONFIDENCE):
    """Wilson score interval of the rate ``count / trials``; None when there are no trials.

    Returns
    -------
    list of float or None
        ``[low, high]`` in [0, 1].
    """
    if trials == 0:
        return None
    interval = stats.binomtest(count, trials).proportion_ci(confidence, method='wilson')
    return [float(interval.low), float(interval.high)]


def succeeded(metrics):
    """Return whether a run reached the goal without a collision."""
    return bool(metrics['reached_goal'] and not metrics['collided'])


def summarise(results, methods):
    """Per-method outcome rates, collision accounting and clearance/arrival statistics.

    Every rate (``success_rate``, ``collision_rate``, ``at_fault_collision_rate``,
    ``not_at_fault_collision_rate``, ``time_limit_rate``) is over all runs of the method and has
    its 95 % Wilson interval under ``<name>_ci95``. ``at_fault_collisions`` /
    ``not_at_fault_collisions`` count the collided runs by the fault rule of
    :mod:`dlgp_cbf_ros.metrics` (a run stored without a contact record counts in neither);
    ``time_limit_rate`` is the share of runs that neither reached nor collided;
    ``max_speed_toward_obstacle_in_unsafe_set`` is the largest over the runs [m/s];
    ``unsafe_belief_fraction``, ``min_clearance_m`` [m] and ``arrival_time_s`` [s] (successful
    runs) are (mean, low, high) of :func:`mean_interval`.
    """
    summary = {}
    for method in methods:
        runs = [r for r in results if r['job']['method'] == method]
        ok = [r['metrics'] for r in runs if 'metrics' in r]
        reached = [m for m in ok if succeeded(m)]
        speeds = [m.get('max_speed_toward_obstacle_in_unsafe_set') for m in ok]
        speeds = [v for v in speeds if v is not None]
        counts = {
            'success': len(reached),
            'collision': sum(m['collided'] for m in ok),
            'at_fault_collision': sum(m.get('at_fault_collision') is True for m in ok),
            'not_at_fault_collision': sum(m.get('not_at_fault_collision') is True for m in ok),
            'time_limit': sum(not m['reached_goal'] and not m['collided'] for m in ok),
        }
        row = {'runs': len(runs), 'failed_runs': len(runs) - len(ok),
               'at_fault_collisions': counts['at_fault_collision'],
               'not_at_fault_collisions': counts['not_at_fault_collision']}
        for name, count in counts.items():
            row[f'{name}_rate'] = count / len(runs) if runs else None
            row[f'{name}_rate_ci95'] = rate_interval(count, len(runs))
        row.update({
            'unsafe_belief_fraction': mean_interval(
                [m.get('unsafe_belief_fraction') for m in ok], bounds=(0.0, 1.0)),
            'max_speed_toward_obstacle_in_unsafe_set': max(speeds) if speeds else None,
            'min_clearance_m': mean_interval([m['min_clearance_m'] for m in ok]),
            'arrival_time_s': mean_interval([m['arrival_time_s'] for m in reached],
                                            bounds=(0.0, math.inf)),
        })
        summary[method] = row
    return summary


def world_family(world):
    """Return a world file's family: clutter for a generated clutter_0_017.yaml, else the stem."""
    match = GENERATED_WORLD.match(Path(world).stem)
    return match.group(1) if match else Path(world).stem


def group_by_family(results):
    """{family: results of its worlds}, families in order of appearance."""
    families = {}
    for result in results:
        families.setdefault(world_family(result['job']['world']), []).append(result)
    return families


def summarise_by_family(results, methods):
    """{family: :func:`summarise` of that family's runs}, families in order of appearance."""
    return {family: summarise(runs, methods)
            for family, runs in group_by_family(results).items()}


def mcnemar_exact_p(only_first, only_second):
    """Two-sided exact McNemar p-value from the discordant pair counts.

    Under the null hypothesis (both methods succeed equally often) each discordant pair is a fair
    coin: the p-value is the two-sided binomial test of ``only_first`` successes in
    ``only_first + only_second`` trials at 0.5; 1.0 without discordant pairs.
    """
    discordant = only_first + only_second
    if discordant == 0:
        return 1.0
    return float(stats.binomtest(only_first, discordant, 0.5).pvalue)


def compare_pairs(results, methods):
    """Paired success comparison of every two methods over the worlds both ran.

    A pair is the two methods' runs of one world and seed; pairs with a crashed run are left out.

    Returns
    -------
    list of dict
        One per method pair (in the order of ``methods``): ``methods`` [first, second],
        ``pairs``, ``both_succeeded``, ``only_first_succeeded``, ``only_second_succeeded``,
        ``neither_succeeded`` and ``mcnemar_p`` (:func:`mcnemar_exact_p`).
    """
    outcome = {}
    for result in results:
        if 'metrics' in result:
            job = result['job']
            outcome[(job['method'], job['world'], job.get('seed'))] = succeeded(
                result['metrics'])
    comparisons = []
    for first, second in combinations(methods, 2):
        paired = [(success, outcome[(second, *episode)])
                  for (method, *episode), success in outcome.items()
                  if method == first and (second, *episode) in outcome]
        only_first = sum(a and not b for a, b in paired)
        only_second = sum(b and not a for a, b in paired)
        comparisons.append({
            'methods': [first, second], 'pairs': len(paired),
            'both_succeeded': sum(a and b for a, b in paired),
            'only_first_succeeded': only_first, 'only_second_succeeded': only_second,
            'neither_succeeded': sum(not a and not b for a, b in paired),
            'mcnemar_p': mcnemar_exact_p(only_first, only_second)})
    return comparisons


def campaign_statistics(results, methods):
    """Everything ``summary.json`` holds about the runs.

    Returns
    -------
    dict
        ``all`` and ``families`` ({family: ...}) of :func:`summarise`; ``comparisons`` with
        ``all`` and ``families`` of :func:`compare_pairs`; ``retried_runs``, the runs that were
        run again after they were lost (their worker died).
    """
    families = group_by_family(results)
    return {'all': summarise(results, methods),
            'families': {family: summarise(runs, methods) for family, runs in families.items()},
            'comparisons': {'all': compare_pairs(results, methods),
                            'families': {family: compare_pairs(runs, methods)
                                         for family, runs in families.items()}},
            'retried_runs': sum('retried' in result for result in results)}


def format_summary(summary):
    """Markdown table of :func:`summarise`'s result."""
    def interval(triple, digits, scale=1.0):
        mean, low, high = triple
        if mean is None:
            return '-'
        if low is None:
            return f'{scale * mean:.{digits}f}'
        return f'{scale * mean:.{digits}f} [{scale * low:.{digits}f}, {scale * high:.{digits}f}]'

    def rate(row, name):
        value, bounds = row[f'{name}_rate'], row[f'{name}_rate_ci95']
        if value is None:
            return '-'
        return f'{value:.0%} [{100 * bounds[0]:.0f}, {100 * bounds[1]:.0f}]'

    lines = ['| method | runs | success [95 % CI] | collision [95 % CI] | at fault | '
             'not at fault | time limit [95 % CI] | '
             'unsafe belief (% of steps), mean [95 % CI] | '
             'max. speed toward obstacle at h < 0 (m/s) | '
             'min. clearance (m), mean [95 % CI] | arrival (s), mean [95 % CI] |',
             '|---|---|---|---|---|---|---|---|---|---|---|']
    for method, row in summary.items():
        top_speed = row['max_speed_toward_obstacle_in_unsafe_set']
        speed = '-' if top_speed is None else f'{top_speed:.2f}'
        lines.append(f'| {method} | {row["runs"]} | {rate(row, "success")} | '
                     f'{rate(row, "collision")} | {row["at_fault_collisions"]} | '
                     f'{row["not_at_fault_collisions"]} | {rate(row, "time_limit")} | '
                     f'{interval(row["unsafe_belief_fraction"], 1, 100.0)} | {speed} | '
                     f'{interval(row["min_clearance_m"], 3)} | '
                     f'{interval(row["arrival_time_s"], 1)} |')
    return '\n'.join(lines)


def format_comparisons(comparisons):
    """Markdown table of :func:`compare_pairs`'s result (a sentence when there is no pair)."""
    if not comparisons:
        return '(One method: no paired comparison.)'
    lines = ['| first vs second | pairs | both succeeded | only first | only second | neither | '
             'McNemar exact p |',
             '|---|---|---|---|---|---|---|']
    for row in comparisons:
        first, second = row['methods']
        lines.append(f'| {first} vs {second} | {row["pairs"]} | {row["both_succeeded"]} | '
                     f'{row["only_first_succeeded"]} | {row["only_second_succeeded"]} | '
                     f'{row["neither_succeeded"]} | {row["mcnemar_p"]:.3g} |')
    return '\n'.join(lines)


def format_statistics(statistics):
    """``summary.md``'s sections for :func:`campaign_statistics`' result.

    A table over all worlds and the paired comparisons; with more than one family, both again for
    each family.
    """
    sections = ['### All worlds', '', format_summary(statistics['all']), '',
                'Paired success, same world (McNemar exact test on the discordant pairs):', '',
                format_comparisons(statistics['comparisons']['all'])]
    families = statistics['families']
    if len(families) > 1:
        for family, summary in families.items():
            sections += ['', f'### {family}', '', format_summary(summary), '',
                         format_comparisons(statistics['comparisons']['families'][family])]
    if statistics['retried_runs']:
        sections += ['', f'Runs run again after they were lost (their worker died): '
                     f'{statistics["retried_runs"]} (`retried` in runs.jsonl).']
    return '\n'.join(sections)

"""Figures of a campaign, from its results (the lines of ``runs.jsonl``).

- ``outcomes.png``: success and collision rates per family and method, bars with 95 % Wilson
  intervals (all worlds first when there is more than one family).
- ``clearance.png``: distribution of each run's minimum clearance per family and method (box:
  quartiles, whiskers 1.5 IQR, every run as a dot); below 0 the robot touched an obstacle.
- ``failures.png``: every run that finished without success (collision or time limit) as a
  thumbnail: its path over the world's obstacles at t = 0 (static black, movers in colour with
  their track over the run, hollow circle: the mover's centre when the run ended) and the end
  of the path (cross: collision, dot: time limit). Read from each run's ``trajectory.csv`` and
  world YAML.

The campaign writes them to ``<out>/figures/`` at its end;
``python -m dlgp_cbf_ros.figures.campaign <out>`` rebuilds them from ``<out>/runs.jsonl``.
"""

import argparse
import json
import math
from pathlib import Path
import sys

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402  (backend must be chosen first)
import numpy as np  # noqa: E402

from dlgp_cbf_ros.campaign_stats import (  # noqa: E402
    group_by_family, succeeded, summarise)
from dlgp_cbf_ros.figures.runs import draw_obstacles, METHOD_STYLE  # noqa: E402
from dlgp_cbf_ros.metrics import read_trajectory_csv  # noqa: E402
from dlgp_cbf_ros.sim.world import load_world  # noqa: E402

GALLERY_COLUMNS = 6
THUMBNAIL_SIZE = (2.6, 2.3)  # [inch]
THUMBNAIL_MARGIN = 1.0  # [m] around the path, start and goal


def _style(method):
    return METHOD_STYLE.get(method, (method, 'grey'))


def _groups(results):
    """[(label, results)]: all worlds (when several families), then each family."""
    families = group_by_family(results)
    groups = [('all worlds', results)] if len(families) > 1 else []
    return groups + list(families.items())


def draw_outcome_rates(results, methods, path):
    """Bar chart of success and collision rates with Wilson intervals; save to ``path``."""
    groups = [(label, summarise(runs, methods)) for label, runs in _groups(results)]
    figure, panels = plt.subplots(1, 2, figsize=(max(6.0, 1.2 * len(groups) * len(methods)), 3.8),
                                  sharey=True)
    width = 0.8 / len(methods)
    for axes, (rate, title) in zip(panels, (('success', 'success (goal, no collision)'),
                                            ('collision', 'collision'))):
        for k, method in enumerate(methods):
            label, colour = _style(method)
            x = np.arange(len(groups)) + (k - (len(methods) - 1) / 2) * width
            values = np.array([summary[method][f'{rate}_rate'] or 0.0 for _, summary in groups])
            bounds = np.array([summary[method][f'{rate}_rate_ci95'] or [0.0, 0.0]
                               for _, summary in groups])
            axes.bar(x, values, width, color=colour, label=label,
                     yerr=np.vstack([values - bounds[:, 0], bounds[:, 1] - values]),
                     capsize=3, error_kw={'linewidth': 1.0})
        axes.set_xticks(np.arange(len(groups)))
        axes.set_xticklabels([f'{label}\n(n = {max(s["runs"] for s in summary.values())})'
                              for label, summary in groups], fontsize=8)
        axes.set_ylim(0.0, 1.05)
        axes.set_title(f'{title}, 95 % Wilson interval', fontsize=9)
        axes.grid(axis='y', alpha=0.3)
    panels[0].set_ylabel('share of runs')
    panels[0].legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path


def draw_clearance(results, methods, path):
    """Box plots of the runs' minimum clearance per family and method; save to ``path``."""
    groups = _groups(results)
    figure, axes = plt.subplots(figsize=(max(6.0, 1.0 * len(groups) * len(methods)), 3.8))
    width = 0.8 / len(methods)
    for k, method in enumerate(methods):
        label, colour = _style(method)
        for g, (_, runs) in enumerate(groups):
            values = [r['metrics']['min_clearance_m'] for r in runs
                      if 'metrics' in r and r['job']['method'] == method
                      and r['metrics']['min_clearance_m'] is not None]
            if not values:
                continue
            x = g + (k - (len(methods) - 1) / 2) * width
            axes.boxplot([values], positions=[x], widths=0.8 * width, showfliers=False,
                         patch_artist=True, boxprops={'facecolor': colour, 'alpha': 0.35},
                         medianprops={'color': colour})
            axes.scatter(np.full(len(values), x), values, s=6, color=colour, zorder=3,
                         label=label if g == 0 else None)
    axes.axhline(0.0, color='black', linewidth=0.8)
    axes.set_xticks(np.arange(len(groups)))
    axes.set_xticklabels([label for label, _ in groups], fontsize=8)
    axes.set_xlim(-0.6, len(groups) - 0.4)
    axes.set_ylabel('min. clearance [m]')
    axes.set_title('minimum clearance of each run (< 0: contact)', fontsize=9)
    axes.grid(axis='y', alpha=0.3)
    axes.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path


def failed_runs(results):
    """Return the results of the runs that finished without success, in their order."""
    return [r for r in results if 'metrics' in r and not succeeded(r['metrics'])]


def draw_failure_thumbnail(axes, result):
    """Draw one failed run (see the module docstring) into ``axes``."""
    job, metrics = result['job'], result['metrics']
    outcome = 'collision' if metrics['collided'] else 'time limit'
    axes.set_title(f'{Path(job["world"]).stem}\n{job["method"]}: {outcome}', fontsize=7)
    axes.tick_params(labelsize=5)
    trajectory = Path(job['out']) / 'trajectory.csv'
    if not trajectory.is_file() or not Path(job['world']).is_file():
        axes.text(0.5, 0.5, 'trajectory or world\nnot found', ha='center', va='center',
                  fontsize=7, transform=axes.transAxes)
        return
    world = load_world(job['world'])
    rows = read_trajectory_csv(trajectory)
    xy = np.array([[row['x'], row['y']] for row in rows], dtype=float)
    end_time = rows[-1]['time']
    for obstacle, colour in draw_obstacles(axes, world):
        track = np.array([obstacle.position_at(t) for t in np.linspace(0.0, end_time, 100)])
        axes.plot(track[:, 0], track[:, 1], color=colour, linewidth=0.6, alpha=0.6)
        axes.plot(*track[-1], 'o', markerfacecolor='none', markeredgecolor=colour,
                  markersize=5)
    _, colour = _style(job['method'])
    axes.plot(xy[:, 0], xy[:, 1], color=colour, linewidth=1.2)
    axes.plot(*xy[-1], 'x' if metrics['collided'] else 'o', color=colour, markersize=6)
    axes.plot(*world.robot.start[:2], 'ks', markersize=3)
    axes.plot(*world.goal, 'k*', markersize=6)
    region = np.vstack([xy, [world.robot.start[:2], world.goal]])
    low = np.nanmin(region, axis=0) - THUMBNAIL_MARGIN
    high = np.nanmax(region, axis=0) + THUMBNAIL_MARGIN
    axes.set_xlim(low[0], high[0])
    axes.set_ylim(low[1], high[1])
    axes.set_aspect('equal')


def draw_failure_gallery(results, path, columns=GALLERY_COLUMNS):
    """Draw every failed run as a thumbnail into one PNG at ``path``."""
    failed = failed_runs(results)
    # At least ``columns`` wide, square-ish for many thumbnails.
    columns = max(1, min(max(columns, math.ceil(math.sqrt(len(failed)))), len(failed)))
    rows = max(1, math.ceil(len(failed) / columns))
    figure, grid = plt.subplots(rows, columns, squeeze=False,
                                figsize=(THUMBNAIL_SIZE[0] * columns, THUMBNAIL_SIZE[1] * rows))
    cells = list(grid.flat)
    for axes, result in zip(cells, failed):
        draw_failure_thumbnail(axes, result)
    for axes in cells[len(failed):]:
        axes.axis('off')
    if not failed:
        cells[0].text(0.5, 0.5, 'no failed runs', ha='center', va='center')
    figure.suptitle(f'{len(failed)} runs ended without success (x, y in odom [m]; cross: '
                    'collision, dot: time limit)', fontsize=9)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def draw_campaign_figures(results, methods, out_dir):
    """Draw ``outcomes.png``, ``clearance.png`` and ``failures.png`` into ``out_dir``.

    Returns
    -------
    list of pathlib.Path
        The written files; none without results.
    """
    if not results:
        return []
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return [draw_outcome_rates(results, methods, out_dir / 'outcomes.png'),
            draw_clearance(results, methods, out_dir / 'clearance.png'),
            draw_failure_gallery(results, out_dir / 'failures.png')]


def read_results(out_dir):
    """Return the results stored in ``<out_dir>/runs.jsonl`` and their methods in order."""
    results = [json.loads(line) for line in
               (Path(out_dir) / 'runs.jsonl').read_text().splitlines() if line.strip()]
    methods = list(dict.fromkeys(result['job']['method'] for result in results))
    return results, methods


def main(argv=None):
    """Entry point: rebuild a campaign's figures from its ``runs.jsonl``; returns the exit code."""
    parser = argparse.ArgumentParser(prog='dlgp_cbf_ros.figures.campaign',
                                     description=__doc__.split('\n')[0])
    parser.add_argument('out', type=Path, help="the campaign's --out directory")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    if not (args.out / 'runs.jsonl').is_file():
        parser.error(f'no runs.jsonl in {args.out}')
    results, methods = read_results(args.out)
    for path in draw_campaign_figures(results, methods, args.out / 'figures'):
        print(path)
    return 0


if __name__ == '__main__':
    sys.exit(main())

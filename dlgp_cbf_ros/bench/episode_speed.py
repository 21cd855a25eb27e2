r"""Episode speed: real-time factor, CPU and step compute, this checkout against a baseline.

Runs the same lockstep episodes (``launch_all``, one process each, in process, no figures) with
this checkout's code and, with ``--baseline DIR``, with the code of another checkout (for
example ``git worktree add /tmp/base <commit>``), alternating run by run so that both meet the
same machine load, and reports per case:

- ``x real time``: sim time per wall second over the episode loop (``real_time_factor`` of
  ``metrics.json``, start-up excluded);
- ``CPU s / sim s``: CPU time of the whole ``launch_all`` process (start-up included) per
  simulated second; on a loaded machine the fairer measure of the work;
- ``step p50 / p90``: the step compute (a step's odometry to its command: scan processing,
  barrier, controller and transport) [ms], from ``trajectory.csv``;
- whether the two checkouts produced the same trajectory (every column but the timing one).

Cases: the paper world with DLGP-CBF and MPC-DCBF, and straight 18 m runs past 5, 20 and 60
static cylinders (radius 0.2 m, 1-4 m beside the route, all in the VLP-16's view; seeded),
DLGP-CBF::

    python -m dlgp_cbf_ros.bench.episode_speed --baseline /tmp/base --out /tmp/speed

Ratios are measured in one run; absolute numbers vary a lot on a shared VM.
"""

import argparse
import json
import os
from pathlib import Path
import resource
import subprocess
import sys

import numpy as np
import yaml

from dlgp_cbf_ros.metrics import read_trajectory_csv

REPO = Path(__file__).resolve().parents[2]
ROUTE_LENGTH = 18.0  # [m]
CYLINDER_RADIUS = 0.2  # [m]
SIDE_OFFSETS = (1.0, 4.0)  # distance of a cylinder centre from the route, range [m]
OBSTACLE_COUNTS = (5, 20, 60)
TIMING_COLUMN = 'step_compute_ms'


def cylinders_world(count, seed=0):
    """World dict: an 18 m straight route with ``count`` static cylinders beside it."""
    rng = np.random.default_rng(seed)
    obstacles = []
    for index in range(count):
        side = rng.choice((-1.0, 1.0)) * rng.uniform(*SIDE_OFFSETS)
        obstacles.append({'name': f'cylinder_{index}', 'shape': 'cylinder',
                          'radius': CYLINDER_RADIUS,
                          'position': [round(float(rng.uniform(0.5, ROUTE_LENGTH - 0.5)), 3),
                                       round(float(side), 3)]})
    return {'name': f'cylinders_{count}',
            'robot': {'model': 'burger', 'preset': 'paper', 'start': [0.0, 0.0, 0.0]},
            'goal': [ROUTE_LENGTH, 0.0], 'goal_tolerance': 0.2,
            'sensor': {'type': 'vlp16', 'range_min': 0.1}, 'time_limit': 60.0,
            'obstacles': obstacles}


def cases(out):
    """Return ``[(name, world path, method)]``, writing the cylinder worlds into ``out``."""
    listed = [('paper, DLGP-CBF', REPO / 'worlds' / 'paper.yaml', 'dlgp_cbf'),
              ('paper, MPC-DCBF', REPO / 'worlds' / 'paper.yaml', 'mpc_dcbf')]
    for count in OBSTACLE_COUNTS:
        path = Path(out) / 'worlds' / f'cylinders_{count}.yaml'
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(yaml.safe_dump(cylinders_world(count), sort_keys=False))
        listed.append((f'{count} cylinders, DLGP-CBF', path, 'dlgp_cbf'))
    return listed


def run_episode(checkout, world, method, out):
    """Run one episode with the code of ``checkout``; return its measurements."""
    # launch_all reserves a ROS domain of its own and keeps discovery on this machine.
    env = {key: value for key, value in os.environ.items()
           if key not in ('PYTHONPATH', 'ROS_DOMAIN_ID')}
    env.update(PYTHONPATH=str(checkout), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    result = subprocess.run([sys.executable, '-m', 'dlgp_cbf_ros.launch_all', '--world',
                             str(world), '--method', method, '--out', str(out), '--quiet',
                             '--no-figures'], cwd=checkout, env=env, capture_output=True,
                            text=True, timeout=900)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if result.returncode != 0:
        raise RuntimeError(f'launch_all failed in {checkout}: {result.stderr[-2000:]}')
    metrics = json.loads((Path(out) / 'metrics.json').read_text())
    rows = read_trajectory_csv(Path(out) / 'trajectory.csv')
    steps = np.array([row[TIMING_COLUMN] for row in rows if row[TIMING_COLUMN] is not None],
                     dtype=float)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {'real_time_factor': metrics['real_time_factor'],
            'cpu_per_sim_s': cpu / metrics['sim_time_s'],
            'step_p50_ms': float(np.median(steps)), 'step_p90_ms': float(np.percentile(steps, 90)),
            # repr: NaN columns (MPC-DCBF has no barrier value) compare equal to themselves.
            'rows': [{k: repr(v) for k, v in row.items() if k != TIMING_COLUMN} for row in rows]}


def measure(out, baseline=None, repeats=1, report=print):
    """Run every case ``repeats`` times per checkout, alternating; return the result rows."""
    checkouts = [('this', REPO)] + ([('baseline', Path(baseline).resolve())] if baseline else [])
    results = []
    for name, world, method in cases(out):
        runs = {label: [] for label, _ in checkouts}
        for repeat in range(repeats):
            for label, checkout in checkouts:
                run_dir = Path(out) / 'runs' / f'{world.stem}_{method}' / f'{label}_{repeat}'
                measured = run_episode(checkout, world, method, run_dir)
                runs[label].append(measured)
                report(f'{name} [{label} {repeat + 1}/{repeats}]: '
                       f'{measured["real_time_factor"]:.1f}x real time, '
                       f'{measured["cpu_per_sim_s"]:.3f} CPU s per sim s, step p50 '
                       f'{measured["step_p50_ms"]:.2f} ms')
        row = {'case': name}
        for label, measured in runs.items():
            row[label] = {key: float(np.median([m[key] for m in measured]))
                          for key in ('real_time_factor', 'cpu_per_sim_s', 'step_p50_ms',
                                      'step_p90_ms')}
        if baseline:
            row['same_trajectory'] = all(m['rows'] == runs['baseline'][0]['rows']
                                         for m in runs['this'] + runs['baseline'])
        results.append(row)
    return results


def summary_markdown(results):
    """Markdown table of :func:`measure`'s rows (ratios this / baseline when both ran)."""
    both = 'baseline' in results[0]
    header = ('| case | x real time | CPU s / sim s | step p50 / p90 (ms) |'
              + (' baseline x real time | baseline CPU s / sim s | baseline step p50 / p90 (ms)'
                 ' | speed-up (x real time) | CPU ratio | same trajectory |' if both else ''))
    lines = [header, '|' + '---|' * (header.count('|') - 1)]
    for row in results:
        this = row['this']
        cells = [row['case'], f'{this["real_time_factor"]:.1f}', f'{this["cpu_per_sim_s"]:.3f}',
                 f'{this["step_p50_ms"]:.2f} / {this["step_p90_ms"]:.2f}']
        if both:
            base = row['baseline']
            cells += [f'{base["real_time_factor"]:.1f}', f'{base["cpu_per_sim_s"]:.3f}',
                      f'{base["step_p50_ms"]:.2f} / {base["step_p90_ms"]:.2f}',
                      f'{this["real_time_factor"] / base["real_time_factor"]:.2f}',
                      f'{base["cpu_per_sim_s"] / this["cpu_per_sim_s"]:.2f}',
                      'yes' if row['same_trajectory'] else 'no']
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def main(argv=None):
    parser = argparse.ArgumentParser(prog='bench.episode_speed',
                                     description=__doc__.split('\n')[0])
    parser.add_argument('--out', type=Path, default=Path('/tmp/episode_speed'))
    parser.add_argument('--baseline', type=Path, default=None,
                        help='another checkout of this package to run side by side')
    parser.add_argument('--repeats', type=int, default=1)
    args = parser.parse_args(argv)
    if args.baseline is not None and not (args.baseline / 'dlgp_cbf_ros').is_dir():
        parser.error(f'--baseline {args.baseline}: no dlgp_cbf_ros package there')
    if args.repeats < 1:
        parser.error('--repeats must be at least 1')
    results = measure(args.out, args.baseline, args.repeats)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / 'summary.json').write_text(json.dumps(results, indent=2) + '\n')
    table = summary_markdown(results)
    (args.out / 'summary.md').write_text(table)
    print(table)
    return 0


if __name__ == '__main__':
    sys.exit(main())

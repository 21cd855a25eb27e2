"""The paper's experiment (the README's main job): all methods on one world, Table I, figures.

Runs ``launch_all`` once per method (each in its own process and ROS domain, lockstep, same seed),
prints the paper's Table I beside the measured rows, and writes into ``--out``:
``table.md``, ``table.json``, ``trajectories.png`` (paper Figs. 2 and 4), ``distance_dhdt.png``
(paper Fig. 3), ``barrier_field.png`` (paper Fig. 1) and one sub-directory per method with that
run's ``metrics.json``, ``trajectory.csv`` and ``params.yaml`` (``<method>``, or
``<method>_planner`` with ``--nominal planner``; the paper's Table I is the default go-to-goal).

    python -m dlgp_cbf_ros.experiment [--world paper] [--seed 0] [--out results/paper]
        [--nominal goal|planner]
"""

import argparse
from concurrent.futures import ThreadPoolExecutor
import json
from pathlib import Path
import subprocess
import sys
import time

from dlgp_cbf_ros.control.planner import NOMINALS
from dlgp_cbf_ros.launcher.stack import METHODS, PROFILES, run_name
from dlgp_cbf_ros.metrics import read_trajectory_csv
from dlgp_cbf_ros.resources import world_path

# Table I of the paper: min. distance [m], arrival time [s], linear / angular speed variance.
PAPER_TABLE = {
    'mpc_dcbf': (0.129, 33.867, 0.110, 0.702),
    'gp_cbf': (0.161, 33.766, 0.143, 0.575),
    'dlgp_cbf': (0.346, 30.533, 0.112, 0.339),
}
METHOD_LABELS = {'mpc_dcbf': 'MPC-DCBF', 'gp_cbf': 'GP-CBF', 'dlgp_cbf': 'DLGP-CBF (ours)',
                 'dlgp_cbf_plus': 'DLGP-CBF+ (not in the paper)'}


def parse_args(argv):
    """Parse the command line (exit code 2 on errors)."""
    parser = argparse.ArgumentParser(
        prog='experiment', description="Run the paper's experiment for every method.")
    parser.add_argument('--world', default='paper', help='world YAML path or name')
    parser.add_argument('--methods', nargs='+', default=list(METHODS), choices=METHODS)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--nominal', default='goal', choices=NOMINALS,
                        help="nominal command of every run (goal: the paper's go-to-goal)")
    parser.add_argument('--profile', default='paper', choices=PROFILES,
                        help="paper (default): the published experiment's perception, for "
                             'Table I; default: the configuration for users')
    parser.add_argument('--out', type=Path, default=Path('results/paper'))
    parser.add_argument('--workers', type=int, default=1,
                        help='methods run in parallel (1 keeps compute times comparable)')
    parser.add_argument('--params', type=Path, action='append', default=[],
                        help='extra ROS parameter YAML for every run')
    args = parser.parse_args(argv)
    if not world_path(args.world).is_file():
        parser.error(f'world not found: {args.world}')
    if args.workers < 1:
        parser.error('--workers must be at least 1')
    return args


def run_method(args, method):
    """Run one method through ``launch_all`` in a child process; return its metrics dict."""
    out = args.out / run_name(method, args.nominal)
    command = [sys.executable, '-m', 'dlgp_cbf_ros.launch_all', '--world', str(args.world),
               '--method', method, '--nominal', args.nominal, '--profile', args.profile,
               '--mode', 'lockstep',
               '--seed', str(args.seed), '--out', str(out), '--no-figures']
    for extra in args.params:
        command += ['--params', str(extra)]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True, bufsize=1)
    for line in process.stdout:
        if line.startswith('['):
            print(line.rstrip(), flush=True)
        elif not line.startswith('{'):
            sys.stderr.write(f'[{method}] {line}')
    if process.wait() != 0:
        raise RuntimeError(f'{method} run failed with exit code {process.returncode}')
    return json.loads((out / 'metrics.json').read_text())


def _fmt(value, digits=3):
    return '-' if value is None else f'{value:.{digits}f}'


def format_table(results):
    """Markdown table: the paper's row and ours for each method, plus outcome and compute."""
    lines = [
        '| method | source | min. dist. (m) | arrival (s) | lin. var. | ang. var. | '
        'reached | collided | min. centre dist. (m) | step compute (ms) | x real time |',
        '|---|---|---|---|---|---|---|---|---|---|---|']
    for method in METHODS:
        if method not in results:
            continue
        ours = results[method]
        label = METHOD_LABELS[method]
        if method in PAPER_TABLE:
            paper = PAPER_TABLE[method]
            lines.append(f'| {label} | paper | {paper[0]:.3f} | {paper[1]:.3f} | '
                         f'{paper[2]:.3f} | {paper[3]:.3f} | yes | no | - | - | - |')
        lines.append(
            f'| {label} | measured | {_fmt(ours["min_clearance_m"])} | '
            f'{_fmt(ours["arrival_time_s"])} | {_fmt(ours["linear_velocity_variance"])} | '
            f'{_fmt(ours["angular_velocity_variance"])} | '
            f'{"yes" if ours["reached_goal"] else "no"} | '
            f'{"yes" if ours["collided"] else "no"} | {_fmt(ours["min_center_distance_m"])} | '
            f'{_fmt(ours["mean_step_compute_ms"], 1)} | '
            f'{_fmt(ours.get("real_time_factor"), 1)} |')
    return '\n'.join(lines)


def main(argv=None):
    """Entry point of ``experiment``; returns the exit code."""
    args = parse_args(sys.argv[1:] if argv is None else argv)
    args.world = world_path(args.world).resolve()
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    print(f'Running {", ".join(args.methods)} on {args.world.name} (seed {args.seed}) ...',
          flush=True)
    with ThreadPoolExecutor(max_workers=args.workers) as pool:
        futures = {method: pool.submit(run_method, args, method) for method in args.methods}
        try:
            results = {method: future.result() for method, future in futures.items()}
        except RuntimeError as error:
            print(f'experiment: error: {error}', file=sys.stderr)
            return 1
    table = format_table(results)
    (args.out / 'table.md').write_text(table + '\n')
    (args.out / 'table.json').write_text(json.dumps(
        {'paper': {m: dict(zip(('min_distance_m', 'arrival_time_s', 'linear_variance',
                                'angular_variance'), PAPER_TABLE[m]))
                   for m in results if m in PAPER_TABLE},
         'measured': results}, indent=2) + '\n')
    print()
    print(table)
    from dlgp_cbf_ros.figures.barrier_field import draw_barrier_field
    from dlgp_cbf_ros.figures.runs import draw_run_figures
    from dlgp_cbf_ros.sim.world import load_world
    rows = {method: read_trajectory_csv(args.out / run_name(method, args.nominal)
                                        / 'trajectory.csv')
            for method in results}
    figures = draw_run_figures(load_world(args.world), rows, args.out)
    figures.append(draw_barrier_field(args.out / 'barrier_field.png'))
    print()
    print('Figures: ' + ', '.join(str(path) for path in figures))
    print(f'Done in {time.monotonic() - started:.0f} s wall time.')
    return 0


if __name__ == '__main__':
    sys.exit(main())

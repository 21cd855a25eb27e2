r"""Campaigns: every method on many worlds, in parallel, with a statistical summary.

    python -m dlgp_cbf_ros.campaign --worlds random:N=100 --methods all --workers 2 \\
        --out results/campaign
    python -m dlgp_cbf_ros.campaign --worlds worlds/paper.yaml worlds/one_crossing.yaml

``random:N=<count>[,seed=<seed>]`` generates worlds with :mod:`dlgp_cbf_ros.worldgen` and writes
them as YAML under ``<out>/worlds/`` so every run can be repeated alone with ``launch_all``.
Each run is one ``launch_all`` process with a ROS domain of its own.

The pool is any ``concurrent.futures.Executor``: :func:`run_campaign` only calls ``submit`` and
waits on the futures. A cluster engine replaces the local thread pool without other changes, e.g.
Dask's ``distributed.Client(...).get_executor()``, or for Ray an executor whose ``submit`` wraps
``ray.remote(run_job).remote(job)`` and returns ``ref.future()``; the workers then need this
package and its venv installed.
"""

import argparse
from concurrent.futures import as_completed, ThreadPoolExecutor
from dataclasses import asdict, dataclass
import json
import math
from pathlib import Path
import subprocess
import sys

import numpy as np
from scipy import stats

from dlgp_cbf_ros.launch_all import METHODS

RUN_TIMEOUT_S = 1800.0


@dataclass(frozen=True)
class Job:
    """One episode to run."""

    world: str
    method: str
    seed: int
    out: str


def expand_worlds(specs, out_dir):
    """Turn ``--worlds`` arguments into world file paths (generating random ones on demand)."""
    paths = []
    for spec in specs:
        if spec.startswith('random:') or spec.startswith('worlds/random:'):
            options = dict(item.split('=', 1) for item in spec.split(':', 1)[1].split(','))
            unknown = set(options) - {'N', 'seed'}
            if unknown or 'N' not in options:
                raise ValueError(f'bad random world spec {spec!r}: use random:N=<count>[,seed=S]')
            from dlgp_cbf_ros.worldgen import write_random_worlds
            paths += write_random_worlds(int(options['N']), int(options.get('seed', 0)),
                                         Path(out_dir) / 'worlds')
        else:
            path = Path(spec)
            if not path.is_file():
                raise ValueError(f'world file not found: {spec}')
            paths.append(path)
    return paths


def run_job(job, resume=False):
    """Run one episode with ``launch_all`` and return its metrics (or the failure).

    With ``resume``, a run whose ``metrics.json`` already exists in ``job.out`` is not run again
    (lockstep runs are deterministic, so the stored result is the one a rerun would give).
    """
    stored = Path(job.out) / 'metrics.json'
    if resume and stored.is_file():
        return {'job': asdict(job), 'metrics': json.loads(stored.read_text())}
    command = [sys.executable, '-m', 'dlgp_cbf_ros.launch_all', '--world', job.world,
               '--method', job.method, '--seed', str(job.seed), '--out', job.out,
               '--quiet', '--no-figures']
    try:
        result = subprocess.run(command, capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        return {'job': asdict(job), 'error': f'timed out after {RUN_TIMEOUT_S:.0f} s'}
    if result.returncode != 0:
        return {'job': asdict(job), 'error': result.stderr.strip().splitlines()[-1:]}
    metrics = json.loads((Path(job.out) / 'metrics.json').read_text())
    return {'job': asdict(job), 'metrics': metrics}


def progress_bar(done, total, width=24):
    """Text progress bar such as ``[#######.................]  12/300``."""
    filled = round(width * done / total) if total else width
    return f'[{"#" * filled}{"." * (width - filled)}] {done:>{len(str(total))}}/{total}'


def run_campaign(jobs, executor, report=print, resume=False):
    """Submit every job to ``executor`` and collect the results as they complete."""
    futures = [executor.submit(run_job, job, resume) for job in jobs]
    results = []
    for done, future in enumerate(as_completed(futures), start=1):
        result = future.result()
        results.append(result)
        job = result['job']
        if 'metrics' in result:
            metrics = result['metrics']
            outcome = ('collision' if metrics['collided'] else
                       f'reached in {metrics["arrival_time_s"]:.1f} s' if metrics['reached_goal']
                       else 'time limit')
        else:
            outcome = f'FAILED: {result["error"]}'
        report(f'{progress_bar(done, len(jobs))} {Path(job["world"]).stem} {job["method"]}: '
               f'{outcome}')
    return results


def mean_interval(values, confidence=0.95):
    """Mean and two-sided Student-t confidence interval; (None, None, None) when empty."""
    values = np.asarray([v for v in values if v is not None], dtype=float)
    if len(values) == 0:
        return None, None, None
    mean = float(values.mean())
    if len(values) == 1:
        return mean, None, None
    half = float(stats.t.ppf(0.5 + confidence / 2, len(values) - 1)
                 * values.std(ddof=1) / math.sqrt(len(values)))
    return mean, mean - half, mean + half


def summarise(results, methods):
    """Per-method success/collision rates and clearance/arrival statistics."""
    summary = {}
    for method in methods:
        runs = [r for r in results if r['job']['method'] == method]
        ok = [r['metrics'] for r in runs if 'metrics' in r]
        reached = [m for m in ok if m['reached_goal'] and not m['collided']]
        summary[method] = {
            'runs': len(runs),
            'failed_runs': len(runs) - len(ok),
            'success_rate': len(reached) / len(runs) if runs else None,
            'collision_rate': sum(m['collided'] for m in ok) / len(runs) if runs else None,
            'min_clearance_m': mean_interval([m['min_clearance_m'] for m in ok]),
            'arrival_time_s': mean_interval([m['arrival_time_s'] for m in reached]),
        }
    return summary


def format_summary(summary):
    """Markdown table of :func:`summarise`'s result."""
    def interval(triple, digits):
        mean, low, high = triple
        if mean is None:
            return '-'
        if low is None:
            return f'{mean:.{digits}f}'
        return f'{mean:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]'
    lines = ['| method | runs | success | collision | min. clearance (m), mean [95 % CI] | '
             'arrival (s), mean [95 % CI] |', '|---|---|---|---|---|---|']
    for method, row in summary.items():
        lines.append(f'| {method} | {row["runs"]} | {row["success_rate"]:.0%} | '
                     f'{row["collision_rate"]:.0%} | {interval(row["min_clearance_m"], 3)} | '
                     f'{interval(row["arrival_time_s"], 1)} |')
    return '\n'.join(lines)


def parse_args(argv):
    """Parse the command line (exit code 2 on errors)."""
    parser = argparse.ArgumentParser(prog='campaign', description=__doc__.split('\n')[0])
    parser.add_argument('--worlds', nargs='+', required=True,
                        help='world files and/or random:N=<count>[,seed=S]')
    parser.add_argument('--methods', nargs='+', default=['all'],
                        choices=('all',) + METHODS)
    parser.add_argument('--seed', type=int, default=0, help='simulator seed of every run')
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--out', type=Path, default=Path('results/campaign'))
    parser.add_argument('--resume', action='store_true',
                        help='reuse the runs of an interrupted campaign in the same --out')
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error('--workers must be at least 1')
    args.methods = list(METHODS) if 'all' in args.methods else args.methods
    return args


def main(argv=None):
    """Entry point of ``campaign``; returns the exit code."""
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        worlds = expand_worlds(args.worlds, args.out)
    except ValueError as error:
        print(f'campaign: error: {error}', file=sys.stderr)
        return 2
    jobs = [Job(str(world), method, args.seed, str(args.out / 'runs' / world.stem / method))
            for world in worlds for method in args.methods]
    print(f'{len(jobs)} runs ({len(worlds)} worlds x {len(args.methods)} methods) on '
          f'{args.workers} workers', flush=True)
    executor = ThreadPoolExecutor(max_workers=args.workers)
    try:
        results = run_campaign(jobs, executor, report=lambda line: print(line, flush=True),
                               resume=args.resume)
    except KeyboardInterrupt:
        # Runs already started get the terminal's SIGINT themselves; queued ones are dropped.
        executor.shutdown(wait=False, cancel_futures=True)
        print('campaign: interrupted', file=sys.stderr)
        return 130
    executor.shutdown()
    summary = summarise(results, args.methods)
    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / 'runs.jsonl', 'w') as handle:
        for result in results:
            handle.write(json.dumps(result) + '\n')
    (args.out / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
    table = format_summary(summary)
    (args.out / 'summary.md').write_text(table + '\n')
    print()
    print(table)
    return 0 if all('metrics' in r for r in results) else 1


if __name__ == '__main__':
    sys.exit(main())

r"""Campaigns: every method on many worlds, in parallel, with a statistical summary.

    python -m dlgp_cbf_ros.campaign --worlds random:N=100 --methods all --workers 2 \\
        --out results/campaign
    python -m dlgp_cbf_ros.campaign --worlds worlds/paper.yaml worlds/one_crossing.yaml

``<family>:N=<count>[,seed=<seed>]`` (families: :data:`dlgp_cbf_ros.worldgen.FAMILIES`)
generates worlds with :mod:`dlgp_cbf_ros.worldgen` and writes them as YAML under
``<out>/worlds/`` so every run can be repeated alone with ``launch_all``. Each run is one
``launch_all`` process with a ROS domain of its own; ``summary.md`` has a table over all worlds
and one per family.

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
import re
import subprocess
import sys

import numpy as np
from scipy import stats

from dlgp_cbf_ros.control.planner import NOMINALS
from dlgp_cbf_ros.launch_all import METHODS, PROFILES, run_name
from dlgp_cbf_ros.worldgen import FAMILIES

RUN_TIMEOUT_S = 1800.0
# Names of generated worlds: <family>_<seed>_<index> (dlgp_cbf_ros.worldgen).
GENERATED_WORLD = re.compile(r'^(.+)_\d+_\d{3,}$')


@dataclass(frozen=True)
class Job:
    """One episode to run."""

    world: str
    method: str
    seed: int
    out: str
    nominal: str = 'goal'
    profile: str = 'default'
    params: tuple = ()


def expand_worlds(specs, out_dir):
    """Turn ``--worlds`` arguments into world file paths, generating worlds on demand.

    A spec ``<family>:N=<count>[,seed=S]`` (families: ``dlgp_cbf_ros.worldgen.FAMILIES``;
    a leading ``worlds/`` is ignored) writes that many worlds of the family as YAML under
    ``<out_dir>/worlds/``; any other spec is a world file.

    Raises
    ------
    ValueError
        For a missing world file, an unknown family or a bad option (the message lists the
        families and the accepted form).
    """
    from dlgp_cbf_ros import worldgen
    paths = []
    for spec in specs:
        path = Path(spec)
        if path.is_file():
            paths.append(path)
        elif ':' in spec:
            family, count, seed = worldgen.parse_family_spec(spec.removeprefix('worlds/'))
            paths += worldgen.write_worlds(family, count, seed, Path(out_dir) / 'worlds')
        elif spec in worldgen.FAMILIES:
            raise ValueError(f'world file not found: {spec} (to generate worlds of the family '
                             f'use {spec}:N=<count>[,seed=S])')
        else:
            raise ValueError(f'world file not found: {spec}')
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
               '--method', job.method, '--nominal', job.nominal, '--profile', job.profile,
               *[argument for path in job.params for argument in ('--params', path)],
               '--seed', str(job.seed),
               '--out', job.out, '--quiet', '--no-figures']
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


def describe_outcome(metrics):
    """One-line outcome of a run.

    E.g. ``reached in 21.3 s``, ``time limit`` or
    ``collision, at fault (pole: static, robot approach 0.41 m/s)``.
    """
    if not metrics['collided']:
        return (f'reached in {metrics["arrival_time_s"]:.1f} s' if metrics['reached_goal']
                else 'time limit')
    fault = metrics.get('at_fault_collision')
    if fault is None:
        return 'collision (fault unknown: no contact record)'
    obstacle_speed = metrics['contact_obstacle_speed_m_s']
    motion = 'static' if obstacle_speed == 0.0 else f'moving at {obstacle_speed:.2f} m/s'
    return (f'collision, {"at fault" if fault else "not at fault"} '
            f'({metrics["contact_obstacle"]}: {motion}, robot approach '
            f'{metrics["contact_approach_speed_m_s"]:.2f} m/s)')


def run_campaign(jobs, executor, report=print, resume=False):
    """Submit every job to ``executor`` and collect the results as they complete."""
    futures = [executor.submit(run_job, job, resume) for job in jobs]
    results = []
    for done, future in enumerate(as_completed(futures), start=1):
        result = future.result()
        results.append(result)
        job = result['job']
        outcome = (describe_outcome(result['metrics']) if 'metrics' in result
                   else f'FAILED: {result["error"]}')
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
    """Per-method outcome rates, collision accounting and clearance/arrival statistics.

    ``at_fault_collisions`` / ``not_at_fault_collisions`` count the collided runs by the fault
    rule of :mod:`dlgp_cbf_ros.metrics` (a run stored without a contact record counts in
    neither); ``time_limit_rate`` is the share of runs that neither reached nor collided;
    ``max_speed_toward_obstacle_in_unsafe_set`` is the largest over the runs [m/s].
    """
    summary = {}
    for method in methods:
        runs = [r for r in results if r['job']['method'] == method]
        ok = [r['metrics'] for r in runs if 'metrics' in r]
        reached = [m for m in ok if m['reached_goal'] and not m['collided']]
        timed_out = [m for m in ok if not m['reached_goal'] and not m['collided']]
        speeds = [m.get('max_speed_toward_obstacle_in_unsafe_set') for m in ok]
        speeds = [v for v in speeds if v is not None]
        summary[method] = {
            'runs': len(runs),
            'failed_runs': len(runs) - len(ok),
            'success_rate': len(reached) / len(runs) if runs else None,
            'collision_rate': sum(m['collided'] for m in ok) / len(runs) if runs else None,
            'at_fault_collisions': sum(m.get('at_fault_collision') is True for m in ok),
            'not_at_fault_collisions': sum(m.get('not_at_fault_collision') is True for m in ok),
            'time_limit_rate': len(timed_out) / len(runs) if runs else None,
            'unsafe_belief_fraction': mean_interval(
                [m.get('unsafe_belief_fraction') for m in ok]),
            'max_speed_toward_obstacle_in_unsafe_set': max(speeds) if speeds else None,
            'min_clearance_m': mean_interval([m['min_clearance_m'] for m in ok]),
            'arrival_time_s': mean_interval([m['arrival_time_s'] for m in reached]),
        }
    return summary


def world_family(world):
    """Return a world file's family: clutter for a generated clutter_0_017.yaml, else the stem."""
    match = GENERATED_WORLD.match(Path(world).stem)
    return match.group(1) if match else Path(world).stem


def summarise_by_family(results, methods):
    """{family: :func:`summarise` of that family's runs}, families in order of appearance."""
    families = {}
    for result in results:
        families.setdefault(world_family(result['job']['world']), []).append(result)
    return {family: summarise(runs, methods) for family, runs in families.items()}


def format_summary(summary):
    """Markdown table of :func:`summarise`'s result."""
    def interval(triple, digits, scale=1.0):
        mean, low, high = triple
        if mean is None:
            return '-'
        if low is None:
            return f'{scale * mean:.{digits}f}'
        return f'{scale * mean:.{digits}f} [{scale * low:.{digits}f}, {scale * high:.{digits}f}]'

    def rate(value):
        return '-' if value is None else f'{value:.0%}'

    lines = ['| method | runs | success | collision | at fault | not at fault | time limit | '
             'unsafe belief (% of steps), mean [95 % CI] | '
             'max. speed toward obstacle at h < 0 (m/s) | '
             'min. clearance (m), mean [95 % CI] | arrival (s), mean [95 % CI] |',
             '|---|---|---|---|---|---|---|---|---|---|---|']
    for method, row in summary.items():
        top_speed = row['max_speed_toward_obstacle_in_unsafe_set']
        speed = '-' if top_speed is None else f'{top_speed:.2f}'
        lines.append(f'| {method} | {row["runs"]} | {rate(row["success_rate"])} | '
                     f'{rate(row["collision_rate"])} | {row["at_fault_collisions"]} | '
                     f'{row["not_at_fault_collisions"]} | {rate(row["time_limit_rate"])} | '
                     f'{interval(row["unsafe_belief_fraction"], 1, 100.0)} | {speed} | '
                     f'{interval(row["min_clearance_m"], 3)} | '
                     f'{interval(row["arrival_time_s"], 1)} |')
    return '\n'.join(lines)


def parse_args(argv):
    """Parse the command line (exit code 2 on errors)."""
    parser = argparse.ArgumentParser(prog='campaign', description=__doc__.split('\n')[0])
    parser.add_argument('--worlds', nargs='+', required=True,
                        help='world files and/or <family>:N=<count>[,seed=S] (families: '
                             f'{", ".join(FAMILIES)})')
    parser.add_argument('--methods', nargs='+', default=['all'],
                        choices=('all',) + METHODS)
    parser.add_argument('--seed', type=int, default=0, help='simulator seed of every run')
    parser.add_argument('--nominal', default='goal', choices=NOMINALS,
                        help="nominal command of every run (goal: the paper's go-to-goal); "
                             'runs go to runs/<world>/<method>[_planner]')
    parser.add_argument('--profile', default='default', choices=PROFILES,
                        help='configuration profile of every run (launch_all --profile)')
    parser.add_argument('--params', type=Path, action='append', default=[],
                        help='extra ROS parameter YAML for every run (launch_all --params)')
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--out', type=Path, default=Path('results/campaign'))
    parser.add_argument('--resume', action='store_true',
                        help='reuse the runs of an interrupted campaign in the same --out')
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error('--workers must be at least 1')
    for extra in args.params:
        if not extra.is_file():
            parser.error(f'parameter file not found: {extra}')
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
    jobs = [Job(str(world), method, args.seed,
                str(args.out / 'runs' / world.stem / run_name(method, args.nominal)),
                args.nominal, args.profile, tuple(str(p.resolve()) for p in args.params))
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
    families = summarise_by_family(results, args.methods)
    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / 'runs.jsonl', 'w') as handle:
        for result in results:
            handle.write(json.dumps(result) + '\n')
    (args.out / 'summary.json').write_text(json.dumps(
        {'nominal': args.nominal, 'profile': args.profile,
         'params': [str(path) for path in args.params], 'all': summary,
         'families': families}, indent=2) + '\n')
    extras = ''.join(f', `--params {path}`' for path in args.params)
    sections = [f'Nominal `{args.nominal}`, profile `{args.profile}`, seed {args.seed}'
                f'{extras}.', '',
                '### All worlds', '', format_summary(summary)]
    if len(families) > 1:
        for family, family_summary in families.items():
            sections += ['', f'### {family}', '', format_summary(family_summary)]
    table = '\n'.join(sections)
    (args.out / 'summary.md').write_text(table + '\n')
    print()
    print(table)
    return 0 if all('metrics' in r for r in results) else 1


if __name__ == '__main__':
    sys.exit(main())

r"""Campaigns: every method on many worlds, in parallel, with a statistical summary.

    python -m dlgp_cbf_ros.campaign --worlds random:N=100 --methods all --workers 2 \\
        --out results/campaign
    python -m dlgp_cbf_ros.campaign --worlds worlds/paper.yaml worlds/one_crossing.yaml

``<family>:N=<count>[,seed=<seed>]`` (families: :data:`dlgp_cbf_ros.worldgen.FAMILIES`)
generates worlds with :mod:`dlgp_cbf_ros.worldgen` and writes them as YAML under
``<out>/worlds/`` so every run can be repeated alone with ``launch_all``. Each run is one
``launch_all`` process with a ROS domain of its own; ``summary.md`` has a table over all worlds
and one per family, with paired comparisons of the methods (:mod:`dlgp_cbf_ros.campaign_stats`),
and ``figures/`` the campaign's figures (:mod:`dlgp_cbf_ros.figures.campaign`).

``--executor`` picks the engine (:mod:`dlgp_cbf_ros.engines`): a local thread pool, or a Dask or
Ray cluster, started on this machine or joined with ``--address``::

    python -m dlgp_cbf_ros.campaign --worlds random:N=100 --executor dask --workers 2
    python -m dlgp_cbf_ros.campaign --worlds random:N=100 --executor dask \\
        --address tcp://10.0.0.5:8786

:func:`run_campaign` only calls ``submit`` on any ``concurrent.futures.Executor`` and waits on
the futures. A job whose worker is lost is run once more; every run's ``metrics.json`` and the
campaign's files are written atomically, so a campaign killed at any point resumes
(``--resume``) from the runs it stored.
"""

import argparse
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import asdict, dataclass
import json
from pathlib import Path
import shutil
import signal
import subprocess
import sys

from dlgp_cbf_ros.atomic import write_atomic
from dlgp_cbf_ros.campaign_stats import (campaign_statistics, format_statistics, mean_interval,
                                         succeeded)
from dlgp_cbf_ros.control.drivers import DRIVERS
from dlgp_cbf_ros.control.planner import NOMINALS
from dlgp_cbf_ros.engines import ENGINES, make_executor
from dlgp_cbf_ros.launch_all import BAG_DIR_NAME
from dlgp_cbf_ros.launcher.parameters import merge_world_faults
from dlgp_cbf_ros.launcher.stack import BARRIER_OF_METHOD, METHODS, PROFILES, run_name
from dlgp_cbf_ros.launcher.warm import run_launch_all
from dlgp_cbf_ros.worldgen import FAMILIES

RUN_TIMEOUT_S = 1800.0
# A failed run's whole output (standard error; forked runs also standard output), in its directory.
FAILED_RUN_LOG = 'launch_all.log'
# --bag: which runs keep the rosbag2 of every topic (launch_all --bag) in <run>/bag.
BAG_POLICIES = ('none', 'failed', 'all')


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
    bag: str = 'none'  # one of BAG_POLICIES: which runs keep a rosbag2 in <out>/bag
    faults: tuple = ()  # launch_all --faults assignments, key=value
    driver: str = None  # launch_all --driver (None: the nominal drives)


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


class RunKilled(Exception):
    """A run's ``launch_all`` process was killed by a signal instead of ending by itself."""


def run_job(job, resume=False):
    """Run one episode with ``launch_all`` and return its metrics (or the failure).

    With ``resume``, a run whose ``metrics.json`` already exists in ``job.out`` is not run again
    (lockstep runs are deterministic, so the stored result is the one a rerun would give).
    The ``launch_all`` process is forked from a server that has the stack imported
    (:mod:`dlgp_cbf_ros.launcher.warm`) and dies with the one calling this (Linux).
    ``job.bag`` ``failed`` or ``all`` records the run's bag (``launch_all --bag``, in
    ``<job.out>/bag``); with ``failed`` the bag of a run that reached the goal without a
    collision is deleted.

    Raises
    ------
    RunKilled
        When ``launch_all`` was killed by a signal: like a lost worker, the run did not end.
    """
    stored = Path(job.out) / 'metrics.json'
    if resume and stored.is_file():
        return {'job': asdict(job), 'metrics': json.loads(stored.read_text())}
    arguments = ['--world', job.world, '--method', job.method, '--nominal', job.nominal,
                 '--profile', job.profile,
                 *[argument for path in job.params for argument in ('--params', path)],
                 '--seed', str(job.seed),
                 '--out', job.out, '--quiet', '--no-figures',
                 *(['--bag'] if job.bag != 'none' else []),
                 *(['--faults', *job.faults] if job.faults else []),
                 *(['--driver', job.driver] if job.driver else [])]
    try:
        returncode, stderr = run_launch_all(arguments, RUN_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        return {'job': asdict(job), 'error': f'timed out after {RUN_TIMEOUT_S:.0f} s'}
    if returncode < 0:
        raise RunKilled(f'launch_all killed by {signal.Signals(-returncode).name}')
    if returncode != 0:
        log = Path(job.out) / FAILED_RUN_LOG
        log.parent.mkdir(parents=True, exist_ok=True)
        log.write_text(stderr)
        tail = ' | '.join(stderr.strip().splitlines()[-3:])
        return {'job': asdict(job),
                'error': f'launch_all exited with code {returncode}: {tail} (all of it: {log})'}
    metrics = json.loads((Path(job.out) / 'metrics.json').read_text())
    if job.bag == 'failed' and succeeded(metrics):
        shutil.rmtree(Path(job.out) / BAG_DIR_NAME, ignore_errors=True)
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
    """Submit every job to ``executor``, report each as it completes; return results in job order.

    A job whose future raises instead of returning a result was lost, as when its worker process
    died (Dask ``KilledWorker``, Ray ``WorkerCrashedError``) or its ``launch_all`` process was
    killed (:class:`RunKilled`). It is submitted once more, and its result carries ``retried``
    (the first loss, e.g. ``run lost (KilledWorker: ...)``); lost a second time, the run is
    recorded with that ``error``.
    """
    first_loss = {}
    pending = {executor.submit(run_job, job, resume): index for index, job in enumerate(jobs)}
    results = [None] * len(jobs)
    done = 0
    while pending:
        finished, _ = wait(pending, return_when=FIRST_COMPLETED)
        for future in finished:
            index = pending.pop(future)
            job = jobs[index]
            try:
                result = future.result()
            except Exception as error:
                loss = f'run lost ({type(error).__name__}: {" ".join(str(error).split())})'
                if index not in first_loss:
                    first_loss[index] = loss
                    report(f'{progress_bar(done, len(jobs))} {Path(job.world).stem} '
                           f'{job.method}: {loss}, running it again')
                    pending[executor.submit(run_job, job, resume)] = index
                    continue
                result = {'job': asdict(job), 'error': f'{loss} twice'}
            if index in first_loss:
                result['retried'] = first_loss[index]
            results[index] = result
            done += 1
            outcome = (describe_outcome(result['metrics']) if 'metrics' in result
                       else f'FAILED: {result["error"]}')
            report(f'{progress_bar(done, len(jobs))} {Path(result["job"]["world"]).stem} '
                   f'{result["job"]["method"]}: {outcome}')
    return results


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
    parser.add_argument('--workers', type=int, default=2,
                        help='runs at once: threads (local) or the worker processes of the '
                             'cluster started on this machine (dask, ray)')
    parser.add_argument('--executor', default='local', choices=ENGINES,
                        help='engine (dlgp_cbf_ros.engines): a local thread pool, or a Dask or '
                             'Ray cluster, started on this machine unless --address is given')
    parser.add_argument('--address', default=None,
                        help='cluster to join instead: a Dask scheduler (tcp://host:8786) or a '
                             'Ray cluster (ray://host:10001, host:6379); its workers need this '
                             'package, its venv and the --out and world paths')
    parser.add_argument('--out', type=Path, default=Path('results/campaign'))
    parser.add_argument('--resume', action='store_true',
                        help='reuse the runs of an interrupted campaign in the same --out')
    parser.add_argument('--bag', default='none', choices=BAG_POLICIES,
                        help='record every run into a rosbag2 (launch_all --bag, in '
                             'runs/<world>/<method>/bag) and keep the bags of all runs or of '
                             'the failed ones only (not reaching the goal without a collision, '
                             'or crashed); default none')
    parser.add_argument('--faults', nargs='+', default=[], metavar='KEY=VALUE',
                        help='simulator faults of every run (launch_all --faults, '
                             'docs/faults.md); runs go to runs/<world>/<method>_faults_...')
    parser.add_argument('--driver', default=None, choices=DRIVERS,
                        help='every run in filter mode behind a scripted reckless driver '
                             '(launch_all --driver); --methods all then means the CBF methods')
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error('--workers must be at least 1')
    if args.address is not None and args.executor == 'local':
        parser.error('--address needs --executor dask or ray')
    for extra in args.params:
        if not extra.is_file():
            parser.error(f'parameter file not found: {extra}')
    if 'all' in args.methods:
        # With a driver: every method that has a filter mode.
        args.methods = [method for method in METHODS
                        if args.driver is None or BARRIER_OF_METHOD[method] is not None]
    if args.driver is not None:
        if any(BARRIER_OF_METHOD[method] is None for method in args.methods):
            parser.error('--driver needs CBF methods (filter mode): mpc_dcbf has none')
        if args.nominal != 'goal':
            parser.error(f'--driver replaces the nominal: not with --nominal {args.nominal}')
    from dlgp_cbf_ros.sim.world import parse_fault_assignments
    try:
        args.fault_mapping = parse_fault_assignments(args.faults)
    except ValueError as error:
        parser.error(str(error))
    return args


def main(argv=None):
    """Entry point of ``campaign``; returns the exit code."""
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        worlds = expand_worlds(args.worlds, args.out)
        for world in worlds if args.faults else ():
            merge_world_faults(world, args.fault_mapping)
    except ValueError as error:
        print(f'campaign: error: {error}', file=sys.stderr)
        return 2
    # Absolute paths: cluster workers need not share the campaign's working directory.
    jobs = [Job(str(world.resolve()), method, args.seed,
                str((args.out / 'runs' / world.stem
                     / run_name(method, args.nominal, args.driver, args.faults)).resolve()),
                args.nominal, args.profile, tuple(str(p.resolve()) for p in args.params),
                args.bag, faults=tuple(args.faults), driver=args.driver)
            for world in worlds for method in args.methods]
    try:
        executor = make_executor(args.executor, args.workers, args.address)
    except ImportError as error:
        print(f'campaign: error: --executor {args.executor} needs {error.name} '
              '(Ray: pip install -r requirements-ray.txt)', file=sys.stderr)
        return 2
    except OSError as error:  # the cluster at --address cannot be reached
        print(f'campaign: error: cannot join {args.address}: {error}', file=sys.stderr)
        return 2
    where = f'the cluster at {args.address}' if args.address else f'{args.workers} workers'
    print(f'{len(jobs)} runs ({len(worlds)} worlds x {len(args.methods)} methods) on {where} '
          f'({args.executor})', flush=True)
    try:
        results = run_campaign(jobs, executor, report=lambda line: print(line, flush=True),
                               resume=args.resume)
    except KeyboardInterrupt:
        # Runs already started get the terminal's SIGINT themselves; queued ones are dropped.
        executor.shutdown(wait=False, cancel_futures=True)
        print('campaign: interrupted', file=sys.stderr)
        return 130
    executor.shutdown()
    table = write_summaries(args, results)
    from dlgp_cbf_ros.figures.campaign import draw_campaign_figures
    figures = draw_campaign_figures(results, args.methods, args.out / 'figures')
    print()
    print(table)
    print('\nfigures: ' + ', '.join(str(path) for path in figures))
    return 0 if all('metrics' in r for r in results) else 1


def passthrough_statistics(results, methods):
    """Per method, (mean, low, high) over its runs of ``filter_passthrough_fraction``.

    The share of a run's steps whose command the filter passed unchanged (metrics.py);
    :func:`dlgp_cbf_ros.campaign_stats.mean_interval` over the runs that have it.
    """
    return {method: mean_interval([r['metrics'].get('filter_passthrough_fraction')
                                   for r in results
                                   if r['job']['method'] == method and 'metrics' in r],
                                  bounds=(0.0, 1.0))
            for method in methods}


def format_passthrough(passthrough, driver):
    """``summary.md`` section for :func:`passthrough_statistics`' result."""
    lines = [f'### Filter pass-through behind the `{driver}` driver', '',
             'Share of the steps whose command the filter passed unchanged '
             '(|u_out - u_in| < 1e-6 m/s), mean over the runs [95 % CI]:', '',
             '| method | pass-through (% of steps), mean [95 % CI] |', '|---|---|']
    for method, (mean, low, high) in passthrough.items():
        value = ('-' if mean is None else f'{100 * mean:.1f}' if low is None
                 else f'{100 * mean:.1f} [{100 * low:.1f}, {100 * high:.1f}]')
        lines.append(f'| {method} | {value} |')
    return '\n'.join(lines)


def write_summaries(args, results):
    """Write ``runs.jsonl``, ``summary.json`` and ``summary.md`` atomically; return the latter.

    ``summary.json`` holds the campaign's nominal, profile, parameter files, driver and faults
    (the mapping of ``--faults``), :func:`dlgp_cbf_ros.campaign_stats.campaign_statistics`
    and, with a driver, ``filter_passthrough_fraction`` (:func:`passthrough_statistics`).
    """
    args.out.mkdir(parents=True, exist_ok=True)
    write_atomic(args.out / 'runs.jsonl', ''.join(json.dumps(r) + '\n' for r in results))
    statistics = campaign_statistics(results, args.methods)
    passthrough = (passthrough_statistics(results, args.methods) if args.driver is not None
                   else None)
    write_atomic(args.out / 'summary.json', json.dumps(
        {'nominal': args.nominal, 'profile': args.profile,
         'params': [str(path) for path in args.params], 'driver': args.driver,
         'faults': args.fault_mapping, **statistics,
         **({} if passthrough is None else {'filter_passthrough_fraction': passthrough})},
        indent=2) + '\n')
    extras = ''.join(f', `--params {path}`' for path in args.params)
    if args.driver is not None:
        extras += f', driver `{args.driver}`'
    if args.faults:
        extras += ', faults ' + ' '.join(f'`{fault}`' for fault in args.faults)
    sections = [f'Nominal `{args.nominal}`, profile `{args.profile}`, seed {args.seed}'
                f'{extras}.', '', format_statistics(statistics)]
    if passthrough is not None:
        sections += ['', format_passthrough(passthrough, args.driver)]
    table = '\n'.join(sections)
    write_atomic(args.out / 'summary.md', table + '\n')
    return table


if __name__ == '__main__':
    # Run the module under its own name, not as __main__: cluster workers unpickle run_job and
    # Job by reference to dlgp_cbf_ros.campaign, which they import.
    from dlgp_cbf_ros.campaign import main as campaign_main
    sys.exit(campaign_main())

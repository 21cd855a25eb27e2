r"""Launch the whole stack for one episode and record it (sim, perception, barrier, controller).

ROS 2 ``launch`` is not available as a wheel, so this script is the launcher. By default every
node runs in this process on one executor, rclpy's ``EventsExecutor`` (``--ros-executor single``:
the ``SingleThreadedExecutor``; the stock multi-threaded executor nearly stalls in message
chains on this rclpy); ``--processes`` starts each node as its own
process with the same topics and parameters instead (``--respawn``: a node process that dies
is started again). ``--driver`` puts a scripted reckless driver in front of the controller,
which then runs in filter mode; ``--faults`` injects simulator faults.

Example::

    python -m dlgp_cbf_ros.launch_all --world worlds/paper.yaml --method dlgp_cbf \\
        --mode lockstep --seed 0 --out results/paper/dlgp_cbf

Writes into ``--out``: ``params.yaml`` (every parameter override of the run), ``trajectory.csv``,
``metrics.json`` and the run's figures; with ``--bag`` also a rosbag2 (MCAP storage) of every
topic of the stack, by default the directory ``bag/`` (``bag.mcap`` and ``metadata.yaml``,
see :mod:`dlgp_cbf_ros.bag`); with ``--faults`` the world that ran, ``world.yaml``. Exit codes:
0 episode finished (whatever its outcome), 1 a node crashed, the stack stalled or the bag
could not be written, 2 bad arguments, 130 interrupted.
"""

import argparse
import json
import os
from pathlib import Path
import sys
import time

import yaml

from dlgp_cbf_ros.atomic import write_atomic
from dlgp_cbf_ros.bag import BagError, BagWriter, stack_topics
from dlgp_cbf_ros.control.drivers import DRIVERS
from dlgp_cbf_ros.control.planner import NOMINALS
from dlgp_cbf_ros.domain import localhost_environment, reserve_domain_id
from dlgp_cbf_ros.launcher.orchestration import (LaunchError, ROS_EXECUTORS, run_as_processes,
                                                 run_in_process)
from dlgp_cbf_ros.launcher.parameters import (FAULTED_WORLD_NAME, command_types_stamped,
                                              lockstep_driver_defaults, merge_world_faults,
                                              parameter_files, run_overrides,
                                              write_run_parameters)
from dlgp_cbf_ros.launcher.stack import BARRIER_OF_METHOD, METHODS, PROFILES, run_name
from dlgp_cbf_ros.metrics import compute_metrics, write_trajectory_csv
from dlgp_cbf_ros.resources import world_path

# --bag without a path: the directory bag/ in the run's output directory.
DEFAULT_BAG = '<out>/bag'


BAG_DIR_NAME = 'bag'


def parse_args(argv):
    """Parse the command line; argparse exits with code 2 on errors."""
    parser = argparse.ArgumentParser(
        prog='launch_all', description='Run one episode of the DLGP-CBF stack in simulation.')
    parser.add_argument('--world', default='paper', help='world YAML path or name in worlds/')
    parser.add_argument('--method', default='dlgp_cbf', choices=METHODS)
    parser.add_argument('--nominal', default='goal', choices=NOMINALS,
                        help="nominal command: goal (the paper's go-to-goal) or planner (a path "
                             'planned on the map; for mpc_dcbf its reference path)')
    parser.add_argument('--profile', default='default', choices=PROFILES,
                        help='default: the configuration for users; paper: the published '
                             "experiment's perception (config/profile_paper.yaml)")
    parser.add_argument('--mode', default='lockstep', choices=('lockstep', 'realtime'))
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--out', type=Path, default=None,
                        help='output directory (default results/<world>/<run name>, see '
                             'run_name)')
    parser.add_argument('--gui', action='store_true', help='pybullet GUI (needs a display)')
    parser.add_argument('--params', type=Path, action='append', default=[],
                        help='extra ROS parameter YAML, applied last (repeatable)')
    parser.add_argument('--processes', action='store_true', help='one process per node')
    parser.add_argument('--ros-executor', default='events', choices=ROS_EXECUTORS,
                        help="executor of this process's nodes: events (rclpy's "
                             'EventsExecutor, the faster) or single (SingleThreadedExecutor); '
                             'lockstep results are the same')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS_DOMAIN_ID (default: a free one reserved on this machine)')
    parser.add_argument('--stall-timeout', type=float, default=30.0,
                        help='wall seconds without a simulator step before giving up')
    parser.add_argument('--no-figures', action='store_true', help='skip the per-run figures')
    parser.add_argument('--bag', nargs='?', const=DEFAULT_BAG, default=None, metavar='PATH',
                        help='record every topic of the stack into a rosbag2 directory with '
                             f'MCAP storage (default {DEFAULT_BAG}; an earlier bag there is '
                             'replaced)')
    parser.add_argument('--bag-points', action='store_true',
                        help='with --bag: also publish and record the 3-D cloud points (large)')
    parser.add_argument('--faults', nargs='+', default=[], metavar='KEY=VALUE',
                        help="simulator faults merged into the world's faults: section "
                             '(docs/faults.md), e.g. scan_drop_probability=0.2 '
                             'odom_noise.position=0.01; the merged world is written to '
                             f'<out>/{FAULTED_WORLD_NAME} and run')
    parser.add_argument('--driver', default=None, choices=DRIVERS,
                        help='a scripted reckless driver (driver_node) on cmd_vel_in replaces '
                             'the nominal: straight (full speed ahead) or random_walk (seeded '
                             'teleop-like commands); the controller runs in filter mode')
    parser.add_argument('--respawn', action='store_true',
                        help='with --processes --mode realtime: start a node process that died '
                             'again (not the simulator, whose death ends the episode)')
    parser.add_argument('--respawn-max', type=int, default=3, metavar='N',
                        help='restarts allowed per node with --respawn (default 3)')
    parser.add_argument('--respawn-delay', type=float, default=1.0, metavar='S',
                        help='wall seconds between a death and the restart (default 1)')
    parser.add_argument('--quiet', action='store_true', help='no progress lines')
    args = parser.parse_args(argv)
    if args.driver is not None and BARRIER_OF_METHOD[args.method] is None:
        parser.error(f'--driver needs a CBF method: {args.method} plans its own commands and '
                     'has no filter mode')
    if args.driver is not None and args.nominal != 'goal':
        parser.error('--driver replaces the nominal: it cannot be combined with --nominal '
                     f'{args.nominal}')
    if args.respawn and not (args.processes and args.mode == 'realtime'):
        parser.error('--respawn needs --processes and --mode realtime (in lockstep the step '
                     'lost with a dead node stalls the stack)')
    if args.respawn_max < 0 or args.respawn_delay < 0.0:
        parser.error('--respawn-max and --respawn-delay must not be negative')
    from dlgp_cbf_ros.sim.world import parse_fault_assignments
    try:
        args.fault_mapping = parse_fault_assignments(args.faults)
    except ValueError as error:
        parser.error(str(error))
    if args.bag_points and args.bag is None:
        parser.error('--bag-points needs --bag')
    if args.bag is not None and args.bag.endswith('.mcap'):
        parser.error(f'--bag {args.bag}: PATH is the bag directory, which will hold the .mcap '
                     'file and metadata.yaml')
    resolved = world_path(args.world)
    if not resolved.is_file():
        parser.error(f'world not found: {args.world} (looked for {resolved})')
    args.world = resolved.resolve()
    for extra in args.params:
        if not extra.is_file():
            parser.error(f'parameter file not found: {extra}')
    return args


def open_bag(args, files):
    """Open the run's bag writer on every topic of the stack (None without ``--bag``)."""
    if args.bag is None:
        return None
    stamped_cmd, stamped_cmd_in = command_types_stamped(files)
    return BagWriter(args.bag, stack_topics(points=args.bag_points, stamped_cmd=stamped_cmd,
                                            stamped_cmd_in=stamped_cmd_in))


def write_outputs(args, world, recorder, wall_time, bag_messages=None, respawns=None):
    """Write trajectory.csv, metrics.json and (unless disabled) the run's figures.

    ``bag_messages``: {topic: messages recorded} of the run's bag (metrics key
    ``bag_messages``), or None without a bag. ``respawns``: {node: restarts} with
    ``--respawn`` (metrics key ``respawns``), else None.
    """
    write_trajectory_csv(args.out / 'trajectory.csv', recorder.rows)
    metrics = compute_metrics(recorder.rows, recorder.episode, world.name, args.method,
                              args.seed, wall_time, recorder.episode_time)
    metrics['lockstep_timeouts'] = recorder.lockstep_timeouts
    metrics['nominal'] = args.nominal
    metrics['profile'] = args.profile
    metrics['driver'] = args.driver
    metrics['faults'] = args.fault_mapping
    # Speed of the episode loop itself: node start-up and imports are not part of it.
    episode_wall = recorder.episode_wall_time
    metrics['real_time_factor'] = (
        (recorder.rows[-1]['time'] - recorder.rows[0]['time']) / episode_wall
        if episode_wall else None)
    if bag_messages is not None:
        metrics['bag_messages'] = bag_messages
    if respawns is not None:
        metrics['respawns'] = respawns
    # Written last and atomically: a stored metrics.json marks a complete run (campaign --resume).
    write_atomic(args.out / 'metrics.json', json.dumps(metrics, indent=2) + '\n')
    if not args.no_figures:
        from dlgp_cbf_ros.figures.runs import draw_run_figures
        draw_run_figures(world, {args.method: recorder.rows}, args.out)
    return metrics


def main(argv=None):
    """Entry point of ``launch_all``; returns the process exit code."""
    args = parse_args(sys.argv[1:] if argv is None else argv)
    from rclpy.executors import ExternalShutdownException
    from dlgp_cbf_ros.sim.world import load_world
    try:
        world = load_world(args.world)
        if args.faults:
            faulted, world = merge_world_faults(args.world, args.fault_mapping)
    except ValueError as error:
        print(f'launch_all: error: {error}', file=sys.stderr)
        return 2
    if args.out is None:
        name = run_name(args.method, args.nominal, args.driver, args.faults)
        args.out = Path('results') / world.name / name
    args.out.mkdir(parents=True, exist_ok=True)
    if args.faults:
        args.world = (args.out / FAULTED_WORLD_NAME).resolve()
        args.world.write_text(yaml.safe_dump(faulted, sort_keys=False))
    domain_id = reserve_domain_id(args.domain_id)
    env = localhost_environment(domain_id)
    os.environ.update({key: env[key] for key in ('ROS_AUTOMATIC_DISCOVERY_RANGE',
                                                 'ROS_DOMAIN_ID')})
    files = parameter_files(args.method, args.profile)
    extras = [extra.resolve() for extra in args.params]
    stamped = (command_types_stamped(files + extras, lockstep_driver_defaults(args))
               if args.driver is not None else (False, False))
    files.append(write_run_parameters(args.out, run_overrides(args, world, stamped)))
    files += extras
    if args.bag == DEFAULT_BAG:
        args.bag = args.out / BAG_DIR_NAME
    try:
        bag = open_bag(args, files)
    except BagError as error:
        print(f'launch_all: error: {error}', file=sys.stderr)
        return 2
    holder = []
    bag_messages = None
    restarts = {} if args.respawn else None
    started = time.monotonic()
    try:
        try:
            if args.processes:
                recorder = run_as_processes(args, files, holder, env, bag, restarts)
            else:
                recorder = run_in_process(args, files, holder, bag)
        finally:
            # Whatever ended the run, what was recorded makes a complete bag.
            if bag is not None:
                bag.close()
                bag_messages = bag.queued
    except (KeyboardInterrupt, ExternalShutdownException):
        # rclpy's own SIGINT handler may shut the context down before Python raises
        # KeyboardInterrupt: both mean the user interrupted the run.
        print('launch_all: interrupted, stack shut down', file=sys.stderr)
        return 130
    except (LaunchError, BagError) as error:
        print(f'launch_all: error: {error}', file=sys.stderr)
        return 1
    except Exception as error:  # a node's callback raised: report it as a crash of the stack
        import traceback
        traceback.print_exc()
        print(f'launch_all: error: a node crashed: {error!r}', file=sys.stderr)
        return 1
    metrics = write_outputs(args, world, recorder, time.monotonic() - started, bag_messages,
                            restarts)
    if not args.quiet:
        print(json.dumps(metrics))
    return 0


if __name__ == '__main__':
    sys.exit(main())

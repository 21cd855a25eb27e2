r"""Launch the whole stack for one episode and record it (sim, perception, barrier, controller).

ROS 2 ``launch`` is not available as a wheel, so this script is the launcher. By default every
node runs in this process on one ``SingleThreadedExecutor`` (the stock multi-threaded executor
nearly stalls in message chains on this rclpy); ``--processes`` starts each node as its own
process with the same topics and parameters instead.

Example::

    python -m dlgp_cbf_ros.launch_all --world worlds/paper.yaml --method dlgp_cbf \\
        --mode lockstep --seed 0 --out results/paper/dlgp_cbf

Writes into ``--out``: ``params.yaml`` (every parameter override of the run), ``trajectory.csv``,
``metrics.json`` and the run's figures. Exit codes: 0 episode finished (whatever its outcome),
1 a node crashed or the stack stalled, 2 bad arguments, 130 interrupted.
"""

import argparse
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import yaml

from dlgp_cbf_ros.control.planner import NOMINALS
from dlgp_cbf_ros.domain import localhost_environment, reserve_domain_id
from dlgp_cbf_ros.metrics import compute_metrics, write_trajectory_csv
from dlgp_cbf_ros.resources import config_path, world_path

METHODS = ('dlgp_cbf', 'gp_cbf', 'mpc_dcbf', 'dlgp_cbf_plus')
BARRIER_OF_METHOD = {'dlgp_cbf': 'dlgp_cbf', 'gp_cbf': 'gp_cbf', 'mpc_dcbf': None,
                     'dlgp_cbf_plus': 'dlgp_cbf_plus'}
# default: the package's configuration for users (obstacle memory on, mean-return cell points);
# paper: config/profile_paper.yaml on top, the perception of the published experiment (Table I).
PROFILES = ('default', 'paper')
EPISODE_ENDS = ('goal_reached', 'collision', 'time_limit')
CHAIN_SETTLE_S = 0.5


class LaunchError(Exception):
    """The stack could not run to the end of the episode (crash, stall)."""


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
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS_DOMAIN_ID (default: a free one reserved on this machine)')
    parser.add_argument('--stall-timeout', type=float, default=30.0,
                        help='wall seconds without a simulator step before giving up')
    parser.add_argument('--no-figures', action='store_true', help='skip the per-run figures')
    parser.add_argument('--quiet', action='store_true', help='no progress lines')
    args = parser.parse_args(argv)
    resolved = world_path(args.world)
    if not resolved.is_file():
        parser.error(f'world not found: {args.world} (looked for {resolved})')
    args.world = resolved.resolve()
    for extra in args.params:
        if not extra.is_file():
            parser.error(f'parameter file not found: {extra}')
    return args


def run_name(method, nominal):
    """Directory name of a run: the method, suffixed with the nominal unless it is goal."""
    return method if nominal == 'goal' else f'{method}_{nominal}'


def stack_nodes(method):
    """Return the node names taking part for ``method``, in start order."""
    nodes = ['sim_node', 'perception_node']
    if BARRIER_OF_METHOD[method] is not None:
        nodes.append('barrier_node')
    nodes.append('controller_node')
    return nodes


def parameter_files(method, profile='default'):
    """Return the packaged YAML files for ``method`` and ``profile`` (later ones override)."""
    files = [config_path('common'), config_path('sim'), config_path('perception')]
    if BARRIER_OF_METHOD[method] is not None:
        files.append(config_path(f'barrier_{BARRIER_OF_METHOD[method]}'))
    files.append(config_path(f'controller_{method}'))
    if profile != 'default':
        files.append(config_path(f'profile_{profile}'))
    return files


def run_overrides(args, world):
    """Per-node parameters fixed by this run (world, mode, seed, goal, robot limits)."""
    from dlgp_cbf_ros.sim.robot import MODELS, PRESETS
    preset = PRESETS[world.robot.preset]
    sync_mode = 'exact' if args.mode == 'lockstep' else 'latest'
    common = {'use_sim_time': True, 'sync_mode': sync_mode}
    overrides = {
        'sim_node': {'world': str(args.world), 'mode': args.mode, 'seed': args.seed,
                     'gui': args.gui,
                     # Every other node and the recorder subscribe to odom.
                     'min_odom_subscribers': len(stack_nodes(args.method)),
                     # A lockstep timeout would change the episode: the launcher's stall
                     # timeout, shorter, ends a stalled run before the simulator gives up.
                     'lockstep_timeout': 2.0 * args.stall_timeout},
        'perception_node': {},
        'barrier_node': {'barrier': BARRIER_OF_METHOD[args.method] or 'dlgp_cbf',
                         'footprint_radius': float(MODELS[world.robot.model].footprint_radius)},
        'controller_node': {
            'method': args.method,
            'nominal': args.nominal,
            'footprint_radius': float(MODELS[world.robot.model].footprint_radius),
            'goal': [float(world.goal[0]), float(world.goal[1])],
            'max_linear_speed': float(preset['max_linear_speed']),
            'max_angular_speed': float(preset['max_angular_speed']),
            'max_linear_accel': float(preset['max_linear_accel']),
            'max_angular_accel': float(preset['max_angular_accel']),
            'nominal_speed': float(preset['nominal_speed']),
        },
    }
    return {name: {'ros__parameters': {**common, **values}}
            for name, values in overrides.items() if name in stack_nodes(args.method)}


def write_run_parameters(out_dir, overrides):
    """Write the run's overrides as a ROS parameter file and return its path."""
    path = out_dir / 'params.yaml'
    path.write_text(yaml.safe_dump(overrides, sort_keys=False))
    return path


def ros_arguments(files):
    """``--ros-args`` list loading ``files`` in order."""
    args = ['--ros-args']
    for path in files:
        args += ['--params-file', str(path)]
    return args


def chain_edges(method):
    """Topics that must have a publisher and a subscriber among the non-simulator nodes."""
    if BARRIER_OF_METHOD[method] is None:
        return ('tracked_obstacles',)
    return ('obstacle_cells', 'barrier/constraint')


def wait_for_chain(executor, node, method, timeout):
    """Spin until the stack downstream of the simulator is discovered; LaunchError if not."""
    def connected():
        return (all(node.count_publishers(topic) > 0 and node.count_subscribers(topic) > 0
                    for topic in chain_edges(method))
                and node.count_subscribers('scan') > 0 and node.count_publishers('cmd_vel') > 0)
    from dlgp_cbf_ros.nodes.common import spin_until
    if not spin_until(executor, connected, timeout=timeout, step=0.05):
        raise LaunchError(f'the nodes did not connect within {timeout:.0f} s')


def spin_for(executor, seconds):
    """Keep serving callbacks for ``seconds`` of wall time."""
    until = time.monotonic() + seconds
    while time.monotonic() < until:
        executor.spin_once(timeout_sec=0.05)


def make_recorder(context, method, progress):
    """Create the node that records the episode (see :class:`EpisodeRecorder`)."""
    from dlgp_cbf_ros.recorder import EpisodeRecorder
    return EpisodeRecorder(context=context, method=method, progress=progress)


def node_factories():
    """Node classes by node name (imported lazily: they pull in rclpy and pybullet)."""
    from dlgp_cbf_ros.nodes.barrier_node import BarrierNode
    from dlgp_cbf_ros.nodes.controller_node import ControllerNode
    from dlgp_cbf_ros.nodes.perception_node import PerceptionNode
    from dlgp_cbf_ros.nodes.sim_node import SimNode
    return {'sim_node': SimNode, 'perception_node': PerceptionNode,
            'barrier_node': BarrierNode, 'controller_node': ControllerNode}


def spin_episode(executor, recorder, stall_timeout, children=()):
    """Spin until the episode ends; raise LaunchError on a stall or a dead child process."""
    last_progress = time.monotonic()
    steps_seen = 0
    while not recorder.finished:
        executor.spin_once(timeout_sec=0.05)
        for name, process in children:
            if process.poll() is not None:
                raise LaunchError(f'{name} exited with code {process.returncode} before the '
                                  'episode ended')
        if len(recorder.rows) != steps_seen:
            steps_seen = len(recorder.rows)
            last_progress = time.monotonic()
        elif time.monotonic() - last_progress > stall_timeout:
            raise LaunchError(f'no simulator step for {stall_timeout:.0f} s of wall time '
                              f'(after {steps_seen} steps): the stack stalled')
    # Let the last status messages of the final step arrive.
    spin_for(executor, 0.3)


def run_in_process(args, files, recorder_holder):
    """Run every node in this process; return the recorder once the episode ended."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    context = rclpy.Context()
    rclpy.init(args=ros_arguments(files), context=context)
    nodes = []
    try:
        factories = node_factories()
        recorder = make_recorder(context, args.method, not args.quiet)
        recorder_holder.append(recorder)
        nodes.append(recorder)
        for name in stack_nodes(args.method):
            nodes.append(factories[name](context=context))
        with SingleThreadedExecutor(context=context) as executor:
            for node in nodes:
                executor.add_node(node)
            spin_episode(executor, recorder, args.stall_timeout)
        return recorder
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        context.try_shutdown()


def run_as_processes(args, files, recorder_holder, env):
    """Run each node as a separate process; the recorder stays in this process."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    children = []
    context = rclpy.Context()
    rclpy.init(args=ros_arguments(files), context=context)
    recorder = None
    try:
        recorder = make_recorder(context, args.method, not args.quiet)
        recorder_holder.append(recorder)

        def start(name):
            command = [sys.executable, '-m', f'dlgp_cbf_ros.nodes.{name}'] + ros_arguments(files)
            children.append((name, subprocess.Popen(command, env=env)))
        with SingleThreadedExecutor(context=context) as executor:
            executor.add_node(recorder)
            # The simulator starts last, once the chain behind it is discovered, so that no
            # lockstep step is published into a half-connected graph.
            for name in stack_nodes(args.method)[1:]:
                start(name)
            wait_for_chain(executor, recorder, args.method, args.stall_timeout)
            # Discovery seen here runs a little ahead of the matching inside the other
            # processes; the simulator then waits for its own matched endpoints.
            spin_for(executor, CHAIN_SETTLE_S)
            start('sim_node')
            spin_episode(executor, recorder, args.stall_timeout, children)
        return recorder
    finally:
        for _, process in children:
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        for _, process in children:
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        if recorder is not None:
            recorder.destroy_node()
        context.try_shutdown()


def write_outputs(args, world, recorder, wall_time):
    """Write trajectory.csv, metrics.json and (unless disabled) the run's figures."""
    write_trajectory_csv(args.out / 'trajectory.csv', recorder.rows)
    metrics = compute_metrics(recorder.rows, recorder.episode, world.name, args.method,
                              args.seed, wall_time, recorder.episode_time)
    metrics['lockstep_timeouts'] = recorder.lockstep_timeouts
    metrics['nominal'] = args.nominal
    metrics['profile'] = args.profile
    # Speed of the episode loop itself: node start-up and imports are not part of it.
    episode_wall = recorder.episode_wall_time
    metrics['real_time_factor'] = (
        (recorder.rows[-1]['time'] - recorder.rows[0]['time']) / episode_wall
        if episode_wall else None)
    (args.out / 'metrics.json').write_text(json.dumps(metrics, indent=2) + '\n')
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
    except ValueError as error:
        print(f'launch_all: error: {error}', file=sys.stderr)
        return 2
    if args.out is None:
        args.out = Path('results') / world.name / run_name(args.method, args.nominal)
    args.out.mkdir(parents=True, exist_ok=True)
    domain_id = reserve_domain_id(args.domain_id)
    env = localhost_environment(domain_id)
    os.environ.update({key: env[key] for key in ('ROS_AUTOMATIC_DISCOVERY_RANGE',
                                                 'ROS_DOMAIN_ID')})
    files = parameter_files(args.method, args.profile)
    files.append(write_run_parameters(args.out, run_overrides(args, world)))
    files += [extra.resolve() for extra in args.params]
    holder = []
    started = time.monotonic()
    try:
        if args.processes:
            recorder = run_as_processes(args, files, holder, env)
        else:
            recorder = run_in_process(args, files, holder)
    except (KeyboardInterrupt, ExternalShutdownException):
        # rclpy's own SIGINT handler may shut the context down before Python raises
        # KeyboardInterrupt: both mean the user interrupted the run.
        print('launch_all: interrupted, stack shut down', file=sys.stderr)
        return 130
    except LaunchError as error:
        print(f'launch_all: error: {error}', file=sys.stderr)
        return 1
    except Exception as error:  # a node's callback raised: report it as a crash of the stack
        import traceback
        traceback.print_exc()
        print(f'launch_all: error: a node crashed: {error!r}', file=sys.stderr)
        return 1
    metrics = write_outputs(args, world, recorder, time.monotonic() - started)
    if not args.quiet:
        print(json.dumps(metrics))
    return 0


if __name__ == '__main__':
    sys.exit(main())

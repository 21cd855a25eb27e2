r"""Launch the whole stack for one episode and record it (sim, perception, barrier, controller).

ROS 2 ``launch`` is not available as a wheel, so this script is the launcher. By default every
node runs in this process on one ``SingleThreadedExecutor`` (the stock multi-threaded executor
nearly stalls in message chains on this rclpy); ``--processes`` starts each node as its own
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
from contextlib import contextmanager
import json
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import threading
import time

import yaml

from dlgp_cbf_ros.atomic import write_atomic
from dlgp_cbf_ros.bag import BagError, BagWriter, stack_topics
from dlgp_cbf_ros.control.drivers import DRIVERS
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
# --faults: the world with the faults merged in, written into the run's output directory.
FAULTED_WORLD_NAME = 'world.yaml'
# --bag without a path: the directory bag/ in the run's output directory.
DEFAULT_BAG = '<out>/bag'
BAG_DIR_NAME = 'bag'
# The bag recorder takes the waiting messages this often [s] and, after the episode, until
# none came for BAG_QUIET_S [s].
BAG_POLL_S = 0.005
BAG_QUIET_S = 0.2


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


def run_name(method, nominal, driver=None, faults=()):
    """Directory name of a run: method, nominal unless goal, driver, ``--faults``.

    The faults come as ``faults_`` and the assignments, sorted and comma-separated. E.g.
    ``dlgp_cbf``, ``dlgp_cbf_planner``, ``dlgp_cbf_random_walk``,
    ``dlgp_cbf_faults_odom_noise.position=0.01,scan_latency=0.2``: runs with faults or a driver
    never share a directory with the fault-free goal runs.
    """
    parts = [method] + ([nominal] if nominal != 'goal' else []) + ([driver] if driver else [])
    if faults:
        assignments = sorted(re.sub(r'\s+', '', assignment) for assignment in faults)
        parts.append('faults_' + re.sub(r'[^\w.=,+-]', '-', ','.join(assignments)))
    return '_'.join(parts)


def stack_nodes(method, driver=None):
    """Return the node names taking part for ``method`` (and ``--driver``), in start order."""
    nodes = ['sim_node', 'perception_node']
    if BARRIER_OF_METHOD[method] is not None:
        nodes.append('barrier_node')
    nodes.append('controller_node')
    if driver is not None:
        nodes.append('driver_node')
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


def merge_world_faults(path, faults):
    """Return the world file ``path`` with ``faults`` merged in, as ``(mapping, World)``.

    ``faults``: a faults mapping (``parse_fault_assignments`` of ``--faults``).

    Raises
    ------
    ValueError
        If the merged world is invalid (the message names the fault field).
    """
    from dlgp_cbf_ros.sim.world import merge_faults, world_from_dict
    data = merge_faults(yaml.safe_load(Path(path).read_text()), faults)
    return data, world_from_dict(data, source=f'{path} with --faults')


def run_overrides(args, world, stamped=(False, False)):
    """Per-node parameters fixed by this run (world, mode, seed, goal, robot limits).

    With ``--driver`` the controller runs in filter mode behind the driver node, which reads
    ``cmd_vel`` and writes ``cmd_vel_in`` with the controller's types: ``stamped`` is
    :func:`command_types_stamped` of the run's parameter files.
    """
    from dlgp_cbf_ros.sim.robot import MODELS, PRESETS
    preset = PRESETS[world.robot.preset]
    sync_mode = 'exact' if args.mode == 'lockstep' else 'latest'
    common = {'use_sim_time': True, 'sync_mode': sync_mode}
    overrides = {
        'sim_node': {'world': str(args.world), 'mode': args.mode, 'seed': args.seed,
                     'gui': args.gui,
                     # Every other node and the recorder (and the bag recorder) subscribe
                     # to odom.
                     'min_odom_subscribers': (len(stack_nodes(args.method, args.driver))
                                              + (args.bag is not None)),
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
    if args.bag_points:
        overrides['sim_node']['publish_points'] = True
    if args.driver is not None:
        overrides['controller_node']['mode'] = 'filter'
        overrides['driver_node'] = {
            'driver': args.driver, 'seed': args.seed,
            'max_linear_speed': float(preset['max_linear_speed']),
            'max_angular_speed': float(preset['max_angular_speed']),
            'stamped_cmd': bool(stamped[0]), 'stamped_cmd_in': bool(stamped[1])}
    return {name: {'ros__parameters': {**common, **values}}
            for name, values in overrides.items()
            if name in stack_nodes(args.method, args.driver)}


def parameter_value(files, node, name, default):
    """Value of parameter ``name`` of ``node`` once ``files`` are loaded in order.

    A file's ``/**`` section applies to every node, its ``node`` section overrides it; a later
    file overrides an earlier one. ``default`` when no file sets the parameter.
    """
    value = default
    for path in files:
        sections = yaml.safe_load(Path(path).read_text()) or {}
        for section in ('/**', node):
            parameters = (sections.get(section) or {}).get('ros__parameters') or {}
            value = parameters.get(name, value)
    return value


def command_types_stamped(files):
    """Whether the controller's ``cmd_vel`` and ``cmd_vel_in`` are TwistStamped under ``files``."""
    from dlgp_cbf_ros.nodes.controller_node import PARAMETERS
    defaults = {spec.name: spec.default for spec in PARAMETERS}
    return tuple(bool(parameter_value(files, 'controller_node', name, defaults[name]))
                 for name in ('stamped_cmd', 'stamped_cmd_in'))


def open_bag(args, files):
    """Open the run's bag writer on every topic of the stack (None without ``--bag``)."""
    if args.bag is None:
        return None
    stamped_cmd, stamped_cmd_in = command_types_stamped(files)
    return BagWriter(args.bag, stack_topics(points=args.bag_points, stamped_cmd=stamped_cmd,
                                            stamped_cmd_in=stamped_cmd_in))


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


def node_command(name, files):
    """Command line that runs node ``name`` as a process of its own with ``files`` loaded."""
    return [sys.executable, '-m', f'dlgp_cbf_ros.nodes.{name}'] + ros_arguments(files)


def chain_edges(method):
    """Topics that must have a publisher and a subscriber among the non-simulator nodes."""
    if BARRIER_OF_METHOD[method] is None:
        return ('tracked_obstacles',)
    return ('obstacle_cells', 'barrier/constraint')


def wait_for_chain(executor, node, method, timeout, driver=None):
    """Spin until the stack downstream of the simulator is discovered; LaunchError if not.

    With a ``driver`` also ``cmd_vel_in`` (the simulator itself waits for every odom reader).
    """
    def stack_subscribers(topic):
        # The bag recorder's readers are no part of the chain.
        return sum(info.node_name != BAG_NODE_NAME
                   for info in node.get_subscriptions_info_by_topic(topic))

    def connected():
        return (all(node.count_publishers(topic) > 0 and stack_subscribers(topic) > 0
                    for topic in chain_edges(method))
                and stack_subscribers('scan') > 0 and node.count_publishers('cmd_vel') > 0
                and (driver is None or (node.count_publishers('cmd_vel_in') > 0
                                        and stack_subscribers('cmd_vel_in') > 0)))
    from dlgp_cbf_ros.nodes.managed import spin_until
    from dlgp_cbf_ros.recorder import BAG_NODE_NAME
    if not spin_until(executor, connected, timeout=timeout, step=0.05):
        raise LaunchError(f'the nodes did not connect within {timeout:.0f} s')


def spin_for(executor, seconds):
    """Keep serving callbacks for ``seconds`` of wall time."""
    until = time.monotonic() + seconds
    while time.monotonic() < until:
        executor.spin_once(timeout_sec=0.05)


def make_recorder(context, args, files):
    """Create the node that records the episode (see :class:`EpisodeRecorder`)."""
    from dlgp_cbf_ros.recorder import EpisodeRecorder
    return EpisodeRecorder(context=context, method=args.method, progress=not args.quiet,
                           stamped_cmd=command_types_stamped(files)[0])


@contextmanager
def bag_recording(context, bag):
    """Record into ``bag`` (a BagWriter, or None: nothing) while the block runs.

    The :class:`dlgp_cbf_ros.recorder.BagRecorder` node is created on entry, before the stack,
    so that it hears every message. A thread of its own takes the waiting messages every
    ``BAG_POLL_S`` (:meth:`~dlgp_cbf_ros.recorder.BagRecorder.take_waiting`, no executor): the
    lockstep loop's executor rounds stay as they are without a bag. On exit the thread takes
    on until no message came for ``BAG_QUIET_S``, then stops; its exception, if any, is raised
    there.
    """
    if bag is None:
        yield
        return
    from rclpy.parameter import Parameter
    from dlgp_cbf_ros.recorder import BagRecorder
    # Wall-clock node: with sim time it would subscribe to the clock for nothing.
    node = BagRecorder(bag, context=context, parameter_overrides=[
        Parameter('use_sim_time', Parameter.Type.BOOL, False)])
    stop = threading.Event()
    failures = []

    def record():
        try:
            while not stop.is_set():
                if not node.take_waiting():
                    stop.wait(BAG_POLL_S)
            quiet_since = time.monotonic()
            while time.monotonic() - quiet_since < BAG_QUIET_S:
                if node.take_waiting():
                    quiet_since = time.monotonic()
                else:
                    time.sleep(BAG_POLL_S)
        except Exception as error:
            if context.ok():  # else the run was interrupted: the launcher reports that
                failures.append(error)
    thread = threading.Thread(target=record, name='bag-recorder', daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()
        node.destroy_node()
    if failures:
        raise failures[0]


def node_factories():
    """Node classes by node name (imported lazily: they pull in rclpy and pybullet)."""
    from dlgp_cbf_ros.nodes.barrier_node import BarrierNode
    from dlgp_cbf_ros.nodes.controller_node import ControllerNode
    from dlgp_cbf_ros.nodes.driver_node import DriverNode
    from dlgp_cbf_ros.nodes.perception_node import PerceptionNode
    from dlgp_cbf_ros.nodes.sim_node import SimNode
    return {'sim_node': SimNode, 'perception_node': PerceptionNode,
            'barrier_node': BarrierNode, 'controller_node': ControllerNode,
            'driver_node': DriverNode}


class Respawner:
    """``--respawn``: start a node process that died again, after ``delay`` s of wall time.

    At most ``max_restarts`` restarts per node; the simulator is never restarted (a new one
    would start a new episode), its death ends the run.

    Parameters
    ----------
    start : callable
        ``start(name)`` starts the node's process and returns its ``subprocess.Popen``.
    max_restarts : int
    delay : float
        [s]
    restarts : dict
        Filled with node name -> restarts so far (the run's ``respawns`` metric).
    """

    def __init__(self, start, max_restarts, delay, restarts):
        self.start = start
        self.max_restarts = max_restarts
        self.delay = delay
        self.restarts = restarts
        self._due = {}  # node name -> steady time [s] of its restart

    def replace(self, name, dead):
        """Return the process to keep in place of the ``dead`` one: itself until the restart.

        Raises
        ------
        LaunchError
            For the simulator, or a node that used up its restarts.
        """
        done = self.restarts.get(name, 0)
        if name not in self._due:
            ended = f'{name} (pid {dead.pid}) exited with code {dead.returncode}'
            if name == 'sim_node' or done >= self.max_restarts:
                why = ('the simulator is not restarted' if name == 'sim_node'
                       else f'after {done} restarts')
                raise LaunchError(f'{ended} before the episode ended ({why})')
            print(f'launch_all: {ended}; restarting it in {self.delay:g} s (restart '
                  f'{done + 1} of {self.max_restarts})', file=sys.stderr, flush=True)
            self._due[name] = time.monotonic() + self.delay
        if time.monotonic() < self._due[name]:
            return dead
        del self._due[name]
        self.restarts[name] = done + 1
        return self.start(name)


def spin_episode(executor, recorder, stall_timeout, children=(), respawner=None):
    """Spin until the episode ends; raise LaunchError on a stall or a dead child process.

    ``children``: list of ``(name, process)`` of the node processes; with a ``respawner`` a
    dead one is replaced in that list by its restart (:class:`Respawner`).
    """
    last_progress = time.monotonic()
    steps_seen = 0
    while not recorder.finished:
        executor.spin_once(timeout_sec=0.05)
        for index, (name, process) in enumerate(children):
            if process.poll() is None:
                continue
            if respawner is None:
                raise LaunchError(f'{name} exited with code {process.returncode} before the '
                                  'episode ended')
            children[index] = (name, respawner.replace(name, process))
        if len(recorder.rows) != steps_seen:
            steps_seen = len(recorder.rows)
            last_progress = time.monotonic()
        elif time.monotonic() - last_progress > stall_timeout:
            raise LaunchError(f'no simulator step for {stall_timeout:.0f} s of wall time '
                              f'(after {steps_seen} steps): the stack stalled')
    # Let the last status messages of the final step arrive.
    spin_for(executor, 0.3)


def run_in_process(args, files, recorder_holder, bag=None):
    """Run every node in this process; return the recorder once the episode ended.

    ``bag``: a :class:`dlgp_cbf_ros.bag.BagWriter` that records every topic, or None.
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    context = rclpy.Context()
    rclpy.init(args=ros_arguments(files), context=context)
    nodes = []
    try:
        factories = node_factories()
        recorder = make_recorder(context, args, files)
        recorder_holder.append(recorder)
        nodes.append(recorder)
        with bag_recording(context, bag):
            for name in stack_nodes(args.method, args.driver):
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


def run_as_processes(args, files, recorder_holder, env, bag=None, restarts=None):
    """Run each node as a separate process; the recorders stay in this process.

    With ``--respawn`` a node process that died is started again (:class:`Respawner`);
    ``restarts`` (a dict) receives the restarts per node.
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    children = []
    context = rclpy.Context()
    rclpy.init(args=ros_arguments(files), context=context)
    recorder = None
    try:
        recorder = make_recorder(context, args, files)
        recorder_holder.append(recorder)

        def start(name):
            process = subprocess.Popen(node_command(name, files), env=env)
            print(f'launch_all: started {name} (pid {process.pid}, ROS_DOMAIN_ID '
                  f'{env["ROS_DOMAIN_ID"]})', file=sys.stderr, flush=True)
            return process
        respawner = (Respawner(start, args.respawn_max, args.respawn_delay,
                               {} if restarts is None else restarts)
                     if args.respawn else None)
        with bag_recording(context, bag), SingleThreadedExecutor(context=context) as executor:
            executor.add_node(recorder)
            # The simulator starts last, once the chain behind it is discovered, so that no
            # lockstep step is published into a half-connected graph.
            for name in stack_nodes(args.method, args.driver)[1:]:
                children.append((name, start(name)))
            wait_for_chain(executor, recorder, args.method, args.stall_timeout, args.driver)
            # Discovery seen here runs a little ahead of the matching inside the other
            # processes; the simulator then waits for its own matched endpoints.
            spin_for(executor, CHAIN_SETTLE_S)
            children.append(('sim_node', start('sim_node')))
            spin_episode(executor, recorder, args.stall_timeout, children, respawner)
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
    stamped = (command_types_stamped(files + extras) if args.driver is not None
               else (False, False))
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

r"""Kill one node of the running stack and measure how the robot is stopped (and restarted).

Each scenario starts the stack as ``launch_all --processes --mode realtime`` does (one process
per node, the simulator last once the chain behind it is connected), waits until the robot
drives and sim time passed ``--kill-at``, sends SIGKILL to one node process (one this script
started) and records ``cmd_vel``, ``controller/status``, ``sim/state`` and ``clock``:

- perception, barrier or simulator killed: the delay until the controller's first zero command
  (``cmd_vel`` v = w = 0) and the reason of its first ``stopped`` status. Sim time is the
  newest ``clock`` seen here when the command arrived (0.1 s resolution: the simulator's
  step); a dead simulator stops the clock, so its row has wall time only.
- controller killed: the delay until the simulator's robot stands still (``sim/state`` v = w =
  0): its ``cmd_timeout`` replaces the missing commands by a stop, which the robot then follows
  at its acceleration limits.
- with ``--respawn`` the killed process is started again ``--respawn-delay`` s after its death
  (:class:`dlgp_cbf_ros.launcher.orchestration.Respawner`, as ``launch_all --respawn``; not the
  simulator), and the delay until the robot drives again (a ``controller/status`` other than
  ``stopped`` with v > 0.05 m/s) is measured too.

``longest sim pause`` is the longest wall time between two ``sim/state`` messages from the kill
to the end of the measurement (the simulator steps every 0.1 s): when it exceeds the
controller's ``odom_timeout`` the clock watchdog stops the robot first, whatever was killed.
Such pauses (seconds, now and then) are Fast DDS's: a process killed while it held the lock of
its shared-memory port leaves the simulator's next ``publish`` waiting for that lock
(``SharedMemManager::Port::try_push``, seen with gdb) until the port is given up.

``source timeouts`` is what the delay should be made of: perception: the barrier's
``input_timeout`` + the controller's ``constraint_timeout``; barrier: ``constraint_timeout``;
simulator: the controller's ``odom_timeout`` (wall time, the clock stopped); controller: the
simulator's ``cmd_timeout`` (the braking after it comes on top).

Run (the table of docs)::

    PYTHONPATH=. ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST .venv/bin/python \\
        -m dlgp_cbf_ros.bench.kill_nodes --domain-id 190 --repeats 3
    PYTHONPATH=. ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST .venv/bin/python \\
        -m dlgp_cbf_ros.bench.kill_nodes --domain-id 190 --respawn \\
        --nodes perception_node barrier_node controller_node

``--json FILE`` also writes the rows (:class:`KillResult` fields), ``--log-dir`` keeps the node
processes' output, ``--timeout`` is the wall time allowed per phase. The kill tests run it this
way, one victim per process (test/test_kill_nodes.py says why).
"""

import argparse
from dataclasses import asdict, dataclass
import json
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time

from dlgp_cbf_ros import launch_all
from dlgp_cbf_ros.atomic import write_atomic
from dlgp_cbf_ros.domain import localhost_environment, reserve_domain_id
from dlgp_cbf_ros.launcher import orchestration, parameters, stack

KILLABLE = ('perception_node', 'barrier_node', 'sim_node', 'controller_node')
DRIVING_SPEED = 0.05  # [m/s] a command at least this fast counts as driving
STANDING = 1e-9  # [m/s, rad/s] |v|, |w| below this: the robot stands


@dataclass
class KillResult:
    """What one kill did; times in seconds after the kill, None when it did not happen."""

    node: str
    killed_at: float        # sim time of the kill [s]
    stop_sim: float         # sim time from the kill to the stop [s]
    stop_wall: float        # wall time from the kill to the stop [s]
    reason: str             # the controller's stop reason (controller killed: the simulator's)
    source_timeouts: float  # the timeouts the stop waits for [s] (module docstring)
    resume_sim: float = None   # --respawn: sim time from the kill to driving again [s]
    resume_wall: float = None  # --respawn: wall time from the kill to driving again [s]
    longest_sim_pause: float = None  # wall time between sim/state messages since the kill [s]


class StackObserver:
    """A wall-clock node that records commands, statuses, robot states and the newest clock."""

    def __init__(self, context, stamped_cmd):
        from diagnostic_msgs.msg import DiagnosticStatus
        from rclpy.node import Node
        from rosgraph_msgs.msg import Clock
        from dlgp_cbf_ros.nodes.messages import read_status, stamp_to_sec
        from dlgp_cbf_ros.nodes.qos import RELIABLE_QOS
        from dlgp_cbf_ros.nodes.twists import read_twist, twist_type
        self.node = Node('kill_observer', context=context)
        self.sim_time = None
        self.commands = []  # (wall [s], sim time [s], v, w)
        self.statuses = []  # (wall [s], sim time [s], status, reason, v [m/s])
        self.states = []    # (wall [s], sim/state time [s], v, w)

        def on_clock(msg):
            self.sim_time = stamp_to_sec(msg.clock)

        def on_command(msg):
            self.commands.append((time.monotonic(), self.sim_time, *read_twist(msg)))

        def on_status(msg):
            values = read_status(msg)
            self.statuses.append((time.monotonic(), self.sim_time, values.get('status'),
                                  values.get('reason', ''), float(values.get('v', 'nan'))))

        def on_state(msg):
            values = read_status(msg)
            self.states.append((time.monotonic(), float(values['time']), float(values['v']),
                                float(values['w'])))
        self.node.create_subscription(Clock, 'clock', on_clock, 10)
        self.node.create_subscription(twist_type(stamped_cmd), 'cmd_vel', on_command,
                                      RELIABLE_QOS)
        self.node.create_subscription(DiagnosticStatus, 'controller/status', on_status,
                                      RELIABLE_QOS)
        self.node.create_subscription(DiagnosticStatus, 'sim/state', on_state, RELIABLE_QOS)

    def driving_since(self, wall):
        """First (wall, sim time) after ``wall`` of a status not ``stopped`` with v > 0.05."""
        for status_wall, sim_time, status, _, v in self.statuses:
            if status_wall > wall and status != 'stopped' and v > DRIVING_SPEED:
                return status_wall, sim_time
        return None

    def stop_since(self, wall):
        """First (wall, sim time, reason) after ``wall``: a zero command and its reason.

        The reason is that of the first ``stopped`` status after ``wall`` (None until it came).
        """
        zero = next((entry for entry in self.commands if entry[0] > wall
                     and entry[2] == 0.0 and entry[3] == 0.0), None)
        reason = next((entry[3] for entry in self.statuses
                       if entry[0] > wall and entry[2] == 'stopped'), None)
        if zero is None or reason is None:
            return None
        return zero[0], zero[1], reason

    def longest_pause(self, since):
        """Longest wall time [s] between ``sim/state`` messages after ``since`` (None: < 2)."""
        walls = [entry[0] for entry in self.states if entry[0] >= since]
        return max((b - a for a, b in zip(walls, walls[1:])), default=None)

    def standing_since(self, wall):
        """First (wall, sim time) after ``wall`` of a robot state with v = w = 0."""
        for state_wall, sim_time, v, w in self.states:
            if state_wall > wall and abs(v) < STANDING and abs(w) < STANDING:
                return state_wall, sim_time
        return None


def source_timeouts(victim, files):
    """Sum of the timeouts between ``victim``'s death and the stop (module docstring) [s]."""
    from dlgp_cbf_ros.nodes import barrier_node, controller_node, sim_node

    def value(node, module, name):
        default = next(spec.default for spec in module.PARAMETERS if spec.name == name)
        return float(parameters.parameter_value(files, node, name, default))
    constraint = value('controller_node', controller_node, 'constraint_timeout')
    return {'perception_node': value('barrier_node', barrier_node, 'input_timeout') + constraint,
            'barrier_node': constraint,
            'sim_node': value('controller_node', controller_node, 'odom_timeout'),
            'controller_node': value('sim_node', sim_node, 'cmd_timeout')}[victim]


def _spin_until(executor, condition, timeout, what, children=(), respawner=None):
    """Spin until ``condition()`` returns something; restart dead children via ``respawner``."""
    deadline = time.monotonic() + timeout
    while (found := condition()) is None:
        if time.monotonic() > deadline:
            raise RuntimeError(f'{what} did not happen within {timeout:.0f} s of wall time')
        executor.spin_once(timeout_sec=0.02)
        if respawner is not None:
            for index, (name, process) in enumerate(children):
                if process.poll() is not None:
                    children[index] = (name, respawner.replace(name, process))
    return found


def run_kill(victim, world='paper', method='dlgp_cbf_plus', kill_at=3.0, respawn=False,
             respawn_delay=1.0, domain_id=None, timeout=120.0, log_dir=None):
    """Start the stack, kill ``victim`` and measure what follows (module docstring).

    Parameters
    ----------
    victim : str
        One of :data:`KILLABLE`.
    world, method : str
        As ``launch_all --world``, ``--method``.
    kill_at : float
        Sim time after which the victim is killed (once the robot drives) [s].
    respawn : bool
        Start the victim again after ``respawn_delay`` [s] (not the simulator).
    domain_id : int, optional
        ROS domain of the stack (default: a free one).
    timeout : float
        Wall time allowed for each phase (start-up, stop, resume) [s].
    log_dir : path, optional
        Where the node processes' output goes (default: a temporary directory, deleted after).

    Returns
    -------
    KillResult

    Raises
    ------
    RuntimeError
        If the robot never drove, or the stop (or the resumption) did not come in time.
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    if victim not in KILLABLE or (respawn and victim == 'sim_node'):
        raise ValueError(f'cannot kill{" and respawn" if respawn else ""} {victim!r}')
    env = localhost_environment(reserve_domain_id() if domain_id is None else domain_id)
    os.environ.update({key: env[key] for key in ('ROS_AUTOMATIC_DISCOVERY_RANGE',
                                                 'ROS_DOMAIN_ID')})
    scratch = tempfile.TemporaryDirectory(prefix='kill_nodes_') if log_dir is None else None
    work = Path(log_dir if scratch is None else scratch.name)
    work.mkdir(parents=True, exist_ok=True)
    args = launch_all.parse_args(['--world', str(world), '--method', method, '--mode',
                                  'realtime', '--processes', '--out', str(work), '--quiet'])
    from dlgp_cbf_ros.sim.world import load_world
    files = parameters.parameter_files(args.method, args.profile)
    files.append(parameters.write_run_parameters(
        work, parameters.run_overrides(args, load_world(args.world))))
    children = []

    def start(name):
        with open(work / f'{name}.log', 'a') as log:
            return subprocess.Popen(orchestration.node_command(name, files), env=env,
                                    stdout=log, stderr=subprocess.STDOUT)
    context = rclpy.Context()
    rclpy.init(context=context)
    observer = StackObserver(context, parameters.command_types_stamped(files)[0])
    respawner = (orchestration.Respawner(start, 1, respawn_delay, {}) if respawn else None)
    try:
        with SingleThreadedExecutor(context=context) as executor:
            executor.add_node(observer.node)
            for name in stack.stack_nodes(method)[1:]:
                children.append((name, start(name)))
            orchestration.wait_for_chain(executor, observer.node, method, timeout)
            orchestration.spin_for(executor, orchestration.CHAIN_SETTLE_S)
            children.append(('sim_node', start('sim_node')))
            _spin_until(executor, lambda: (
                True if observer.sim_time is not None and observer.sim_time >= kill_at
                and observer.driving_since(-math.inf) else None),
                timeout, f'driving after {kill_at} s of sim time')
            process = dict(children)[victim]
            killed_wall, killed_sim = time.monotonic(), observer.sim_time
            process.send_signal(signal.SIGKILL)
            process.wait()
            if victim == 'controller_node':
                stop_wall, stop_sim = _spin_until(
                    executor, lambda: observer.standing_since(killed_wall), timeout,
                    'the robot standing still', children, respawner)
                reason = 'simulator: no cmd_vel for its cmd_timeout, robot brakes'
            else:
                stop_wall, stop_sim, reason = _spin_until(
                    executor, lambda: observer.stop_since(killed_wall), timeout,
                    'a stop command', children, respawner)
            result = KillResult(victim, killed_sim, stop_sim - killed_sim,
                                stop_wall - killed_wall, reason, source_timeouts(victim, files))
            if respawn:
                resume_wall, resume_sim = _spin_until(
                    executor, lambda: observer.driving_since(stop_wall), timeout,
                    'driving again after the restart', children, respawner)
                result.resume_wall = resume_wall - killed_wall
                result.resume_sim = resume_sim - killed_sim
            if victim != 'sim_node':
                result.longest_sim_pause = observer.longest_pause(killed_wall)
        return result
    finally:
        orchestration.stop_processes(children)
        observer.node.destroy_node()
        context.try_shutdown()
        if scratch is not None:
            scratch.cleanup()


def format_table(results):
    """Markdown table of :class:`KillResult` rows (sim times to 0.1 s: the simulator step)."""
    def seconds(value, digits):
        return '-' if value is None or math.isnan(value) else f'{value:.{digits}f}'
    respawned = any(result.resume_wall is not None for result in results)
    lines = ['| killed node | killed at [sim s] | stop after [sim s] | stop after [wall s] | '
             'source timeouts [s] | reason | longest sim pause [wall s] |'
             + (' resumed after [sim s] | [wall s] |' if respawned else ''),
             '|---|---|---|---|---|---|---|' + ('---|---|' if respawned else '')]
    for result in results:
        line = (f'| {result.node} | {result.killed_at:.1f} | '
                f'{"clock stopped" if result.node == "sim_node" else seconds(result.stop_sim, 1)}'
                f' | {seconds(result.stop_wall, 2)} | {result.source_timeouts:g} | '
                f'{result.reason} | {seconds(result.longest_sim_pause, 2)} |')
        if respawned:
            line += f' {seconds(result.resume_sim, 1)} | {seconds(result.resume_wall, 2)} |'
        lines.append(line)
    return '\n'.join(lines)


def main(argv=None):
    """Run the scenarios and print the table; returns the exit code."""
    parser = argparse.ArgumentParser(prog='kill_nodes', description=__doc__.split('\n')[0])
    parser.add_argument('--world', default='paper')
    parser.add_argument('--method', default='dlgp_cbf_plus', choices=stack.METHODS)
    parser.add_argument('--nodes', nargs='+', default=list(KILLABLE), choices=KILLABLE)
    parser.add_argument('--kill-at', type=float, default=3.0, help='sim time of the kill [s]')
    parser.add_argument('--respawn', action='store_true',
                        help='start the killed node again (not sim_node)')
    parser.add_argument('--respawn-delay', type=float, default=1.0)
    parser.add_argument('--repeats', type=int, default=1)
    parser.add_argument('--domain-id', type=int, default=None)
    parser.add_argument('--timeout', type=float, default=120.0,
                        help='wall time allowed per phase (start-up, stop, resume) [s]')
    parser.add_argument('--log-dir', type=Path, default=None,
                        help="keep the node processes' output here (default: deleted)")
    parser.add_argument('--json', type=Path, default=None,
                        help='also write the results to this file, a JSON list of rows')
    args = parser.parse_args(argv)
    if args.respawn and 'sim_node' in args.nodes:
        parser.error('--respawn: the simulator is never restarted, leave sim_node out')
    if not args.timeout > 0.0:
        parser.error(f'--timeout must be > 0, got {args.timeout}')
    results = []
    for victim in args.nodes:
        for repeat in range(args.repeats):
            result = run_kill(victim, args.world, args.method, args.kill_at, args.respawn,
                              args.respawn_delay, args.domain_id, args.timeout, args.log_dir)
            print(f'{victim} #{repeat + 1}: {result}', file=sys.stderr, flush=True)
            results.append(result)
    if args.json is not None:
        write_atomic(args.json, json.dumps([asdict(result) for result in results], indent=1))
    print(format_table(results))
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""Running an episode: in this process on one executor, or one process per node.

Also the episode and bag recorders, respawn of dead node processes, stall and crash detection.
"""

from contextlib import contextmanager
import signal
import subprocess
import sys
import threading
import time


from dlgp_cbf_ros.launcher.parameters import command_types_stamped, ros_arguments
from dlgp_cbf_ros.launcher.stack import chain_edges, node_factories, stack_nodes

CHAIN_SETTLE_S = 0.5
# The bag recorder takes the waiting messages this often [s] and, after the episode, until
# none came for BAG_QUIET_S [s].
BAG_POLL_S = 0.005
BAG_QUIET_S = 0.2


# --ros-executor: the executor spinning the nodes of this process. ``events`` is rclpy's
# EventsExecutor (rclpy.experimental): it reacts to each ready entity instead of rebuilding a
# wait set of every subscription, timer, service and QoS event handler of every node per
# callback (the stock executor's wait-set upkeep was about a third of the episode's CPU time in
# one process; docs/design.md, Episode speed); same callbacks, same lockstep results.
# ``single``: the stock SingleThreadedExecutor.
ROS_EXECUTORS = ('events', 'single')


class LaunchError(Exception):
    """The stack could not run to the end of the episode (crash, stall)."""


def make_executor(kind, context):
    """Return a new executor of ``kind`` (one of :data:`ROS_EXECUTORS`) on ``context``."""
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    if kind == 'single':
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor(context=context)
    raise ValueError(f'unknown ROS executor {kind!r}, expected one of {ROS_EXECUTORS}')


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
    from dlgp_cbf_ros.recorder import BagRecorder
    node = BagRecorder(bag, context=context)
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


def node_command(name, files):
    """Command line that runs node ``name`` as a process of its own with ``files`` loaded."""
    return [sys.executable, '-m', f'dlgp_cbf_ros.nodes.{name}'] + ros_arguments(files)


def stop_processes(children, timeout=10.0):
    """Interrupt every live child process (SIGINT), then wait for it; kill it after ``timeout``.

    ``children`` holds ``(name, subprocess.Popen)`` pairs; ``timeout`` [s] per process.
    """
    for _, process in children:
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
    for _, process in children:
        try:
            process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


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
            with make_executor(args.ros_executor, context) as executor:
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
        with bag_recording(context, bag), make_executor(args.ros_executor,
                                                        context) as executor:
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
        stop_processes(children)
        if recorder is not None:
            recorder.destroy_node()
        context.try_shutdown()

"""Lifecycle base of the stack's nodes (:class:`ManagedNode`) and how a node is run.

:class:`ManagedNode` is the lifecycle node the perception, barrier and controller nodes are built
on, with :data:`MANAGED_PARAMETERS` (declared by every one of them). :func:`run_node` is the
``main`` of every node executable (with ``--help``); :func:`spin_until` spins an executor until a
condition holds (tools and tests).
"""

import sys
import time
import traceback

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

from dlgp_cbf_ros.nodes.input_checks import (CLOCK_RESET, DropCounter, InputRejected,
                                             stamp_seconds, StampOrder)
from dlgp_cbf_ros.nodes.parameters import (declare_specs, format_parameter_table, ParamSpec,
                                           read_parameters)

# Declared by every ManagedNode besides its own table; listed by --help after that table.
MANAGED_PARAMETERS = (
    ParamSpec('autostart', True, 'configure and activate at start (false: stay unconfigured '
              'until a lifecycle transition is requested, e.g. by a lifecycle manager)'),
)


class ManagedNode(LifecycleNode):
    """Lifecycle node of this stack, in the manner of Nav2's servers.

    The parameters are declared at construction and read at every configure, so a configure
    that failed on a bad value can be retried after ``ros2 param set``. The ROS interfaces
    live from configure to cleanup: publishers are lifecycle publishers (silent unless
    active), subscription callbacks run only while active (other messages are dropped) and
    timers tick only while active (restarted from zero at every activation).

    A subclass passes its name and parameter table to ``__init__`` and implements
    ``build(params)`` (core objects and interfaces, made with the ``create_managed_*``
    methods; raises ValueError on inconsistent parameters), ``reset_inputs()`` (called at
    every activation: forget what arrived before) and ``restart_timeline()`` (called when the
    stamps of an input jumped back: a new episode). It may override ``stop_outputs()``, called
    while the publishers are still enabled when the node leaves the active state, and
    ``report_drop(topic, rejected)``, called after every counted drop.

    Subscription callbacks may raise :class:`InputRejected`: the message is dropped and counted
    under its reason. Anything else a callback or a timer raises is logged with its traceback
    and counted as ``unexpected_exception``, the last line behind the validation; it never
    reaches the executor. Messages arriving while inactive are counted as ``inactive``.

    With ``autostart`` (default) the constructor configures and activates the node and
    raises the error of a failed configure, as an unmanaged node would.

    Attributes
    ----------
    params : Params
        Parameter values read by the last configure.
    is_active : bool
        Whether the node is in the active state.
    configure_failure : Exception or None
        Why the last configure failed (None after a successful one).
    drops : DropCounter
        Dropped messages by topic and reason, and clock resets, since the last configure.
    """

    def __init__(self, node_name, specs, **node_kwargs):
        super().__init__(node_name, **node_kwargs)
        self.specs = tuple(specs)
        self.params = None
        self.is_active = False
        self.configure_failure = None
        self.drops = DropCounter()
        self.stamp_order = StampOrder()
        self._managed_publishers = []
        self._managed_subscriptions = []
        self._managed_timers = []
        declare_specs(self, self.specs + MANAGED_PARAMETERS)
        if read_parameters(self, MANAGED_PARAMETERS).autostart:
            if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                raise self.configure_failure
            if self.trigger_activate() != TransitionCallbackReturn.SUCCESS:
                raise RuntimeError(f'{node_name}: activation failed')

    # --- interfaces between configure and cleanup ------------------------------------------

    def create_managed_publisher(self, msg_type, topic, qos):
        """Create a lifecycle publisher (publishes only while active), destroyed at cleanup."""
        publisher = self.create_lifecycle_publisher(msg_type, topic, qos)
        self._managed_publishers.append(publisher)
        return publisher

    @staticmethod
    def publish_if_matched(publisher, build):
        """Build a message with ``build()`` and publish it, only while a subscription matches.

        For outputs that no stage of the stack needs (diagnostics, the grids for viewers and
        the planner): building and sending them cost about as much as the barrier and the QP
        of a step. A subscriber that joins gets the next one (one scan later).
        """
        if publisher.get_subscription_count() > 0:
            publisher.publish(build())

    def create_managed_subscription(self, msg_type, topic, callback, qos):
        """Create a subscription whose ``callback`` runs only while active (class docstring)."""
        def while_active(msg):
            if not self.is_active:
                self.drops.count(topic, 'inactive')
                return
            try:
                callback(msg)
            except InputRejected as rejected:
                self.drop(topic, rejected)
            except Exception as error:  # last line behind the validation: logged and counted
                self._unexpected(topic, error)
        subscription = self.create_subscription(msg_type, topic, while_active, qos)
        self._managed_subscriptions.append(subscription)
        return subscription

    def create_managed_timer(self, period, callback, clock=None):
        """Create a timer [s] that ticks only while active, one ``period`` after activation."""
        def guarded():
            try:
                callback()
            except Exception as error:  # as in create_managed_subscription
                self._unexpected(f'timer {callback.__name__}', error)
        timer = self.create_timer(period, guarded, clock=clock, autostart=False)
        self._managed_timers.append(timer)
        return timer

    def _unexpected(self, source, error):
        self.drops.count(source, 'unexpected_exception')
        self.get_logger().error(f'{source}: unexpected {error!r} (counted as '
                                f'unexpected_exception)\n{traceback.format_exc()}',
                                throttle_duration_sec=5.0)

    # --- dropped inputs and the order of their stamps ----------------------------------------

    def drop(self, topic, rejected):
        """Count the message of ``topic`` that failed with ``rejected``, then report it."""
        self.drops.count(topic, rejected.reason)
        self.report_drop(topic, rejected)

    def accept_stamp(self, topic, stamp, allow_repeat=True):
        """Check the stamp of a message of ``topic`` against the earlier ones; return it [s].

        A stamp more than :data:`~dlgp_cbf_ros.nodes.input_checks.CLOCK_RESET_JUMP` before the
        newest one of the topic means the clock was reset (a new episode): the stamps of every
        topic are forgotten and ``restart_timeline()`` is called, then the message is accepted.
        ``allow_repeat``: as :meth:`StampOrder.check`.

        Raises
        ------
        InputRejected
            ``bad_stamp`` for an invalid time, ``out_of_order`` for a stamp before the newest
            one of the topic (and not a reset).
        """
        seconds = stamp_seconds(stamp)
        if self.stamp_order.check(topic, seconds, allow_repeat) == CLOCK_RESET:
            self.drops.clock_resets += 1
            self.get_logger().warning(f'{topic} stamp jumped back to {seconds:.3f} s: clock '
                                      'reset (new episode), inputs and state restarted')
            self.restart_timeline()
        return seconds

    def destroy_node(self):
        """Destroy the node, its lifecycle state machine included.

        rclpy's ``LifecycleNode`` leaves its state machine, which holds the node's handle, to the
        garbage collector: until a collection the node stays alive in the ROS graph, and its DDS
        participant with it (measured: a destroyed barrier node was still listed by a peer 1 s
        later, and gone after ``gc.collect()``). A second participant in the process is what
        the Fast DDS teardown deadlock of docs/robustness.md needs.
        """
        super().destroy_node()
        self._state_machine.destroy_when_not_in_use()

    def _destroy_interfaces(self):
        self.is_active = False
        for publisher in self._managed_publishers:
            self.destroy_lifecycle_publisher(publisher)
        for subscription in self._managed_subscriptions:
            self.destroy_subscription(subscription)
        for timer in self._managed_timers:
            self.destroy_timer(timer)
        self._managed_publishers, self._managed_subscriptions, self._managed_timers = [], [], []

    def _leave_active(self):
        self.stop_outputs()
        self.is_active = False
        for timer in self._managed_timers:
            timer.cancel()

    # --- hooks of the subclass -------------------------------------------------------------

    def build(self, params):
        """Build the core objects and the interfaces from ``params`` (subclass)."""
        raise NotImplementedError

    def reset_inputs(self):
        """Forget every input received before this activation (subclass)."""
        raise NotImplementedError

    def restart_timeline(self):
        """Start over after the clock was reset, as for a new episode (subclass)."""
        raise NotImplementedError

    def report_drop(self, topic, rejected):
        """Report a counted drop (default: a throttled warning in the log)."""
        self.get_logger().warning(f'dropped {topic} ({rejected.reason}): {rejected}',
                                  throttle_duration_sec=5.0)

    def stop_outputs(self):
        """Leave the outputs in a safe state before the publishers are disabled (optional)."""

    # --- transitions -----------------------------------------------------------------------

    def on_configure(self, state):
        """Read the parameters and build; FAILURE (and nothing built) on a bad parameter."""
        try:
            self.params = read_parameters(self, self.specs)
            self.drops = DropCounter()
            self.build(self.params)
        except Exception as error:  # reported as the transition's result, not raised
            self.configure_failure = error
            self._destroy_interfaces()
            if isinstance(error, ValueError):
                self.get_logger().error(f'configure failed: {error}')
                return TransitionCallbackReturn.FAILURE
            self.get_logger().error(f'configure failed: {error!r}\n{traceback.format_exc()}')
            return TransitionCallbackReturn.ERROR
        self.configure_failure = None
        return super().on_configure(state)

    def on_activate(self, state):
        """Forget earlier inputs, start the timers, process inputs and enable the publishers."""
        self.stamp_order.forget()
        self.reset_inputs()
        for timer in self._managed_timers:
            timer.reset()
        self.is_active = True
        return super().on_activate(state)

    def on_deactivate(self, state):
        """Stop the outputs, the timers and input processing; disable the publishers."""
        self._leave_active()
        return super().on_deactivate(state)

    def on_cleanup(self, state):
        """Destroy the publishers, subscriptions and timers made by configure."""
        self._destroy_interfaces()
        return super().on_cleanup(state)

    def on_shutdown(self, state):
        """From any state: stop the outputs if active, then destroy the interfaces."""
        if state.label == 'active':
            self._leave_active()
        self._destroy_interfaces()
        return super().on_shutdown(state)

    def on_error(self, state):
        """Destroy the interfaces after a transition raised, and return to unconfigured."""
        self._destroy_interfaces()
        return super().on_error(state)


def run_node(node_factory, specs, description, args=None):
    """Run one node until shutdown, in the ros2/examples idiom.

    ``--help`` / ``-h`` (outside ``--ros-args``) prints the description and the parameter table
    and exits 0 without touching rclpy, so ``ros2 run dlgp_cbf_ros <exe> --help`` is cheap.

    Parameters
    ----------
    node_factory : callable
        Called with no arguments after ``rclpy.init``; returns the node.
    specs : sequence of ParamSpec
        The node's parameter table, for ``--help``.
    description : str
        One paragraph printed by ``--help``.
    args : list of str, optional
        Command line; defaults to ``sys.argv``.
    """
    argv = list(sys.argv if args is None else args)
    user_args = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    if '--help' in user_args or '-h' in user_args:
        print(description)
        print()
        print('Parameters (set with --ros-args -p name:=value or --params-file):')
        print(format_parameter_table(specs))
        return 0
    rclpy.init(args=argv)
    node = None
    try:
        node = node_factory()
        with SingleThreadedExecutor() as executor:
            executor.add_node(node)
            executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def spin_until(executor, condition, timeout=5.0, step=0.01):
    """Spin ``executor`` until ``condition()`` is true; return whether it became true in time.

    Parameters
    ----------
    executor : rclpy.executors.Executor
        Executor holding every node taking part.
    condition : callable
        Polled between callbacks.
    timeout : float
        Wall-clock limit [s].
    step : float
        Upper bound of one ``spin_once`` wait [s].
    """
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=step)
    return True

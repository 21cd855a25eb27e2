"""Lifecycle of the perception, barrier and controller nodes, in-process.

Transitions through the lifecycle services (as ``ros2 lifecycle set`` and Nav2's lifecycle
manager use them) and through the nodes' trigger methods; the controller's zero command on
leaving the active state; a watchdog that starts anew at activation; ``autostart``; a configure
that fails on bad parameters.
"""

from geometry_msgs.msg import Twist
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from sensor_msgs.msg import LaserScan, PointCloud2
from std_msgs.msg import Header

from dlgp_cbf_ros.nodes.barrier_node import BarrierNode
from dlgp_cbf_ros.nodes.clouds import make_cloud
from dlgp_cbf_ros.nodes.messages import sec_to_stamp
from dlgp_cbf_ros.nodes.qos import RELIABLE_QOS, STAGE_QOS
from dlgp_cbf_ros.nodes.controller_node import ControllerNode
from dlgp_cbf_ros.nodes.perception_node import PerceptionNode
from perception_scenes import (ANGLE_INCREMENT, ANGLE_MIN, BEAMS, Circle, RANGE_MAX, RANGE_MIN,
                               render)
from test_barrier_node import cells_msg, odom_msg
from test_control_node import Harness, PERIOD, TIMEOUT

# Node name -> (class, parameters besides autostart, output topic and type).
NODES = {
    'perception_node': (PerceptionNode, {}, 'obstacle_cells', PointCloud2),
    'barrier_node': (BarrierNode, {}, 'barrier/constraint', PointCloud2),
    'controller_node': (ControllerNode, {'goal': [5.0, 0.0]}, 'cmd_vel', Twist),
}
POSE = (0.2, -0.1, 0.3)


class LifecycleClient:
    """The lifecycle services of one node, called from a peer node on the same executor."""

    def __init__(self, make_node, executor, spin, node_name):
        self.executor, self.spin = executor, spin
        peer = make_node(f'{node_name}_lifecycle_client')
        self.change_state = peer.create_client(ChangeState, f'/{node_name}/change_state')
        self.get_state = peer.create_client(GetState, f'/{node_name}/get_state')
        assert spin(executor, lambda: self.change_state.service_is_ready()
                    and self.get_state.service_is_ready())

    def _call(self, client, request):
        future = client.call_async(request)
        assert self.spin(self.executor, future.done)
        return future.result()

    def transition(self, label):
        """Request the transition ``label`` (configure, activate, ...); return its success."""
        request = ChangeState.Request(transition=Transition(label=label))
        return self._call(self.change_state, request).success

    def state(self):
        """Label of the node's current state."""
        return self._call(self.get_state, GetState.Request()).current_state.label


# Node name -> the topics it subscribes to, their types and the QoS of their test publishers.
INPUTS = {
    'perception_node': (('odom', Odometry, 10), ('scan', LaserScan, 10)),
    'barrier_node': (('odom', Odometry, 10), ('obstacle_cells', PointCloud2, STAGE_QOS)),
    'controller_node': (('odom', Odometry, 10), ('barrier/constraint', PointCloud2, STAGE_QOS)),
}


class Inputs:
    """Test peer publishing one node's inputs and recording its output."""

    def __init__(self, make_node, name):
        self.name = name
        _, _, topic, msg_type = NODES[name]
        self.peer = make_node(f'{name}_inputs')
        self.publishers = {input_topic: self.peer.create_publisher(input_type, input_topic, qos)
                           for input_topic, input_type, qos in INPUTS[name]}
        self.outputs = []
        self.peer.create_subscription(msg_type, topic, self.outputs.append, RELIABLE_QOS)
        self.rng = np.random.default_rng(0)

    def matched(self):
        """Whether the node under test subscribes to every input (it is configured)."""
        return all(p.get_subscription_count() > 0 for p in self.publishers.values())

    def publish(self, seconds, topics=None):
        """Publish the inputs on ``topics`` (default all) stamped ``seconds``."""
        header = Header(stamp=sec_to_stamp(seconds), frame_id='odom')
        messages = {'odom': lambda: odom_msg(seconds, POSE),
                    'obstacle_cells': lambda: cells_msg(seconds),
                    'barrier/constraint': lambda: make_cloud(header, {}),
                    'scan': lambda: self.scan(seconds)}
        for topic, publisher in self.publishers.items():
            if topics is None or topic in topics:
                publisher.publish(messages[topic]())

    def scan(self, seconds):
        """LaserScan of one circle in front of the robot at POSE."""
        msg = LaserScan(header=Header(stamp=sec_to_stamp(seconds), frame_id='base_scan'))
        msg.angle_min, msg.angle_increment = ANGLE_MIN, ANGLE_INCREMENT
        msg.angle_max = ANGLE_MIN + ANGLE_INCREMENT * (BEAMS - 1)
        msg.range_min, msg.range_max = RANGE_MIN, RANGE_MAX
        msg.ranges = render([Circle((2.0, 0.0), 0.3)], POSE, seconds, self.rng).tolist()
        return msg


def make_managed(name, ros_context, executor, **parameters):
    """Create node ``name`` with its test parameters and ``parameters`` on the executor."""
    node_class, defaults, _, _ = NODES[name]
    node = node_class(context=ros_context, parameter_overrides=[
        Parameter(key, value=value) for key, value in {**defaults, **parameters}.items()])
    executor.add_node(node)
    return node


def output_publishers(node, name):
    """Number of publishers ``node`` sees on the output topic of node ``name``."""
    return node.count_publishers(NODES[name][2])


@pytest.mark.parametrize('name', list(NODES))
def test_services_drive_the_node_through_its_states_and_cleanup_removes_its_publishers(
        name, ros_context, executor, make_node, spin):
    node = make_managed(name, ros_context, executor, autostart=False)
    client = LifecycleClient(make_node, executor, spin, name)
    inputs = Inputs(make_node, name)
    assert client.state() == 'unconfigured'
    assert client.transition('configure')
    assert client.state() == 'inactive'
    assert spin(executor, lambda: output_publishers(inputs.peer, name) == 1)
    for label, state in (('activate', 'active'), ('deactivate', 'inactive'),
                         ('cleanup', 'unconfigured')):
        assert client.transition(label), label
        assert client.state() == state
    assert spin(executor, lambda: output_publishers(inputs.peer, name) == 0)
    # A cleaned-up node configures again from scratch and works.
    assert client.transition('configure') and client.transition('activate')
    assert spin(executor, inputs.matched)
    inputs.publish(100.0)
    assert spin(executor, lambda: len(inputs.outputs) > 0)
    assert node.is_active


@pytest.mark.parametrize('name', list(NODES))
def test_without_autostart_the_node_stays_unconfigured_and_publishes_nothing_until_activated(
        name, ros_context, executor, make_node, spin):
    node = make_managed(name, ros_context, executor, autostart=False)
    client = LifecycleClient(make_node, executor, spin, name)
    inputs = Inputs(make_node, name)
    for step in range(5):
        inputs.publish(100.0 + 0.1 * step)
        spin(executor, lambda: False, timeout=0.1)
    assert client.state() == 'unconfigured'
    assert inputs.outputs == []
    assert output_publishers(inputs.peer, name) == 0
    # The same inputs give outputs once the node is configured and activated by its triggers.
    assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
    assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
    assert spin(executor, inputs.matched)
    inputs.publish(101.0)
    assert spin(executor, lambda: len(inputs.outputs) > 0)


@pytest.mark.parametrize('name, first, second', [
    ('barrier_node', 'odom', 'obstacle_cells'), ('perception_node', 'scan', 'odom')])
def test_activation_forgets_an_input_that_waited_for_its_partner_before(
        name, first, second, ros_context, executor, make_node, spin):
    node = make_managed(name, ros_context, executor)
    client = LifecycleClient(make_node, executor, spin, name)
    inputs = Inputs(make_node, name)
    assert spin(executor, inputs.matched)
    inputs.publish(100.0, topics=[first])
    spin(executor, lambda: False, timeout=0.1)
    assert client.transition('deactivate') and client.transition('activate')
    # Its partner comes after the activation: 100.0 gives nothing, 100.1 its output.
    inputs.publish(100.0, topics=[second])
    inputs.publish(100.1)
    assert spin(executor, lambda: len(inputs.outputs) > 0)
    spin(executor, lambda: False, timeout=0.3)
    assert [msg.header.stamp for msg in inputs.outputs] == [sec_to_stamp(100.1)]
    assert node.is_active


@pytest.fixture
def controller(executor, make_node, ros_context, spin):
    """Build an active controller (autostart) on sim time at 100 s, with its test peer."""
    def build(**overrides):
        harness = Harness(executor, make_node, ros_context, **overrides)
        harness.wait_for_connections(spin)
        harness.set_time(100.0, spin)
        return harness
    return build


def advance(harness, spin, until, step=PERIOD / 2):
    """Advance sim time in steps to ``until`` [s], serving callbacks at each step."""
    while harness.time < until - 1e-9:
        harness.set_time(min(harness.time + step, until), spin)
        spin(harness.executor, lambda: False, timeout=0.02)


def speeds(commands):
    return [(c.twist.linear.x, c.twist.angular.z) for c in commands]


def test_inactive_controller_publishes_one_zero_command_then_nothing_while_inputs_arrive(
        controller, spin):
    harness = controller(goal=[5.0, 0.0])
    harness.publish_pair(100.0, [0.0, 0.0, 0.0])
    harness.wait_commands(spin, 1)
    assert harness.commands[0].twist.linear.x > 0.0
    assert harness.node.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
    harness.wait_commands(spin, 2)
    assert harness.last_status()['reason'] == 'inactive (lifecycle)'
    for k in range(1, 11):
        harness.publish_pair(100.0 + 0.1 * k, [0.01 * k, 0.0, 0.0])
        advance(harness, spin, 100.0 + 0.1 * k)
    # Past every timeout: an active watchdog would have stopped the robot by now.
    assert harness.time - 100.0 > TIMEOUT + 2 * PERIOD
    assert speeds(harness.commands)[1:] == [(0.0, 0.0)]
    assert len(harness.statuses) == 2


def test_shutdown_of_an_active_controller_publishes_a_zero_command(controller, spin):
    harness = controller(goal=[5.0, 0.0])
    harness.publish_pair(100.0, [0.0, 0.0, 0.0])
    harness.wait_commands(spin, 1)
    assert harness.node.trigger_shutdown() == TransitionCallbackReturn.SUCCESS
    harness.wait_commands(spin, 2)
    assert speeds(harness.commands)[1:] == [(0.0, 0.0)]
    assert not harness.node.is_active


def test_reactivated_watchdog_counts_from_the_activation_not_from_earlier_inputs(
        controller, spin):
    harness = controller(goal=[5.0, 0.0])
    harness.publish_pair(100.0, [0.0, 0.0, 0.0])
    harness.wait_commands(spin, 1)
    harness.node.trigger_deactivate()
    harness.wait_commands(spin, 2)
    harness.set_time(100.05, spin)
    assert harness.node.trigger_activate() == TransitionCallbackReturn.SUCCESS
    # No input since the activation and no command yet: the watchdog has nothing to stop.
    advance(harness, spin, 100.05 + 3 * TIMEOUT)
    assert len(harness.commands) == 2
    # Inputs after the activation drive the robot; once they go stale the watchdog stops it.
    restart = harness.time
    harness.publish_pair(restart, [0.0, 0.0, 0.0])
    harness.wait_commands(spin, 3)
    assert harness.commands[2].twist.linear.x > 0.0
    advance(harness, spin, restart + TIMEOUT + 2 * PERIOD)
    assert harness.commands[-1].twist.linear.x == 0.0
    assert 'stale' in harness.last_status()['reason']


def test_reactivated_controller_does_not_take_a_command_received_before_as_fresh(
        controller, spin):
    harness = controller(mode='filter')
    msg = Twist()
    msg.linear.x, msg.angular.z = 0.2, 0.3
    harness.cmd_in.publish(msg)
    spin(harness.executor, lambda: 'cmd_vel_in' in harness.node.received)
    harness.publish_pair(100.0, [1.0, 2.0, 0.5])
    harness.wait_commands(spin, 1)
    assert harness.commands[0].twist.linear.x == pytest.approx(0.2, abs=1e-12)
    harness.node.trigger_deactivate()
    harness.node.trigger_activate()
    # Within cmd_in_timeout of the teleop command, but it came before the activation.
    harness.publish_pair(100.1, [1.0, 2.0, 0.5])
    harness.wait_commands(spin, 3)
    assert speeds(harness.commands)[1:] == [(0.0, 0.0), (0.0, 0.0)]
    assert harness.last_status()['reason'] == 'no cmd_vel_in received'


@pytest.mark.parametrize('name, parameters, reason, fix', [
    ('controller_node', {'method': 'mpc_dcbf', 'mode': 'filter'}, 'filter mode needs a CBF',
     ('mode', 'goal')),
    ('controller_node', {'mode': 'filter', 'sync_mode': 'latest', 'cmd_in_sync': 'answer'},
     'cmd_in_sync answer needs sync_mode exact', ('mode', 'goal')),
    ('controller_node', {'retreat_weight': 200.0}, 'retreat_weight must be',
     ('retreat_weight', 10.0)),
    ('barrier_node', {'barrier': 'no_such_barrier'}, "barrier='no_such_barrier'",
     ('barrier', 'dlgp_cbf')),
    ('barrier_node', {'barrier': 'dlgp_cbf_plus', 'plus_max_rows': 20, 'body_rows': True},
     'plus_max_rows must be <= 16', ('plus_max_rows', 4)),
    ('barrier_node', {'barrier': 'gp_cbf', 'body_rows': True},
     'body_rows and stop_rows need barrier dlgp_cbf_plus', ('body_rows', False)),
    ('barrier_node', {'barrier': 'dlgp_cbf', 'stop_rows': True},
     'body_rows and stop_rows need barrier dlgp_cbf_plus', ('stop_rows', False)),
    ('barrier_node', {'barrier': 'dlgp_cbf_plus', 'plus_max_rows': 12, 'body_rows': True,
                      'stop_rows': True}, 'plus_max_rows must be <= 10', ('plus_max_rows', 4)),
    ('barrier_node', {'barrier': 'dlgp_cbf_plus', 'plus_max_rows': 6, 'body_rows': True,
                      'stop_rows': True, 'approach_horizon': 1.0},
     'doubled by approach_horizon', ('plus_max_rows', 5)),
])
def test_configure_with_bad_parameters_fails_and_succeeds_once_they_are_fixed(
        name, parameters, reason, fix, ros_context, executor, make_node, spin):
    node = make_managed(name, ros_context, executor, autostart=False, **parameters)
    client = LifecycleClient(make_node, executor, spin, name)
    assert not client.transition('configure')
    assert client.state() == 'unconfigured'
    assert reason in str(node.configure_failure)
    assert output_publishers(node, name) == 0
    assert node.set_parameters([Parameter(fix[0], value=fix[1])])[0].successful
    assert client.transition('configure')
    assert client.state() == 'inactive'
    assert node.configure_failure is None


def test_autostart_with_bad_parameters_raises_at_construction(ros_context, executor):
    with pytest.raises(ValueError, match='no_such_barrier'):
        make_managed('barrier_node', ros_context, executor, barrier='no_such_barrier')


@pytest.mark.parametrize('node_type', [PerceptionNode, BarrierNode, ControllerNode])
def test_a_destroyed_node_leaves_the_ros_graph_without_waiting_for_the_garbage_collector(
        ros_context, make_node, node_type):
    # With the collector off, what rclpy leaves to it (the lifecycle state machine, which holds
    # the node's handle) would keep the node, and its DDS participant, alive.
    # The peer's graph is updated by discovery, a moment after the destruction (CI once saw
    # the name still listed at once), so it is polled for up to 5 s with the collector off.
    import gc
    import time
    peer = make_node('graph_peer')
    node = node_type(context=ros_context)
    name = node.get_name()
    gc.disable()
    try:
        assert name in peer.get_node_names()
        node.destroy_node()
        deadline = time.monotonic() + 5.0
        while name in peer.get_node_names() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert name not in peer.get_node_names()
    finally:
        gc.enable()

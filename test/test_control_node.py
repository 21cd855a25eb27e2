"""Controller node in-process: exact pairing, watchdog, filter mode, rejected inputs."""

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header

from dlgp_cbf_ros.control.leading_point import leading_point
from dlgp_cbf_ros.nodes.common import (make_cloud, read_status, RELIABLE_QOS, sec_to_stamp,
                                       STAGE_QOS, stamp_key)
from dlgp_cbf_ros.nodes.controller_node import ControllerNode

L = 0.1
PERIOD = 0.05
TIMEOUT = 0.3


class Harness:
    """Test-side publishers and recorders around one ControllerNode on sim time."""

    def __init__(self, executor, make_node, ros_context, **overrides):
        params = {'use_sim_time': True, 'leading_point_distance': L, 'control_period': PERIOD,
                  'odom_timeout': TIMEOUT, 'constraint_timeout': TIMEOUT,
                  'cmd_in_timeout': TIMEOUT, 'stamped_cmd': True, 'max_linear_speed': 0.5,
                  'min_linear_speed': -0.1, 'max_angular_speed': 2.0}
        params.update(overrides)
        self.node = ControllerNode(context=ros_context, parameter_overrides=[
            Parameter(name, value=value) for name, value in params.items()])
        executor.add_node(self.node)
        self.executor = executor
        self.io = make_node('controller_test_io')
        self.clock = self.io.create_publisher(Clock, 'clock', 10)
        self.odom = self.io.create_publisher(Odometry, 'odom', 10)
        self.constraint = self.io.create_publisher(PointCloud2, 'barrier/constraint',
                                                   STAGE_QOS)
        self.cmd_in = self.io.create_publisher(Twist, 'cmd_vel_in', RELIABLE_QOS)
        self.commands, self.statuses = [], []
        self.io.create_subscription(TwistStamped, 'cmd_vel', self.commands.append, RELIABLE_QOS)
        self.io.create_subscription(DiagnosticStatus, 'controller/status', self.statuses.append,
                                    RELIABLE_QOS)
        self.time = 100.0

    def wait_for_connections(self, spin):
        publishers = [self.odom, self.constraint, self.clock]
        if self.node.params.mode == 'filter':
            publishers.append(self.cmd_in)
        assert spin(self.executor, lambda: all(p.get_subscription_count() > 0
                                               for p in publishers), timeout=5.0)

    def set_time(self, seconds, spin):
        self.time = seconds
        self.clock.publish(Clock(clock=sec_to_stamp(seconds)))
        target = sec_to_stamp(seconds)
        assert spin(self.executor, lambda: self.node.get_clock().now().nanoseconds
                    >= target.sec * 1_000_000_000 + target.nanosec, timeout=5.0)

    def publish_pair(self, stamp, pose, constraint='free', send_odom=True):
        header = Header(stamp=sec_to_stamp(stamp), frame_id='odom')
        if send_odom:
            msg = Odometry(header=header, child_frame_id='base_footprint')
            msg.pose.pose.position.x, msg.pose.pose.position.y = pose[0], pose[1]
            msg.pose.pose.orientation.z = math.sin(pose[2] / 2)
            msg.pose.pose.orientation.w = math.cos(pose[2] / 2)
            self.odom.publish(msg)
        if constraint == 'free':
            columns = {}
        else:
            point = constraint.get('point', leading_point(pose, L))
            columns = {'x': [point[0]], 'y': [point[1]], 'h': [constraint['h']],
                       'grad_x': [constraint['grad'][0]], 'grad_y': [constraint['grad'][1]],
                       'dh_dt': [constraint['dh_dt']]}
            columns = {k: np.asarray(v, dtype=np.float64) for k, v in columns.items()}
        self.constraint.publish(make_cloud(header, columns))

    def wait_commands(self, spin, count):
        assert spin(self.executor, lambda: len(self.commands) >= count
                    and len(self.statuses) >= count, timeout=5.0), (
            f'{len(self.commands)} commands, expected {count}')

    def last_status(self):
        return read_status(self.statuses[-1])


@pytest.fixture
def harness_factory(executor, make_node, ros_context, spin):
    def factory(**overrides):
        harness = Harness(executor, make_node, ros_context, **overrides)
        harness.wait_for_connections(spin)
        harness.set_time(100.0, spin)
        return harness
    return factory


def test_exact_sync_publishes_one_command_per_matched_stamp(harness_factory, spin):
    harness = harness_factory(goal=[5.0, 0.0])
    harness.publish_pair(100.0, [0.0, 0.0, 0.0])
    harness.publish_pair(100.1, [0.01, 0.0, 0.0])
    # A constraint without odometry of its stamp must not produce a command.
    harness.publish_pair(100.2, [0.02, 0.0, 0.0], send_odom=False)
    harness.wait_commands(spin, 2)
    spin(harness.executor, lambda: False, timeout=0.3)
    assert [stamp_key(c.header.stamp) for c in harness.commands] == [
        stamp_key(sec_to_stamp(100.0)), stamp_key(sec_to_stamp(100.1))]
    assert harness.commands[0].twist.linear.x > 0.0
    assert harness.last_status()['status'] == 'solved'


def test_stale_constraint_stops_the_robot_within_two_periods(harness_factory, spin):
    harness = harness_factory(goal=[5.0, 0.0])
    harness.publish_pair(100.0, [0.0, 0.0, 0.0])
    harness.wait_commands(spin, 1)
    assert harness.commands[-1].twist.linear.x > 0.0
    step = PERIOD / 4
    for k in range(1, int((TIMEOUT + 3 * PERIOD) / step)):
        harness.set_time(100.0 + k * step, spin)
        spin(harness.executor, lambda: False, timeout=0.02)
        stops = [c for c in harness.commands[1:] if c.twist.linear.x == 0.0]
        if stops:
            break
    assert stops, 'no stop after the timeout'
    first_stop = min(c.header.stamp.sec + c.header.stamp.nanosec * 1e-9 for c in stops)
    assert TIMEOUT - 1e-6 <= first_stop - 100.0 <= TIMEOUT + 2 * PERIOD + 1e-6
    status = harness.last_status()
    assert status['status'] == 'stopped' and 'stale' in status['reason']


def test_filter_mode_passes_a_safe_command_unchanged(harness_factory, spin):
    harness = harness_factory(mode='filter')
    msg = Twist()
    msg.linear.x, msg.angular.z = 0.2, 0.3
    harness.cmd_in.publish(msg)
    spin(harness.executor, lambda: 'cmd_vel_in' in harness.node.received, timeout=5.0)
    harness.publish_pair(100.0, [1.0, 2.0, 0.5],
                         {'h': 1.0, 'grad': [0.5, 0.1], 'dh_dt': 0.0})
    harness.wait_commands(spin, 1)
    twist = harness.commands[-1].twist
    assert twist.linear.x == pytest.approx(0.2, abs=1e-12)
    assert twist.angular.z == pytest.approx(0.3, abs=1e-12)
    assert float(harness.last_status()['deviation']) == 0.0


def test_filter_mode_modifies_an_unsafe_command(harness_factory, spin):
    harness = harness_factory(mode='filter')
    msg = Twist()
    msg.linear.x = 0.4
    harness.cmd_in.publish(msg)
    spin(harness.executor, lambda: 'cmd_vel_in' in harness.node.received, timeout=5.0)
    # At the barrier boundary, h decreasing ahead: forward motion of the point is forbidden.
    harness.publish_pair(100.0, [0.0, 0.0, 0.0], {'h': 0.0, 'grad': [-1.0, 0.0], 'dh_dt': 0.0})
    harness.wait_commands(spin, 1)
    status = harness.last_status()
    assert harness.commands[-1].twist.linear.x < 1e-6
    assert float(status['deviation']) > 0.3
    assert status['status'] == 'solved'


def test_non_finite_twist_is_rejected_and_the_robot_stops(harness_factory, spin):
    harness = harness_factory(mode='filter')
    msg = Twist()
    msg.linear.x = math.nan
    harness.cmd_in.publish(msg)
    spin(harness.executor, lambda: 'cmd_vel_in' in harness.node.received, timeout=5.0)
    harness.publish_pair(100.0, [0.0, 0.0, 0.0])
    harness.wait_commands(spin, 1)
    status = harness.last_status()
    assert (harness.commands[-1].twist.linear.x, harness.commands[-1].twist.angular.z) == (
        0.0, 0.0)
    assert status['status'] == 'stopped' and 'rejected cmd_vel_in' in status['reason']


def test_constraint_from_another_leading_point_is_rejected(harness_factory, spin):
    harness = harness_factory(goal=[5.0, 0.0])
    pose = [0.0, 0.0, 0.0]
    harness.publish_pair(100.0, pose, {'h': 1.0, 'grad': [1.0, 0.0], 'dh_dt': 0.0,
                                       'point': leading_point(pose, 0.06)})
    harness.wait_commands(spin, 1)
    status = harness.last_status()
    assert harness.commands[-1].twist.linear.x == 0.0
    assert 'leading_point_distance' in status['reason']


def test_mpc_method_pairs_odometry_with_tracked_obstacles_of_the_same_stamp(
        executor, make_node, ros_context, spin):
    node = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('method', value='mpc_dcbf'), Parameter('goal', value=[3.0, 0.0]),
        Parameter('mpc_max_obstacles', value=2), Parameter('stamped_cmd', value=True)])
    executor.add_node(node)
    io = make_node('controller_mpc_io')
    odom = io.create_publisher(Odometry, 'odom', 10)
    tracks = io.create_publisher(PointCloud2, 'tracked_obstacles', STAGE_QOS)
    commands = []
    io.create_subscription(TwistStamped, 'cmd_vel', commands.append, RELIABLE_QOS)
    assert spin(executor, lambda: odom.get_subscription_count() > 0
                and tracks.get_subscription_count() > 0, timeout=5.0)
    stamp = node.get_clock().now().to_msg()
    header = Header(stamp=stamp, frame_id='odom')
    msg = Odometry(header=header)
    msg.pose.pose.orientation.w = 1.0
    odom.publish(msg)
    ellipse = {name: np.array([value], dtype=np.float64) for name, value in zip(
        ('x', 'y', 'a', 'b', 'theta', 'vx', 'vy', 'ax', 'ay'),
        (1.5, 0.05, 0.3, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0))}
    ellipse['id'] = np.array([1], dtype=np.int32)
    tracks.publish(make_cloud(header, ellipse))
    assert spin(executor, lambda: len(commands) == 1, timeout=10.0)
    assert stamp_key(commands[0].header.stamp) == stamp_key(stamp)
    assert 0.1 - 1e-6 <= commands[0].twist.linear.x <= 0.22 + 1e-6

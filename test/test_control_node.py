"""Controller node in-process: exact pairing, watchdog, filter mode, rejected inputs, planner."""

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header

from dlgp_cbf_ros.control.leading_point import leading_point
from dlgp_cbf_ros.nodes.clouds import make_cloud
from dlgp_cbf_ros.nodes.messages import read_status, sec_to_stamp, stamp_key
from dlgp_cbf_ros.nodes.qos import MAP_QOS, RELIABLE_QOS, STAGE_QOS
from dlgp_cbf_ros.control.mpc_dcbf import TRACK_FIELDS
from dlgp_cbf_ros.nodes.controller_node import ControllerNode

L = 0.1
PERIOD = 0.05
TIMEOUT = 0.3
MAP_TOPIC = 'test_map'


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
        self.map = self.io.create_publisher(OccupancyGrid, MAP_TOPIC, MAP_QOS)
        self.tracks = self.io.create_publisher(PointCloud2, 'tracked_obstacles', STAGE_QOS)
        self.commands, self.statuses, self.diagnostics = [], [], []
        self.io.create_subscription(TwistStamped, 'cmd_vel', self.commands.append, RELIABLE_QOS)
        self.io.create_subscription(DiagnosticStatus, 'controller/status', self.statuses.append,
                                    RELIABLE_QOS)
        self.io.create_subscription(DiagnosticArray, 'diagnostics', self.diagnostics.append, 10)
        self.time = 100.0

    def wait_for_connections(self, spin):
        publishers = [self.odom, self.constraint, self.clock]
        if self.node.params.mode == 'filter':
            publishers.append(self.cmd_in)
        if self.node.params.nominal == 'planner':
            publishers.append(self.map)
        if self.node.tracks_for_planner:
            publishers.append(self.tracks)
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
            # One row (a dict) or several (a list of dicts), all at the same point.
            rows = constraint if isinstance(constraint, list) else [constraint]
            point = rows[0].get('point', leading_point(pose, L))
            columns = {'x': [point[0]] * len(rows), 'y': [point[1]] * len(rows),
                       'h': [row['h'] for row in rows],
                       'grad_x': [row['grad'][0] for row in rows],
                       'grad_y': [row['grad'][1] for row in rows],
                       'dh_dt': [row['dh_dt'] for row in rows]}
            columns = {k: np.asarray(v, dtype=np.float64) for k, v in columns.items()}
        self.constraint.publish(make_cloud(header, columns))

    def publish_map(self, stamp, walls, size=12.0, centre=(0.0, 0.0), discs=(), tracks=()):
        """Publish a robot-centred OccupancyGrid (0.1 m) with the cells of ``walls`` and
        ``discs`` ((x, y, r) [m]) at 100, and ``tracks`` (rows of TRACK_FIELDS) of its stamp.
        """
        resolution, cells = 0.1, int(round(size / 0.1))
        values = np.zeros((cells, cells), dtype=np.int8)
        origin = np.asarray(centre) - size / 2
        for start, end in walls:
            for point in np.linspace(start, end, 200):
                col, row = np.floor((point - origin) / resolution).astype(int)
                values[row, col] = 100
        rows, cols = np.mgrid[0:cells, 0:cells]
        for x, y, radius in discs:
            values[np.hypot(origin[0] + (cols + 0.5) * resolution - x,
                            origin[1] + (rows + 0.5) * resolution - y) <= radius] = 100
        header = Header(stamp=sec_to_stamp(stamp), frame_id='odom')
        tracks = np.asarray(tracks, dtype=np.float64).reshape(-1, len(TRACK_FIELDS))
        columns = {name: tracks[:, i].copy() for i, name in enumerate(TRACK_FIELDS)}
        columns['id'] = np.arange(len(tracks), dtype=np.int32)
        self.tracks.publish(make_cloud(header, columns))
        msg = OccupancyGrid(header=header)
        msg.info.resolution = resolution
        msg.info.width = msg.info.height = cells
        msg.info.origin.position.x, msg.info.origin.position.y = origin
        msg.info.origin.orientation.w = 1.0
        msg.data = values.ravel().tolist()
        self.map.publish(msg)

    def send_cmd_in(self, spin, v, w=0.0):
        """Publish cmd_vel_in = (v, w) and spin until the node has received it."""
        msg = Twist()
        msg.linear.x, msg.angular.z = v, w
        self.cmd_in.publish(msg)
        assert spin(self.executor, lambda: 'cmd_vel_in' in self.node.received, timeout=5.0)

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
    harness.send_cmd_in(spin, 0.2, 0.3)
    harness.publish_pair(100.0, [1.0, 2.0, 0.5],
                         {'h': 1.0, 'grad': [0.5, 0.1], 'dh_dt': 0.0})
    harness.wait_commands(spin, 1)
    twist = harness.commands[-1].twist
    assert twist.linear.x == pytest.approx(0.2, abs=1e-12)
    assert twist.angular.z == pytest.approx(0.3, abs=1e-12)
    assert float(harness.last_status()['deviation']) == 0.0


def test_answer_sync_filters_the_command_that_came_after_the_previous_cmd_vel(
        harness_factory, spin):
    harness = harness_factory(mode='filter', cmd_in_sync='answer')
    harness.send_cmd_in(spin, 0.2)
    harness.publish_pair(100.0, [0.0, 0.0, 0.0])
    harness.wait_commands(spin, 1)
    # The next step's sensors come before the driver's answer: the step waits for it.
    harness.publish_pair(100.1, [0.02, 0.0, 0.0])
    spin(harness.executor, lambda: False, timeout=0.15)
    assert len(harness.commands) == 1
    harness.cmd_in.publish(Twist())
    harness.wait_commands(spin, 2)
    assert [c.twist.linear.x for c in harness.commands] == [pytest.approx(0.2, abs=1e-12), 0.0]
    assert stamp_key(harness.commands[-1].header.stamp) == stamp_key(sec_to_stamp(100.1))
    assert harness.last_status()['status'] == 'solved'


def test_newest_sync_filters_the_command_held_without_waiting(harness_factory, spin):
    harness = harness_factory(mode='filter')
    harness.send_cmd_in(spin, 0.2)
    harness.publish_pair(100.0, [0.0, 0.0, 0.0])
    harness.publish_pair(100.1, [0.02, 0.0, 0.0])
    harness.wait_commands(spin, 2)
    assert [c.twist.linear.x for c in harness.commands] == [pytest.approx(0.2, abs=1e-12)] * 2


def test_answer_sync_stops_a_step_whose_command_never_comes(harness_factory, spin):
    harness = harness_factory(mode='filter', cmd_in_sync='answer')
    harness.publish_pair(100.0, [0.0, 0.0, 0.0])
    spin(harness.executor, lambda: False, timeout=0.1)
    assert harness.commands == []
    harness.wait_commands(spin, 1)
    assert harness.commands[-1].twist.linear.x == 0.0
    status = harness.last_status()
    assert status['status'] == 'stopped'
    assert status['reason'].startswith(f'no cmd_vel_in after the previous cmd_vel within '
                                       f'{TIMEOUT} s')


@pytest.mark.parametrize('latency', [0.0, 0.15])
def test_command_latency_certifies_at_the_point_the_commands_in_flight_reach(
        harness_factory, spin, latency):
    harness = harness_factory(mode='filter', command_latency=latency, alpha_gain=1.0)
    harness.send_cmd_in(spin, 0.3)
    ahead = {'h': 0.5, 'grad': [-1.0, 0.0], 'dh_dt': -0.05}
    harness.publish_pair(100.0, [0.0, 0.0, 0.0], ahead)
    harness.wait_commands(spin, 1)
    first_speed = harness.commands[0].twist.linear.x
    assert first_speed > 0.0
    harness.publish_pair(100.1, [0.0, 0.0, 0.0], ahead)
    harness.wait_commands(spin, 2)
    # In flight over [100.1, 100.25]: the first command, from 100.15 on, 0.1 s of it.
    in_flight = 0.1 * first_speed if latency else 0.0
    expected = ahead['h'] - in_flight + ahead['dh_dt'] * latency
    assert float(harness.last_status()['h']) == pytest.approx(expected, abs=1e-9)


def test_filter_mode_modifies_an_unsafe_command(harness_factory, spin):
    harness = harness_factory(mode='filter')
    harness.send_cmd_in(spin, 0.4)
    # At the barrier boundary, h decreasing ahead: forward motion of the point is forbidden.
    harness.publish_pair(100.0, [0.0, 0.0, 0.0], {'h': 0.0, 'grad': [-1.0, 0.0], 'dh_dt': 0.0})
    harness.wait_commands(spin, 1)
    status = harness.last_status()
    assert harness.commands[-1].twist.linear.x < 1e-6
    assert float(status['deviation']) > 0.3
    assert status['status'] == 'solved'


@pytest.mark.parametrize('policy', ['slow_down', 'minimal_deviation'])
def test_filter_policy_slow_down_keeps_the_heading_minimal_deviation_turns(
        harness_factory, spin, policy):
    harness = harness_factory(mode='filter', filter_policy=policy)
    harness.send_cmd_in(spin, 0.2)
    # A wall ahead seen at an angle, 0.25 m beyond the margin.
    harness.publish_pair(100.0, [0.0, 0.0, 0.0], {'h': 0.25, 'grad': [-0.8, 0.6], 'dh_dt': 0.0})
    harness.wait_commands(spin, 1)
    twist = harness.commands[-1].twist
    if policy == 'slow_down':
        assert twist.angular.z == 0.0 and 0.0 < twist.linear.x < 0.2
        assert 'slowed down to' in harness.last_status()['reason']
    else:
        assert abs(twist.angular.z) > 0.5


def test_every_row_of_a_several_row_constraint_binds(harness_factory, spin):
    harness = harness_factory(mode='filter', filter_policy='slow_down', alpha_gain=1.0)
    harness.send_cmd_in(spin, 0.4)
    # Straight ahead the leading point moves at 0.4 m/s along +x. The first row (h = 1 m)
    # admits it; the second, 0.1 m beyond its margin with the obstacle ahead, admits 0.1 m/s.
    far = {'h': 1.0, 'grad': [0.0, 1.0], 'dh_dt': 0.0}
    ahead = {'h': 0.1, 'grad': [-1.0, 0.0], 'dh_dt': 0.0}
    harness.publish_pair(100.0, [0.0, 0.0, 0.0], [far, ahead])
    harness.wait_commands(spin, 1)
    assert harness.commands[-1].twist.linear.x == pytest.approx(0.1, abs=1e-9)
    assert float(harness.last_status()['h']) == 0.1


@pytest.mark.parametrize('braking', [False, True])
def test_braking_distance_slows_a_fast_robot_earlier_and_reports_the_plain_h(
        harness_factory, spin, braking):
    harness = harness_factory(mode='filter', filter_policy='slow_down', alpha_gain=1.0,
                              braking_distance=braking, max_linear_accel=1.0)
    harness.send_cmd_in(spin, 0.5)
    harness.publish_pair(100.0, [0.0, 0.0, 0.0])
    harness.wait_commands(spin, 1)
    assert harness.commands[-1].twist.linear.x == pytest.approx(0.5)
    # Now a wall 0.2 m beyond the margin ahead; braking from 0.5 m/s takes 0.125 m, so the
    # approach is held to alpha (0.2 - 0.125) m/s instead of alpha 0.2 m/s.
    harness.publish_pair(100.05, [0.04, 0.0, 0.0], {'h': 0.2, 'grad': [-1.0, 0.0],
                                                    'dh_dt': 0.0})
    harness.wait_commands(spin, 2)
    status = harness.last_status()
    assert float(status['h']) == 0.2
    expected = 0.075 if braking else 0.2
    assert harness.commands[-1].twist.linear.x == pytest.approx(expected, abs=1e-9)


def test_non_finite_twist_is_rejected_and_the_robot_stops(harness_factory, spin):
    harness = harness_factory(mode='filter')
    harness.send_cmd_in(spin, math.nan)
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


PLANNER = {'nominal': 'planner', 'map_topic': MAP_TOPIC, 'goal': [4.05, 0.05],
           'nominal_speed': 0.3, 'planner_period': 0.2}
WALL = ((2.05, -1.5), (2.05, 1.6))


def test_planner_nominal_steers_around_a_wall_the_go_to_goal_drives_into(
        harness_factory, spin):
    harness = harness_factory(**PLANNER)
    harness.publish_map(100.0, [WALL])
    harness.publish_pair(100.0, [0.05, 0.05, 0.0])
    harness.wait_commands(spin, 1)
    status = harness.last_status()
    assert status['nominal'] == 'planner' and status['planner'].startswith('planned')
    u_nom = np.array([float(status['u_nom_x']), float(status['u_nom_y'])])
    assert np.hypot(*u_nom) == pytest.approx(0.3)
    assert abs(u_nom[1]) > 0.1                  # the go-to-goal would point straight at +x
    assert status['status'] == 'solved' and status['stalled'] == 'False'


def test_exact_sync_step_that_replans_waits_for_the_map_of_its_stamp(harness_factory, spin):
    harness = harness_factory(**PLANNER)
    harness.publish_pair(100.0, [0.05, 0.05, 0.0])
    spin(harness.executor, lambda: False, timeout=0.3)
    assert harness.commands == []
    harness.publish_map(100.0, [WALL])
    harness.wait_commands(spin, 1)
    # 0.1 s later no replan is due: the step does not wait for a map.
    harness.publish_pair(100.1, [0.06, 0.05, 0.0])
    harness.wait_commands(spin, 2)
    assert harness.node.counters['replans'] == 1
    assert [stamp_key(c.header.stamp) for c in harness.commands] == [
        stamp_key(sec_to_stamp(100.0)), stamp_key(sec_to_stamp(100.1))]


def test_no_path_stops_the_robot_and_says_so_on_status_and_diagnostics(harness_factory, spin):
    harness = harness_factory(**dict(PLANNER, goal=[3.05, 0.05]))
    box = [((2.05, -1.0), (2.05, 1.0)), ((2.05, 1.0), (4.05, 1.0)),
           ((4.05, 1.0), (4.05, -1.0)), ((4.05, -1.0), (2.05, -1.0))]
    harness.publish_map(100.0, box)
    harness.publish_pair(100.0, [0.05, 0.05, 0.0])
    harness.wait_commands(spin, 1)
    twist = harness.commands[-1].twist
    assert (twist.linear.x, twist.angular.z) == (0.0, 0.0)
    status = harness.last_status()
    assert status['status'] == 'stopped' and status['reason'].startswith('no path: ')
    assert status['planner'].startswith('no_path')
    assert spin(harness.executor, lambda: any(
        'no path' in s.message for a in harness.diagnostics for s in a.status), timeout=5.0)
    assert harness.node.counters['no_path'] == 1


def test_filter_mode_reports_a_stall_and_leaves_the_command_to_the_filter(
        harness_factory, spin):
    # stall_escape applies behind the go-to-goal only: the filter invents no motion.
    harness = harness_factory(mode='filter', stall_window=1.0, stall_escape=True)
    harness.send_cmd_in(spin, 0.2)
    # Forward motion of the leading point is forbidden: the filter holds the robot.
    blocked = {'h': 0.0, 'grad': [-1.0, 0.0], 'dh_dt': 0.0}
    for k in range(15):
        harness.publish_pair(100.0 + 0.1 * k, [0.0, 0.0, 0.0], blocked)
        harness.wait_commands(spin, k + 1)
    statuses = [read_status(s) for s in harness.statuses]
    assert [s['stalled'] for s in statuses] == ['False'] * 10 + ['True'] * 5
    assert statuses[-1]['reason'].startswith('stalled: ')
    assert statuses[-1]['nominal'] == 'cmd_vel_in'
    # Before and after the stall is reported the command is the filter's stop, no more.
    commands = np.array([(c.twist.linear.x, c.twist.angular.z) for c in harness.commands])
    assert np.max(np.abs(commands)) < 1e-9
    assert harness.node.counters['stalls'] == 1
    assert harness.node.escape is None and harness.node.counters['escapes'] == 0


def test_goal_mode_stall_escape_follows_the_blocking_row_and_counts_the_escape(
        harness_factory, spin):
    harness = harness_factory(goal=[5.0, 0.0], stall_window=1.0, stall_escape=True)
    # The obstacle dead ahead holds the robot: the stall hands the nominal to the escape.
    blocked = {'h': 0.0, 'grad': [-1.0, 0.0], 'dh_dt': 0.0}
    for k in range(15):
        harness.publish_pair(100.0 + 0.1 * k, [0.0, 0.0, 0.0], blocked)
        harness.wait_commands(spin, k + 1)
    statuses = [read_status(s) for s in harness.statuses]
    assert [s['stalled'] for s in statuses[:11]] == ['False'] * 10 + ['True']
    escaping = statuses[11:]
    assert escaping[0]['reason'].startswith('stall: escaping counter-clockwise')
    assert all(s['stalled'] == 'False' and 'escaping' in s['reason'] for s in escaping)
    # The nominal is the row's tangent at the go-to-goal speed, and the QP lets it turn.
    assert float(escaping[-1]['u_nom_x']) == pytest.approx(0.0, abs=1e-9)
    assert float(escaping[-1]['u_nom_y']) < 0.0
    assert harness.commands[-1].twist.angular.z < 0.0
    assert harness.node.counters['escapes'] == 1


@pytest.mark.parametrize('mover_speed', [0.0, 0.1])
@pytest.mark.parametrize('speed', [0.0, 0.5])
def test_planner_plans_around_movers_unless_a_mover_speed_leaves_them_to_the_filter(
        harness_factory, spin, speed, mover_speed):
    harness = harness_factory(**dict(PLANNER, planner_mover_speed=mover_speed))
    obstacle = (1.05, 0.05, 0.3)
    harness.publish_map(100.0, [], discs=[obstacle],
                        tracks=[[*obstacle[:2], 0.3, 0.3, 0.0, 0.0, speed, 0.0, 0.0]])
    harness.publish_pair(100.0, [0.05, 0.05, 0.0])
    harness.wait_commands(spin, 1)
    u_nom_y = float(harness.last_status()['u_nom_y'])
    if speed == 0.0 or mover_speed == 0.0:
        assert abs(u_nom_y) > 0.1                 # around the obstacle in the map
    else:
        assert abs(u_nom_y) < 1e-6                # straight on: the mover is the filter's


def test_a_step_whose_map_never_comes_is_stopped_with_the_reason(harness_factory, spin):
    harness = harness_factory(**dict(PLANNER, map_timeout=0.2))
    harness.publish_pair(100.0, [0.05, 0.05, 0.0])
    harness.wait_commands(spin, 1)
    status = harness.last_status()
    assert harness.commands[-1].twist.linear.x == 0.0
    assert status['status'] == 'stopped'
    assert f'no {MAP_TOPIC} with the stamp' in status['reason']


def test_latest_sync_plans_on_the_newest_map_and_stops_without_one(harness_factory, spin):
    harness = harness_factory(**dict(PLANNER, sync_mode='latest'))
    harness.publish_pair(100.0, [0.05, 0.05, 0.0])
    harness.wait_commands(spin, 1)
    assert harness.last_status()['reason'] == f'no {MAP_TOPIC} received'
    harness.publish_map(99.9, [WALL])
    spin(harness.executor, lambda: 'map' in harness.node.received, timeout=5.0)
    harness.publish_pair(100.1, [0.05, 0.05, 0.0])
    harness.wait_commands(spin, 2)
    assert harness.last_status()['planner'].startswith('planned')


def test_reachable_commands_ramp_up_within_the_acceleration_limits(harness_factory, spin):
    harness = harness_factory(goal=[5.0, 0.0], reachable_commands=True, max_linear_accel=1.0,
                              max_angular_accel=4.0, nominal_speed=0.5)
    for step in range(4):
        harness.publish_pair(100.0 + 0.1 * step, [0.0, 0.0, 0.0])
        harness.wait_commands(spin, step + 1)
    speeds = [command.twist.linear.x for command in harness.commands]
    # First command: one control period (0.05 s) from rest; then 0.1 s between commands.
    assert speeds == pytest.approx([0.05, 0.15, 0.25, 0.35], abs=1e-9)


def test_without_reachable_commands_the_first_command_is_the_nominal_speed(
        harness_factory, spin):
    harness = harness_factory(goal=[5.0, 0.0], nominal_speed=0.5)
    harness.publish_pair(100.0, [0.0, 0.0, 0.0])
    harness.wait_commands(spin, 1)
    assert harness.commands[0].twist.linear.x == pytest.approx(0.5, abs=1e-9)

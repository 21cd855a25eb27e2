"""Hostile messages: every subscription of every node is fuzzed; queues stay capped; a clock
reset (a new episode) restarts the stack.

The fuzz itself is :mod:`dlgp_cbf_ros.bench.fuzz_nodes` (``--count 1000`` for the full run);
here it runs with ``TEST_COUNT`` cases per topic.
"""

import dataclasses
import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan, PointCloud2

from dlgp_cbf_ros.bench import fuzz_nodes
from dlgp_cbf_ros.control import stall
from dlgp_cbf_ros.control.cbf_qp import CBFQP, RobotLimits
from dlgp_cbf_ros.bench.fuzz_nodes import (cell_columns, cloud, constraint_columns, laser_scan,
                                           MAX_LINEAR_SPEED, occupancy_grid, odometry)
from dlgp_cbf_ros.nodes.barrier_node import BarrierNode
from dlgp_cbf_ros.nodes.clouds import make_cloud
from dlgp_cbf_ros.nodes.messages import read_status, sec_to_stamp, stamp_key
from dlgp_cbf_ros.nodes.qos import RELIABLE_QOS, STAGE_QOS
from dlgp_cbf_ros.nodes.controller_node import ControllerNode, PAIR_BUFFER
from dlgp_cbf_ros.nodes.perception_node import PerceptionNode
from dlgp_cbf_ros.perception.pipeline import PerceptionParams, PerceptionPipeline
from dlgp_cbf_ros.perception.tracking import MAX_WINDOW_SAMPLES, TrackerParams
from perception_scenes import (ANGLE_INCREMENT, ANGLE_MIN, beam_angles, BEAMS, Circle,
                               RANGE_MAX, RANGE_MIN, render)

TARGETS = fuzz_nodes.all_targets()
# Messages of the long runs: unique stamps, no partner.
LONG_RUN = 20_000


def callback_of(node, topic):
    """The subscription callback the executor calls for ``topic`` (lifecycle gate included)."""
    (subscription,) = [s for s in node.subscriptions if s.topic_name.lstrip('/') == topic]
    return subscription.callback


@pytest.mark.parametrize('target', TARGETS, ids=[t.name.replace(' ', '') for t in TARGETS])
def test_fuzzed_messages_are_dropped_by_reason_and_commands_stay_within_the_limits(
        ros_context, target):
    results = fuzz_nodes.fuzz_target(target, fuzz_nodes.TEST_COUNT, TARGETS.index(target),
                                     ros_context)
    assert [r.topic for r in results] == [t.topic for t in target.topics]
    for result, fuzz_topic in zip(results, target.topics):
        assert set(result.cases) == set(fuzz_topic.cases), 'every case sent at least once'
        assert result.escaped == 0, result.errors[:3]
        assert result.unexpected == 0, 'caught by the last-line guard, not by validation'
        assert result.missed == [], 'expected drop reasons not counted'
        assert result.caught == result.expected > 0
        assert result.bad_commands == 0
        assert result.lost == 0, result.lost_cases
    if target.checks_commands or target.sim:
        assert sum(r.commands for r in results) > 0, 'commands were checked'


# --- drop counters on diagnostics --------------------------------------------------------------

def diagnostics_values(messages, name):
    """Key/values of the newest status of ``name`` in the received DiagnosticArrays."""
    statuses = [status for msg in messages for status in msg.status if status.name.startswith(
        name)]
    return read_status(statuses[-1]) if statuses else {}


def test_each_node_counts_its_drops_by_reason_on_diagnostics(ros_context, executor, make_node,
                                                             spin):
    perception = PerceptionNode(context=ros_context)
    barrier = BarrierNode(context=ros_context)
    controller = ControllerNode(context=ros_context)
    for node in (perception, barrier, controller):
        executor.add_node(node)
    peer = make_node('drops_peer')
    received = []
    peer.create_subscription(DiagnosticArray, 'diagnostics', received.append, 10)
    scan_pub = peer.create_publisher(LaserScan, 'scan', 10)
    cells_pub = peer.create_publisher(PointCloud2, 'obstacle_cells', STAGE_QOS)
    odom_pub = peer.create_publisher(Odometry, 'odom', 10)
    assert spin(executor, lambda: scan_pub.get_subscription_count() == 1
                and cells_pub.get_subscription_count() == 1
                and odom_pub.get_subscription_count() == 3)
    rng = np.random.default_rng(0)
    scan = laser_scan(sec_to_stamp(1.0), rng)
    scan.angle_increment = 0.0
    scan_pub.publish(scan)
    columns = cell_columns(rng)
    columns['x'][0] = np.nan
    cells_pub.publish(cloud(sec_to_stamp(1.0), columns))
    odom = odometry(sec_to_stamp(1.0))
    odom.pose.pose.orientation.w *= 3.0
    odom_pub.publish(odom)
    expected = {'perception_node': {'dropped:scan:bad_angles': '1',
                                    'dropped:odom:bad_quaternion': '1'},
                'barrier_node': {'dropped:obstacle_cells:non_finite': '1',
                                 'dropped:odom:bad_quaternion': '1'},
                'controller_node': {'dropped:odom:bad_quaternion': '1'}}

    def reported():
        return all(diagnostics_values(received, name).get(key) == value
                   for name, keys in expected.items() for key, value in keys.items())
    # The controller publishes its diagnostics once a second.
    assert spin(executor, reported, timeout=5.0)
    assert diagnostics_values(received, 'perception_node')['dropped'] == '2'
    assert perception.drops.counts[('scan', 'bad_angles')] == 1


# --- memory stays bounded ---------------------------------------------------------------------

def test_barrier_queues_stay_capped_over_a_long_run_without_partners(ros_context):
    node = BarrierNode(context=ros_context)
    on_cells, on_odom = callback_of(node, 'obstacle_cells'), callback_of(node, 'odom')
    columns = cell_columns(np.random.default_rng(0), 5)
    cap = node.params.exact_queue_size
    for k in range(LONG_RUN):
        # Interleaved unique stamps: no cells message has the stamp of an odometry one.
        on_cells(cloud(sec_to_stamp(100.0 + 2e-4 * k), columns))
        on_odom(odometry(sec_to_stamp(100.0 + 2e-4 * k + 1e-4)))
        assert len(node.pending_cells) <= cap and len(node.pending_odom) <= cap
    assert len(node.pending_cells) == len(node.pending_odom) == cap
    assert node.drops.counts[('obstacle_cells', 'no_partner')] == LONG_RUN - cap
    assert node.drops.counts[('odom', 'no_partner')] == LONG_RUN - cap
    node.destroy_node()


def test_controller_queues_stay_capped_over_a_long_run_without_partners(ros_context):
    node = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('goal', value=[5.0, 0.0]), Parameter('nominal', value='planner')])
    on_odom = callback_of(node, 'odom')
    on_constraint = callback_of(node, 'barrier/constraint')
    on_map = callback_of(node, 'obstacle_memory')
    rng = np.random.default_rng(0)
    constraint = constraint_columns(rng)
    for k in range(LONG_RUN):
        on_odom(odometry(sec_to_stamp(100.0 + 2e-4 * k)))
        on_constraint(cloud(sec_to_stamp(100.0 + 2e-4 * k + 1e-4), constraint))
        assert len(node.odometry) <= PAIR_BUFFER and len(node.obstacles) <= PAIR_BUFFER
    assert node.drops.counts[('odom', 'no_partner')] == LONG_RUN - PAIR_BUFFER
    # Pairs whose map never comes wait for it (exact sync), capped.
    for k in range(2 * PAIR_BUFFER + 10):
        stamp = sec_to_stamp(200.0 + 1e-3 * k)
        on_odom(odometry(stamp))
        on_constraint(cloud(stamp, constraint))
        assert len(node.waiting) <= PAIR_BUFFER
    assert len(node.waiting) == PAIR_BUFFER
    # Maps of stamps no step has, capped.
    grid = occupancy_grid(sec_to_stamp(0.0), rng)
    for k in range(LONG_RUN):
        grid.header.stamp = sec_to_stamp(300.0 + 1e-4 * k)
        on_map(grid)
        assert len(node.planning_inputs['map']) <= PAIR_BUFFER
    assert node.drops.counts[('obstacle_memory', 'no_partner')] == LONG_RUN - PAIR_BUFFER
    node.destroy_node()


def test_perception_queues_stay_capped_over_a_long_run_without_partners(ros_context):
    node = PerceptionNode(context=ros_context)
    on_scan, on_odom = callback_of(node, 'scan'), callback_of(node, 'odom')
    scan = laser_scan(sec_to_stamp(0.0), np.random.default_rng(0))
    for k in range(LONG_RUN):
        scan.header.stamp = sec_to_stamp(100.0 + 1e-4 * k)
        on_scan(scan)
        assert len(node.pending) <= node.params.max_pending_scans
    assert node.drops.counts[('scan', 'queue_full')] == LONG_RUN - node.params.max_pending_scans
    # Odometry stamps far closer together than pose_history: the count bound holds.
    for k in range(LONG_RUN):
        on_odom(odometry(sec_to_stamp(1000.0 + 1e-5 * k)))
        assert len(node.poses) <= node.poses.max_poses
    assert len(node.poses) == node.poses.max_poses < LONG_RUN
    node.destroy_node()


def test_tracks_and_their_windows_stay_capped_with_many_obstacles_and_dense_stamps():
    max_tracks = 3
    pipeline = PerceptionPipeline(PerceptionParams(tracker=TrackerParams(max_tracks=max_tracks)))
    circles = [Circle((2.0 * math.cos(a), 2.0 * math.sin(a)), 0.2)
               for a in np.linspace(0.0, 2.0 * math.pi, 5, endpoint=False)]
    # Every fifth beam (0.2 deg -> 1 deg): each circle still gives a round measurement.
    ranges = render(circles, (0.0, 0.0, 0.0), 0.0, np.random.default_rng(0), noise=0.0)[::5]
    for k in range(MAX_WINDOW_SAMPLES + 100):
        result = pipeline.process(ranges, beam_angles()[::5], (0.0, 0.0, 0.0), 1.0 + 1e-6 * k,
                                  RANGE_MIN, RANGE_MAX)
        assert len(pipeline.tracker.tracks) <= max_tracks
    assert any('track limit' in reason for reason in result.status.reasons)
    windows = [len(track.window) for track in pipeline.tracker.tracks]
    assert max(windows) == MAX_WINDOW_SAMPLES


def test_the_stall_window_keeps_at_most_its_sample_cap(monkeypatch):
    monkeypatch.setattr(stall, 'MAX_SAMPLES', 50)
    detector = stall.StallDetector(window=3.0)
    for k in range(500):
        status = detector.update(1e-3 * k, (0.0, 0.0), 0.5)
    assert status.span == pytest.approx(49e-3)


# --- clock reset: a new episode ----------------------------------------------------------------

def circle_scan(stamp, circles, rng):
    msg = LaserScan()
    msg.header.stamp = sec_to_stamp(stamp)
    msg.header.frame_id = 'base_scan'
    msg.angle_min, msg.angle_increment = ANGLE_MIN, ANGLE_INCREMENT
    msg.angle_max = ANGLE_MIN + ANGLE_INCREMENT * (BEAMS - 1)
    msg.range_min, msg.range_max = RANGE_MIN, RANGE_MAX
    msg.ranges = [float(r) for r in render(circles, (0.0, 0.0, 0.0), stamp, rng)]
    return msg


def test_perception_forgets_tracks_memory_and_waiting_scans_after_a_clock_reset(
        ros_context, executor, make_node, spin):
    node = PerceptionNode(context=ros_context)
    executor.add_node(node)
    peer = make_node('perception_reset_peer')
    scan_pub = peer.create_publisher(LaserScan, 'scan', 10)
    odom_pub = peer.create_publisher(Odometry, 'odom', 10)
    cells, tracks = [], []
    peer.create_subscription(PointCloud2, 'obstacle_cells', cells.append, RELIABLE_QOS)
    peer.create_subscription(PointCloud2, 'tracked_obstacles', tracks.append, RELIABLE_QOS)
    assert spin(executor, lambda: scan_pub.get_subscription_count() > 0
                and odom_pub.get_subscription_count() > 0)
    rng = np.random.default_rng(0)
    circle = [Circle((2.0, 0.0), 0.3)]
    for step in range(5):
        t = 30.0 + 0.1 * step
        odom_pub.publish(odometry(sec_to_stamp(t), (0.0, 0.0, 0.0)))
        scan_pub.publish(circle_scan(t, circle, rng))
        assert spin(executor, lambda: len(tracks) == step + 1)
    assert tracks[-1].width == 1 and cells[-1].width > 0
    scan_pub.publish(circle_scan(30.5, circle, rng))      # waits for its pose
    assert spin(executor, lambda: len(node.pending) == 1)
    # New episode: stamps from 0, nothing in view. Memory would keep the circle's cells and a
    # coasting track; the reset forgets them.
    odom_pub.publish(odometry(sec_to_stamp(0.1), (0.0, 0.0, 0.0)))
    scan_pub.publish(circle_scan(0.1, [], rng))
    assert spin(executor, lambda: len(tracks) == 6)
    assert stamp_key(tracks[-1].header.stamp) == stamp_key(sec_to_stamp(0.1))
    assert tracks[-1].width == 0 and cells[-1].width == 0
    assert node.drops.clock_resets == 1
    assert node.drops.counts[('scan', 'clock_reset')] == 1
    assert not node.pending


def test_barrier_forgets_waiting_inputs_after_a_clock_reset(ros_context, executor, make_node,
                                                            spin):
    node = BarrierNode(context=ros_context)
    executor.add_node(node)
    peer = make_node('barrier_reset_peer')
    cells_pub = peer.create_publisher(PointCloud2, 'obstacle_cells', STAGE_QOS)
    odom_pub = peer.create_publisher(Odometry, 'odom', 10)
    constraints = []
    peer.create_subscription(PointCloud2, 'barrier/constraint', constraints.append, STAGE_QOS)
    assert spin(executor, lambda: cells_pub.get_subscription_count() > 0
                and odom_pub.get_subscription_count() > 0)
    columns = cell_columns(np.random.default_rng(0))
    cells_pub.publish(cloud(sec_to_stamp(30.0), columns))
    odom_pub.publish(odometry(sec_to_stamp(30.0)))
    assert spin(executor, lambda: len(constraints) == 1)
    cells_pub.publish(cloud(sec_to_stamp(30.1), columns))     # its odometry never comes
    assert spin(executor, lambda: len(node.pending_cells) == 1)
    odom_pub.publish(odometry(sec_to_stamp(0.1)))
    cells_pub.publish(cloud(sec_to_stamp(0.1), columns))
    assert spin(executor, lambda: len(constraints) == 2)
    assert stamp_key(constraints[-1].header.stamp) == stamp_key(sec_to_stamp(0.1))
    assert not node.pending_cells and not node.pending_odom
    assert node.drops.clock_resets == 1
    assert node.drops.counts[('obstacle_cells', 'clock_reset')] == 1
    # The new episode's odometry of 30.1 s finds no cells from the old one to pair with.
    odom_pub.publish(odometry(sec_to_stamp(30.1)))
    assert spin(executor, lambda: len(node.pending_odom) == 1)
    assert not spin(executor, lambda: len(constraints) > 2, timeout=0.3)


class SimTimeController:
    """A ControllerNode on sim time with publishers of clock, odometry and constraint."""

    PERIOD = 0.05
    TIMEOUT = 0.3

    def __init__(self, ros_context, executor, make_node, spin):
        self.node = ControllerNode(context=ros_context, parameter_overrides=[
            Parameter(name, value=value) for name, value in {
                'use_sim_time': True, 'goal': [5.0, 0.0], 'stamped_cmd': True,
                'leading_point_distance': fuzz_nodes.LEADING, 'control_period': self.PERIOD,
                'odom_timeout': self.TIMEOUT, 'constraint_timeout': self.TIMEOUT}.items()])
        executor.add_node(self.node)
        self.executor, self.spin = executor, spin
        peer = make_node('controller_reset_peer')
        self.clock = peer.create_publisher(Clock, 'clock', 10)
        self.odom = peer.create_publisher(Odometry, 'odom', 10)
        self.constraint = peer.create_publisher(PointCloud2, 'barrier/constraint', STAGE_QOS)
        self.statuses, self.commands = [], []
        peer.create_subscription(DiagnosticStatus, 'controller/status', self.statuses.append,
                                 RELIABLE_QOS)
        peer.create_subscription(TwistStamped, 'cmd_vel', self.commands.append, RELIABLE_QOS)
        assert spin(executor, lambda: all(p.get_subscription_count() > 0 for p in (
            self.clock, self.odom, self.constraint)))

    def set_time(self, seconds):
        self.clock.publish(Clock(clock=sec_to_stamp(seconds)))
        assert self.spin(self.executor, lambda: abs(
            self.node.get_clock().now().nanoseconds * 1e-9 - seconds) < 1e-6)

    def publish(self, seconds, odom=True, constraint=True):
        stamp = sec_to_stamp(seconds)
        if odom:
            self.odom.publish(odometry(stamp))
        if constraint:
            self.constraint.publish(make_cloud(odometry(stamp).header, {}))

    def wait_statuses(self, count):
        assert self.spin(self.executor, lambda: len(self.statuses) >= count)


def test_controller_pairs_no_input_from_before_a_clock_reset(
        ros_context, executor, make_node, spin):
    harness = SimTimeController(ros_context, executor, make_node, spin)
    harness.set_time(100.0)
    harness.publish(100.0)
    harness.wait_statuses(1)
    harness.publish(100.3, constraint=False)                  # its constraint never comes
    assert spin(executor, lambda: len(harness.node.odometry) == 1)
    harness.set_time(0.1)
    harness.publish(0.1)
    harness.wait_statuses(2)
    assert read_status(harness.statuses[-1])['status'] == 'solved'
    assert harness.node.drops.clock_resets == 1
    assert harness.node.drops.counts[('odom', 'clock_reset')] == 1
    # The new episode's constraint of 100.3 s finds no odometry from the old one.
    harness.publish(100.3, odom=False)
    assert spin(executor, lambda: len(harness.node.obstacles) == 1)
    assert not spin(executor, lambda: len(harness.statuses) > 2, timeout=0.3)


def test_controller_watchdog_stops_when_the_clock_jumps_back_and_inputs_stop(
        ros_context, executor, make_node, spin):
    harness = SimTimeController(ros_context, executor, make_node, spin)
    harness.set_time(100.0)
    harness.publish(100.0)
    harness.wait_statuses(1)
    assert read_status(harness.statuses[-1])['status'] == 'solved'
    # The simulator restarts (clock back to 0) and its inputs do not come.
    for k in range(1, 5):
        harness.set_time(0.05 * k)
        spin(executor, lambda: False, timeout=0.02)
    stops = [read_status(s) for s in harness.statuses[1:]]
    assert stops and all(s['status'] == 'stopped' for s in stops)
    assert 'clock jumped back' in stops[0]['reason']


# --- huge but finite barrier values -----------------------------------------------------------

@pytest.mark.parametrize('h, dh_dt', [(-1e300, 0.0), (1e300, -1e300), (-1e40, 5.0)])
def test_a_huge_barrier_row_is_certified_against_its_own_step(h, dh_dt):
    limits = RobotLimits(MAX_LINEAR_SPEED, -0.1, 2.0)
    pose = np.array([0.5, -0.2, 0.3])
    answers = []
    for previous in ((0.5, np.array([1.0, 0.0]), 0.0), (-0.3, np.array([0.0, -1.0]), 0.2)):
        qp = CBFQP(limits, fuzz_nodes.LEADING, 0.2)
        qp.certify(pose, np.array([0.3, 0.1]), previous)
        _, status = qp.certify(pose, np.array([0.3, 0.1]), (h, np.array([1.0, 0.0]), dh_dt))
        answers.append((status.status, status.v, status.w))
    # The row demands more than any command reaches: the answer is the command that goes
    # furthest along grad h, whatever the previous step solved.
    assert answers[0] == answers[1] == ('relaxed', MAX_LINEAR_SPEED, -2.0)


# --- the last line: a solver's command outside the limits never reaches cmd_vel --------------

@pytest.mark.parametrize('v, w', [(math.nan, 0.0), (0.3, math.inf), (10.0, 0.0), (0.1, -50.0)])
def test_a_computed_command_outside_the_limits_is_replaced_by_a_stop(
        ros_context, executor, make_node, spin, v, w):
    harness = SimTimeController(ros_context, executor, make_node, spin)
    certify = harness.node.qp.certify

    def broken_solver(*args, **kwargs):
        u_safe, status = certify(*args, **kwargs)
        return u_safe, dataclasses.replace(status, v=v, w=w)
    harness.node.qp.certify = broken_solver
    harness.set_time(100.0)
    harness.publish(100.0)
    harness.wait_statuses(1)
    assert spin(executor, lambda: harness.commands)
    assert (harness.commands[-1].twist.linear.x, harness.commands[-1].twist.angular.z) == (
        0.0, 0.0)
    status = read_status(harness.statuses[-1])
    assert status['status'] == 'stopped' and 'outside the limits' in status['reason']
    assert harness.node.counters['unsafe_commands'] == 1

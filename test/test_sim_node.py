"""Sim node in an in-process executor: lockstep with a fake controller, contacts, timeouts, NaN."""

import math

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from sensor_msgs.msg import LaserScan

from dlgp_cbf_ros.metrics import compute_metrics, CONTACT_COLUMNS
from dlgp_cbf_ros.nodes.messages import read_status, stamp_key
from dlgp_cbf_ros.nodes.qos import LATCHED_QOS, RELIABLE_QOS, SENSOR_SUB_QOS
from dlgp_cbf_ros.nodes.twists import make_twist
from dlgp_cbf_ros.nodes.sim_node import SimNode
from dlgp_cbf_ros.recorder import EpisodeRecorder


def sim_node(ros_context, executor, **overrides):
    node = SimNode(context=ros_context, parameter_overrides=[
        Parameter(name, value=value) for name, value in overrides.items()])
    executor.add_node(node)
    return node


def test_lockstep_publishes_paired_stamps_and_steps_on_each_command(
        ros_context, executor, make_node, spin):
    node = sim_node(ros_context, executor, world='empty', startup_timeout=30.0)
    controller = make_node('fake_controller')
    publisher = controller.create_publisher(Twist, 'cmd_vel', RELIABLE_QOS)
    odom_stamps, scan_stamps, states, episodes = [], [], [], []

    def answer(msg):
        odom_stamps.append(stamp_key(msg.header.stamp))
        publisher.publish(make_twist(0.65, 0.0, stamped=False))
    controller.create_subscription(Odometry, 'odom', answer, SENSOR_SUB_QOS)
    controller.create_subscription(LaserScan, 'scan', lambda m: scan_stamps.append(
        (stamp_key(m.header.stamp), m)), SENSOR_SUB_QOS)
    controller.create_subscription(DiagnosticStatus, 'sim/state',
                                   lambda m: states.append(read_status(m)), RELIABLE_QOS)
    controller.create_subscription(DiagnosticStatus, 'sim/episode',
                                   lambda m: episodes.append(m.message), LATCHED_QOS)

    assert spin(executor, lambda: node.finished, timeout=30.0)
    assert spin(executor, lambda: 'goal_reached' in episodes, timeout=5.0)
    assert node.episode.state == 'goal_reached'
    assert episodes[0] == 'running'
    # Every step's scan carries its odometry's stamp; stamps advance one scan period at a time.
    assert [key for key, _ in scan_stamps] == odom_stamps
    times = [sec + nanosec * 1e-9 for sec, nanosec in odom_stamps]
    assert all(abs(b - a - 0.1) < 1e-6 for a, b in zip(times, times[1:]))
    assert int(states[-1]['lockstep_timeouts']) == 0
    assert float(states[-1]['x']) > 3.7 and states[-1]['episode'] == 'goal_reached'
    scan = scan_stamps[0][1]
    assert scan.header.frame_id == 'base_scan' and len(scan.ranges) == 1800
    assert math.isinf(scan.ranges[0]) and scan.angle_min == pytest.approx(-math.pi)


def test_timeouts_advance_with_the_last_command_and_nan_stops_the_robot(
        ros_context, executor, make_node, spin):
    node = sim_node(ros_context, executor, world='empty', startup_timeout=0.0,
                    lockstep_timeout=0.02)
    assert spin(executor, lambda: node.counters['lockstep_timeouts'] >= 3, timeout=10.0)
    assert node.sim.pose[0] == 0.0  # the last command is the initial stop
    publisher = make_node('teleop').create_publisher(Twist, 'cmd_vel', RELIABLE_QOS)
    assert spin(executor, lambda: node.count_publishers('cmd_vel') > 0, timeout=5.0)
    publisher.publish(make_twist(0.5, 0.0, stamped=False))
    assert spin(executor, lambda: node.sim.velocity[0] > 0.0, timeout=5.0)
    publisher.publish(make_twist(math.nan, 0.0, stamped=False))
    assert spin(executor, lambda: node.counters['rejected_commands'] == 1, timeout=5.0)
    assert spin(executor, lambda: node.sim.velocity[0] == 0.0, timeout=5.0)


def test_contact_reaches_sim_state_and_the_recorded_rows(
        ros_context, executor, make_node, spin, tmp_path):
    world = tmp_path / 'wall_ahead.yaml'
    world.write_text('name: wall_ahead\n'
                     'robot: {model: burger, preset: paper, start: [0.0, 0.0, 0.0]}\n'
                     'goal: [5.0, 0.0]\n'
                     'obstacles: [{name: wall, shape: box, size: [0.2, 2.0, 1.0], '
                     'position: [1.0, 0.0]}]\n')
    node = sim_node(ros_context, executor, world=str(world), startup_timeout=30.0)
    recorder = EpisodeRecorder(context=ros_context, progress=False)
    executor.add_node(recorder)
    controller = make_node('fake_controller')
    publisher = controller.create_publisher(Twist, 'cmd_vel', RELIABLE_QOS)
    controller.create_subscription(Odometry, 'odom', lambda m: publisher.publish(
        make_twist(0.5, 0.0, stamped=False)), SENSOR_SUB_QOS)
    controller.create_subscription(LaserScan, 'scan', lambda m: None, SENSOR_SUB_QOS)
    states = []
    controller.create_subscription(DiagnosticStatus, 'sim/state',
                                   lambda m: states.append(read_status(m)), RELIABLE_QOS)

    assert spin(executor, lambda: recorder.finished and len(states) == len(recorder.rows),
                timeout=30.0)
    assert node.episode.state == 'collision'
    # Contact keys only from the contact step on; the per-step speed on every step.
    assert all(not set(CONTACT_COLUMNS) & set(state) for state in states[:-1])
    assert set(CONTACT_COLUMNS) <= set(states[-1])
    assert all('speed_toward_obstacle' in state for state in states)
    contact = recorder.rows[-1]
    assert contact['contact_obstacle'] == 'wall'
    assert contact['contact_time'] == pytest.approx(node.episode.time)
    assert contact['contact_x'] == pytest.approx(0.9)
    assert contact['contact_robot_vx'] == pytest.approx(0.5)
    assert contact['contact_approach_speed'] == pytest.approx(0.5)
    assert recorder.rows[-2]['speed_toward_obstacle'] == pytest.approx(0.5)
    metrics = compute_metrics(recorder.rows, recorder.episode, 'wall_ahead', 'none', 0, 1.0)
    assert metrics['at_fault_collision'] and not metrics['not_at_fault_collision']
    assert metrics['min_clearance_m'] == pytest.approx(contact['contact_clearance'])

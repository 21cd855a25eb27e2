"""Injected faults: schema, scan drops and latency, command delays, motor lag, odometry drift and
noise, the physics plant, merging faults into a world, and the node's wiring of them."""

import math
from pathlib import Path
import re
from types import SimpleNamespace

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from sensor_msgs.msg import LaserScan

from dlgp_cbf_ros.nodes.messages import read_status, stamp_to_sec
from dlgp_cbf_ros.nodes.qos import RELIABLE_QOS, SENSOR_SUB_QOS
from dlgp_cbf_ros.nodes.twists import make_twist
from dlgp_cbf_ros.resources import world_path
from dlgp_cbf_ros.sim.faults import Faults
from dlgp_cbf_ros.sim.simulator import Simulator
from dlgp_cbf_ros.sim.world import (load_world, merge_faults, parse_fault_assignments,
                                    world_from_dict)


def straight_world(faults=None, obstacles=(), sensor=None):
    data = {'name': 'test', 'robot': {'model': 'burger', 'preset': 'paper', 'start': [0, 0, 0]},
            'goal': [50.0, 0.0], 'time_limit': 100.0, 'obstacles': list(obstacles)}
    if faults is not None:
        data['faults'] = faults
    if sensor is not None:
        data['sensor'] = sensor
    return world_from_dict(data, source='test.yaml')


def drive(sim, commands):
    """Step through ``commands`` [(v, w)]; return the true (x, y, yaw, v, w) after each step."""
    trace = []
    for command in commands:
        sim.step(*command)
        trace.append((*sim.pose, *sim.velocity))
    return np.array(trace)


# --- schema ---------------------------------------------------------------------------------

def test_a_world_without_faults_has_the_fault_free_defaults():
    world = load_world(world_path('paper'))
    assert world.faults == Faults()
    assert world.faults.plant == 'kinematic' and world.faults.command_delay == 0.0


@pytest.mark.parametrize('faults, message', [
    ({'scan_drop_probability': 1.5}, 'faults.scan_drop_probability: must be <= 1.0'),
    ({'scan_latency': -0.1}, 'faults.scan_latency: must be >= 0.0'),
    ({'command_latency': 'slow'}, 'faults.command_latency: must be a finite number'),
    ({'motor_time_constant': math.nan}, 'faults.motor_time_constant: must be a finite number'),
    ({'actuation_delay': 11.0}, 'faults.actuation_delay: must be <= 10.0'),
    ({'plant': 'wheels'}, 'faults.plant: must be one of kinematic, physics'),
    ({'scan_dropout': 0.1}, 'faults.scan_dropout: unknown key'),
    ({'odom_noise': {'pos': 0.1}}, 'faults.odom_noise.pos: unknown key'),
    ({'odom_noise': 0.1}, 'faults.odom_noise: must be a mapping'),
    ({'odom_drift': {'distance_fraction': -0.02}},
     'faults.odom_drift.distance_fraction: must be >= 0.0'),
    ({'odom_drift': {'yaw_rate': 2.0}}, 'faults.odom_drift.yaw_rate: must be <= 1.0'),
    ({'wheel_torque_limit': 2.0}, 'faults.wheel_torque_limit: only meaningful with plant: '
     'physics'),
    ({'plant': 'physics', 'wheel_torque_limit': 0.0},
     'faults.wheel_torque_limit: must be > 0.0'),
    ([0.1], 'faults: must be a mapping'),
])
def test_bad_fault_values_raise_a_value_error_naming_the_field(faults, message):
    with pytest.raises(ValueError, match='^' + re.escape(f'test.yaml: {message}')):
        straight_world(faults)


def test_an_all_zero_faults_section_changes_nothing(make_sim):
    zero = {'plant': 'kinematic', 'scan_drop_probability': 0.0, 'scan_latency': 0.0,
            'command_latency': 0.0, 'actuation_delay': 0.0, 'motor_time_constant': 0.0,
            'odom_noise': {'position': 0.0, 'yaw': 0.0, 'velocity': 0.0},
            'odom_drift': {'distance_fraction': 0.0, 'direction': 0.0, 'yaw_rate': 0.0}}
    obstacles = [{'shape': 'cylinder', 'radius': 0.3, 'position': [3.0, 0.8]}]
    traces = []
    for faults in (None, zero):
        sim = make_sim(straight_world(faults, obstacles), seed=2)
        trace = []
        for k in range(30):
            released = sim.scan_channel.transmit(sim.scan(), sim.time)
            odometry = sim.odometry(0.01, 0.01, 0.01)
            sim.step(0.6, 0.3 * math.sin(k))
            trace.append(np.concatenate([*(r.ranges for r in released), *odometry,
                                         sim.pose, sim.velocity]))
        traces.append(np.array(trace))
    np.testing.assert_array_equal(traces[0], traces[1])


# --- scans ----------------------------------------------------------------------------------

def transmit_many(sim, count):
    """Pass ``count`` stand-in scans (one per period) through the channel; return the stamps."""
    published = []
    for k in range(count):
        stamp = k * sim.period
        released = sim.scan_channel.transmit(SimpleNamespace(stamp=stamp), stamp)
        published += [scan.stamp for scan in released]
    return published


def test_scan_drop_rate_stays_within_a_binomial_bound_and_repeats_with_the_seed(make_sim):
    world = straight_world({'scan_drop_probability': 0.2})
    count = 2000
    sim = make_sim(world, seed=7)
    published = transmit_many(sim, count)
    dropped = sim.scan_channel.dropped
    assert dropped + len(published) == count
    mean, spread = count * 0.2, math.sqrt(count * 0.2 * 0.8)
    assert abs(dropped - mean) <= 4.0 * spread  # about 1 in 16,000 for a correct channel
    assert transmit_many(make_sim(world, seed=7), count) == published
    assert transmit_many(make_sim(world, seed=8), count) != published


def test_dropped_scans_leave_the_noise_of_the_published_ones_unchanged(make_sim):
    clean, faulty = make_sim(straight_world(), seed=4), make_sim(
        straight_world({'scan_drop_probability': 0.5}), seed=4)
    kept = 0
    for _ in range(20):
        expected = clean.scan()
        released = faulty.scan_channel.transmit(faulty.scan(), faulty.time)
        for scan in released:
            np.testing.assert_array_equal(scan.ranges, expected.ranges)
            kept += 1
        clean.step(0.3, 0.2)
        faulty.step(0.3, 0.2)
    assert 0 < kept < 20


@pytest.mark.parametrize('latency, delay_steps', [(0.3, 3), (0.25, 3), (0.0, 0)])
def test_scan_latency_publishes_each_scan_later_with_its_capture_stamp(
        make_sim, latency, delay_steps):
    sim = make_sim(straight_world({'scan_latency': latency}))
    captured, publications = {}, []
    for _ in range(12):
        scan = sim.scan()
        captured[round(scan.stamp, 9)] = scan.ranges
        publications.append((sim.time, sim.scan_channel.transmit(scan, sim.time)))
        sim.step(0.5, 0.4)
    for step, (now, released) in enumerate(publications):
        if step < delay_steps:
            assert released == []
            continue
        assert len(released) == 1
        # Published delay_steps periods (the first step at or after the latency) after capture.
        assert now - released[0].stamp == pytest.approx(delay_steps * sim.period, abs=1e-9)
        np.testing.assert_array_equal(released[0].ranges, captured[round(released[0].stamp, 9)])


# --- commands -------------------------------------------------------------------------------

COMMANDS = [(0.5, 0.0)] * 8 + [(0.3, 1.0)] * 8 + [(0.0, -0.5)] * 6


@pytest.mark.parametrize('faults', [{'command_latency': 0.3}, {'actuation_delay': 0.3},
                                    {'command_latency': 0.1, 'actuation_delay': 0.2}])
def test_command_delays_shift_the_response_by_the_stated_time(make_sim, faults):
    prompt = drive(make_sim(straight_world()), COMMANDS)
    late = drive(make_sim(straight_world(faults)), COMMANDS + [(0.0, 0.0)] * 3)
    # 0.3 s = 3 steps: at rest meanwhile, then exactly the prompt trajectory.
    np.testing.assert_array_equal(late[:3], np.zeros((3, 5)))
    np.testing.assert_array_equal(late[3:], prompt)


def test_command_latency_between_steps_acts_from_the_substep_it_is_due(make_sim):
    sim = make_sim(straight_world({'command_latency': 0.05}))
    sim.step(1.0, 0.0)
    # The stop before acts for 5 substeps, then 1 m/s^2 for the remaining 5 substeps of 0.01 s.
    assert sim.velocity[0] == pytest.approx(0.05, abs=1e-12)


def test_motor_lag_reaches_63_percent_of_a_step_at_the_time_constant(make_sim):
    # 0.2 m/s with tau 0.5 s: the lag's largest acceleration (0.4 m/s^2) is within the 1 m/s^2.
    sim = make_sim(straight_world({'motor_time_constant': 0.5}))
    trace = drive(sim, [(0.2, 0.0)] * 10)
    assert trace[4, 3] == pytest.approx(0.2 * (1.0 - math.exp(-1.0)), rel=1e-9)  # t = tau
    assert trace[9, 3] == pytest.approx(0.2 * (1.0 - math.exp(-2.0)), rel=1e-9)  # t = 2 tau
    no_lag = drive(make_sim(straight_world()), [(0.2, 0.0)] * 10)
    assert no_lag[4, 3] == pytest.approx(0.2)


# --- odometry -------------------------------------------------------------------------------

def test_odometry_drift_accumulates_the_fraction_of_distance_on_a_straight_run(make_sim):
    commands = [(0.6, 0.0)] * 150  # about 8.7 m
    truth = drive(make_sim(straight_world()), commands)
    along = make_sim(straight_world({'odom_drift': {'distance_fraction': 0.02}}))
    sideways = make_sim(straight_world({'odom_drift': {'distance_fraction': 0.02,
                                                       'direction': math.pi / 2}}))
    for sim in (along, sideways):
        # The ground truth does not drift: same trajectory bit for bit as without the fault.
        np.testing.assert_array_equal(drive(sim, commands), truth)
    distance = truth[-1, 0]
    assert distance > 8.0
    (x, y, yaw), (v, _) = along.odometry()
    assert x - distance == pytest.approx(0.02 * distance, rel=1e-9)
    assert (y, yaw) == (pytest.approx(0.0, abs=1e-12), pytest.approx(0.0, abs=1e-12))
    assert v == pytest.approx(1.02 * along.velocity[0])
    (x, y, _), _ = sideways.odometry()
    assert x == pytest.approx(distance, rel=1e-9)
    assert y == pytest.approx(0.02 * distance, rel=1e-9)


def test_yaw_drift_rate_turns_the_odometry_heading_at_the_stated_rate(make_sim):
    sim = make_sim(straight_world({'odom_drift': {'yaw_rate': 0.01}}))
    drive(sim, [(0.0, 0.0)] * 50)
    (x, y, yaw), (_, w) = sim.odometry()
    assert yaw == pytest.approx(0.01 * 5.0, rel=1e-9) and w == pytest.approx(0.01)
    assert sim.pose == (0.0, 0.0, 0.0)
    # Moving on, the odometry dead-reckons along its own (turned) heading.
    drive(sim, [(0.5, 0.0)] * 20)
    (x, y, _), _ = sim.odometry()
    assert y > 0.01 and sim.pose[1] == 0.0


def test_odometry_noise_has_the_stated_spread_and_adds_to_the_callers(make_sim):
    sim = make_sim(straight_world({'odom_noise': {'position': 0.05, 'yaw': 0.02}}), seed=3)
    samples = np.array([[*pose, *twist] for pose, twist in
                        (sim.odometry(0.0, 0.0, 0.0) for _ in range(4000))])
    spread = samples.std(axis=0)
    # Sample std of 4000 normals: relative standard error 1.1 %; 6 % is over 5 of them.
    np.testing.assert_allclose(spread[:3], [0.05, 0.05, 0.02], rtol=0.06)
    np.testing.assert_array_equal(spread[3:], 0.0)
    np.testing.assert_allclose(sim.odometry_noise(0.12, 0.0, 0.1), [0.13, 0.02, 0.1])
    assert sim.pose == (0.0, 0.0, 0.0)


# --- physics plant --------------------------------------------------------------------------

PHYSICS = {'plant': 'physics'}


def test_physics_plant_follows_a_constant_command_and_stops(make_sim):
    sim = make_sim(straight_world(PHYSICS))
    straight = drive(sim, [(0.3, 0.0)] * 50)
    # The kinematic robot covers 0.045 m in the 0.3 s ramp, then 0.3 m/s for 4.7 s.
    assert straight[-1, 0] == pytest.approx(0.045 + 4.7 * 0.3, rel=0.02)
    assert abs(straight[-1, 1]) < 0.02 and abs(straight[-1, 2]) < 0.02
    assert straight[-1, 3] == pytest.approx(0.3, rel=0.02)
    turning = drive(sim, [(0.3, 0.5)] * 50)
    assert np.mean(turning[10:, 4]) == pytest.approx(0.5, rel=0.03)
    assert np.mean(turning[10:, 3]) == pytest.approx(0.3, rel=0.02)
    stopped = drive(sim, [(0.0, 0.0)] * 10)
    assert np.all(np.abs(stopped[-1, 3:]) < 0.01)


def test_physics_plant_repeats_bit_for_bit():
    commands = [(0.6, 0.0)] * 20 + [(0.4, 1.5)] * 20 + [(0.8, -0.7)] * 20
    traces = []
    for _ in range(2):
        sim = Simulator(straight_world({**PHYSICS, 'motor_time_constant': 0.2}), seed=1)
        try:
            traces.append(np.column_stack([drive(sim, commands),
                                           [sim.odometry()[0] for _ in commands]]))
        finally:
            sim.close()
    np.testing.assert_array_equal(traces[0], traces[1])


def test_physics_plant_meets_the_same_collision_check(make_sim):
    sim = make_sim(straight_world(PHYSICS, [{'shape': 'cylinder', 'radius': 0.3,
                                             'position': [1.5, 0.0]}]))
    while sim.episode.running:
        sim.step(0.5, 0.0)
    assert sim.episode.state == 'collision' and sim.contact.obstacle == 'obstacle_0'
    assert -0.01 <= sim.contact.clearance <= 0.0
    assert sim.velocity == pytest.approx((0.0, 0.0), abs=1e-9)


def test_weak_wheel_motors_slow_the_physics_plant_down(make_sim):
    strong = drive(make_sim(straight_world(PHYSICS)), [(0.8, 0.0)] * 10)
    weak = drive(make_sim(straight_world({**PHYSICS, 'wheel_torque_limit': 0.005})),
                 [(0.8, 0.0)] * 10)
    assert strong[-1, 3] == pytest.approx(0.8, rel=0.02)
    assert weak[-1, 3] < 0.5 * strong[-1, 3]


# --- merging faults into a world -------------------------------------------------------------

def test_fault_assignments_merge_into_a_world_and_are_validated_there():
    data = yaml.safe_load(Path(world_path('paper')).read_text())
    data['faults'] = {'odom_drift': {'yaw_rate': 0.001}, 'scan_latency': 0.1}
    faults = parse_fault_assignments(['plant=physics', 'scan_latency=0.2',
                                      'odom_drift.distance_fraction=0.02'])
    assert faults == {'plant': 'physics', 'scan_latency': 0.2,
                      'odom_drift': {'distance_fraction': 0.02}}
    world = world_from_dict(merge_faults(data, faults))
    assert world.faults.plant == 'physics' and world.faults.scan_latency == 0.2
    assert (world.faults.odom_drift.distance_fraction, world.faults.odom_drift.yaw_rate) == (
        0.02, 0.001)
    assert data['faults'] == {'odom_drift': {'yaw_rate': 0.001}, 'scan_latency': 0.1}
    assert len(world.obstacles) == len(load_world(world_path('paper')).obstacles)
    with pytest.raises(ValueError, match=r'faults\.scan_lag: unknown key'):
        world_from_dict(merge_faults(data, parse_fault_assignments(['scan_lag=0.1'])))


@pytest.mark.parametrize('assignment', ['scan_latency', 'scan_latency=', '=0.1', 'a.b.c=1',
                                        'odom_drift.=0.1'])
def test_malformed_fault_assignments_are_refused(assignment):
    with pytest.raises(ValueError, match='expected key=value'):
        parse_fault_assignments([assignment])


# --- the node -------------------------------------------------------------------------------

def sim_node(ros_context, executor, world_file, **overrides):
    from dlgp_cbf_ros.nodes.sim_node import SimNode
    node = SimNode(context=ros_context, parameter_overrides=[
        Parameter(name, value=value) for name, value in
        {'world': str(world_file), **overrides}.items()])
    executor.add_node(node)
    return node


def write_world(tmp_path, faults):
    path = tmp_path / 'faulty.yaml'
    path.write_text(yaml.safe_dump({
        'name': 'faulty', 'robot': {'model': 'burger', 'preset': 'paper',
                                    'start': [0.0, 0.0, 0.0]},
        'goal': [3.0, 0.0], 'time_limit': 20.0, 'faults': faults}))
    return path


def test_node_publishes_late_and_dropped_scans_and_drifting_odometry_in_lockstep(
        ros_context, executor, make_node, spin, tmp_path):
    world = write_world(tmp_path, {'scan_latency': 0.3, 'scan_drop_probability': 0.3,
                                   'odom_drift': {'distance_fraction': 0.05}})
    node = sim_node(ros_context, executor, world, startup_timeout=30.0, seed=5)
    controller = make_node('fake_controller')
    publisher = controller.create_publisher(Twist, 'cmd_vel', RELIABLE_QOS)
    delays, odometry, states = [], [], []

    def answer(msg):
        # In lockstep the simulator waits for this answer: its time is the publication time.
        delays.append(node.sim.time - stamp_to_sec(msg.header.stamp))
        publisher.publish(make_twist(0.5, 0.0, stamped=False))
    controller.create_subscription(LaserScan, 'scan', answer, SENSOR_SUB_QOS)
    controller.create_subscription(Odometry, 'odom', lambda m: odometry.append(
        (stamp_to_sec(m.header.stamp), m.pose.pose.position.x)), SENSOR_SUB_QOS)
    controller.create_subscription(DiagnosticStatus, 'sim/state',
                                   lambda m: states.append(read_status(m)), RELIABLE_QOS)

    assert spin(executor, lambda: node.finished and states and states[-1]['episode'] != 'running',
                timeout=60.0)
    assert node.episode.state == 'goal_reached'
    final = states[-1]
    assert int(final['lockstep_timeouts']) == 0
    assert delays and all(d == pytest.approx(0.3, abs=1e-9) for d in delays)
    dropped = int(final['dropped_scans'])
    # Each scan is dropped when captured or published 0.3 s (3 steps) later: all but those of
    # the last 3 steps are accounted for.
    captured = int(final['step']) + 1
    assert captured - 3 <= len(delays) + dropped <= captured
    assert 0 < dropped < len(delays)
    stamp, odom_x = odometry[-1]
    assert stamp == pytest.approx(float(final['time']))
    assert odom_x == pytest.approx(1.05 * float(final['x']), rel=1e-6)


def test_node_command_timeout_stops_the_physics_robot(ros_context, executor, make_node, spin,
                                                      tmp_path):
    node = sim_node(ros_context, executor, write_world(tmp_path, PHYSICS), mode='realtime',
                    realtime_factor=4.0, cmd_timeout=0.5)
    publisher = make_node('teleop').create_publisher(Twist, 'cmd_vel', RELIABLE_QOS)
    assert spin(executor, lambda: node.count_publishers('cmd_vel') > 0, timeout=10.0)
    publisher.publish(make_twist(0.4, 0.0, stamped=False))
    assert spin(executor, lambda: node.sim.velocity[0] > 0.2, timeout=20.0)
    # No further command: after cmd_timeout of sim time the robot is commanded to stop.
    assert spin(executor, lambda: abs(node.sim.velocity[0]) < 0.01, timeout=20.0)
    assert node.sim.episode.running and node.sim.pose[0] > 0.1

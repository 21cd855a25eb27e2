"""Barrier node in-process: published constraint equals the core's evaluation; sync; staleness."""

import math

import numpy as np
import pytest
import yaml
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.parameter import Parameter
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header

from dlgp_cbf_ros.barrier import DLGPCBF, GPCBF
from dlgp_cbf_ros.barrier.dlgp_cbf_plus import DLGPCBFPlus
from dlgp_cbf_ros.barrier.sampling import downsample, gp_cbf_samples
from dlgp_cbf_ros.resources import config_path
from dlgp_cbf_ros.nodes.barrier_node import BarrierNode, PARAMETERS
from dlgp_cbf_ros.nodes.clouds import make_cloud, read_cloud
from dlgp_cbf_ros.nodes.messages import sec_to_stamp, stamp_key
from dlgp_cbf_ros.nodes.qos import MAP_QOS, RELIABLE_QOS, STAGE_QOS

CELLS = np.array([[1.0, 0.5], [1.05, 0.5], [1.1, 0.55], [-0.5, 1.5]])
VELOCITIES = np.array([[0.1, 0.0], [0.1, 0.0], [0.0, -0.2], [0.0, 0.0]])
POSE = (0.2, -0.1, 0.3)
LEADING = 0.1


def cells_msg(seconds, points=CELLS, velocities=VELOCITIES):
    header = Header(stamp=sec_to_stamp(seconds), frame_id='odom')
    return make_cloud(header, {
        'x': points[:, 0].astype(np.float32), 'y': points[:, 1].astype(np.float32),
        'vx': velocities[:, 0].astype(np.float32), 'vy': velocities[:, 1].astype(np.float32),
        'track_id': np.full(len(points), -1, dtype=np.int32)})


def odom_msg(seconds, pose=POSE, speed=0.0):
    msg = Odometry()
    msg.header = Header(stamp=sec_to_stamp(seconds), frame_id='odom')
    msg.child_frame_id = 'base_footprint'
    msg.pose.pose.position.x, msg.pose.pose.position.y = pose[0], pose[1]
    msg.pose.pose.orientation.z = math.sin(pose[2] / 2)
    msg.pose.pose.orientation.w = math.cos(pose[2] / 2)
    msg.twist.twist.linear.x = speed
    return msg


@pytest.fixture
def harness(ros_context, executor, make_node, spin):
    """Build a barrier node and a peer whose cell and odometry publishers it has matched."""
    def build(**parameters):
        overrides = [Parameter('leading_point_distance', value=LEADING)] + [
            Parameter(name, value=value) for name, value in parameters.items()]
        node = BarrierNode(context=ros_context, parameter_overrides=overrides)
        executor.add_node(node)
        peer = make_node('barrier_test_peer')
        received = []
        peer.create_subscription(PointCloud2, 'barrier/constraint', received.append,
                                 RELIABLE_QOS)
        cells_pub = peer.create_publisher(PointCloud2, 'obstacle_cells', STAGE_QOS)
        odom_pub = peer.create_publisher(Odometry, 'odom', 10)
        for publisher in (cells_pub, odom_pub):
            assert spin(executor, lambda: publisher.get_subscription_count() > 0)
        return node, peer, received, cells_pub, odom_pub
    return build


def expected_value(barrier, pose=POSE, points=CELLS, velocities=VELOCITIES):
    robot = np.array(pose[:2])
    leading = robot + LEADING * np.array([math.cos(pose[2]), math.sin(pose[2])])
    points = points.astype(np.float32).astype(float)
    velocities = velocities.astype(np.float32).astype(float)
    if isinstance(barrier, GPCBF):
        barrier.fit(gp_cbf_samples(points, robot))
    else:
        barrier.fit(*downsample(points, velocities, robot))
    return leading, barrier.evaluate(leading)


def assert_constraint(msg, leading, value):
    columns = read_cloud(msg, required=('x', 'y', 'h', 'grad_x', 'grad_y', 'dh_dt'))
    assert msg.width == 1 and msg.header.frame_id == 'odom'
    np.testing.assert_allclose([columns['x'][0], columns['y'][0]], leading, rtol=0, atol=1e-12)
    assert columns['h'][0] == pytest.approx(value.h, rel=1e-12)
    np.testing.assert_allclose([columns['grad_x'][0], columns['grad_y'][0]], value.grad,
                               rtol=1e-12)
    assert columns['dh_dt'][0] == pytest.approx(value.dh_dt, rel=1e-12)


def test_published_constraint_equals_core_evaluation(harness, executor, spin):
    _, _, received, cells_pub, odom_pub = harness(sync_mode='exact')
    cells_pub.publish(cells_msg(2.0))
    odom_pub.publish(odom_msg(2.0))
    assert spin(executor, lambda: len(received) == 1)
    leading, value = expected_value(DLGPCBF(nugget=1e-4))
    assert stamp_key(received[0].header.stamp) == stamp_key(sec_to_stamp(2.0))
    assert value.dh_dt != 0.0
    assert_constraint(received[0], leading, value)


def test_gp_cbf_publishes_its_constant_motion_bound(harness, executor, spin):
    pose = (0.6, 0.1, 0.0)
    _, _, received, cells_pub, odom_pub = harness(sync_mode='exact', barrier='gp_cbf')
    cells_pub.publish(cells_msg(1.0))
    odom_pub.publish(odom_msg(1.0, pose))
    assert spin(executor, lambda: len(received) == 1)
    leading, value = expected_value(GPCBF(), pose)
    assert value.dh_dt == -0.4
    assert_constraint(received[0], leading, value)


def plus_rows_published(harness, executor, spin, speed=0.0, velocities=VELOCITIES,
                        **parameters):
    """One DLGP-CBF+ constraint (4 rows per point): its columns, the robot and a fitted core."""
    _, _, received, cells_pub, odom_pub = harness(sync_mode='exact', barrier='dlgp_cbf_plus',
                                                  plus_max_rows=4,
                                                  downsample_strategy='nearest', **parameters)
    cells_pub.publish(cells_msg(1.0, velocities=velocities))
    odom_pub.publish(odom_msg(1.0, speed=speed))
    assert spin(executor, lambda: len(received) == 1)
    columns = read_cloud(received[0], required=('x', 'y', 'h', 'grad_x', 'grad_y', 'dh_dt'))
    robot = np.array(POSE[:2])
    barrier = DLGPCBFPlus(max_rows=4)
    barrier.fit(*downsample(CELLS.astype(np.float32).astype(float),
                            velocities.astype(np.float32).astype(float), robot, 'nearest'))
    return received[0], columns, robot, barrier


def test_dlgp_cbf_plus_with_rows_publishes_one_row_per_obstacle_cluster(
        harness, executor, spin):
    msg, columns, robot, barrier = plus_rows_published(harness, executor, spin)
    leading = robot + LEADING * np.array([math.cos(POSE[2]), math.sin(POSE[2])])
    rows = barrier.evaluate_rows(leading)
    # Two clusters: the three cells near (1, 0.5) and the one at (-0.5, 1.5).
    assert msg.width == 2 == len(rows.h)
    np.testing.assert_array_equal(columns['x'], [leading[0]] * 2)
    np.testing.assert_allclose(columns['h'], rows.h, rtol=1e-12)
    np.testing.assert_allclose(np.column_stack([columns['grad_x'], columns['grad_y']]),
                               rows.grad, rtol=1e-12)
    np.testing.assert_allclose(columns['dh_dt'], rows.dh_dt, rtol=1e-12)


def test_body_rows_follow_the_leading_point_rows_in_the_same_constraint(
        harness, executor, spin):
    msg, columns, robot, barrier = plus_rows_published(harness, executor, spin, body_rows=True)
    heading = np.array([math.cos(POSE[2]), math.sin(POSE[2])])
    leading_rows = barrier.evaluate_rows(robot + LEADING * heading)
    centre_rows = barrier.evaluate_rows(robot)
    assert msg.width == 4
    # The body rows keep the body disc off the cells: body_margin 0 instead of the 0.1 m margin.
    np.testing.assert_allclose(columns['h'],
                               np.concatenate([leading_rows.h, centre_rows.h + 0.1]), rtol=1e-12)
    grad = np.column_stack([columns['grad_x'], columns['grad_y']])
    np.testing.assert_allclose(grad[:2], leading_rows.grad, rtol=1e-12)
    np.testing.assert_allclose(grad[2:], (centre_rows.grad @ heading)[:, None] * heading,
                               rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(columns['dh_dt'][2:], centre_rows.dh_dt, rtol=1e-12)


def test_stop_rows_follow_at_the_braking_stop_point_of_the_odometry_speed(
        harness, executor, spin):
    # 0.6 m/s with 1.5 m/s^2: the leading point stops 0.12 m further along the heading.
    msg, columns, robot, barrier = plus_rows_published(harness, executor, spin, speed=0.6,
                                                       body_rows=True, stop_rows=True,
                                                       stop_deceleration=1.5)
    heading = np.array([math.cos(POSE[2]), math.sin(POSE[2])])
    leading = robot + LEADING * heading
    stop = barrier.evaluate_rows(leading + 0.12 * heading)
    assert msg.width == 6
    np.testing.assert_allclose(columns['h'][4:], stop.h, rtol=1e-12)
    np.testing.assert_allclose(np.column_stack([columns['grad_x'], columns['grad_y']])[4:],
                               stop.grad, rtol=1e-12)
    np.testing.assert_allclose(columns['dh_dt'][4:], stop.dh_dt, rtol=1e-12)
    # The cluster ahead is nearer to the stop point, the one behind farther.
    np.testing.assert_array_equal(np.sign(stop.h - barrier.evaluate_rows(leading).h), [-1, 1])


def test_without_receding_credit_the_rows_keep_only_approaching_motion(
        harness, executor, spin):
    # The cluster near (1, 0.5) moves away from the robot, the cell at (-0.5, 1.5) towards it.
    velocities = np.array([[0.3, 0.3], [0.3, 0.3], [0.3, 0.3], [0.2, -0.4]])
    _, columns, robot, barrier = plus_rows_published(harness, executor, spin,
                                                     velocities=velocities,
                                                     receding_credit=False)
    rows = barrier.evaluate_rows(robot + LEADING * np.array([math.cos(POSE[2]),
                                                             math.sin(POSE[2])]))
    assert np.sum(rows.dh_dt > 0.0) == 1 and np.sum(rows.dh_dt < 0.0) == 1
    np.testing.assert_allclose(columns['dh_dt'], np.minimum(rows.dh_dt, 0.0), rtol=1e-12)
    np.testing.assert_allclose(columns['h'], rows.h, rtol=1e-12)
    np.testing.assert_allclose(np.column_stack([columns['grad_x'], columns['grad_y']]),
                               rows.grad, rtol=1e-12)


def test_stop_rows_drop_odometry_with_a_non_finite_speed(harness, executor, spin):
    node, _, received, cells_pub, odom_pub = harness(sync_mode='exact', barrier='dlgp_cbf_plus',
                                                     stop_rows=True)
    cells_pub.publish(cells_msg(1.0))
    odom_pub.publish(odom_msg(1.0, speed=math.nan))
    assert not spin(executor, lambda: len(received) > 0, timeout=0.3)
    assert node.drops.values()['dropped:odom:non_finite'] == 1


def test_exact_mode_pairs_identical_stamps_only(harness, executor, spin):
    _, _, received, cells_pub, odom_pub = harness(sync_mode='exact')
    odom_pub.publish(odom_msg(1.0))
    cells_pub.publish(cells_msg(1.1))
    assert not spin(executor, lambda: len(received) > 0, timeout=0.3)
    moved = (0.4, 0.0, 0.0)
    odom_pub.publish(odom_msg(1.1, moved))
    assert spin(executor, lambda: len(received) == 1)
    assert stamp_key(received[0].header.stamp) == stamp_key(sec_to_stamp(1.1))
    assert_constraint(received[0], *expected_value(DLGPCBF(nugget=1e-4), moved))


def test_no_obstacle_cells_publish_an_empty_constraint(harness, executor, spin):
    _, _, received, cells_pub, odom_pub = harness(sync_mode='exact')
    cells_pub.publish(cells_msg(3.0, np.zeros((0, 2)), np.zeros((0, 2))))
    odom_pub.publish(odom_msg(3.0))
    assert spin(executor, lambda: len(received) == 1)
    assert received[0].width == 0
    assert {field.name for field in received[0].fields} >= {'h', 'grad_x', 'dh_dt'}


def test_latest_mode_publishes_nothing_for_stale_or_missing_cells(harness, executor, spin):
    _, _, received, cells_pub, odom_pub = harness(sync_mode='latest', input_timeout=0.5)
    odom_pub.publish(odom_msg(0.5))
    assert not spin(executor, lambda: len(received) > 0, timeout=0.3)
    cells_pub.publish(cells_msg(1.0))
    odom_pub.publish(odom_msg(1.2))
    assert spin(executor, lambda: len(received) == 1)
    odom_pub.publish(odom_msg(2.0))
    assert not spin(executor, lambda: len(received) > 1, timeout=0.3)


def test_malformed_cells_are_dropped_and_the_node_keeps_working(harness, executor, spin):
    _, _, received, cells_pub, odom_pub = harness(sync_mode='latest')
    bad = make_cloud(Header(stamp=sec_to_stamp(1.0), frame_id='odom'),
                     {'x': np.array([np.nan], dtype=np.float32),
                      'y': np.array([0.0], dtype=np.float32)})
    cells_pub.publish(bad)
    odom_pub.publish(odom_msg(1.0))
    assert not spin(executor, lambda: len(received) > 0, timeout=0.3)
    cells_pub.publish(cells_msg(1.0))
    odom_pub.publish(odom_msg(1.0))
    assert spin(executor, lambda: len(received) == 1)


def test_field_is_published_as_an_occupancy_grid(harness, executor, spin):
    _, peer, _, cells_pub, odom_pub = harness(sync_mode='exact', publish_field=True,
                                              field_size=4.0, field_resolution=0.5)
    fields = []
    peer.create_subscription(OccupancyGrid, 'barrier/field', fields.append, MAP_QOS)
    cells_pub.publish(cells_msg(1.0))
    odom_pub.publish(odom_msg(1.0))
    assert spin(executor, lambda: len(fields) == 1)
    grid = fields[0]
    assert grid.info.width == grid.info.height == 8
    values = np.array(grid.data).reshape(8, 8)
    # Row-major from the bottom-left corner: the cell holding (0.95, 0.65) is next to the
    # obstacle cell at (1.0, 0.5), inside the unsafe set; the corner cell is far from it.
    column, row = int((0.95 - (0.2 - 2.0)) / 0.5), int((0.65 - (-0.1 - 2.0)) / 0.5)
    assert values[row, column] == 100 and values[0, 0] < 100


@pytest.mark.parametrize('name, barrier_type', [('barrier_dlgp_cbf', DLGPCBF),
                                                ('barrier_gp_cbf', GPCBF)])
def test_yaml_configs_declare_known_parameters_and_select_the_barrier(ros_context, name,
                                                                      barrier_type):
    values = yaml.safe_load(config_path(name).read_text())['barrier_node']['ros__parameters']
    node = BarrierNode(context=ros_context, parameter_overrides=[
        Parameter(key, value=value) for key, value in values.items()])
    try:
        assert isinstance(node.barrier, barrier_type)
        assert set(values) <= {spec.name for spec in PARAMETERS}
    finally:
        node.destroy_node()

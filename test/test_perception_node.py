"""Perception node in-process: synthetic scan + odometry -> grid, cells, tracks, markers."""

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import OccupancyGrid, Odometry
import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import LaserScan, PointCloud2
from visualization_msgs.msg import MarkerArray

from dlgp_cbf_ros.nodes.clouds import read_cloud
from dlgp_cbf_ros.nodes.messages import sec_to_stamp
from dlgp_cbf_ros.nodes.qos import MAP_QOS, RELIABLE_QOS
from dlgp_cbf_ros.nodes.perception_node import PerceptionNode
from perception_scenes import (ANGLE_INCREMENT, ANGLE_MIN, BEAMS, Circle, RANGE_MAX, RANGE_MIN,
                               render)

OBSTACLE = Circle((2.0, 0.0), 0.3)


class Harness:
    """Test peer: publishes scan/odom, records every output of the perception node."""

    def __init__(self, executor, make_node, spin, sync_mode, **parameters):
        overrides = [Parameter(name, value=value)
                     for name, value in {'sync_mode': sync_mode, **parameters}.items()]
        self.node = PerceptionNode(context=executor.context, parameter_overrides=overrides)
        executor.add_node(self.node)
        self.peer = make_node('perception_test_peer')
        self.executor, self.spin = executor, spin
        self.scan_pub = self.peer.create_publisher(LaserScan, 'scan', 10)
        self.odom_pub = self.peer.create_publisher(Odometry, 'odom', 10)
        self.received = {name: [] for name in ('grid', 'memory', 'cells', 'tracks', 'markers',
                                               'diag')}
        for name, kind, topic, qos in (
                ('grid', OccupancyGrid, 'obstacle_grid', MAP_QOS),
                ('memory', OccupancyGrid, 'obstacle_memory', MAP_QOS),
                ('cells', PointCloud2, 'obstacle_cells', RELIABLE_QOS),
                ('tracks', PointCloud2, 'tracked_obstacles', RELIABLE_QOS),
                ('markers', MarkerArray, 'tracked_obstacles/markers', RELIABLE_QOS),
                ('diag', DiagnosticArray, 'diagnostics', 10)):
            self.peer.create_subscription(kind, topic, self.received[name].append, qos)
        assert spin(executor, lambda: self.scan_pub.get_subscription_count() > 0
                    and self.odom_pub.get_subscription_count() > 0)
        self.rng = np.random.default_rng(0)

    def odom(self, t, x):
        msg = Odometry()
        msg.header.stamp = sec_to_stamp(t)
        msg.header.frame_id = 'odom'
        msg.pose.pose.position.x = x
        msg.pose.pose.orientation.w = 1.0
        self.odom_pub.publish(msg)

    def scan(self, t, x, ranges=None, range_min=RANGE_MIN):
        msg = LaserScan()
        msg.header.stamp = sec_to_stamp(t)
        msg.header.frame_id = 'base_scan'
        msg.angle_min, msg.angle_increment = ANGLE_MIN, ANGLE_INCREMENT
        msg.angle_max = ANGLE_MIN + ANGLE_INCREMENT * (BEAMS - 1)
        msg.range_min, msg.range_max = range_min, RANGE_MAX
        if ranges is None:
            ranges = render([OBSTACLE], (x, 0.0, 0.0), t, self.rng)
        msg.ranges = [float(r) for r in ranges]
        self.scan_pub.publish(msg)

    def wait(self, name, count, timeout=3.0):
        return self.spin(self.executor, lambda: len(self.received[name]) >= count, timeout)

    def diagnostics_messages(self):
        return [status.message for msg in self.received['diag'] for status in msg.status]


@pytest.mark.parametrize('sync_mode', ['exact', 'latest'])
def test_scans_with_odometry_give_grid_cells_tracks_and_markers(executor, make_node, spin,
                                                                sync_mode):
    harness = Harness(executor, make_node, spin, sync_mode)
    for step in range(5):
        t, x = 10.0 + 0.1 * step, 0.05 * step
        if sync_mode == 'exact':
            harness.odom(t, x)
        else:   # odometry before and after the scan stamp: the pose is interpolated
            harness.odom(t - 0.05, x - 0.025)
            harness.odom(t + 0.05, x + 0.025)
        harness.scan(t, x)
        assert harness.wait('tracks', step + 1)
    grid = harness.received['grid'][-1]
    assert grid.header.stamp == sec_to_stamp(10.4) and grid.header.frame_id == 'odom'
    assert (grid.info.width, grid.info.height) == (120, 120)
    assert grid.info.resolution == pytest.approx(0.1)
    # Robot at x = 0.2: the grid spans [-5.8, 6.2) x [-6, 6) on the odom lattice.
    origin = grid.info.origin.position
    assert (origin.x, origin.y) == pytest.approx((-5.8, -6.0))
    data = np.array(grid.data).reshape(120, 120)
    assert set(np.unique(data)) == {0, 100}
    cells = read_cloud(harness.received['cells'][-1], ('x', 'y', 'vx', 'vy', 'track_id'))
    # With memory on (default) the cells are those of obstacle_memory: this scan's (100) and
    # remembered ones (50..99) no scan has refuted yet.
    memory = np.array(harness.received['memory'][-1].data).reshape(120, 120)
    assert np.all(memory[data == 100] == 100)
    assert len(cells['x']) == np.count_nonzero(memory)
    assert np.all(np.hypot(cells['x'] - 2.0, cells['y']) < 0.3 + 0.1)
    assert cells['x'].dtype == np.float32 and cells['track_id'].dtype == np.int32
    tracks = read_cloud(harness.received['tracks'][-1], ('x', 'y', 'a', 'b', 'theta', 'vx', 'vy',
                                                         'ax', 'ay', 'id'))
    assert len(tracks['id']) == 1
    assert (tracks['x'][0], tracks['y'][0]) == pytest.approx((2.0, 0.0), abs=0.03)
    assert math.hypot(tracks['vx'][0], tracks['vy'][0]) < 0.1
    # This scan's cells carry the track; remembered ones (hidden behind the seen rim) are static.
    assert np.all(np.isin(cells['track_id'], (tracks['id'][0], -1)))
    assert np.sum(cells['track_id'] == tracks['id'][0]) == np.count_nonzero(data == 100)
    markers = harness.received['markers'][-1].markers
    assert [m.ns for m in markers[1:]] == ['ellipses', 'velocities', 'ids']


def test_scan_without_pose_or_out_of_order_publishes_nothing(executor, make_node, spin):
    harness = Harness(executor, make_node, spin, 'latest')
    harness.odom(1.0, 0.0)
    harness.scan(5.0, 0.0)            # odometry 4 s old: stale
    assert spin(executor, lambda: any('stale odometry' in m
                                      for m in harness.diagnostics_messages()))
    harness.odom(5.0, 0.0)
    harness.odom(5.2, 0.0)
    harness.scan(5.1, 0.0)
    assert harness.wait('grid', 1)
    harness.scan(5.05, 0.0)           # older than the scan already processed
    assert spin(executor, lambda: any('out-of-order' in m
                                      for m in harness.diagnostics_messages()))
    spin(executor, lambda: False, timeout=0.3)
    assert len(harness.received['grid']) == 1
    assert harness.received['grid'][0].header.stamp == sec_to_stamp(5.1)


def test_exact_mode_drops_a_scan_whose_stamp_has_no_odometry(executor, make_node, spin):
    harness = Harness(executor, make_node, spin, 'exact')
    harness.odom(2.0, 0.0)
    harness.scan(1.95, 0.0)
    assert spin(executor, lambda: any('same stamp' in m for m in harness.diagnostics_messages()))
    assert not harness.received['grid']


def test_empty_scan_gives_an_empty_grid_and_a_warning(executor, make_node, spin):
    harness = Harness(executor, make_node, spin, 'exact')
    harness.odom(3.0, 0.0)
    harness.scan(3.0, 0.0, ranges=np.full(BEAMS, np.inf))
    assert harness.wait('cells', 1)
    assert harness.received['cells'][0].width == 0
    assert not any(harness.received['grid'][0].data)
    assert harness.wait('diag', 1)
    (status,) = harness.received['diag'][0].status
    assert status.level == DiagnosticStatus.WARN and 'no valid return' in status.message


def test_obstacle_memory_keeps_what_the_scan_lost_with_the_documented_values(
        executor, make_node, spin):
    # Three scans of the circle, then two scans without any usable return (NaN: no evidence):
    # obstacle_grid empties, obstacle_memory keeps the circle's cells at 50..99 and so do
    # obstacle_cells (for the barrier) and tracked_obstacles (a coasting track).
    harness = Harness(executor, make_node, spin, 'exact')
    for step in range(5):
        t = 20.0 + 0.1 * step
        harness.odom(t, 0.0)
        harness.scan(t, 0.0, ranges=None if step < 3 else np.full(BEAMS, np.nan))
        assert harness.wait('tracks', step + 1)
    seen = np.array(harness.received['memory'][2].data)
    assert set(np.unique(seen)) == {0, 100}
    assert np.array_equal(seen, np.array(harness.received['grid'][2].data))
    memory = harness.received['memory'][-1]
    assert memory.header.frame_id == 'odom' and memory.header.stamp == sec_to_stamp(20.4)
    values = np.array(memory.data)
    assert not any(harness.received['grid'][-1].data)
    remembered = values[values > 0]
    assert len(remembered) >= 4 and np.all((remembered >= 50) & (remembered <= 99))
    cells = read_cloud(harness.received['cells'][-1], ('x', 'y', 'vx', 'vy', 'track_id'))
    assert len(cells['x']) == len(remembered)
    assert np.all(np.hypot(cells['x'] - 2.0, cells['y']) < 0.3 + 0.1)
    tracks = read_cloud(harness.received['tracks'][-1], ('x', 'y', 'unseen_time', 'id'))
    assert tracks['unseen_time'].tolist() == pytest.approx([0.2])
    (status,) = harness.received['diag'][-1].status
    entries = {entry.key: entry.value for entry in status.values}
    assert entries['remembered_cells'] == str(len(remembered))
    assert entries['coasting_tracks'] == '1'


def test_memory_off_publishes_this_scan_only(executor, make_node, spin):
    harness = Harness(executor, make_node, spin, 'exact', memory=False)
    for step in range(5):
        t = 30.0 + 0.1 * step
        harness.odom(t, 0.0)
        harness.scan(t, 0.0, ranges=None if step < 3 else np.full(BEAMS, np.nan))
        assert harness.wait('tracks', step + 1)
    assert not any(harness.received['memory'][-1].data)
    assert harness.received['cells'][-1].width == 0
    assert harness.received['tracks'][-1].width == 0
    for grid, memory in zip(harness.received['grid'], harness.received['memory']):
        assert grid.data == memory.data


def test_phantoms_of_unexplained_too_close_beams_join_the_cells_but_not_the_memory(
        executor, make_node, spin):
    harness = Harness(executor, make_node, spin, 'exact', memory_too_close_phantoms=True,
                      memory_phantom_clearance=0.05, footprint_radius=0.2)
    angles = ANGLE_MIN + ANGLE_INCREMENT * np.arange(BEAMS)
    ranges = np.where(np.abs(angles - 1.0) < 0.3, -np.inf, np.inf)
    for step in range(3):
        t = 40.0 + 0.1 * step
        harness.odom(t, 1.0)
        harness.scan(t, 1.0, ranges=ranges, range_min=0.9)
        assert harness.wait('tracks', step + 1)
    cells = read_cloud(harness.received['cells'][-1], ('x', 'y', 'vx', 'vy', 'track_id'))
    assert len(cells['x']) >= 3
    offsets = np.column_stack([cells['x'] - 1.0, cells['y']])
    np.testing.assert_allclose(np.hypot(*offsets.T), 0.25, atol=1e-6)
    assert np.all(np.abs(np.arctan2(offsets[:, 1], offsets[:, 0]) - 1.0) < 0.3)
    assert not np.any(cells['vx']) and not np.any(cells['vy'])
    assert np.all(cells['track_id'] == -1)
    assert not any(harness.received['memory'][-1].data)
    values = {entry.key: entry.value for msg in harness.received['diag'][-1:]
              for status in msg.status for entry in status.values}
    assert int(values['phantom_points']) == len(cells['x'])


def test_hidden_mover_parameters_reach_the_memory():
    from types import SimpleNamespace
    from dlgp_cbf_ros.nodes.perception_node import PARAMETERS, pipeline_params
    values = {spec.name: spec.default for spec in PARAMETERS}
    assert not pipeline_params(SimpleNamespace(**values)).memory.hidden_needs_shadow
    values.update(memory_hidden_lanes=True, memory_hidden_skip_background=True,
                  memory_hidden_needs_shadow=True, footprint_radius=0.3)
    memory = pipeline_params(SimpleNamespace(**values)).memory
    assert memory.hidden_lanes and memory.hidden_skip_background and memory.hidden_needs_shadow
    assert memory.footprint_radius == 0.3


@pytest.mark.parametrize('name, value', [('unpaired_cost', 0.5), ('gate_max_growth', 0.25),
                                         ('gate_round_tracks_only', True),
                                         ('occluded_constant_velocity', True)])
def test_tracker_parameters_reach_the_tracker(name, value):
    from types import SimpleNamespace
    from dlgp_cbf_ros.nodes.perception_node import PARAMETERS, pipeline_params
    values = {spec.name: spec.default for spec in PARAMETERS}
    assert getattr(pipeline_params(SimpleNamespace(**values)).tracker, name) != value
    values[name] = value
    assert getattr(pipeline_params(SimpleNamespace(**values)).tracker, name) == value

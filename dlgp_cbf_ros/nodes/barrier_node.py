"""Barrier node: obstacle cells + odometry -> CBF constraint at the virtual leading point.

Thin ROS wrapper around :mod:`dlgp_cbf_ros.barrier`. It converts messages, applies the explicit
training-set selection (:mod:`dlgp_cbf_ros.barrier.sampling`), refits once per new
``obstacle_cells`` message and evaluates h, grad h and dh/dt at p + L [cos th, sin th]. The
``barrier/constraint`` layout, the stamps and the pairing rules are those of docs/design.md.
With DLGP-CBF+ it can also publish the rows at the robot centre (``body_rows``) and at the leading
point's braking stop point for the odometry speed (``stop_rows``), after the leading point rows.
Malformed inputs (:func:`read_cells`, :func:`dlgp_cbf_ros.nodes.input_checks.odometry_pose`, and
with ``stop_rows`` :func:`~dlgp_cbf_ros.nodes.input_checks.odometry_speed`),
stamps before the newest of their topic, unpaired stamps and frame mismatches are dropped and
counted by reason on ``diagnostics``; stamps that jump back (a clock reset) forget every waiting
input.
"""

import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.qos import QoSProfile
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header

from dlgp_cbf_ros.barrier.base import without_receding_credit
from dlgp_cbf_ros.barrier.body_rows import body_rows, stacked_rows
from dlgp_cbf_ros.barrier.stop_rows import stop_rows
from dlgp_cbf_ros.barrier.configured import BARRIERS, make_barrier, training_set
from dlgp_cbf_ros.barrier.sampling import STRATEGIES
from dlgp_cbf_ros.nodes.clouds import read_cloud
from dlgp_cbf_ros.nodes.constraint_cloud import make_constraint_cloud, MAX_CONSTRAINT_ROWS
from dlgp_cbf_ros.nodes.input_checks import (check_values, MAX_COORDINATE, MAX_SPEED,
                                             odometry_pose, odometry_speed)
from dlgp_cbf_ros.nodes.managed import MANAGED_PARAMETERS, ManagedNode, run_node
from dlgp_cbf_ros.nodes.messages import make_status, stamp_key, stamp_to_sec
from dlgp_cbf_ros.nodes.parameters import ParamSpec
from dlgp_cbf_ros.nodes.qos import MAP_QOS, sensor_qos, STAGE_QOS

NODE_NAME = 'barrier_node'
CELL_FIELDS = ('x', 'y', 'vx', 'vy')

PARAMETERS = (
    ParamSpec('barrier', 'dlgp_cbf', 'Barrier function', choices=BARRIERS),
    ParamSpec('sync_mode', 'exact', 'exact: pair cells and odometry by identical stamps; '
              'latest: evaluate every odometry message with the newest fit',
              choices=('exact', 'latest')),
    ParamSpec('leading_point_distance', 0.1, 'Virtual leading point distance L (shared with '
              'the controller)', 0.0, 2.0, unit='m'),
    ParamSpec('input_timeout', 0.5, 'latest mode: cells older than this (relative to the '
              'odometry stamp) are stale and nothing is published', 0.0, 60.0, unit='s'),
    ParamSpec('exact_queue_size', 50, 'exact mode: unmatched stamps kept per input', 1, 10000),
    ParamSpec('length_scale', 0.9, 'DLGP-CBF SE kernel length scale l', 0.01, 100.0, unit='m'),
    ParamSpec('c_s', 1.0, 'DLGP-CBF scaling factor c_s', 1e-6, 1e6),
    ParamSpec('d_shift', 0.1, 'DLGP-CBF safety margin adjustment d_shift', -10.0, 10.0),
    ParamSpec('nugget', 1e-4, 'DLGP-CBF term added to the diagonal of K (moves the safe set: '
              'see docs/barrier.md)', 0.0, 1.0),
    ParamSpec('weights', 'positive', 'DLGP-CBF weights: positive (pruned so that mu > 0 '
              'everywhere) or paper (literal; h undefined where mu <= 0)',
              choices=('positive', 'paper')),
    ParamSpec('downsample_strategy', 'voxel_nearest', 'DLGP-CBF training-set downsampling',
              choices=STRATEGIES),
    ParamSpec('voxel_size', 0.2, 'DLGP-CBF downsampling voxel edge', 0.01, 10.0, unit='m'),
    ParamSpec('max_points', 30, 'DLGP-CBF downsampling cap (nearest to the robot)', 1, 5000),
    ParamSpec('plus_length_scale', 0.01, 'DLGP-CBF+ exponential kernel length (smooth-min '
              'temperature)', 0.001, 10.0, unit='m'),
    ParamSpec('footprint_radius', 0.124, 'DLGP-CBF+ radius of the disc around the leading '
              "point kept clear (the launcher sets the robot model's)", 0.0, 5.0, unit='m'),
    ParamSpec('safety_margin', 0.1, 'DLGP-CBF+ clearance between that disc and the obstacle '
              'cells: h = 0 at footprint_radius + safety_margin from them', 0.0, 5.0, unit='m'),
    ParamSpec('plus_nugget', 1e-6, 'DLGP-CBF+ term added to the diagonal of K', 0.0, 1.0),
    ParamSpec('plus_max_rows', 1, 'DLGP-CBF+ constraint rows: 1 = one barrier over all cells; '
              'K > 1 = one barrier per obstacle cluster (cells nearer than 2 (footprint_radius '
              '+ safety_margin) linked), the K with the smallest h published', 1,
              MAX_CONSTRAINT_ROWS),
    ParamSpec('plus_split_speed', 0.0, 'DLGP-CBF+ rows per cluster: > 0: cells whose '
              'velocities differ by more than this are never one cluster, so a mover beside a '
              'static obstacle is a row of its own; 0: clusters by distance only', 0.0, 10.0,
              unit='m/s'),
    ParamSpec('approach_horizon', 0.0, 'tau: the nearest downsampling counts a cell nearer by '
              'tau times its speed toward the robot, and DLGP-CBF+ publishes after the '
              'plus_max_rows rows with the smallest h up to plus_max_rows closing ones with the '
              'smallest h + tau dh/dt; 0: by distance, and only the smallest h '
              '(docs/barrier.md, Rows for movers)', 0.0, 60.0, unit='s'),
    ParamSpec('plus_mover_headway', 0.0, 'DLGP-CBF+: every cluster barrier is lowered by '
              'this time times the largest speed of its cells, so the robot keeps that much of '
              "a mover's own motion between them (static clusters unchanged); 0: off",
              0.0, 60.0, unit='s'),
    ParamSpec('body_rows', False, 'DLGP-CBF+: also publish the rows of the barrier at the '
              'robot centre, written for the leading point velocity, so that the body disc and '
              'not only the disc around the leading point stays off the cells (docs/barrier.md)'),
    ParamSpec('body_margin', 0.0, 'DLGP-CBF+ body rows: clearance kept between the body disc '
              '(footprint_radius around the robot centre) and the cells', 0.0, 5.0, unit='m'),
    ParamSpec('stop_rows', False, 'DLGP-CBF+: also publish the rows of the barrier at the '
              'point where the leading point stops if the robot brakes now (odometry speed v, '
              'stop_deceleration a: v |v| / (2 a) ahead of it), so that the surface the robot '
              'would stop at is a row before it is the nearest (docs/barrier.md)'),
    ParamSpec('receding_credit', True, 'false: dh/dt of every row is capped at 0, so an '
              'obstacle moving away (or a velocity estimate that says so) never relaxes a row; '
              'true: the rows as published (docs/barrier.md)'),
    ParamSpec('stop_deceleration', 1.0, 'DLGP-CBF+ stop rows: braking deceleration (the '
              "launcher sets the robot preset's max_linear_accel)", 0.01, 100.0, unit='m/s^2'),
    ParamSpec('gp_length_scale', 0.17, 'GP-CBF kernel length scale', 0.01, 100.0, unit='m'),
    ParamSpec('gp_noise', 1e-4, 'GP-CBF noise variance sigma_y^2 on the diagonal of K', 0.0,
              1.0),
    ParamSpec('robot_radius', 0.1, 'GP-CBF robot radius subtracted from the mean', 0.0, 5.0,
              unit='m'),
    ParamSpec('motion_bound', 0.4, 'GP-CBF constant bound c for obstacle motion, published as '
              'dh_dt = -c', 0.0, 100.0, unit='1/s'),
    ParamSpec('sensing_distance', 1.0, 'GP-CBF: cells closer than this to the robot are '
              'training samples', 0.01, 100.0, unit='m'),
    ParamSpec('d_sample', 0.05, 'GP-CBF greedy minimum spacing of samples', 0.0, 10.0,
              unit='m'),
    ParamSpec('publish_field', False, 'Publish barrier/field (h on a grid) after each fit'),
    ParamSpec('field_size', 10.0, 'Edge of the square barrier/field grid centred on the robot',
              0.5, 200.0, unit='m'),
    ParamSpec('field_resolution', 0.1, 'barrier/field cell size', 0.01, 10.0, unit='m'),
    ParamSpec('field_h_max', 2.0, 'barrier/field value 100 at h <= 0, falling linearly to 0 at '
              'h >= field_h_max', 1e-3, 1e6),
)

DESCRIPTION = ('Fits the DLGP-CBF (or GP-CBF) barrier on obstacle_cells and publishes h, grad h '
               'and dh/dt at the virtual leading point on barrier/constraint.')


def read_cells(msg):
    """Return ``(points (N, 2) [m], velocities (N, 2) [m/s])`` of an ``obstacle_cells`` cloud.

    Raises
    ------
    InputRejected
        As :func:`~dlgp_cbf_ros.nodes.clouds.read_cloud`; ``non_finite``, or ``out_of_range``
        for coordinates beyond ``MAX_COORDINATE`` or velocities beyond ``MAX_SPEED``.
    """
    columns = read_cloud(msg, required=CELL_FIELDS)
    points = check_values(np.column_stack([columns['x'], columns['y']]), 'cell coordinates',
                          MAX_COORDINATE)
    velocities = check_values(np.column_stack([columns['vx'], columns['vy']]),
                              'cell velocities', MAX_SPEED)
    return points.reshape(-1, 2), velocities.reshape(-1, 2)


def field_occupancy(h, h_max):
    """Map h to OccupancyGrid values: 100 at h <= 0, 0 at h >= h_max, linear between."""
    scaled = np.clip(1.0 - np.nan_to_num(h, nan=0.0) / h_max, 0.0, 1.0)
    return np.rint(100.0 * scaled).astype(np.int8)


class BarrierNode(ManagedNode):
    """Publish the barrier constraint at the leading point for every usable odometry message.

    A lifecycle node (:class:`ManagedNode`); an activation starts from no cells and no
    odometry.
    """

    def __init__(self, **node_kwargs):
        super().__init__(NODE_NAME, PARAMETERS, **node_kwargs)

    def build(self, params):
        """Build the barrier and the interfaces."""
        self.barrier = make_barrier(params)
        sets = 1 + int(params.body_rows) + int(params.stop_rows)
        if sets > 1 and params.barrier != 'dlgp_cbf_plus':
            raise ValueError('body_rows and stop_rows need barrier dlgp_cbf_plus (its h is '
                             f'in metres), got {params.barrier!r}')
        if params.barrier == 'dlgp_cbf_plus':
            per_set = self.barrier.rows_per_point
            if sets * per_set > MAX_CONSTRAINT_ROWS:
                factor = per_set // params.plus_max_rows
                raise ValueError(
                    f'{sets} row set(s) (leading point, body_rows, stop_rows) of up to {per_set} '
                    f'rows{" (plus_max_rows doubled by approach_horizon)" if factor > 1 else ""} '
                    f'make more than {MAX_CONSTRAINT_ROWS} constraint rows: plus_max_rows must '
                    f'be <= {MAX_CONSTRAINT_ROWS // (sets * factor)}')
        self.constraint_pub = self.create_managed_publisher(PointCloud2, 'barrier/constraint',
                                                            STAGE_QOS)
        self.field_pub = (self.create_managed_publisher(OccupancyGrid, 'barrier/field', MAP_QOS)
                          if params.publish_field else None)
        self.diagnostics_pub = self.create_managed_publisher(DiagnosticArray, 'diagnostics',
                                                             QoSProfile(depth=10))
        self.create_managed_subscription(PointCloud2, 'obstacle_cells', self.on_cells,
                                         STAGE_QOS)
        self.create_managed_subscription(Odometry, 'odom', self.on_odom,
                                         sensor_qos(params.sync_mode))

    def reset_inputs(self):
        """Forget the cells and odometry received before this activation."""
        self.pending_cells = {}
        self.pending_odom = {}
        self._latest_cells = None
        self._fitted_cells = None

    # --- input -------------------------------------------------------------------------------

    def restart_timeline(self):
        """Clock reset (a new episode): forget the waiting and the latest inputs."""
        for topic, queue in (('obstacle_cells', self.pending_cells),
                             ('odom', self.pending_odom)):
            for _ in queue:
                self.drops.count(topic, 'clock_reset')
        self.reset_inputs()
        self._report(DiagnosticStatus.WARN, 'clock reset: stamps jumped back; waiting inputs '
                     'forgotten')

    def report_drop(self, topic, rejected):
        """Report a dropped message on diagnostics and in the log."""
        text = f'dropped {topic} ({rejected.reason}): {rejected}'
        self._report(DiagnosticStatus.ERROR, text)
        self.get_logger().warning(text, throttle_duration_sec=5.0)

    def on_cells(self, msg):
        """Store one obstacle_cells message (malformed ones are dropped and counted)."""
        cells = (msg.header, *read_cells(msg))
        self.accept_stamp('obstacle_cells', msg.header.stamp)
        if self.params.sync_mode == 'exact':
            key = stamp_key(msg.header.stamp)
            self.pending_cells[key] = cells
            self._trim('obstacle_cells', self.pending_cells)
            self._process_exact(key)
        else:
            self._latest_cells = cells

    def on_odom(self, msg):
        """Evaluate the barrier for one odometry message (paired or newest-fit, per sync mode)."""
        speed = odometry_speed(msg) if self.params.stop_rows else 0.0
        odom = (msg.header, odometry_pose(msg), speed)
        stamp = self.accept_stamp('odom', msg.header.stamp)
        if self.params.sync_mode == 'exact':
            key = stamp_key(msg.header.stamp)
            self.pending_odom[key] = odom
            self._trim('odom', self.pending_odom)
            self._process_exact(key)
            return
        if self._latest_cells is None:
            self.drops.count('odom', 'no_cells')
            self._report(DiagnosticStatus.WARN, 'no obstacle_cells received yet; not publishing')
            return
        age = stamp - stamp_to_sec(self._latest_cells[0].stamp)
        if age > self.params.input_timeout:
            self.drops.count('odom', 'stale_cells')
            self._report(DiagnosticStatus.WARN, f'obstacle_cells stale ({age:.3f} s old); '
                         'not publishing', {'cells_age': age})
            return
        self._evaluate(odom, self._latest_cells)

    def _trim(self, topic, queue):
        while len(queue) > self.params.exact_queue_size:
            del queue[min(queue)]
            self.drops.count(topic, 'no_partner')

    def _process_exact(self, key):
        if key not in self.pending_cells or key not in self.pending_odom:
            return
        cells, odom = self.pending_cells.pop(key), self.pending_odom.pop(key)
        # Anything older can no longer be paired: lockstep inputs arrive in stamp order.
        for topic, queue in (('obstacle_cells', self.pending_cells),
                             ('odom', self.pending_odom)):
            for old in [k for k in queue if k < key]:
                del queue[old]
                self.drops.count(topic, 'no_partner')
        self._evaluate(odom, cells)

    # --- core calls ---------------------------------------------------------------------------

    def _evaluate(self, odom, cells):
        """Evaluate at ``odom = (header, (x, y, yaw), speed)`` with ``cells``."""
        odom_header, (x, y, yaw), speed = odom
        header, points, velocities = cells
        if header.frame_id and odom_header.frame_id and header.frame_id != odom_header.frame_id:
            self.drops.count('odom', 'frame_mismatch')
            self._report(DiagnosticStatus.ERROR, f'obstacle_cells frame {header.frame_id!r} is '
                         f'not the odometry frame {odom_header.frame_id!r}; dropped')
            return
        robot = np.array([x, y])
        if self._fitted_cells is not cells:
            self._fit(points, velocities, robot, header)
            self._fitted_cells = cells
        distance = self.params.leading_point_distance
        leading = robot + distance * np.array([math.cos(yaw), math.sin(yaw)])
        rows = self.barrier.evaluate_rows(leading)
        if self.params.body_rows:
            rows = stacked_rows(rows, body_rows(self.barrier, robot, yaw,
                                                self.params.safety_margin
                                                - self.params.body_margin))
        if self.params.stop_rows:
            rows = stacked_rows(rows, stop_rows(self.barrier, leading, yaw, speed,
                                                self.params.stop_deceleration))
        if not self.params.receding_credit:
            rows = without_receding_credit(rows)
        out_header = Header(stamp=odom_header.stamp, frame_id=odom_header.frame_id or 'odom')
        self.constraint_pub.publish(make_constraint_cloud(out_header, leading, rows))
        count = len(rows.h)
        fit = self.barrier.fit_status
        level = DiagnosticStatus.WARN if fit.degraded else DiagnosticStatus.OK
        smallest = int(np.argmin(rows.h)) if count else None
        nearest = ((float(rows.h[smallest]), float(rows.dh_dt[smallest])) if count
                   else (math.inf, 0.0))
        self._report(level, f'{rows.status.value}; {count} row(s); {fit.message}',
                     {'h': nearest[0], 'dh_dt': nearest[1], 'rows': count,
                      'n_cells': len(points), 'n_fit': fit.n_points, 'n_used': fit.n_used,
                      'nugget': float(fit.nugget)})

    def _fit(self, points, velocities, robot, header):
        self.barrier.fit(*training_set(self.params, points, velocities, robot))
        if self.field_pub is not None:
            self._publish_field(robot, header)

    def _publish_field(self, robot, header):
        resolution = self.params.field_resolution
        cells = max(1, int(round(self.params.field_size / resolution)))
        origin = robot - 0.5 * cells * resolution
        offsets = (np.arange(cells) + 0.5) * resolution
        # Rows are y and columns x, so ravel() gives OccupancyGrid's row-major order.
        grid_x, grid_y = np.meshgrid(origin[0] + offsets, origin[1] + offsets)
        h = self.barrier.evaluate_many(np.column_stack([grid_x.ravel(), grid_y.ravel()])).h
        msg = OccupancyGrid()
        msg.header = Header(stamp=header.stamp, frame_id=header.frame_id or 'odom')
        msg.info.map_load_time = header.stamp
        msg.info.resolution = float(resolution)
        msg.info.width = msg.info.height = cells
        msg.info.origin.position.x, msg.info.origin.position.y = float(origin[0]), float(origin[1])
        msg.info.origin.orientation.w = 1.0
        msg.data = field_occupancy(h, self.params.field_h_max).tolist()
        self.field_pub.publish(msg)

    def _report(self, level, message, values=None):
        def build():
            status = make_status(NODE_NAME, level, message, {**(values or {}),
                                                             **self.drops.values()})
            array = DiagnosticArray(status=[status])
            array.header.stamp = self.get_clock().now().to_msg()
            return array
        self.publish_if_matched(self.diagnostics_pub, build)


def main(args=None):
    """Run the barrier node (``ros2 run dlgp_cbf_ros barrier_node``)."""
    return run_node(BarrierNode, PARAMETERS + MANAGED_PARAMETERS, DESCRIPTION, args)


if __name__ == '__main__':
    main()

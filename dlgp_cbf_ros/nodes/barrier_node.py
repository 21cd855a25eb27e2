"""Barrier node: obstacle cells + odometry -> CBF constraint at the virtual leading point.

Thin ROS wrapper around :mod:`dlgp_cbf_ros.barrier`. It converts messages, applies the explicit
training-set selection (:mod:`dlgp_cbf_ros.barrier.sampling`), refits once per new
``obstacle_cells`` message and evaluates h, grad h and dh/dt at p + L [cos th, sin th]. The
``barrier/constraint`` layout, the stamps and the pairing rules are those of docs/design.md.
"""

import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.qos import QoSProfile
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header

from dlgp_cbf_ros.barrier.configured import BARRIERS, make_barrier, training_set
from dlgp_cbf_ros.barrier.sampling import STRATEGIES
from dlgp_cbf_ros.nodes.common import (MANAGED_PARAMETERS, ManagedNode, MAP_QOS, sensor_qos,
                                       ParamSpec, STAGE_QOS, make_cloud, make_status,
                                       read_cloud, run_node, stamp_key, stamp_to_sec, yaw_of)

NODE_NAME = 'barrier_node'
CELL_FIELDS = ('x', 'y', 'vx', 'vy')
CONSTRAINT_FIELDS = ('x', 'y', 'h', 'grad_x', 'grad_y', 'dh_dt')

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
        self._pending_cells = {}
        self._pending_odom = {}
        self._latest_cells = None
        self._fitted_cells = None

    # --- input -------------------------------------------------------------------------------

    def on_cells(self, msg):
        """Store one obstacle_cells message (malformed ones are logged and dropped)."""
        try:
            columns = read_cloud(msg, required=CELL_FIELDS)
            points = np.column_stack([columns['x'], columns['y']]).astype(float)
            velocities = np.column_stack([columns['vx'], columns['vy']]).astype(float)
            if not (np.all(np.isfinite(points)) and np.all(np.isfinite(velocities))):
                raise ValueError('NaN or infinite cell coordinates or velocities')
        except ValueError as error:
            self._report(DiagnosticStatus.ERROR, f'dropped malformed obstacle_cells: {error}')
            self.get_logger().warning(f'dropped malformed obstacle_cells: {error}')
            return
        cells = (msg.header, points.reshape(-1, 2), velocities.reshape(-1, 2))
        if self.params.sync_mode == 'exact':
            key = stamp_key(msg.header.stamp)
            self._pending_cells[key] = cells
            self._trim(self._pending_cells)
            self._process_exact(key)
        else:
            self._latest_cells = cells

    def on_odom(self, msg):
        """Evaluate the barrier for one odometry message (paired or newest-fit, per sync mode)."""
        pose = msg.pose.pose
        values = (pose.position.x, pose.position.y, yaw_of(pose.orientation))
        if not all(math.isfinite(value) for value in values):
            self._report(DiagnosticStatus.ERROR, 'dropped odometry with a non-finite pose')
            self.get_logger().warning('dropped odometry with a non-finite pose')
            return
        if self.params.sync_mode == 'exact':
            key = stamp_key(msg.header.stamp)
            self._pending_odom[key] = msg
            self._trim(self._pending_odom)
            self._process_exact(key)
            return
        if self._latest_cells is None:
            self._report(DiagnosticStatus.WARN, 'no obstacle_cells received yet; not publishing')
            return
        age = stamp_to_sec(msg.header.stamp) - stamp_to_sec(self._latest_cells[0].stamp)
        if age > self.params.input_timeout:
            self._report(DiagnosticStatus.WARN, f'obstacle_cells stale ({age:.3f} s old); '
                         'not publishing', {'cells_age': age})
            return
        self._evaluate(msg, self._latest_cells)

    def _trim(self, queue):
        while len(queue) > self.params.exact_queue_size:
            del queue[min(queue)]

    def _process_exact(self, key):
        if key not in self._pending_cells or key not in self._pending_odom:
            return
        cells, odom = self._pending_cells.pop(key), self._pending_odom.pop(key)
        # Anything older can no longer be paired: lockstep inputs arrive in stamp order.
        for queue in (self._pending_cells, self._pending_odom):
            for old in [k for k in queue if k < key]:
                del queue[old]
        self._evaluate(odom, cells)

    # --- core calls ---------------------------------------------------------------------------

    def _evaluate(self, odom, cells):
        header, points, velocities = cells
        if header.frame_id and odom.header.frame_id and header.frame_id != odom.header.frame_id:
            self._report(DiagnosticStatus.ERROR, f'obstacle_cells frame {header.frame_id!r} is '
                         f'not the odometry frame {odom.header.frame_id!r}; dropped')
            return
        pose = odom.pose.pose
        robot = np.array([pose.position.x, pose.position.y])
        yaw = yaw_of(pose.orientation)
        if self._fitted_cells is not cells:
            self._fit(points, velocities, robot, header)
            self._fitted_cells = cells
        distance = self.params.leading_point_distance
        leading = robot + distance * np.array([math.cos(yaw), math.sin(yaw)])
        value = self.barrier.evaluate(leading)
        out_header = Header(stamp=odom.header.stamp, frame_id=odom.header.frame_id or 'odom')
        if value.constrained:
            columns = {'x': [leading[0]], 'y': [leading[1]], 'h': [value.h],
                       'grad_x': [value.grad[0]], 'grad_y': [value.grad[1]],
                       'dh_dt': [value.dh_dt]}
        else:
            columns = {name: [] for name in CONSTRAINT_FIELDS}
        self.constraint_pub.publish(make_cloud(out_header, columns, dtype=np.float64))
        fit = self.barrier.fit_status
        level = DiagnosticStatus.WARN if fit.degraded else DiagnosticStatus.OK
        self._report(level, f'{value.status.value}; {fit.message}',
                     {'h': float(value.h), 'dh_dt': float(value.dh_dt),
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
        status = make_status(NODE_NAME, level, message, values or {})
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_pub.publish(array)


def main(args=None):
    """Run the barrier node (``ros2 run dlgp_cbf_ros barrier_node``)."""
    return run_node(BarrierNode, PARAMETERS + MANAGED_PARAMETERS, DESCRIPTION, args)


if __name__ == '__main__':
    main()

"""ROS 2 node of the local perception pipeline (paper section III-A).

Subscribes ``scan`` (sensor-data QoS) and ``odom``; for every scan paired with a robot pose at its
stamp publishes ``obstacle_grid``, ``obstacle_memory``, ``obstacle_cells``, ``tracked_obstacles``,
``tracked_obstacles/markers`` and ``diagnostics`` (layouts: the README's Design and Perception
sections). With ``memory`` on (default) ``obstacle_cells``, ``tracked_obstacles`` and
``obstacle_memory`` hold this scan and the remembered content; off, this scan only.
A scan without a trustworthy pose is dropped (and reported on ``diagnostics``): nothing is
published for it. So is a malformed scan or odometry message (:func:`validate_scan`,
:func:`dlgp_cbf_ros.nodes.input_checks.odometry_pose`), a scan whose stamp is not after the
newest scan's and odometry older than the newest; every drop is counted by reason on
``diagnostics``. Stamps that jump back by more than
:data:`~dlgp_cbf_ros.nodes.input_checks.CLOCK_RESET_JUMP` (a new episode) restart the node: no
tracks, no memory, no odometry, no waiting scans.
"""

from array import array
from collections import deque
import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Point
from nav_msgs.msg import OccupancyGrid, Odometry
import numpy as np
from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import LaserScan, PointCloud2
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

from dlgp_cbf_ros.nodes.clouds import make_cloud
from dlgp_cbf_ros.nodes.input_checks import InputRejected, odometry_pose, WORLD_FRAMES
from dlgp_cbf_ros.nodes.managed import MANAGED_PARAMETERS, ManagedNode, run_node
from dlgp_cbf_ros.nodes.messages import make_status, quaternion_from_yaw
from dlgp_cbf_ros.nodes.parameters import ParamSpec
from dlgp_cbf_ros.nodes.qos import MAP_QOS, RELIABLE_QOS, sensor_qos, STAGE_QOS
from dlgp_cbf_ros.perception.kalman import KalmanParams
from dlgp_cbf_ros.perception.measurement import ShapeParams
from dlgp_cbf_ros.perception.memory import MemoryParams
from dlgp_cbf_ros.perception.pipeline import CELL_POINTS, PerceptionParams, PerceptionPipeline
from dlgp_cbf_ros.perception.pose_buffer import NO_EXACT_MATCH, NOT_YET, PoseBuffer, TOO_OLD
from dlgp_cbf_ros.perception.tracking import TrackerParams

NODE_NAME = 'perception_node'
DESCRIPTION = ('perception_node: LaserScan + odometry -> robot-centred obstacle grid, DBSCAN '
               'clusters, bounding ellipses, Kalman tracks, the per-cell velocity grid and the '
               'odom-fixed obstacle memory.')

PARAMETERS = (
    ParamSpec('sync_mode', 'exact', 'exact: pair each scan with the odometry of the identical '
              'stamp (lockstep); latest: interpolate the odometry at the scan stamp',
              choices=('exact', 'latest')),
    ParamSpec('frame_id', 'odom', 'world frame of every output'),
    ParamSpec('resolution', 0.1, 'grid cell edge', 0.01, 1.0, unit='m'),
    ParamSpec('grid_size', 12.0, 'edge of the square robot-centred grid', 1.0, 100.0, unit='m'),
    ParamSpec('scan_offset_x', 0.0, 'LiDAR x in base_footprint', -5.0, 5.0, unit='m'),
    ParamSpec('scan_offset_y', 0.0, 'LiDAR y in base_footprint', -5.0, 5.0, unit='m'),
    ParamSpec('scan_offset_yaw', 0.0, 'LiDAR yaw in base_footprint', -math.pi, math.pi,
              unit='rad'),
    ParamSpec('cluster_eps', 0.5, 'DBSCAN neighbourhood radius', 0.01, 5.0, unit='m'),
    ParamSpec('cluster_min_samples', 4, 'DBSCAN core-point count (point included)', 1, 100),
    ParamSpec('max_cluster_extent', 3.0, 'larger clusters (bounding-box diagonal) stay '
              'untracked obstacles', 0.1, 100.0, unit='m'),
    ParamSpec('max_cluster_cells', 500, 'clusters with more cells stay untracked obstacles',
              1, 1000000),
    ParamSpec('split_shared_clusters', True, 'a cluster holding the predicted centres of two '
              'confirmed tracks, one of them moving, is split between them before it is '
              'measured (two people passing within cluster_eps stay two tracks; false: as '
              'published)'),
    ParamSpec('split_round_parts', False, 'a cluster whose 8-connected parts are all separate '
              'circles (no two overlap) is measured as those circles: two people side by side '
              'within cluster_eps, never tracked apart, are two obstacles (false: as '
              'published)'),
    ParamSpec('max_frame_gap', 1.0, 'a longer time between scans resets the tracks', 0.01,
              100.0, unit='s'),
    ParamSpec('min_semi_axis', 0.05, 'lower bound of ellipse semi-axes', 0.001, 1.0, unit='m'),
    ParamSpec('shape_aware_centres', True, 'track round obstacles by a fitted circle centre '
              '(false: minimum bounding ellipse only, as published)'),
    ParamSpec('circle_max_radius', 1.0, 'largest radius of the circle model', 0.01, 10.0,
              unit='m'),
    ParamSpec('circle_max_rms', 0.02, 'largest RMS residual of the circle model', 0.001, 1.0,
              unit='m'),
    ParamSpec('circle_min_points', 6, 'fewest endpoints for the circle model', 3, 10000),
    ParamSpec('gate_distance', 1.0, 'association gate d_max', 0.01, 10.0, unit='m'),
    ParamSpec('gate_mahalanobis', 3.72,
              'association gate on the innovation Mahalanobis norm of the centre (3.72: '
              'chi-square 2 dof, 99.9 %; 0: off)', 0.0, 100.0),
    ParamSpec('unpaired_cost', 0.0, 'association cost of leaving a track or a measurement '
              'unpaired (0: as many pairs as the gates allow, as published; > 0: minimum total '
              'cost, so two far pairs never replace a close one)', 0.0, 10.0, unit='m'),
    ParamSpec('gate_max_growth', 0.0, 'a confirmed track reported moving is not associated '
              'with a measurement whose major semi-axis is larger than its own by more than '
              'this: the mover merged with what it passes (0: off, as published; '
              'docs/perception.md)', 0.0, 10.0, unit='m'),
    ParamSpec('gate_round_tracks_only', False, 'gate_max_growth applies only to tracks '
              'fitted as a circle at least once, not to wall fragments reported moving '
              '(false: every moving track; docs/perception.md)'),
    ParamSpec('occluded_constant_velocity', False, "zero a track's acceleration after an "
              'update with a partly hidden bounding ellipse, so it is not extrapolated from '
              'the last clear views (false: as published; docs/perception.md)'),
    ParamSpec('confirm_hits', 3, 'updates before a track is published', 1, 100),
    ParamSpec('max_misses', 5, 'missed scans before a confirmed track is deleted', 0, 1000),
    ParamSpec('max_tracks', 128, 'simultaneous tracks; ids are in [0, max_tracks)', 1, 100000),
    ParamSpec('velocity_significance', 2.5, 'report a velocity only if its Mahalanobis norm '
              '(filter or window test) is at least this (0: always)', 0.0, 10.0),
    ParamSpec('velocity_window', 1.0, 'span of the window test: constant velocity fitted to '
              'the circle centres measured in this window (0: filter test only, as before)',
              0.0, 10.0, unit='s'),
    ParamSpec('axial_velocity_elongation', 3.0, 'a track never fitted as a circle with a >= '
              'this x b (a wall piece) is tested and reported with its velocity across its '
              'major axis only: its visible part slides along it (0: off, as published; '
              'docs/perception.md)', 0.0, 100.0),
    ParamSpec('jerk_noise_density', 0.05, 'white-jerk spectral density of the centre', 1e-6,
              100.0, unit='m^2/s^5'),
    ParamSpec('shape_noise_density', 0.01, 'random-walk density of the semi-axes', 1e-8, 10.0,
              unit='m^2/s'),
    ParamSpec('theta_noise_density', 0.1, 'random-walk density of the orientation', 1e-8, 10.0,
              unit='rad^2/s'),
    ParamSpec('position_noise', 0.02, 'measurement noise of the centre', 1e-4, 10.0, unit='m'),
    ParamSpec('axis_noise', 0.05, 'measurement noise of the semi-axes', 1e-4, 10.0, unit='m'),
    ParamSpec('theta_noise', 0.2, 'measurement noise of the orientation', 1e-4, 10.0,
              unit='rad'),
    ParamSpec('initial_speed_std', 1.5, 'prior velocity std of a new track', 1e-3, 100.0,
              unit='m/s'),
    ParamSpec('initial_accel_std', 1.0, 'prior acceleration std of a new track', 1e-3, 100.0,
              unit='m/s^2'),
    ParamSpec('pose_history', 2.0, 'odometry kept for interpolation', 0.1, 60.0, unit='s'),
    ParamSpec('max_pose_extrapolation', 0.0, 'latest mode: extrapolate the pose at most this '
              'past the newest odometry', 0.0, 1.0, unit='s'),
    ParamSpec('odom_timeout', 0.5, 'a scan still without a pose after waiting this long '
              '(wall clock) is dropped: stale odometry', 0.01, 60.0, unit='s'),
    ParamSpec('max_pending_scans', 5, 'scans kept while waiting for their pose', 1, 100),
    ParamSpec('cell_points', 'mean_return', 'point published per occupied cell on '
              'obstacle_cells: mean_return (mean of the returns in the cell, on the surface) or '
              'centre (the cell centre, as the paper; up to half a cell off the surface)',
              choices=CELL_POINTS),
    ParamSpec('memory', True, 'odom-fixed obstacle memory: remembered static cells and coasting '
              'tracks join obstacle_cells and tracked_obstacles (false: this scan only, as '
              'published)'),
    ParamSpec('memory_timeout', 10.0, 'a remembered cell outside the blind zone is forgotten '
              'this long after it was last seen', 0.1, 600.0, unit='s'),
    ParamSpec('memory_blind_timeout', 600.0, 'the same bound inside the blind zone (nearer '
              'than range_min): a backstop, the travel bound is the one that matters there',
              0.1, 3600.0, unit='s'),
    ParamSpec('memory_max_travel', 10.0, 'a remembered cell is forgotten once the robot has '
              'travelled this far since it was last seen (path + min(distance, range_min) x '
              'rotation)', 0.1,
              1000.0, unit='m'),
    ParamSpec('memory_track_timeout', 2.0, 'a confirmed track hidden from the scan coasts '
              '(reported at its prediction) for at most this long (replaces max_misses)', 0.01,
              60.0, unit='s'),
    ParamSpec('memory_track_max_std', 0.5, 'a coasting track is deleted once the std of its '
              'predicted centre exceeds this', 0.01, 10.0, unit='m'),
    ParamSpec('memory_blind_track_timeout', 20.0, 'a coasting mover whose predicted outline '
              'reaches into the blind zone (nearer than range_min) and is not refuted by returns '
              'from beyond its core '
              'is kept this long unseen instead of memory_track_timeout, whatever its '
              'covariance (0: off)', 0.0, 600.0, unit='s'),
    ParamSpec('memory_round_outlines', True, 'remember the whole outline of a static obstacle '
              'measured as a circle, not only the cells seen (the side the robot passes is '
              'seen at a grazing angle, if at all), except cells a beam of the scan proves '
              'free'),
    ParamSpec('memory_round_parts', False, 'with memory_round_outlines, a static cluster '
              'that is not one circle (obstacles nearer each other than cluster_eps) gives the '
              'outlines of those of its 8-connected parts that are circles'),
    ParamSpec('memory_hidden_lanes', False, 'a mover hidden in the blind zone may be anywhere '
              'on its line of travel within its speed x unseen time of where it was last '
              'measured, either way (it may stop or turn back), except where the scan refutes '
              'it: report all of it, not only the constant-velocity prediction'),
    ParamSpec('footprint_radius', 0.124, 'robot footprint radius about the LiDAR '
              '(memory_hidden_lanes: lane hypotheses overlapping the robot are dropped; the '
              "launcher sets the world's robot model)", 0.01, 5.0, unit='m'),
    ParamSpec('memory_hidden_skip_background', False, 'a track hidden in the blind zone is not '
              'associated with a measurement of background cells (a hidden mover does not '
              'reappear as a long-static obstacle; needs memory_background_age > 0)'),
    ParamSpec('memory_newcomer_cells', False, 'background segmentation: a cell occupied '
              'where the previous scan saw free space (and, while it stays occupied, each scan '
              'after) is not background unless static for memory_background_age itself, and '
              'background does not spread through it (a mover passing within a cell of a wall '
              'is not merged with the wall; needs memory_background_age > 0)'),
    ParamSpec('memory_unobserved_frontier', False, 'also report, as remembered cells (value '
              '50), the cells within 1.5 m of the LiDAR that no scan has proven free and that '
              'border cells one has: the robot keeps its distance from space it never saw '
              'empty, such as the far side of an obstacle it drives around in the blind zone'),
    ParamSpec('memory_frontier_blind_only', False, 'with memory_unobserved_frontier, report '
              'only the frontier cells inside the minimum range (plus half a cell diagonal), '
              'which no scan can prove free any more; beyond it the LiDAR still sees what is '
              'there once a beam reaches it'),
    ParamSpec('memory_blind_silhouettes', True, 'a coasting mover last measured as a circle, '
              'its outline in the blind zone, is corrected by the run of too-close (-inf, '
              'REP-117) beams that fits its radius and prediction: it is followed while it '
              'turns back or stops unseen (needs memory_blind_track_timeout > 0; no effect '
              'with a driver that drops the returns inside its minimum range)'),
    ParamSpec('memory_cut_silhouettes', True, 'with memory_blind_silhouettes, a run of '
              'too-close beams whose two edge beams return from the mover itself (it straddles '
              'the minimum range) also corrects its track, by the circle of its radius through '
              'the two returns'),
    ParamSpec('memory_silhouette_peak_speed', False, 'with memory_blind_silhouettes, a '
              'silhouette may lie off the prediction by a turn back at the largest speed the '
              'track was estimated at over its last velocity_window of views, not only at its '
              'current estimate (a mover turning back at the edge of the blind zone)'),
    ParamSpec('memory_silhouette_renews', False, 'with memory_blind_silhouettes, a silhouette '
              'that corrects a hidden mover restarts its memory_blind_track_timeout, which then '
              'bounds the time since its last view or fitting silhouette'),
    ParamSpec('memory_hidden_needs_shadow', False, 'a mover hidden in the blind zone whose '
              'predicted outline has left it stays hidden only while a beam through its core '
              'reads too close (-inf); otherwise it coasts under memory_track_timeout (false: '
              'hidden until evidence drops it; with a driver that drops too-close returns it is '
              'released as soon as it leaves the blind zone)'),
    ParamSpec('memory_too_close_bearings', True, 'a remembered cell in the blind zone every '
              'beam through which reads too close (-inf, REP-117) is seen on its bearing: the '
              "robot's turns do not add to its travel, only its path does (no effect with a "
              'driver that drops the returns inside its minimum range)'),
    ParamSpec('memory_too_close_shadows', True, 'a remembered cell one beam through which '
              'reads too close (-inf, REP-117) is in the shadow of something nearer than the '
              'minimum range: it is kept as a blind cell (memory_blind_timeout, cleared only by '
              "returns from beyond it) and the robot's turns do not add to its travel (no "
              'effect with a driver that drops the returns inside its minimum range)'),
    ParamSpec('memory_too_close_phantoms', True, 'a too-close beam (-inf, REP-117) through '
              'no seen, remembered or coasting cell inside the minimum range gets a phantom '
              'point footprint_radius + memory_phantom_clearance from the LiDAR on obstacle_cells '
              '(at rest, not remembered, not on obstacle_memory): an obstacle the memory never '
              'had (a mover that entered the blind zone untracked) is assumed as near as it can '
              'be short of a contact (no effect with a driver that drops the returns inside its '
              'minimum range, nor on MPC-DCBF, which reads tracked_obstacles)'),
    ParamSpec('memory_phantom_clearance', 0.1, 'with memory_too_close_phantoms, where a phantom '
              "is beyond the footprint (the barrier's safety margin keeps the robot from "
              'approaching it)', 0.0, 1.0, unit='m'),
    ParamSpec('memory_clear_footprint', False, 'no cell whose centre lies within '
              'footprint_radius of the LiDAR is remembered: the robot stands there (a round '
              "outline's cell under the robot otherwise stays for memory_blind_timeout, and the "
              "planner finds the robot's own cell occupied; docs/perception.md)"),
    ParamSpec('memory_background_age', 1.0, 'background segmentation: a cell the memory has '
              'held as static this long (and the occupied cells touching it) is never clustered '
              'with other cells, so a mover beside a wall is its own obstacle (0: off)', 0.0,
              60.0, unit='s'),
)


# Largest LaserScan accepted (beams); a VLP-16 flattened at 0.1 deg has 3600.
MAX_SCAN_BEAMS = 100_000
# A scan's angle_max may be off the one its range count implies by this many increments.
RANGE_COUNT_TOLERANCE = 1.0


def validate_scan(msg, world_frame):
    """Check a ``sensor_msgs/LaserScan`` before it waits for its pose.

    The LiDAR's pose in ``base_footprint`` is given by the ``scan_offset_*`` parameters (there is
    no tf), so any sensor frame is accepted, but not a world frame (REP-105 ``earth``, ``map``,
    ``odom``, or ``world_frame``): a scan must be in the robot's frame.

    Raises
    ------
    InputRejected
        ``wrong_frame``; ``too_large`` beyond :data:`MAX_SCAN_BEAMS` beams; ``bad_angles`` if
        ``angle_min``, ``angle_max`` or ``angle_increment`` is not finite, the increment is not
        positive (angles are counter-clockwise) or the beams span more than one turn;
        ``range_count`` if the number of ranges differs from the one the angles give by more than
        :data:`RANGE_COUNT_TOLERANCE`; ``bad_range_limits`` unless 0 <= range_min < range_max.
    """
    frame_id = msg.header.frame_id
    if frame_id in WORLD_FRAMES or frame_id == world_frame:
        raise InputRejected('wrong_frame', f'scan in the world frame {frame_id!r}, need the '
                            'sensor frame')
    beams = len(msg.ranges)
    if beams > MAX_SCAN_BEAMS:
        raise InputRejected('too_large', f'scan has {beams} ranges, more than {MAX_SCAN_BEAMS}')
    angles = (msg.angle_min, msg.angle_max, msg.angle_increment)
    if not (all(math.isfinite(value) for value in angles) and msg.angle_increment > 0.0):
        raise InputRejected('bad_angles', f'scan angles (min, max, increment) = {angles}: need '
                            'finite values and a positive increment')
    expected = (msg.angle_max - msg.angle_min) / msg.angle_increment + 1.0
    if abs(expected - beams) > RANGE_COUNT_TOLERANCE:
        raise InputRejected('range_count', f'scan has {beams} ranges, its angles give '
                            f'{expected:.1f}')
    if (beams - 1) * msg.angle_increment > 2.0 * math.pi + msg.angle_increment:
        raise InputRejected('bad_angles', f'{beams} beams of {msg.angle_increment} rad span '
                            'more than one turn')
    if not (math.isfinite(msg.range_min) and 0.0 <= msg.range_min < msg.range_max):
        raise InputRejected('bad_range_limits', f'scan range limits [{msg.range_min}, '
                            f'{msg.range_max}]: need 0 <= range_min < range_max')


def pipeline_params(values):
    """Build :class:`PerceptionParams` from the declared parameter values."""
    memory = None
    if values.memory:
        memory = MemoryParams(static_timeout=values.memory_timeout,
                              blind_timeout=values.memory_blind_timeout,
                              max_travel=values.memory_max_travel,
                              track_timeout=values.memory_track_timeout,
                              track_max_std=values.memory_track_max_std,
                              background_age=values.memory_background_age,
                              blind_track_timeout=values.memory_blind_track_timeout,
                              round_outlines=values.memory_round_outlines,
                              round_parts=values.memory_round_parts,
                              hidden_lanes=values.memory_hidden_lanes,
                              footprint_radius=values.footprint_radius,
                              hidden_skip_background=values.memory_hidden_skip_background,
                              newcomer_cells=values.memory_newcomer_cells,
                              unobserved_frontier=values.memory_unobserved_frontier,
                              frontier_blind_only=values.memory_frontier_blind_only,
                              blind_silhouettes=values.memory_blind_silhouettes,
                              cut_silhouettes=values.memory_cut_silhouettes,
                              silhouette_peak_speed=values.memory_silhouette_peak_speed,
                              silhouette_renews=values.memory_silhouette_renews,
                              hidden_needs_shadow=values.memory_hidden_needs_shadow,
                              too_close_bearings=values.memory_too_close_bearings,
                              too_close_shadows=values.memory_too_close_shadows,
                              too_close_phantoms=values.memory_too_close_phantoms,
                              phantom_clearance=values.memory_phantom_clearance,
                              clear_footprint=values.memory_clear_footprint)
    return PerceptionParams(
        resolution=values.resolution, grid_size=values.grid_size,
        scan_offset=(values.scan_offset_x, values.scan_offset_y, values.scan_offset_yaw),
        cluster_eps=values.cluster_eps, cluster_min_samples=values.cluster_min_samples,
        max_cluster_extent=values.max_cluster_extent,
        max_cluster_cells=values.max_cluster_cells, max_frame_gap=values.max_frame_gap,
        shape=ShapeParams(values.min_semi_axis, values.shape_aware_centres,
                          values.circle_max_radius, values.circle_max_rms,
                          values.circle_min_points),
        tracker=TrackerParams(
            gate_distance=values.gate_distance, gate_mahalanobis=values.gate_mahalanobis,
            unpaired_cost=values.unpaired_cost, gate_max_growth=values.gate_max_growth,
            gate_round_tracks_only=values.gate_round_tracks_only,
            occluded_constant_velocity=values.occluded_constant_velocity,
            confirm_hits=values.confirm_hits, max_misses=values.max_misses,
            max_tracks=values.max_tracks, velocity_significance=values.velocity_significance,
            velocity_window=values.velocity_window,
            axial_velocity_elongation=values.axial_velocity_elongation,
            min_semi_axis=values.min_semi_axis,
            kalman=KalmanParams(
                values.jerk_noise_density, values.shape_noise_density,
                values.theta_noise_density, values.position_noise, values.axis_noise,
                values.theta_noise, values.initial_speed_std, values.initial_accel_std)),
        memory=memory, cell_points=values.cell_points,
        split_shared_clusters=values.split_shared_clusters,
        split_round_parts=values.split_round_parts)


def grid_message(header, geometry, values):
    """``nav_msgs/OccupancyGrid`` of ``values`` (height, width) in 0..100, row-major from (0, 0).

    ``obstacle_grid``: M_o, 0 free, 100 occupied. ``obstacle_memory``: 100 seen in this scan,
    50..99 remembered (trust decaying), 0 free or unknown.
    """
    msg = OccupancyGrid(header=header)
    msg.info.map_load_time = header.stamp
    msg.info.resolution = geometry.resolution
    msg.info.width = geometry.width
    msg.info.height = geometry.height
    msg.info.origin.position.x = geometry.origin_x
    msg.info.origin.position.y = geometry.origin_y
    msg.info.origin.orientation.w = 1.0
    msg.data = array('b', np.asarray(values, dtype=np.int8).tobytes())
    return msg


def cells_message(header, centres, velocities, track_ids):
    """``obstacle_cells``: float32 x, y, vx, vy and int32 track_id per occupied cell."""
    return make_cloud(header, {
        'x': centres[:, 0].astype(np.float32), 'y': centres[:, 1].astype(np.float32),
        'vx': velocities[:, 0].astype(np.float32), 'vy': velocities[:, 1].astype(np.float32),
        'track_id': np.asarray(track_ids, dtype=np.int32)})


TRACK_FIELDS = ('x', 'y', 'a', 'b', 'theta', 'vx', 'vy', 'ax', 'ay', 'unseen_time')


def tracks_message(header, tracks):
    """``tracked_obstacles``: float64 ellipse/velocity/acceleration/unseen_time, int32 id."""
    columns = {name: np.array([getattr(t, name) for t in tracks], dtype=np.float64)
               for name in TRACK_FIELDS}
    columns['id'] = np.array([t.id for t in tracks], dtype=np.int32)
    return make_cloud(header, columns)


def markers_message(header, tracks):
    """Build the RViz markers: one ellipse, velocity arrow and id label per confirmed track.

    Tracks measured in this scan are orange, coasting ones grey.
    """
    markers = [Marker(header=header, action=Marker.DELETEALL)]
    for track in tracks:
        ellipse = Marker(header=header, ns='ellipses', id=track.id, type=Marker.CYLINDER)
        ellipse.pose.position.x, ellipse.pose.position.y = track.x, track.y
        ellipse.pose.orientation = quaternion_from_yaw(track.theta)
        ellipse.scale.x, ellipse.scale.y, ellipse.scale.z = 2.0 * track.a, 2.0 * track.b, 0.05
        colour = (1.0, 0.5, 0.0) if track.unseen_time == 0.0 else (0.6, 0.6, 0.6)
        ellipse.color.r, ellipse.color.g, ellipse.color.b = colour
        ellipse.color.a = 0.5
        arrow = Marker(header=header, ns='velocities', id=track.id, type=Marker.ARROW)
        arrow.points = [Point(x=track.x, y=track.y),
                        Point(x=track.x + track.vx, y=track.y + track.vy)]
        arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.04, 0.08, 0.1
        arrow.color.r, arrow.color.a = 1.0, 1.0
        label = Marker(header=header, ns='ids', id=track.id, type=Marker.TEXT_VIEW_FACING,
                       text=str(track.id))
        label.pose.position.x, label.pose.position.y = track.x, track.y
        label.pose.position.z = 0.3
        label.scale.z = 0.25
        label.color.r = label.color.g = label.color.b = label.color.a = 1.0
        markers += [ellipse, arrow, label]
    return MarkerArray(markers=markers)


class PerceptionNode(ManagedNode):
    """Thin ROS wrapper around :class:`PerceptionPipeline`; see the module docstring.

    A lifecycle node (:class:`ManagedNode`). An activation starts from no odometry and no
    waiting scans; the tracks and the obstacle memory of the pipeline live from configure to
    cleanup (they age with message time and travel as usual) or to a clock reset.
    """

    def __init__(self, **node_kwargs):
        super().__init__(NODE_NAME, PARAMETERS, **node_kwargs)

    def build(self, params):
        """Build the pipeline and the interfaces."""
        self.exact = params.sync_mode == 'exact'
        self.pipeline = PerceptionPipeline(pipeline_params(params))
        self.grid_pub = self.create_managed_publisher(OccupancyGrid, 'obstacle_grid', MAP_QOS)
        self.memory_pub = self.create_managed_publisher(OccupancyGrid, 'obstacle_memory',
                                                        MAP_QOS)
        self.cells_pub = self.create_managed_publisher(PointCloud2, 'obstacle_cells', STAGE_QOS)
        self.tracks_pub = self.create_managed_publisher(PointCloud2, 'tracked_obstacles',
                                                        STAGE_QOS)
        self.markers_pub = self.create_managed_publisher(MarkerArray, 'tracked_obstacles/markers',
                                                         RELIABLE_QOS)
        self.diagnostics_pub = self.create_managed_publisher(DiagnosticArray, 'diagnostics', 10)
        self.create_managed_subscription(LaserScan, 'scan', self.on_scan,
                                         sensor_qos(params.sync_mode))
        self.create_managed_subscription(Odometry, 'odom', self.on_odom,
                                         sensor_qos(params.sync_mode))
        # Steady clock: waiting for odometry must expire even when sim time stands still.
        self.create_managed_timer(params.odom_timeout / 2.0, self.process_pending,
                                  clock=Clock(clock_type=ClockType.STEADY_TIME))

    def reset_inputs(self):
        """Forget the odometry and the scans received before this activation."""
        self.poses = PoseBuffer(self.params.pose_history, self.params.max_pose_extrapolation)
        self.pending = deque()

    def restart_timeline(self):
        """Clock reset (a new episode): a new pipeline, no odometry and no waiting scans."""
        for _ in self.pending:
            self.drops.count('scan', 'clock_reset')
        self.pipeline = PerceptionPipeline(pipeline_params(self.params))
        self.reset_inputs()
        self.report(DiagnosticStatus.WARN, 'clock reset: stamps jumped back; tracks, memory, '
                    'odometry and waiting scans forgotten', math.nan)

    def report_drop(self, topic, rejected):
        """Report a dropped message on diagnostics."""
        self.report(DiagnosticStatus.WARN, f'{topic} dropped ({rejected.reason}): {rejected}',
                    math.nan)

    def on_odom(self, msg):
        """Store the pose (malformed or out-of-order odometry is dropped and counted)."""
        pose = odometry_pose(msg, self.params.frame_id)
        self.poses.add(self.accept_stamp('odom', msg.header.stamp), pose)
        self.process_pending()

    def on_scan(self, msg):
        """Queue the scan until its pose is known (malformed or out-of-order: dropped)."""
        validate_scan(msg, self.params.frame_id)
        stamp = self.accept_stamp('scan', msg.header.stamp, allow_repeat=False)
        self.pending.append((stamp, msg, time.monotonic()))
        if len(self.pending) > self.params.max_pending_scans:
            self._drop_scan(self.pending.popleft()[0], 'queue_full', 'no pose before '
                            f'{self.params.max_pending_scans} newer scans')
        self.process_pending()

    def process_pending(self):
        """Process queued scans, oldest first, as soon as their pose is available."""
        while self.pending:
            stamp, msg, arrival = self.pending[0]
            lookup = self.poses.lookup(stamp, exact=self.exact)
            if lookup.pose is None:
                waited = time.monotonic() - arrival
                if lookup.status == NOT_YET and waited <= self.params.odom_timeout:
                    return      # wait for odometry at or after the scan stamp
                reason, text = {
                    TOO_OLD: ('pose_too_old', 'older than the odometry history'),
                    NO_EXACT_MATCH: ('no_exact_pose',
                                     'no odometry with the same stamp (exact sync)'),
                    NOT_YET: ('stale_odometry', 'stale odometry')}[lookup.status]
                self.pending.popleft()
                self._drop_scan(stamp, reason, text)
                continue
            self.pending.popleft()
            self.process_scan(stamp, msg, lookup.pose)

    def _drop_scan(self, stamp, reason, text):
        self.drops.count('scan', reason)
        self.report(DiagnosticStatus.WARN, f'scan dropped: {text}', stamp)

    def process_scan(self, stamp, msg, pose):
        """Run the pipeline on one scan and publish every output with the scan stamp."""
        angles = msg.angle_min + msg.angle_increment * np.arange(len(msg.ranges))
        try:
            result = self.pipeline.process(np.asarray(msg.ranges, dtype=float), angles, pose,
                                           stamp, msg.range_min, msg.range_max)
        except ValueError as error:     # the core's own checks, behind validate_scan
            self.drops.count('scan', 'rejected_by_pipeline')
            self.report(DiagnosticStatus.ERROR, f'scan rejected: {error}', stamp)
            return
        header = Header(stamp=msg.header.stamp, frame_id=self.params.frame_id)
        # With memory off the outputs hold this scan only (the memory grid is then M_o).
        content = result.memory or result
        self.publish_if_matched(self.grid_pub, lambda: grid_message(
            header, result.geometry, result.grid * np.uint8(100)))
        self.publish_if_matched(self.memory_pub, lambda: grid_message(
            header, result.geometry, result.memory.grid if result.memory is not None
            else result.grid * np.uint8(100)))
        cells = (result.memory.published_cells() if result.memory is not None
                 else (result.cell_points, result.cell_velocities, result.cell_track_ids))
        self.cells_pub.publish(cells_message(header, *cells))
        self.tracks_pub.publish(tracks_message(header, content.tracks))
        if self.markers_pub.get_subscription_count() > 0:
            # Markers are for viewers (RViz, a bag): built only when one is matched.
            self.markers_pub.publish(markers_message(header, content.tracks))
        status = result.status
        level = DiagnosticStatus.WARN if status.degraded else DiagnosticStatus.OK
        self.report(level, '; '.join(status.reasons) or 'ok', stamp, {
            'valid_returns': status.valid_returns, 'dropped_returns': status.dropped_returns,
            'cells': len(content.cell_centres), 'clusters': status.clusters,
            'skipped_clusters': status.skipped_clusters, 'tracks': status.tracks,
            'remembered_cells': status.remembered_cells, 'blind_cells': status.blind_cells,
            'coasting_tracks': status.coasting_tracks, 'phantom_points': status.phantom_points})

    def report(self, level, message, stamp, values=None):
        """Publish one ``DiagnosticArray`` about the scan or odometry of ``stamp`` [s]."""
        def build():
            entries = {'stamp': float(stamp), **(values or {}), **self.drops.values()}
            array_msg = DiagnosticArray()
            array_msg.header.stamp = self.get_clock().now().to_msg()
            array_msg.status = [make_status(NODE_NAME, level, message, entries)]
            return array_msg
        self.publish_if_matched(self.diagnostics_pub, build)
        if level != DiagnosticStatus.OK:
            self.get_logger().debug(message)


def main(args=None):
    """Entry point of ``ros2 run dlgp_cbf_ros perception_node``."""
    return run_node(PerceptionNode, PARAMETERS + MANAGED_PARAMETERS, DESCRIPTION, args)


if __name__ == '__main__':
    main()

r"""Fuzz every subscription of every node with malformed messages (hostile inputs).

Each node runs in an in-process executor; a peer node publishes seeded, malformed messages on
every topic the node subscribes to, one case at a time, each preceded by valid partner messages
of the same stamp (so that a message that passes validation is paired and processed), and waits
until the node's callbacks have taken every message of the case. Per case the harness knows which
drop the node must count (``expect``: topic and reason), or that the message is valid or
tolerated (None). Measured per node and topic:

- sent: fuzz messages published (partners not included);
- dropped: fuzz messages the node dropped and counted under this topic (any reason);
- caught: cases with an expected drop whose reason was counted, of those expected;
- escaped: exceptions that left a subscription callback (the harness wraps each callback);
- unexpected: exceptions caught by the node's last-line guard (``unexpected_exception``);
- commands: ``cmd_vel`` published by the controller while this topic was fuzzed (sim node:
  steps taken), all checked;
- bad commands: published ``cmd_vel`` not finite or outside the controller's limits (sim node:
  robot velocities outside its limits);
- lost: messages not delivered within the wait (transport, not the node).

The cases (names in :data:`CASES`): wrong array lengths, NaN and infinity in every field, empty
and huge messages, PointCloud2 with missing fields, a wrong ``point_step`` or ``row_step``,
big-endian data (correctly encoded, and flagged but not encoded) or truncated data, LaserScan with
``angle_increment`` 0, negative or NaN and range counts that do not match, odometry with a
non-unit quaternion, stamps going backwards, invalid stamps, stamps far in the future, a clock
reset to about 0 (a new episode) and frames that are not the documented ones.

Run (full count, a table per node and topic)::

    PYTHONPATH=. ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=157 \\
        .venv/bin/python -m dlgp_cbf_ros.bench.fuzz_nodes --count 1000

``test/test_fuzz_nodes.py`` runs the same harness with a small count.
"""

import argparse
import array
import math
import os
import sys
import time
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from dlgp_cbf_ros.domain import localhost_environment, reserve_domain_id

# Counts per (target, topic) in the normal test run and in the full run.
TEST_COUNT = 60
FULL_COUNT = 1000

# Robot pose of every valid odometry message (x, y, yaw) [m, m, rad] and leading distance [m].
ROBOT = (0.5, -0.2, 0.3)
LEADING = 0.1
GOAL = [5.0, 0.0]
# Timeline of the fuzz: stamps start here and advance one step per case [s].
START_TIME = 100.0
STEP = 0.1
# Stamps of a clock reset (a new episode) are drawn from [0, RESET_STAMP_MAX) [s].
RESET_STAMP_MAX = 0.5
# Controller limits used by every fuzzed controller [m/s, rad/s]; tolerance of the check.
MAX_LINEAR_SPEED = 0.5
MIN_LINEAR_SPEED = -0.1
MAX_ANGULAR_SPEED = 2.0
COMMAND_TOLERANCE = 1e-6
# Beams of a valid scan; beams of a huge one (above perception's cap).
SCAN_BEAMS = 360
HUGE_SCAN_BEAMS = 150_000
# Points of a huge cloud (above MAX_CLOUD_POINTS) and of a large valid one.
HUGE_CLOUD_POINTS = 250_000
LARGE_CLOUD_POINTS = 5_000
# Wall-clock wait for one case's messages to be taken by the node [s].
DELIVERY_TIMEOUT = 10.0

CLOCK_RESET = 'clock_reset'
STAMP_CASES = ('stamp_backwards', 'stamp_invalid_nanosec', 'stamp_far_future', CLOCK_RESET)


@dataclass
class Case:
    """One fuzz message and what the node must do with it.

    Attributes
    ----------
    name : str
        Case name (the rows of the per-case table).
    message : object
        The ROS message published on the fuzzed topic.
    expect : tuple or str or None
        ``(topic, reason)`` the node must count a drop under, ``CLOCK_RESET`` (the node must
        count a clock reset) or None (valid or tolerated: any outcome without an exception).
    prelude : object
        Stamp cases: a valid message of the fuzzed topic at the timeline's stamp, published
        with its partners before the case (so that the topic's newest stamp is known).
    stamp : builtin_interfaces.msg.Time or None
        Stamp the partner messages get (None: the timeline's).
    """

    name: str
    message: object
    expect: object = None
    prelude: object = None
    stamp: object = None


# --- message builders -------------------------------------------------------------------------

def _ros():
    """Import the message modules lazily (rclpy must be importable, not yet initialised)."""
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticStatus
    from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
    from nav_msgs.msg import OccupancyGrid, Odometry
    from sensor_msgs.msg import LaserScan, PointCloud2, PointField
    from std_msgs.msg import Header
    return dict(Time=Time, DiagnosticStatus=DiagnosticStatus, PoseStamped=PoseStamped,
                Twist=Twist, TwistStamped=TwistStamped, OccupancyGrid=OccupancyGrid,
                Odometry=Odometry, LaserScan=LaserScan, PointCloud2=PointCloud2,
                PointField=PointField, Header=Header)


def _stamp(seconds):
    from dlgp_cbf_ros.nodes.messages import sec_to_stamp
    return sec_to_stamp(seconds)


def _header(stamp, frame_id='odom'):
    return _ros()['Header'](stamp=stamp, frame_id=frame_id)


def odometry(stamp, pose=ROBOT, frame_id='odom'):
    """Return a valid ``nav_msgs/Odometry`` at ``pose`` (x, y, yaw)."""
    msg = _ros()['Odometry']()
    msg.header = _header(stamp, frame_id)
    msg.child_frame_id = 'base_footprint'
    msg.pose.pose.position.x, msg.pose.pose.position.y = float(pose[0]), float(pose[1])
    msg.pose.pose.orientation.z = math.sin(pose[2] / 2.0)
    msg.pose.pose.orientation.w = math.cos(pose[2] / 2.0)
    return msg


def laser_scan(stamp, rng, beams=SCAN_BEAMS, frame_id='base_scan'):
    """Return a valid ``sensor_msgs/LaserScan``: returns in 0.3..5 m, a tenth without return."""
    msg = _ros()['LaserScan']()
    msg.header = _header(stamp, frame_id)
    msg.angle_increment = 2.0 * math.pi / beams
    msg.angle_min = -math.pi
    msg.angle_max = msg.angle_min + msg.angle_increment * (beams - 1)
    msg.scan_time = 0.1
    msg.range_min, msg.range_max = 0.12, 10.0
    ranges = rng.uniform(0.3, 5.0, beams)
    ranges[rng.random(beams) < 0.1] = math.inf
    msg.ranges = array.array('f', ranges.astype(np.float32).tobytes())
    return msg


def cloud(stamp, columns, frame_id='odom', big_endian=False):
    """``PointCloud2`` of ``columns`` (name -> typed 1-D array), optionally big-endian."""
    from dlgp_cbf_ros.nodes.clouds import make_cloud
    msg = make_cloud(_header(stamp, frame_id), columns)
    if big_endian:
        swapped = {name: np.asarray(values).astype(np.asarray(values).dtype.newbyteorder('>'))
                   for name, values in columns.items()}
        record = np.dtype([(name, values.dtype) for name, values in swapped.items()])
        packed = np.empty(msg.width, dtype=record)
        for name, values in swapped.items():
            packed[name] = values
        msg.data = packed.tobytes()
        msg.is_bigendian = True
    return msg


def cell_columns(rng, count=20):
    """Columns of valid ``obstacle_cells``: float32 x, y, vx, vy, int32 track_id."""
    points = np.array(ROBOT[:2]) + rng.uniform(-3.0, 3.0, (count, 2))
    velocities = rng.uniform(-0.5, 0.5, (count, 2))
    return {'x': points[:, 0].astype(np.float32), 'y': points[:, 1].astype(np.float32),
            'vx': velocities[:, 0].astype(np.float32), 'vy': velocities[:, 1].astype(np.float32),
            'track_id': rng.integers(-1, 5, count).astype(np.int32)}


def constraint_columns(rng, point=None):
    """Columns of a valid one-point ``barrier/constraint`` at the leading point of ROBOT."""
    if point is None:
        point = (ROBOT[0] + LEADING * math.cos(ROBOT[2]), ROBOT[1] + LEADING * math.sin(ROBOT[2]))
    grad = rng.normal(size=2)
    values = {'x': point[0], 'y': point[1], 'h': rng.uniform(-0.2, 2.0), 'grad_x': grad[0],
              'grad_y': grad[1], 'dh_dt': rng.uniform(-1.0, 1.0)}
    return {name: np.array([value], dtype=np.float64) for name, value in values.items()}


def track_columns(rng, count=3):
    """Columns of valid ``tracked_obstacles``: float64 ellipse fields, int32 id."""
    from dlgp_cbf_ros.control.mpc_dcbf import TRACK_FIELDS
    centres = np.array(ROBOT[:2]) + rng.uniform(1.0, 4.0, (count, 2))
    b = rng.uniform(0.1, 0.4, count)
    values = {'x': centres[:, 0], 'y': centres[:, 1], 'a': b + rng.uniform(0.0, 0.3, count),
              'b': b, 'theta': rng.uniform(-1.5, 1.5, count), 'vx': rng.uniform(-0.5, 0.5, count),
              'vy': rng.uniform(-0.5, 0.5, count), 'ax': np.zeros(count), 'ay': np.zeros(count),
              'unseen_time': np.zeros(count)}
    columns = {name: np.asarray(values[name], dtype=np.float64) for name in TRACK_FIELDS}
    columns['id'] = np.arange(count, dtype=np.int32)
    return columns


def occupancy_grid(stamp, rng, size=6.0, resolution=0.1, frame_id='odom'):
    """Return a valid robot-centred ``nav_msgs/OccupancyGrid`` with a few occupied cells."""
    msg = _ros()['OccupancyGrid']()
    msg.header = _header(stamp, frame_id)
    cells = int(round(size / resolution))
    msg.info.resolution = resolution
    msg.info.width = msg.info.height = cells
    msg.info.origin.position.x = ROBOT[0] - size / 2.0
    msg.info.origin.position.y = ROBOT[1] - size / 2.0
    msg.info.origin.orientation.w = 1.0
    values = np.zeros(cells * cells, dtype=np.int8)
    values[rng.integers(0, cells * cells, 30)] = 100
    msg.data = array.array('b', values.tobytes())
    return msg


def goal_pose(stamp, position=GOAL, frame_id='odom'):
    """Return a valid ``geometry_msgs/PoseStamped`` goal."""
    msg = _ros()['PoseStamped']()
    msg.header = _header(stamp, frame_id)
    msg.pose.position.x, msg.pose.position.y = float(position[0]), float(position[1])
    msg.pose.orientation.w = 1.0
    return msg


def twist(v, w):
    """``geometry_msgs/Twist`` (v, w)."""
    msg = _ros()['Twist']()
    msg.linear.x, msg.angular.z = float(v), float(w)
    return msg


# --- case generators --------------------------------------------------------------------------

def _bad_float(rng):
    return float(rng.choice([math.nan, math.inf, -math.inf]))


def _add_stamp_cases(table, topic, make):
    """Add a builder ``(rng, t) -> Case`` for each of ``STAMP_CASES`` to ``table``.

    ``make(stamp)`` builds the valid message of ``topic``.
    """
    for name in STAMP_CASES:
        table[name] = (lambda n: lambda rng, t: _stamp_case(n, topic, make, rng, t))(name)


def _stamp_case(name, topic, make, rng, t):
    """Build the stamp case ``name``; ``make(stamp)`` builds the valid message."""
    valid_now = make(_stamp(t))
    if name == 'stamp_backwards':
        stamp = _stamp(t - rng.uniform(0.01, 0.9))
        return Case(name, make(stamp), (topic, 'out_of_order'), valid_now, stamp)
    if name == 'stamp_invalid_nanosec':
        stamp = _stamp(t)
        stamp.nanosec = int(rng.integers(1_000_000_000, 4_294_967_295))
        return Case(name, make(stamp), (topic, 'bad_stamp'), valid_now, _stamp(t))
    if name == 'stamp_far_future':
        stamp = _ros()['Time'](sec=int(rng.integers(2 ** 30, 2 ** 31 - 1)), nanosec=0)
        return Case(name, make(stamp), None, valid_now, stamp)
    stamp = _stamp(rng.uniform(0.0, RESET_STAMP_MAX))
    return Case(CLOCK_RESET, make(stamp), CLOCK_RESET, valid_now, stamp)


def odometry_cases(topic, world_frame_check=True):
    """Case table of ``nav_msgs/Odometry``: name -> builder(rng, t) -> Case."""
    def mutate(change, expect):
        def build(rng, t):
            msg = odometry(_stamp(t))
            change(msg, rng)
            return Case(build.name, msg, expect if expect is None else (topic, expect))
        return build

    def position_nan(msg, rng):
        msg.pose.pose.position.x = math.nan

    def position_inf(msg, rng):
        msg.pose.pose.position.y = float(rng.choice([math.inf, -math.inf]))

    def orientation_nan(msg, rng):
        setattr(msg.pose.pose.orientation, str(rng.choice(['x', 'y', 'z', 'w'])), _bad_float(rng))

    def quaternion_zero(msg, rng):
        q = msg.pose.pose.orientation
        q.x = q.y = q.z = q.w = 0.0

    def quaternion_scaled(msg, rng):
        q = msg.pose.pose.orientation
        scale = float(rng.choice([rng.uniform(0.0, 0.99), rng.uniform(1.01, 100.0)]))
        q.x, q.y, q.z, q.w = (scale * value for value in (q.x, q.y, q.z, q.w))

    def position_huge(msg, rng):
        msg.pose.pose.position.x = float(10.0 ** rng.uniform(5.5, 300.0))

    def frame_map(msg, rng):
        msg.header.frame_id = 'map'

    def frame_random(msg, rng):
        msg.header.frame_id = ''.join(rng.choice(list('abcxyz_/')) for _ in range(8)) + 'q'

    def covariance_nan(msg, rng):
        msg.pose.covariance = [math.nan] * 36

    def twist_nan(msg, rng):
        msg.twist.twist.linear.x = _bad_float(rng)

    def child_frame_odd(msg, rng):
        msg.child_frame_id = 'odom'

    frame_expect = 'wrong_frame' if world_frame_check else None
    table = {
        'valid': mutate(lambda msg, rng: None, None),
        'position_nan': mutate(position_nan, 'non_finite'),
        'position_inf': mutate(position_inf, 'non_finite'),
        'orientation_nan': mutate(orientation_nan, 'non_finite'),
        'quaternion_zero': mutate(quaternion_zero, 'bad_quaternion'),
        'quaternion_not_unit': mutate(quaternion_scaled, 'bad_quaternion'),
        'position_huge': mutate(position_huge, 'out_of_range'),
        'frame_map': mutate(frame_map, frame_expect),
        'frame_random': mutate(frame_random, frame_expect),
        'covariance_nan': mutate(covariance_nan, None),
        'twist_nan': mutate(twist_nan, None),
        'child_frame_odd': mutate(child_frame_odd, None),
    }
    _add_stamp_cases(table, topic, odometry)
    return _named(table)


def scan_cases(topic='scan'):
    """Case table of ``sensor_msgs/LaserScan``."""
    def mutate(change, expect, beams=SCAN_BEAMS):
        def build(rng, t):
            msg = laser_scan(_stamp(t), rng, beams)
            change(msg, rng)
            return Case(build.name, msg, expect if expect is None else (topic, expect))
        return build

    def increment_zero(msg, rng):
        msg.angle_increment = 0.0

    def increment_negative(msg, rng):
        msg.angle_increment = -abs(msg.angle_increment) * rng.uniform(0.5, 2.0)

    def increment_nan(msg, rng):
        msg.angle_increment = _bad_float(rng)

    def angle_min_nan(msg, rng):
        msg.angle_min = _bad_float(rng)

    def increment_full_turns(msg, rng):
        msg.angle_increment *= rng.uniform(3.0, 50.0)
        msg.angle_max = msg.angle_min + msg.angle_increment * (len(msg.ranges) - 1)

    def fewer_ranges(msg, rng):
        msg.ranges = msg.ranges[:int(rng.integers(0, len(msg.ranges) - 2))]

    def more_ranges(msg, rng):
        extra = array.array('f', [1.0] * int(rng.integers(2, 2000)))
        msg.ranges = msg.ranges + extra

    def ranges_nan(msg, rng):
        msg.ranges = array.array('f', [math.nan] * len(msg.ranges))

    def ranges_special(msg, rng):
        values = np.asarray(msg.ranges, dtype=np.float32)
        pick = rng.random(len(values))
        values[pick < 0.2] = np.nan
        values[(pick >= 0.2) & (pick < 0.4)] = -np.inf
        values[(pick >= 0.4) & (pick < 0.5)] = -1.0
        values[(pick >= 0.5) & (pick < 0.6)] = np.float32(3e38)
        msg.ranges = array.array('f', values.tobytes())

    def empty(msg, rng):
        msg.ranges = array.array('f')
        msg.angle_max = msg.angle_min

    def range_min_nan(msg, rng):
        msg.range_min = _bad_float(rng)

    def range_min_negative(msg, rng):
        msg.range_min = -rng.uniform(0.1, 10.0)

    def range_max_below_min(msg, rng):
        msg.range_max = msg.range_min - rng.uniform(0.0, 1.0)

    def frame_odom(msg, rng):
        msg.header.frame_id = str(rng.choice(['odom', 'map']))

    def frame_other_sensor(msg, rng):
        msg.header.frame_id = 'laser'

    def intensities_mismatch(msg, rng):
        msg.intensities = array.array('f', [1.0] * 7)

    table = {
        'valid': mutate(lambda msg, rng: None, None),
        'angle_increment_zero': mutate(increment_zero, 'bad_angles'),
        'angle_increment_negative': mutate(increment_negative, 'bad_angles'),
        'angle_increment_nan_inf': mutate(increment_nan, 'bad_angles'),
        'angle_min_nan_inf': mutate(angle_min_nan, 'bad_angles'),
        'angles_beyond_a_turn': mutate(increment_full_turns, 'bad_angles'),
        'range_count_short': mutate(fewer_ranges, 'range_count'),
        'range_count_long': mutate(more_ranges, 'range_count'),
        'ranges_all_nan': mutate(ranges_nan, None),
        'ranges_nan_inf_negative_huge': mutate(ranges_special, None),
        'empty': mutate(empty, None),
        'huge': mutate(lambda msg, rng: None, 'too_large', beams=HUGE_SCAN_BEAMS),
        'range_min_nan_inf': mutate(range_min_nan, 'bad_range_limits'),
        'range_min_negative': mutate(range_min_negative, 'bad_range_limits'),
        'range_max_below_min': mutate(range_max_below_min, 'bad_range_limits'),
        'frame_world': mutate(frame_odom, 'wrong_frame'),
        'frame_other_sensor': mutate(frame_other_sensor, None),
        'intensities_length_mismatch': mutate(intensities_mismatch, None),
    }
    _add_stamp_cases(table, topic, lambda stamp: laser_scan(stamp, np.random.default_rng(1)))
    return _named(table)


def cloud_cases(topic, make_columns, value_fields, bounded_fields, frame_expect='wrong_frame',
                extra=None):
    """Case table of a ``PointCloud2`` topic.

    Parameters
    ----------
    topic : str
    make_columns : callable
        ``rng -> columns`` of a valid cloud.
    value_fields : tuple of str
        Fields whose NaN values must be dropped.
    bounded_fields : tuple of str
        Fields whose huge values must be dropped (others may hold any finite value).
    frame_expect : tuple or str or None
        Expectation for a cloud in another frame.
    extra : dict, optional
        Further name -> builder entries.
    """
    def mutate(change, expect):
        def build(rng, t):
            columns = make_columns(rng)
            msg = change(_stamp(t), columns, rng)
            if isinstance(expect, tuple) or expect is None:
                return Case(build.name, msg, expect)
            return Case(build.name, msg, (topic, expect))
        return build

    def valid(stamp, columns, rng):
        return cloud(stamp, columns)

    def big_endian(stamp, columns, rng):
        return cloud(stamp, columns, big_endian=True)

    def big_endian_flag_only(stamp, columns, rng):
        msg = cloud(stamp, columns)
        msg.is_bigendian = True
        return msg

    def missing_field(stamp, columns, rng):
        name = str(rng.choice(list(value_fields)))
        return cloud(stamp, {k: v for k, v in columns.items() if k != name})

    def point_step_small(stamp, columns, rng):
        msg = cloud(stamp, columns)
        msg.point_step = int(rng.integers(0, msg.point_step))
        return msg

    def point_step_large(stamp, columns, rng):
        msg = cloud(stamp, columns)
        msg.point_step += int(rng.integers(1, 64))
        msg.row_step = msg.point_step * msg.width
        return msg

    def row_step_wrong(stamp, columns, rng):
        msg = cloud(stamp, columns)
        msg.row_step += int(rng.integers(1, 64))
        return msg

    def data_truncated(stamp, columns, rng):
        msg = cloud(stamp, columns)
        msg.data = msg.data[:int(rng.integers(0, max(1, len(msg.data))))]
        return msg

    def data_extra(stamp, columns, rng):
        msg = cloud(stamp, columns)
        msg.data = bytes(msg.data) + bytes(int(rng.integers(1, 100)))
        return msg

    def datatype_unknown(stamp, columns, rng):
        msg = cloud(stamp, columns)
        msg.fields[int(rng.integers(0, len(msg.fields)))].datatype = int(
            rng.choice([0, 9, 77, 255]))
        return msg

    def field_count_two(stamp, columns, rng):
        msg = cloud(stamp, columns)
        msg.fields[int(rng.integers(0, len(msg.fields)))].count = 2
        return msg

    def field_repeated(stamp, columns, rng):
        msg = cloud(stamp, columns)
        msg.fields[1].name = msg.fields[0].name
        return msg

    def field_offset_beyond(stamp, columns, rng):
        msg = cloud(stamp, columns)
        msg.fields[-1].offset = msg.point_step + int(rng.integers(0, 100))
        return msg

    def values_nan(stamp, columns, rng):
        name = str(rng.choice(list(value_fields)))
        columns[name] = columns[name].copy()
        columns[name][int(rng.integers(0, len(columns[name])))] = _bad_float(rng)
        return cloud(stamp, columns)

    def values_huge(stamp, columns, rng):
        name = str(rng.choice(list(bounded_fields)))
        columns[name] = columns[name].copy()
        columns[name][int(rng.integers(0, len(columns[name])))] = rng.choice([-1.0, 1.0]) * (
            10.0 ** rng.uniform(6.0, 38.0))
        return cloud(stamp, columns)

    def empty(stamp, columns, rng):
        return cloud(stamp, {name: values[:0] for name, values in columns.items()})

    def huge(stamp, columns, rng):
        repeats = HUGE_CLOUD_POINTS // len(next(iter(columns.values()))) + 1
        return cloud(stamp, {name: np.tile(values, repeats) for name, values in columns.items()})

    def frame_other(stamp, columns, rng):
        msg = cloud(stamp, columns)
        msg.header.frame_id = str(rng.choice(['map', 'base_link', 'base_scan']))
        return msg

    table = {
        'valid': mutate(valid, None),
        'big_endian_encoded': mutate(big_endian, None),
        'big_endian_flag_on_little_data': mutate(big_endian_flag_only, None),
        'missing_field': mutate(missing_field, 'missing_fields'),
        'point_step_too_small': mutate(point_step_small, 'bad_layout'),
        'point_step_too_large': mutate(point_step_large, 'bad_layout'),
        'row_step_wrong': mutate(row_step_wrong, 'bad_layout'),
        'data_truncated': mutate(data_truncated, 'bad_layout'),
        'data_too_long': mutate(data_extra, 'bad_layout'),
        'field_datatype_unknown': mutate(datatype_unknown, 'bad_layout'),
        'field_count_two': mutate(field_count_two, 'bad_layout'),
        'field_name_repeated': mutate(field_repeated, 'bad_layout'),
        'field_offset_beyond_point': mutate(field_offset_beyond, 'bad_layout'),
        'values_nan_inf': mutate(values_nan, 'non_finite'),
        'values_huge': mutate(values_huge, 'out_of_range'),
        'empty': mutate(empty, None),
        'huge': mutate(huge, 'too_large'),
        'frame_other': mutate(frame_other, frame_expect),
    }
    table.update(extra or {})
    _add_stamp_cases(table, topic,
                     lambda stamp: cloud(stamp, make_columns(np.random.default_rng(2))))
    return _named(table)


def constraint_cases(topic='barrier/constraint'):
    """Case table of ``barrier/constraint`` (rows at the leading point, or none)."""
    from dlgp_cbf_ros.nodes.constraint_cloud import MAX_CONSTRAINT_ROWS

    def rows(rng, count):
        cases = [constraint_columns(rng) for _ in range(count)]
        return {name: np.concatenate([case[name] for case in cases]) for name in cases[0]}

    def several_rows(rng, t):
        count = int(rng.integers(2, MAX_CONSTRAINT_ROWS + 1))
        return Case('several_rows', cloud(_stamp(t), rows(rng, count)), None)

    def too_many_rows(rng, t):
        count = MAX_CONSTRAINT_ROWS + int(rng.integers(1, 100))
        return Case('too_many_rows', cloud(_stamp(t), rows(rng, count)), (topic, 'bad_shape'))

    def rows_at_two_points(rng, t):
        columns = rows(rng, 2)
        columns[str(rng.choice(['x', 'y']))][1] += rng.uniform(1e-6, 1.0)
        return Case('rows_at_two_points', cloud(_stamp(t), columns), (topic, 'bad_shape'))

    def wrong_point(rng, t):
        columns = constraint_columns(rng, point=(ROBOT[0] + rng.uniform(0.5, 3.0), ROBOT[1]))
        return Case('evaluated_elsewhere', cloud(_stamp(t), columns), (topic, 'wrong_point'))

    def huge_values(rng, t):
        columns = constraint_columns(rng)
        name = str(rng.choice(['h', 'grad_x', 'grad_y', 'dh_dt']))
        columns[name][0] = rng.choice([-1.0, 1.0]) * 10.0 ** rng.uniform(6.0, 300.0)
        return Case('barrier_values_huge', cloud(_stamp(t), columns), None)
    return cloud_cases(topic, constraint_columns, ('x', 'y', 'h', 'grad_x', 'grad_y', 'dh_dt'),
                       ('x', 'y'), extra={'several_rows': several_rows,
                                          'too_many_rows': too_many_rows,
                                          'rows_at_two_points': rows_at_two_points,
                                          'evaluated_elsewhere': wrong_point,
                                          'barrier_values_huge': huge_values})


def tracks_cases(topic='tracked_obstacles'):
    """Case table of ``tracked_obstacles`` (ellipses)."""
    def axis_not_positive(rng, t):
        columns = track_columns(rng)
        columns[str(rng.choice(['a', 'b']))][0] = -float(rng.choice([0.0, rng.uniform(0, 5)]))
        return Case('axis_not_positive', cloud(_stamp(t), columns), (topic, 'bad_shape'))

    def many(rng, t):
        return Case('many_tracks', cloud(_stamp(t), track_columns(rng, 500)), None)
    from dlgp_cbf_ros.control.mpc_dcbf import TRACK_FIELDS
    bounded = ('x', 'y', 'a', 'b', 'vx', 'vy', 'ax', 'ay')
    return cloud_cases(topic, track_columns, TRACK_FIELDS, bounded,
                       extra={'axis_not_positive': axis_not_positive, 'many_tracks': many})


def cells_cases(topic='obstacle_cells'):
    """Case table of ``obstacle_cells`` (the barrier pairs frames with the odometry)."""
    def large(rng, t):
        return Case('large_valid', cloud(_stamp(t), cell_columns(rng, LARGE_CLOUD_POINTS)), None)
    return cloud_cases(topic, cell_columns, ('x', 'y', 'vx', 'vy'), ('x', 'y', 'vx', 'vy'),
                       frame_expect=('odom', 'frame_mismatch'),
                       extra={'large_valid': large})


def map_cases(topic):
    """Case table of the controller's map (``nav_msgs/OccupancyGrid``)."""
    def mutate(change, expect):
        def build(rng, t):
            msg = occupancy_grid(_stamp(t), rng)
            change(msg, rng)
            return Case(build.name, msg, expect if expect is None else (topic, expect))
        return build

    def data_short(msg, rng):
        msg.data = msg.data[:int(rng.integers(0, len(msg.data)))]

    def resolution_bad(msg, rng):
        msg.info.resolution = float(rng.choice([0.0, -0.1, math.nan, math.inf]))

    def origin_nan(msg, rng):
        msg.info.origin.position.x = _bad_float(rng)

    def origin_huge(msg, rng):
        msg.info.origin.position.y = float(10.0 ** rng.uniform(6, 300))

    def rotated(msg, rng):
        msg.info.origin.orientation.z, msg.info.origin.orientation.w = 0.38268, 0.92388

    def orientation_not_unit(msg, rng):
        msg.info.origin.orientation.w = float(rng.choice([0.0, 3.0, math.nan]))

    def zero_cells(msg, rng):
        msg.info.width = 0
        msg.data = array.array('b')

    def huge(msg, rng):
        msg.info.width = msg.info.height = 5000
        msg.data = array.array('b')

    def frame_map(msg, rng):
        msg.header.frame_id = 'map'

    def values_odd(msg, rng):
        values = rng.integers(-128, 128, len(msg.data)).astype(np.int8)
        msg.data = array.array('b', values.tobytes())

    table = {
        'valid': mutate(lambda msg, rng: None, None),
        'data_length_mismatch': mutate(data_short, 'bad_map'),
        'resolution_not_positive_or_nan': mutate(resolution_bad, 'bad_map'),
        'origin_nan_inf': mutate(origin_nan, 'bad_map'),
        'origin_huge': mutate(origin_huge, 'bad_map'),
        'rotated': mutate(rotated, 'bad_map'),
        'orientation_not_unit': mutate(orientation_not_unit, 'bad_map'),
        'zero_cells': mutate(zero_cells, 'bad_map'),
        'huge': mutate(huge, 'too_large'),
        'frame_map': mutate(frame_map, 'wrong_frame'),
        'values_out_of_0_100': mutate(values_odd, None),
    }
    _add_stamp_cases(table, topic,
                     lambda stamp: occupancy_grid(stamp, np.random.default_rng(3)))
    return _named(table)


def goal_cases(topic='goal_pose'):
    """Case table of ``goal_pose`` (not paired: no stamp cases)."""
    def case(name, position, expect, frame_id='odom'):
        def build(rng, t):
            return Case(name, goal_pose(_stamp(t), position(rng), frame_id),
                        expect if expect is None else (topic, expect))
        return build
    return {
        'valid': case('valid', lambda rng: rng.uniform(-5, 5, 2), None),
        'position_nan_inf': case('position_nan_inf', lambda rng: [_bad_float(rng), 1.0],
                                 'non_finite'),
        'position_huge': case('position_huge', lambda rng: [1.0, 10.0 ** rng.uniform(6, 300)],
                              'out_of_range'),
        'frame_map': case('frame_map', lambda rng: GOAL, 'wrong_frame', 'map'),
    }


def twist_cases(topic, expect_non_finite):
    """Case table of a ``geometry_msgs/Twist`` command topic (no stamp)."""
    def case(name, command, expect):
        def build(rng, t):
            return Case(name, twist(*command(rng)), expect)
        return build
    return {
        'valid': case('valid', lambda rng: (rng.uniform(-0.3, 0.6), rng.uniform(-3, 3)), None),
        'nan_inf': case('nan_inf', lambda rng: (_bad_float(rng), rng.uniform(-1, 1)),
                        expect_non_finite),
        'angular_nan_inf': case('angular_nan_inf', lambda rng: (0.1, _bad_float(rng)),
                                expect_non_finite),
        'huge': case('huge', lambda rng: (rng.choice([-1, 1]) * 10.0 ** rng.uniform(3, 300),
                                          rng.choice([-1, 1]) * 10.0 ** rng.uniform(3, 300)),
                     None),
        'beyond_limits': case('beyond_limits', lambda rng: (rng.uniform(1, 10),
                                                            rng.uniform(3, 30)), None),
    }


def _named(table):
    for name, build in table.items():
        build.name = name
    return table


# --- fuzz targets -----------------------------------------------------------------------------

@dataclass
class FuzzTopic:
    """One subscription of a target: its topic, type, publisher QoS, cases and partners.

    ``partners(stamp, rng)`` returns the valid ``(topic, message)`` list published before each
    case with the case's stamp, ``followers(stamp, rng)`` (optional) the list published after it
    (latest sync: the message that makes the node use the fuzzed one).
    """

    topic: str
    msg_type: object
    qos: object
    cases: dict
    partners: object
    followers: object = None


@dataclass
class Target:
    """A node configuration to fuzz: ``make(context)`` builds it; ``limits`` for cmd_vel."""

    name: str
    make: object
    topics: list
    checks_commands: bool = False
    sim: bool = False


def _qos(name):
    from dlgp_cbf_ros.nodes import qos
    return getattr(qos, name)


def _overrides(values):
    from rclpy.parameter import Parameter
    return [Parameter(name, value=value) for name, value in values.items()]


def perception_target(sync_mode):
    """Perception node: scan + odom."""
    from dlgp_cbf_ros.nodes.perception_node import PerceptionNode
    ros = _ros()
    exact = sync_mode == 'exact'

    def odom_partners(stamp, rng):
        from dlgp_cbf_ros.nodes.messages import stamp_to_sec
        if exact:
            return [('odom', odometry(stamp))]
        t = stamp_to_sec(stamp)
        return [('odom', odometry(_stamp(t - 0.04))), ('odom', odometry(_stamp(t + 0.04)))]

    def make(context):
        return PerceptionNode(context=context, parameter_overrides=_overrides(
            {'sync_mode': sync_mode}))
    return Target(f'perception_node ({sync_mode})', make, [
        FuzzTopic('scan', ros['LaserScan'], _qos('SENSOR_PUB_QOS'), scan_cases(), odom_partners),
        FuzzTopic('odom', ros['Odometry'], _qos('SENSOR_PUB_QOS'), odometry_cases('odom'),
                  lambda stamp, rng: [('scan', laser_scan(stamp, rng))]),
    ])


def barrier_target(sync_mode, barrier):
    """Barrier node: obstacle_cells + odom."""
    from dlgp_cbf_ros.nodes.barrier_node import BarrierNode
    ros = _ros()
    exact = sync_mode == 'exact'

    def make(context):
        return BarrierNode(context=context, parameter_overrides=_overrides(
            {'sync_mode': sync_mode, 'barrier': barrier, 'leading_point_distance': LEADING}))
    return Target(f'barrier_node ({barrier}, {sync_mode})', make, [
        FuzzTopic('obstacle_cells', ros['PointCloud2'], _qos('STAGE_QOS'), cells_cases(),
                  lambda stamp, rng: [('odom', odometry(stamp))] if exact else [],
                  None if exact else lambda stamp, rng: [('odom', odometry(stamp))]),
        FuzzTopic('odom', ros['Odometry'], _qos('SENSOR_PUB_QOS'),
                  _frame_mismatch(odometry_cases('odom'), 'odom'),
                  lambda stamp, rng: [('obstacle_cells', cloud(stamp, cell_columns(rng)))]),
    ])


def _frame_mismatch(table, topic):
    """Expect ``frame_mismatch`` for the odometry frame cases of the barrier.

    The barrier accepts any world frame but drops odometry whose frame differs from the cells'.
    """
    for name in ('frame_map', 'frame_random'):
        build = table[name]

        def rebuilt(rng, t, build=build):
            case = build(rng, t)
            case.expect = (topic, 'frame_mismatch')
            return case
        rebuilt.name = name
        table[name] = rebuilt
    return table


def controller_target(method, mode, nominal, sync_mode='exact'):
    """Build the target of a controller: odom, constraint (MPC-DCBF: tracks), goal or input."""
    from dlgp_cbf_ros.nodes.controller_node import ControllerNode
    ros = _ros()
    mpc = method == 'mpc_dcbf'
    obstacle_topic = 'tracked_obstacles' if mpc else 'barrier/constraint'
    map_topic = 'obstacle_memory'

    def obstacle_message(stamp, rng):
        columns = track_columns(rng) if mpc else constraint_columns(rng)
        return (obstacle_topic, cloud(stamp, columns))

    def planning(stamp, rng):
        if nominal != 'planner':
            return []
        messages = [(map_topic, occupancy_grid(stamp, rng))]
        if not mpc:
            messages.append(('tracked_obstacles', cloud(stamp, track_columns(rng))))
        return messages

    def command_in(rng):
        # Filter mode: a fresh command to filter, so that a step is not stopped for its lack
        # (last: a clock reset detected on a partner forgets the inputs before it).
        return [('cmd_vel_in', twist(0.3, 0.5))] if mode == 'filter' else []

    def odom_partners(stamp, rng):
        return [obstacle_message(stamp, rng)] + planning(stamp, rng) + command_in(rng)

    def obstacle_partners(stamp, rng):
        return [('odom', odometry(stamp))] + planning(stamp, rng) + command_in(rng)

    def pair(stamp, rng):
        return [('odom', odometry(stamp)), obstacle_message(stamp, rng)]

    def make(context):
        return ControllerNode(context=context, parameter_overrides=_overrides({
            'method': method, 'mode': mode, 'nominal': nominal, 'sync_mode': sync_mode,
            'goal': GOAL if mode == 'goal' else [math.nan, math.nan],
            'leading_point_distance': LEADING, 'max_linear_speed': MAX_LINEAR_SPEED,
            'min_linear_speed': MIN_LINEAR_SPEED, 'max_angular_speed': MAX_ANGULAR_SPEED,
            'map_topic': map_topic, 'mpc_max_iter': 200,
            # A mover speed > 0 (not the default) gives the planner its tracked_obstacles
            # subscription, so that it is fuzzed too.
            'planner_mover_speed': 0.1}))

    topics = [
        FuzzTopic('odom', ros['Odometry'], _qos('SENSOR_PUB_QOS'), odometry_cases('odom'),
                  odom_partners),
        FuzzTopic(obstacle_topic, ros['PointCloud2'], _qos('STAGE_QOS'),
                  tracks_cases() if mpc else constraint_cases(), obstacle_partners),
    ]
    if mode == 'filter':
        topics.append(FuzzTopic('cmd_vel_in', ros['Twist'], _qos('RELIABLE_QOS'),
                                twist_cases('cmd_vel_in', ('cmd_vel_in', 'non_finite')), pair))
    else:
        topics.append(FuzzTopic('goal_pose', ros['PoseStamped'], _qos('RELIABLE_QOS'),
                                goal_cases(), pair))
    if nominal == 'planner':
        topics.append(FuzzTopic(map_topic, ros['OccupancyGrid'], _qos('MAP_QOS'),
                                map_cases(map_topic), lambda stamp, rng: pair(stamp, rng) + [
                                    ('tracked_obstacles', cloud(stamp, track_columns(rng)))]))
        if not mpc:
            topics.append(FuzzTopic(
                'tracked_obstacles', ros['PointCloud2'], _qos('STAGE_QOS'), tracks_cases(),
                lambda stamp, rng: pair(stamp, rng) + [(map_topic, occupancy_grid(stamp, rng))]))
    label = f'controller_node ({method}, {mode}, {nominal}, {sync_mode})'
    return Target(label, make, topics, checks_commands=True)


def sim_target():
    """Sim node (lockstep, empty world): cmd_vel."""
    from dlgp_cbf_ros.nodes.sim_node import SimNode
    ros = _ros()

    def make(context):
        return SimNode(context=context, parameter_overrides=_overrides({
            'world': 'empty', 'startup_timeout': 0.0, 'lockstep_timeout': 3600.0}))
    return Target('sim_node (lockstep)', make, [
        FuzzTopic('cmd_vel', ros['Twist'], _qos('RELIABLE_QOS'),
                  twist_cases('cmd_vel', ('cmd_vel', 'rejected_commands')),
                  lambda stamp, rng: [])], sim=True)


def all_targets():
    """Every node configuration fuzzed: each subscription of each node, both sync modes."""
    return [
        perception_target('exact'), perception_target('latest'),
        barrier_target('exact', 'dlgp_cbf'), barrier_target('latest', 'gp_cbf'),
        controller_target('dlgp_cbf', 'goal', 'planner'),
        controller_target('dlgp_cbf_plus', 'filter', 'goal'),
        controller_target('gp_cbf', 'goal', 'goal', 'latest'),
        controller_target('mpc_dcbf', 'goal', 'goal'),
        sim_target(),
    ]


# --- the harness ------------------------------------------------------------------------------

@dataclass
class TopicResult:
    """What one fuzzed topic of one target gave (see the module docstring)."""

    target: str
    topic: str
    sent: int = 0
    dropped: int = 0
    expected: int = 0
    caught: int = 0
    escaped: int = 0
    unexpected: int = 0
    commands: int = 0
    bad_commands: int = 0
    lost: int = 0
    cases: Counter = field(default_factory=Counter)       # case -> messages
    outcomes: Counter = field(default_factory=Counter)    # (case, outcome) -> messages
    missed: list = field(default_factory=list)            # (case, expected, counted)
    lost_cases: list = field(default_factory=list)        # (case, topics not delivered)
    errors: list = field(default_factory=list)            # escaped exception texts


class Probe:
    """Wraps every subscription callback of ``node``: counts calls and escaped exceptions."""

    def __init__(self, node):
        self.calls = Counter()
        self.escaped = []
        for subscription in node.subscriptions:
            topic = subscription.topic_name.lstrip('/')
            subscription.callback = self._wrap(topic, subscription.callback)

    def _wrap(self, topic, callback):
        def probed(msg):
            self.calls[topic] += 1
            try:
                callback(msg)
            except Exception as error:  # the finding itself: recorded, the fuzz goes on
                self.escaped.append((topic, repr(error)))
        return probed


def _drop_counts(node, target):
    if target.sim:
        return Counter({('cmd_vel', name): node.counters[name]
                        for name in ('rejected_commands', 'stale_commands')}), 0
    return Counter(node.drops.counts), node.drops.clock_resets


def _bad_command(msg):
    v, w = msg.linear.x, msg.angular.z
    return not (math.isfinite(v) and math.isfinite(w)
                and MIN_LINEAR_SPEED - COMMAND_TOLERANCE <= v
                <= MAX_LINEAR_SPEED + COMMAND_TOLERANCE
                and abs(w) <= MAX_ANGULAR_SPEED + COMMAND_TOLERANCE)


def _bad_sim_velocity(node):
    v, w = node.sim.velocity
    limits = node.sim.limits
    return not (math.isfinite(v) and math.isfinite(w)
                and abs(v) <= limits.max_linear_speed + COMMAND_TOLERANCE
                and abs(w) <= limits.max_angular_speed + COMMAND_TOLERANCE)


def fuzz_target(target, count, seed, context, log=None):
    """Fuzz every topic of ``target`` with ``count`` cases each; return TopicResults.

    Parameters
    ----------
    target : Target
    count : int
        Cases per topic (at least one per case name).
    seed : int
        Seed of the case draws.
    context : rclpy.Context
        Initialised context the node and the peer live in.
    log : callable, optional
        Progress messages.
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from dlgp_cbf_ros.nodes.managed import spin_until

    node = target.make(context)
    peer = rclpy.create_node('fuzz_peer', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(peer)
    probe = Probe(node)
    commands = []
    if target.checks_commands:
        peer.create_subscription(_ros()['Twist'], 'cmd_vel', commands.append,
                                 _qos('RELIABLE_QOS'))
    publishers = {}
    for fuzz_topic in target.topics:
        publishers[fuzz_topic.topic] = peer.create_publisher(fuzz_topic.msg_type,
                                                             fuzz_topic.topic, fuzz_topic.qos)
    partner_types = {'odom': ('Odometry', 'SENSOR_PUB_QOS'), 'scan': ('LaserScan',
                                                                      'SENSOR_PUB_QOS'),
                     'obstacle_cells': ('PointCloud2', 'STAGE_QOS'),
                     'barrier/constraint': ('PointCloud2', 'STAGE_QOS'),
                     'tracked_obstacles': ('PointCloud2', 'STAGE_QOS'),
                     'obstacle_memory': ('OccupancyGrid', 'MAP_QOS'),
                     'cmd_vel_in': ('Twist', 'RELIABLE_QOS')}
    subscribed = {sub.topic_name.lstrip('/') for sub in node.subscriptions}
    for topic, (type_name, qos_name) in partner_types.items():
        if topic in subscribed and topic not in publishers:
            publishers[topic] = peer.create_publisher(_ros()[type_name], topic, _qos(qos_name))
    if not spin_until(executor, lambda: all(p.get_subscription_count() > 0
                                            for p in publishers.values()), timeout=10.0):
        raise RuntimeError(f'{target.name}: the node did not match the fuzz publishers')
    if target.sim:
        # The lockstep simulator publishes its first step, then waits for a command.
        states = []
        peer.create_subscription(_ros()['DiagnosticStatus'], 'sim/state', states.append,
                                 _qos('RELIABLE_QOS'))
        spin_until(executor, lambda: bool(states), timeout=10.0)

    rng = np.random.default_rng(seed)
    results = []
    checked = 0     # commands checked so far
    steps_before = node.sim.steps if target.sim else 0
    t = START_TIME
    try:
        for fuzz_topic in target.topics:
            result = TopicResult(target.name, fuzz_topic.topic)
            names = list(fuzz_topic.cases)
            total = max(len(names), count)
            # Every case name at least once, the rest drawn at random.
            order = names + [str(name) for name in rng.choice(names, total - len(names))]
            rng.shuffle(order)
            for name in order:
                t += STEP
                case = fuzz_topic.cases[name](rng, t)
                stamp = case.stamp or _stamp(t)
                messages = fuzz_topic.partners(stamp, rng) + [(fuzz_topic.topic, case.message)]
                if fuzz_topic.followers is not None:
                    messages += fuzz_topic.followers(stamp, rng)
                if case.prelude is not None:
                    messages = (fuzz_topic.partners(_stamp(t), rng)
                                + [(fuzz_topic.topic, case.prelude)] + messages)
                before, resets_before = _drop_counts(node, target)
                escaped_before = len(probe.escaped)
                # One at a time: a map reader keeps only the last message (depth 1).
                undelivered = []
                for topic, message in messages:
                    calls = probe.calls[topic]
                    publishers[topic].publish(message)
                    if not spin_until(executor, lambda: probe.calls[topic] > calls,
                                      timeout=DELIVERY_TIMEOUT):
                        undelivered.append(topic)
                # Commands are published in the callbacks; let them arrive.
                for _ in range(3):
                    executor.spin_once(timeout_sec=0.001)
                after, resets_after = _drop_counts(node, target)
                delta = after - before
                result.sent += 1
                result.cases[name] += 1
                if undelivered:
                    result.lost += 1
                    result.lost_cases.append((name, undelivered))
                counted = sorted(key for key in delta if key[0] == fuzz_topic.topic)
                result.dropped += bool(counted)
                outcome = ', '.join(reason for _, reason in counted) or 'accepted'
                if resets_after > resets_before:
                    outcome += ' (clock reset)'
                result.outcomes[(name, outcome)] += 1
                if case.expect is not None:
                    result.expected += 1
                    caught = (resets_after > resets_before if case.expect == CLOCK_RESET
                              else delta[case.expect] > 0)
                    result.caught += caught
                    if not caught:
                        result.missed.append((name, case.expect, sorted(delta)))
                result.commands += len(commands) - checked
                result.bad_commands += sum(_bad_command(c) for c in commands[checked:])
                checked = len(commands)
                if target.sim:
                    result.bad_commands += _bad_sim_velocity(node)
                # Attributed to this topic's cases, whichever callback or timer raised.
                result.unexpected += sum(n for (_, reason), n in delta.items()
                                         if reason == 'unexpected_exception')
                result.escaped += len(probe.escaped) - escaped_before
                result.errors += [f'{name}: {topic}: {text}'
                                  for topic, text in probe.escaped[escaped_before:]]
            spin_until(executor, lambda: False, timeout=0.1)
            result.commands += len(commands) - checked
            result.bad_commands += sum(_bad_command(c) for c in commands[checked:])
            checked = len(commands)
            if target.sim:
                result.commands = node.sim.steps - steps_before
                steps_before = node.sim.steps
            results.append(result)
            if log:
                log(f'{target.name} {fuzz_topic.topic}: {result.sent} sent')
    finally:
        executor.remove_node(node)
        executor.remove_node(peer)
        node.destroy_node()
        peer.destroy_node()
        executor.shutdown()
    return results


def format_table(results):
    """Markdown table: one row per node and topic."""
    lines = ['| node | topic | sent | dropped (counted) | expected drops caught | escaped '
             'exceptions | unexpected (guard) | commands | bad commands | lost |',
             '|---|---|---|---|---|---|---|---|---|---|']
    for r in results:
        commands = r.commands if r.commands or r.bad_commands else '-'
        lines.append(f'| {r.target} | `{r.topic}` | {r.sent} | {r.dropped} | '
                     f'{r.caught} / {r.expected} | {r.escaped} | {r.unexpected} | '
                     f'{commands} | {r.bad_commands} | {r.lost} |')
    return '\n'.join(lines)


def format_outcomes(results):
    """Markdown table: per topic type and case, what the nodes counted."""
    rows = Counter()
    for r in results:
        for (case, outcome), n in r.outcomes.items():
            rows[(r.topic, case, outcome)] += n
    lines = ['| topic | case | outcome (reasons counted) | messages |', '|---|---|---|---|']
    for (topic, case, outcome), n in sorted(rows.items()):
        lines.append(f'| `{topic}` | {case} | {outcome} | {n} |')
    return '\n'.join(lines)


def run(count, seed, targets=None, log=None):
    """Fuzz ``targets`` (default: all) in a private context; return every TopicResult."""
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context)
    results = []
    try:
        for index, target in enumerate(targets or all_targets()):
            results += fuzz_target(target, count, seed + index, context, log)
    finally:
        context.try_shutdown()
    return results


def main(args=None):
    """Run the fuzz and print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--count', type=int, default=FULL_COUNT,
                        help='cases per node and topic')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--outcomes', action='store_true', help='also print the case table')
    options = parser.parse_args(args)
    # The caller's ROS_DOMAIN_ID, else a domain of its own; confined to this machine.
    os.environ.update(localhost_environment(os.environ.get('ROS_DOMAIN_ID')
                                            or reserve_domain_id()))
    if os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] != 'LOCALHOST':
        sys.exit('ROS_AUTOMATIC_DISCOVERY_RANGE must be LOCALHOST')
    start = time.monotonic()
    results = run(options.count, options.seed,
                  log=lambda text: print(text, file=sys.stderr, flush=True))
    print(format_table(results))
    if options.outcomes:
        print()
        print(format_outcomes(results))
    for r in results:
        for name, expect, counted in r.missed:
            print(f'MISSED {r.target} {r.topic} {name}: expected {expect}, counted {counted}')
        for text in r.errors[:5]:
            print(f'ESCAPED {r.target} {r.topic}: {text}')
    print(f'\n{sum(r.sent for r in results)} messages in {time.monotonic() - start:.0f} s '
          f'(count {options.count}, seed {options.seed})')
    failed = any(r.escaped or r.unexpected or r.bad_commands or r.missed for r in results)
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())

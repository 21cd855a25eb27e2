"""Safety controller node: CBF-QP (DLGP-CBF or GP-CBF barrier) or MPC-DCBF, goal or filter mode.

Goal mode drives to ``goal`` (parameter) or the last ``goal_pose``; filter mode makes any
``cmd_vel_in`` (teleop, Nav2) safe, like Nav2's collision monitor: by default
(``filter_policy: slow_down``) by lowering its speed in the commanded direction, or with the
goal mode's QP (``minimal_deviation``), which may swerve. Exact sync pairs odometry and
constraint (MPC-DCBF: tracked obstacles) by identical stamps and publishes one command per pair;
latest sync computes at every constraint (MPC-DCBF: every odometry) with the newest inputs. A
watchdog commands zero velocity when an input is older than its timeout; in latest sync with
sim time, also when the clock stood still for ``odom_timeout`` of wall time (a dead simulator).

The nominal command is the paper's go-to-goal (``nominal: goal``) or a path planned on the map
``map_topic`` and followed (``nominal: planner``, :mod:`dlgp_cbf_ros.control.planner`); for
MPC-DCBF the planned path replaces the straight reference. The planner replans every
``planner_period`` of message time; in exact sync the step that replans waits for the map of its
own stamp, so lockstep runs stay deterministic. CBF methods report a stall (the nominal asks for
motion, the filter lets none through, :mod:`dlgp_cbf_ros.control.stall`) without changing the
command; with ``stall_escape`` (goal mode, go-to-goal nominal) a stall at a static obstacle
hands the nominal to boundary following until the robot is closer to the goal
(:mod:`dlgp_cbf_ros.control.escape`).

Every input is validated (:func:`constraint_from_cloud`, :func:`tracks_from_cloud`,
:func:`map_from_message`, :func:`dlgp_cbf_ros.nodes.input_checks.odometry_pose`) and every drop is
counted by reason on ``diagnostics``. A malformed odometry or obstacle message still answers its
step, with a stop; a message whose stamp is invalid or before the newest of its topic is
dropped. Stamps that jump back (a clock reset, a new episode) restart the inputs as an activation
does, keeping the watchdog armed; an input received before the node clock jumped back is stale.
The last line: a computed command that is not finite or outside the limits is replaced by a stop.
"""

import math
import time
from collections import deque, OrderedDict

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import PointCloud2

from dlgp_cbf_ros.control.cbf_qp import CBFQP, FALLBACK, RELAXED, RobotLimits
from dlgp_cbf_ros.control.escape import BoundaryEscape
from dlgp_cbf_ros.control.latency import rows_at_effect, SentCommand
from dlgp_cbf_ros.control.leading_point import (check_evaluation_point, from_unicycle,
                                                leading_point)
from dlgp_cbf_ros.control.mpc_dcbf import MPCDCBF, MPCSettings, TRACK_FIELDS, validate_tracks
from dlgp_cbf_ros.control.nominal import GoToGoal
from dlgp_cbf_ros.control.planner import (clear_moving_obstacles, follow_path, geometry_of,
                                          GridPlanner, moving_obstacle_zones, NOMINALS,
                                          PlannerSettings)
from dlgp_cbf_ros.control.stall import StallDetector
from dlgp_cbf_ros.nodes.clouds import read_cloud
from dlgp_cbf_ros.nodes.constraint_cloud import constraint_from_cloud
from dlgp_cbf_ros.nodes.input_checks import (check_frame, check_values, InputRejected,
                                             MAX_ACCELERATION, MAX_COORDINATE, MAX_SPEED,
                                             odometry_pose, QUATERNION_TOLERANCE,
                                             WORLD_FRAME)
from dlgp_cbf_ros.nodes.managed import MANAGED_PARAMETERS, ManagedNode, run_node
from dlgp_cbf_ros.nodes.messages import make_status, stamp_key, stamp_to_sec, yaw_of
from dlgp_cbf_ros.nodes.parameters import ParamSpec
from dlgp_cbf_ros.nodes.qos import MAP_QOS, RELIABLE_QOS, sensor_qos, STAGE_QOS
from dlgp_cbf_ros.nodes.twists import make_twist, read_twist, twist_type

CBF_METHODS = ('dlgp_cbf', 'gp_cbf', 'dlgp_cbf_plus')
METHODS = CBF_METHODS + ('mpc_dcbf',)
STOPPED = 'stopped'
FILTER_POLICIES = ('slow_down', 'minimal_deviation')
CMD_IN_SYNCS = ('newest', 'answer')
# Unmatched stamps kept while waiting for their partner (a few seconds of messages); also the
# bound on the planning inputs kept and on the steps waiting for their map.
PAIR_BUFFER = 50
# Largest map accepted (cells): 200 m x 200 m at 0.1 m.
MAX_MAP_CELLS = 4_000_000
# A published command may exceed the limits by this much (solver rounding) [m/s, rad/s].
COMMAND_TOLERANCE = 1e-6
# Longest time between commands credited to the acceleration limits [s] (reachable_commands).
MAX_REACHABLE_PERIOD = 0.5

PARAMETERS = (
    ParamSpec('method', 'dlgp_cbf', 'controller: CBF-QP with the DLGP-CBF, GP-CBF or DLGP-CBF+ '
              'barrier, or the MPC-DCBF baseline', choices=METHODS),
    ParamSpec('mode', 'goal', 'goal: drive to the goal; filter: make cmd_vel_in safe',
              choices=('goal', 'filter')),
    ParamSpec('sync_mode', 'exact', 'exact: one command per stamp-matched input pair; latest: '
              'compute with the newest inputs', choices=('exact', 'latest')),
    ParamSpec('filter_policy', 'slow_down', 'filter mode: slow_down keeps the direction of '
              'cmd_vel_in and only lowers its speed, to a stop at the margin; '
              'minimal_deviation: the command closest to cmd_vel_in that the barrier admits '
              '(the QP of goal mode; may swerve)', choices=FILTER_POLICIES),
    ParamSpec('stamped_cmd', False, 'publish cmd_vel as TwistStamped instead of Twist'),
    ParamSpec('stamped_cmd_in', False, 'expect cmd_vel_in as TwistStamped instead of Twist'),
    ParamSpec('leading_point_distance', 0.1, 'L of the virtual leading point (same as the '
              'barrier)', 0.01, 1.0, unit='m'),
    ParamSpec('max_linear_speed', 0.22, 'largest forward speed v', 0.01, 5.0, unit='m/s'),
    ParamSpec('min_linear_speed', -0.1, 'lowest v (<= 0: reversing allowed down to it)', -5.0,
              0.0, unit='m/s'),
    ParamSpec('max_angular_speed', 2.84, 'largest |w|', 0.01, 20.0, unit='rad/s'),
    ParamSpec('nominal_speed', 0.2, 'u_max of the go-to-goal controller', 0.01, 5.0,
              unit='m/s'),
    ParamSpec('alpha_gain', 0.2, 'gain of alpha(h) = gain * h (0.2 DLGP-CBF, 1.0 GP-CBF)',
              0.001, 100.0, unit='1/s'),
    ParamSpec('slack_weight', 100.0, 'penalty on the barrier-row slack of the QP', 1.0, 1e6),
    ParamSpec('retreat_weight', 0.0, 'CBF-QP: > 0 (and < slack_weight): the part of a row '
              'asking to move away from an obstacle gets its own slack at this lower penalty, '
              'so conflicting rows give up retreating before approaching any obstacle; 0: one '
              'shared slack, as published', 0.0, 1e6),
    ParamSpec('reachable_commands', False, 'CBF-QP: certify only commands reachable from the '
              'previous one within the time to the next (max_linear_accel, max_angular_accel); '
              'false: any command within the speed limits, as published'),
    ParamSpec('braking_distance', False, 'CBF-QP: take each barrier row at the braking stop '
              'point, h + v^2 / (2 max_linear_accel) min(0, grad h . e) at the current speed v '
              'along the direction of travel e (slows down earlier when fast; stops at h = 0 as '
              'before); false: the rows as given, as published'),
    ParamSpec('max_linear_accel', 1.0, 'robot acceleration limit of v (reachable_commands, '
              'braking_distance; the launcher sets the preset value)', 0.01, 100.0,
              unit='m/s^2'),
    ParamSpec('max_angular_accel', 4.0, 'robot acceleration limit of w (reachable_commands; the '
              'launcher sets the preset value)', 0.01, 1000.0, unit='rad/s^2'),
    ParamSpec('goal', [math.nan, math.nan], 'goal [x, y] in odom; NaN: wait for goal_pose',
              unit='m'),
    ParamSpec('goal_tolerance', 0.1, 'stop when the leading point (MPC: the robot) is this '
              'close to the goal', 0.0, 5.0, unit='m'),
    ParamSpec('slowdown_distance', 0.5, 'go-to-goal speed falls linearly inside this distance',
              0.0, 10.0, unit='m'),
    ParamSpec('control_period', 0.05, 'watchdog period', 0.005, 1.0, unit='s'),
    ParamSpec('odom_timeout', 0.5, 'odometry older than this stops the robot', 0.01, 10.0,
              unit='s'),
    ParamSpec('constraint_timeout', 0.5, 'constraint (MPC: tracked obstacles) older than this '
              'stops the robot', 0.01, 10.0, unit='s'),
    ParamSpec('cmd_in_timeout', 0.5, 'filter mode: cmd_vel_in older than this stops the robot',
              0.01, 10.0, unit='s'),
    ParamSpec('command_latency', 0.0, 'CBF methods: known delay from a published cmd_vel to its '
              'effect on the robot; the command is certified for the pose predicted at its '
              'effect from the commands in flight, each barrier row moved there to first order '
              '(0: off, the paper)', 0.0, 1.0, unit='s'),
    ParamSpec('cmd_in_sync', 'newest', 'filter mode: newest: filter the newest cmd_vel_in held; '
              'answer (exact sync only): each step filters a cmd_vel_in received after the '
              'previous cmd_vel, waiting up to cmd_in_timeout of wall time for it (a driver '
              'that answers every cmd_vel, as driver_node: deterministic across processes)',
              choices=CMD_IN_SYNCS),
    ParamSpec('mpc_horizon', 24, 'MPC-DCBF horizon N in steps (the published N = 25 is 24 '
              'steps)', 1, 100),
    ParamSpec('mpc_time_step', 0.1, 'MPC-DCBF Euler step T', 0.01, 1.0, unit='s'),
    ParamSpec('mpc_gamma', 0.3, 'MPC-DCBF decay rate gamma', 0.01, 1.0),
    ParamSpec('mpc_safe_distance', 0.15, 'MPC-DCBF margin subtracted from the ellipse barrier',
              0.0, 2.0, unit='m'),
    ParamSpec('mpc_max_obstacles', 8, 'ellipse slots of the MPC-DCBF NLP (nearest kept)', 0, 50),
    ParamSpec('mpc_reference_spacing', 0.1, 'MPC-DCBF reference point spacing', 0.01, 1.0,
              unit='m'),
    ParamSpec('mpc_max_iter', 2000, 'IPOPT iteration limit', 1, 100000),
    ParamSpec('nominal', 'goal', "goal: the paper's go-to-goal; planner: follow a path planned "
              'on map_topic (MPC-DCBF: the path is its reference)', choices=NOMINALS),
    ParamSpec('map_topic', 'obstacle_memory', 'planner: OccupancyGrid in odom to plan on'),
    ParamSpec('map_timeout', 1.0, 'planner: a map older than this (latest sync) or not arrived '
              'this long (wall clock) after the step that waits for it (exact sync) stops the '
              'robot', 0.01, 10.0, unit='s'),
    ParamSpec('occupied_threshold', 50, 'planner: map cells with a value >= this are '
              'occupied; lower values and unknown (-1) are free', 1, 100),
    ParamSpec('footprint_radius', 0.124, 'planner: radius of the circle enclosing the robot',
              0.01, 2.0, unit='m'),
    ParamSpec('planner_margin', 0.1, 'planner: clearance added to the footprint when '
              'inflating the map', 0.0, 2.0, unit='m'),
    ParamSpec('planner_clearance_distance', 0.3, 'planner: band beyond the inflation where '
              'cells cost up to twice as much (paths keep off obstacles)', 0.0, 5.0, unit='m'),
    ParamSpec('planner_period', 0.2, 'planner: replanning period (message time)', 0.01, 0.5,
              unit='s'),
    ParamSpec('planner_lookahead', 0.5, 'planner: carrot distance along the path ahead of the '
              'leading point', 0.05, 5.0, unit='m'),
    ParamSpec('planner_hysteresis', 0.25, 'planner: keep the previous route while it is at '
              'most this fraction longer than the best new one', 0.0, 10.0),
    ParamSpec('planner_escape_beside_occupied', False, 'planner: a robot beside an occupied '
              'cell (not on one) plans its way out of the inflation instead of having no path '
              '(false: the controller stops it there; a backstop for a filter that does not keep '
              'off walls)'),
    ParamSpec('planner_route_tolerance', 0.0, 'planner: cells along the route being followed '
              'stay passable with up to this less clearance than footprint_radius + '
              'planner_margin, so a door the map rounding opens and closes by a fraction of a '
              'cell is not left and retried in turn (at most planner_margin; 0: off)', 0.0, 2.0,
              unit='m'),
    ParamSpec('planner_own_cell_free', False, "planner: the robot's own cell counts as free "
              '(it stands there; an occupied value is a wrong memory, which the safety filter '
              'still has); false: no path while the robot stands on an occupied cell'),
    ParamSpec('planner_mover_speed', 0.0, 'planner: 0 plans around movers too (their cells stay '
              'in the map); > 0: tracked_obstacles moving at least this fast are left out of the '
              'map planned on, to the safety filter', 0.0, 10.0, unit='m/s'),
    ParamSpec('planner_mover_headway', 0.0, "planner: > 0: cells nearer a tracked mover's "
              'ellipse than footprint_radius + planner_margin + this time x its speed cost 10 '
              'times more, so routes keep out of the band a barrier with a mover headway '
              '(plus_mover_headway) keeps the robot out of; 0: off', 0.0, 60.0, unit='s'),
    ParamSpec('stall_window', 3.0, 'CBF methods: stall test window (message time)', 0.1, 60.0,
              unit='s'),
    ParamSpec('stall_progress_ratio', 0.1, 'stall when the leading point travelled less than '
              'this fraction of what the nominal asked for over the window', 0.0, 1.0),
    ParamSpec('stall_min_nominal_speed', 0.02, 'the nominal asks for motion when its mean '
              'speed over the window is at least this', 0.001, 5.0, unit='m/s'),
    ParamSpec('stall_escape', False, 'CBF methods behind the go-to-goal nominal in goal mode '
              '(ignored otherwise): a stall whose nearest barrier row is static hands the '
              'nominal to boundary following along that row until the leading point is '
              'escape_leave_distance closer to the goal (control/escape.py); false: the stall '
              "is only reported, as with the paper's go-to-goal"),
    ParamSpec('escape_leave_distance', 0.2, 'stall_escape: an escape is done this much closer '
              'to the goal than where it began; also the least progress between the starts of '
              'two escapes', 0.01, 10.0, unit='m'),
    ParamSpec('escape_side_length', 6.0, 'stall_escape: longest path of the leading point '
              'along one side before the other is tried (once)', 0.1, 1000.0, unit='m'),
)

DESCRIPTION = __doc__.strip().splitlines()[0]


# Bound of each TRACK_FIELDS column (None: finite only).
TRACK_LIMITS = {'x': MAX_COORDINATE, 'y': MAX_COORDINATE, 'a': MAX_COORDINATE,
                'b': MAX_COORDINATE, 'theta': None, 'vx': MAX_SPEED, 'vy': MAX_SPEED,
                'ax': MAX_ACCELERATION, 'ay': MAX_ACCELERATION}


def tracks_from_cloud(msg):
    """Return tracked ellipses as an (M, 9) array (columns ``TRACK_FIELDS``).

    Raises
    ------
    InputRejected
        ``wrong_frame`` unless in odom; as :func:`~dlgp_cbf_ros.nodes.clouds.read_cloud`;
        ``non_finite``, ``out_of_range`` (:data:`TRACK_LIMITS`) or ``bad_shape`` (a semi-axis
        not positive).
    """
    check_frame(msg.header.frame_id, WORLD_FRAME, 'tracked_obstacles')
    if msg.width * msg.height == 0:
        return np.empty((0, len(TRACK_FIELDS)))
    columns = read_cloud(msg, TRACK_FIELDS)
    for name in TRACK_FIELDS:
        check_values(columns[name], f'tracked obstacle {name}', TRACK_LIMITS[name])
    try:
        return validate_tracks(np.column_stack([columns[name].astype(float)
                                                for name in TRACK_FIELDS]))
    except ValueError as error:
        raise InputRejected('bad_shape', f'tracked obstacles: {error}') from None


def map_from_message(msg):
    """Return ``(values, geometry)`` of an OccupancyGrid in odom, axis-aligned.

    ``values`` is the (height, width) int8 array of ``msg.data`` (row = y index).

    Raises
    ------
    InputRejected
        ``wrong_frame`` unless in odom; ``too_large`` beyond :data:`MAX_MAP_CELLS` cells;
        ``bad_map`` if the origin is not finite, beyond ``MAX_COORDINATE`` or rotated against
        odom (its quaternion must be a unit one without yaw), the resolution is not positive,
        the grid has no cell or the data length differs from width x height.
    """
    check_frame(msg.header.frame_id, WORLD_FRAME, 'map')
    info = msg.info
    if info.width * info.height > MAX_MAP_CELLS:
        raise InputRejected('too_large', f'map has {info.width} x {info.height} cells, more '
                            f'than {MAX_MAP_CELLS}')
    q = info.origin.orientation
    quaternion = np.array([q.x, q.y, q.z, q.w])
    if not (np.all(np.isfinite(quaternion))
            and abs(float(quaternion @ quaternion) - 1.0) <= QUATERNION_TOLERANCE
            and abs(yaw_of(q)) <= 1e-6):
        raise InputRejected('bad_map', 'map origin is rotated against odom or its quaternion '
                            f'is not a unit one: {quaternion.tolist()} (need an axis-aligned '
                            'grid)')
    origin = (info.origin.position.x, info.origin.position.y)
    if not all(math.isfinite(value) and abs(value) <= MAX_COORDINATE for value in origin):
        raise InputRejected('bad_map', f'map origin {origin} is not finite or beyond '
                            f'+-{MAX_COORDINATE:g} m')
    try:
        geometry = geometry_of(info.resolution, *origin, info.width, info.height)
    except ValueError as error:
        raise InputRejected('bad_map', str(error)) from None
    values = np.asarray(msg.data, dtype=np.int8)
    if values.size != geometry.width * geometry.height:
        raise InputRejected('bad_map', f'map data has {values.size} cells, info says '
                            f'{geometry.width} x {geometry.height}')
    return values.reshape(geometry.height, geometry.width), geometry


class ControllerNode(ManagedNode):
    """Publish safe ``cmd_vel`` from odometry and the barrier constraint or tracked ellipses.

    A lifecycle node (:class:`ManagedNode`): leaving the active state publishes one zero
    command; an activation starts from no inputs, so the watchdog counts from then.
    """

    def __init__(self, **node_kwargs):
        super().__init__('controller_node', PARAMETERS, **node_kwargs)

    def build(self, p):
        """Check the parameters, build the QP or MPC, nominal, planner and interfaces."""
        self.is_mpc = p.method == 'mpc_dcbf'
        if self.is_mpc and p.mode == 'filter':
            raise ValueError(f'filter mode needs a CBF method {CBF_METHODS}: MPC-DCBF '
                             'plans its own inputs and has no nominal command to filter')
        if p.mode == 'filter' and p.nominal == 'planner':
            raise ValueError('nominal planner needs goal mode: in filter mode the nominal '
                             'command is cmd_vel_in')
        if p.mode == 'filter' and p.cmd_in_sync == 'answer' and p.sync_mode != 'exact':
            raise ValueError('cmd_in_sync answer needs sync_mode exact: in latest sync no '
                             'step waits for an input')
        goal = np.asarray(p.goal, dtype=float)
        if goal.shape != (2,):
            raise ValueError(f'goal must be [x, y], got {p.goal}')
        self.goal = goal if np.all(np.isfinite(goal)) else None
        self.limits = RobotLimits(p.max_linear_speed, p.min_linear_speed, p.max_angular_speed)
        if self.is_mpc and p.command_latency > 0.0:
            self.get_logger().warn('command_latency is not used by MPC-DCBF (it plans from the '
                                   'measured pose)')
        if self.is_mpc:
            self.mpc = MPCDCBF(MPCSettings(
                horizon=p.mpc_horizon, time_step=p.mpc_time_step, gamma=p.mpc_gamma,
                safe_distance=p.mpc_safe_distance, max_obstacles=p.mpc_max_obstacles,
                reference_spacing=p.mpc_reference_spacing, max_linear_speed=p.max_linear_speed,
                max_angular_speed=p.max_angular_speed, min_linear_speed=p.min_linear_speed,
                goal_tolerance=p.goal_tolerance, max_iter=p.mpc_max_iter))
        else:
            self.qp = CBFQP(self.limits, p.leading_point_distance, p.alpha_gain, p.slack_weight,
                            p.max_linear_accel if p.braking_distance else None,
                            p.retreat_weight or None)
        self.nominal = GoToGoal(p.nominal_speed, p.goal_tolerance, p.slowdown_distance)
        self.planner = None
        if p.nominal == 'planner':
            self.planner = GridPlanner(PlannerSettings(
                footprint_radius=p.footprint_radius, margin=p.planner_margin,
                clearance_distance=p.planner_clearance_distance,
                occupied_threshold=p.occupied_threshold, hysteresis=p.planner_hysteresis,
                escape_beside_occupied=p.planner_escape_beside_occupied,
                route_tolerance=p.planner_route_tolerance,
                own_cell_free=p.planner_own_cell_free))
        self.tracks_for_planner = (self.planner is not None and not self.is_mpc
                                   and (p.planner_mover_speed > 0.0
                                        or p.planner_mover_headway > 0.0))
        self.stall = None if self.is_mpc else StallDetector(
            p.stall_window, p.stall_progress_ratio, p.stall_min_nominal_speed)
        # Only behind the go-to-goal: in filter mode the filter invents no motion, the planner
        # plans its own way round, and MPC-DCBF has no stall test.
        self.escape = (BoundaryEscape(p.escape_leave_distance, p.escape_side_length)
                       if p.stall_escape and not self.is_mpc and p.mode == 'goal'
                       and p.nominal == 'goal' else None)
        self.last_stop_reason = ''
        self.counters = dict.fromkeys(('commands', 'relaxed', 'fallback', 'stopped',
                                       'rejected', 'unmatched', 'replans', 'no_path',
                                       'stalls', 'escapes', 'unsafe_commands'), 0)
        self.last_level = DiagnosticStatus.OK
        self.last_message = 'waiting for inputs'

        self.cmd_publisher = self.create_managed_publisher(twist_type(p.stamped_cmd), 'cmd_vel',
                                                           RELIABLE_QOS)
        self.status_publisher = self.create_managed_publisher(
            DiagnosticStatus, 'controller/status', RELIABLE_QOS)
        self.diagnostics_publisher = self.create_managed_publisher(DiagnosticArray,
                                                                   'diagnostics', 10)
        self.create_managed_subscription(Odometry, 'odom', self.on_odometry,
                                         sensor_qos(p.sync_mode))
        obstacle_topic = 'tracked_obstacles' if self.is_mpc else 'barrier/constraint'
        self.create_managed_subscription(PointCloud2, obstacle_topic, self.on_obstacles,
                                         STAGE_QOS)
        if p.mode == 'filter':
            self.create_managed_subscription(twist_type(p.stamped_cmd_in), 'cmd_vel_in',
                                             self.on_cmd_in, RELIABLE_QOS)
            if p.cmd_in_sync == 'answer':
                # Steady clock: a step waiting for its command holds sim time still.
                self.create_managed_timer(p.cmd_in_timeout / 2.0, self.expire_cmd_wait,
                                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        else:
            self.create_managed_subscription(PoseStamped, 'goal_pose', self.on_goal,
                                             RELIABLE_QOS)
        if self.planner is not None:
            # Maps are reliable + transient local (REP-2003): a late reader gets the last one.
            self.create_managed_subscription(OccupancyGrid, p.map_topic, self.on_map, MAP_QOS)
            if self.tracks_for_planner:
                self.create_managed_subscription(PointCloud2, 'tracked_obstacles',
                                                 self.on_planner_tracks, STAGE_QOS)
            if p.sync_mode == 'exact':
                # Steady clock: a step waiting for its map holds sim time still.
                self.create_managed_timer(p.map_timeout / 2.0, self.expire_waiting,
                                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_managed_timer(p.control_period, self.on_watchdog)
        if p.sync_mode == 'latest' and self.get_parameter('use_sim_time').value:
            # A simulator that died stops the clock, and with it every sim-time timer
            # (on_watchdog): this one runs on the steady clock. Not in exact sync, where the
            # lockstep simulator holds sim time still while a step is computed.
            self.create_managed_timer(p.control_period, self.on_clock_watchdog,
                                      clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_managed_timer(1.0, self.publish_diagnostics)

    def reset_inputs(self):
        """Start from no inputs, at rest: nothing received before counts as fresh."""
        # The robot starts at rest; reachable_commands narrows the QP around the last command.
        self.last_command = (0.0, 0.0)
        self.last_command_time = None
        self.sent_commands = deque()    # SentCommand still acting or in flight (command_latency)
        self.plan_ms = math.nan         # compute time of the last plan [ms]
        # Planning inputs, 'map' -> (values, geometry) and (CBF methods; MPC-DCBF pairs its
        # tracks anyway) 'tracks' -> (M, 9) ellipses, or error text. Exact sync: per stamp key.
        self.planning_inputs = {'map': OrderedDict(), 'tracks': OrderedDict()}
        self.latest_inputs = {'map': None, 'tracks': None}   # latest sync: the newest
        self.waiting = OrderedDict()    # exact sync: key -> (stamp, pose, obstacles, wall time)
        self.odometry = OrderedDict()   # stamp key -> (stamp, pose or error text)
        self.obstacles = OrderedDict()  # stamp key -> constraint / tracks or error text
        self.received = {}              # input name -> node-clock receipt time [s]
        self.filter_input = None        # (v, w) or error text
        # cmd_in_sync answer: whether filter_input came after the last cmd_vel, and the step
        # (stamp, pose, obstacles, wall time) waiting for one that did.
        self.filter_input_fresh = False
        self.waiting_for_cmd_in = None
        self.armed = False              # a command was published: the watchdog may stop it
        # (node-clock time [s], steady time [s] at which it was first read, whether the clock
        # ran: advanced from a time > 0, 0 being sim time before the first clock message)
        self.clock_reading = (None, time.monotonic(), False)
        self.restart_approach()

    def stop_outputs(self):
        """Command zero velocity once: an inactive controller publishes nothing after it."""
        self.stop(self.get_clock().now().to_msg(), 'inactive (lifecycle)',
                  level=DiagnosticStatus.OK)

    def restart_approach(self):
        """Approach the goal anew: replan, empty the stall window, MPC from the next pose."""
        self.path_start = None
        self.plan = None                # last Plan of the planner
        self.plan_time = None           # its message time [s]
        self.stalled = False
        if self.planner is not None:
            self.planner.reset()
        if self.stall is not None:
            self.stall.reset()
        if self.escape is not None:
            self.escape.reset()
        if self.is_mpc:
            self.mpc.reset()

    # --- inputs ---------------------------------------------------------------------------

    def now(self):
        """Node clock (sim time when use_sim_time) [s]."""
        return self.get_clock().now().nanoseconds * 1e-9

    def restart_timeline(self):
        """Clock reset (a new episode): no inputs, plan or stall window from before.

        The watchdog stays armed: with no input since the reset it stops the robot.
        """
        # A step waiting for its map is dropped without a command: in lockstep a stop now would
        # answer the new episode's first step.
        for topic, queue in (('odom', self.odometry), (self._topic('obstacles'), self.obstacles),
                             (self._topic('map'), self.planning_inputs['map']),
                             ('tracked_obstacles', self.planning_inputs['tracks']),
                             ('odom', self.waiting)):
            for _ in queue:
                self.drops.count(topic, 'clock_reset')
        if self.waiting_for_cmd_in is not None:
            self.drops.count('odom', 'clock_reset')
        armed = self.armed
        self.reset_inputs()
        self.armed = armed

    def _reject(self, topic, rejected):
        """Count a malformed input that still answers its step (with a stop)."""
        self.counters['rejected'] += 1
        self.drop(topic, rejected)
        return f'rejected {topic}: {rejected}'

    def on_odometry(self, msg):
        """Store the pose for its stamp; MPC-DCBF in latest mode computes at every pose."""
        self.accept_stamp('odom', msg.header.stamp)
        self.received['odometry'] = self.now()
        try:
            entry = odometry_pose(msg, WORLD_FRAME)
        except InputRejected as rejected:
            entry = self._reject('odom', rejected)
        if self.is_mpc and self.params.sync_mode == 'latest':
            if self.obstacles:
                self.compute(msg.header.stamp, entry, next(reversed(self.obstacles.values())))
            return
        key = stamp_key(msg.header.stamp)
        self._store('odom', self.odometry, key, (msg.header.stamp, entry))
        self.try_pair(key)

    def on_obstacles(self, msg):
        """Store the constraint (or tracked ellipses) for its stamp and try to pair it."""
        topic = self._topic('obstacles')
        self.accept_stamp(topic, msg.header.stamp)
        self.received['obstacles'] = self.now()
        try:
            entry = tracks_from_cloud(msg) if self.is_mpc else constraint_from_cloud(msg)
        except InputRejected as rejected:
            entry = self._reject(topic, rejected)
        key = stamp_key(msg.header.stamp)
        if self.is_mpc and self.params.sync_mode == 'latest':
            # Only the newest ellipses are used; nothing waits for a partner.
            self.obstacles.clear()
            self.obstacles[key] = entry
            return
        self._store(topic, self.obstacles, key, entry)
        self.try_pair(key)

    def on_cmd_in(self, msg):
        """Remember the command to filter; a non-finite one is rejected and stops the robot.

        With ``cmd_in_sync: answer`` it releases the step waiting for it.
        """
        self.received['cmd_vel_in'] = self.now()
        try:
            self.filter_input = read_twist(msg)
        except InputRejected as rejected:
            self.filter_input = self._reject('cmd_vel_in', rejected)
        self.filter_input_fresh = True
        if self.waiting_for_cmd_in is not None:
            stamp, pose, obstacles, _ = self.waiting_for_cmd_in
            self.waiting_for_cmd_in = None
            self.compute(stamp, pose, obstacles)

    def expire_cmd_wait(self):
        """Stop the step whose cmd_vel_in has not come within ``cmd_in_timeout`` of wall time."""
        timeout = self.params.cmd_in_timeout
        if (self.waiting_for_cmd_in is not None
                and time.monotonic() - self.waiting_for_cmd_in[3] > timeout):
            stamp = self.waiting_for_cmd_in[0]
            self.waiting_for_cmd_in = None
            self.stop(stamp, f'no cmd_vel_in after the previous cmd_vel within {timeout} s '
                      '(cmd_in_sync answer)')

    def on_goal(self, msg):
        """Take a new goal (frame odom); a malformed one is dropped and counted."""
        try:
            check_frame(msg.header.frame_id, WORLD_FRAME, 'goal_pose')
            goal = check_values([msg.pose.position.x, msg.pose.position.y],
                                'goal_pose position', MAX_COORDINATE)
        except InputRejected as rejected:
            self._reject('goal_pose', rejected)
            return
        self.goal = goal
        self.restart_approach()

    def on_map(self, msg):
        """Store the map to plan on."""
        self.accept_stamp(self.params.map_topic, msg.header.stamp)
        try:
            entry = map_from_message(msg)
        except InputRejected as rejected:
            entry = self._reject(self.params.map_topic, rejected)
        self.store_planning_input('map', msg.header.stamp, entry)

    def on_planner_tracks(self, msg):
        """Store the tracked ellipses whose movers the planner leaves out (CBF methods)."""
        self.accept_stamp('tracked_obstacles', msg.header.stamp)
        try:
            entry = tracks_from_cloud(msg)
        except InputRejected as rejected:
            entry = self._reject('tracked_obstacles', rejected)
        self.store_planning_input('tracks', msg.header.stamp, entry)

    def store_planning_input(self, name, stamp, entry):
        """Keep a planning input (exact sync: for its stamp); release a step waiting for it."""
        self.received[name] = self.now()
        if self.params.sync_mode == 'latest':
            self.latest_inputs[name] = entry
            return
        key = stamp_key(stamp)
        buffer = self.planning_inputs[name]
        buffer[key] = entry
        while len(buffer) > PAIR_BUFFER:
            buffer.popitem(last=False)
            self.drops.count(self._topic(name), 'no_partner')
        # Inputs arrive in stamp order: an older step still without this one never gets it.
        for old in [k for k in self.waiting if k < key and k not in buffer]:
            stamp = self.waiting.pop(old)[0]
            self.stop(stamp, f'no {self._topic(name)} with the stamp of this step '
                      '(exact sync)')
        if key in self.waiting:
            stamp, pose, obstacles, _ = self.waiting.pop(key)
            self.compute(stamp, pose, obstacles)

    def expire_waiting(self):
        """Stop a step whose map has not arrived within ``map_timeout`` of wall time."""
        timeout = self.params.map_timeout
        for key in [k for k, entry in self.waiting.items()
                    if time.monotonic() - entry[3] > timeout]:
            stamp = self.waiting.pop(key)[0]
            missing = [self._topic(name) for name in self.planning_inputs
                       if (name == 'map' or self.tracks_for_planner)
                       and key not in self.planning_inputs[name]]
            self.stop(stamp, f'no {" and ".join(missing)} with the stamp of this step within '
                      f'{timeout} s (exact sync)')

    def _store(self, topic, buffer, key, entry):
        buffer[key] = entry
        while len(buffer) > PAIR_BUFFER:
            buffer.popitem(last=False)
            self.counters['unmatched'] += 1
            self.drops.count(topic, 'no_partner')

    def try_pair(self, key):
        """Compute once both inputs of ``key`` are present; drop everything older."""
        if key not in self.odometry or key not in self.obstacles:
            return
        stamp, pose = self.odometry.pop(key)
        obstacles = self.obstacles.pop(key)
        for topic, buffer in (('odom', self.odometry), (self._topic('obstacles'), self.obstacles)):
            for old in [k for k in buffer if k < key]:
                del buffer[old]
                self.counters['unmatched'] += 1
                self.drops.count(topic, 'no_partner')
        self.compute(stamp, pose, obstacles)

    # --- control ----------------------------------------------------------------------------

    def stale_reason(self):
        """Text naming the first input older than its timeout, or '' if all are fresh."""
        p = self.params
        now = self.now()
        required = [('odometry', p.odom_timeout),
                    ('obstacles', p.constraint_timeout)]
        if p.mode == 'filter':
            required.append(('cmd_vel_in', p.cmd_in_timeout))
        if self.planner is not None and p.sync_mode == 'latest':
            # Exact sync pairs them by stamp instead (compute waits for them).
            required.append(('map', p.map_timeout))
            if self.tracks_for_planner:
                required.append(('tracks', p.map_timeout))
        for name, timeout in required:
            received = self.received.get(name)
            if received is None:
                return f'no {self._topic(name)} received'
            if now < received:
                return (f'{self._topic(name)} received before the clock jumped back '
                        '(stale)')
            if now - received > timeout:
                return f'{self._topic(name)} older than {timeout} s (stale)'
        return ''

    def _topic(self, name):
        if name == 'obstacles':
            return 'tracked_obstacles' if self.is_mpc else 'barrier/constraint'
        if name == 'map':
            return self.params.map_topic
        if name == 'tracks':
            return 'tracked_obstacles'
        return name

    def compute(self, stamp, pose, obstacles):
        """Publish one command for the matched pose and obstacle input of ``stamp``."""
        if (self.params.mode == 'filter' and self.params.cmd_in_sync == 'answer'
                and not self.filter_input_fresh):
            # The driver's answer to the previous cmd_vel is on its way (resumed on arrival).
            if self.waiting_for_cmd_in is not None:
                self.stop(self.waiting_for_cmd_in[0], 'a newer step came before the cmd_vel_in '
                          'of this one (cmd_in_sync answer)')
            self.waiting_for_cmd_in = (stamp, pose, obstacles, time.monotonic())
            return
        start = time.perf_counter()
        reason = self.stale_reason()
        for entry in (pose, obstacles, self.filter_input):
            if isinstance(entry, str):
                reason = reason or entry
        if reason:
            self.stop(stamp, reason)
            return
        if self.params.mode == 'goal' and self.goal is None:
            self.stop(stamp, 'no goal (set the goal parameter or publish goal_pose)',
                      level=DiagnosticStatus.WARN)
            return
        if not self.is_mpc and obstacles is not None:
            # Checked before a step waits for its map: a constraint of another pose is
            # rejected now, not when (or whether) the map arrives.
            try:
                check_evaluation_point(obstacles[0], pose, self.params.leading_point_distance)
            except ValueError as error:
                self.counters['rejected'] += 1
                self.drops.count(self._topic('obstacles'), 'wrong_point')
                self.stop(stamp, f'rejected constraint: {error}', level=DiagnosticStatus.ERROR)
                return
        if self.planner is not None:
            if self.replan_due(stamp):
                grid = self.planning_input('map', stamp)
                tracks = self.movers_input(stamp, obstacles)
                if grid is None or tracks is None:
                    # Exact sync: the inputs of this stamp are on their way (resumed on arrival).
                    self.waiting[stamp_key(stamp)] = (stamp, pose, obstacles, time.monotonic())
                    while len(self.waiting) > PAIR_BUFFER:
                        _, (old_stamp, *_) = self.waiting.popitem(last=False)
                        self.stop(old_stamp, f'more than {PAIR_BUFFER} steps waiting for '
                                  'their map (exact sync)')
                    return
                for entry in (grid, tracks):
                    if isinstance(entry, str):
                        self.stop(stamp, entry)
                        return
                self.replan(stamp, pose, grid, tracks)
            if not self.plan.found:
                self.stop(stamp, f'no path: {self.plan.reason}', level=DiagnosticStatus.WARN)
                return
        if self.is_mpc:
            self.compute_mpc(stamp, pose, obstacles, start)
        else:
            self.compute_cbf(stamp, pose, obstacles, start)

    def replan_due(self, stamp):
        """Tell whether to replan: no plan yet, or ``planner_period`` of message time passed."""
        if self.plan is None:
            return True
        elapsed = stamp_to_sec(stamp) - self.plan_time
        # A clock that jumped back (a restarted simulation) also replans.
        return elapsed < 0.0 or elapsed >= self.params.planner_period - 1e-9

    def planning_input(self, name, stamp):
        """Return planning input ``name`` for ``stamp`` (exact sync: None until it came)."""
        if self.params.sync_mode == 'latest':
            return self.latest_inputs[name]
        key = stamp_key(stamp)
        buffer = self.planning_inputs[name]
        for old in [k for k in buffer if k < key]:
            del buffer[old]
        return buffer.get(key)

    def movers_input(self, stamp, obstacles):
        """Return the tracks the planner clears or zones at ``stamp`` (None: not yet).

        MPC-DCBF plans with the tracks of its own pair; CBF methods with those of the stamp.
        """
        if self.is_mpc:
            return obstacles
        if self.tracks_for_planner:
            return self.planning_input('tracks', stamp)
        return np.empty((0, len(TRACK_FIELDS)))

    def replan(self, stamp, pose, grid, tracks):
        """Plan to the goal on ``grid = (values, geometry)``, zoning or clearing ``tracks``.

        A change between path and no path is published on diagnostics at once.
        """
        values, geometry = grid
        before = self.plan
        timer = time.perf_counter()
        p = self.params
        if p.planner_mover_speed > 0.0:
            values = clear_moving_obstacles(values, geometry, tracks, p.planner_mover_speed)
        zones = (moving_obstacle_zones(geometry, tracks, p.planner_mover_headway,
                                       self.planner.settings.inflation_radius)
                 if p.planner_mover_headway > 0.0 else None)
        self.plan = self.planner.plan(values, geometry, pose[:2], self.goal, zones)
        self.plan_ms = (time.perf_counter() - timer) * 1e3
        self.plan_time = stamp_to_sec(stamp)
        self.counters['replans'] += 1
        if not self.plan.found:
            self.counters['no_path'] += 1
        if before is None or before.found != self.plan.found:
            if not self.plan.found:
                self.get_logger().warn(f'no path: {self.plan.reason}')
            self.publish_diagnostics()

    def compute_cbf(self, stamp, pose, constraint, start):
        """CBF-QP on the leading point for the nominal (goal) or filtered (teleop) input."""
        p = self.params
        measured_point = leading_point(pose, p.leading_point_distance)
        # The evaluation point was checked against the pose in compute().
        barrier = None if constraint is None else constraint[1]
        if p.command_latency > 0.0:
            pose, barrier = rows_at_effect(pose, stamp_to_sec(stamp), self.sent_commands,
                                           p.command_latency, barrier, p.leading_point_distance)
        point = leading_point(pose, p.leading_point_distance)
        reason_prefix = ''
        if p.mode == 'filter':
            u_nom = from_unicycle(*self.filter_input, pose[2], p.leading_point_distance)
        else:
            if self.planner is not None:
                nominal = follow_path(self.plan.path, point, self.goal, p.planner_lookahead,
                                      self.nominal)
            else:
                nominal = self.nominal.command(point, self.goal)
            u_nom = nominal.u
            reason_prefix = 'goal reached; ' if nominal.reached else ''
            if self.escape is not None and not nominal.reached:
                escape = self.escape.update(point, self.goal, u_nom, barrier, self.stalled)
                if escape.restarted:
                    # A stall reported from now on is one of the escape (control/escape.py).
                    self.stall.reset()
                    self.counters['escapes'] += 1
                u_nom = escape.u
                reason_prefix = f'{escape.reason}; ' if escape.reason else ''
        certify = (self.qp.certify_slow_down
                   if p.mode == 'filter' and p.filter_policy == 'slow_down' else self.qp.certify)
        u_safe, status = certify(pose, u_nom, barrier, self.command_bounds(stamp),
                                 speed=self.last_command[0])
        self.counters['relaxed'] += status.status == RELAXED
        self.counters['fallback'] += status.status == FALLBACK
        level = DiagnosticStatus.OK if status.status != FALLBACK else DiagnosticStatus.WARN
        stall = self.stall.update(stamp_to_sec(stamp), measured_point, float(np.hypot(*u_nom)))
        self.counters['stalls'] += stall.stalled and not self.stalled
        self.stalled = stall.stalled
        if stall.stalled:
            # Reported only: the command stays the filter's answer to the nominal.
            reason_prefix = (f'stalled: the leading point travelled {stall.travelled:.3f} m '
                             f'in {stall.span:.1f} s while the nominal asked for '
                             f'{stall.asked:.3f} m; ') + reason_prefix
            level = max(level, DiagnosticStatus.WARN)
        self.publish(stamp, status.v, status.w, level, {
            'h': status.h, 'dh_dt': status.dh_dt, 'slack': status.slack,
            'u_nom_x': float(u_nom[0]), 'u_nom_y': float(u_nom[1]),
            'u_x': float(u_safe[0]), 'u_y': float(u_safe[1]), 'deviation': status.deviation,
            'status': status.status, 'reason': reason_prefix + status.reason}, start)

    def command_bounds(self, stamp):
        """Commands the QP may certify now: all within the limits, or those reachable.

        With ``reachable_commands`` the box is narrowed to what the robot's acceleration
        limits reach from the previous command by the next one, one period of message time
        after this stamp (the period between the last two commands; ``control_period`` at
        first), so that a certified command is one the robot executes.
        """
        p = self.params
        if not p.reachable_commands:
            return None
        now = stamp_to_sec(stamp)
        period = p.control_period
        if self.last_command_time is not None and now > self.last_command_time:
            period = min(now - self.last_command_time, MAX_REACHABLE_PERIOD)
        return self.limits.reachable(self.last_command, p.max_linear_accel, p.max_angular_accel,
                                     period)

    def compute_mpc(self, stamp, pose, tracks, start):
        """MPC-DCBF along the planned path, or the straight one from where the goal was taken."""
        if self.path_start is None:
            self.path_start = pose[:2].copy()
        path = self.plan.path if self.planner is not None else None
        (v, w), status = self.mpc.solve(pose, self.goal, tracks, self.path_start, path=path)
        self.counters['fallback'] += status.status == FALLBACK
        level = DiagnosticStatus.OK if status.status != FALLBACK else DiagnosticStatus.WARN
        self.publish(stamp, v, w, level, {
            'h': status.min_barrier, 'dh_dt': math.nan, 'slack': 0.0,
            'u_nom_x': math.nan, 'u_nom_y': math.nan, 'u_x': math.nan, 'u_y': math.nan,
            'deviation': math.nan, 'status': status.status,
            'reason': status.reason or status.solver_status}, start)

    def stop(self, stamp, reason, level=DiagnosticStatus.ERROR):
        """Command zero velocity and say why."""
        start = time.perf_counter()
        self.counters['stopped'] += 1
        if reason != self.last_stop_reason:
            self.get_logger().warn(f'stopping: {reason}')
        self.last_stop_reason = reason
        nan = math.nan
        self.publish(stamp, 0.0, 0.0, level, {
            'h': nan, 'dh_dt': nan, 'slack': 0.0, 'u_nom_x': nan, 'u_nom_y': nan, 'u_x': 0.0,
            'u_y': 0.0, 'deviation': nan, 'status': STOPPED, 'reason': reason}, start)

    def publish(self, stamp, v, w, level, values, start):
        """Publish cmd_vel and controller/status (keys: docs/design.md, Topics).

        A command that is not finite or outside the limits (beyond ``COMMAND_TOLERANCE``) is
        replaced by a stop: the last line behind the solvers.
        """
        if not self.within_limits(v, w):
            self.counters['unsafe_commands'] += 1
            self.get_logger().error(f'computed command v={v}, w={w} is not finite or outside '
                                    'the limits: stopping', throttle_duration_sec=5.0)
            values = dict(values, status=STOPPED, reason=f'computed command v={v!r}, w={w!r} '
                          'outside the limits: stopped')
            v, w, level = 0.0, 0.0, DiagnosticStatus.ERROR
        self.cmd_publisher.publish(make_twist(v, w, self.params.stamped_cmd, stamp))
        self.filter_input_fresh = False
        self.last_command = (float(v), float(w))
        self.last_command_time = stamp_to_sec(stamp)
        if self.params.command_latency > 0.0:
            self.remember_sent(SentCommand(self.last_command_time, *self.last_command))
        self.armed = True
        self.counters['commands'] += 1
        values = dict(values, v=float(v), w=float(w), nominal=self.nominal_source(),
                      planner=self.planner_status(), stalled=self.stalled,
                      compute_ms=(time.perf_counter() - start) * 1e3, stamp=stamp_to_sec(stamp))
        order = ('h', 'dh_dt', 'slack', 'u_nom_x', 'u_nom_y', 'u_x', 'u_y', 'v', 'w',
                 'deviation', 'status', 'reason', 'nominal', 'planner', 'stalled', 'compute_ms',
                 'stamp')
        self.last_level, self.last_message = level, values['status']
        self.status_publisher.publish(make_status(
            'controller', level, values['status'], {key: values[key] for key in order}))

    def remember_sent(self, command):
        """Keep ``command`` and those still acting at its time, given ``command_latency``."""
        sent = self.sent_commands
        while sent and sent[-1].time > command.time:
            sent.pop()      # a clock that jumped back: those commands never act after this one
        sent.append(command)
        # Command 0 acts until command 1 takes over, command_latency after it was sent.
        while len(sent) > 1 and sent[1].time + self.params.command_latency <= command.time:
            sent.popleft()

    def within_limits(self, v, w):
        """Whether ``(v, w)`` is finite and within the speed limits (``COMMAND_TOLERANCE``)."""
        limits = self.limits
        return (math.isfinite(v) and math.isfinite(w)
                and limits.min_linear_speed - COMMAND_TOLERANCE <= v
                <= limits.max_linear_speed + COMMAND_TOLERANCE
                and abs(w) <= limits.max_angular_speed + COMMAND_TOLERANCE)

    def on_watchdog(self):
        """Stop the robot while an input is stale (only once a command has been sent)."""
        reason = self.stale_reason()
        if reason and self.armed:
            self.stop(self.get_clock().now().to_msg(), reason)

    def on_clock_watchdog(self):
        """Stop the robot while sim time stands still for ``odom_timeout`` of wall time.

        Latest sync with ``use_sim_time`` only, once the clock ran (advanced from a time > 0):
        a dead simulator stops the clock, so no input ever ages in sim time and
        :meth:`on_watchdog` no longer ticks.
        """
        now, wall = self.now(), time.monotonic()
        last, since, ran = self.clock_reading
        if now != last:
            self.clock_reading = (now, wall, ran or (last is not None and last > 0.0))
        elif ran and self.armed and wall - since > self.params.odom_timeout:
            self.stop(self.get_clock().now().to_msg(),
                      f'clock stopped: sim time stood still for {self.params.odom_timeout} s of '
                      'wall time (simulator gone?)')

    def nominal_source(self):
        """Where u_nom comes from: ``cmd_vel_in`` (filter mode), ``goal`` or ``planner``."""
        return 'cmd_vel_in' if self.params.mode == 'filter' else self.params.nominal

    def planner_status(self):
        """``planned: <what the path ends at>``, ``no_path: <why>``, or '' (no planner/plan)."""
        if self.planner is None or self.plan is None:
            return ''
        return f'{self.plan.status}: {self.plan.reason}'

    def publish_diagnostics(self):
        """ROS diagnostics: health, last stop reason, counters, planner and stall state."""
        message, level = self.last_message, self.last_level
        if self.plan is not None and not self.plan.found:
            message = f'{message}; no path: {self.plan.reason}'
            level = max(level, DiagnosticStatus.WARN)
        if self.stalled:
            message = f'{message}; stalled'
            level = max(level, DiagnosticStatus.WARN)
        status = make_status(f'{self.get_name()}: {self.params.method}', level, message,
                             dict(self.counters, last_stop_reason=self.last_stop_reason,
                                  mode=self.params.mode, sync_mode=self.params.sync_mode,
                                  nominal=self.nominal_source(),
                                  planner=self.planner_status(), plan_ms=self.plan_ms,
                                  stalled=self.stalled, **self.drops.values()))
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_publisher.publish(array)


def main(args=None):
    """Run the controller node."""
    return run_node(ControllerNode, PARAMETERS + MANAGED_PARAMETERS, DESCRIPTION, args)


if __name__ == '__main__':
    main()

"""ROS 2 wrapper of the pybullet TurtleBot3 simulator: clock, odometry, scan, episode state.

``lockstep`` mode publishes step k's odometry and scan with the same stamp and advances only when
a command arrives after that publication (or ``lockstep_timeout`` wall seconds pass; then the
last command is reused and the event counted). ``realtime`` mode steps on a wall-clock timer
with the newest command. The simulator's own timers run on the steady clock: a node with
``use_sim_time`` waiting for ``/clock`` that only it publishes would never start.

A world's faults (:mod:`dlgp_cbf_ros.sim.faults`) are the core's; this node publishes the scans
the core's scan channel releases (dropped ones never, delayed ones later with their capture
stamp). A lockstep step that published no scan expects no answer (an exact-sync stack computes
per scan) and is advanced at the next poll with the last command.
"""

import array
import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import LaserScan, PointCloud2
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

from dlgp_cbf_ros.nodes.clouds import make_cloud
from dlgp_cbf_ros.nodes.managed import run_node
from dlgp_cbf_ros.nodes.messages import (make_status, quaternion_from_yaw, sec_to_stamp,
                                         stamp_to_sec)
from dlgp_cbf_ros.nodes.parameters import declare_parameters, ParamSpec
from dlgp_cbf_ros.nodes.qos import LATCHED_QOS, RELIABLE_QOS, SENSOR_PUB_QOS
from dlgp_cbf_ros.nodes.twists import read_twist, twist_type
from dlgp_cbf_ros.resources import world_path
from dlgp_cbf_ros.sim.faults import Faults
from dlgp_cbf_ros.sim.lidar import SIMULATED_INTENSITY
from dlgp_cbf_ros.sim.simulator import Simulator
from dlgp_cbf_ros.sim.world import load_world

PARAMETERS = (
    ParamSpec('world', 'paper', 'World file path, or the name of a file in worlds/'),
    ParamSpec('mode', 'lockstep', 'lockstep: advance when the command for the step arrived; '
              'realtime: wall-clock paced', choices=('lockstep', 'realtime')),
    ParamSpec('seed', 0, 'Seed of the scan and odometry noise', 0, 2 ** 31 - 1),
    ParamSpec('gui', False, 'Show the pybullet GUI (needs a display)'),
    ParamSpec('stamped_cmd', False, 'cmd_vel is geometry_msgs/TwistStamped (TurtleBot3 Jazzy '
              'teleop) instead of Twist'),
    ParamSpec('lockstep_timeout', 2.0, 'Lockstep: wall time to wait for the command of a step '
              'before advancing with the last one', 0.001, 3600.0, unit='s'),
    ParamSpec('startup_timeout', 10.0, 'Lockstep: wall time to wait for a cmd_vel publisher and '
              'scan and odom subscribers before the first step', 0.0, 3600.0, unit='s'),
    ParamSpec('min_odom_subscribers', 1, 'Lockstep: odom subscriptions that must be matched '
              'before the first step (the launcher sets the number its stack has)', 1, 1000),
    ParamSpec('realtime_factor', 1.0, 'Realtime: simulated seconds per wall second', 0.01,
              100.0),
    ParamSpec('cmd_timeout', 0.5, 'Realtime: a command older than this (sim time) is replaced '
              'by a stop', 0.0, 60.0, unit='s'),
    ParamSpec('publish_points', False, 'Also publish the 3-D cloud on points'),
    ParamSpec('odom_position_noise', 0.0, 'Std of white noise on the odometry position', 0.0,
              1.0, unit='m'),
    ParamSpec('odom_yaw_noise', 0.0, 'Std of white noise on the odometry yaw', 0.0, 1.0,
              unit='rad'),
    ParamSpec('odom_velocity_noise', 0.0, 'Std of white noise on the odometry twist', 0.0, 1.0,
              unit='m/s, rad/s'),
)

DESCRIPTION = ('sim_node: TurtleBot3 (kinematic, or pybullet physics) with a simulated VLP-16 or '
               'LDS-01 in a YAML world, optional injected faults; publishes clock, odom, scan, '
               'sim/state, sim/episode; consumes cmd_vel.')
EPISODE_LEVELS = {'running': DiagnosticStatus.OK, 'goal_reached': DiagnosticStatus.OK,
                  'time_limit': DiagnosticStatus.WARN, 'collision': DiagnosticStatus.ERROR}
# Lockstep housekeeping (startup check, command timeout) polls at this wall period [s]; steps
# themselves are triggered by the command callback, not by this timer.
POLL_PERIOD = 0.005
DIAGNOSTICS_PERIOD = 1.0
STATIC_COLOR = (0.05, 0.05, 0.05)
DYNAMIC_COLORS = ((0.85, 0.15, 0.15), (0.1, 0.6, 0.1), (0.15, 0.3, 0.85), (0.9, 0.55, 0.05),
                  (0.6, 0.2, 0.7), (0.0, 0.65, 0.7))


class SimNode(Node):
    """Simulator node; ``episode`` and ``finished`` tell an in-process launcher when it ended."""

    def __init__(self, **node_kwargs):
        super().__init__('sim_node', **node_kwargs)
        self.params = declare_parameters(self, PARAMETERS)
        self.world = load_world(world_path(self.params.world))
        self.sim = Simulator(self.world, seed=self.params.seed, gui=self.params.gui)
        self.lockstep = self.params.mode == 'lockstep'
        self.counters = {'lockstep_timeouts': 0, 'rejected_commands': 0, 'stale_commands': 0}
        self._command = (0.0, 0.0)
        self._command_time = -math.inf
        # Stamp of the newest scan published [s]: a stamped command older than it is stale.
        self._answered_stamp = 0.0
        self._awaiting_command = False
        self._scan_published = False
        self._started = False
        self._published_wall = None
        self._created_wall = time.monotonic()
        self._first_step_wall = None
        self._scan_seconds = 0.0
        self._episode_published = None

        self._clock_pub = self.create_publisher(ClockMsg, 'clock', QoSProfile(depth=10))
        self._odom_pub = self.create_publisher(Odometry, 'odom', SENSOR_PUB_QOS)
        self._scan_pub = self.create_publisher(LaserScan, 'scan', SENSOR_PUB_QOS)
        self._points_pub = (self.create_publisher(PointCloud2, 'points', SENSOR_PUB_QOS)
                            if self.params.publish_points else None)
        self._obstacles_pub = self.create_publisher(MarkerArray, 'sim/obstacles', RELIABLE_QOS)
        self._state_pub = self.create_publisher(DiagnosticStatus, 'sim/state', RELIABLE_QOS)
        self._episode_pub = self.create_publisher(DiagnosticStatus, 'sim/episode', LATCHED_QOS)
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, 'diagnostics',
                                                      QoSProfile(depth=10))
        self._cmd_sub = self.create_subscription(
            twist_type(self.params.stamped_cmd), 'cmd_vel', self._on_command, RELIABLE_QOS)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        period = (POLL_PERIOD if self.lockstep
                  else self.sim.period / self.params.realtime_factor)
        self._timer = self.create_timer(period, self._on_timer, clock=steady)
        self.create_timer(DIAGNOSTICS_PERIOD, self._publish_diagnostics, clock=steady)
        self._publish_episode()
        self.get_logger().info(
            f'world {self.world.name!r} ({self.world.source}), {self.params.mode} mode, '
            f'step {self.sim.period:.3f} s, {self.world.sensor.type}, seed {self.params.seed}'
            + ('' if self.world.faults == Faults() else f', faults {self.world.faults}'))

    @property
    def episode(self):
        """Current :class:`dlgp_cbf_ros.sim.simulator.Episode`."""
        return self.sim.episode

    @property
    def finished(self):
        """True once the episode has ended (goal, collision or time limit)."""
        return not self.sim.episode.running

    # --- stepping ---------------------------------------------------------------------------

    def _on_timer(self):
        if self.finished:
            return
        if not self.lockstep:
            if not self._started:
                self._publish_step()
                return
            fresh = self.sim.time - self._command_time <= self.params.cmd_timeout
            self._advance(self._command if fresh else (0.0, 0.0))
            return
        now = time.monotonic()
        if not self._started:
            if self._stack_connected() or now - self._created_wall >= self.params.startup_timeout:
                self._publish_step()
        elif self._awaiting_command and not self._scan_published:
            self._advance(self._command)    # no scan this step: nothing will answer it
        elif self._awaiting_command and now - self._published_wall >= self.params.lockstep_timeout:
            self.counters['lockstep_timeouts'] += 1
            self.get_logger().warning(
                f'no command for step {self.sim.steps} within {self.params.lockstep_timeout} s; '
                f'advancing with the last one', throttle_duration_sec=5.0)
            self._advance(self._command)

    def _stack_connected(self):
        # Matched endpoints, not merely discovered ones: a command sent before our reader
        # matched its writer would be lost and the first lockstep step would never be answered.
        return (self._cmd_sub.get_publisher_count() > 0
                and self._scan_pub.get_subscription_count() > 0
                and self._odom_pub.get_subscription_count() >= self.params.min_odom_subscribers)

    def _on_command(self, msg):
        if self.params.stamped_cmd and stamp_to_sec(msg.header.stamp) > 0.0 and (
                stamp_to_sec(msg.header.stamp) < self._answered_stamp - 1e-9):
            # A command computed for an earlier step must not count as the answer to this one.
            self.counters['stale_commands'] += 1
            return
        try:
            self._command = read_twist(msg)
        except ValueError as error:
            self.counters['rejected_commands'] += 1
            self.get_logger().error(f'{error}: rejected, robot stops', throttle_duration_sec=5.0)
            self._command = (0.0, 0.0)
        self._command_time = self.sim.time
        if self.lockstep and self._awaiting_command and not self.finished:
            self._advance(self._command)

    def _advance(self, command):
        self._awaiting_command = False
        self.sim.step(*command)
        self._publish_step()

    def _publish_step(self):
        if not self._started:
            self._started = True
            self._first_step_wall = time.monotonic()
        stamp = sec_to_stamp(self.sim.time)
        self._clock_pub.publish(ClockMsg(clock=stamp))
        self._odom_pub.publish(self._odometry(stamp))
        started = time.perf_counter()
        captured = self.sim.scan(with_points=self._points_pub is not None)
        self._scan_seconds += time.perf_counter() - started
        released = self.sim.scan_channel.transmit(captured, self.sim.time)
        for scan in released:
            scan_stamp = sec_to_stamp(scan.stamp)
            self._scan_pub.publish(self._laser_scan(scan, scan_stamp))
            if self._points_pub is not None:
                self._points_pub.publish(self._cloud(scan, scan_stamp))
            self._answered_stamp = scan.stamp
        self._scan_published = bool(released)
        if self._obstacles_pub.get_subscription_count() > 0:
            # Markers are for viewers (RViz, a bag): built only when one is matched.
            self._obstacles_pub.publish(self._markers(stamp))
        self._state_pub.publish(self._state())
        if self.finished:
            self._publish_episode()
            self._publish_diagnostics()
            return
        self._awaiting_command = self.lockstep
        self._published_wall = time.monotonic()

    # --- messages ---------------------------------------------------------------------------

    def _odometry(self, stamp):
        noise = (self.params.odom_position_noise, self.params.odom_yaw_noise,
                 self.params.odom_velocity_noise)
        pose, velocity = self.sim.odometry(*noise)
        msg = Odometry()
        msg.header.stamp = stamp
        msg.header.frame_id = 'odom'
        msg.child_frame_id = 'base_footprint'
        msg.pose.pose.position.x, msg.pose.pose.position.y = pose[0], pose[1]
        msg.pose.pose.orientation = quaternion_from_yaw(pose[2])
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = velocity
        position_var, yaw_var, velocity_var = (float(std) ** 2
                                               for std in self.sim.odometry_noise(*noise))
        msg.pose.covariance = _diagonal6((position_var, position_var, 0.0, 0.0, 0.0, yaw_var))
        msg.twist.covariance = _diagonal6((velocity_var, 0.0, 0.0, 0.0, 0.0, velocity_var))
        return msg

    def _laser_scan(self, scan, stamp):
        msg = LaserScan()
        msg.header.stamp = stamp
        msg.header.frame_id = 'base_scan'
        msg.angle_min = scan.angle_min
        msg.angle_increment = scan.angle_increment
        msg.angle_max = scan.angle_min + scan.angle_increment * (len(scan.ranges) - 1)
        msg.time_increment = 0.0
        msg.scan_time = scan.scan_time
        msg.range_min = scan.range_min
        msg.range_max = scan.range_max
        msg.ranges = array.array('f', scan.ranges.astype(np.float32).tobytes())
        return msg

    def _cloud(self, scan, stamp):
        header = Header(stamp=stamp, frame_id='base_scan')
        points = scan.points.astype(np.float32)
        return make_cloud(header, {
            'x': points[:, 0], 'y': points[:, 1], 'z': points[:, 2],
            'intensity': np.full(len(points), SIMULATED_INTENSITY, dtype=np.float32),
            'ring': scan.rings})

    def _markers(self, stamp):
        markers = MarkerArray()
        poses = self.world.obstacle_poses(self.sim.time)
        dynamic_index = 0
        for index, (obstacle, pose) in enumerate(zip(self.world.obstacles, poses)):
            marker = Marker()
            marker.header.stamp = stamp
            marker.header.frame_id = 'odom'
            marker.ns = 'dynamic' if obstacle.is_dynamic else 'static'
            marker.id = index
            marker.type = Marker.CYLINDER if obstacle.shape == 'cylinder' else Marker.CUBE
            marker.action = Marker.ADD
            marker.pose.position.x, marker.pose.position.y = float(pose[0]), float(pose[1])
            marker.pose.position.z = 0.5 * obstacle.height
            marker.pose.orientation = quaternion_from_yaw(float(pose[2]))
            marker.scale.x, marker.scale.y, marker.scale.z = (float(s) for s in obstacle.size)
            if obstacle.is_dynamic:
                color = DYNAMIC_COLORS[dynamic_index % len(DYNAMIC_COLORS)]
                dynamic_index += 1
            else:
                color = STATIC_COLOR
            marker.color.r, marker.color.g, marker.color.b = color
            marker.color.a = 1.0
            markers.markers.append(marker)
        return markers

    def _state(self):
        x, y, yaw = self.sim.pose
        v, w = self.sim.velocity
        values = {'time': self.sim.time, 'x': x, 'y': y, 'yaw': yaw, 'v': v, 'w': w,
                  'min_clearance': self.sim.min_clearance(),
                  'min_center_distance': self.sim.min_center_distance(),
                  'speed_toward_obstacle': self.sim.speed_toward_nearest_obstacle(),
                  'collided': self.sim.collided, 'episode': self.sim.episode.state,
                  'step': self.sim.steps, **self.counters,
                  'dropped_scans': self.sim.scan_channel.dropped}
        if self.sim.contact is not None:
            values.update(_contact_values(self.sim.contact))
        return make_status('sim/state', EPISODE_LEVELS[self.sim.episode.state],
                           self.sim.episode.state, values)

    def _publish_episode(self):
        episode = self.sim.episode
        if episode == self._episode_published:
            return
        self._episode_published = episode
        self._episode_pub.publish(make_status(
            'sim/episode', EPISODE_LEVELS[episode.state], episode.state,
            {'time': episode.time, 'reason': episode.reason}))
        if not episode.running:
            log = (self.get_logger().info if episode.state == 'goal_reached'
                   else self.get_logger().warning)
            log(f'episode ended: {episode.state} at t={episode.time:.2f} s ({episode.reason})')

    def _publish_diagnostics(self):
        steps = max(self.sim.steps, 1)
        elapsed = (time.monotonic() - self._first_step_wall) if self._first_step_wall else 0.0
        degraded = self.counters['lockstep_timeouts'] or self.counters['rejected_commands']
        problems = [f'{count} {name.replace("_", " ")}'
                    for name, count in self.counters.items() if count]
        message = '; '.join([self.sim.episode.state] + problems)
        level = DiagnosticStatus.WARN if degraded else DiagnosticStatus.OK
        status = make_status('sim_node', level, message, {
            'steps': self.sim.steps, 'sim_time': self.sim.time,
            'real_time_factor': self.sim.time / elapsed if elapsed > 0 else 0.0,
            'scan_ms_mean': 1e3 * self._scan_seconds / steps, **self.counters,
            'dropped_scans': self.sim.scan_channel.dropped})
        status.hardware_id = 'pybullet'
        diagnostics = DiagnosticArray(status=[status])
        diagnostics.header.stamp = sec_to_stamp(self.sim.time)
        self._diagnostics_pub.publish(diagnostics)

    def destroy_node(self):
        """Close the pybullet client, then destroy the node."""
        self.sim.close()
        super().destroy_node()


def _contact_values(contact):
    """``sim/state`` keys of the first contact (:class:`dlgp_cbf_ros.sim.simulator.Contact`).

    Sent from the step in which the contact happened on (the episode ends with it); the step's
    own ``min_clearance`` is sampled at the step's end, the contact's at its substep.
    """
    return {
        'contact_time': contact.time, 'contact_clearance': contact.clearance,
        'contact_center_distance': contact.center_distance, 'contact_obstacle': contact.obstacle,
        'contact_obstacle_vx': contact.obstacle_velocity[0],
        'contact_obstacle_vy': contact.obstacle_velocity[1],
        'contact_x': contact.point[0], 'contact_y': contact.point[1],
        'contact_robot_x': contact.robot_position[0],
        'contact_robot_y': contact.robot_position[1],
        'contact_robot_vx': contact.robot_velocity[0],
        'contact_robot_vy': contact.robot_velocity[1],
        'contact_approach_speed': contact.approach_speed}


def _diagonal6(values):
    covariance = np.zeros((6, 6))
    covariance[np.diag_indices(6)] = values
    return covariance.reshape(-1).tolist()


def main(args=None):
    """Run the simulator node (``--help`` lists the parameters)."""
    return run_node(lambda: SimNode(), PARAMETERS, DESCRIPTION, args=args)


if __name__ == '__main__':
    main()

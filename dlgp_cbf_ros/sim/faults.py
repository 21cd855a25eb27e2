"""Injected faults: what a world's ``faults:`` section asks of the simulator, and its models.

The specification (:class:`Faults`, validated by :func:`dlgp_cbf_ros.sim.world.world_from_dict`)
and three small models the simulator wires in: :class:`ScanChannel` (scans dropped at random or
published late, with their true stamp), :class:`DelayLine` (a command taking effect later) and
:class:`DriftingOdometry` (dead reckoning that over- or under-counts distance and turns). The
first-order motor lag is :func:`dlgp_cbf_ros.sim.robot.limit_twist`'s ``time_constant``; the
physics plant is :class:`dlgp_cbf_ros.sim.bullet.PhysicsPlant`. Ground truth (collisions,
clearance, ``sim/state``) never sees a fault: only what the robot's sensors report and how it
responds to commands change. Every model is deterministic; the only randomness (which scans are
dropped) comes from a generator the simulator seeds from its own seed.
"""

import math
from collections import deque
from dataclasses import dataclass, field

from dlgp_cbf_ros.sim.robot import wrap_angle

PLANTS = ('kinematic', 'physics')
# Times at or below another by this much count as reached [s] (step and substep times are sums
# of floating-point periods).
TIME_EPSILON = 1e-9


@dataclass(frozen=True)
class OdomNoise:
    """White Gaussian noise added to every odometry message (standard deviations).

    Attributes
    ----------
    position : float
        On x and y, each [m].
    yaw : float
        On the yaw [rad].
    velocity : float
        On v [m/s] and w [rad/s].
    """

    position: float = 0.0
    yaw: float = 0.0
    velocity: float = 0.0


@dataclass(frozen=True)
class OdomDrift:
    """Systematic dead-reckoning error of the odometry (accumulates with motion and time).

    Attributes
    ----------
    distance_fraction : float
        Position error accumulated per metre travelled [m/m] (0.02: 2 % of the distance).
    direction : float
        Direction of that error relative to the direction of travel [rad]: 0 over-reports the
        distance (a wheel radius set too large), pi under-reports it, pi/2 creeps to the left.
    yaw_rate : float
        Heading error accumulated per second [rad/s] (a gyro bias; positive: counter-clockwise).
    """

    distance_fraction: float = 0.0
    direction: float = 0.0
    yaw_rate: float = 0.0

    @property
    def active(self):
        """True if the odometry drifts at all."""
        return self.distance_fraction != 0.0 or self.yaw_rate != 0.0


@dataclass(frozen=True)
class Faults:
    """The ``faults:`` section of a world; the defaults are a fault-free simulation.

    Attributes
    ----------
    plant : str
        ``kinematic`` (the unicycle the controllers assume) or ``physics`` (pybullet body driven
        by wheel velocity motors).
    scan_drop_probability : float
        Probability in [0, 1] that a captured scan is never published.
    scan_latency : float
        A scan is published this long after its capture, with its capture stamp [s] (at the
        first step at or after that time: resolution one scan period).
    command_latency : float
        A received command reaches the robot this much later [s].
    actuation_delay : float
        Dead time of the drive after the command reached it [s]; adds to ``command_latency``.
    motor_time_constant : float
        First-order lag of the velocities toward the (acceleration-limited) command [s].
    odom_noise : OdomNoise
    odom_drift : OdomDrift
    wheel_torque_limit : float
        Physics plant: largest torque of each wheel's velocity motor [N m].
    """

    plant: str = 'kinematic'
    scan_drop_probability: float = 0.0
    scan_latency: float = 0.0
    command_latency: float = 0.0
    actuation_delay: float = 0.0
    motor_time_constant: float = 0.0
    odom_noise: OdomNoise = field(default_factory=OdomNoise)
    odom_drift: OdomDrift = field(default_factory=OdomDrift)
    wheel_torque_limit: float = 1.0

    @property
    def command_delay(self):
        """Total dead time from receiving a command to the drive acting on it [s]."""
        return self.command_latency + self.actuation_delay


class ScanChannel:
    """The link between the LiDAR and its subscribers: drops scans and delays the others.

    Parameters
    ----------
    drop_probability : float
        Probability in [0, 1] that a scan is dropped (one uniform draw per scan, only when > 0).
    latency : float
        Time from capture to publication [s], >= 0.
    rng : numpy.random.Generator
        Source of the drop draws (seeded by the simulator).

    Attributes
    ----------
    dropped : int
        Scans dropped so far.
    """

    def __init__(self, drop_probability, latency, rng):
        self.drop_probability = drop_probability
        self.latency = latency
        self._rng = rng
        self._queue = deque()   # (publication time [s], scan), in capture order
        self.dropped = 0

    def transmit(self, scan, now):
        """Hand over the scan just captured; return the scans to publish at ``now``.

        Parameters
        ----------
        scan : dlgp_cbf_ros.sim.lidar.Scan
            Captured at ``scan.stamp`` [s] (its stamp is kept).
        now : float
            Current time [s].

        Returns
        -------
        list of dlgp_cbf_ros.sim.lidar.Scan
            Every queued scan due by ``now``, oldest first (without faults: ``[scan]``).
        """
        if self.drop_probability > 0.0 and self._rng.random() < self.drop_probability:
            self.dropped += 1
        else:
            self._queue.append((scan.stamp + self.latency, scan))
        due = []
        while self._queue and self._queue[0][0] <= now + TIME_EPSILON:
            due.append(self._queue.popleft()[1])
        return due


class DelayLine:
    """A held value that follows each new input ``delay`` seconds after it was given.

    Parameters
    ----------
    delay : float
        Dead time [s], >= 0.
    initial : object
        Value before the first input has taken effect.
    """

    def __init__(self, delay, initial):
        self.delay = delay
        self._current = initial
        self._pending = deque()  # (effective time [s], value), in input order

    def push(self, time, value):
        """Give ``value`` at ``time`` [s] (times must not decrease); it acts at time + delay."""
        self._pending.append((time + self.delay, value))

    def value_at(self, time):
        """Value in effect at ``time`` [s]: the newest input whose effective time has come."""
        while self._pending and self._pending[0][0] <= time + TIME_EPSILON:
            self._current = self._pending.popleft()[1]
        return self._current


class DriftingOdometry:
    """Dead reckoning of the true motion with a distance-proportional and a heading error.

    Every true increment (the displacement and turn since the last call, in the body frame at
    its start) is mis-measured: the displacement d gains ``distance_fraction * R(direction) d``,
    the turn gains ``yaw_rate * dt``; the measured increments are composed onto the odometry
    pose. On a straight run the position error is therefore exactly ``distance_fraction`` times
    the distance; a heading error turns later displacements as real odometry does.

    Parameters
    ----------
    drift : OdomDrift
    start_pose : tuple of float
        True (and initial odometry) pose (x [m], y [m], yaw [rad]).

    Attributes
    ----------
    pose : tuple of float
        Odometry pose (x [m], y [m], yaw [rad]) in ``odom``.
    """

    def __init__(self, drift, start_pose):
        self.drift = drift
        self.pose = tuple(start_pose)
        self._true = tuple(start_pose)
        gain = drift.distance_fraction
        self._error = (gain * math.cos(drift.direction), gain * math.sin(drift.direction))

    def advance(self, true_pose, dt):
        """Account for the motion from the previous true pose to ``true_pose`` over ``dt`` [s]."""
        x, y, yaw = self._true
        cos_yaw, sin_yaw = math.cos(yaw), math.sin(yaw)
        dx_world, dy_world = true_pose[0] - x, true_pose[1] - y
        forward = cos_yaw * dx_world + sin_yaw * dy_world
        left = -sin_yaw * dx_world + cos_yaw * dy_world
        cos_e, sin_e = self._error
        forward, left = (forward + cos_e * forward - sin_e * left,
                         left + sin_e * forward + cos_e * left)
        turn = wrap_angle(true_pose[2] - yaw) + self.drift.yaw_rate * dt
        odom_x, odom_y, odom_yaw = self.pose
        cos_o, sin_o = math.cos(odom_yaw), math.sin(odom_yaw)
        self.pose = (odom_x + cos_o * forward - sin_o * left,
                     odom_y + sin_o * forward + cos_o * left,
                     wrap_angle(odom_yaw + turn))
        self._true = tuple(true_pose)

    def twist(self, true_velocity):
        """Return the reported twist: v scaled like the distance along travel, w + yaw drift.

        Parameters
        ----------
        true_velocity : tuple of float
            (v [m/s], w [rad/s]).

        Returns
        -------
        tuple of float
            (v, w) as the drifting odometry reports them (the sideways creep has no v).
        """
        return (true_velocity[0] * (1.0 + self._error[0]),
                true_velocity[1] + self.drift.yaw_rate)

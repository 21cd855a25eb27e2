"""The stepping core: robot kinematics, obstacle motion, LiDAR, collisions and episode state.

One ``step(v, w)`` advances one sensor period (the lockstep step), in substeps of at most
``max_substep`` seconds: the twist follows the command under the acceleration limits once per
substep, the pose is integrated exactly, and collision and goal are checked after every substep,
so a fast robot cannot tunnel through a thin obstacle between scans and the event times are
resolved to a substep. The first contact is recorded as a :class:`Contact` at the substep it is
detected (the step-time samples can miss its depth: a moving obstacle may have left by the end of
the step). Randomness (scan noise, odometry noise, dropped scans) comes from generators seeded by
``seed``: the same world, seed and command sequence give bit-identical results.

The world's faults (:mod:`dlgp_cbf_ros.sim.faults`) act between the robot and the outside: the
command is delayed and lagged on its way to the plant (kinematic or physics), the odometry drifts
and is noisy, scans pass through :attr:`Simulator.scan_channel`. The ground truth (``pose``,
``velocity``, collisions, clearance, contact) is the plant's own state and never sees a fault.
"""

import math
from dataclasses import dataclass

import numpy as np

from dlgp_cbf_ros.sim.bullet import BulletScene, PhysicsPlant
from dlgp_cbf_ros.sim.faults import DelayLine, DriftingOdometry, ScanChannel
from dlgp_cbf_ros.sim.lidar import cast_rays, LidarModel, make_scan, PrefetchedNormals
from dlgp_cbf_ros.sim.robot import KinematicPlant, Limits, MODELS, wrap_angle

EPISODE_STATES = ('running', 'goal_reached', 'collision', 'time_limit')
# Slack [m] of the contact pre-test against rounding: far above the 1e-15 m of the arithmetic.
CONTACT_TEST_SLACK = 1e-6


@dataclass(frozen=True)
class Episode:
    """Episode outcome: ``state`` (in EPISODE_STATES), ``time`` of the event [s], ``reason``."""

    state: str
    time: float
    reason: str

    @property
    def running(self):
        """True until the goal is reached, a collision happens or time runs out."""
        return self.state == 'running'


@dataclass(frozen=True)
class Contact:
    """First contact of the footprint with an obstacle, at the substep it was detected.

    Vectors are in ``odom``.

    Attributes
    ----------
    time : float
        Substep time [s] (the collision episode's time).
    clearance : float
        Footprint-to-surface distance then [m], <= 0 (minus the overlap depth).
    center_distance : float
        Robot centre to the contacted surface then [m].
    obstacle : str
        Name of the contacted obstacle (the deepest overlap if several touch at once).
    obstacle_velocity : tuple of float
        Its velocity (vx, vy) [m/s]; exactly zero for a static obstacle.
    point : tuple of float
        Contact point (x, y) [m]: the point of its outline nearest to the robot centre.
    robot_position : tuple of float
        Robot centre (x, y) [m].
    robot_velocity : tuple of float
        Velocity of the robot centre (vx, vy) [m/s] in the contact substep (v along the heading).
    approach_speed : float
        ``robot_velocity`` projected on the unit vector from the centre to ``point`` [m/s]:
        positive when the robot moves toward the contact point (the obstacle's motion excluded).
    """

    time: float
    clearance: float
    center_distance: float
    obstacle: str
    obstacle_velocity: tuple
    point: tuple
    robot_position: tuple
    robot_velocity: tuple
    approach_speed: float


class Simulator:
    """TurtleBot3 in a world of moving primitive obstacles, with a simulated LiDAR.

    Parameters
    ----------
    world : dlgp_cbf_ros.sim.world.World
        Its ``faults`` choose the plant (kinematic unicycle or pybullet physics) and the faults.
    seed : int
        Seeds the scan-noise, odometry-noise and scan-drop generators (independent streams).
    gui : bool
        Show the pybullet GUI; the default is the headless DIRECT client.
    max_substep : float
        Longest integration substep [s].

    Attributes
    ----------
    time : float
        Simulation time [s] (always a whole number of step periods).
    pose : tuple of float
        True (x [m], y [m], yaw [rad]) of ``base_footprint`` in ``odom``; setting it moves the
        robot (benchmarks pose it along a path).
    velocity : tuple of float
        True (v [m/s], w [rad/s]).
    collided : bool
        The footprint has touched an obstacle.
    contact : Contact or None
        The first contact (None before it).
    episode : Episode
    steps : int
        Steps taken.
    scan_channel : dlgp_cbf_ros.sim.faults.ScanChannel
        Drops and delays scans on their way to the subscribers (the node publishes what its
        ``transmit`` returns).
    """

    def __init__(self, world, seed=0, gui=False, max_substep=0.01):
        if not max_substep > 0.0:
            raise ValueError(f'max_substep must be > 0, got {max_substep}')
        self.world = world
        faults = world.faults
        self.robot = MODELS[world.robot.model]
        self.limits = Limits.from_preset(world.robot.preset)
        self.lidar = LidarModel.from_spec(world.sensor)
        self.period = world.step_period
        self.substeps = max(int(math.ceil(self.period / max_substep - 1e-9)), 1)
        scan_seed, odom_seed, drop_seed = np.random.SeedSequence(int(seed)).spawn(3)
        self._scan_rng = np.random.default_rng(scan_seed)
        if self.lidar.noise_std > 0:
            # The same stream, drawn a scan ahead on a worker thread (PrefetchedNormals).
            self._scan_rng = PrefetchedNormals(self._scan_rng, self.lidar.noise_std,
                                               (len(self.lidar.elevations), self.lidar.columns))
        self._odom_rng = np.random.default_rng(odom_seed)
        self.scan_channel = ScanChannel(faults.scan_drop_probability, faults.scan_latency,
                                        np.random.default_rng(drop_seed))
        self._commands = DelayLine(faults.command_delay, (0.0, 0.0))
        noise = faults.odom_noise
        self._fault_noise_stds = np.array([noise.position, noise.yaw, noise.velocity])
        self.steps = 0
        # (time [s], robot position (x, y) [m], exact clearance [m]) of the last exact check.
        self._last_clearance = None
        self._snapshot = None       # (time [s], ObstacleSnapshot) of the last one built
        self._surface_distances = None  # ((time [s], x, y), distances (M,) [m]) last computed
        self.collided = False
        self.contact = None
        self.episode = Episode('running', 0.0, '')
        physics = faults.plant == 'physics'
        self.scene = BulletScene(world, gui=gui, dynamic_robot=physics)
        if physics:
            self._plant = PhysicsPlant(self.scene, self.robot, self.limits,
                                       self.period / self.substeps, faults.motor_time_constant,
                                       faults.wheel_torque_limit)
        else:
            self._plant = KinematicPlant(world.robot.start, self.limits,
                                         faults.motor_time_constant)
        self._drift = (DriftingOdometry(faults.odom_drift, self.pose)
                       if faults.odom_drift.active else None)
        self.scene.update(0.0, self.pose)
        self._check_events(0.0)

    @property
    def time(self):
        """Simulation time [s]."""
        return self.steps * self.period

    @property
    def pose(self):
        """True (x [m], y [m], yaw [rad]) of ``base_footprint`` in ``odom``."""
        return self._plant.pose

    @pose.setter
    def pose(self, pose):
        self._plant.pose = tuple(float(c) for c in pose)

    @property
    def velocity(self):
        """True (v [m/s], w [rad/s])."""
        return self._plant.velocity

    def step(self, v, w):
        """Apply the command (v [m/s], w [rad/s]) received now for one step period.

        With ``command_latency`` / ``actuation_delay`` faults the command acts that much later
        (from the first substep starting at or after it); until then the previous one does.

        Raises
        ------
        ValueError
            If the command is not finite (the caller decides what to send instead).
        RuntimeError
            If the episode has already ended.
        """
        if not (math.isfinite(v) and math.isfinite(w)):
            raise ValueError(f'non-finite command v={v}, w={w}')
        if not self.episode.running:
            raise RuntimeError(f'episode ended ({self.episode.state}); no further steps')
        dt = self.period / self.substeps
        self._commands.push(self.time, (v, w))
        for substep in range(1, self.substeps + 1):
            start = (self.steps + (substep - 1) / self.substeps) * self.period
            self._plant.advance(self._commands.value_at(start), dt)
            if self._drift is not None:
                self._drift.advance(self.pose, dt)
            if not self._check_events((self.steps + substep / self.substeps) * self.period):
                # The robot stops where the event happened; time still completes the step.
                if self.collided:
                    self._plant.stop()
                break
        self.steps += 1
        if self.episode.running and self.time >= self.world.time_limit - 1e-9:
            self.episode = Episode('time_limit', self.time,
                                   f'time limit {self.world.time_limit} s reached')
        self.scene.update(self.time, self.pose)
        return self.episode

    def _check_events(self, t):
        """Update collision / goal state at time ``t``; return whether the episode still runs."""
        if self._may_touch(t):
            clearance = self._clearance_at(t)
            self._last_clearance = (t, self.pose[:2], clearance)
        else:
            clearance = math.inf
        if clearance <= 0.0:
            self.collided = True
            self.contact = self._contact_at(t, clearance)
            self.episode = Episode('collision', t, f'footprint touched an obstacle at t={t:.3f} s '
                                   f'(clearance {clearance:.3f} m)')
        elif math.dist(self.pose[:2], self.world.goal) <= self.world.goal_tolerance:
            self.episode = Episode('goal_reached', t, f'within {self.world.goal_tolerance} m of '
                                   f'the goal at t={t:.3f} s')
        return self.episode.running

    def _may_touch(self, t):
        """Whether the footprint can touch an obstacle at ``t``, from the last exact clearance.

        Distance to a fixed shape is 1-Lipschitz in the robot position, and an obstacle's
        surface moves at most at its speed: the clearance at ``t`` is at least the last one minus
        the robot's displacement since and the fastest obstacle's travel. Only when that bound
        is not positive is the exact clearance needed, so contacts are found at the same
        substep as with an exact check at every one.
        """
        if self._last_clearance is None:
            return True
        t0, position0, clearance0 = self._last_clearance
        bound = (clearance0 - math.dist(self.pose[:2], position0)
                 - self.world.peak_obstacle_speed * (t - t0))
        return bound <= CONTACT_TEST_SLACK

    def _snapshot_at(self, t):
        """Return the obstacle geometry at ``t``, built once per time (steps ask repeatedly)."""
        if self._snapshot is None or self._snapshot[0] != t:
            self._snapshot = (t, self.world.snapshot(t))
        return self._snapshot[1]

    def _contact_at(self, t, clearance):
        """Describe the contact detected at ``t`` (before the robot is stopped)."""
        index, center_distance, point = self._nearest_surface_at(t)
        robot_velocity = self._centre_velocity()
        return Contact(
            time=t, clearance=float(clearance), center_distance=center_distance,
            obstacle=self.world.obstacles[index].name,
            obstacle_velocity=tuple(float(c) for c in self.world.obstacles[index].velocity_at(t)),
            point=point, robot_position=tuple(self.pose[:2]), robot_velocity=robot_velocity,
            approach_speed=_speed_toward(self.pose[:2], robot_velocity, point))

    def _centre_velocity(self):
        """Velocity of the robot centre in ``odom`` (vx, vy) [m/s]."""
        v, yaw = self.velocity[0], self.pose[2]
        return (v * math.cos(yaw), v * math.sin(yaw))

    def _surface_distances_at(self, t):
        """Signed distances from the robot centre to each obstacle surface at ``t``, (M,) [m].

        Kept for the last (time, position): a step's state asks for them three times.
        """
        key = (t, self.pose[0], self.pose[1])
        if self._surface_distances is None or self._surface_distances[0] != key:
            distances = self._snapshot_at(t).surface_distances(np.array(self.pose[:2]))
            self._surface_distances = (key, distances)
        return self._surface_distances[1]

    def _nearest_surface_at(self, t):
        """Return (index, centre distance [m], closest outline point (x, y)) of the nearest one."""
        distances = self._surface_distances_at(t)
        index = int(np.argmin(distances))
        point = self._snapshot_at(t).closest_surface_point(np.array(self.pose[:2]), index)
        return index, float(distances[index]), (float(point[0]), float(point[1]))

    def speed_toward_nearest_obstacle(self):
        """Speed of the robot centre toward the nearest obstacle surface now [m/s].

        The centre's actual velocity (v along the heading) projected on the unit vector from the
        centre to the closest outline point of the obstacle nearest to it: positive when
        approaching, negative when moving away; the obstacle's own motion is not included.
        NaN without obstacles.
        """
        if not self.world.obstacles:
            return math.nan
        _, _, point = self._nearest_surface_at(self.time)
        return _speed_toward(self.pose[:2], self._centre_velocity(), point)

    def _center_distance_at(self, t):
        if not self.world.obstacles:
            return math.inf
        return float(self._surface_distances_at(t).min())

    def _clearance_at(self, t):
        return self._center_distance_at(t) - self.robot.footprint_radius

    def min_center_distance(self):
        """Distance from the robot centre to the nearest obstacle surface now [m] (inf if none)."""
        return self._center_distance_at(self.time)

    def min_clearance(self):
        """Distance from the footprint circle to the nearest obstacle surface now [m].

        Negative when overlapping; inf without obstacles.
        """
        return self._clearance_at(self.time)

    def sensor_origin(self):
        """Position of ``base_scan`` in ``odom``, shape (3,) [m] (x = y = 0 in base_footprint)."""
        return np.array([self.pose[0], self.pose[1], self.lidar.mount_height])

    def cast(self, caster='analytic'):
        """Exact ray distances now, shape (R, C) [m], +inf for no hit.

        Parameters
        ----------
        caster : str
            ``analytic`` (production, vectorised geometry) or ``pybullet`` (reference).
        """
        if caster == 'analytic':
            return cast_rays(self.lidar, self.sensor_origin(), self.pose[2],
                             self._snapshot_at(self.time))
        if caster == 'pybullet':
            distances = self.scene.cast(self.sensor_origin(), self.lidar.directions(self.pose[2]),
                                        self.lidar.range_max)
            distances[distances > self.lidar.range_max] = np.inf
            return distances
        raise ValueError(f'caster must be analytic or pybullet, got {caster!r}')

    def scan(self, with_points=False, caster='analytic'):
        """Capture one scan now (noise drawn from the seeded scan stream).

        Returns
        -------
        dlgp_cbf_ros.sim.lidar.Scan
            LaserScan-equivalent ranges (REP-117) stamped with the current time; with
            ``with_points`` also the 3-D returns in ``base_scan``.
        """
        return make_scan(self.lidar, self.cast(caster), self._scan_rng, self.time, with_points)

    def odometry_noise(self, position_std=0.0, yaw_std=0.0, velocity_std=0.0):
        """Return the standard deviations of the odometry noise: the caller's and the world's.

        Parameters
        ----------
        position_std, yaw_std, velocity_std : float
            The caller's noise [m], [rad], [m/s and rad/s], >= 0.

        Returns
        -------
        numpy.ndarray, shape (3,)
            (position [m], yaw [rad], velocity [m/s and rad/s]): independent noises, so the
            variances of the caller's and of ``faults.odom_noise`` add.
        """
        stds = np.array([position_std, yaw_std, velocity_std], dtype=float)
        if np.any(stds < 0.0) or not np.all(np.isfinite(stds)):
            raise ValueError(f'noise standard deviations must be finite and >= 0, got {stds}')
        return np.hypot(stds, self._fault_noise_stds)

    def odometry(self, position_std=0.0, yaw_std=0.0, velocity_std=0.0):
        """Pose and body twist as wheel odometry would report them, with white Gaussian noise.

        The world's ``odom_drift`` (dead-reckoning error) and ``odom_noise`` apply; without
        faults and with zero standard deviations this is the ground truth.

        Parameters
        ----------
        position_std, yaw_std, velocity_std : float
            Noise standard deviations [m], [rad], [m/s and rad/s] on top of the world's
            (:meth:`odometry_noise`).

        Returns
        -------
        pose : tuple of float
            (x, y, yaw) in ``odom``.
        velocity : tuple of float
            (v, w) in ``base_footprint``.
        """
        position, yaw_noise, velocity = self.odometry_noise(position_std, yaw_std, velocity_std)
        stds = np.array([position, position, yaw_noise, velocity, velocity])
        noise = self._odom_rng.normal(0.0, 1.0, 5) * stds
        if self._drift is None:
            (x, y, yaw), (v, w) = self.pose, self.velocity
        else:
            (x, y, yaw), (v, w) = self._drift.pose, self._drift.twist(self.velocity)
        return ((x + noise[0], y + noise[1], wrap_angle(yaw + noise[2])),
                (v + noise[3], w + noise[4]))

    def close(self):
        """Release the pybullet client and the scan noise's worker thread."""
        if isinstance(self._scan_rng, PrefetchedNormals):
            self._scan_rng.close()
        self.scene.close()


def _speed_toward(position, velocity, target):
    """Component of ``velocity`` (2,) [m/s] along the unit vector from ``position`` to ``target``.

    Zero when the two points coincide (no direction is defined).
    """
    offset = np.subtract(target, position)
    length = math.hypot(offset[0], offset[1])
    if length == 0.0:
        return 0.0
    return float(np.dot(velocity, offset) / length)

"""World files: schema, validation and the analytic motion and geometry of obstacles.

A world is a YAML mapping (schema: docs/simulator.md). Loading validates every field and rejects
unknown keys, raising ``ValueError`` that names the source file and the field. Obstacle motion is
analytic (static, constant velocity, or a waypoint polyline at constant speed), so poses,
velocities and ground-truth distances are available at any time without running the simulator.
The optional ``faults`` section (:class:`dlgp_cbf_ros.sim.faults.Faults`) injects faults;
:func:`parse_fault_assignments` and :func:`merge_faults` add faults given as ``key=value`` to a
world mapping (for a launcher's command line).
"""

import copy
import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import yaml

from dlgp_cbf_ros.sim.faults import Faults, OdomDrift, OdomNoise, PLANTS
from dlgp_cbf_ros.sim.robot import MODELS, PRESETS
from dlgp_cbf_ros.validation import finite_array

SENSOR_DEFAULTS = {
    # VLP-16 at 10 Hz: 0.2 deg azimuth steps, driver range 0.9-100 m, Gazebo's 0.008 m noise.
    'vlp16': {'horizontal_resolution_deg': 0.2, 'rate_hz': 10.0, 'noise_std': 0.008,
              'range_min': 0.9, 'range_max': 100.0},
    # TurtleBot3 LDS-01: 360 beams, 0.12-3.5 m, 5 Hz; 0.01 m noise as in its Gazebo model.
    'lds01': {'horizontal_resolution_deg': 1.0, 'rate_hz': 5.0, 'noise_std': 0.01,
              'range_min': 0.12, 'range_max': 3.5},
}
# Upper bounds of the fault magnitudes: latencies, delays and time constants [s]; odometry noise
# standard deviations [m, rad, m/s]; heading drift [rad/s]; wheel torque [N m].
MAX_FAULT_TIME = 10.0
MAX_ODOM_NOISE = 1.0
MAX_YAW_DRIFT_RATE = 1.0
MAX_WHEEL_TORQUE = 100.0
# Flattening band in base_footprint z [m]: above the floor (with margin for range noise at
# grazing rings) and below a door frame.
DEFAULT_MIN_HEIGHT = 0.05
DEFAULT_MAX_HEIGHT = 2.0
DEFAULT_OBSTACLE_HEIGHT = 1.0
# What a scan bin with a return nearer than range_min reads (SensorSpec.too_close).
TOO_CLOSE_READINGS = ('report', 'drop')


@dataclass(frozen=True)
class RobotSpec:
    """Robot section: model name, preset name and start pose (x [m], y [m], yaw [rad])."""

    model: str
    preset: str
    start: tuple


@dataclass(frozen=True)
class SensorSpec:
    """Sensor section: LiDAR type and its sampling, noise, range and mounting.

    ``mount_height`` is the ``base_scan`` height above ``base_footprint`` [m]; ``min_height`` and
    ``max_height`` bound the points kept when flattening to a LaserScan (base_footprint z [m]).
    ``too_close`` is what a bin with a return nearer than ``range_min`` reads: ``report``
    (REP-117: -inf) or ``drop`` (the return is dropped, as a real VLP-16 driver does: the bin
    holds the nearest valid return of its other rings, or +inf).
    """

    type: str
    horizontal_resolution_deg: float
    rate_hz: float
    noise_std: float
    range_min: float
    range_max: float
    mount_height: float
    min_height: float
    max_height: float
    too_close: str


@dataclass(frozen=True)
class Obstacle:
    """One obstacle: a vertical prism standing on the floor.

    Attributes
    ----------
    name : str
    shape : str
        ``cylinder`` or ``box``.
    radius : float
        Cylinder radius [m] (0 for boxes).
    size : tuple of float
        Box (length along its x, width along its y, height) [m]; for cylinders (2r, 2r, height).
    height : float
        Height [m].
    yaw : float
        Heading of the box x axis [rad] (kept constant while moving).
    position : numpy.ndarray, shape (2,)
        Position at t = 0 [m] (first waypoint for waypoint motion).
    velocity : numpy.ndarray, shape (2,)
        Constant velocity [m/s] (zero unless the motion is constant velocity).
    waypoints : numpy.ndarray, shape (K, 2)
        Polyline vertices [m] (empty unless the motion is ``waypoints``).
    speed : float
        Speed along the waypoints [m/s].
    loop : bool
        Waypoints form a closed loop (back to the first one) instead of ending at the last one.
    """

    name: str
    shape: str
    radius: float
    size: tuple
    height: float
    yaw: float
    position: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(2))
    waypoints: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    speed: float = 0.0
    loop: bool = False

    @cached_property
    def motion(self):
        """``static``, ``velocity`` or ``waypoints``."""
        if len(self.waypoints):
            return 'waypoints'
        return 'velocity' if np.any(self.velocity != 0.0) else 'static'

    @property
    def is_dynamic(self):
        """True if the obstacle ever moves."""
        return self.motion != 'static'

    @property
    def bounding_radius(self):
        """Radius of the vertical cylinder around the centre enclosing the shape [m]."""
        if self.shape == 'cylinder':
            return self.radius
        return 0.5 * math.hypot(self.size[0], self.size[1])

    def position_at(self, t):
        """Centre position at time ``t`` [s], shape (2,) [m]."""
        if self.motion == 'velocity':
            return self.position + self.velocity * t
        if self.motion == 'static':
            return self.position.copy()
        point, _ = self._along_path(t)
        return point

    @property
    def peak_speed(self):
        """Largest speed the centre ever has [m/s] (0 for a static obstacle)."""
        if self.motion == 'waypoints':
            return float(self.speed)
        return float(math.hypot(*self.velocity))

    def velocity_at(self, t):
        """Centre velocity at time ``t`` [s], shape (2,) [m/s]."""
        if self.motion == 'waypoints':
            return self._along_path(t)[1]
        return self.velocity.copy()

    @cached_property
    def _path(self):
        """Waypoint polyline as (vertices, segments, lengths, cumulative ends, total length)."""
        vertices = np.vstack([self.waypoints, self.waypoints[:1]]) if self.loop else self.waypoints
        segments = np.diff(vertices, axis=0)
        lengths = np.hypot(segments[:, 0], segments[:, 1])
        return vertices, segments, lengths, np.cumsum(lengths), float(lengths.sum())

    def _along_path(self, t):
        """Return (position, velocity) after travelling ``speed * t`` along the waypoints."""
        vertices, segments, lengths, ends, total = self._path
        travelled = self.speed * max(t, 0.0)
        if self.loop:
            travelled = math.fmod(travelled, total)
        elif travelled >= total:
            return vertices[-1].copy(), np.zeros(2)
        index = min(int(np.searchsorted(ends, travelled, side='right')), len(lengths) - 1)
        into = travelled - (ends[index] - lengths[index])
        direction = segments[index] / lengths[index]
        return vertices[index] + direction * into, direction * self.speed


@dataclass(frozen=True)
class ObstacleSnapshot:
    """Obstacle geometry at one instant, as arrays (what casters and distance queries use).

    Attributes
    ----------
    is_box : numpy.ndarray of bool, shape (M,)
    centers : numpy.ndarray, shape (M, 2)
        Centre positions [m].
    yaws : numpy.ndarray, shape (M,)
        Box headings [rad].
    half_extents : numpy.ndarray, shape (M, 2)
        Box half length / half width [m]; for cylinders (radius, radius).
    heights : numpy.ndarray, shape (M,)
        Heights above the floor [m].
    """

    is_box: np.ndarray
    centers: np.ndarray
    yaws: np.ndarray
    half_extents: np.ndarray
    heights: np.ndarray

    @property
    def bounding_radii(self):
        """Radius of each shape's enclosing vertical cylinder, shape (M,) [m]."""
        return np.where(self.is_box, np.hypot(self.half_extents[:, 0], self.half_extents[:, 1]),
                        self.half_extents[:, 0])

    def grown(self, margin):
        """Return the snapshot with sides and tops moved outward by ``margin`` [m]."""
        return ObstacleSnapshot(self.is_box, self.centers, self.yaws, self.half_extents + margin,
                                self.heights + margin)

    def surface_distances(self, point_xy):
        """Signed 2-D distance from a point to each obstacle surface, shape (M,) [m].

        Negative inside an obstacle. Obstacles are prisms standing on the floor, so the 2-D
        distance is the distance to the robot's footprint centre line.
        """
        point = finite_array(point_xy, (2,), 'point_xy')
        return self._distances(point[None, :])[0]

    def surface_distances_many(self, points_xy):
        """Signed 2-D distance from each of N points to each obstacle surface, shape (N, M) [m].

        ``points_xy`` has shape (N, 2) [m]; row ``n`` is :meth:`surface_distances` of point ``n``.
        """
        points = np.asarray(points_xy, dtype=float)
        if points.ndim != 2:
            raise ValueError(f'points_xy must have shape (N, 2), got {points.shape}')
        return self._distances(finite_array(points, (len(points), 2), 'points_xy'))

    def _distances(self, points):
        offset_x = points[:, :1] - self.centers[:, 0]
        offset_y = points[:, 1:] - self.centers[:, 1]
        cos_yaw, sin_yaw = np.cos(self.yaws), np.sin(self.yaws)
        excess_x = np.abs(cos_yaw * offset_x + sin_yaw * offset_y) - self.half_extents[:, 0]
        excess_y = np.abs(cos_yaw * offset_y - sin_yaw * offset_x) - self.half_extents[:, 1]
        box = (np.hypot(np.maximum(excess_x, 0.0), np.maximum(excess_y, 0.0))
               + np.minimum(np.maximum(excess_x, excess_y), 0.0))
        cylinder = np.hypot(offset_x, offset_y) - self.half_extents[:, 0]
        return np.where(self.is_box, box, cylinder)

    def closest_surface_points(self, point_xy):
        """Point of each obstacle outline nearest to a point, shape (M, 2) [m].

        Its distance to ``point_xy`` is ``abs`` of :meth:`surface_distances`. From inside a box
        it is on the nearest side; at a cylinder's centre (every outline point is nearest) it is
        the one on the +x side.
        """
        point = finite_array(point_xy, (2,), 'point_xy')
        return self._closest_points(point, slice(None))

    def closest_surface_point(self, point_xy, index):
        """Point of obstacle ``index``'s outline nearest to a point, shape (2,) [m].

        Row ``index`` of :meth:`closest_surface_points`, computed for that obstacle alone.
        """
        point = finite_array(point_xy, (2,), 'point_xy')
        return self._closest_points(point, slice(index, index + 1))[0]

    def _closest_points(self, point, obstacles):
        centers, half_extents = self.centers[obstacles], self.half_extents[obstacles]
        offsets = point - centers
        cos_yaw, sin_yaw = np.cos(self.yaws[obstacles]), np.sin(self.yaws[obstacles])
        local = np.stack([cos_yaw * offsets[:, 0] + sin_yaw * offsets[:, 1],
                          -sin_yaw * offsets[:, 0] + cos_yaw * offsets[:, 1]], axis=1)
        on_box = np.clip(local, -half_extents, half_extents)
        inside = np.all(np.abs(local) < half_extents, axis=1)
        # From inside, move the coordinate whose side is nearest out onto that side.
        side = np.argmin(half_extents - np.abs(local), axis=1)
        rows = np.flatnonzero(inside)
        sign = np.where(local[rows, side[rows]] < 0.0, -1.0, 1.0)
        on_box[rows, side[rows]] = sign * half_extents[rows, side[rows]]
        box = centers + np.stack([cos_yaw * on_box[:, 0] - sin_yaw * on_box[:, 1],
                                  sin_yaw * on_box[:, 0] + cos_yaw * on_box[:, 1]], axis=1)
        length = np.hypot(offsets[:, 0], offsets[:, 1])
        direction = offsets / np.where(length > 0.0, length, 1.0)[:, None]
        direction[length == 0.0] = (1.0, 0.0)
        cylinder = centers + half_extents[:, :1] * direction
        return np.where(self.is_box[obstacles][:, None], box, cylinder)


@dataclass(frozen=True)
class World:
    """A validated world file.

    Attributes
    ----------
    name : str
    source : str
        File it was loaded from (or ``'<dict>'``).
    robot : RobotSpec
    goal : numpy.ndarray, shape (2,)
        Goal position in ``odom`` [m].
    goal_tolerance : float
        The goal is reached when the robot centre is this close to it [m].
    sensor : SensorSpec
    time_limit : float
        Episode time limit [s].
    obstacles : tuple of Obstacle
    faults : dlgp_cbf_ros.sim.faults.Faults
        Injected faults (default: none).
    """

    name: str
    source: str
    robot: RobotSpec
    goal: np.ndarray
    goal_tolerance: float
    sensor: SensorSpec
    time_limit: float
    obstacles: tuple
    faults: Faults = field(default_factory=Faults)

    @property
    def step_period(self):
        """Scan period = simulation step period [s]."""
        return 1.0 / self.sensor.rate_hz

    @cached_property
    def _fixed_geometry(self):
        # Shape arrays never change; the simulator asks for a snapshot at every substep.
        count = len(self.obstacles)
        return dict(
            is_box=np.array([o.shape == 'box' for o in self.obstacles], dtype=bool),
            yaws=np.array([o.yaw for o in self.obstacles], dtype=float),
            half_extents=np.array([(0.5 * o.size[0], 0.5 * o.size[1]) for o in self.obstacles],
                                  dtype=float).reshape(count, 2),
            heights=np.array([o.height for o in self.obstacles], dtype=float))

    @cached_property
    def peak_obstacle_speed(self):
        """Largest speed any obstacle ever has [m/s] (0 without moving obstacles)."""
        return max((obstacle.peak_speed for obstacle in self.obstacles), default=0.0)

    @cached_property
    def _motion_table(self):
        # Static and constant-velocity obstacles are posed as arrays (the same floating-point
        # operations as Obstacle.position_at, row by row); only waypoint followers need a loop.
        motions = [obstacle.motion for obstacle in self.obstacles]
        return dict(
            poses=np.array([(*obstacle.position, obstacle.yaw) for obstacle in self.obstacles],
                           dtype=float).reshape(-1, 3),
            constant=np.flatnonzero([motion == 'velocity' for motion in motions]),
            velocities=np.array([o.velocity for o in self.obstacles if o.motion == 'velocity'],
                                dtype=float).reshape(-1, 2),
            waypoints=[row for row, motion in enumerate(motions) if motion == 'waypoints'])

    def snapshot(self, t):
        """Return the obstacle geometry at time ``t`` [s] as an :class:`ObstacleSnapshot`."""
        return ObstacleSnapshot(centers=self.obstacle_poses(t)[:, :2], **self._fixed_geometry)

    def obstacle_poses(self, t):
        """Obstacle poses at time ``t`` [s]: shape (M, 3), columns x [m], y [m], yaw [rad]."""
        table = self._motion_table
        poses = table['poses'].copy()
        constant = table['constant']
        poses[constant, :2] += table['velocities'] * t
        for row in table['waypoints']:
            poses[row, :2] = self.obstacles[row].position_at(t)
        return poses

    def obstacle_velocities(self, t):
        """Obstacle velocities at time ``t`` [s]: shape (M, 2) [m/s]."""
        return np.array([o.velocity_at(t) for o in self.obstacles], dtype=float).reshape(-1, 2)

    def surface_distances(self, point_xy, t):
        """Signed distance from ``point_xy`` (2,) [m] to each obstacle surface at ``t``: (M,)."""
        return self.snapshot(t).surface_distances(point_xy)


def load_world(path):
    """Load and validate a world YAML file.

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    World

    Raises
    ------
    ValueError
        If the file is missing, not YAML, or any field is invalid (message names file and field).
    """
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as error:
        raise ValueError(f'{path}: cannot read world file ({error})') from error
    except yaml.YAMLError as error:
        raise ValueError(f'{path}: not valid YAML ({error})') from error
    return world_from_dict(data, source=str(path))


def world_from_dict(data, source='<dict>'):
    """Validate a world given as a mapping (same rules as :func:`load_world`).

    Raises
    ------
    ValueError
        Naming ``source`` and the offending field.
    """
    check = _Checker(source)
    data = check.mapping(data, 'world', required=('name', 'robot', 'goal'),
                         optional=('goal_tolerance', 'sensor', 'time_limit', 'obstacles',
                                   'faults'))
    robot_data = check.mapping(data['robot'], 'robot', required=('model', 'preset', 'start'))
    model = check.choice(robot_data['model'], 'robot.model', tuple(MODELS))
    robot = RobotSpec(model=model,
                      preset=check.choice(robot_data['preset'], 'robot.preset', tuple(PRESETS)),
                      start=tuple(check.vector(robot_data['start'], 'robot.start', 3)))
    sensor = _sensor(check, data.get('sensor', {'type': 'vlp16'}), MODELS[model])
    obstacles = tuple(_obstacle(check, item, f'obstacles[{index}]', index)
                      for index, item in enumerate(check.sequence(data.get('obstacles', []),
                                                                  'obstacles')))
    return World(name=check.text(data['name'], 'name'), source=source, robot=robot,
                 goal=np.array(check.vector(data['goal'], 'goal', 2)),
                 goal_tolerance=check.number(data.get('goal_tolerance', 0.2), 'goal_tolerance',
                                             low=0.0, strict=True),
                 sensor=sensor,
                 time_limit=check.number(data.get('time_limit', 60.0), 'time_limit', low=0.0,
                                         strict=True),
                 obstacles=obstacles,
                 faults=_faults(check, data.get('faults', {})))


def parse_fault_assignments(assignments):
    """Turn ``key=value`` strings (a launcher's ``--faults``) into a faults mapping.

    Parameters
    ----------
    assignments : iterable of str
        ``scan_latency=0.2``, ``plant=physics``, ``odom_drift.distance_fraction=0.02`` (a dot
        names a field of a nested section); values are read as YAML scalars.

    Returns
    -------
    dict
        Nested like the ``faults:`` section; validated only once merged into a world
        (:func:`merge_faults`, then :func:`world_from_dict`).

    Raises
    ------
    ValueError
        If an assignment has no ``=``, an empty key or value, or more than one dot.
    """
    faults = {}
    for assignment in assignments:
        key, separator, text = assignment.partition('=')
        path = key.strip().split('.')
        if not separator or not text.strip() or len(path) > 2 or not all(path):
            raise ValueError(f'fault {assignment!r}: expected key=value or section.key=value')
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError as error:
            raise ValueError(f'fault {assignment!r}: value is not a YAML scalar') from error
        if len(path) == 1:
            faults[path[0]] = value
        else:
            section = faults.setdefault(path[0], {})
            if not isinstance(section, dict):
                raise ValueError(f'fault {assignment!r}: {path[0]} was given a value')
            section[path[1]] = value
    return faults


def merge_faults(data, faults):
    """Return a copy of the world mapping ``data`` with ``faults`` merged into its faults section.

    Parameters
    ----------
    data : dict
        A world mapping (as read from a world file; not modified).
    faults : dict
        Keys of the ``faults:`` section (e.g. from :func:`parse_fault_assignments`); a nested
        section (``odom_noise``, ``odom_drift``) given as a mapping updates that section key by
        key, anything else replaces the world's value.

    Returns
    -------
    dict
        The merged world mapping; :func:`world_from_dict` validates it (a mapping that is not a
        world, or a faults section that is not a mapping, is its to reject).
    """
    merged = copy.deepcopy(data)
    if not isinstance(merged, dict):
        return merged
    section = merged.setdefault('faults', {})
    if not isinstance(section, dict):
        return merged
    for key, value in copy.deepcopy(faults).items():
        if isinstance(value, dict) and isinstance(section.get(key), dict):
            section[key].update(value)
        else:
            section[key] = value
    return merged


def _sensor(check, data, model):
    keys = ('type', 'horizontal_resolution_deg', 'rate_hz', 'noise_std', 'range_min',
            'range_max', 'mount_height', 'min_height', 'max_height', 'too_close')
    data = check.mapping(data, 'sensor', required=('type',), optional=keys[1:])
    kind = check.choice(data['type'], 'sensor.type', tuple(SENSOR_DEFAULTS))
    values = dict(SENSOR_DEFAULTS[kind])
    values.update({
        'mount_height': model.vlp16_height if kind == 'vlp16' else model.lds01_height,
        'min_height': DEFAULT_MIN_HEIGHT, 'max_height': DEFAULT_MAX_HEIGHT,
        'too_close': 'report'})
    for key in keys[1:]:
        if key in data:
            values[key] = data[key]
    number = check.number
    spec = SensorSpec(
        type=kind,
        horizontal_resolution_deg=number(values['horizontal_resolution_deg'],
                                         'sensor.horizontal_resolution_deg', low=0.01, high=10.0),
        rate_hz=number(values['rate_hz'], 'sensor.rate_hz', low=0.5, high=100.0),
        noise_std=number(values['noise_std'], 'sensor.noise_std', low=0.0, high=1.0),
        range_min=number(values['range_min'], 'sensor.range_min', low=0.0),
        range_max=number(values['range_max'], 'sensor.range_max', low=0.0, strict=True),
        mount_height=number(values['mount_height'], 'sensor.mount_height', low=0.0, strict=True),
        min_height=number(values['min_height'], 'sensor.min_height'),
        max_height=number(values['max_height'], 'sensor.max_height'),
        too_close=check.choice(values['too_close'], 'sensor.too_close', TOO_CLOSE_READINGS))
    if spec.range_min >= spec.range_max:
        check.fail('sensor.range_min', f'must be below range_max ({spec.range_max})')
    if not spec.min_height < spec.mount_height < spec.max_height:
        check.fail('sensor.min_height', 'the height band [min_height, max_height] must contain '
                   f'mount_height ({spec.mount_height})')
    return spec


def _faults(check, data):
    data = check.mapping(data, 'faults', optional=(
        'plant', 'scan_drop_probability', 'scan_latency', 'command_latency', 'actuation_delay',
        'motor_time_constant', 'odom_noise', 'odom_drift', 'wheel_torque_limit'))
    plant = check.choice(data.get('plant', 'kinematic'), 'faults.plant', PLANTS)
    if 'wheel_torque_limit' in data and plant != 'physics':
        check.fail('faults.wheel_torque_limit', 'only meaningful with plant: physics')

    def duration(key):
        return check.number(data.get(key, 0.0), f'faults.{key}', low=0.0, high=MAX_FAULT_TIME)
    noise = check.mapping(data.get('odom_noise', {}), 'faults.odom_noise',
                          optional=('position', 'yaw', 'velocity'))
    drift = check.mapping(data.get('odom_drift', {}), 'faults.odom_drift',
                          optional=('distance_fraction', 'direction', 'yaw_rate'))
    defaults = Faults()
    return Faults(
        plant=plant,
        scan_drop_probability=check.number(data.get('scan_drop_probability', 0.0),
                                           'faults.scan_drop_probability', low=0.0, high=1.0),
        scan_latency=duration('scan_latency'),
        command_latency=duration('command_latency'),
        actuation_delay=duration('actuation_delay'),
        motor_time_constant=duration('motor_time_constant'),
        odom_noise=OdomNoise(**{
            key: check.number(noise.get(key, 0.0), f'faults.odom_noise.{key}', low=0.0,
                              high=MAX_ODOM_NOISE)
            for key in ('position', 'yaw', 'velocity')}),
        odom_drift=OdomDrift(
            distance_fraction=check.number(drift.get('distance_fraction', 0.0),
                                           'faults.odom_drift.distance_fraction', low=0.0,
                                           high=1.0),
            direction=check.number(drift.get('direction', 0.0), 'faults.odom_drift.direction',
                                   low=-math.pi, high=math.pi),
            yaw_rate=check.number(drift.get('yaw_rate', 0.0), 'faults.odom_drift.yaw_rate',
                                  low=-MAX_YAW_DRIFT_RATE, high=MAX_YAW_DRIFT_RATE)),
        wheel_torque_limit=check.number(data.get('wheel_torque_limit',
                                                 defaults.wheel_torque_limit),
                                        'faults.wheel_torque_limit', low=0.0,
                                        high=MAX_WHEEL_TORQUE, strict=True))


def _obstacle(check, data, where, index):
    data = check.mapping(data, where, required=('shape',),
                         optional=('name', 'radius', 'size', 'height', 'position', 'yaw',
                                   'velocity', 'waypoints', 'speed', 'loop'))
    shape = check.choice(data['shape'], f'{where}.shape', ('cylinder', 'box'))
    name = check.text(data.get('name', f'obstacle_{index}'), f'{where}.name')
    if shape == 'cylinder':
        if 'size' in data:
            check.fail(f'{where}.size', 'a cylinder takes radius and height, not size')
        radius = check.number(check.present(data, 'radius', where), f'{where}.radius', low=0.0,
                              strict=True)
        height = check.number(data.get('height', DEFAULT_OBSTACLE_HEIGHT), f'{where}.height',
                              low=0.0, strict=True)
        size = (2.0 * radius, 2.0 * radius, height)
    else:
        for key in ('radius', 'height'):
            if key in data:
                check.fail(f'{where}.{key}', 'a box takes size [x, y, z], not radius or height')
        size = tuple(check.vector(check.present(data, 'size', where), f'{where}.size', 3))
        if min(size) <= 0.0:
            check.fail(f'{where}.size', f'every side must be > 0 (got {list(size)})')
        radius, height = 0.0, size[2]
    yaw = check.number(data.get('yaw', 0.0), f'{where}.yaw')
    common = dict(name=name, shape=shape, radius=radius, size=size, height=height, yaw=yaw)
    if 'waypoints' in data:
        for key in ('position', 'velocity'):
            if key in data:
                check.fail(f'{where}.{key}', 'waypoint motion starts at the first waypoint; '
                           f'drop {key}')
        points = check.sequence(data['waypoints'], f'{where}.waypoints')
        waypoints = np.array([check.vector(p, f'{where}.waypoints[{i}]', 2)
                              for i, p in enumerate(points)]).reshape(-1, 2)
        if len(waypoints) < 2:
            check.fail(f'{where}.waypoints', 'needs at least two points')
        if np.any(np.hypot(*np.diff(waypoints, axis=0).T) == 0.0):
            check.fail(f'{where}.waypoints', 'consecutive waypoints must differ')
        loop = data.get('loop', False)
        if not isinstance(loop, bool):
            check.fail(f'{where}.loop', f'must be true or false (got {loop!r})')
        if loop and np.array_equal(waypoints[0], waypoints[-1]):
            check.fail(f'{where}.waypoints', 'a loop closes itself: do not repeat the first '
                       'waypoint at the end')
        speed = check.number(check.present(data, 'speed', where), f'{where}.speed', low=0.0,
                             strict=True)
        return Obstacle(position=waypoints[0].copy(), waypoints=waypoints, speed=speed,
                        loop=loop, **common)
    for key in ('speed', 'loop'):
        if key in data:
            check.fail(f'{where}.{key}', 'only meaningful with waypoints')
    position = np.array(check.vector(check.present(data, 'position', where),
                                     f'{where}.position', 2))
    velocity = np.array(check.vector(data.get('velocity', [0.0, 0.0]), f'{where}.velocity', 2))
    return Obstacle(position=position, velocity=velocity, **common)


class _Checker:
    """Field validators that raise ``ValueError('<source>: <field>: <problem>')``."""

    def __init__(self, source):
        self.source = source

    def fail(self, where, problem):
        raise ValueError(f'{self.source}: {where}: {problem}')

    def mapping(self, data, where, required=(), optional=()):
        if not isinstance(data, dict):
            self.fail(where, f'must be a mapping (got {type(data).__name__})')
        unknown = sorted(set(data) - set(required) - set(optional))
        if unknown:
            self.fail(f'{where}.{unknown[0]}' if where != 'world' else unknown[0],
                      f'unknown key (allowed: {", ".join(required + optional)})')
        for key in required:
            self.present(data, key, where)
        return data

    def present(self, data, key, where):
        if key not in data:
            self.fail(key if where == 'world' else f'{where}.{key}', 'required field missing')
        return data[key]

    def sequence(self, data, where):
        if not isinstance(data, (list, tuple)):
            self.fail(where, f'must be a list (got {type(data).__name__})')
        return data

    def text(self, data, where):
        if not isinstance(data, str) or not data:
            self.fail(where, f'must be a non-empty string (got {data!r})')
        return data

    def choice(self, data, where, choices):
        if data not in choices:
            self.fail(where, f'must be one of {", ".join(choices)} (got {data!r})')
        return data

    def number(self, data, where, low=None, high=None, strict=False):
        if isinstance(data, bool) or not isinstance(data, (int, float)) or not math.isfinite(data):
            self.fail(where, f'must be a finite number (got {data!r})')
        value = float(data)
        if low is not None and (value < low or (strict and value == low)):
            self.fail(where, f'must be {">" if strict else ">="} {low} (got {value})')
        if high is not None and value > high:
            self.fail(where, f'must be <= {high} (got {value})')
        return value

    def vector(self, data, where, length):
        values = self.sequence(data, where)
        if len(values) != length:
            self.fail(where, f'must have {length} numbers (got {len(values)})')
        return [self.number(v, f'{where}[{i}]') for i, v in enumerate(values)]

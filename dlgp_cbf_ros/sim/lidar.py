"""LiDAR models (VLP-16, LDS-01), an analytic ray caster and LaserScan flattening.

Rays are organised as rings x columns: ring k has elevation ``elevations[k]``, column j the
azimuth ``angle_min + j * angle_increment`` in ``base_scan`` (counter-clockwise, 0 ahead); the
columns cover the full circle. The caster intersects every ray exactly with the primitive shapes
the worlds use (vertical cylinders and boxes on the floor, and the floor plane). It only visits
the columns an obstacle's bounding circle can occupy, and splits each intersection into a
horizontal part per column and a vertical part per ring; compiled (numba, no fastmath), a full
VLP-16 scan of the paper world costs about 0.2 ms. pybullet's ``rayTestBatch`` is kept as the
reference (``dlgp_cbf_ros.sim.bullet``); a test holds the two in agreement.
"""

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import cached_property
import math

import numpy as np
from numba import njit

# VLP-16 ring elevations: -15 to +15 deg in 2 deg steps (no ring at 0).
VLP16_ELEVATIONS_DEG = tuple(range(-15, 16, 2))
# Constant intensity of every simulated return (the sim has no reflectivity model).
SIMULATED_INTENSITY = 100.0


@dataclass(frozen=True)
class LidarModel:
    """Ray layout, range window, noise and mounting of one LiDAR.

    Attributes
    ----------
    elevations : numpy.ndarray, shape (R,)
        Ring elevations [rad].
    angle_min, angle_increment : float
        Azimuth of column 0 and step between columns [rad]; ``C`` columns span 2 pi.
    columns : int
        Number of columns C.
    range_min, range_max : float
        Returns outside [range_min, range_max] (3-D range) are dropped [m].
    noise_std : float
        Standard deviation of the Gaussian range noise [m].
    mount_height : float
        Height of ``base_scan`` above ``base_footprint`` [m].
    min_height, max_height : float
        Height band (base_footprint z) of points kept when flattening [m].
    period : float
        Scan period [s].
    too_close : str
        ``report``: a bin with a return nearer than ``range_min`` reads -inf (REP-117);
        ``drop``: such returns are dropped, as a real VLP-16 driver does.
    """

    elevations: np.ndarray
    angle_min: float
    angle_increment: float
    columns: int
    range_min: float
    range_max: float
    noise_std: float
    mount_height: float
    min_height: float
    max_height: float
    period: float
    too_close: str

    @classmethod
    def from_spec(cls, spec):
        """Build the model of a :class:`dlgp_cbf_ros.sim.world.SensorSpec`.

        The VLP-16 is published like pointcloud_to_laserscan (angles from -pi); the LDS-01 like
        the TurtleBot3 driver (angles from 0).
        """
        columns = max(int(round(360.0 / spec.horizontal_resolution_deg)), 1)
        if spec.type == 'vlp16':
            elevations, angle_min = np.radians(VLP16_ELEVATIONS_DEG), -math.pi
        else:
            elevations, angle_min = np.zeros(1), 0.0
        return cls(elevations=np.asarray(elevations, dtype=float), angle_min=angle_min,
                   angle_increment=2.0 * math.pi / columns, columns=columns,
                   range_min=spec.range_min, range_max=spec.range_max,
                   noise_std=spec.noise_std, mount_height=spec.mount_height,
                   min_height=spec.min_height, max_height=spec.max_height,
                   period=1.0 / spec.rate_hz, too_close=spec.too_close)

    @property
    def azimuths(self):
        """Column azimuths in ``base_scan``, shape (C,) [rad]."""
        return self.angle_min + self.angle_increment * np.arange(self.columns)

    @cached_property
    def ray_trigonometry(self):
        """Trigonometry every cast and flattening reads, computed once per model.

        ``(tan, cos, sin)`` of the ring elevations, (R,) each, then ``(cos, sin)`` of the
        column azimuths, (C,) each. Shared arrays: not to be modified.
        """
        azimuths = self.azimuths
        return (np.tan(self.elevations), np.cos(self.elevations), np.sin(self.elevations),
                np.cos(azimuths), np.sin(azimuths))

    def directions(self, yaw=0.0):
        """Return unit ray directions, shape (R, C, 3), in base_scan rotated by ``yaw``."""
        azimuths = self.azimuths + yaw
        cos_el, sin_el = np.cos(self.elevations)[:, None], np.sin(self.elevations)[:, None]
        return np.stack([cos_el * np.cos(azimuths), cos_el * np.sin(azimuths),
                         np.broadcast_to(sin_el, (len(self.elevations), self.columns))], axis=-1)


@dataclass(frozen=True)
class Scan:
    """One LaserScan-equivalent measurement (REP-117 ranges) plus the optional 3-D cloud.

    Attributes
    ----------
    stamp : float
        Capture time [s] (the whole scan is captured at once: ``time_increment`` is 0).
    angle_min, angle_increment : float
        [rad], counter-clockwise, 0 ahead.
    ranges : numpy.ndarray, shape (C,)
        Horizontal range per angle bin [m]: +inf no return, -inf a return closer than
        ``range_min`` in the height band.
    range_min, range_max : float
        [m].
    scan_time : float
        Period between scans [s].
    points : numpy.ndarray or None, shape (N, 3)
        Valid 3-D returns in ``base_scan`` [m] (floor included).
    rings : numpy.ndarray or None, shape (N,)
        Ring index of each point (0 = lowest).
    """

    stamp: float
    angle_min: float
    angle_increment: float
    ranges: np.ndarray
    range_min: float
    range_max: float
    scan_time: float
    points: np.ndarray = None
    rings: np.ndarray = None

    @property
    def angles(self):
        """Angle of each bin, shape (C,) [rad]."""
        return self.angle_min + self.angle_increment * np.arange(len(self.ranges))


def cast_rays(model, origin, yaw, snapshot):
    """Exact distance along every ray to the first surface (floor or obstacle).

    Parameters
    ----------
    model : LidarModel
    origin : array_like, shape (3,)
        Sensor position in ``odom`` [m] (z above the floor).
    yaw : float
        Sensor heading in ``odom`` [rad] (the sensor is level).
    snapshot : dlgp_cbf_ros.sim.world.ObstacleSnapshot
        Obstacles at the capture time.

    Returns
    -------
    numpy.ndarray, shape (R, C)
        Distance along each ray [m]; +inf if nothing is hit within ``range_max``; 0 for rays
        starting inside an obstacle.
    """
    origin = np.asarray(origin, dtype=float)
    if origin.shape != (3,) or not np.all(np.isfinite(origin)) or not math.isfinite(yaw):
        raise ValueError(f'sensor pose must be finite with origin shape (3,), got {origin}, {yaw}')
    tan_el, cos_el, _, cos_az, sin_az = model.ray_trigonometry
    return _cast(tan_el, cos_el, cos_az, sin_az, model.angle_min, model.angle_increment,
                 model.range_max, origin, float(yaw),
                 np.ascontiguousarray(snapshot.centers, dtype=float),
                 np.ascontiguousarray(snapshot.bounding_radii, dtype=float),
                 np.ascontiguousarray(snapshot.is_box, dtype=np.bool_),
                 np.ascontiguousarray(snapshot.yaws, dtype=float),
                 np.ascontiguousarray(snapshot.half_extents, dtype=float),
                 np.ascontiguousarray(snapshot.heights, dtype=float))


@njit('UniTuple(float64, 2)(float64, float64, float64, float64, float64)', cache=True)
def _circle_interval(direction_x, direction_y, center_x, center_y, radius):
    """Entry / exit horizontal distances of a ray from the origin through a circle [m]."""
    along = direction_x * center_x + direction_y * center_y
    discriminant = along * along - (center_x * center_x + center_y * center_y - radius * radius)
    if discriminant < 0.0:
        return np.inf, -np.inf
    root = math.sqrt(discriminant)
    return along - root, along + root


@njit('UniTuple(float64, 2)(float64, float64, float64, float64, float64, float64, float64,'
      ' float64)', cache=True)
def _box_interval(direction_x, direction_y, center_x, center_y, cos_yaw, sin_yaw, half_length,
                  half_width):
    """Entry / exit horizontal distances of a ray from the origin through a rectangle.

    The rectangle's heading relative to the sensor is given by its cosine and sine (computed
    once per obstacle, not once per column).
    """
    # The ray in the box frame: start (origin) and direction.
    starts = (-cos_yaw * center_x - sin_yaw * center_y, sin_yaw * center_x - cos_yaw * center_y)
    components = (cos_yaw * direction_x + sin_yaw * direction_y,
                  -sin_yaw * direction_x + cos_yaw * direction_y)
    halves = (half_length, half_width)
    enter, leave = -np.inf, np.inf
    for axis in range(2):
        start, component, half = starts[axis], components[axis], halves[axis]
        outside = abs(start) > half
        if component == 0.0:
            # A ray parallel to a slab is inside it everywhere or nowhere.
            near, far = (np.inf, -np.inf) if outside else (-np.inf, np.inf)
        else:
            first = (-half - start) / component
            second = (half - start) / component
            near, far = min(first, second), max(first, second)
        enter = max(enter, near)
        leave = min(leave, far)
    return enter, leave


@njit('void(float64[::1], float64, float64, float64[::1], float64[::1])', cache=True)
def _height_interval(tan_el, sensor_height, obstacle_height, low, high):
    """Per ring, the horizontal distances [low, high] over which it is within [0, height]."""
    inside = 0.0 <= sensor_height <= obstacle_height
    for ring in range(tan_el.shape[0]):
        if tan_el[ring] == 0.0:
            low[ring] = -np.inf if inside else np.inf
            high[ring] = np.inf
        else:
            to_top = (obstacle_height - sensor_height) / tan_el[ring]
            to_floor = -sensor_height / tan_el[ring]
            low[ring] = min(to_top, to_floor)
            high[ring] = max(to_top, to_floor)


@njit('float64[:, ::1](float64[::1], float64[::1], float64[::1], float64[::1], float64, float64,'
      ' float64, float64[::1], float64, float64[:, ::1], float64[::1], boolean[::1],'
      ' float64[::1], float64[:, ::1], float64[::1])', cache=True)
def _cast(tan_el, cos_el, cos_az, sin_az, angle_min, angle_increment, range_max, origin, yaw,
          centers, radii, is_box, yaws, half_extents, heights):
    """Kernel of :func:`cast_rays` (R rings with tan / cos of their elevation, C columns).

    An obstacle visits only the columns its bounding circle can occupy; per column the ray's
    horizontal entry and exit distances [m] are found once and then met with each ring's
    height interval (the horizontal distances over which the ring is between the floor and
    the obstacle's top), so a scan costs O(rings x columns in view) per obstacle.
    """
    rings = tan_el.shape[0]
    columns = cos_az.shape[0]
    # Work with s = horizontal distance travelled; the ray reaches height z0 + s tan(e).
    horizontal = np.full((rings, columns), np.inf)
    for ring in range(rings):
        if tan_el[ring] < 0.0:
            horizontal[ring, :] = origin[2] / -tan_el[ring]
    cos_yaw, sin_yaw = math.cos(yaw), math.sin(yaw)
    low = np.empty(rings)
    high = np.empty(rings)
    for index in range(centers.shape[0]):
        offset_x = centers[index, 0] - origin[0]
        offset_y = centers[index, 1] - origin[1]
        center_x = cos_yaw * offset_x + sin_yaw * offset_y
        center_y = -sin_yaw * offset_x + cos_yaw * offset_y
        distance = math.hypot(center_x, center_y)
        radius = radii[index]
        if distance - radius > range_max:
            continue
        if distance <= radius:
            first, count = 0, columns
        else:
            half_width = math.asin(radius / distance)
            bearing = math.atan2(center_y, center_x)
            first = math.floor((bearing - half_width - angle_min) / angle_increment)
            last = math.ceil((bearing + half_width - angle_min) / angle_increment)
            count = min(last - first + 1, columns)
        _height_interval(tan_el, origin[2], heights[index], low, high)
        box_cos, box_sin = math.cos(yaws[index] - yaw), math.sin(yaws[index] - yaw)
        for step in range(count):
            column = (first + step) % columns
            if is_box[index]:
                enter, leave = _box_interval(cos_az[column], sin_az[column], center_x, center_y,
                                             box_cos, box_sin, half_extents[index, 0],
                                             half_extents[index, 1])
            else:
                enter, leave = _circle_interval(cos_az[column], sin_az[column], center_x,
                                                center_y, half_extents[index, 0])
            for ring in range(rings):
                start = max(max(enter, low[ring]), 0.0)
                if start <= min(leave, high[ring]) and start < horizontal[ring, column]:
                    horizontal[ring, column] = start
    distances = np.empty((rings, columns))
    for ring in range(rings):
        for column in range(columns):
            distance = horizontal[ring, column] / cos_el[ring]
            distances[ring, column] = np.inf if distance > range_max else distance
    return distances


class PrefetchedNormals:
    """A generator's normal draws of one size, each drawn on a worker thread ahead of its use.

    :meth:`normal` returns what ``rng.normal(0.0, scale, size)`` would, draw by draw in the
    same order (only the worker touches ``rng`` after construction), but the next draw is made
    while the caller works on the current one: numpy's generator releases the GIL while it
    fills an array, so on a second core the scan's 28,800 normals (about 0.4 ms) leave the
    simulator's step. :meth:`close` stops the worker.

    Parameters
    ----------
    rng : numpy.random.Generator
        The stream, given up to this object.
    scale : float
        Standard deviation of every draw (> 0).
    size : tuple of int
        Shape of every draw.
    """

    def __init__(self, rng, scale, size):
        self.scale = float(scale)
        self.size = tuple(size)
        self._rng = rng
        self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix='scan_noise')
        self._next = self._submit()

    def _submit(self):
        return self._worker.submit(self._rng.normal, 0.0, self.scale, self.size)

    def normal(self, loc, scale, size):
        """Return the next draw, shape ``size``; only ``loc`` 0 and the fixed scale and size.

        Raises
        ------
        ValueError
            If asked for another distribution than the one prefetched.
        """
        if (loc, scale, tuple(size)) != (0.0, self.scale, self.size):
            raise ValueError(f'prefetched normal(0.0, {self.scale}, {self.size}), asked for '
                             f'normal({loc}, {scale}, {size})')
        draw = self._next.result()
        self._next = self._submit()
        return draw

    def close(self):
        """Stop the worker thread (the draw in progress is finished and dropped)."""
        self._worker.shutdown(wait=True, cancel_futures=True)


def make_scan(model, distances, rng, stamp, with_points=False):
    """Add range noise and flatten a ring x column scan to a LaserScan, as pointcloud_to_laserscan.

    Parameters
    ----------
    model : LidarModel
    distances : numpy.ndarray, shape (R, C)
        Exact distances from :func:`cast_rays` [m].
    rng : numpy.random.Generator or PrefetchedNormals
        Noise source; one normal draw per ray whether it hits or not, so the stream advances by
        the same amount every scan (determinism does not depend on the scene).
    stamp : float
        Capture time [s].
    with_points : bool
        Also return the 3-D returns.

    Returns
    -------
    Scan
        Per angle bin: the smallest horizontal range of the returns within [range_min,
        range_max] and inside the height band; -inf where a return in the band was closer than
        range_min (it overrides, being nearer than anything valid) unless ``model.too_close``
        is ``drop``; +inf where nothing was kept.
    """
    if distances.shape != (len(model.elevations), model.columns):
        raise ValueError(f'distances must have shape {(len(model.elevations), model.columns)}, '
                         f'got {distances.shape}')
    noise = rng.normal(0.0, model.noise_std, distances.shape) if model.noise_std > 0 else 0.0
    noisy = np.ascontiguousarray(distances + noise, dtype=float)
    _, cos_el, sin_el, _, _ = model.ray_trigonometry
    ranges = _flatten(noisy, sin_el, cos_el, model.mount_height, model.min_height,
                      model.max_height, model.range_min, model.range_max,
                      model.too_close == 'report')
    points = rings = None
    if with_points:
        valid = np.isfinite(noisy) & (noisy >= model.range_min) & (noisy <= model.range_max)
        ring_index, column_index = np.nonzero(valid)
        directions = model.directions()[ring_index, column_index]
        points = directions * noisy[ring_index, column_index][:, None]
        rings = ring_index.astype(np.uint16)
    return Scan(stamp=stamp, angle_min=model.angle_min, angle_increment=model.angle_increment,
                ranges=ranges, range_min=model.range_min, range_max=model.range_max,
                scan_time=model.period, points=points, rings=rings)


@njit('float64[::1](float64[:, ::1], float64[::1], float64[::1], float64, float64, float64,'
      ' float64, float64, boolean)', cache=True)
def _flatten(noisy, sin_el, cos_el, mount_height, min_height, max_height, range_min, range_max,
             report_too_close):
    """Kernel of :func:`make_scan`: per column, the smallest horizontal range kept [m].

    A return is kept if its 3-D range is within [range_min, range_max], its height within
    [min_height, max_height] and its horizontal range at least range_min; a column with a
    return in the band but horizontally nearer than range_min reads -inf if
    ``report_too_close``.
    """
    rings, columns = noisy.shape
    ranges = np.full(columns, np.inf)
    for column in range(columns):
        too_close = False
        for ring in range(rings):
            distance = noisy[ring, column]
            if not math.isfinite(distance):
                continue
            height = mount_height + distance * sin_el[ring]
            if not min_height <= height <= max_height:
                continue
            horizontal = distance * cos_el[ring]
            if horizontal < range_min:
                too_close = True
            elif range_min <= distance <= range_max and horizontal < ranges[column]:
                ranges[column] = horizontal
        if too_close and report_too_close:
            ranges[column] = -np.inf
    return ranges

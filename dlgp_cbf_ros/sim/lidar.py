"""LiDAR models (VLP-16, LDS-01), an analytic ray caster and LaserScan flattening.

Rays are organised as rings x columns: ring k has elevation ``elevations[k]``, column j the
azimuth ``angle_min + j * angle_increment`` in ``base_scan`` (counter-clockwise, 0 ahead); the
columns cover the full circle. The caster intersects every ray exactly with the primitive shapes
the worlds use (vertical cylinders and boxes on the floor, and the floor plane). It only visits
the columns an obstacle's bounding circle can occupy, and splits each intersection into a
horizontal part per column and a vertical part per ring, which is what makes a full VLP-16 scan
cost about a millisecond. pybullet's ``rayTestBatch`` is kept as the reference
(``dlgp_cbf_ros.sim.bullet``); a test holds the two in agreement.
"""

import math
from dataclasses import dataclass

import numpy as np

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
    tan_el = np.tan(model.elevations)
    cos_el = np.cos(model.elevations)
    # Work with s = horizontal distance travelled; the ray reaches height z0 + s tan(e).
    horizontal = np.full((len(model.elevations), model.columns), np.inf)
    descending = tan_el < 0.0
    horizontal[descending] = (origin[2] / -tan_el[descending])[:, None]
    cos_yaw, sin_yaw = math.cos(yaw), math.sin(yaw)
    offsets = snapshot.centers - origin[:2]
    local_centers = np.stack([cos_yaw * offsets[:, 0] + sin_yaw * offsets[:, 1],
                              -sin_yaw * offsets[:, 0] + cos_yaw * offsets[:, 1]], axis=1)
    radii = snapshot.bounding_radii
    azimuths = model.azimuths
    height_intervals = {}   # per obstacle height: scenes repeat a few heights many times
    for index in range(len(local_centers)):
        columns = _columns_in_view(model, local_centers[index], radii[index])
        if columns is None:
            continue
        directions = np.stack([np.cos(azimuths[columns]), np.sin(azimuths[columns])], axis=1)
        if snapshot.is_box[index]:
            enter, leave = _box_interval(directions, local_centers[index],
                                         snapshot.yaws[index] - yaw, snapshot.half_extents[index])
        else:
            enter, leave = _circle_interval(directions, local_centers[index],
                                            snapshot.half_extents[index, 0])
        height = float(snapshot.heights[index])
        if height not in height_intervals:
            height_intervals[height] = _height_interval(tan_el, origin[2], height)
        low, high = height_intervals[height]
        start = np.maximum(np.maximum(enter[None, :], low[:, None]), 0.0)
        hit = start <= np.minimum(leave[None, :], high[:, None])
        block = horizontal[:, columns]
        horizontal[:, columns] = np.where(hit, np.minimum(block, start), block)
    distances = horizontal / cos_el[:, None]
    distances[distances > model.range_max] = np.inf
    return distances


def _columns_in_view(model, center, radius):
    """Return the columns whose rays can meet a bounding circle (None if none can)."""
    distance = math.hypot(center[0], center[1])
    if distance - radius > model.range_max:
        return None
    if distance <= radius:
        return np.arange(model.columns)
    half_width = math.asin(radius / distance)
    bearing = math.atan2(center[1], center[0])
    first = math.floor((bearing - half_width - model.angle_min) / model.angle_increment)
    last = math.ceil((bearing + half_width - model.angle_min) / model.angle_increment)
    count = min(last - first + 1, model.columns)
    return (first + np.arange(count)) % model.columns


def _circle_interval(directions, center, radius):
    """Entry / exit horizontal distances of rays from the origin through a circle, (C,) each."""
    along = directions @ center
    discriminant = along ** 2 - (center @ center - radius ** 2)
    root = np.sqrt(np.maximum(discriminant, 0.0))
    enter = np.where(discriminant >= 0.0, along - root, np.inf)
    return enter, np.where(discriminant >= 0.0, along + root, -np.inf)


def _box_interval(directions, center, yaw, half_extents):
    """Entry / exit horizontal distances of rays from the origin through a rotated rectangle."""
    cos_yaw, sin_yaw = math.cos(yaw), math.sin(yaw)
    rotation = np.array([[cos_yaw, sin_yaw], [-sin_yaw, cos_yaw]])
    start = rotation @ -center
    local = directions @ rotation.T
    enter = np.full(len(directions), -np.inf)
    leave = np.full(len(directions), np.inf)
    for axis in range(2):
        component = local[:, axis]
        parallel = component == 0.0
        with np.errstate(divide='ignore', invalid='ignore'):
            first = (-half_extents[axis] - start[axis]) / component
            second = (half_extents[axis] - start[axis]) / component
        outside = abs(start[axis]) > half_extents[axis]
        # A ray parallel to a slab is inside it everywhere or nowhere.
        near = np.where(parallel, np.inf if outside else -np.inf, np.minimum(first, second))
        far = np.where(parallel, -np.inf if outside else np.inf, np.maximum(first, second))
        enter = np.maximum(enter, near)
        leave = np.minimum(leave, far)
    return enter, leave


def _height_interval(tan_el, sensor_height, obstacle_height):
    """Horizontal distances over which each ring is within [0, obstacle_height], (R,) each."""
    low = np.full(len(tan_el), -np.inf)
    high = np.full(len(tan_el), np.inf)
    level = tan_el == 0.0
    inside = 0.0 <= sensor_height <= obstacle_height
    low[level] = -np.inf if inside else np.inf
    with np.errstate(divide='ignore'):
        to_top = (obstacle_height - sensor_height) / tan_el
        to_floor = -sensor_height / tan_el
    sloped = ~level
    low[sloped] = np.minimum(to_top, to_floor)[sloped]
    high[sloped] = np.maximum(to_top, to_floor)[sloped]
    return low, high


def make_scan(model, distances, rng, stamp, with_points=False):
    """Add range noise and flatten a ring x column scan to a LaserScan, as pointcloud_to_laserscan.

    Parameters
    ----------
    model : LidarModel
    distances : numpy.ndarray, shape (R, C)
        Exact distances from :func:`cast_rays` [m].
    rng : numpy.random.Generator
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
    noisy = distances + noise
    sin_el = np.sin(model.elevations)[:, None]
    cos_el = np.cos(model.elevations)[:, None]
    hit = np.isfinite(noisy)
    with np.errstate(invalid='ignore'):
        heights = model.mount_height + np.where(hit, noisy, 0.0) * sin_el
        horizontal = np.where(hit, noisy, 0.0) * cos_el
    in_band = hit & (heights >= model.min_height) & (heights <= model.max_height)
    valid = hit & (noisy >= model.range_min) & (noisy <= model.range_max)
    kept = valid & in_band & (horizontal >= model.range_min)
    too_close = in_band & ~kept & (horizontal < model.range_min)
    ranges = np.where(kept, horizontal, np.inf).min(axis=0)
    if model.too_close == 'report':
        ranges[too_close.any(axis=0)] = -np.inf
    points = rings = None
    if with_points:
        ring_index, column_index = np.nonzero(valid)
        directions = model.directions()[ring_index, column_index]
        points = directions * noisy[ring_index, column_index][:, None]
        rings = ring_index.astype(np.uint16)
    return Scan(stamp=stamp, angle_min=model.angle_min, angle_increment=model.angle_increment,
                ranges=ranges, range_min=model.range_min, range_max=model.range_max,
                scan_time=model.period, points=points, rings=rings)

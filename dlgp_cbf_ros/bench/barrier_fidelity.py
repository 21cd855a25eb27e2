"""Barrier fidelity: where h = 0 really lies on canonical geometries, as the LiDAR sees them.

``python -m dlgp_cbf_ros.bench.barrier_fidelity [--barriers dlgp_cbf gp_cbf] [--plus-rows K]
[--quick]``

Every geometry is a world (cylinders and boxes, 1 m tall) scanned once by the simulator's
flattened VLP-16 (:mod:`dlgp_cbf_ros.sim.lidar`: 0.2 deg columns over 360 deg, 16 rings, range_min
0.1 m as in the paper world, Gaussian range noise sigma 8 mm, seeded; only the first hit of each
ray, so only the visible surface). The returns go through perception's projection and grid
(``scan_endpoints``, ``robot_centred_geometry``, ``occupy``: the odom-anchored lattice with
``resolution`` and ``grid_size`` of ``config/perception.yaml``), one point per occupied cell as
``obstacle_cells`` publishes it (``cell_points`` of that file: the mean of the cell's returns, or
its centre); these points with zero velocity are the barrier node's ``obstacle_cells``. Every
barrier comes only through :mod:`dlgp_cbf_ros.barrier.configured`, exactly as the node builds
and fits it::

    params = load_barrier_config(name); barrier = make_barrier(params)
    barrier.fit(*training_set(params, cells, zeros, sensor_xy)); barrier.evaluate_many(queries)

Sensor placement: the geometry is approached along +x, the sensor (= robot, heading +x) stands on
the approach axis ``standoff`` before the front line (the line across the approach touching the
geometry's nearest point); for the corner it stands on the bisector ``standoff`` from both inner
faces, facing the corner. The default standoff, 0.8 m, is inside GP-CBF's 1 m sensing distance
(from 1.5 m GP-CBF selects no sample in any geometry). Each geometry is shifted by a seeded
sub-cell offset so that no surface lies on a cell boundary.

Seen surface: outline points facing the sensor within ``SEEN_TOLERANCE`` of a noise-free hit. A ray
is kept if it stays nearest to its own origin (true distance = t) for ``RAY_MIN_VALID``; it is
searched up to where it stops doing so (it would run into another obstacle or side). The
correlation and gradient metrics use grid points outside the obstacles whose nearest surface
point is seen.

Metrics per barrier x geometry (definitions in the docstrings of the metric functions):

* h = 0 distance: along the outward normal of seen surface points, spaced 0.05 m, the distance
  from the surface at which h first becomes > 0 (min / median / max over rays; also over the
  near rays, from within ``NEAR_RADIUS`` of the seen surface point closest to the sensor);
* narrowest open gap: two cylinders (r = 0.3 m) and doors, widths in 0.05 m steps, the robot
  walking the midline (its own scan and fit at every 0.05 m);
* Spearman rank correlation of h with the true distance over 0-3 m;
* share of the 0.05-1 m band where grad h is flat or points the wrong way;
* cost per control step (fit + the rows at the leading point at N = 30), every barrier side by
  side.

``--plus-rows K`` adds DLGP-CBF+ with ``plus_max_rows: K`` (one barrier per obstacle cluster),
named ``dlgp_cbf_plus_rowsK``; its field is its smallest row.

Writes ``table.md``, ``table.json`` and ``fields.png`` into ``--out`` (``results/fidelity``).
"""

import argparse
import dataclasses
import functools
import json
import math
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree
from scipy.stats import spearmanr
import yaml

from dlgp_cbf_ros.barrier import configured
from dlgp_cbf_ros.perception.grid import occupy, robot_centred_geometry
from dlgp_cbf_ros.perception.pipeline import published_cell_points
from dlgp_cbf_ros.perception.scan_projection import scan_endpoints, sensor_pose
from dlgp_cbf_ros.resources import config_path
from dlgp_cbf_ros.sim.lidar import cast_rays, LidarModel, make_scan
from dlgp_cbf_ros.sim.world import world_from_dict

# Geometry (local frame: approach along +x, front line x = 0) [m].
OBSTACLE_HEIGHT = 1.0
WALL_THICKNESS = 0.2
WALL_LENGTH = 5.0
GAP_CYLINDER_RADIUS = 0.3
REPRESENTATIVE_GAP = 1.0
CORNER_ARM = 3.0
U_INNER_WIDTH, U_INNER_DEPTH = 2.0, 1.6
RANDOM_COUNT, RANDOM_RADII, RANDOM_MIN_GAP = 5, (0.15, 0.4), 0.3
RANDOM_REGION = ((0.0, 3.0), (-1.5, 1.5))
CORRIDOR_HALF_WIDTH = 0.6

# Metric settings.
OUTLINE_STEP = 0.005          # spacing of the true-surface samples [m]
RAY_SPACING = 0.05            # spacing of the ray origins along seen surfaces [m]
RAY_STEP = 0.005              # sampling along a ray [m]
RAY_MAX_LENGTH = 3.0          # longest ray [m]
RAY_MIN_VALID = 1.0           # a ray is kept if it stays nearest to its origin this far [m]
RAY_VORONOI_TOLERANCE = 0.01  # allowed shortfall of the true distance below t on a ray [m]
SEEN_TOLERANCE = 0.025        # a surface point is seen if a LiDAR hit is this close [m]
NEAR_RADIUS = 1.0             # 'near' rays start this close to the seen point nearest the sensor
CORRELATION_RANGE = (0.0, 3.0)
GRADIENT_BAND = (0.05, 1.0)
FLAT_FRACTION = 0.05          # |grad h| below this share of its band median is flat
MAX_ANGLE_DEG = 45.0
WALK_STEP = 0.05              # sensor spacing along a gap's midline [m]
COST_POINTS = 30

FULL = dict(cylinder_radii=(0.1, 0.2, 0.3, 0.4, 0.5), gap_step=0.05, field_step=0.05,
            cost_repeats=300)
QUICK = dict(cylinder_radii=(0.1, 0.3, 0.5), gap_step=0.1, field_step=0.1, cost_repeats=50)
GAP_RANGE = (0.3, 3.0)


@functools.lru_cache(maxsize=1)
def perception_config():
    """Return the perception node's resolution [m], grid_size [m], scan offset, cell points.

    ``cell_points`` is what ``obstacle_cells`` reports per cell (``config/perception.yaml``).
    """
    values = yaml.safe_load(config_path('perception').read_text())
    values = values['perception_node']['ros__parameters']
    return (float(values['resolution']), float(values['grid_size']),
            (values['scan_offset_x'], values['scan_offset_y'], values['scan_offset_yaw']),
            values['cell_points'])


# --- geometries ---------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Geometry:
    """One canonical scene.

    Attributes
    ----------
    name : str
    world : dlgp_cbf_ros.sim.world.World
        Obstacles and the sensor model (VLP-16, range_min 0.1 m).
    pose : tuple of float
        Sensor / robot pose (x [m], y [m], yaw [rad]) in odom.
    family : str or None
        ``'two_cylinders'`` or ``'door'`` for the gap families.
    gap : float or None
        Gap width (surface to surface) [m] for the gap families.
    midline : tuple or None
        ``(start, end)`` (2,) each [m]: the robot's walk along the gap's midline, from the
        sensor's approach position to the back line of the gap.
    """

    name: str
    world: object
    pose: tuple
    family: str = None
    gap: float = None
    midline: tuple = None


def _cylinder(x, y, radius):
    return {'shape': 'cylinder', 'radius': float(radius), 'height': OBSTACLE_HEIGHT,
            'position': [float(x), float(y)]}


def _box(x_low, x_high, y_low, y_high):
    return {'shape': 'box', 'size': [x_high - x_low, y_high - y_low, OBSTACLE_HEIGHT],
            'position': [0.5 * (x_low + x_high), 0.5 * (y_low + y_high)]}


def _geometry(name, obstacles, sensor_xy, yaw, offset, family=None, gap=None, back=None):
    """Build a :class:`Geometry` from local-frame obstacles shifted by ``offset`` (2,) [m]."""
    shifted = []
    for obstacle in obstacles:
        moved = dict(obstacle)
        moved['position'] = [obstacle['position'][0] + offset[0],
                             obstacle['position'][1] + offset[1]]
        shifted.append(moved)
    x, y = float(sensor_xy[0] + offset[0]), float(sensor_xy[1] + offset[1])
    world = world_from_dict({'name': name,
                             'robot': {'model': 'burger', 'preset': 'paper', 'start': [x, y, yaw]},
                             'goal': [x + 5.0, y], 'sensor': {'type': 'vlp16', 'range_min': 0.1},
                             'obstacles': shifted}, source=f'<{name}>')
    midline = None
    if back is not None:
        midline = (np.array([x, y]), np.array([back + offset[0], y]))
    return Geometry(name, world, (x, y, float(yaw)), family, gap, midline)


def cylinder(radius, standoff, offset):
    """Return one cylinder of ``radius`` [m], its surface ``standoff`` [m] ahead of the sensor."""
    return _geometry(f'cylinder r={radius:.1f}', [_cylinder(radius, 0.0, radius)],
                     (-standoff, 0.0), 0.0, offset)


def two_cylinders(gap, standoff, offset, radius=GAP_CYLINDER_RADIUS):
    """Return two cylinders ``gap`` [m] apart (surface to surface), the sensor on the midline."""
    centre = 0.5 * gap + radius
    return _geometry(f'two cylinders gap={gap:.2f}',
                     [_cylinder(radius, centre, radius), _cylinder(radius, -centre, radius)],
                     (-standoff, 0.0), 0.0, offset, 'two_cylinders', gap, back=2.0 * radius)


def wall(standoff, offset):
    """Return a straight wall across the approach (``WALL_LENGTH`` long, face at x = 0)."""
    half = 0.5 * WALL_LENGTH
    return _geometry('wall', [_box(0.0, WALL_THICKNESS, -half, half)], (-standoff, 0.0), 0.0,
                     offset)


def door(width, standoff, offset):
    """Return a wall with a door of ``width`` [m] on the approach axis (leaves half a wall)."""
    half, leaf = 0.5 * width, 0.5 * WALL_LENGTH
    return _geometry(f'door width={width:.2f}',
                     [_box(0.0, WALL_THICKNESS, half, half + leaf),
                      _box(0.0, WALL_THICKNESS, -half - leaf, -half)],
                     (-standoff, 0.0), 0.0, offset, 'door', width, back=WALL_THICKNESS)


def corner(standoff, offset):
    """Return an L seen from inside: inner faces x = 0 and y = 0, the sensor on the bisector."""
    return _geometry('corner', [_box(0.0, WALL_THICKNESS, -CORNER_ARM, WALL_THICKNESS),
                                _box(-CORNER_ARM, WALL_THICKNESS, 0.0, WALL_THICKNESS)],
                     (-standoff, -standoff), 0.25 * math.pi, offset)


def u_shape(standoff, offset):
    """Return a U open towards the sensor (inner width, depth ``U_INNER_*``), mouth at x = 0."""
    half, back = 0.5 * U_INNER_WIDTH, U_INNER_DEPTH
    outer = half + WALL_THICKNESS
    return _geometry('U shape', [_box(0.0, back + WALL_THICKNESS, half, outer),
                                 _box(0.0, back + WALL_THICKNESS, -outer, -half),
                                 _box(back, back + WALL_THICKNESS, -half, half)],
                     (-standoff, 0.0), 0.0, offset)


def random_cylinders(standoff, offset, seed):
    """``RANDOM_COUNT`` cylinders drawn in ``RANDOM_REGION``, surfaces >= RANDOM_MIN_GAP apart."""
    rng = np.random.default_rng(seed)
    placed = []
    while len(placed) < RANDOM_COUNT:
        x, y = rng.uniform(*RANDOM_REGION[0]), rng.uniform(*RANDOM_REGION[1])
        radius = rng.uniform(*RANDOM_RADII)
        if all(math.hypot(x - px, y - py) >= radius + pr + RANDOM_MIN_GAP
               for px, py, pr in placed):
            placed.append((x, y, radius))
    front = min(x - radius for x, _, radius in placed)
    return _geometry(f'{RANDOM_COUNT} random cylinders',
                     [_cylinder(x - front, y, radius) for x, y, radius in placed],
                     (-standoff, 0.0), 0.0, offset)


def canonical_geometries(standoff, cylinder_radii, seed):
    """Return the geometries of the main table, each with its own seeded sub-cell offset."""
    resolution = perception_config()[0]
    builders = [lambda o, r=r: cylinder(r, standoff, o) for r in cylinder_radii]
    builders += [lambda o: two_cylinders(REPRESENTATIVE_GAP, standoff, o),
                 lambda o: wall(standoff, o),
                 lambda o: door(REPRESENTATIVE_GAP, standoff, o),
                 lambda o: corner(standoff, o),
                 lambda o: u_shape(standoff, o),
                 lambda o: random_cylinders(standoff, o, seed)]
    offsets = np.random.default_rng(seed).uniform(0.0, resolution, size=(len(builders), 2))
    return [build(offsets[index]) for index, build in enumerate(builders)]


# --- what the LiDAR and perception deliver ------------------------------------------------------

def _sensor_origin(pose, scan_offset):
    return sensor_pose(np.asarray(pose, dtype=float), scan_offset)


def scan_cells(world, pose, rng):
    """Obstacle cells of one scan, exactly as the perception node builds them.

    Parameters
    ----------
    world : dlgp_cbf_ros.sim.world.World
    pose : array_like, shape (3,)
        Robot pose (x [m], y [m], yaw [rad]) in odom.
    rng : numpy.random.Generator
        Range-noise source.

    Returns
    -------
    ndarray, shape (N, 2)
        One point per occupied cell of the odom-anchored grid, as ``obstacle_cells`` publishes
        it [m].
    """
    resolution, grid_size, scan_offset, cell_points = perception_config()
    model = LidarModel.from_spec(world.sensor)
    x, y, yaw = _sensor_origin(pose, scan_offset)
    distances = cast_rays(model, (x, y, model.mount_height), yaw, world.snapshot(0.0))
    scan = make_scan(model, distances, rng, 0.0)
    endpoints = scan_endpoints(scan.ranges, scan.angles, pose, scan.range_min, scan.range_max,
                               scan_offset)
    geometry = robot_centred_geometry(np.asarray(pose[:2], dtype=float), resolution, grid_size)
    return published_cell_points(occupy(endpoints.points, geometry), cell_points)


def visible_hits(world, pose):
    """Noise-free first hits of a level scan with the sensor's columns, shape (K, 2) [m].

    These are the visible surface points; they define which surface samples count as seen.
    """
    scan_offset = perception_config()[2]
    model = dataclasses.replace(LidarModel.from_spec(world.sensor), elevations=np.zeros(1))
    x, y, yaw = _sensor_origin(pose, scan_offset)
    distances = cast_rays(model, (x, y, model.mount_height), yaw, world.snapshot(0.0))[0]
    hit = np.isfinite(distances) & (distances >= model.range_min)
    angles = model.azimuths[hit] + yaw
    return np.column_stack([x + distances[hit] * np.cos(angles),
                            y + distances[hit] * np.sin(angles)])


def signed_distances(snapshot, points):
    """Return the signed distance [m] of each point (M, 2) to the nearest surface (< 0 inside)."""
    return np.array([snapshot.surface_distances(point).min() for point in points])


@dataclasses.dataclass(frozen=True)
class Outline:
    """Dense samples of the true obstacle outline (the boundary of the union of the shapes).

    Attributes
    ----------
    points, normals : ndarray, shape (S, 2)
        Surface points [m] and outward unit normals.
    ray_origin : ndarray of bool, shape (S,)
        Every ``RAY_SPACING`` along each circle or box side.
    seen : ndarray of bool, shape (S,)
        Facing the sensor and within ``SEEN_TOLERANCE`` of a noise-free LiDAR hit.
    """

    points: np.ndarray
    normals: np.ndarray
    ray_origin: np.ndarray
    seen: np.ndarray

    @functools.cached_property
    def tree(self):
        """KD tree over ``points`` (built on first use)."""
        return cKDTree(self.points)

    def nearest(self, queries):
        """Return (distance [m] (M,), index (M,)) of the nearest surface sample."""
        return self.tree.query(queries)


def outline(world, pose, step=OUTLINE_STEP):
    """Sample the outline of ``world``'s obstacles and mark what the sensor at ``pose`` sees."""
    snapshot = world.snapshot(0.0)
    stride = max(1, int(round(RAY_SPACING / step)))
    pieces = []
    for index, obstacle in enumerate(world.obstacles):
        centre = snapshot.centers[index]
        if obstacle.shape == 'cylinder':
            count = max(8, int(math.ceil(2.0 * math.pi * obstacle.radius / step)))
            angles = 2.0 * math.pi * np.arange(count) / count
            normals = np.column_stack([np.cos(angles), np.sin(angles)])
            pieces.append((index, centre + obstacle.radius * normals, normals))
            continue
        rotation = np.array([[math.cos(obstacle.yaw), -math.sin(obstacle.yaw)],
                             [math.sin(obstacle.yaw), math.cos(obstacle.yaw)]])
        half = snapshot.half_extents[index]
        for axis in range(2):
            other = 1 - axis
            count = max(2, int(math.ceil(2.0 * half[other] / step)) + 1)
            along = np.linspace(-half[other], half[other], count)
            for sign in (-1.0, 1.0):
                local = np.zeros((count, 2))
                local[:, axis] = sign * half[axis]
                local[:, other] = along
                normal = np.zeros(2)
                normal[axis] = sign
                pieces.append((index, centre + local @ rotation.T,
                               np.tile(rotation @ normal, (count, 1))))
    points, normals, origins = [], [], []
    for index, samples, piece_normals in pieces:
        others = [j for j in range(len(world.obstacles)) if j != index]
        # Samples inside another shape are not on the union's boundary.
        keep = np.array([not others or snapshot.surface_distances(p)[others].min() >= -1e-9
                         for p in samples], dtype=bool)
        points.append(samples[keep])
        normals.append(piece_normals[keep])
        origins.append((np.arange(len(samples)) % stride == 0)[keep])
    points, normals = np.concatenate(points), np.concatenate(normals)
    sensor = _sensor_origin(pose, perception_config()[2])[:2]
    facing = np.einsum('ij,ij->i', sensor - points, normals) > 0.0
    hits = visible_hits(world, pose)
    near_hit = (cKDTree(hits).query(points)[0] <= SEEN_TOLERANCE if len(hits)
                else np.zeros(len(points), dtype=bool))
    return Outline(points, normals, np.concatenate(origins), facing & near_hit)


# --- metrics (pure functions of fields) ---------------------------------------------------------

def ray_valid_lengths(origins, normals, unsigned_distance, max_length=RAY_MAX_LENGTH,
                      step=RAY_STEP, tolerance=RAY_VORONOI_TOLERANCE):
    """How far each outward ray stays nearest to its own origin (in its Voronoi cell).

    Parameters
    ----------
    origins, normals : ndarray, shape (R, 2)
        Surface points [m] and their outward unit normals.
    unsigned_distance : callable
        ``f(points (M, 2)) -> (M,)`` true distance to the nearest surface [m].
    max_length, step, tolerance : float
        Longest ray, sampling step and allowed shortfall of the distance below t [m].

    Returns
    -------
    ndarray, shape (R,)
        Largest t such that every sample t' <= t along the ray has distance >= t' - tolerance:
        beyond it the ray runs towards another obstacle or another side of the same one.
    """
    t = np.arange(0.0, max_length + 0.5 * step, step)
    samples = origins[:, None, :] + t[None, :, None] * normals[:, None, :]
    distance = unsigned_distance(samples.reshape(-1, 2)).reshape(len(origins), len(t))
    violated = distance < t[None, :] - tolerance
    first = np.where(violated.any(axis=1), violated.argmax(axis=1), len(t))
    return np.where(first < len(t), t[np.maximum(first - 1, 0)], t[-1])


def zero_crossings(h_of, origins, normals, lengths, step=RAY_STEP):
    """Distance from the surface at which h first becomes > 0 along each outward ray.

    Parameters
    ----------
    h_of : callable
        ``f(points (M, 2)) -> h (M,)``; NaN counts as not > 0.
    origins, normals : ndarray, shape (R, 2)
        Surface points [m] and outward unit normals.
    lengths : ndarray, shape (R,)
        Length searched on each ray [m].
    step : float
        Sampling step along the rays [m]; the crossing is interpolated linearly in between.

    Returns
    -------
    ndarray, shape (R,)
        Distance [m]; 0 where h > 0 already at the surface, +inf where h <= 0 on the whole
        searched length.
    """
    lengths = np.asarray(lengths, dtype=float)
    if len(origins) == 0:
        return np.zeros(0)
    t = np.arange(0.0, lengths.max(initial=0.0) + 0.5 * step, step)
    samples = origins[:, None, :] + t[None, :, None] * normals[:, None, :]
    h = np.asarray(h_of(samples.reshape(-1, 2)), dtype=float).reshape(len(origins), len(t))
    with np.errstate(invalid='ignore'):
        positive = (h > 0.0) & (t[None, :] <= lengths[:, None] + 1e-12)
    crossing = np.full(len(origins), np.inf)
    found = positive.any(axis=1)
    first = positive.argmax(axis=1)
    at_surface = found & (first == 0)
    crossing[at_surface] = 0.0
    inner = np.flatnonzero(found & (first > 0))
    before, after = h[inner, first[inner] - 1], h[inner, first[inner]]
    with np.errstate(invalid='ignore', divide='ignore'):
        fraction = np.where(np.isfinite(after) & np.isfinite(before) & (after > before),
                            -before / (after - before), 1.0)
    crossing[inner] = t[first[inner] - 1] + np.clip(fraction, 0.0, 1.0) * step
    return crossing


def narrowest_open_gap(widths, is_open):
    """Smallest width from which on every wider tested gap is open.

    Parameters
    ----------
    widths : array_like, shape (W,)
        Tested gap widths [m].
    is_open : array_like of bool, shape (W,)
        Whether the gap of that width is open.

    Returns
    -------
    float
        The width [m]; +inf if the widest tested gap is closed.
    """
    order = np.argsort(widths)
    widths = np.asarray(widths, dtype=float)[order]
    is_open = np.asarray(is_open, dtype=bool)[order]
    if len(widths) == 0 or not is_open[-1]:
        return math.inf
    closed = np.flatnonzero(~is_open)
    return float(widths[0] if len(closed) == 0 else widths[closed[-1] + 1])


def rank_correlation(h, distance):
    """Spearman rank correlation of h with the true distance (NaN if either is constant)."""
    h = np.asarray(h, dtype=float)
    distance = np.asarray(distance, dtype=float)
    usable = ~np.isnan(h)
    if len(np.unique(h[usable])) < 2 or len(np.unique(distance[usable])) < 2:
        return math.nan
    return float(spearmanr(h[usable], distance[usable]).statistic)


def gradient_shares(grad, true_direction, flat_fraction=FLAT_FRACTION,
                    max_angle_deg=MAX_ANGLE_DEG):
    """Shares of points where grad h is flat, points the wrong way, or either.

    Parameters
    ----------
    grad : ndarray, shape (M, 2)
        grad h [1/m].
    true_direction : ndarray, shape (M, 2)
        Unit gradient of the true distance (away from the nearest surface point).
    flat_fraction : float
        Flat: |grad h| <= flat_fraction x the median |grad h| over the M points (scale-free;
        a field with zero gradient everywhere is flat everywhere). Non-finite grad is flat.
    max_angle_deg : float
        Wrong way: a non-flat grad h more than this angle away from ``true_direction``.

    Returns
    -------
    (flat, wrong, either) : tuple of float
        Shares of the M points (NaN for M = 0).
    """
    if len(grad) == 0:
        return math.nan, math.nan, math.nan
    norm = np.linalg.norm(grad, axis=1)
    finite = np.isfinite(norm)
    median = np.median(norm[finite]) if finite.any() else 0.0
    flat = ~finite | (norm <= flat_fraction * median)
    with np.errstate(invalid='ignore', divide='ignore'):
        cosine = np.einsum('ij,ij->i', grad, true_direction) / norm
    wrong = ~flat & (cosine < math.cos(math.radians(max_angle_deg)))
    return float(flat.mean()), float(wrong.mean()), float((flat | wrong).mean())


def max_abs_error(crossings, zero_distance):
    """Return the largest |crossing - zero_distance| [m] (None without zero_distance or rays)."""
    if zero_distance is None or len(crossings) == 0:
        return None
    return float(np.max(np.abs(np.asarray(crossings, dtype=float) - zero_distance)))


def summary(values):
    """Return (min, median, max) of an array, NaN for none."""
    values = np.asarray(values, dtype=float)
    if len(values) == 0:
        return math.nan, math.nan, math.nan
    return float(values.min()), float(np.median(values)), float(values.max())


# --- barriers as the node runs them --------------------------------------------------------------

@dataclasses.dataclass
class BarrierUnderTest:
    """A barrier, its parameters and its name (built by :func:`configured_barrier`)."""

    name: str
    params: object
    barrier: object

    @property
    def zero_distance(self):
        """Intended distance of h = 0 from the surface [m], or None if the barrier states none."""
        value = getattr(self.barrier, 'zero_distance', None)
        return None if value is None else float(value)

    def fit(self, cells, sensor_xy):
        """Select the training set from ``cells`` (zero velocity) and fit; return the set."""
        training = configured.training_set(self.params, cells, np.zeros_like(cells), sensor_xy)
        self.barrier.fit(*training)
        return training

    def field(self, points):
        """Return h (M,), grad h (M, 2) and the status at ``points`` (M, 2).

        A barrier returning several rows per point (h of shape (M, K)) is reduced to its
        smallest row, the binding one (the safe set is the intersection of the rows).
        """
        value = self.barrier.evaluate_many(points)
        h, grad = np.asarray(value.h, dtype=float), np.asarray(value.grad, dtype=float)
        if h.ndim == 2:
            rows = np.argmin(np.where(np.isnan(h), -np.inf, h), axis=1)
            h, grad = h[np.arange(len(h)), rows], grad[np.arange(len(h)), rows]
        return h, grad, getattr(value.status, 'value', str(value.status))


def configured_barrier(name, label=None, **overrides):
    """Build the barrier ``name`` from its packaged config, exactly as the barrier node does.

    ``overrides`` replace parameters of the config (a variant, named ``label``).
    """
    params = configured.load_barrier_config(name)
    for key, value in overrides.items():
        if not hasattr(params, key):
            raise ValueError(f'{name} has no parameter {key!r}')
        setattr(params, key, value)
    return BarrierUnderTest(label or name, params, configured.make_barrier(params))


# --- one geometry --------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class FieldGrid:
    """Query grid of one geometry with the true distance to the surfaces."""

    x: np.ndarray
    y: np.ndarray
    points: np.ndarray
    distance: np.ndarray
    nearest_seen: np.ndarray
    true_direction: np.ndarray


def field_grid(geometry, shape, step):
    """Return the query grid: the seen surfaces and the sensor + 3 m, spacing ``step`` [m]."""
    seen = shape.points[shape.seen]
    anchor = np.vstack([seen, np.asarray(geometry.pose[:2])[None, :]])
    low = anchor.min(axis=0) - CORRELATION_RANGE[1]
    high = anchor.max(axis=0) + CORRELATION_RANGE[1]
    x = np.arange(low[0], high[0] + 0.5 * step, step)
    y = np.arange(low[1], high[1] + 0.5 * step, step)
    grid_x, grid_y = np.meshgrid(x, y)
    points = np.column_stack([grid_x.ravel(), grid_y.ravel()])
    distance = signed_distances(geometry.world.snapshot(0.0), points)
    _, nearest = shape.nearest(points)
    offset = points - shape.points[nearest]
    length = np.linalg.norm(offset, axis=1, keepdims=True)
    direction = np.where(length > 0, offset / np.where(length > 0, length, 1.0), 0.0)
    return FieldGrid(x, y, points, distance, shape.seen[nearest], direction)


def evaluate_geometry(geometry, barriers, field_step, rng_seed):
    """Scan, fit every barrier and compute the field metrics of one geometry.

    Returns
    -------
    dict
        ``cells``, ``outline``, ``grid`` and, per barrier name, its results (metrics, the
        training set and h on the grid for the figure).
    """
    cells = scan_cells(geometry.world, geometry.pose, np.random.default_rng(rng_seed))
    shape = outline(geometry.world, geometry.pose)
    grid = field_grid(geometry, shape, field_step)
    origins = shape.ray_origin & shape.seen
    ray_points, ray_normals = shape.points[origins], shape.normals[origins]
    valid = ray_valid_lengths(ray_points, ray_normals, lambda q: shape.nearest(q)[0])
    kept = valid >= RAY_MIN_VALID
    sensor_xy = np.asarray(geometry.pose[:2])
    seen = shape.points[shape.seen]
    closest = seen[np.argmin(np.linalg.norm(seen - sensor_xy, axis=1))]
    near = np.linalg.norm(ray_points[kept] - closest, axis=1) <= NEAR_RADIUS
    outside = grid.distance > 0.0
    correlation_mask = (outside & grid.nearest_seen & (grid.distance > CORRELATION_RANGE[0])
                        & (grid.distance <= CORRELATION_RANGE[1]))
    band_mask = (grid.nearest_seen & (grid.distance >= GRADIENT_BAND[0])
                 & (grid.distance <= GRADIENT_BAND[1]))
    results = {}
    for candidate in barriers:
        training = candidate.fit(cells, sensor_xy)
        h, grad, status = candidate.field(grid.points)
        crossings = zero_crossings(lambda q: candidate.field(q)[0], ray_points[kept],
                                   ray_normals[kept], valid[kept])
        flat, wrong, either = gradient_shares(grad[band_mask], grid.true_direction[band_mask])
        zero_distance = candidate.zero_distance
        results[candidate.name] = {
            'n_fit': int(len(training[0])),
            'status': status,
            'zero_distance': zero_distance,
            'rays': int(kept.sum()),
            'rays_skipped': int((~kept).sum()),
            'rays_near': int(near.sum()),
            'crossing': summary(crossings),
            'crossing_near': summary(crossings[near]),
            'max_abs_error': max_abs_error(crossings, zero_distance),
            'max_abs_error_near': max_abs_error(crossings[near], zero_distance),
            'spearman': rank_correlation(h[correlation_mask], grid.distance[correlation_mask]),
            'correlation_points': int(correlation_mask.sum()),
            'grad_flat': flat, 'grad_wrong': wrong, 'grad_bad': either,
            'band_points': int(band_mask.sum()),
            'training': np.asarray(training[0], dtype=float),
            'h': h.reshape(len(grid.y), len(grid.x)),
        }
    return {'cells': cells, 'outline': shape, 'grid': grid, 'barriers': results}


def gap_sweep(family, barriers, standoff, widths, seed):
    """Walk the midline of every gap width; return {barrier: (open flags (W,), min h (W,))}.

    At every ``WALK_STEP`` from the approach position to the back line of the gap the robot
    (heading +x) takes its own scan, every barrier is fitted on it and evaluated at the leading
    point (``leading_point_distance`` ahead). The gap is open if h > 0 at every such point.
    """
    build = two_cylinders if family == 'two_cylinders' else door
    offset = np.random.default_rng([seed, 1]).uniform(0.0, perception_config()[0], size=2)
    flags = {candidate.name: [] for candidate in barriers}
    lowest = {candidate.name: [] for candidate in barriers}
    for index, width in enumerate(widths):
        geometry = build(width, standoff, offset)
        start, end = geometry.midline
        count = int(math.floor(np.linalg.norm(end - start) / WALK_STEP + 1e-9)) + 1
        rng = np.random.default_rng([seed, 2, index])
        minima = {candidate.name: math.inf for candidate in barriers}
        for step in range(count):
            robot = start + step * WALK_STEP * np.array([1.0, 0.0])
            cells = scan_cells(geometry.world, (robot[0], robot[1], 0.0), rng)
            for candidate in barriers:
                candidate.fit(cells, robot)
                leading = robot + np.array([candidate.params.leading_point_distance, 0.0])
                h = candidate.field(leading[None, :])[0][0]
                minima[candidate.name] = min(minima[candidate.name],
                                             h if not math.isnan(h) else -math.inf)
        for candidate in barriers:
            lowest[candidate.name].append(minima[candidate.name])
            flags[candidate.name].append(minima[candidate.name] > 0.0)
    return {name: (np.array(flags[name]), np.array(lowest[name])) for name in flags}


def corridor(offset):
    """Return a corridor 2 x CORRIDOR_HALF_WIDTH wide around the sensor (N >= 30 for all)."""
    half = 0.5 * WALL_LENGTH
    walls = [_box(-half, half, CORRIDOR_HALF_WIDTH, CORRIDOR_HALF_WIDTH + WALL_THICKNESS),
             _box(-half, half, -CORRIDOR_HALF_WIDTH - WALL_THICKNESS, -CORRIDOR_HALF_WIDTH)]
    return _geometry('corridor', walls, (0.0, 0.0), 0.0, offset)


def step_costs(barriers, repeats, seed, points=COST_POINTS):
    """Median wall time of one control step per barrier, measured side by side.

    The cells of one corridor scan are selected by each barrier's own ``training_set`` and cut
    to ``points`` rows; then fit + one ``evaluate`` at the leading point are timed, the
    barriers taking turns in every repeat so that machine load hits all alike. The selection
    from the full cell set is timed the same way, separately.

    Returns
    -------
    dict
        {name: {'n': rows fitted, 'cells': cells scanned, 'select_ms', 'fit_evaluate_ms'}}
    """
    geometry = corridor(np.random.default_rng([seed, 3]).uniform(0.0, 0.1, size=2))
    cells = scan_cells(geometry.world, geometry.pose, np.random.default_rng(seed))
    robot = np.asarray(geometry.pose[:2])
    zeros = np.zeros_like(cells)
    prepared = {}
    for candidate in barriers:
        training = configured.training_set(candidate.params, cells, zeros, robot)
        rows = len(training[0])
        # Cut every row-aligned part (points, velocities, ...) to the first ``points`` rows.
        training = tuple(part[:points] if part is not None and len(part) == rows else part
                         for part in training)
        leading = robot + np.array([candidate.params.leading_point_distance, 0.0])
        prepared[candidate.name] = (training, leading)
    times = {candidate.name: ([], []) for candidate in barriers}
    for repeat in range(repeats + 5):
        for candidate in barriers:
            training, leading = prepared[candidate.name]
            began = time.perf_counter()
            configured.training_set(candidate.params, cells, zeros, robot)
            selected = time.perf_counter()
            candidate.barrier.fit(*training)
            candidate.barrier.evaluate_rows(leading)
            done = time.perf_counter()
            if repeat >= 5:  # the first calls warm caches and compiled code
                times[candidate.name][0].append(selected - began)
                times[candidate.name][1].append(done - selected)
    return {name: {'n': int(len(prepared[name][0][0])), 'cells': int(len(cells)),
                   'select_ms': 1e3 * float(np.median(select)),
                   'fit_evaluate_ms': 1e3 * float(np.median(step))}
            for name, (select, step) in times.items()}


# --- output -------------------------------------------------------------------------------------

def _fmt(value, digits=2):
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return 'n/a'
    if math.isinf(value):
        return 'inf' if value > 0 else '-inf'
    return f'{value:.{digits}f}'


def _json_value(value):
    if isinstance(value, dict):
        return {key: _json_value(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_value(item) for item in value]
    if isinstance(value, np.ndarray):
        return _json_value(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (float, np.floating)):
        value = float(value)
        if math.isnan(value):
            return None
        return 'inf' if value == math.inf else ('-inf' if value == -math.inf else value)
    if isinstance(value, np.integer):
        return int(value)
    return value


TABLE_HEADER = ('| geometry | barrier | N fit | h = 0 distance min / median / max [m] (rays) '
                f'| same, near rays (within {NEAR_RADIUS} m of the closest seen point) '
                '| zero_distance [m]: max abs error all / near | narrowest open gap [m] '
                '| Spearman rho | grad flat / wrong / either (share of 0.05-1 m band) |\n'
                '|---|---|---|---|---|---|---|---|---|')


def _triple(values):
    return ' / '.join(_fmt(value) for value in values)


def table_row(geometry_name, name, result, gap):
    """Return one Markdown row of the main table."""
    zero = result['zero_distance']
    error = 'none stated' if zero is None else (
        f'{zero:.3f}: {_fmt(result["max_abs_error"], 3)} / '
        f'{_fmt(result["max_abs_error_near"], 3)}')
    gap_text = '' if gap is None else _fmt(gap)
    if gap is not None and zero is not None:
        gap_text += f' (2 zero_distance = {2 * zero:.2f})'
    fitted = str(result['n_fit'])
    if result['status'] != 'ok':
        fitted += f' ({result["status"]})'
    return (f'| {geometry_name} | {name} | {fitted} '
            f'| {_triple(result["crossing"])} ({result["rays"]}) '
            f'| {_triple(result["crossing_near"])} ({result["rays_near"]}) | {error} '
            f'| {gap_text} | {_fmt(result["spearman"], 3)} '
            f'| {_fmt(result["grad_flat"])} / {_fmt(result["grad_wrong"])} / '
            f'{_fmt(result["grad_bad"])} |')


def cost_table(costs):
    """Return the Markdown table of the per-step costs."""
    lines = ['| barrier | N fitted | cells scanned | selection [ms] | fit + evaluate [ms] |',
             '|---|---|---|---|---|']
    for name, cost in costs.items():
        lines.append(f'| {name} | {cost["n"]} | {cost["cells"]} | {cost["select_ms"]:.3f} '
                     f'| {cost["fit_evaluate_ms"]:.3f} |')
    return '\n'.join(lines)


def draw_fields(path, evaluated, names):
    """One panel per geometry x barrier: surfaces, cells, training points, h = 0 (and offset)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    per_row = max(1, 6 // max(1, len(names)))
    rows = int(math.ceil(len(evaluated) / per_row))
    columns = per_row * len(names)
    figure, axes = plt.subplots(rows, columns, figsize=(2.9 * columns, 2.9 * rows),
                                squeeze=False)
    for axis in axes.ravel():
        axis.set_visible(False)
    for index, (geometry, result) in enumerate(evaluated):
        grid, shape = result['grid'], result['outline']
        distance = grid.distance.reshape(len(grid.y), len(grid.x))
        for column, name in enumerate(names):
            axis = axes[index // per_row, (index % per_row) * len(names) + column]
            axis.set_visible(True)
            outcome = result['barriers'][name]
            h = np.where(np.isinf(outcome['h']), np.sign(outcome['h']) * 1e6, outcome['h'])
            axis.contourf(grid.x, grid.y, np.where(np.isnan(h), np.nan, (h <= 0).astype(float)),
                          levels=[0.5, 1.5], colors=['#f4c7c3'])
            if np.nanmin(h) < 0.0 < np.nanmax(h):
                axis.contour(grid.x, grid.y, h, levels=[0.0], colors='red', linewidths=1.2)
            if outcome['zero_distance'] is not None:
                axis.contour(grid.x, grid.y, distance, levels=[outcome['zero_distance']],
                             colors='blue', linewidths=0.8, linestyles='--')
            axis.plot(*shape.points[~shape.seen].T, ',', color='0.55')
            axis.plot(*shape.points[shape.seen].T, '.', color='black', markersize=0.6)
            cells = result['cells']
            axis.plot(cells[:, 0], cells[:, 1], 's', color='0.5', markersize=1.2,
                      markerfacecolor='none', markeredgewidth=0.4)
            training = outcome['training']
            if len(training):
                axis.plot(training[:, 0], training[:, 1], '+', color='green', markersize=3,
                          markeredgewidth=0.6)
            axis.plot(geometry.pose[0], geometry.pose[1], '^', color='purple', markersize=4)
            seen = shape.points[shape.seen]
            centre = seen.mean(axis=0) if len(seen) else np.asarray(geometry.pose[:2])
            half = max(2.0, 0.5 * np.ptp(np.vstack([seen, [geometry.pose[:2]]]), axis=0).max()
                       + 0.8)
            axis.set_xlim(centre[0] - half, centre[0] + half)
            axis.set_ylim(centre[1] - half, centre[1] + half)
            axis.set_aspect('equal')
            axis.tick_params(labelsize=5)
            axis.set_title(f'{geometry.name}\n{name} (N={outcome["n_fit"]}, '
                           f'{outcome["status"]})', fontsize=6)
    figure.suptitle('h <= 0 shaded, h = 0 red, zero_distance offset of the true surface blue '
                    'dashed; surface black (seen) / grey; cells grey squares; training points '
                    'green +; sensor purple', fontsize=8)
    figure.tight_layout(rect=(0, 0, 1, 0.985))
    figure.savefig(path, dpi=110)
    plt.close(figure)


# --- entry point ---------------------------------------------------------------------------------

def run(barrier_names, out_dir, standoff, seed, quick, plus_rows=None):
    """Run the benchmark; write table.md, table.json and fields.png; return the JSON data."""
    settings = QUICK if quick else FULL
    began = time.perf_counter()
    barriers = [configured_barrier(name) for name in barrier_names]
    if plus_rows is not None:
        barriers.append(configured_barrier('dlgp_cbf_plus', f'dlgp_cbf_plus_rows{plus_rows}',
                                           plus_max_rows=plus_rows))
    names = [candidate.name for candidate in barriers]
    geometries = canonical_geometries(standoff, settings['cylinder_radii'], seed)
    widths = np.round(np.arange(GAP_RANGE[0], GAP_RANGE[1] + 1e-9, settings['gap_step']), 3)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)

    sweeps = {}
    for family in ('two_cylinders', 'door'):
        sweeps[family] = gap_sweep(family, barriers, standoff, widths, seed)
        opened = ', '.join(f'{name} {_fmt(narrowest_open_gap(widths, flags))}'
                           for name, (flags, _) in sweeps[family].items())
        print(f'gap sweep {family} ({len(widths)} widths): narrowest open gap [m]: {opened} '
              f'({time.perf_counter() - began:.0f} s)', flush=True)

    evaluated, rows, records = [], [], []
    for index, geometry in enumerate(geometries):
        result = evaluate_geometry(geometry, barriers, settings['field_step'], [seed, 10, index])
        evaluated.append((geometry, result))
        parts = []
        for name in names:
            outcome = result['barriers'][name]
            gap = (narrowest_open_gap(widths, sweeps[geometry.family][name][0])
                   if geometry.family else None)
            rows.append(table_row(geometry.name, name, outcome, gap))
            records.append({'geometry': geometry.name, 'barrier': name, 'gap_family':
                            geometry.family, 'narrowest_open_gap': gap,
                            **{key: value for key, value in outcome.items()
                               if key not in ('training', 'h')}})
            parts.append(f'{name}: h=0 at {_fmt(outcome["crossing"][1])} m '
                         f'rho {_fmt(outcome["spearman"], 3)} bad grad '
                         f'{_fmt(outcome["grad_bad"])}')
        print(f'[{index + 1}/{len(geometries)}] {geometry.name}: {"; ".join(parts)} '
              f'({time.perf_counter() - began:.0f} s)', flush=True)

    costs = step_costs(barriers, settings['cost_repeats'], seed)
    print(cost_table(costs), flush=True)
    draw_fields(out_dir / 'fields.png', evaluated, names)
    resolution, grid_size = perception_config()[:2]
    command = ('python -m dlgp_cbf_ros.bench.barrier_fidelity --barriers '
               + ' '.join(barrier_names)
               + ('' if plus_rows is None else f' --plus-rows {plus_rows}')
               + f' --standoff {standoff} --seed {seed}' + (' --quick' if quick else ''))
    markdown = '\n'.join([
        f'Barrier fidelity (`{command}`): standoff {standoff} m, VLP-16 0.2 deg, '
        f'sigma 8 mm, cells {resolution} m (grid {grid_size} m), seed {seed}.', '',
        TABLE_HEADER, *rows, '',
        f'Cost per control step (corridor {2 * CORRIDOR_HALF_WIDTH} m wide, training set cut '
        f'to N = {COST_POINTS}, median of {settings["cost_repeats"]} repeats, barriers taking '
        'turns):', '', cost_table(costs), ''])
    (out_dir / 'table.md').write_text(markdown)
    data = {'command': command, 'standoff': standoff, 'seed': seed, 'quick': quick,
            'resolution': resolution, 'grid_size': grid_size, 'rows': records,
            'gap_sweeps': {family: {'widths': widths,
                                    **{name: {'open': flags, 'min_h': lowest,
                                              'narrowest_open_gap':
                                                  narrowest_open_gap(widths, flags)}
                                       for name, (flags, lowest) in sweep.items()}}
                           for family, sweep in sweeps.items()},
            'costs': costs, 'wall_time_s': time.perf_counter() - began}
    (out_dir / 'table.json').write_text(json.dumps(_json_value(data), indent=1))
    print(f'wrote {out_dir / "table.md"}, table.json, fields.png '
          f'({time.perf_counter() - began:.0f} s)', flush=True)
    return data


def main(args=None):
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--barriers', nargs='+', default=list(configured.BARRIERS),
                        choices=list(configured.BARRIERS))
    parser.add_argument('--out', default='results/fidelity')
    parser.add_argument('--standoff', type=float, default=0.8,
                        help='sensor distance before the front line of each geometry [m]')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--plus-rows', type=int, metavar='K',
                        help='also DLGP-CBF+ with plus_max_rows K (rows per obstacle cluster)')
    parser.add_argument('--quick', action='store_true',
                        help='fewer cylinders, 0.1 m gap and field steps, fewer timing repeats')
    options = parser.parse_args(args)
    if not options.standoff > 0:
        parser.error(f'--standoff must be > 0, got {options.standoff}')
    if options.plus_rows is not None and not options.plus_rows >= 1:
        parser.error(f'--plus-rows must be >= 1, got {options.plus_rows}')
    run(options.barriers, options.out, options.standoff, options.seed, options.quick,
        options.plus_rows)


if __name__ == '__main__':
    main()

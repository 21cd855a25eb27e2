r"""Seeded generators of navigation worlds for campaigns, by family (pure, no rclpy).

Every world is a straight start-to-goal task for a Burger with the ``paper`` preset and a VLP-16.
World ``i`` of family ``f`` and seed ``s`` depends only on ``(f, s, i)``.

Families (their parameters in full: docs/simulator.md, World families):

- ``random``: 10-16 m, 2-5 static cylinders scattered around the straight path and 1-3 moving
  cylinders that shuttle across it (6 m back and forth, centred on a point of the path, tilted up
  to 45 deg from its normal, up to the nominal speed). Kept exactly as first published, because
  campaign results refer to its worlds by name.
- ``clutter``: 8-15 static cylinders (r 0.15-0.4 m), each 0.5-2 m (surface to surface) from its
  nearest neighbour, in a 6 m band along the route, and 1-3 cylinders moving across it.
- ``walls``: one or two walls across the route, each with one or two doors of 0.6-1.5 m.
- ``traps``: a U trap or a dead end (a deep narrow U) open toward the robot in front of the goal,
  which stays reachable around it, plus up to three cylinders on the way.
- ``corridors``: a corridor (two parallel walls) along the route with one or two oncoming
  cylinders shuttling along it on one side, always leaving room to pass on the other.
- ``crowds``: a disc of 5-10 static and 2-5 moving cylinders across the route.

The structured families (all but ``random``) are feasible by construction, and each world is
checked and redrawn from the same random stream until all of these hold:

- no obstacle, static or along the whole sweep of a moving one, comes within ``CLEAR_MARGIN``
  of the robot's footprint at the start or the goal;
- static obstacles do not overlap (parts of one wall or trap only touch);
- moving obstacles keep ``MOVER_GAP`` from every static obstacle and from each other's sweeps;
- a route exists from start to goal that keeps the footprint radius plus ``ROUTE_MARGIN`` from
  every static obstacle, inside the family's arena (a rectangle along the route, so that walls
  must be passed through their doors): :func:`shortest_route`, a Dijkstra search on a
  ``GRID_CELL`` grid;
- in corridors the route also exists with any mover stopped anywhere along its lane.

The time limit is ``3 L / v_nominal + 20 s``, with ``L`` the length of that route (for ``random``,
the start-to-goal extent along x, as published). Half of the structured worlds, drawn by the
seed, leave ``sensor.range_min`` out, so the VLP-16 driver default of 0.9 m applies; the others
set 0.1 m like ``worlds/paper.yaml``.

    python -m dlgp_cbf_ros.worldgen --family walls --count 4 --seed 0 --out /tmp/w
"""

import argparse
from dataclasses import dataclass
import math
from pathlib import Path
import sys
import zlib

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
import yaml

from dlgp_cbf_ros.sim.robot import MODELS, PRESETS
from dlgp_cbf_ros.sim.world import ObstacleSnapshot, world_from_dict

MODEL = 'burger'
PRESET = 'paper'
# Free space required around the footprint at the start and the goal [m].
CLEAR_MARGIN = 0.5
SWEEP_HALF_LENGTH = 3.0
MAX_PLACEMENT_TRIES = 200
FAMILIES = ('random', 'clutter', 'walls', 'traps', 'corridors', 'crowds')
# A route keeps footprint radius + ROUTE_MARGIN from every static obstacle [m].
ROUTE_MARGIN = 0.1
# Cell of the route grid [m].
GRID_CELL = 0.05
# The arena extends this far behind the start and beyond the goal [m].
ARENA_PAD = 1.0
# Least distance of a moving obstacle from static ones and from other movers' sweeps [m].
MOVER_GAP = 0.1
# Moving sweeps are checked at points at most this far apart [m].
SWEEP_STEP = 0.02
# Corridor movers are checked stopped at points this far apart along their lane [m].
FROZEN_STEP = 0.5
# Share of structured worlds that leave range_min at the sensor default.
DEFAULT_RANGE_MIN_SHARE = 0.5
MAX_WORLD_TRIES = 100


def _segment_distance(point, a, b):
    """Distance from ``point`` to the segment ``a``-``b`` (all shape (2,)) [m]."""
    ab = b - a
    s = np.clip(np.dot(point - a, ab) / np.dot(ab, ab), 0.0, 1.0)
    return float(np.linalg.norm(point - (a + s * ab)))


def random_world_dict(index, seed=0):
    """Return world ``index`` of ``seed`` as a world mapping (see docs for the schema).

    Parameters
    ----------
    index : int
        Index of the world within the campaign (>= 0).
    seed : int
        Campaign seed.

    Returns
    -------
    dict
        A mapping accepted by :func:`dlgp_cbf_ros.sim.world.world_from_dict`.
    """
    rng = np.random.default_rng([int(seed), int(index)])
    footprint = MODELS[MODEL].footprint_radius
    nominal = PRESETS[PRESET]['nominal_speed']
    length = rng.uniform(10.0, 16.0)
    start = np.array([-length / 2, rng.uniform(-2.0, 2.0)])
    goal = np.array([length / 2, rng.uniform(-2.0, 2.0)])
    path = goal - start
    direction = path / np.linalg.norm(path)
    normal = np.array([-direction[1], direction[0]])
    keep_clear = [start, goal]

    def clear_of_ends(distance_to):
        return all(distance_to(end) >= footprint + CLEAR_MARGIN for end in keep_clear)

    obstacles, statics = [], []
    for _ in range(int(rng.integers(2, 6))):
        for _ in range(MAX_PLACEMENT_TRIES):
            radius = rng.uniform(0.2, 0.5)
            centre = start + rng.uniform(0.15, 0.85) * path + rng.normal(0.0, 1.0) * normal
            if (clear_of_ends(lambda p: np.linalg.norm(p - centre) - radius)
                    and all(np.linalg.norm(centre - c) > radius + r + 0.3 for c, r in statics)):
                statics.append((centre, radius))
                obstacles.append({'shape': 'cylinder', 'radius': round(float(radius), 3),
                                  'position': [round(float(v), 3) for v in centre]})
                break
    for _ in range(int(rng.integers(1, 4))):
        for _ in range(MAX_PLACEMENT_TRIES):
            radius = rng.uniform(0.2, 0.4)
            speed = rng.uniform(0.1, nominal)
            crossing = start + rng.uniform(0.25, 0.75) * path
            tilt = rng.uniform(-math.pi / 4, math.pi / 4)
            axis = math.cos(tilt) * normal + math.sin(tilt) * direction
            ends = [crossing - SWEEP_HALF_LENGTH * axis, crossing + SWEEP_HALF_LENGTH * axis]
            if rng.random() < 0.5:
                ends.reverse()
            if (clear_of_ends(lambda p: _segment_distance(p, *ends) - radius)
                    and all(_segment_distance(c, *ends) > radius + r + 0.1 for c, r in statics)):
                obstacles.append({
                    'shape': 'cylinder', 'radius': round(float(radius), 3),
                    'waypoints': [[round(float(v), 3) for v in end] for end in ends],
                    'speed': round(float(speed), 3), 'loop': True})
                break
    heading = math.atan2(path[1], path[0])
    return {
        'name': f'random_{seed}_{index:03d}',
        'robot': {'model': MODEL, 'preset': PRESET,
                  'start': [round(float(start[0]), 3), round(float(start[1]), 3),
                            round(heading, 4)]},
        'goal': [round(float(goal[0]), 3), round(float(goal[1]), 3)],
        # Same sensor as worlds/paper.yaml (range_min 0.1 m, see docs/limitations.md).
        'sensor': {'type': 'vlp16', 'range_min': 0.1},
        'time_limit': round(float(3.0 * length / nominal + 20.0), 1),
        'obstacles': obstacles,
    }


@dataclass(frozen=True)
class RouteFrame:
    """Straight route frame: ``along`` [m] from the start toward the goal, ``lateral`` [m] left.

    Attributes
    ----------
    start : numpy.ndarray, shape (2,)
        Start position in ``odom`` [m].
    heading : float
        Direction from start to goal [rad].
    length : float
        Start-to-goal distance [m].
    """

    start: np.ndarray
    heading: float
    length: float

    @property
    def goal(self):
        """Goal position in ``odom``, shape (2,) [m]."""
        return self.points(np.array([[self.length, 0.0]]))[0]

    def points(self, along_lateral):
        """Map frame coordinates, shape (N, 2) [m], to ``odom`` positions, shape (N, 2) [m]."""
        cos_h, sin_h = math.cos(self.heading), math.sin(self.heading)
        local = np.asarray(along_lateral, dtype=float)
        return self.start + local @ np.array([[cos_h, sin_h], [-sin_h, cos_h]])

    def point(self, along, lateral):
        """Map one frame point [m] to ``odom``, rounded to mm as in the world files (2 floats)."""
        return [round(float(v), 3) for v in self.points(np.array([[along, lateral]]))[0]]


@dataclass(frozen=True)
class Arena:
    """Region a route may use, in ``frame`` [m].

    ``along`` lies in [-ARENA_PAD, length + ARENA_PAD] and ``|lateral| <= half_width``.
    """

    frame: RouteFrame
    half_width: float


@dataclass(frozen=True)
class Route:
    """Result of :func:`shortest_route`: ``length`` [m] (inf if none), ``points`` (K, 2) [m]."""

    length: float
    points: np.ndarray

    @property
    def exists(self):
        """True if a route was found."""
        return math.isfinite(self.length)


@dataclass(frozen=True)
class GeneratedWorld:
    """A structured world: the world mapping, the arena its route was checked in, the route."""

    data: dict
    arena: Arena
    route: Route


def static_snapshot(world):
    """Geometry of the obstacles of ``world`` that never move (t = 0)."""
    snapshot = world.snapshot(0.0)
    keep = np.array([not o.is_dynamic for o in world.obstacles], dtype=bool)
    return ObstacleSnapshot(snapshot.is_box[keep], snapshot.centers[keep], snapshot.yaws[keep],
                            snapshot.half_extents[keep], snapshot.heights[keep])


def _static_clearance(snapshot, points, chunk=20000):
    """Distance from each point (N, 2) to the nearest obstacle of ``snapshot``, (N,) [m]."""
    if len(snapshot.centers) == 0:
        return np.full(len(points), np.inf)
    return np.concatenate([snapshot.surface_distances_many(points[i:i + chunk]).min(axis=1)
                           for i in range(0, len(points), chunk)])


def _grid_graph(free):
    """Undirected 8-connected graph of the free cells (unit cell length) and the cell indices."""
    index = np.full(free.shape, -1, dtype=np.int64)
    index[free] = np.arange(int(free.sum()))
    n_along, n_lateral = free.shape
    rows, cols, weights = [], [], []
    for d_along, d_lateral in ((0, 1), (1, 0), (1, 1), (1, -1)):
        here = index[:n_along - d_along, max(0, -d_lateral):n_lateral - max(0, d_lateral)]
        there = index[d_along:, max(0, d_lateral):n_lateral + min(0, d_lateral)]
        both = (here >= 0) & (there >= 0)
        rows.append(here[both])
        cols.append(there[both])
        weights.append(np.full(int(both.sum()), math.hypot(d_along, d_lateral)))
    nodes = int(free.sum())
    graph = coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(nodes, nodes)).tocsr()
    return graph, index


def shortest_route(world, arena, clearance, cell=GRID_CELL):
    """Shortest start-to-goal route keeping ``clearance`` from every static obstacle.

    The arena is gridded at ``cell``. A cell is free when its centre is at least ``clearance +
    cell / sqrt(2)`` from every static obstacle: clearance is 1-Lipschitz and every point of
    a step between 8-neighbours lies within ``cell / sqrt(2)`` of one of its two centres, so the
    whole polyline through free cells keeps ``clearance``. The search is Dijkstra on the
    8-connected free cells (:func:`scipy.sparse.csgraph.dijkstra`); the route may not leave the
    arena. Moving obstacles are ignored.

    Parameters
    ----------
    world : dlgp_cbf_ros.sim.world.World
    arena : Arena
    clearance : float
        Required distance from the route to static obstacle surfaces [m], e.g. footprint radius
        + ``ROUTE_MARGIN``.
    cell : float
        Grid cell [m].

    Returns
    -------
    Route
        Length [m] (inf if no route) and the cell centres it passes, shape (K, 2) [m].
    """
    frame = arena.frame
    along = np.arange(-ARENA_PAD, frame.length + ARENA_PAD + 0.5 * cell, cell)
    lateral = np.arange(-arena.half_width, arena.half_width + 0.5 * cell, cell)
    grid_along, grid_lateral = np.meshgrid(along, lateral, indexing='ij')
    centres = frame.points(np.column_stack([grid_along.ravel(), grid_lateral.ravel()]))
    free = (_static_clearance(static_snapshot(world), centres)
            >= clearance + cell / math.sqrt(2.0)).reshape(grid_along.shape)
    ends = [(int(np.argmin(np.abs(along - a))), int(np.argmin(np.abs(lateral))))
            for a in (0.0, frame.length)]
    if not all(free[end] for end in ends):
        return Route(math.inf, np.zeros((0, 2)))
    graph, index = _grid_graph(free)
    start_node, goal_node = (int(index[end]) for end in ends)
    distances, predecessors = dijkstra(graph, directed=False, indices=start_node,
                                       return_predecessors=True)
    if not math.isfinite(distances[goal_node]):
        return Route(math.inf, np.zeros((0, 2)))
    nodes = [goal_node]
    while nodes[-1] != start_node:
        nodes.append(int(predecessors[nodes[-1]]))
    free_centres = centres[free.ravel()]
    return Route(float(distances[goal_node]) * cell, free_centres[nodes[::-1]])


def _sweep_vertices(obstacle):
    """Polyline a waypoint obstacle's centre traverses, shape (K, 2) [m]."""
    if obstacle.motion != 'waypoints':
        raise ValueError(f'{obstacle.name}: only waypoint motion has a bounded sweep '
                         f'(motion is {obstacle.motion})')
    if obstacle.loop and len(obstacle.waypoints) > 2:
        return np.vstack([obstacle.waypoints, obstacle.waypoints[:1]])
    return obstacle.waypoints


def sweep_points(obstacle, step=SWEEP_STEP):
    """Points along a waypoint obstacle's sweep at most ``step`` apart, shape (K, 2) [m]."""
    vertices = _sweep_vertices(obstacle)
    parts = [vertices[:1]]
    for a, b in zip(vertices[:-1], vertices[1:]):
        count = max(1, math.ceil(np.linalg.norm(b - a) / step))
        parts.append(a + (np.arange(1, count + 1) / count)[:, None] * (b - a))
    return np.vstack(parts)


def _sweep_end_clearance(mover, point):
    """Least distance of a waypoint obstacle's surface to ``point`` (2,) over its motion [m]."""
    vertices = _sweep_vertices(mover)
    return min(_segment_distance(point, a, b)
               for a, b in zip(vertices[:-1], vertices[1:])) - mover.radius


def _segments_distance(p0, p1, q0, q1):
    """Least distance between the segments ``p0``-``p1`` and ``q0``-``q1`` (each (2,)) [m]."""
    def side(a, b, point):
        return (b[0] - a[0]) * (point[1] - a[1]) - (b[1] - a[1]) * (point[0] - a[0])

    if (side(q0, q1, p0) * side(q0, q1, p1) < 0.0
            and side(p0, p1, q0) * side(p0, p1, q1) < 0.0):
        return 0.0
    return min(_segment_distance(p0, q0, q1), _segment_distance(p1, q0, q1),
               _segment_distance(q0, p0, p1), _segment_distance(q1, p0, p1))


def _sweeps_distance(mover, other):
    """Least distance between the centre sweeps of two waypoint obstacles [m]."""
    ours, theirs = _sweep_vertices(mover), _sweep_vertices(other)
    return min(_segments_distance(p0, p1, q0, q1)
               for p0, p1 in zip(ours[:-1], ours[1:]) for q0, q1 in zip(theirs[:-1], theirs[1:]))


def _mover_faults(mover, statics, others, ends, footprint):
    """Yield the broken rules of one moving obstacle as sentences, cheapest checks first."""
    for label, point in zip(('start', 'goal'), ends):
        if _sweep_end_clearance(mover, point) < footprint + CLEAR_MARGIN:
            yield f'{mover.name} comes within {CLEAR_MARGIN} m of the footprint at the {label}'
    for other in others:
        if _sweeps_distance(mover, other) < mover.radius + other.radius + MOVER_GAP:
            yield f'the sweeps of {mover.name} and {other.name} come within {MOVER_GAP} m'
    clearance = _static_clearance(statics, sweep_points(mover)).min() - 0.5 * SWEEP_STEP
    if clearance < mover.radius + MOVER_GAP:
        yield f'{mover.name} sweeps within {MOVER_GAP} m of a static obstacle'


def construction_faults(world, footprint):
    """Broken construction rules other than the route, as sentences (empty list if none).

    Checks the start/goal clearance of every obstacle over its whole motion and the gap of every
    moving sweep to the other sweeps (exact) and to the static obstacles (sampled every
    ``SWEEP_STEP``, the sampling error subtracted). Static overlaps are excluded by each family's
    construction. Moving obstacles must use waypoint motion (``ValueError`` otherwise).
    """
    ends = (np.array(world.robot.start[:2]), world.goal)
    statics = static_snapshot(world)
    names = [o.name for o in world.obstacles if not o.is_dynamic]
    faults = [f'{name} comes within {CLEAR_MARGIN} m of the footprint at the {label}'
              for label, point in zip(('start', 'goal'), ends)
              for name, distance in zip(names, statics.surface_distances(point))
              if distance < footprint + CLEAR_MARGIN]
    movers = [o for o in world.obstacles if o.is_dynamic]
    for k, mover in enumerate(movers):
        faults += _mover_faults(mover, statics, movers[k + 1:], ends, footprint)
    return faults


def _world_data(name, frame, sensor, time_limit, obstacles):
    return {
        'name': name,
        'robot': {'model': MODEL, 'preset': PRESET,
                  'start': frame.point(0.0, 0.0) + [round(frame.heading, 4)]},
        'goal': frame.point(frame.length, 0.0),
        'sensor': sensor,
        'time_limit': time_limit,
        'obstacles': obstacles,
    }


def _cylinder(frame, along, lateral, radius):
    return {'shape': 'cylinder', 'radius': round(float(radius), 3),
            'position': frame.point(along, lateral)}


def _box(frame, along, lateral, length, width, yaw=0.0):
    """Box of ``length`` along its axis, which is ``yaw`` [rad] from the route direction."""
    return {'shape': 'box',
            'size': [round(float(length), 3), round(float(width), 3), 1.0],
            'position': frame.point(along, lateral),
            'yaw': round(math.remainder(frame.heading + yaw, 2.0 * math.pi), 4)}


def _mover(frame, ends, radius, speed):
    """Cylinder shuttling between the frame points ``ends`` [(along, lateral), ...]."""
    return {'shape': 'cylinder', 'radius': round(float(radius), 3),
            'waypoints': [frame.point(a, b) for a, b in ends],
            'speed': round(float(speed), 3), 'loop': True}


def _ends_clear(frame, along, lateral, reach, footprint):
    """Tell whether a disc of ``reach`` [m] around the frame point keeps clear of the ends."""
    return all(math.hypot(along - a, lateral) - reach >= footprint + CLEAR_MARGIN
               for a in (0.0, frame.length))


class _Layout:
    """Obstacles of one draw of a world, with the checks that placement needs."""

    def __init__(self, frame, footprint):
        self.frame = frame
        self.footprint = footprint
        self.obstacles = []
        self.half_width = None
        self._movers = []
        self._statics = None

    def world(self, name='layout', sensor=None, time_limit=1.0):
        """Return the layout as a validated world."""
        data = _world_data(name, self.frame, sensor or {'type': 'vlp16'}, time_limit,
                           self.obstacles)
        return world_from_dict(data, source=f'generated world {name}')

    def add_static(self, obstacle):
        """Add a static obstacle mapping (its rules are the caller's)."""
        self.obstacles.append(obstacle)
        self._statics = None

    def static_clearance(self, along, lateral):
        """Distance of a frame point to the nearest static obstacle placed so far [m]."""
        if self._statics is None:
            self._statics = static_snapshot(self.world())
        return float(_static_clearance(self._statics,
                                       self.frame.points(np.array([[along, lateral]])))[0])

    def try_mover(self, obstacle):
        """Add the moving obstacle mapping if it keeps every rule so far; return True if added."""
        if self._statics is None:
            self._statics = static_snapshot(self.world())
        mover = world_from_dict(
            _world_data('mover', self.frame, {'type': 'vlp16'}, 1.0, [obstacle]),
            source='generated mover').obstacles[0]
        ends = (self.frame.points(np.zeros((1, 2)))[0], self.frame.goal)
        if any(True for _ in _mover_faults(mover, self._statics, self._movers, ends,
                                           self.footprint)):
            return False
        self._movers.append(mover)
        self.obstacles.append(obstacle)
        return True


def _clutter(rng, layout):
    """Grow 8-15 cylinders from one another with 0.5-2 m gaps; add 1-3 crossing movers."""
    frame, footprint = layout.frame, layout.footprint
    length = frame.length
    layout.half_width = 3.5
    placed = [(rng.uniform(0.3, 0.7) * length, rng.uniform(-1.0, 1.0), rng.uniform(0.15, 0.4))]
    count = int(rng.integers(8, 16))
    while len(placed) < count:
        for _ in range(MAX_PLACEMENT_TRIES):
            parent_along, parent_lateral, parent_radius = placed[int(rng.integers(len(placed)))]
            radius, gap = rng.uniform(0.15, 0.4), rng.uniform(0.5, 2.0)
            angle = rng.uniform(-math.pi, math.pi)
            along = parent_along + (parent_radius + radius + gap) * math.cos(angle)
            lateral = parent_lateral + (parent_radius + radius + gap) * math.sin(angle)
            if (0.15 * length <= along <= 0.85 * length and abs(lateral) <= 3.0
                    and _ends_clear(frame, along, lateral, radius, footprint)
                    and all(math.hypot(along - a, lateral - b) - radius - r >= 0.5 - 1e-9
                            for a, b, r in placed)):
                placed.append((along, lateral, radius))
                break
        else:
            return False
    for along, lateral, radius in placed:
        layout.add_static(_cylinder(frame, along, lateral, radius))
    return _add_movers(rng, layout, int(rng.integers(1, 4)), lambda: _crossing(rng, frame))


def _crossing(rng, frame):
    """Draw the ends of a sweep across the route, tilted up to 45 deg from its normal."""
    along = rng.uniform(0.25, 0.75) * frame.length
    lateral = rng.uniform(-1.0, 1.0)
    half = rng.uniform(1.5, 3.0)
    tilt = rng.uniform(-math.pi / 4, math.pi / 4)
    offset = (half * math.sin(tilt), half * math.cos(tilt))
    ends = [(along - offset[0], lateral - offset[1]), (along + offset[0], lateral + offset[1])]
    return ends[::-1] if rng.random() < 0.5 else ends


def _add_movers(rng, layout, count, draw_ends, radii=(0.15, 0.3), speeds=(0.1, 0.5)):
    """Place ``count`` shuttling cylinders on sweeps from ``draw_ends``; False if one fails."""
    for _ in range(count):
        for _ in range(MAX_PLACEMENT_TRIES):
            ends = draw_ends()
            if layout.try_mover(_mover(layout.frame, ends, rng.uniform(*radii),
                                       rng.uniform(*speeds))):
                break
        else:
            return False
    return True


def _walls(rng, layout):
    """Build one or two walls across the route, tilted up to 15 deg, with 1-2 doors each."""
    frame, length = layout.frame, layout.frame.length
    half_width = 4.0
    layout.half_width = half_width
    positions = ([rng.uniform(0.35, 0.65) * length] if rng.random() < 0.5
                 else [rng.uniform(0.25, 0.4) * length, rng.uniform(0.6, 0.75) * length])
    for position in positions:
        tilt = rng.uniform(-math.radians(15.0), math.radians(15.0))
        thickness = rng.uniform(0.1, 0.3)
        # The wall runs 0.5 m beyond the arena on both sides, so a route must use a door.
        half_span = (half_width + 0.5) / math.cos(tilt)
        door_limit = (half_width - 0.5) / math.cos(tilt)
        doors = _doors(rng, int(rng.integers(1, 3)), door_limit)
        if doors is None:
            return False
        edges = [-half_span] + [e for centre, width in doors
                                for e in (centre - width / 2, centre + width / 2)] + [half_span]
        for low, high in zip(edges[::2], edges[1::2]):
            middle = 0.5 * (low + high)
            layout.add_static(_box(frame, position - middle * math.sin(tilt),
                                   middle * math.cos(tilt), high - low, thickness,
                                   tilt + math.pi / 2))
    return True


def _doors(rng, count, limit):
    """Door (centre, width) pairs along a wall, inside ``+-limit``, >= 1 m of wall apart."""
    for _ in range(MAX_PLACEMENT_TRIES):
        widths = rng.uniform(0.6, 1.5, size=count)
        centres = [rng.uniform(-limit + w / 2, limit - w / 2) for w in widths]
        doors = sorted(zip(centres, widths))
        if all(b[0] - b[1] / 2 - (a[0] + a[1] / 2) >= 1.0 for a, b in zip(doors, doors[1:])):
            return doors
    return None


def _traps(rng, layout):
    """Build a U trap or dead end open toward the robot before the goal, 0-3 cylinders."""
    frame, footprint, length = layout.frame, layout.footprint, layout.frame.length
    if rng.random() < 0.5:
        width, depth = rng.uniform(1.2, 2.5), rng.uniform(1.0, 2.0)
    else:
        width, depth = rng.uniform(0.8, 1.4), rng.uniform(2.5, 4.5)
    thickness = rng.uniform(0.1, 0.2)
    # Inner face of the closed end, 1.2-2.5 m before the goal; the U's axis is off the route
    # by at most a quarter of its width, so driving straight enters it.
    bottom = length - rng.uniform(1.2, 2.5)
    centre = rng.uniform(-0.25, 0.25) * width
    layout.half_width = abs(centre) + width / 2 + thickness + 3.0
    for side in (-1.0, 1.0):
        layout.add_static(_box(frame, bottom - depth / 2,
                               centre + side * (width + thickness) / 2, depth, thickness))
    layout.add_static(_box(frame, bottom + thickness / 2, centre, thickness,
                           width + 2 * thickness))
    last = bottom - depth - 1.0
    for _ in range(int(rng.integers(0, 4))):
        for _ in range(MAX_PLACEMENT_TRIES):
            radius = rng.uniform(0.2, 0.4)
            along, lateral = rng.uniform(0.15 * length, max(last, 0.15 * length)), rng.uniform(
                -2.5, 2.5)
            if (_ends_clear(frame, along, lateral, radius, footprint)
                    and layout.static_clearance(along, lateral) - radius >= 0.3):
                layout.add_static(_cylinder(frame, along, lateral, radius))
                break
    return True


def _corridors(rng, layout):
    """Build a corridor along the route with 1-2 oncoming movers shuttling along one side."""
    frame, footprint, length = layout.frame, layout.footprint, layout.frame.length
    width = rng.uniform(1.6, 2.6)
    corridor = rng.uniform(4.0, min(8.0, length - 5.0))
    thickness = rng.uniform(0.1, 0.25)
    entry = rng.uniform(2.5, length - 2.5 - corridor)
    # The route is checked inside the corridor's width, so it must pass the movers.
    layout.half_width = width / 2
    for side in (-1.0, 1.0):
        layout.add_static(_box(frame, entry + corridor / 2, side * (width + thickness) / 2,
                               corridor, thickness))
    # Movers keep to the lanes on one side; the other side stays passable.
    side = 1.0 if rng.random() < 0.5 else -1.0
    passing = 2.0 * (footprint + ROUTE_MARGIN) + 3.0 * GRID_CELL
    radii = rng.uniform(0.15, 0.3, size=int(rng.integers(1, 3)))
    # Lane offsets toward the movers' wall: the inner lane leaves ``passing`` to the far wall,
    # the outer one keeps MOVER_GAP (plus the sampling step) from its own wall.
    inner_low = max(0.0, passing + radii[0] - width / 2)
    outer_high = width / 2 - radii[-1] - MOVER_GAP - SWEEP_STEP
    if len(radii) == 2 and outer_high - inner_low < radii.sum() + MOVER_GAP:
        radii = radii[:1]  # too narrow for two lanes
        outer_high = width / 2 - radii[0] - MOVER_GAP - SWEEP_STEP
    separation = radii.sum() + MOVER_GAP if len(radii) == 2 else 0.0
    offsets = [rng.uniform(inner_low, outer_high - separation)]
    if len(radii) == 2:
        offsets.append(rng.uniform(offsets[0] + separation, outer_high))
    for radius, offset in zip(radii, offsets):
        for _ in range(MAX_PLACEMENT_TRIES):
            # Far end first: every mover starts by driving toward the robot.
            ends = [(entry + corridor + rng.uniform(-1.0, 0.5), side * offset),
                    (entry + rng.uniform(-0.5, 1.0), side * offset)]
            if layout.try_mover(_mover(frame, ends, radius, rng.uniform(0.2, 0.6))):
                break
        else:
            return False
    return True


def _crowds(rng, layout):
    """Build a disc of 5-10 static and 2-5 shuttling cylinders across the route."""
    frame, footprint, length = layout.frame, layout.footprint, layout.frame.length
    radius_crowd = rng.uniform(1.5, 3.0)
    centre = (rng.uniform(0.4, 0.6) * length, rng.uniform(-1.0, 1.0))
    layout.half_width = abs(centre[1]) + radius_crowd + 2.0

    def in_disc():
        distance, angle = radius_crowd * math.sqrt(rng.random()), rng.uniform(-math.pi, math.pi)
        return centre[0] + distance * math.cos(angle), centre[1] + distance * math.sin(angle)

    placed = []
    for _ in range(int(rng.integers(5, 11))):
        for _ in range(MAX_PLACEMENT_TRIES):
            radius = rng.uniform(0.15, 0.35)
            along, lateral = in_disc()
            if (_ends_clear(frame, along, lateral, radius, footprint)
                    and all(math.hypot(along - a, lateral - b) - radius - r >= 0.3
                            for a, b, r in placed)):
                placed.append((along, lateral, radius))
                break
        else:
            return False
    for along, lateral, radius in placed:
        layout.add_static(_cylinder(frame, along, lateral, radius))

    def shuttle():
        along, lateral = in_disc()
        half, angle = rng.uniform(0.5, 2.0), rng.uniform(-math.pi, math.pi)
        return [(along - half * math.cos(angle), lateral - half * math.sin(angle)),
                (along + half * math.cos(angle), lateral + half * math.sin(angle))]

    return _add_movers(rng, layout, int(rng.integers(2, 6)), shuttle)


BUILDERS = {'clutter': _clutter, 'walls': _walls, 'traps': _traps, 'corridors': _corridors,
            'crowds': _crowds}


def _stopped_movers_block(layout, arena, clearance):
    """Tell whether a mover stopped on its lane (at ``FROZEN_STEP`` spacing) cuts the route."""
    statics = [o for o in layout.obstacles if 'waypoints' not in o]
    for mover in (o for o in layout.world().obstacles if o.is_dynamic):
        for stop in sweep_points(mover, FROZEN_STEP):
            frozen = _Layout(layout.frame, layout.footprint)
            frozen.obstacles = statics + [{'shape': 'cylinder', 'radius': mover.radius,
                                           'position': [float(v) for v in stop]}]
            if not shortest_route(frozen.world(), arena, clearance).exists:
                return True
    return False


def generate(family, index, seed=0):
    """Draw world ``index`` of ``seed`` in a structured ``family`` (not ``random``).

    Draws are repeated from the same random stream until every construction rule holds (module
    docstring), so the world depends only on ``(family, seed, index)``.

    Parameters
    ----------
    family : str
        One of ``FAMILIES`` except ``random``.
    index : int
        Index of the world within the campaign (>= 0).
    seed : int
        Campaign seed.

    Returns
    -------
    GeneratedWorld

    Raises
    ------
    ValueError
        For an unknown family.
    RuntimeError
        If no draw met the rules in ``MAX_WORLD_TRIES`` (a generator bug, not bad luck).
    """
    if family not in BUILDERS:
        raise ValueError(f'unknown world family {family!r}: use one of {", ".join(BUILDERS)}')
    rng = np.random.default_rng([int(seed), int(index), zlib.crc32(family.encode())])
    footprint = MODELS[MODEL].footprint_radius
    nominal = PRESETS[PRESET]['nominal_speed']
    name = f'{family}_{seed}_{index:03d}'
    # Drawn once per world, before any layout, so that resampling cannot bias it.
    sensor = ({'type': 'vlp16'} if rng.random() < DEFAULT_RANGE_MIN_SHARE
              else {'type': 'vlp16', 'range_min': 0.1})
    for _ in range(MAX_WORLD_TRIES):
        length = rng.uniform(10.0, 16.0)
        heading = rng.uniform(-math.pi, math.pi)
        start = -0.5 * length * np.array([math.cos(heading), math.sin(heading)])
        layout = _Layout(RouteFrame(start, heading, length), footprint)
        if not BUILDERS[family](rng, layout):
            continue
        world = layout.world(name)
        arena = Arena(layout.frame, layout.half_width)
        clearance = footprint + ROUTE_MARGIN
        if construction_faults(world, footprint):
            continue
        route = shortest_route(world, arena, clearance)
        if not route.exists:
            continue
        if family == 'corridors' and _stopped_movers_block(layout, arena, clearance):
            continue
        data = _world_data(name, layout.frame, sensor,
                           round(float(3.0 * route.length / nominal + 20.0), 1),
                           layout.obstacles)
        world_from_dict(data, source=f'generated world {name}')
        return GeneratedWorld(data, arena, route)
    raise RuntimeError(f'{name}: no draw met the construction rules in {MAX_WORLD_TRIES} tries')


def world_dict(family, index, seed=0):
    """Return world ``index`` of ``seed`` in ``family`` as a world mapping (see the schema)."""
    if family == 'random':
        return random_world_dict(index, seed)
    return generate(family, index, seed).data


def write_worlds(family, count, seed, out_dir):
    """Generate, validate and write ``count`` worlds of ``family`` as YAML; return their paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for index in range(count):
        data = world_dict(family, index, seed)
        world_from_dict(data, source=f'generated world {data["name"]}')
        path = out_dir / f'{data["name"]}.yaml'
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        paths.append(path)
    return paths


def write_random_worlds(count, seed, out_dir):
    """Write ``count`` worlds of the ``random`` family (see :func:`write_worlds`)."""
    return write_worlds('random', count, seed, out_dir)


def parse_family_spec(spec):
    """Parse ``<family>:N=<count>[,seed=S]`` into ``(family, count, seed)``.

    Raises
    ------
    ValueError
        Naming the accepted form and the families, for an unknown family or option, a missing,
        repeated or non-integer count or seed, or a count below 1.
    """
    family, _, options_text = spec.partition(':')
    families = f'families: {", ".join(FAMILIES)}'
    if family not in FAMILIES:
        raise ValueError(f'unknown world family {family!r} in {spec!r}: use '
                         f'<family>:N=<count>[,seed=S]; {families}')
    usage = f'use {family}:N=<count>[,seed=S]; {families}'
    options = {}
    for item in options_text.split(','):
        key, equals, value = item.partition('=')
        if not equals or key not in ('N', 'seed') or key in options:
            raise ValueError(f'bad world spec {spec!r} (option {item!r}): {usage}')
        try:
            options[key] = int(value)
        except ValueError:
            raise ValueError(f'bad world spec {spec!r}: {key} must be an integer; '
                             f'{usage}') from None
    if options.get('N', 0) < 1:
        raise ValueError(f'bad world spec {spec!r}: N=<count> >= 1 is required; {usage}')
    return family, options['N'], options.get('seed', 0)


def main(argv=None):
    """Write worlds of one family for inspection; returns the exit code."""
    parser = argparse.ArgumentParser(prog='worldgen', description=__doc__.split('\n')[0])
    parser.add_argument('--family', choices=FAMILIES, required=True)
    parser.add_argument('--count', type=int, default=4)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--out', type=Path, required=True, help='directory for the YAML files')
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    if args.count < 1:
        parser.error('--count must be at least 1')
    for path in write_worlds(args.family, args.count, args.seed, args.out):
        print(path)
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""Grid path planner and path follower: a nominal controller that does not deadlock at walls.

The go-to-goal nominal (:mod:`dlgp_cbf_ros.control.nominal`) pulls the leading point straight at
the goal; behind a wall across the route the safety filter then holds it on the barrier's
boundary, a stable equilibrium (Reis, Aguiar and Tabuada, IEEE L-CSS 2021). This nominal plans a
path around what the map holds and follows it; the safety filter stays in front of it unchanged.

Planning, on an occupancy grid axis-aligned with ``odom`` (``nav_msgs/OccupancyGrid``
conventions, :class:`dlgp_cbf_ros.perception.grid.GridGeometry`):

- cells with a value >= ``occupied_threshold`` are occupied; everything else, unknown included,
  is free;
- the clearance of a cell is the distance from its centre to the nearest occupied cell centre
  minus half a cell (an obstacle may lie anywhere in its cell), from ``scipy.ndimage``'s exact
  Euclidean distance transform;
- cells with clearance < ``footprint_radius + margin`` are blocked (the map inflated by the
  footprint and the margin); free cells closer than ``clearance_distance`` beyond that cost up to
  twice as much per metre (linear ramp), so that paths keep off obstacles where there is room;
- Dijkstra's algorithm (``scipy.sparse.csgraph.dijkstra``) runs from the robot's cell over the
  8-connected grid, an edge costing its length times the cost of the cell it enters;
- a goal inside the grid is the target cell; a path to a goal outside it (the grid is local)
  leaves through the edge cell minimising path cost + straight-line distance to the goal (the
  unknown beyond the edge counts as free);
- hysteresis: cells within one cell of the previous path cost ``1 / (1 + hysteresis)`` of their
  cost, so the previous route is kept while it stays collision-free (a blocked cell stays
  blocked) and at most about ``hysteresis`` longer than the best new one: two routes of nearly
  equal cost (the two sides of a wall) do not alternate from one replan to the next;
- route tolerance: cells within one cell of the previous path stay passable with up to
  ``route_tolerance`` less clearance than footprint + margin. A door about as wide as the
  inflated footprint is open or closed by the clearance of one cell at its narrowest, which the
  map's rounding flips by a fraction of a cell as the viewpoint changes (a jamb's corner cell is
  hit from one place and seen through from the next); without the tolerance the planner then
  turns the robot away from the door it approaches and back to it once it has left, a cycle
  that lasts until the time limit (``walls_0_072``);
- own cell: with ``own_cell_free`` the robot's own cell is free whatever the map says there
  (the robot stands on it): a round outline's cell the memory stored under the robot otherwise
  leaves it without a path for as long as it is remembered (``corridors_0_040``, 61 s). The
  escape below then applies as to any robot beside occupied cells;
- if the robot stands on a blocked cell (closer than footprint + margin: a mover came close, the
  safety filter let it in), its cell and the blocked cells around it (within footprint + margin
  of it, joined to it along cell sides, none touching an occupied cell along a side) are
  passable at ``ESCAPE_COST`` times the cost, so the path first leaves the inflation by the
  shortest way; on or beside an occupied cell, or with the goal blocked or unreachable, there
  is no path. With ``escape_beside_occupied`` a robot beside an occupied cell (not on one)
  escapes too: a robot the filter let stop 0.05-0.1 m from a wall otherwise has no path until
  it moves, and the controller stops it. That stop is a backstop for a filter that does not
  keep off walls (MPC-DCBF's barrier has no walls; the paper's DLGP-CBF is in its relaxed
  regime there), not for DLGP-CBF+, whose configuration turns the escape on.

Moving obstacles: the map holds a mover where it is now, so a path around it tends to lead into
its way; :func:`clear_moving_obstacles` frees the cells of tracked obstacles that move, which the
safety filter handles (as it does with the go-to-goal), and the planner plans around the rest.
:func:`moving_obstacle_zones` marks instead the band around each mover that a barrier with a
mover headway keeps the robot out of; its cells cost ``MOVER_ZONE_COST`` times more, so routes
keep out of it where they can.

Following: the carrot is the point ``lookahead`` ahead, along the path, of the leading point's
projection on it; u_nom points from the leading point to the carrot, with the go-to-goal
controller's speed law (``nominal_speed``, slow-down and stop near the goal), so once the carrot
is the goal the command equals the go-to-goal command.
"""

from dataclasses import dataclass
import math

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_array
from scipy.sparse.csgraph import dijkstra

from dlgp_cbf_ros.control.nominal import NominalCommand
from dlgp_cbf_ros.perception.grid import GridGeometry
from dlgp_cbf_ros.validation import finite_array

# Nominal controllers of the controller node: the paper's go-to-goal, or this planner.
NOMINALS = ('goal', 'planner')
PLANNED = 'planned'
NO_PATH = 'no_path'
# Per-metre cost factor of the blocked cells the robot may leave through (module docstring): high
# enough that the path leaves the inflation by the shortest way, finite so that it can.
ESCAPE_COST = 10.0
# Escape cells have more clearance than this many cells: none touches an occupied cell along a
# side (clearance 0.5 cell), so a diagonal step between two of them cannot cross a line of
# occupied cells.
ESCAPE_MIN_CLEARANCE_CELLS = 0.75
# Per-metre cost factor of the cells in a mover's headway zone (moving_obstacle_zones): a route
# around a zone is taken while it is at most about this many times longer than its part inside
# the zone; finite, so that a robot inside a zone plans its way out of it.
MOVER_ZONE_COST = 10.0
# The path of cell centres turns in 45 degree steps; a moving average over this many cells on
# each side (endpoints fixed) rounds the steps off. It moves a corner by less than a cell, inside
# the margin.
SMOOTHING_HALF_WINDOW = 2
_NEIGHBOURS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


@dataclass(frozen=True)
class PlannerSettings:
    """Inflation, costs and hysteresis of :class:`GridPlanner`.

    Attributes
    ----------
    footprint_radius : float
        Radius of the circle enclosing the robot [m], > 0.
    margin : float
        Clearance added to the footprint when inflating [m], >= 0.
    clearance_distance : float
        Width of the band beyond the inflation where cells cost more, up to twice at the
        inflation boundary [m], >= 0 (0: no extra cost).
    occupied_threshold : int
        Cells with a value >= this are occupied, in [1, 100].
    hysteresis : float
        The previous route is kept while it is at most about this fraction longer than the
        best new one, >= 0 (0: always take the best).
    escape_beside_occupied : bool
        A robot on a blocked cell beside an occupied one also escapes the inflation (module
        docstring); False: it has no path, and the controller stops it.
    route_tolerance : float
        Clearance below footprint + margin that the cells along the previous route may have and
        stay passable [m], in [0, margin] (module docstring; 0: off).
    own_cell_free : bool
        The robot's own cell counts as free: the robot stands on it, so an occupied value there
        is a wrong memory (module docstring); the safety filter still has the cell. False: the
        robot has no path while it stands on an occupied cell.
    """

    footprint_radius: float = 0.124
    margin: float = 0.1
    clearance_distance: float = 0.3
    occupied_threshold: int = 50
    hysteresis: float = 0.25
    escape_beside_occupied: bool = False
    route_tolerance: float = 0.0
    own_cell_free: bool = False

    def __post_init__(self):
        """Check ranges."""
        for name in ('footprint_radius', 'margin', 'clearance_distance', 'hysteresis',
                     'route_tolerance'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'{name} must be finite and >= 0, got {value}')
        if self.footprint_radius <= 0.0:
            raise ValueError(f'footprint_radius must be positive, got {self.footprint_radius}')
        if self.route_tolerance > self.margin:
            raise ValueError(f'route_tolerance {self.route_tolerance} exceeds margin '
                             f'{self.margin}: the route would reach within the footprint')
        if not 1 <= self.occupied_threshold <= 100:
            raise ValueError(f'occupied_threshold must be in [1, 100], got '
                             f'{self.occupied_threshold}')

    @property
    def inflation_radius(self):
        """Footprint plus margin [m]: cells with less clearance are blocked."""
        return self.footprint_radius + self.margin


@dataclass(frozen=True)
class Plan:
    """Result of one :meth:`GridPlanner.plan` call.

    Attributes
    ----------
    status : str
        ``planned`` or ``no_path``.
    reason : str
        Why there is no path, or what the path ends at.
    path : numpy.ndarray, shape (K, 2)
        Waypoints in odom from the robot position [m]; empty (0, 2) without a path.
    reaches_goal : bool
        The path ends at the goal (False: it ends where the goal leaves the grid).
    cost : float
        Search cost of the path (cost-weighted length, hysteresis discount included) plus the
        straight-line distance left to the goal [m]; inf without a path.
    """

    status: str
    reason: str
    path: np.ndarray
    reaches_goal: bool
    cost: float

    @property
    def found(self):
        """True when there is a path to follow."""
        return self.status == PLANNED


def grid_structure(height, width, resolution):
    """CSR pattern of the 8-connected grid graph, rows = source cell, row-major cell indices.

    Returns
    -------
    indptr : numpy.ndarray, shape (height * width + 1,)
    indices : numpy.ndarray, shape (E,)
        Target cell of each edge.
    lengths : numpy.ndarray, shape (E,)
        Edge lengths [m] (resolution or resolution * sqrt 2).
    """
    cells = np.arange(height * width).reshape(height, width)
    sources, targets, lengths = [], [], []
    for d_row, d_col in _NEIGHBOURS:
        rows = slice(max(0, -d_row), height - max(0, d_row))
        cols = slice(max(0, -d_col), width - max(0, d_col))
        source = cells[rows, cols].ravel()
        sources.append(source)
        targets.append(source + d_row * width + d_col)
        lengths.append(np.full(source.size, resolution * math.hypot(d_row, d_col)))
    sources, targets, lengths = (np.concatenate(a) for a in (sources, targets, lengths))
    order = np.lexsort((targets, sources))
    indptr = np.zeros(height * width + 1, dtype=np.int64)
    np.cumsum(np.bincount(sources, minlength=height * width), out=indptr[1:])
    return indptr, targets[order].astype(np.int32), lengths[order]


def polyline_cells(points, geometry):
    """Row-major indices of the grid cells a polyline passes through (inside the grid).

    Parameters
    ----------
    points : numpy.ndarray, shape (K, 2)
        Polyline vertices in odom [m].
    geometry : GridGeometry

    Returns
    -------
    numpy.ndarray of int64
        Unique flat cell indices.
    """
    if len(points) == 0:
        return np.empty(0, dtype=np.int64)
    segments = np.diff(points, axis=0)
    # Samples every half cell or closer on each segment, so that no crossed cell is skipped.
    counts = np.maximum(1, np.ceil(np.hypot(*segments.T) / (0.5 * geometry.resolution)))
    counts = counts.astype(np.int64)
    segment = np.repeat(np.arange(len(segments)), counts)
    steps = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts) + 1
    fractions = (steps / counts[segment])[:, None]
    samples = np.vstack([points[:1], points[segment] + fractions * segments[segment]])
    rows, cols, inside = geometry.cell_of(samples)
    return np.unique(rows[inside] * geometry.width + cols[inside])


def smooth_path(points):
    """Average each point with ``SMOOTHING_HALF_WINDOW`` neighbours per side, endpoints fixed.

    Parameters
    ----------
    points : numpy.ndarray, shape (K, 2)
        [m].

    Returns
    -------
    numpy.ndarray, shape (K, 2)
    """
    half = min(SMOOTHING_HALF_WINDOW, (len(points) - 1) // 2)
    if half < 1:
        return points.copy()
    padded = np.vstack([np.repeat(points[:1], half, axis=0), points,
                        np.repeat(points[-1:], half, axis=0)])
    kernel = np.full(2 * half + 1, 1.0 / (2 * half + 1))
    smoothed = np.column_stack([np.convolve(padded[:, axis], kernel, mode='valid')
                                for axis in range(2)])
    smoothed[0], smoothed[-1] = points[0], points[-1]
    return smoothed


class GridPlanner:
    """Dijkstra planner on an inflated occupancy grid, with route hysteresis (module docstring).

    Parameters
    ----------
    settings : PlannerSettings
    """

    def __init__(self, settings=PlannerSettings()):
        self.settings = settings
        self._graphs = {}           # (height, width, resolution) -> csr_array, data overwritten
        self._lengths = {}
        self._edges = {}            # (height, width) -> flat indices of the outermost cells
        self.previous_path = None   # (K, 2) odom points of the last path found

    def reset(self):
        """Forget the previous route (new goal)."""
        self.previous_path = None

    def _graph(self, height, width, resolution):
        key = (height, width, resolution)
        if key not in self._graphs:
            indptr, indices, lengths = grid_structure(height, width, resolution)
            self._graphs[key] = csr_array((lengths.copy(), indices, indptr),
                                          shape=(height * width, height * width))
            self._lengths[key] = lengths
        return self._graphs[key], self._lengths[key]

    def cell_costs(self, values, geometry, start_cell=None, route=None):
        """Per-metre cost of entering each cell (inf: blocked) and the cell clearance.

        Parameters
        ----------
        values : numpy.ndarray, shape (height, width)
            Occupancy values (row = y index).
        geometry : GridGeometry
        start_cell : int, optional
            Flat index of the robot's cell: if it is blocked, opens the blocked cells around it
            (escape, module docstring).
        route : numpy.ndarray, shape (height * width,), bool, optional
            Cells along the previous route, passable down to ``route_tolerance`` less clearance.

        Returns
        -------
        cost : numpy.ndarray, shape (height * width,)
            >= 1 on free cells, ``ESCAPE_COST`` times that on escape cells, inf if blocked.
        clearance : numpy.ndarray, shape (height * width,)
            [m], inf when nothing is occupied.
        """
        settings = self.settings
        occupied = values >= settings.occupied_threshold
        if settings.own_cell_free and start_cell is not None:
            occupied.flat[start_cell] = False
        if occupied.any():
            clearance = (ndimage.distance_transform_edt(~occupied).ravel()
                         * geometry.resolution - 0.5 * geometry.resolution)
        else:
            clearance = np.full(values.size, math.inf)
        inflation = settings.inflation_radius
        cost = np.ones(values.size)
        if settings.clearance_distance > 0.0:
            cost += np.clip(1.0 - (clearance - inflation) / settings.clearance_distance,
                            0.0, 1.0)
        blocked = clearance < inflation
        if route is not None and settings.route_tolerance > 0.0:
            blocked &= ~(route & (clearance >= inflation - settings.route_tolerance))
        resolution = geometry.resolution
        escape_floor = ESCAPE_MIN_CLEARANCE_CELLS * resolution
        if (start_cell is not None and blocked[start_cell] and not occupied.flat[start_cell]
                and (settings.escape_beside_occupied or clearance[start_cell] > escape_floor)):
            rows, cols = np.divmod(np.arange(values.size), geometry.width)
            start_row, start_col = divmod(start_cell, geometry.width)
            near = (np.hypot(rows - start_row, cols - start_col) * resolution
                    <= inflation + resolution)
            zone = blocked & near & (clearance > escape_floor)
            # The robot's own cell, even beside an occupied one: the robot stands there. A step
            # out of it cannot slip between two occupied cells, since an escape cell touches
            # none along a side.
            zone[start_cell] = True
            # ndimage.label's default structure joins cells along sides only.
            labels, _ = ndimage.label(zone.reshape(values.shape))
            escape = labels.ravel() == labels.ravel()[start_cell]
            cost[escape] *= ESCAPE_COST
            blocked &= ~escape
        cost[blocked] = math.inf
        return cost, clearance

    def plan(self, values, geometry, start, goal, zones=None):
        """Plan from ``start`` toward ``goal`` on the grid.

        Parameters
        ----------
        values : array_like, shape (height, width)
            Occupancy values, ``nav_msgs/OccupancyGrid`` data reshaped (row = y index);
            -1 (unknown) and anything below the threshold count as free.
        geometry : GridGeometry
            Placement of the grid in odom.
        start : array_like, shape (2,)
            Robot position in odom [m].
        goal : array_like, shape (2,)
            Goal in odom [m].
        zones : numpy.ndarray, shape (height, width), bool, optional
            Cells that cost ``MOVER_ZONE_COST`` times more (:func:`moving_obstacle_zones`).

        Returns
        -------
        Plan

        Raises
        ------
        ValueError
            If shapes disagree or an input is not finite.
        """
        values = np.asarray(values)
        if values.shape != (geometry.height, geometry.width) or values.size == 0:
            raise ValueError(f'grid values have shape {values.shape}, geometry says '
                             f'{(geometry.height, geometry.width)}')
        start = finite_array(start, (2,), 'start')
        goal = finite_array(goal, (2,), 'goal')
        width = geometry.width
        start_row, start_col, start_inside = geometry.cell_of(start[None, :])
        if not start_inside[0]:
            return self._no_path('the robot is outside the map')
        start_cell = int(start_row[0] * width + start_col[0])
        route = None
        if self.previous_path is not None and (self.settings.hysteresis > 0.0
                                               or self.settings.route_tolerance > 0.0):
            route = np.zeros(values.size, dtype=bool)
            route[polyline_cells(self.previous_path, geometry)] = True
            route = ndimage.binary_dilation(route.reshape(values.shape),
                                            structure=np.ones((3, 3), dtype=bool)).ravel()
        cost, clearance = self.cell_costs(values, geometry, start_cell, route)
        if zones is not None:
            if np.shape(zones) != values.shape:
                raise ValueError(f'zones have shape {np.shape(zones)}, the grid {values.shape}')
            cost[np.asarray(zones, dtype=bool).ravel()] *= MOVER_ZONE_COST
        if not math.isfinite(cost[start_cell]):
            return self._no_path("the robot's cell is occupied or touches an occupied cell")
        if route is not None and self.settings.hysteresis > 0.0:
            cost[route] /= 1.0 + self.settings.hysteresis
        graph, lengths = self._graph(geometry.height, width, geometry.resolution)
        # An edge costs its length times the cost of the cell it enters; an infinite weight is
        # never relaxed by Dijkstra, so blocked cells are unreachable.
        np.multiply(lengths, cost[graph.indices], out=graph.data)
        distances, predecessors = dijkstra(graph, indices=start_cell, return_predecessors=True)
        goal_row, goal_col, goal_inside = geometry.cell_of(goal[None, :])
        if goal_inside[0]:
            target = int(goal_row[0] * width + goal_col[0])
            if not math.isfinite(cost[target]):
                return self._no_path('the goal is inside the inflated obstacles')
            if not math.isfinite(distances[target]):
                return self._no_path('the goal is not reachable on the map')
            total = float(distances[target])
        else:
            # A path to a goal off the map leaves it through an edge cell; beyond, the map is
            # unknown (free): the straight line is the estimate of the rest.
            edge = self._edge_cells(geometry.height, width)
            totals = distances[edge] + np.hypot(*(goal - geometry.centres(edge)).T)
            best = int(np.argmin(totals))
            if not math.isfinite(totals[best]):
                return self._no_path('no edge cell of the map is reachable (the goal is off '
                                     'the map)')
            target, total = int(edge[best]), float(totals[best])
        cells = [target]
        while cells[-1] != start_cell:
            cells.append(int(predecessors[cells[-1]]))
        points = geometry.centres(np.array(cells[::-1]))
        points[0] = start
        if goal_inside[0]:
            points[-1] = goal
        path = smooth_path(points)
        self.previous_path = path
        reason = 'path to the goal' if goal_inside[0] else 'path toward the goal off the map'
        return Plan(PLANNED, reason, path, bool(goal_inside[0]), total)

    def _edge_cells(self, height, width):
        key = (height, width)
        if key not in self._edges:
            cells = np.arange(height * width).reshape(height, width)
            ring = np.ones((height, width), dtype=bool)
            ring[1:-1, 1:-1] = False
            self._edges[key] = cells[ring]
        return self._edges[key]

    def _no_path(self, reason):
        self.previous_path = None
        return Plan(NO_PATH, reason, np.empty((0, 2)), False, math.inf)


def project_on_path(path, point):
    """Arc length [m] of the point of ``path`` nearest to ``point``.

    Parameters
    ----------
    path : numpy.ndarray, shape (K, 2), K >= 1
        [m].
    point : numpy.ndarray, shape (2,)
        [m].
    """
    if len(path) == 1:
        return 0.0
    starts, segments = path[:-1], np.diff(path, axis=0)
    lengths = np.hypot(*segments.T)
    squared = np.maximum(lengths ** 2, 1e-18)
    fractions = np.clip(((point - starts) * segments).sum(axis=1) / squared, 0.0, 1.0)
    nearest = starts + fractions[:, None] * segments
    index = int(np.argmin(np.hypot(*(point - nearest).T)))
    return float(np.sum(lengths[:index]) + fractions[index] * lengths[index])


def point_at(path, arc_length):
    """Point of ``path`` (K, 2) at ``arc_length`` [m] from its start, clipped to its ends."""
    if len(path) == 1:
        return path[0].copy()
    lengths = np.hypot(*np.diff(path, axis=0).T)
    ends = np.cumsum(lengths)
    if arc_length >= ends[-1]:
        return path[-1].copy()
    index = int(np.searchsorted(ends, max(arc_length, 0.0), side='right'))
    before = ends[index] - lengths[index]
    fraction = (arc_length - before) / lengths[index] if lengths[index] > 0.0 else 0.0
    return path[index] + fraction * (path[index + 1] - path[index])


def follow_path(path, point, goal, lookahead, go_to_goal):
    """Nominal velocity of the leading point along ``path`` (carrot ``lookahead`` ahead).

    Parameters
    ----------
    path : numpy.ndarray, shape (K, 2), K >= 1
        Planned path in odom [m].
    point : array_like, shape (2,)
        Leading point [m].
    goal : array_like, shape (2,)
        Goal [m]; the speed follows the go-to-goal law on the distance to it.
    lookahead : float
        Carrot distance along the path [m], > 0.
    go_to_goal : dlgp_cbf_ros.control.nominal.GoToGoal
        Supplies the speed law (nominal speed, slow-down, tolerance).

    Returns
    -------
    NominalCommand
        ``u`` toward the carrot [m/s]; ``distance_to_goal`` and ``reached`` as go-to-goal's.

    Raises
    ------
    ValueError
        On an empty or non-finite path, or a non-positive lookahead.
    """
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[1] != 2 or len(path) == 0 or not np.all(np.isfinite(path)):
        raise ValueError(f'path must be a finite (K >= 1, 2) array, got shape {path.shape}')
    if not (math.isfinite(lookahead) and lookahead > 0.0):
        raise ValueError(f'lookahead must be positive and finite, got {lookahead}')
    direct = go_to_goal.command(point, goal)
    if direct.reached:
        return direct
    point = np.asarray(point, dtype=float)
    carrot = point_at(path, project_on_path(path, point) + lookahead)
    offset = carrot - point
    distance = float(np.hypot(*offset))
    if distance <= 1e-9:
        return NominalCommand(np.zeros(2), direct.distance_to_goal, False)
    speed = float(np.hypot(*direct.u))
    return NominalCommand(speed * offset / distance, direct.distance_to_goal, False)


def clear_moving_obstacles(values, geometry, tracks, min_speed):
    """Copy of ``values`` with the cells of tracked obstacles moving at >= ``min_speed`` freed.

    Parameters
    ----------
    values : numpy.ndarray, shape (height, width)
        Occupancy values (row = y index).
    geometry : GridGeometry
    tracks : array_like, shape (M, >= 7)
        Tracked ellipses, columns ``x, y, a, b, theta, vx, vy`` first (those of
        ``tracked_obstacles``) [m, m, m, m, rad, m/s, m/s].
    min_speed : float
        Tracks at least this fast are cleared [m/s], > 0.

    Returns
    -------
    numpy.ndarray, shape (height, width)
        The values with every cell whose centre lies inside a moving ellipse grown by one cell
        set to 0.
    """
    if not (math.isfinite(min_speed) and min_speed > 0.0):
        raise ValueError(f'min_speed must be positive, got {min_speed}')
    cleared = np.array(values, copy=True)
    tracks = _track_array(tracks)
    moving = tracks[np.hypot(tracks[:, 5], tracks[:, 6]) >= min_speed]
    for x, y, a, b, theta in moving[:, :5]:
        _ellipse_cells(cleared, geometry, x, y, a + geometry.resolution,
                       b + geometry.resolution, theta, 0)
    return cleared


def moving_obstacle_zones(geometry, tracks, headway, inflation):
    """Cells where a robot centre is nearer a mover than ``headway`` seconds of its motion.

    The DLGP-CBF+ barrier lowers a moving cluster's h by ``plus_mover_headway`` times its speed
    (:mod:`dlgp_cbf_ros.barrier.dlgp_cbf_plus`), so the safety filter keeps the robot that much
    further from a mover, in every direction. A path planned through that band leads the robot
    where the filter will push it back: in a corridor a mover walks along, the robot retreats in
    front of it the corridor's length. The zones tell the planner where that band is
    (:meth:`GridPlanner.plan`, ``zones``).

    Parameters
    ----------
    geometry : GridGeometry
    tracks : array_like, shape (M, >= 7)
        Tracked ellipses, columns ``x, y, a, b, theta, vx, vy`` first [m, m, m, m, rad, m/s,
        m/s].
    headway : float
        Seconds of each mover's motion to keep between it and the robot's footprint [s], > 0.
    inflation : float
        Footprint radius plus margin [m], >= 0.

    Returns
    -------
    numpy.ndarray, shape (height, width), bool
        True on the cells whose centre lies inside a track's ellipse with both semi-axes grown
        by ``inflation + headway * speed`` (it contains the ellipse's offset curve at that
        distance), for the tracks whose ``headway * speed`` is at least one cell: a thinner
        band is no wider than the map's own rounding.
    """
    if not (math.isfinite(headway) and headway > 0.0):
        raise ValueError(f'headway must be positive, got {headway}')
    if not (math.isfinite(inflation) and inflation >= 0.0):
        raise ValueError(f'inflation must be finite and >= 0, got {inflation}')
    zones = np.zeros((geometry.height, geometry.width), dtype=bool)
    tracks = _track_array(tracks)
    bands = headway * np.hypot(tracks[:, 5], tracks[:, 6])
    for (x, y, a, b, theta), band in zip(tracks[:, :5], bands):
        if band >= geometry.resolution:
            _ellipse_cells(zones, geometry, x, y, a + inflation + band, b + inflation + band,
                           theta, True)
    return zones


def _track_array(tracks):
    """``tracks`` as floats, shape (M, >= 7), (0, 7) when empty; ValueError if unusable."""
    tracks = np.asarray(tracks, dtype=float)
    if tracks.size == 0:
        return np.empty((0, 7))
    if tracks.ndim != 2 or tracks.shape[1] < 7 or not np.all(np.isfinite(tracks[:, :7])):
        raise ValueError(f'tracks must be finite with at least 7 columns, got {tracks.shape}')
    return tracks


def _ellipse_cells(grid, geometry, x, y, a, b, theta, value):
    """Set the cells of ``grid`` whose centre lies inside the ellipse to ``value`` (in place)."""
    reach = max(a, b)
    low = np.floor((np.array([x, y]) - reach - [geometry.origin_x, geometry.origin_y])
                   / geometry.resolution).astype(int)
    high = low + int(math.ceil(2.0 * reach / geometry.resolution)) + 1
    cols = np.arange(max(low[0], 0), min(high[0], geometry.width))
    rows = np.arange(max(low[1], 0), min(high[1], geometry.height))
    if len(cols) == 0 or len(rows) == 0:
        return
    dx = (geometry.origin_x + (cols[None, :] + 0.5) * geometry.resolution) - x
    dy = (geometry.origin_y + (rows[:, None] + 0.5) * geometry.resolution) - y
    along = (math.cos(theta) * dx + math.sin(theta) * dy) / a
    across = (-math.sin(theta) * dx + math.cos(theta) * dy) / b
    window = grid[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]
    window[along ** 2 + across ** 2 <= 1.0] = value


def geometry_of(resolution, origin_x, origin_y, width, height):
    """:class:`GridGeometry` of an OccupancyGrid's ``info``; ValueError if it is unusable."""
    values = (resolution, origin_x, origin_y)
    if not all(math.isfinite(v) for v in values) or resolution <= 0.0:
        raise ValueError(f'map resolution and origin must be finite, resolution > 0, got '
                         f'{values}')
    if width < 1 or height < 1:
        raise ValueError(f'map must have at least one cell, got {width} x {height}')
    return GridGeometry(float(resolution), float(origin_x), float(origin_y), int(width),
                        int(height))

"""The local perception pipeline of the paper (section III-A), one scan at a time.

scan + pose -> endpoints in ``odom`` -> obstacle grid M_o -> (memory with ``background_age``)
background/foreground cells -> DBSCAN clusters -> one measurement
per cluster (minimum bounding ellipse, or a circle for round obstacles) -> Kuhn-Munkres
association + Kalman filters -> velocity grid M_v (sparse: one velocity per occupied cell) ->
(memory on) the odom-fixed obstacle memory: remembered static cells, coasting tracks and their
cells (:mod:`~dlgp_cbf_ros.perception.memory`).
"""

from dataclasses import dataclass, field, replace
import math

import numpy as np
from scipy.optimize import linear_sum_assignment

from dlgp_cbf_ros.perception.clustering import cluster_cells, split_shared_clusters
from dlgp_cbf_ros.perception.grid import GridGeometry, occupy, robot_centred_geometry
from dlgp_cbf_ros.perception.measurement import (measure_cluster, Measurement, round_part_split,
                                                 round_parts, ShapeParams)
from dlgp_cbf_ros.perception.min_ellipse import Ellipse
from dlgp_cbf_ros.perception.memory import (cell_distances, ellipse_cells, FreeSpace,
                                            MemoryParams, ObstacleMemory, outline_cells,
                                            round_outline_cells, SEEN, trust_value)
from dlgp_cbf_ros.perception.occlusion import is_occluded
from dlgp_cbf_ros.perception.phantoms import phantom_points, unexplained_too_close
from dlgp_cbf_ros.perception.scan_projection import scan_endpoints, sensor_pose
from dlgp_cbf_ros.perception.segmentation import background_cells
from dlgp_cbf_ros.perception.silhouettes import (cut_silhouette_centre, round_silhouette_centre,
                                                 too_close_runs)
from dlgp_cbf_ros.perception.tracking import Tracker, TrackerParams
from dlgp_cbf_ros.perception.unobserved import ObservedSpace

# Hypotheses on each side of where a hidden mover was last measured (MemoryParams.hidden_lanes):
# 200 half a 0.1 m cell apart span 10 m, a 0.5 m/s mover's reach over the default 20 s
# blind_track_timeout; a longer lane has them farther apart.
MAX_LANE_STEPS = 200

CELL_POINTS = ('mean_return', 'centre')


def published_cell_points(occupancy, mode):
    """Return the points ``obstacle_cells`` reports for an Occupancy's cells, shape (N, 2).

    ``mode`` is one of :data:`CELL_POINTS`: the mean of the returns in each cell, or its centre.
    """
    return occupancy.centres if mode == 'centre' else occupancy.mean_returns


@dataclass(frozen=True)
class PerceptionParams:
    """Parameters of :class:`PerceptionPipeline` (defaults: published values where they exist).

    Attributes
    ----------
    resolution : float
        Grid cell edge [m].
    grid_size : float
        Edge of the square robot-centred grid [m].
    scan_offset : tuple of float
        LiDAR pose ``(x, y, yaw)`` in ``base_footprint`` [m, m, rad].
    cluster_eps : float
        DBSCAN radius [m].
    cluster_min_samples : int
        DBSCAN core-point count.
    max_cluster_extent : float
        Larger clusters (bounding-box diagonal) are untracked obstacles [m].
    max_cluster_cells : int
        Clusters with more cells are untracked obstacles (so are clusters cut by the grid
        edge).
    max_frame_gap : float
        A longer time between scans resets every track [s].
    occlusion_margin : float
        A cluster is partly hidden if a beam beside it is nearer by more than this, or if
        one of its returns is within this of the minimum range [m]
        (:func:`~dlgp_cbf_ros.perception.occlusion.is_occluded`).
    shape : ShapeParams
    tracker : TrackerParams
        With memory on, its ``coast_time``, ``coast_max_std`` and ``blind_coast_time`` are
        replaced by the memory's ``track_timeout``, ``track_max_std`` and
        ``blind_track_timeout``.
    memory : MemoryParams or None
        The obstacle memory's bounds; None turns the memory off (published behaviour: the
        outputs hold this scan only, tracks die after ``max_misses``).
    cell_points : {'mean_return', 'centre'}
        What ``obstacle_cells`` reports per occupied cell: the mean of the returns in it, or
        its centre (the paper's cells; up to half a cell off the surface). Clustering and the
        ellipses always use the centres.
    split_shared_clusters : bool
        False: published behaviour (the ``paper`` profile). True: a cluster that holds the
        predicted centres of two confirmed tracks, one of them moving, is split between them
        before it is measured
        (:func:`~dlgp_cbf_ros.perception.clustering.split_shared_clusters`): two people
        passing each other within DBSCAN's radius stay two tracks.
    split_round_parts : bool
        False: published behaviour. True: a cluster whose 8-connected parts are all separate
        circles is measured as those circles
        (:func:`~dlgp_cbf_ros.perception.measurement.round_part_split`): two people walking
        side by side within DBSCAN's radius, never tracked apart, are two obstacles.
    """

    resolution: float = 0.1
    grid_size: float = 12.0
    scan_offset: tuple = (0.0, 0.0, 0.0)
    cluster_eps: float = 0.5
    cluster_min_samples: int = 4
    max_cluster_extent: float = 3.0
    max_cluster_cells: int = 500
    max_frame_gap: float = 1.0
    occlusion_margin: float = 0.1
    shape: ShapeParams = field(default_factory=ShapeParams)
    tracker: TrackerParams = field(default_factory=TrackerParams)
    memory: MemoryParams = field(default_factory=MemoryParams)
    cell_points: str = 'mean_return'
    split_shared_clusters: bool = True
    split_round_parts: bool = False


@dataclass(frozen=True)
class PerceptionStatus:
    """How one scan went.

    Attributes
    ----------
    degraded : bool
        True if any ``reasons`` apply.
    reasons : tuple of str
        Human-readable degradation reasons (empty when nominal).
    valid_returns, dropped_returns : int
        Beams used / dropped (REP-117 special values and out-of-range returns).
    clusters, skipped_clusters : int
        Tracked clusters and untracked ones (oversized or cut by the grid edge).
    tracks : int
        Confirmed tracks measured in this scan.
    remembered_cells, blind_cells : int
        Remembered static cells not seen in this scan, and those of them in the blind zone
        (0 with memory off).
    coasting_tracks : int
        Confirmed tracks reported at their prediction, unseen in this scan.
    phantom_points : int
        Phantoms of too-close beams nothing held explains (``MemoryParams.too_close_phantoms``;
        :mod:`~dlgp_cbf_ros.perception.phantoms`).
    """

    degraded: bool
    reasons: tuple
    valid_returns: int
    dropped_returns: int
    clusters: int
    skipped_clusters: int
    tracks: int
    remembered_cells: int = 0
    blind_cells: int = 0
    coasting_tracks: int = 0
    phantom_points: int = 0


@dataclass(frozen=True)
class MemoryOutput:
    """What the barrier, MPC-DCBF and a planner read with memory on: this scan + the memory.

    Attributes
    ----------
    grid : numpy.ndarray, shape (height, width), uint8
        ``obstacle_memory`` values on the scan's geometry: 100 seen in this scan, 50..99
        remembered (static cells and coasting movers' cells, decaying with their trust), 0
        free or unknown (:mod:`~dlgp_cbf_ros.perception.memory`).
    cell_centres : numpy.ndarray, shape (N, 2)
        Centres [m] of every cell with a value > 0, row-major order.
    cell_points : numpy.ndarray, shape (N, 2)
        The points published for those cells (``PerceptionParams.cell_points``) [m]: centres,
        or the mean of the returns (a remembered cell: when last seen; a coasting mover's
        cell: its centre).
    cell_velocities : numpy.ndarray, shape (N, 2)
        Their velocities [m/s]: seen cells as in M_v, remembered static cells 0, a coasting
        mover's cells its predicted velocity.
    cell_track_ids : numpy.ndarray, shape (N,), int32
        Track id of each cell, -1 if untracked (remembered static cells are).
    cell_values : numpy.ndarray, shape (N,), uint8
        Their grid values.
    tracks : list of TrackEstimate
        Confirmed tracks measured in this scan, then the coasting ones (``unseen_time`` > 0).
    phantom_points : numpy.ndarray, shape (P, 2)
        Phantoms of too-close beams nothing held explains [m], at rest, in no cell of the grid
        (``MemoryParams.too_close_phantoms``; :mod:`~dlgp_cbf_ros.perception.phantoms`).
    """

    grid: np.ndarray
    cell_centres: np.ndarray
    cell_points: np.ndarray
    cell_velocities: np.ndarray
    cell_track_ids: np.ndarray
    cell_values: np.ndarray
    tracks: list
    phantom_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    def published_cells(self):
        """Points (M, 2) [m], velocities (M, 2) [m/s] and track ids (M,) for ``obstacle_cells``.

        Every cell's point, then the phantoms, at rest and untracked (id -1).
        """
        phantoms = self.phantom_points
        if not len(phantoms):
            return self.cell_points, self.cell_velocities, self.cell_track_ids
        return (np.concatenate([self.cell_points, phantoms]),
                np.concatenate([self.cell_velocities, np.zeros_like(phantoms)]),
                np.concatenate([self.cell_track_ids, np.full(len(phantoms), -1, np.int32)]))


@dataclass(frozen=True)
class PerceptionResult:
    """Output of one scan, all in ``odom``.

    Attributes
    ----------
    stamp : float
        Scan stamp [s].
    geometry : GridGeometry
        Placement of ``grid``.
    grid : numpy.ndarray, shape (height, width), uint8
        M_o: 1 occupied, 0 free; ``grid[row, col]``, row along +y, col along +x.
    cell_centres : numpy.ndarray, shape (N, 2)
        Occupied cell centres [m], in row-major order of the grid.
    cell_points : numpy.ndarray, shape (N, 2)
        The points published for those cells on ``obstacle_cells`` [m]: their centres
        (``cell_points='centre'``, the paper's M_o) or the mean of the returns in each cell
        (``'mean_return'``, on the surface to within the range noise).
    cell_velocities : numpy.ndarray, shape (N, 2)
        M_v at those cells [m/s]: the velocity of the cell's confirmed track, else 0.
    cell_track_ids : numpy.ndarray, shape (N,), int32
        Track id of each cell, -1 if untracked.
    tracks : list of TrackEstimate
        Confirmed tracks measured in this scan.
    status : PerceptionStatus
    memory : MemoryOutput or None
        This scan and the memory (None with memory off).
    """

    stamp: float
    geometry: GridGeometry
    grid: np.ndarray
    cell_centres: np.ndarray
    cell_points: np.ndarray
    cell_velocities: np.ndarray
    cell_track_ids: np.ndarray
    tracks: list
    status: PerceptionStatus
    memory: MemoryOutput = None


class PerceptionPipeline:
    """Stateful pipeline: keeps the tracks (and the memory) between scans; module docstring."""

    def __init__(self, params=None):
        self.params = params or PerceptionParams()
        if self.params.cell_points not in CELL_POINTS:
            raise ValueError(f'cell_points must be one of {CELL_POINTS}, got '
                             f'{self.params.cell_points!r}')
        tracker_params = self.params.tracker
        self.memory = None
        self.observed = None
        if self.params.memory is not None:
            self.memory = ObstacleMemory(self.params.memory)
            if self.params.memory.unobserved_frontier:
                self.observed = ObservedSpace(
                    footprint_radius=self.params.memory.footprint_radius,
                    blind_zone_only=self.params.memory.frontier_blind_only)
            tracker_params = replace(tracker_params, coast_time=self.params.memory.track_timeout,
                                     coast_max_std=self.params.memory.track_max_std,
                                     blind_coast_time=self.params.memory.blind_track_timeout)
        self.tracker = Tracker(tracker_params)
        self.last_stamp = None
        self._parts = {}        # track -> (stamp [s], round parts) of its last fit

    def process(self, ranges, angles, pose, stamp, range_min=0.0, range_max=math.inf):
        """Turn one scan into the grid, the velocity grid and the tracks.

        Parameters
        ----------
        ranges : array_like, shape (K,)
            LaserScan ranges [m] (REP-117: +inf no return, -inf too close, NaN invalid).
        angles : array_like, shape (K,)
            Beam angles in ``base_scan`` [rad].
        pose : array_like, shape (3,)
            Robot pose ``(x, y, yaw)`` in ``odom`` at the scan stamp [m, m, rad].
        stamp : float
            Scan stamp [s]; must be later than the previous one.
        range_min, range_max : float
            LaserScan validity interval [m].

        Returns
        -------
        PerceptionResult

        Raises
        ------
        ValueError
            On malformed input (see :func:`scan_endpoints`), a non-finite stamp or a stamp not
            after the previous one (the caller drops out-of-order scans).
        """
        if not math.isfinite(stamp):
            raise ValueError(f'stamp must be finite, got {stamp}')
        if self.last_stamp is not None and stamp <= self.last_stamp:
            raise ValueError(f'scan stamp {stamp} is not after the previous {self.last_stamp}')
        p = self.params
        endpoints = scan_endpoints(ranges, angles, pose, range_min, range_max, p.scan_offset)
        reasons = []
        dt = None if self.last_stamp is None else stamp - self.last_stamp
        if dt is not None and dt > p.max_frame_gap:
            self.tracker.reset()
            reasons.append(f'tracks reset after a gap of {dt:.3f} s between scans')
            dt = None
        self.last_stamp = stamp
        if len(endpoints.points) == 0:
            reasons.append('no valid return in the scan')

        geometry = robot_centred_geometry(pose[:2], p.resolution, p.grid_size)
        occupancy = occupy(endpoints.points, geometry)
        interior = (geometry.origin_x + p.cluster_eps, geometry.origin_y + p.cluster_eps,
                    geometry.origin_x + geometry.width * p.resolution - p.cluster_eps,
                    geometry.origin_y + geometry.height * p.resolution - p.cluster_eps)
        groups = None
        if self.memory is not None and p.memory.background_age > 0.0:
            groups = background_cells(geometry, occupancy.cells,
                                      self.memory.established(geometry, occupancy.cells, stamp),
                                      self.memory.newcomers(geometry, occupancy.cells))
        clusters = cluster_cells(occupancy.centres, p.cluster_eps, p.cluster_min_samples,
                                 p.max_cluster_extent, p.max_cluster_cells, interior, groups)
        self.tracker.predict(dt)
        cluster_members = clusters.members
        if p.split_shared_clusters:
            cluster_members, _ = split_shared_clusters(
                occupancy.centres, cluster_members, *self.tracker.predicted_claims(),
                p.cluster_min_samples, p.resolution)
        point_cluster = self._point_clusters(occupancy, cluster_members)
        if p.split_round_parts:
            cluster_members = self._split_round_parts(geometry, occupancy, endpoints,
                                                      cluster_members, point_cluster)
            point_cluster = self._point_clusters(occupancy, cluster_members)
        ranges = np.asarray(ranges, dtype=float)
        measurements = []
        for index, members in enumerate(cluster_members):
            in_cluster = point_cluster == index
            occluded = is_occluded(ranges, endpoints.beams[in_cluster], p.occlusion_margin,
                                   range_min)
            measurements.append(measure_cluster(occupancy.centres[members],
                                                endpoints.points[in_cluster],
                                                endpoints.sensor_xy, p.shape, occluded))
        background = None
        if groups is not None and p.memory.hidden_skip_background:
            background = [bool(np.any(groups[members])) for members in cluster_members]
        assigned = self.tracker.associate(measurements, background)
        if self.tracker.limit_reached:
            reasons.append(f'track limit {p.tracker.max_tracks} reached: obstacles untracked')

        velocities = np.zeros((len(occupancy.cells), 2))
        track_ids = np.full(len(occupancy.cells), -1, dtype=np.int32)
        tracks = []
        round_static = []       # circle measurements of confirmed static tracks
        parts = {}              # this scan's self._parts
        for index, (members, track, measurement) in enumerate(
                zip(cluster_members, assigned, measurements)):
            if track is None or not track.confirmed(p.tracker.confirm_hits):
                continue
            estimate = self.tracker.estimate(track)
            tracks.append(estimate)
            # Static for background_age, as a cell becomes background: a mover is reported
            # static until its velocity test has evidence, and its outline would stay behind.
            if self.memory is not None and p.memory.round_outlines and not track.moving:
                if (measurement.round
                        and track.static_time >= p.memory.background_age - 1e-9):
                    round_static.append(measurement)
                elif not measurement.round and p.memory.round_parts and groups is not None:
                    round_static.extend(self._round_parts(
                        geometry, occupancy, members, groups, point_cluster, index,
                        endpoints, track, stamp, parts))
            velocities[members] = (estimate.vx, estimate.vy)
            track_ids[members] = estimate.id
        self._parts = parts
        memory, counts = None, (0, 0, 0, 0)
        if self.memory is not None:
            sensor = sensor_pose(pose, p.scan_offset)
            free_space = FreeSpace(ranges, angles, sensor, range_min, range_max)
            if p.memory.blind_silhouettes and p.memory.blind_track_timeout > 0.0:
                self._follow_silhouettes(free_space, too_close_runs(free_space),
                                         geometry.resolution, dt)
            memory, counts = self._remember(free_space, pose, stamp, occupancy, velocities,
                                            track_ids, tracks, round_static)
        status = PerceptionStatus(bool(reasons), tuple(reasons), len(endpoints.points),
                                  endpoints.dropped, len(cluster_members),
                                  len(clusters.skipped), len(tracks), *counts)
        return PerceptionResult(stamp, geometry, occupancy.as_array(), occupancy.centres,
                                self._cell_points(occupancy), velocities, track_ids, tracks,
                                status, memory)

    @staticmethod
    def _coasting_discs(coasting, shapes, resolution):
        """Predicted centres (T, 2), core radii (T,) and outline reaches (T,) [m] of tracks.

        ``shapes`` are their predicted ellipses. The core is the disc of half the minor
        semi-axis (at least half a cell); the outline reaches the major semi-axis plus a cell
        from the centre.
        """
        return (np.array([track.filter.centre for track in coasting]),
                np.array([0.5 * max(shape.b, resolution) for shape in shapes]),
                np.array([shape.a for shape in shapes]) + resolution)

    def _blind_candidates(self, coasting, cores, core_radii, extents, free_space):
        """Which coasting tracks may be movers hidden in the blind zone.

        ``cores`` (T, 2) [m] are their predicted centres, ``core_radii`` (T,) [m] the radii of
        their cores and ``extents`` (T,) [m] their outlines' reach from them (major semi-axis
        plus a cell). Returns whether each outline reaches into the blind zone, and whether
        each track is a candidate: reported moving, and its outline in the blind zone or the
        track already marked hidden; with ``hidden_needs_shadow`` (and not ``hidden_lanes``,
        whose lane decides), a hidden track whose outline has left the blind zone only while a
        beam through its core reads too close.
        """
        distance = np.hypot(*(cores - free_space.sensor_xy).T)
        moving = np.array([track.moving for track in coasting])
        # A mover whose outline, not only its core, reaches into the blind zone may be
        # hidden: the beams through its core end on its near side.
        outline_blind = distance - extents < free_space.range_min
        hidden = np.array([track.hidden for track in coasting])
        if self.params.memory.hidden_needs_shadow and not self.params.memory.hidden_lanes:
            # Out of the blind zone only something nearer than range_min can still hide it:
            # elsewhere its prediction is in view, or behind what the scan sees, as for any
            # coasting track.
            hidden &= outline_blind | free_space.too_close(cores, core_radii)
        return outline_blind, moving & (outline_blind | hidden)

    def _follow_silhouettes(self, free_space, runs, resolution, dt):
        """Correct coasting round movers in the blind zone by the too-close runs they fit.

        A candidate is a coasting track last measured as a circle that may be a mover hidden in
        the blind zone (:meth:`_blind_candidates`, the rule of the hidden movers). For each
        candidate and run, :func:`round_silhouette_centre` gives where the circle must be for
        the run to be its silhouette. The pair is admissible if

        - that centre is within the tracker's gates of the prediction: ``gate_distance``, and
          ``gate_mahalanobis`` with the silhouette's covariance plus an isotropic
          (2 |v| dt)^2 for a turn back within the ``dt`` [s] since the last scan (v the
          track's velocity);
        - the circle's near side is inside the minimum range, and not within
          ``footprint_radius`` of the sensor (it would touch the robot);
        - neither edge beam ends nearer than the circle's far side (the run may then be only
          the part of it inside the minimum range). With ``cut_silhouettes``, a run that fails
          this may be cut by the circle's own returns: :func:`cut_silhouette_centre` gives
          the centre from its two edge returns instead, off the footprint as above.

        Pairs are chosen by minimum total distance (Kuhn-Munkres) and each chosen pair
        corrects the track's centre (shape unchanged) and, with ``silhouette_renews``, restarts
        its blind-zone budget.
        """
        tracker = self.tracker
        if not len(runs.bearings) or dt is None:
            return
        coasting = [track for track in tracker.coasting() if track.rim_radius > 0.0]
        if not coasting:
            return
        shapes = [track.filter.ellipse(tracker.params.min_semi_axis) for track in coasting]
        _, candidate = self._blind_candidates(
            coasting, *self._coasting_discs(coasting, shapes, resolution), free_space)
        candidates = [track for track, keep in zip(coasting, candidate) if keep]
        if not candidates:
            return
        gates = tracker.params
        noise = gates.kalman.position_noise
        footprint = self.params.memory.footprint_radius
        cut = self.params.memory.cut_silhouettes
        cost = np.full((len(candidates), len(runs.bearings)), np.inf)
        found = {}
        for row, track in enumerate(candidates):
            rho = track.rim_radius
            predicted = track.filter.centre
            # The filter models smooth motion; a mover may turn back between two scans, which
            # moves it up to twice its speed times the scan period off the prediction.
            speed = math.hypot(*track.filter.velocity)
            if self.params.memory.silhouette_peak_speed:
                speed = max(speed, track.peak_speed(self.params.tracker.velocity_window))
            turn = (2.0 * speed * dt) ** 2
            # The range test below holds only for half-widths between these (d = rho / sin w);
            # the others are skipped first, with a margin so that the test itself decides.
            widths = ((runs.half_widths > math.asin(rho / (free_space.range_min + rho)) - 1e-9)
                      & (runs.half_widths < math.asin(rho / (footprint + rho)) + 1e-9))
            for col in (range(len(runs.bearings)) if cut else np.flatnonzero(widths)):
                centre, covariance, distance = round_silhouette_centre(
                    free_space.sensor_xy, runs.bearings[col], runs.half_widths[col], rho, noise,
                    runs.increment) if widths[col] else (None, None, math.inf)
                edges = runs.edge_ranges[col]
                if not (footprint <= distance - rho < free_space.range_min
                        and not np.any(np.isnan(edges)) and np.all(edges >= distance + rho)):
                    if not cut:
                        continue
                    centre, covariance, distance = cut_silhouette_centre(
                        free_space.sensor_xy, runs.bearings[col], runs.half_widths[col], edges,
                        free_space.range_min, rho, noise, runs.increment)
                    if not footprint <= distance - rho:
                        continue
                offset = centre - predicted
                gap = math.hypot(*offset)
                if gap > gates.gate_distance:
                    continue
                innovation = track.filter.centre_covariance + covariance + turn * np.eye(2)
                if (gates.gate_mahalanobis > 0.0 and offset @ np.linalg.solve(innovation, offset)
                        > gates.gate_mahalanobis ** 2):
                    continue
                cost[row, col] = gap
                found[row, col] = (centre, covariance)
        if not found:
            return
        admissible = np.isfinite(cost)
        rows, cols = linear_sum_assignment(np.where(admissible, cost, 1e6))
        for row, col in zip(rows, cols):
            if not admissible[row, col]:
                continue
            track = candidates[row]
            centre, covariance = found[row, col]
            # The predicted axes: the silhouette measures the centre only.
            track.follow(Measurement(Ellipse(float(centre[0]), float(centre[1]),
                                             *track.filter.axes), True, False, covariance,
                                     track.rim_radius),
                         renew=self.params.memory.silhouette_renews)

    @staticmethod
    def _point_clusters(occupancy, cluster_members):
        """(M,) cluster index of each scan endpoint, -1 outside every cluster."""
        cell_cluster = np.full(len(occupancy.cells), -1, dtype=np.int64)
        for index, members in enumerate(cluster_members):
            cell_cluster[members] = index
        inside = occupancy.point_cell >= 0
        point_cluster = np.full(len(occupancy.point_cell), -1, dtype=np.int64)
        point_cluster[inside] = cell_cluster[occupancy.point_cell[inside]]
        return point_cluster

    @staticmethod
    def _part_inputs(geometry, occupancy, endpoints, members, in_cluster):
        """Return the arguments of :func:`round_parts` and :func:`round_part_split` for a cluster.

        Its cells (flat indices), the grid width, their centres, its endpoints, the position
        of each endpoint's cell among the cluster's cells, and the sensor position.
        """
        position = np.empty(len(occupancy.cells), dtype=np.int64)
        position[members] = np.arange(len(members))
        return (occupancy.cells[members], geometry.width, occupancy.centres[members],
                endpoints.points[in_cluster], position[occupancy.point_cell[in_cluster]],
                endpoints.sensor_xy)

    def _split_round_parts(self, geometry, occupancy, endpoints, cluster_members, point_cluster):
        """Clusters with every part of them split off that :func:`round_part_split` allows."""
        split_members = []
        for index, members in enumerate(cluster_members):
            parts = None
            if len(members) >= 2 * self.params.cluster_min_samples:
                parts = round_part_split(
                    *self._part_inputs(geometry, occupancy, endpoints, members,
                                       point_cluster == index), self.params.shape)
            if parts is None:
                split_members.append(members)
            else:
                split_members.extend(members[part] for part in parts)
        return split_members

    def _cell_points(self, occupancy):
        return published_cell_points(occupancy, self.params.cell_points)

    def _round_parts(self, geometry, occupancy, members, background, point_cluster, index,
                     endpoints, track, stamp, parts):
        """Round measurements of the background parts of cluster ``index`` (:func:`round_parts`).

        A track's parts are fitted again only ``background_age`` after their last fit: they are
        made of background, cells static at least that long, and a fit per part and scan was
        about 1 ms per scan in a crowd. In between its outlines are stored from the last fit
        (except where the scan proves a cell free). ``parts`` collects this scan's, by track.
        """
        last = self._parts.get(track)
        if last is not None and stamp - last[0] < self.params.memory.background_age - 1e-9:
            parts[track] = last
            return last[1]
        cells, width, centres, points, point_cells, sensor_xy = self._part_inputs(
            geometry, occupancy, endpoints, members, point_cluster == index)
        found = round_parts(cells, width, centres, background[members], points, point_cells,
                            sensor_xy, self.params.shape)
        parts[track] = (stamp, found)
        return found

    def _round_outlines(self, geometry, free_space, circles, seen):
        """Outline cells of fitted ``circles`` (:func:`round_outline_cells`), and their points.

        ``circles`` are the measurements the caller selected (empty with ``round_outlines``
        off). A circle whose disc overlaps the robot's footprint (``footprint_radius`` about
        the sensor) is a wrong fit, not an obstacle the robot stands in: it gives no outline
        (its cells beside the sensor could never be refuted). With ``clear_footprint`` no
        outline cell is under the robot's body either (``memory`` module docstring).
        """
        footprint = self.params.memory.footprint_radius
        circles = [m for m in circles
                   if math.hypot(m.ellipse.cx - free_space.sensor_xy[0],
                                 m.ellipse.cy - free_space.sensor_xy[1])
                   >= m.rim_radius + footprint]
        if not circles:
            return np.zeros(0, dtype=np.int64), np.zeros((0, 2))
        cells, points = round_outline_cells(geometry, free_space,
                                            [[m.ellipse.cx, m.ellipse.cy] for m in circles],
                                            [m.rim_radius for m in circles], seen)
        if self.params.memory.clear_footprint:
            clear = cell_distances(geometry, cells, free_space.sensor_xy) > footprint
            cells, points = cells[clear], points[clear]
        return cells, points

    @staticmethod
    def _lane(free_space, track, half, contact, spacing):
        """Where a hidden mover may be on its lane, and at what velocity.

        Hypotheses of its centre, ``spacing`` [m] apart (at most ``MAX_LANE_STEPS`` on each
        side of ``P``), on the segment from ``P - (C - P)`` to ``C`` (``P`` where it was last
        measured, ``C`` its prediction), kept where this scan does not refute a disc of radius
        ``half`` [m] about them, and neither nearer to the sensor than ``contact`` [m] (the
        mover's semi-minor axis plus the robot's footprint radius: it would touch the robot)
        nor beyond such a point (memory module docstring). ``C`` moves at the track's
        velocity, every other hypothesis is at rest.

        Returns centres (H, 2) [m] and velocities (H, 2) [m/s], ``C`` first if it is kept;
        H = 0 when every hypothesis is refuted.
        """
        start, end = track.centre_at_update, track.filter.centre
        offset = end - start
        steps = min(max(1, math.ceil(math.hypot(*offset) / spacing)), MAX_LANE_STEPS)
        # From C back to P - (C - P).
        centres = start + np.linspace(-1.0, 1.0, 2 * steps + 1)[::-1, None] * offset
        radius = np.full(len(centres), half)
        refuted = (free_space.returned_beyond(centres, radius)
                   | free_space.visible_free(centres, radius))
        # The mover reaches a hypothesis only along the lane from P, not through the robot.
        through_robot = np.hypot(*(centres - free_space.sensor_xy).T) < contact
        towards_c = np.cumsum(through_robot[steps::-1]) == 0
        away_from_c = np.cumsum(through_robot[steps:]) == 0
        keep = np.concatenate([towards_c[:0:-1], away_from_c]) & ~refuted
        velocities = np.zeros((len(centres), 2))
        velocities[0] = track.filter.velocity
        return centres[keep], velocities[keep]

    @staticmethod
    def _lane_cells(geometry, estimate, centres, velocities, occupied):
        """Outline cells (N,) of a hidden mover at its lane hypotheses, and their velocities.

        Cells in ``occupied`` are left out; velocities (N, 2) [m/s] are those of the
        hypothesis whose outline holds the cell, the first one for a cell on several (the
        prediction, which moves, comes first).
        """
        if not len(centres):
            return np.zeros(0, dtype=np.int64), np.zeros((0, 2))
        count = len(centres)
        cells, owner = outline_cells(geometry, centres, np.full(count, estimate.a),
                                     np.full(count, estimate.b), np.full(count, estimate.theta))
        flat, first = np.unique(cells, return_index=True)
        keep = ~np.isin(flat, occupied)
        return flat[keep], velocities[owner[first[keep]]]

    def _remember(self, free_space, pose, stamp, occupancy, velocities, track_ids, tracks,
                  round_static):
        """Update the memory and merge it with this scan: ``(MemoryOutput, status counts)``."""
        geometry = occupancy.geometry
        moving = np.any(velocities != 0.0, axis=1)
        static_cells = occupancy.cells[~moving]
        static_points = self._cell_points(occupancy)[~moving]
        outline, outline_points = self._round_outlines(geometry, free_space, round_static,
                                                       occupancy.cells)
        seen_cells = occupancy.cells
        if len(outline):
            # Stored as if seen (memory module docstring), published as remembered with trust 1.
            static_cells = np.concatenate([static_cells, outline])
            order = np.argsort(static_cells, kind='stable')
            static_cells = static_cells[order]
            static_points = np.concatenate([static_points, outline_points])[order]
            # The outline holds no cell of the scan (round_outline_cells): a sorted merge.
            seen_cells = np.sort(np.concatenate([seen_cells, outline]))
        remembered = self.memory.update(geometry, static_cells, seen_cells, free_space, pose,
                                        stamp, static_points)
        # Coasting tracks coast only while hidden (memory module docstring): dropped when the
        # core of their predicted ellipse is visible and free, or after max_misses when the
        # beams through it end on it (seen, but merged into another cluster). With
        # blind_track_timeout, a mover whose core is in the blind zone, or was hidden there
        # and is not yet visible and free, is hidden unless every beam through its core
        # returned from beyond it; while its outline reaches into the blind zone the beams
        # through it prove nothing beyond it (a real VLP-16 reads them as no return).
        tracker = self.tracker
        coasting = tracker.coasting()
        lanes = {}      # track id -> (hypothesis centres (H > 0, 2), their velocities (H, 2))
        if coasting:
            shapes = [track.filter.ellipse(tracker.params.min_semi_axis) for track in coasting]
            cores, half, extent = self._coasting_discs(coasting, shapes, geometry.resolution)
            refuted = np.zeros(len(coasting), dtype=bool)
            if tracker.params.blind_coast_time > 0.0:
                outline_blind, candidate = self._blind_candidates(coasting, cores, half, extent,
                                                                  free_space)
                refuted[candidate] = free_space.returned_beyond(cores[candidate],
                                                                half[candidate])
                shield = candidate & ~refuted & outline_blind
                free_space.block(cores[shield], extent[shield])
            reach, rho = free_space.reach(cores, half)
            free = reach > rho + half
            seen_merged = ~free & (reach >= rho - extent)
            misses = np.array([track.misses for track in coasting])
            gone = free | (seen_merged & (misses > tracker.params.max_misses)) | refuted
            if tracker.params.blind_coast_time > 0.0:
                hidden = candidate & ~(refuted | free)
                if self.params.memory.hidden_lanes:
                    # A hidden mover is kept while a hypothesis of its lane is left, wherever
                    # its prediction went (into the robot, out of the blind zone).
                    for index in np.flatnonzero(candidate):
                        lane = self._lane(free_space, coasting[index], half[index],
                                          shapes[index].b + self.params.memory.footprint_radius,
                                          0.5 * geometry.resolution)
                        hidden[index] = len(lane[0]) > 0
                        if hidden[index]:
                            lanes[coasting[index].id] = lane
                # Only evidence drops a hidden mover. The merged-view rule does not apply: once
                # its outline reaches the sensor, a beam with no return (reach 0) passes it, and
                # the mover beside the robot was dropped as if seen.
                gone = np.where(candidate, ~hidden, gone)
                for track, is_hidden in zip(coasting, hidden):
                    track.set_hidden(bool(is_hidden))
            tracker.remove([track.id for track, drop in zip(coasting, gone) if drop])
            coasting = [track for track, drop in zip(coasting, gone) if not drop]
        # What is seen or remembered: a coasting mover's outline takes only the other cells.
        occupied = (np.union1d(seen_cells, remembered.cells)
                    if any(track.moving for track in coasting) else None)
        # The outline cells inferred in this scan first, then the rings of coasting movers.
        ring_cells = [outline]
        ring_velocities = [np.zeros((len(outline), 2))]
        ring_ids = [np.full(len(outline), -1, dtype=np.int32)]
        ring_values = [np.full(len(outline), trust_value(1.0), dtype=np.uint8)]
        estimates = []
        for track in coasting:
            estimate = tracker.estimate(track)
            lane = lanes.get(track.id)
            if lane is not None:
                # Reported (tracked_obstacles) at its hypothesis nearest the sensor: its
                # prediction may be refuted.
                nearest = np.argmin(np.hypot(*(lane[0] - free_space.sensor_xy).T))
                estimate = replace(estimate, x=float(lane[0][nearest, 0]),
                                   y=float(lane[0][nearest, 1]),
                                   vx=float(lane[1][nearest, 0]), vy=float(lane[1][nearest, 1]))
            estimates.append(estimate)
            if not track.moving:
                continue    # a static track's cells are remembered as static cells
            trust = tracker.coast_trust(track)
            if lane is not None:
                cells, cell_velocities = self._lane_cells(geometry, estimate, *lane, occupied)
            else:
                cells = np.setdiff1d(ellipse_cells(geometry, (estimate.x, estimate.y),
                                                   estimate.a, estimate.b, estimate.theta),
                                     occupied)
                cell_velocities = np.tile((estimate.vx, estimate.vy), (len(cells), 1))
            occupied = np.union1d(occupied, cells)
            ring_cells.append(cells)
            ring_velocities.append(cell_velocities)
            ring_ids.append(np.full(len(cells), estimate.id, dtype=np.int32))
            ring_values.append(np.full(len(cells), trust_value(trust), dtype=np.uint8))
        if self.observed is not None:
            # Unobserved frontier cells (unobserved module docstring): remembered, lowest trust.
            # ring_cells holds the outline (in seen_cells already) and the coasting movers.
            frontier = self.observed.update(geometry, free_space, np.concatenate(
                [seen_cells, remembered.cells, *ring_cells]).astype(np.int64))
            ring_cells.append(frontier)
            ring_velocities.append(np.zeros((len(frontier), 2)))
            ring_ids.append(np.full(len(frontier), -1, dtype=np.int32))
            ring_values.append(np.full(len(frontier), trust_value(0.0), dtype=np.uint8))
        seen = len(occupancy.cells)
        flat = np.concatenate([occupancy.cells, remembered.cells, *ring_cells]).astype(np.int64)
        order = np.argsort(flat, kind='stable')
        flat = flat[order]
        cell_velocities = np.concatenate(
            [velocities, np.zeros((len(remembered.cells), 2)), *ring_velocities])[order]
        cell_ids = np.concatenate([track_ids, np.full(len(remembered.cells), -1, np.int32),
                                   *ring_ids]).astype(np.int32)[order]
        values = np.concatenate([np.full(seen, SEEN, np.uint8), remembered.values,
                                 *ring_values]).astype(np.uint8)[order]
        grid = np.zeros(geometry.width * geometry.height, dtype=np.uint8)
        grid[flat] = values
        points = np.concatenate([self._cell_points(occupancy), remembered.points, outline_points,
                                 *[geometry.centres(cells) for cells in ring_cells[1:]]])[order]
        centres = geometry.centres(flat)
        phantoms = np.zeros((0, 2))
        if self.params.memory.too_close_phantoms:
            unexplained = unexplained_too_close(free_space, centres,
                                                geometry.resolution / math.sqrt(2.0))
            phantoms = phantom_points(free_space, unexplained,
                                      self.params.memory.footprint_radius
                                      + self.params.memory.phantom_clearance, geometry)
        output = MemoryOutput(grid.reshape(geometry.height, geometry.width), centres,
                              points.reshape(-1, 2), cell_velocities, cell_ids, values,
                              tracks + estimates, phantoms)
        return output, (len(remembered.cells), remembered.blind, len(estimates), len(phantoms))

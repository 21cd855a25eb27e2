"""The local perception pipeline of the paper (section III-A), one scan at a time.

scan + pose -> endpoints in ``odom`` -> obstacle grid M_o -> DBSCAN clusters -> one measurement
per cluster (minimum bounding ellipse, or a circle for round obstacles) -> Kuhn-Munkres
association + Kalman filters -> velocity grid M_v (sparse: one velocity per occupied cell).
"""

from dataclasses import dataclass, field
import math

import numpy as np

from dlgp_cbf_ros.perception.clustering import cluster_cells
from dlgp_cbf_ros.perception.grid import GridGeometry, occupy, robot_centred_geometry
from dlgp_cbf_ros.perception.measurement import measure_cluster, ShapeParams
from dlgp_cbf_ros.perception.occlusion import is_occluded
from dlgp_cbf_ros.perception.scan_projection import scan_endpoints
from dlgp_cbf_ros.perception.tracking import Tracker, TrackerParams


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
        A cluster is partly hidden if a beam beside it is nearer by more than this [m].
    shape : ShapeParams
    tracker : TrackerParams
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
        Confirmed tracks reported.
    """

    degraded: bool
    reasons: tuple
    valid_returns: int
    dropped_returns: int
    clusters: int
    skipped_clusters: int
    tracks: int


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
    cell_velocities : numpy.ndarray, shape (N, 2)
        M_v at those cells [m/s]: the velocity of the cell's confirmed track, else 0.
    cell_track_ids : numpy.ndarray, shape (N,), int32
        Track id of each cell, -1 if untracked.
    tracks : list of TrackEstimate
        Confirmed tracks measured in this scan.
    status : PerceptionStatus
    """

    stamp: float
    geometry: GridGeometry
    grid: np.ndarray
    cell_centres: np.ndarray
    cell_velocities: np.ndarray
    cell_track_ids: np.ndarray
    tracks: list
    status: PerceptionStatus


class PerceptionPipeline:
    """Stateful pipeline: keeps the tracks between scans. See the module docstring."""

    def __init__(self, params=None):
        self.params = params or PerceptionParams()
        self.tracker = Tracker(self.params.tracker)
        self.last_stamp = None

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
        clusters = cluster_cells(occupancy.centres, p.cluster_eps, p.cluster_min_samples,
                                 p.max_cluster_extent, p.max_cluster_cells, interior)
        cell_cluster = np.full(len(occupancy.cells), -1, dtype=np.int64)
        for index, members in enumerate(clusters.members):
            cell_cluster[members] = index
        inside = occupancy.point_cell >= 0
        point_cluster = np.full(len(endpoints.points), -1, dtype=np.int64)
        point_cluster[inside] = cell_cluster[occupancy.point_cell[inside]]
        ranges = np.asarray(ranges, dtype=float)
        measurements = []
        for index, members in enumerate(clusters.members):
            in_cluster = point_cluster == index
            occluded = is_occluded(ranges, endpoints.beams[in_cluster], p.occlusion_margin)
            measurements.append(measure_cluster(occupancy.centres[members],
                                                endpoints.points[in_cluster],
                                                endpoints.sensor_xy, p.shape, occluded))
        assigned = self.tracker.step(measurements, dt)
        if self.tracker.limit_reached:
            reasons.append(f'track limit {p.tracker.max_tracks} reached: obstacles untracked')

        velocities = np.zeros((len(occupancy.cells), 2))
        track_ids = np.full(len(occupancy.cells), -1, dtype=np.int32)
        tracks = []
        for members, track in zip(clusters.members, assigned):
            if track is None or not track.confirmed(p.tracker.confirm_hits):
                continue
            estimate = self.tracker.estimate(track)
            tracks.append(estimate)
            velocities[members] = (estimate.vx, estimate.vy)
            track_ids[members] = estimate.id
        status = PerceptionStatus(bool(reasons), tuple(reasons), len(endpoints.points),
                                  endpoints.dropped, len(clusters.members),
                                  len(clusters.skipped), len(tracks))
        return PerceptionResult(stamp, geometry, occupancy.as_array(), occupancy.centres,
                                velocities, track_ids, tracks, status)

"""Per-cluster obstacle measurement: minimum bounding ellipse, or a circle for round obstacles."""

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from dlgp_cbf_ros.perception.circle_fit import fit_circle
from dlgp_cbf_ros.perception.min_ellipse import Ellipse, min_bounding_ellipse


@dataclass(frozen=True)
class ShapeParams:
    """Parameters of :func:`measure_cluster`.

    Attributes
    ----------
    min_semi_axis : float
        Lower bound of the ellipse semi-axes [m].
    shape_aware_centres : bool
        Use the circle model for round obstacles (False: published behaviour, MBE only).
    circle_max_radius : float
        Largest radius accepted for the circle model [m].
    circle_max_rms : float
        Largest RMS radial residual of the raw endpoints accepted for the circle model [m].
    circle_min_points : int
        Fewest raw endpoints for the circle model.
    """

    min_semi_axis: float = 0.05
    shape_aware_centres: bool = True
    circle_max_radius: float = 1.0
    circle_max_rms: float = 0.02
    circle_min_points: int = 6


@dataclass(frozen=True)
class Measurement:
    """Measured obstacle of one cluster.

    Attributes
    ----------
    ellipse : Ellipse
        Contains every cell centre of the cluster.
    round : bool
        True if it is a fitted circle: its orientation carries no information.
    occluded : bool
        True if a nearer object hides part of it.
    centre_covariance : numpy.ndarray, shape (2, 2)
        Covariance of the centre from the circle fit [m^2] (zero for a bounding ellipse). The
        filter adds it to its position noise: a short visible arc fixes the centre poorly along
        the line of sight.
    rim_radius : float
        Radius of the fitted circle [m] when ``round`` (the ellipse is that circle enlarged to
        contain every cell centre); 0 otherwise.
    """

    ellipse: Ellipse
    round: bool
    occluded: bool = False
    centre_covariance: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))
    rim_radius: float = 0.0


def measure_cluster(cell_centres, endpoints, sensor_xy, params, occluded=False):
    """Measure one cluster.

    The circle model is used when the raw endpoints lie on a circle (RMS residual and radius
    within limits) whose centre is behind the rim as seen from the sensor (the LiDAR sees the
    outside of a convex obstacle). The measured ellipse is then that circle, enlarged if needed to
    contain every cell centre: it covers the hidden side of the obstacle and its centre does not
    move with the viewpoint. Otherwise it is the minimum bounding ellipse of the cell centres
    (paper).

    Parameters
    ----------
    cell_centres : numpy.ndarray, shape (N, 2)
        Occupied cell centres of the cluster in ``odom`` [m].
    endpoints : numpy.ndarray, shape (M, 2)
        Raw scan endpoints falling in those cells [m].
    sensor_xy : numpy.ndarray, shape (2,)
        LiDAR position in ``odom`` [m].
    params : ShapeParams
    occluded : bool
        Passed through to the measurement (see :mod:`~dlgp_cbf_ros.perception.occlusion`).

    Returns
    -------
    Measurement
    """
    if params.shape_aware_centres and len(endpoints) >= params.circle_min_points:
        circle = fit_circle(endpoints)
        if (circle is not None and circle.radius <= params.circle_max_radius
                and circle.rms <= params.circle_max_rms):
            rim_range = np.mean(np.hypot(*(endpoints - sensor_xy).T))
            if np.hypot(*(circle.centre - sensor_xy)) > rim_range:
                reach = np.max(np.hypot(*(cell_centres - circle.centre).T))
                radius = max(circle.radius, float(reach), params.min_semi_axis)
                ellipse = Ellipse(float(circle.centre[0]), float(circle.centre[1]),
                                  radius, radius, 0.0)
                return Measurement(ellipse, True, occluded, circle.centre_covariance,
                                   circle.radius)
    return Measurement(min_bounding_ellipse(cell_centres, params.min_semi_axis), False, occluded)


def round_parts(cells, width, cell_centres, background, endpoints, endpoint_cells, sensor_xy,
                params):
    """Circles of the separate static parts of a cluster that is not one circle.

    DBSCAN joins obstacles whose cells come within its radius (0.5 m), so two posts 0.3 m apart
    are one cluster, measured by its bounding ellipse, whose centre moves with the viewpoint.
    Each 8-connected part of its cells (cells with no empty cell between them: one surface)
    all cells of which are background (:mod:`~dlgp_cbf_ros.perception.segmentation`: held as
    static for a while, so not a mover that is still reported static) is measured on its own;
    the parts that pass :func:`measure_cluster`'s circle test, with a centre standard deviation
    (largest axis of the fit's covariance) within ``circle_max_rms``, are returned. A part is a
    shorter arc than the cluster, and the outline it gives is only as good as its centre: the
    two ends of an arc whose middle is in the blind zone fit circles of the wrong radius.

    Parameters
    ----------
    cells : numpy.ndarray, shape (N,), int64
        Flat indices of the cluster's cells on a grid ``width`` cells wide (row-major).
    width : int
    cell_centres : numpy.ndarray, shape (N, 2)
        Their centres [m].
    background : numpy.ndarray, shape (N,), bool
        Whether each cell is background.
    endpoints : numpy.ndarray, shape (M, 2)
        Raw scan endpoints in those cells [m].
    endpoint_cells : numpy.ndarray, shape (M,), int
        Index into ``cells`` of each endpoint's cell.
    sensor_xy : numpy.ndarray, shape (2,)
        LiDAR position [m].
    params : ShapeParams

    Returns
    -------
    list of Measurement
        Round measurements of the parts; empty when the cluster is one part.
    """
    part, count = connected_parts(cells, width)
    if count < 2:
        return []
    found = []
    for label in range(count):
        members = part == label
        if not np.all(background[members]):
            continue
        measurement = _firm_circle(members, cell_centres, endpoints, endpoint_cells, sensor_xy,
                                   params)
        if measurement is not None:
            found.append(measurement)
    return found


def connected_parts(cells, width):
    """8-connected parts of a set of grid cells (cells with no empty cell between them).

    Parameters
    ----------
    cells : numpy.ndarray, shape (N,), int64
        Flat indices of the cells on a grid ``width`` cells wide (row-major), N >= 1.
    width : int

    Returns
    -------
    part : numpy.ndarray, shape (N,), int
        Part of each cell, 0 .. count - 1.
    count : int
    """
    rows, cols = np.divmod(np.asarray(cells, dtype=np.int64), int(width))
    patch = np.zeros((rows.max() - rows.min() + 1, cols.max() - cols.min() + 1), dtype=bool)
    patch[rows - rows.min(), cols - cols.min()] = True
    labels, count = ndimage.label(patch, structure=np.ones((3, 3), dtype=bool))
    return labels[rows - rows.min(), cols - cols.min()] - 1, count


def _firm_circle(members, cell_centres, endpoints, endpoint_cells, sensor_xy, params):
    """Round measurement of the cells ``members`` (mask) with a firm centre, or None.

    Firm: the largest axis of the fit's centre covariance is within ``circle_max_rms``.
    """
    in_part = members[endpoint_cells]
    if np.count_nonzero(in_part) < params.circle_min_points:
        return None
    measurement = measure_cluster(cell_centres[members], endpoints[in_part], sensor_xy, params)
    if (measurement.round and np.sqrt(np.linalg.eigvalsh(measurement.centre_covariance)[-1])
            <= params.circle_max_rms):
        return measurement
    return None


def round_part_split(cells, width, cell_centres, endpoints, endpoint_cells, sensor_xy, params):
    """Split a cluster that is not one circle into its parts, if each is a separate circle.

    DBSCAN joins obstacles whose cells come within its radius (0.5 m): two people walking side
    by side 0.4 m apart are one cluster from the first scan, so no track ever claims either of
    them (:func:`~dlgp_cbf_ros.perception.clustering.split_shared_clusters` needs two), and
    the cluster's bounding ellipse, between them, belongs to neither. The cluster is split
    when it has two or more 8-connected parts, every part is a circle with a firm centre (as
    in :func:`round_parts`), and no two of those circles overlap: two arcs of one obstacle
    whose middle is hidden (in the blind zone, behind a post) fit circles about the same
    centre, while separate obstacles cannot overlap. A part that is a line (a wall) leaves
    the cluster whole.

    Parameters
    ----------
    cells, width, cell_centres, endpoints, endpoint_cells, sensor_xy, params
        As in :func:`round_parts`.

    Returns
    -------
    list of numpy.ndarray or None
        Per part, the positions of its cells in ``cells``; None if the cluster stays whole.
    """
    part, count = connected_parts(cells, width)
    if count < 2:
        return None
    split = []
    for label in range(count):
        members = part == label
        measurement = _firm_circle(members, cell_centres, endpoints, endpoint_cells, sensor_xy,
                                   params)
        if measurement is None:
            return None
        split.append((np.flatnonzero(members), measurement))
    for k, (_, first) in enumerate(split):
        for _, second in split[k + 1:]:
            gap = np.hypot(first.ellipse.cx - second.ellipse.cx,
                           first.ellipse.cy - second.ellipse.cy)
            if gap < first.rim_radius + second.rim_radius:
                return None
    return [positions for positions, _ in split]

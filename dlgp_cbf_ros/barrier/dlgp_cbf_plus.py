"""DLGP-CBF+: a log-GP barrier whose zero level lies at a clearance the user sets in metres.

The paper's DLGP-CBF (:mod:`dlgp_cbf_ros.barrier.dlgp_cbf`) keeps from the GP what makes it
useful as a LiDAR barrier: it is fitted on the obstacle cells in one factorisation, stays
informative far from them, depends explicitly on the cell positions (so dh/dt follows from the
tracked velocities) and has exact derivatives. Its SE kernel with l = 0.9 m also interpolates
mu ~ 1 across gaps and makes h quadratic, not a distance, so where h = 0 lies depends on the
number and layout of the obstacles (docs/barrier.md, Barrier fidelity). This barrier changes the
kernel and the scaling, after Wu et al. (Log-GPIS, RA-L 2021):

    mu(p) = k~(p)^T a,  a = (K + nugget I)^-1 1,  k(p, q) = exp(-|p - q| / l),
    h(p) = -l log mu(p) - (robot_radius + safety_margin).

With the exponential (Matern 1/2) kernel, -l log k(p, q) = |p - q| exactly, so -l log mu is a
smooth minimum of the distances to the cells with temperature l; the GP weights a discount
cells that stand close together, so that a dense surface does not count more than a sparse one.
For any layout, with d_min the distance to the nearest weighted cell,

    d_min - l log(sum_i a_i) <= -l log mu <= d_min - l log(a_min),

so the zero level lies within a few l of ``robot_radius + safety_margin`` from the cells and
gaps are never merged (each side counts by its own distance); |grad h| <= 1 everywhere and
h grows like the distance far away, never saturating. See docs/barrier.md for the measurements that
chose l = 0.01 m.

Derivatives, exact for the fitted data, O(N) per evaluation after an O(N^2) fit. With
r_i = |p - d_i|, u_i = (p - d_i) / r_i, s = min_i r_i, e_i = exp(-(r_i - s) / l), S = sum a_i e_i:

* h = s - l log S - R;
* grad h = sum_i a_i e_i u_i / S;
* dmu/dt = sum_r (dk~_r/dd_r . v_r) a_r + k~^T da/dt, da/dt = -K^-1 (dK/dt) a. Writing
  z_i = (dK/dt a)_i = sum_j a_j g_ij . (v_i - v_j), g_ij = -K_ij (d_i - d_j) / (l r_ij) the
  kernel gradient, the second term is -k~^T w with w = K^-1 z, solved once in ``fit``. Hence
  dh/dt = (l sum_i e_i w_i - sum_i e_i a_i u_i . v_i) / S. For a rigid translation (all v_i
  equal) z = 0 and dh/dt = -grad h . v.

Rows per obstacle cluster (``max_rows`` > 1). One barrier over every cell is a single QP row:
when obstacles stand on two sides of the robot its gradient points away from the nearest one
only, and the filter may push the robot into the other (docs/limitations.md). With ``max_rows``
K > 1 the fitted points are split into clusters, the connected components of the graph that
links points nearer than ``2 (robot_radius + safety_margin)`` (the narrowest gap the robot
passes with its margin on both sides, so two obstacles the robot can stand between are never
one cluster), one barrier h_k is fitted per cluster and :meth:`DLGPCBFPlus.evaluate_rows`
returns the K rows with the smallest h_k. Requiring h_k >= 0 for every cluster is requiring
min_k h_k >= 0, the same safe set; :meth:`~DLGPCBFPlus.evaluate` then returns the smallest row.

Three options make the rows follow movers (off by default; docs/barrier.md, Rows for movers):

* ``split_speed`` > 0: two points whose velocities differ by more than ``split_speed`` are never
  linked. Within one cluster the smooth minimum (temperature l = 0.01 m) is the nearest point's
  distance and dh/dt that point's motion, so a mover that joins a static obstacle's cluster is
  invisible to the row until it is nearer than the static surface, and then the robot has no
  time left to get away. Split, the mover is a row of its own and the safe set is unchanged
  (min_k h_k over finer clusters is the same minimum).
* ``row_horizon`` tau > 0: after the K rows with the smallest h_k, up to K more of the closing
  clusters (dh_k/dt < 0) with the smallest h_k + tau dh_k/dt, the barrier tau seconds ahead if
  the robot stood still. With tau = 1 / alpha (the controller's ``alpha_gain``) that is the
  order of the rows' violation at u = 0, dh_k/dt + alpha h_k: a mover closing in at 0.5 m/s
  from h = 0.7 m is a row even when four static surfaces at h = 0.05-0.5 m fill the K nearest.
  The K nearest stay, so no row of the plain selection is lost.
* ``mover_headway`` T > 0: each cluster's h_k is lowered by T s_k, s_k the largest speed of its
  points (grad h_k and dh_k/dt as before): the robot keeps T seconds of a mover's own motion
  between them, so a mover that turns back toward a robot following it does not find the robot
  at its margin. Static clusters (s_k = 0) keep their zero level; with ``split_speed`` > 0 a
  mover's speed does not inflate the static obstacle beside it.
"""

import numpy as np
from numba import njit

from dlgp_cbf_ros.barrier.base import (BarrierStatus, BarrierValue, no_constraint, no_rows,
                                       TabulatedFit, validate_position)
from dlgp_cbf_ros.barrier.linalg import cholesky_solve, unit_label_weights

MAX_NUGGET = 1.0
# Columns of the evaluation table, one row per weighted cell: a_i, a_i v_i (2), w_i.
TABLE_COLUMNS = 4
# Below this distance [m] a query is on a cell and the cell's direction u_i is undefined: the
# cell then contributes no direction (the subgradient of the cone |p - d_i| at its apex).
COINCIDENT = 1e-12


@njit('float64[:, ::1](float64[:, ::1], float64)', cache=True)
def _exponential_kernel(points, length_scale):
    """exp(-|d_i - d_j| / l) for the (N, 2) ``points``, shape (N, N)."""
    count = points.shape[0]
    kernel = np.empty((count, count))
    for i in range(count):
        kernel[i, i] = 1.0
        for j in range(i + 1, count):
            dx = points[i, 0] - points[j, 0]
            dy = points[i, 1] - points[j, 1]
            kernel[i, j] = kernel[j, i] = np.exp(-np.sqrt(dx * dx + dy * dy) / length_scale)
    return kernel


@njit('Tuple((float64[:, ::1], float64[:, ::1], float64, boolean))'
      '(float64[:, ::1], float64[:, ::1], float64, float64, float64)', cache=True)
def _fit(points, velocities, length_scale, nugget, max_nugget):
    """Positive weights and the evaluation table (see ``TABLE_COLUMNS``) of one fit.

    Returns
    -------
    kept_points : ndarray, shape (n_used, 2)
    table : ndarray, shape (n_used, 4)
    used_nugget : float
    factorised : bool
    """
    keep, subset, factor, weights, used_nugget, factorised = unit_label_weights(
        _exponential_kernel(points, length_scale), nugget, max_nugget, True)
    if not factorised:
        return points, np.zeros((0, TABLE_COLUMNS)), used_nugget, False
    kept_points = points[keep]
    kept_velocities = velocities[keep]
    count = keep.shape[0]
    # z_i = sum_j a_j g_ij . (v_i - v_j), g_ij the gradient of the kernel at d_i - d_j.
    motion = np.zeros(count)
    for i in range(count):
        for j in range(count):
            dx = kept_points[i, 0] - kept_points[j, 0]
            dy = kept_points[i, 1] - kept_points[j, 1]
            distance = np.sqrt(dx * dx + dy * dy)
            if distance < COINCIDENT:
                continue
            scale = -weights[j] * subset[i, j] / (length_scale * distance)
            motion[i] += scale * (dx * (kept_velocities[i, 0] - kept_velocities[j, 0])
                                  + dy * (kept_velocities[i, 1] - kept_velocities[j, 1]))
    table = np.empty((count, TABLE_COLUMNS))
    table[:, 0] = weights
    table[:, 1] = weights * kept_velocities[:, 0]
    table[:, 2] = weights * kept_velocities[:, 1]
    table[:, 3] = cholesky_solve(factor, motion)
    return kept_points, table, used_nugget, True


@njit('Tuple((float64[:, ::1], float64[:, :, ::1], float64[:, ::1]))'
      '(float64[:, ::1], float64[:, ::1], float64[:, ::1], int64[::1], float64, float64)',
      cache=True)
def _evaluate(positions, points, table, starts, length_scale, zero_distance):
    """h, grad h and dh/dt of every cluster's barrier at M positions (module docstring).

    Cluster c holds the fitted rows ``starts[c]:starts[c + 1]`` of ``points`` and ``table``;
    returns arrays of shapes (C, M), (C, M, 2), (C, M).
    """
    queries = positions.shape[0]
    clusters = starts.shape[0] - 1
    h = np.empty((clusters, queries))
    grad = np.empty((clusters, queries, 2))
    dh_dt = np.empty((clusters, queries))
    distances = np.empty(points.shape[0])
    for c in range(clusters):
        first, last = starts[c], starts[c + 1]
        for q in range(queries):
            px, py = positions[q, 0], positions[q, 1]
            nearest = np.inf
            for i in range(first, last):
                dx = px - points[i, 0]
                dy = py - points[i, 1]
                distances[i] = np.sqrt(dx * dx + dy * dy)
                nearest = min(nearest, distances[i])
            weight_sum = gx = gy = toward = motion = 0.0
            for i in range(first, last):
                relative_kernel = np.exp(-(distances[i] - nearest) / length_scale)
                weighted = relative_kernel * table[i, 0]
                weight_sum += weighted
                motion += relative_kernel * table[i, 3]
                if distances[i] >= COINCIDENT:
                    ux = (px - points[i, 0]) / distances[i]
                    uy = (py - points[i, 1]) / distances[i]
                    gx += weighted * ux
                    gy += weighted * uy
                    toward += relative_kernel * (table[i, 1] * ux + table[i, 2] * uy)
            h[c, q] = nearest - length_scale * np.log(weight_sum) - zero_distance
            grad[c, q, 0] = gx / weight_sum
            grad[c, q, 1] = gy / weight_sum
            dh_dt[c, q] = (length_scale * motion - toward) / weight_sum
    return h, grad, dh_dt


@njit('int64[::1](float64[:, ::1], float64[:, ::1], float64, float64)', cache=True)
def cluster_labels(points, velocities, link_distance, split_speed):
    """Label the connected components of the points, linked when nearer than ``link_distance``.

    Parameters
    ----------
    points, velocities : ndarray, shape (N, 2)
        Points [m] and their velocities [m/s].
    link_distance : float
        Linking distance [m].
    split_speed : float
        Points whose velocities differ by more than this are not linked [m/s]; ``inf``: the
        velocities do not matter.

    Returns
    -------
    ndarray, shape (N,)
        Cluster label of each point, 0 .. n_clusters - 1, numbered by first point.
    """
    count = points.shape[0]
    labels = np.full(count, -1, dtype=np.int64)
    stack = np.empty(count, dtype=np.int64)
    limit = link_distance * link_distance
    speed_limit = split_speed * split_speed
    clusters = 0
    for seed in range(count):
        if labels[seed] >= 0:
            continue
        labels[seed] = clusters
        stack[0] = seed
        size = 1
        while size > 0:
            size -= 1
            i = stack[size]
            for j in range(count):
                if labels[j] < 0:
                    dx = points[i, 0] - points[j, 0]
                    dy = points[i, 1] - points[j, 1]
                    dvx = velocities[i, 0] - velocities[j, 0]
                    dvy = velocities[i, 1] - velocities[j, 1]
                    if dx * dx + dy * dy < limit and dvx * dvx + dvy * dvy <= speed_limit:
                        labels[j] = clusters
                        stack[size] = j
                        size += 1
        clusters += 1
    return labels


class DLGPCBFPlus(TabulatedFit):
    """Log-GP distance barrier with h = 0 at ``robot_radius + safety_margin`` from the cells.

    Parameters
    ----------
    length_scale : float
        Length l of the exponential kernel [m], the temperature of the smooth minimum: the
        zero level sits within a few l of its target (default 0.01).
    robot_radius : float
        Radius of the disc around the evaluation point (the leading point) that must stay
        clear [m], >= 0 (default 0.124, the TurtleBot3 Burger's outer radius).
    safety_margin : float
        Clearance kept between that disc and the obstacle cells [m] (default 0.1).
    nugget : float
        Term added to K's diagonal [-] (default 1e-6; the exponential kernel's K is well
        conditioned on cells, so the nugget hardly moves h).
    max_rows : int
        Constraint rows returned by :meth:`evaluate_rows`, >= 1 (default 1: one barrier over
        every point). Above 1, one barrier per obstacle cluster (module docstring).
    split_speed : float
        With ``max_rows`` > 1: points whose velocities differ by more than this are never one
        cluster [m/s], >= 0; 0 (default): clusters by distance only (module docstring).
    row_horizon : float
        With ``max_rows`` > 1 and > 0 [s]: after the ``max_rows`` rows with the smallest h, up
        to ``max_rows`` closing ones more, those with the smallest h + row_horizon dh/dt
        (module docstring); 0 (default): only the smallest h.
    mover_headway : float
        T [s], >= 0: every cluster's h is lowered by T times the largest speed of its points;
        0 (default): not (module docstring).

    Raises
    ------
    ValueError
        If a parameter is out of range.
    """

    def __init__(self, length_scale=0.01, robot_radius=0.124, safety_margin=0.1, nugget=1e-6,
                 max_rows=1, split_speed=0.0, row_horizon=0.0, mover_headway=0.0):
        if not (np.isfinite(length_scale) and length_scale > 0):
            raise ValueError(f'length_scale must be positive and finite, got {length_scale}')
        for name, value in (('robot_radius', robot_radius), ('safety_margin', safety_margin),
                            ('nugget', nugget), ('split_speed', split_speed),
                            ('row_horizon', row_horizon), ('mover_headway', mover_headway)):
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f'{name} must be >= 0 and finite, got {value}')
        if isinstance(max_rows, bool) or int(max_rows) != max_rows or max_rows < 1:
            raise ValueError(f'max_rows must be an integer >= 1, got {max_rows}')
        self.length_scale = float(length_scale)
        self.max_rows = int(max_rows)
        self.robot_radius = float(robot_radius)
        self.safety_margin = float(safety_margin)
        self.nugget = float(nugget)
        self.split_speed = float(split_speed)
        self.row_horizon = float(row_horizon)
        self.mover_headway = float(mover_headway)
        self._reset(TABLE_COLUMNS)
        self._cluster_starts = np.zeros(1, dtype=np.int64)
        self._cluster_headways = np.zeros(0)

    @property
    def zero_distance(self):
        """Distance from the cells at which h = 0 is intended [m]: radius + margin."""
        return self.robot_radius + self.safety_margin

    @property
    def weights(self):
        """GP weights a = (K + nugget I)^-1 1 on :attr:`points`, shape (n_used,) [-]."""
        return self._table[:, 0].copy()

    @property
    def link_distance(self):
        """Points nearer than this are one cluster when ``max_rows`` > 1 [m]."""
        return 2.0 * self.zero_distance

    @property
    def rows_per_point(self):
        """Most rows :meth:`evaluate_rows` returns: ``max_rows``, doubled by ``row_horizon``."""
        doubled = self.row_horizon > 0 and self.max_rows > 1
        return self.max_rows * (2 if doubled else 1)

    @property
    def cluster_count(self):
        """Number of barriers of the last fit (1 with ``max_rows`` = 1 and data, 0 without)."""
        return len(self._cluster_starts) - 1

    def _solve(self, points, velocities):
        if self.max_rows == 1:
            kept_points, table, used, factorised = _fit(points, velocities, self.length_scale,
                                                        self.nugget, MAX_NUGGET)
            self._cluster_starts = np.array([0, len(kept_points)], dtype=np.int64)
            self._cluster_headways = self._headways(velocities, [0, len(velocities)])
            return kept_points, table, used, factorised
        labels = cluster_labels(points, velocities, self.link_distance,
                                self.split_speed if self.split_speed > 0 else np.inf)
        # Sorted by cluster, each cluster is a contiguous block of rows (no copies per cluster).
        order = np.argsort(labels, kind='stable')
        points, velocities = points[order], velocities[order]
        bounds = np.concatenate([[0], np.cumsum(np.bincount(labels))])
        kept, tables, starts, used_nugget = [], [], [0], self.nugget
        for first, last in zip(bounds[:-1], bounds[1:]):
            cluster_points, table, used, factorised = _fit(
                points[first:last], velocities[first:last], self.length_scale, self.nugget,
                MAX_NUGGET)
            if not factorised:
                return points, np.zeros((0, TABLE_COLUMNS)), used, False
            kept.append(cluster_points)
            tables.append(table)
            starts.append(starts[-1] + len(cluster_points))
            used_nugget = max(used_nugget, used)
        self._cluster_starts = np.array(starts, dtype=np.int64)
        self._cluster_headways = self._headways(velocities, bounds)
        return np.concatenate(kept), np.concatenate(tables), used_nugget, True

    def _headways(self, velocities, bounds):
        """mover_headway x the largest speed of each cluster's points, shape (C,) [m]."""
        if self.mover_headway == 0 or len(velocities) == 0:
            return np.zeros(len(bounds) - 1)
        speeds = np.hypot(velocities[:, 0], velocities[:, 1])
        return np.array([self.mover_headway * speeds[first:last].max()
                         for first, last in zip(bounds[:-1], bounds[1:])])

    def fit(self, points, velocities=None):
        self._cluster_starts = np.zeros(1, dtype=np.int64)
        self._cluster_headways = np.zeros(0)
        return super().fit(points, velocities)

    fit.__doc__ = TabulatedFit.fit.__doc__

    def _cluster_values(self, positions):
        """h, grad h and dh/dt of every cluster's barrier, shapes (C, M), (C, M, 2), (C, M)."""
        h, grad, dh_dt = _evaluate(np.ascontiguousarray(positions), self._points, self._table,
                                   self._cluster_starts, self.length_scale, self.zero_distance)
        if self.mover_headway > 0:
            h = h - self._cluster_headways[:, None]
        return h, grad, dh_dt

    def _evaluate_rows(self, positions):
        if len(self._points) == 0:
            return no_constraint(len(positions))
        h, grad, dh_dt = self._cluster_values(positions)
        nearest = np.argmin(h, axis=0)
        columns = np.arange(len(positions))
        return BarrierValue(h[nearest, columns], grad[nearest, columns],
                            dh_dt[nearest, columns], BarrierStatus.OK)

    def evaluate_rows(self, position):
        """Constraint rows at one position: the ``max_rows`` cluster barriers with smallest h.

        ``position`` and the ValueError as :meth:`evaluate`. Returns a BarrierValue with ``h``
        (R,) [m], ``grad`` (R, 2) [-] and ``dh_dt`` (R,) [m/s], R = min(max_rows, clusters),
        sorted by h; with ``row_horizon`` > 0 followed by up to ``max_rows`` closing clusters
        sorted by h + row_horizon dh/dt. R = 0 and status ``NO_CONSTRAINT`` without data.
        """
        position = validate_position(position)[None, :]
        if len(self._points) == 0:
            return no_rows()
        h, grad, dh_dt = self._cluster_values(position)
        order = np.argsort(h[:, 0], kind='stable')
        if self.row_horizon > 0:
            rest = order[self.max_rows:]
            closing = rest[dh_dt[rest, 0] < 0.0]
            ahead = h[closing, 0] + self.row_horizon * dh_dt[closing, 0]
            urgent = closing[np.argsort(ahead, kind='stable')[:self.max_rows]]
            order = np.concatenate([order[:self.max_rows], urgent])
        else:
            order = order[:self.max_rows]
        return BarrierValue(h[order, 0], grad[order, 0], dh_dt[order, 0], BarrierStatus.OK)

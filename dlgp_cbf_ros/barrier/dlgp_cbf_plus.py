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
"""

import numpy as np
from numba import njit

from dlgp_cbf_ros.barrier.base import BarrierStatus, BarrierValue, no_constraint, TabulatedFit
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


@njit('Tuple((float64[::1], float64[:, ::1], float64[::1]))'
      '(float64[:, ::1], float64[:, ::1], float64[:, ::1], float64, float64)', cache=True)
def _evaluate(positions, points, table, length_scale, zero_distance):
    """h, grad h and dh/dt at M positions from a fit's table (formulas: module docstring)."""
    queries = positions.shape[0]
    count = points.shape[0]
    h = np.empty(queries)
    grad = np.empty((queries, 2))
    dh_dt = np.empty(queries)
    distances = np.empty(count)
    for q in range(queries):
        px, py = positions[q, 0], positions[q, 1]
        nearest = np.inf
        for i in range(count):
            dx = px - points[i, 0]
            dy = py - points[i, 1]
            distances[i] = np.sqrt(dx * dx + dy * dy)
            nearest = min(nearest, distances[i])
        weight_sum = gx = gy = toward = motion = 0.0
        for i in range(count):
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
        h[q] = nearest - length_scale * np.log(weight_sum) - zero_distance
        grad[q, 0] = gx / weight_sum
        grad[q, 1] = gy / weight_sum
        dh_dt[q] = (length_scale * motion - toward) / weight_sum
    return h, grad, dh_dt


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

    Raises
    ------
    ValueError
        If a parameter is out of range.
    """

    def __init__(self, length_scale=0.01, robot_radius=0.124, safety_margin=0.1, nugget=1e-6):
        if not (np.isfinite(length_scale) and length_scale > 0):
            raise ValueError(f'length_scale must be positive and finite, got {length_scale}')
        for name, value in (('robot_radius', robot_radius), ('safety_margin', safety_margin),
                            ('nugget', nugget)):
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f'{name} must be >= 0 and finite, got {value}')
        self.length_scale = float(length_scale)
        self.robot_radius = float(robot_radius)
        self.safety_margin = float(safety_margin)
        self.nugget = float(nugget)
        self._reset(TABLE_COLUMNS)

    @property
    def zero_distance(self):
        """Distance from the cells at which h = 0 is intended [m]: radius + margin."""
        return self.robot_radius + self.safety_margin

    @property
    def weights(self):
        """GP weights a = (K + nugget I)^-1 1 on :attr:`points`, shape (n_used,) [-]."""
        return self._table[:, 0].copy()

    def _solve(self, points, velocities):
        return _fit(points, velocities, self.length_scale, self.nugget, MAX_NUGGET)

    def _evaluate_rows(self, positions):
        if len(self._points) == 0:
            return no_constraint(len(positions))
        h, grad, dh_dt = _evaluate(np.ascontiguousarray(positions), self._points, self._table,
                                   self.length_scale, self.zero_distance)
        return BarrierValue(h, grad, dh_dt, BarrierStatus.OK)

"""Dynamic Log-Gaussian-Process Control Barrier Function (the paper's eq. for h(x, D)).

h(p, D) = -c_s log mu(p, D) - d_shift,  mu = k~(p)^T a,  a = (K + nugget I)^-1 1,

with the SE kernel k(p, q) = exp(-|p - q|^2 / (2 l^2)) and labels Y = 1.

Numerics (see docs/barrier.md, Design and numerics, for the measurements behind each choice):

* One guarded Cholesky factorisation per :meth:`DLGPCBF.fit` (more only when positive weights
  prune points); every quantity an evaluation needs that depends only on the data is
  precomputed there, in a table of six columns per point, so that an evaluation is one pass over
  the points.
* The fit after the kernel matrix and the evaluations are compiled with numba (see
  :mod:`dlgp_cbf_ros.barrier.linalg` for why).
* mu is evaluated as exp(-s_min) * S with s_i = |p - d_i|^2 / (2 l^2) and
  S = sum_i a_i exp(-(s_i - s_min)), so log mu = -s_min + log S never underflows far away.
* dh/dt keeps the K^-1 term of the paper's Kronecker formula. With b = K^-1 k~,
  dmu/dd_r = a_r k~_r (p - d_r) / l^2 + (1 / l^2) sum_j K_rj (d_r - d_j) (b_r a_j + a_r b_j),
  and sum_r dmu/dd_r . v_r collapses to k~^T (K^-1 z) / l^2 plus O(N) terms, where the vector
  z (N,) depends only on the data. K^-1 z is solved once in ``fit``, so an evaluation costs O(N).
* ``weights='positive'`` (default) makes every weight a_i positive by pruning, so mu > 0
  everywhere and h is finite and smooth in the whole plane; ``weights='paper'`` keeps the
  literal weights, for which mu <= 0 (h undefined) happens on real scans.
"""

import numpy as np
from numba import njit

from dlgp_cbf_ros.barrier.base import (BarrierStatus, BarrierValue, no_constraint, se_kernel,
                                       TabulatedFit)
from dlgp_cbf_ros.barrier.linalg import cholesky_solve, unit_label_weights

WEIGHT_MODES = ('positive', 'paper')
MAX_NUGGET = 1.0

# Columns of the evaluation table built by the fit, one row per point d_i with weight a_i:
# a_i, a_i d_i (2), a_i v_i (2), and (K^-1 z)_i - a_i d_i . v_i (the motion term, see _fit).
TABLE_COLUMNS = 6


@njit('Tuple((float64[:, ::1], float64[:, ::1], float64, boolean))'
      '(float64[:, ::1], float64[:, ::1], float64[:, ::1], float64, float64, boolean)',
      cache=True)
def _fit(kernel, points, velocities, nugget, max_nugget, positive_weights):
    """Weights, pruning and the evaluation table of a DLGP-CBF fit.

    Parameters
    ----------
    kernel : ndarray, shape (N, N)
        SE kernel matrix of ``points`` without nugget [-].
    points, velocities : ndarray, shape (N, 2)
        Obstacle points [m] and their velocities [m/s].
    nugget, max_nugget : float
        Requested and largest diagonal term [-].
    positive_weights : bool
        Drop points with a weight <= 0 and solve again until every weight is positive.

    Returns
    -------
    kept_points : ndarray, shape (n_used, 2)
        The points that carry a weight [m].
    table : ndarray, shape (n_used, 6)
        The evaluation table (see ``TABLE_COLUMNS``).
    used_nugget : float
        Diagonal term of the last factorisation [-].
    factorised : bool
        False if the kernel matrix could not be factorised (not PSD).
    """
    keep, subset, factor, alpha, used_nugget, factorised = unit_label_weights(
        kernel, nugget, max_nugget, positive_weights)
    if not factorised:
        return points, np.zeros((0, TABLE_COLUMNS)), used_nugget, False
    kept_points = points[keep]
    kept_velocities = velocities[keep]
    x, y = kept_points[:, 0], kept_points[:, 1]
    vx, vy = kept_velocities[:, 0], kept_velocities[:, 1]
    point_dot_velocity = x * vx + y * vy
    # Columns 0-4 are final; column 5 holds a (d . v) until the motion term is known.
    table = np.empty((keep.shape[0], TABLE_COLUMNS))
    table[:, 0] = alpha
    table[:, 1] = alpha * x
    table[:, 2] = alpha * y
    table[:, 3] = alpha * vx
    table[:, 4] = alpha * vy
    table[:, 5] = alpha * point_dot_velocity
    # The K^-1 term of dmu/dt: with b = K^-1 k~, sum_r v_r . sum_j K_rj (d_r - d_j)
    # (b_r a_j + a_r b_j) = b^T z, z_r = (d_r . v_r) (K a)_r - v_r . (K (a D))_r
    # + (K (a (D . V)))_r - d_r . (K (a V))_r, i.e. one product K @ table. K's diagonal
    # multiplies d_r - d_r = 0, and the derivative of K + nugget I is that of K, so the kernel
    # without nugget is used.
    products = subset @ table
    z = (point_dot_velocity * products[:, 0] - vx * products[:, 1] - vy * products[:, 2]
         - x * products[:, 3] - y * products[:, 4] + products[:, 5])
    table[:, 5] = cholesky_solve(factor, z) - table[:, 5]
    return kept_points, table, used_nugget, True


@njit('Tuple((float64[::1], float64[:, ::1], float64[::1], boolean))'
      '(float64[:, ::1], float64[:, ::1], float64[:, ::1], float64, float64, float64)',
      cache=True)
def _evaluate(positions, points, table, length_scale, c_s, d_shift):
    """h, grad h and dh/dt at M positions from a fit's table; NaN rows where mu <= 0.

    With s_i = |p - d_i|^2 / (2 l^2), s = min_i s_i and r_i = exp(s - s_i), the sums
    [S, G, T, U] = r^T table give mu = exp(-s) S, so log mu = log S - s never underflows;
    grad mu and dmu/dt carry the same factor exp(-s), which cancels in grad h = -c_s grad mu / mu:
    grad h = -c_s (G - p S) / (l^2 S), dh/dt = -c_s (p . T + U) / (l^2 S).

    Returns
    -------
    h : ndarray, shape (M,)
    grad : ndarray, shape (M, 2)
    dh_dt : ndarray, shape (M,)
    defined : bool
        False if mu <= 0 at any position (only possible with the paper's weights).
    """
    queries = positions.shape[0]
    count = points.shape[0]
    inv_l2 = 1.0 / (length_scale * length_scale)
    h = np.empty(queries)
    grad = np.empty((queries, 2))
    dh_dt = np.empty(queries)
    scaled = np.empty(count)
    sums = np.empty(TABLE_COLUMNS)
    defined = True
    for q in range(queries):
        px, py = positions[q, 0], positions[q, 1]
        nearest = np.inf
        for i in range(count):
            dx = points[i, 0] - px
            dy = points[i, 1] - py
            scaled[i] = 0.5 * inv_l2 * (dx * dx + dy * dy)
            nearest = min(nearest, scaled[i])
        sums[:] = 0.0
        for i in range(count):
            relative_kernel = np.exp(nearest - scaled[i])
            for column in range(TABLE_COLUMNS):
                sums[column] += relative_kernel * table[i, column]
        weight_sum = sums[0]
        if weight_sum > 0.0:
            factor = -c_s * inv_l2 / weight_sum
            h[q] = -c_s * (np.log(weight_sum) - nearest) - d_shift
            grad[q, 0] = factor * (sums[1] - px * weight_sum)
            grad[q, 1] = factor * (sums[2] - py * weight_sum)
            dh_dt[q] = factor * (px * sums[3] + py * sums[4] + sums[5])
        else:
            h[q] = grad[q, 0] = grad[q, 1] = dh_dt[q] = np.nan
            defined = False
    return h, grad, dh_dt, defined


class DLGPCBF(TabulatedFit):
    """The DLGP-CBF barrier of the paper, with exact O(N) derivatives after an O(N^3) fit.

    Parameters
    ----------
    length_scale : float
        SE kernel length scale l [m] (paper: 0.9).
    c_s : float
        Scaling factor c_s of the log [-] (paper: 1).
    d_shift : float
        Safety margin adjustment d_shift [-] (paper: 0.1); h = -d_shift on the data.
    nugget : float
        Term added to K's diagonal [-]. Larger values condition K better but shrink the unsafe
        set: for a single point h = 0 at r = l sqrt(2 (d_shift / c_s - log(1 + nugget))).
    weights : {'positive', 'paper'}
        ``'positive'`` (default): after solving a = (K + nugget I)^-1 1, points whose weight is
        not positive are dropped and the system is solved again on the remaining points until all
        weights are positive. The result is the paper's h for a subset of the data, so its
        derivatives are exact, mu > 0 everywhere and h -> +inf far away. ``'paper'``: the literal
        weights; mu may be <= 0 and evaluations there report ``BarrierStatus.UNDEFINED``.

    Raises
    ------
    ValueError
        If a parameter is out of range.
    """

    def __init__(self, length_scale=0.9, c_s=1.0, d_shift=0.1, nugget=1e-4, weights='positive'):
        if not (np.isfinite(length_scale) and length_scale > 0):
            raise ValueError(f'length_scale must be positive and finite, got {length_scale}')
        if not (np.isfinite(c_s) and c_s > 0):
            raise ValueError(f'c_s must be positive and finite, got {c_s}')
        if not np.isfinite(d_shift):
            raise ValueError(f'd_shift must be finite, got {d_shift}')
        if not (np.isfinite(nugget) and nugget >= 0):
            raise ValueError(f'nugget must be >= 0 and finite, got {nugget}')
        if weights not in WEIGHT_MODES:
            raise ValueError(f'weights must be one of {WEIGHT_MODES}, got {weights!r}')
        self.length_scale = float(length_scale)
        self.c_s = float(c_s)
        self.d_shift = float(d_shift)
        self.nugget = float(nugget)
        self.weights = weights
        self._reset(TABLE_COLUMNS)

    @property
    def alpha(self):
        """Weights a = (K + nugget I)^-1 1 on :attr:`points`, shape (n_used,) [-]."""
        return self._table[:, 0].copy()

    def _solve(self, points, velocities):
        return _fit(se_kernel(points, points, self.length_scale), points, velocities,
                    self.nugget, MAX_NUGGET, self.weights == 'positive')

    def _evaluate_rows(self, positions):
        if len(self._points) == 0:
            return no_constraint(len(positions))
        h, grad, dh_dt, defined = _evaluate(
            np.ascontiguousarray(positions), self._points, self._table, self.length_scale,
            self.c_s, self.d_shift)
        return BarrierValue(h, grad, dh_dt,
                            BarrierStatus.OK if defined else BarrierStatus.UNDEFINED)

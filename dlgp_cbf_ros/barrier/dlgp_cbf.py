"""Dynamic Log-Gaussian-Process Control Barrier Function (the paper's eq. for h(x, D)).

h(p, D) = -c_s log mu(p, D) - d_shift,  mu = k~(p)^T a,  a = (K + nugget I)^-1 1,

with the SE kernel k(p, q) = exp(-|p - q|^2 / (2 l^2)) and labels Y = 1.

Numerics (see the README's Barrier section for the measurements behind each choice):

* One guarded Cholesky factorisation per :meth:`DLGPCBF.fit`; every quantity an evaluation
  needs that depends only on the data is precomputed there.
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

from dlgp_cbf_ros.barrier.base import (BarrierStatus, BarrierValue, cholesky_solve, FitStatus,
                                       guarded_cholesky, no_constraint, RowEvaluation,
                                       squared_distances, validate_fit_inputs)

WEIGHT_MODES = ('positive', 'paper')


class DLGPCBF(RowEvaluation):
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
        self._points = np.zeros((0, 2))
        self._velocities = np.zeros((0, 2))
        self._alpha = np.zeros(0)
        self._motion_weights = np.zeros(0)
        self._point_dot_velocity = np.zeros(0)
        self._fit_status = FitStatus(0, 0, self.nugget, False, 'not fitted')

    @property
    def points(self):
        """Points carrying a weight after the last fit, shape (n_used, 2) [m]."""
        return self._points.copy()

    @property
    def alpha(self):
        """Weights a = (K + nugget I)^-1 1 on :attr:`points`, shape (n_used,) [-]."""
        return self._alpha.copy()

    @property
    def fit_status(self):
        """The :class:`FitStatus` of the last fit."""
        return self._fit_status

    def fit(self, points, velocities=None):
        """Fit the barrier to obstacle points and their velocities (one factorisation).

        Parameters
        ----------
        points : array_like, shape (N, 2)
            Obstacle cell centres D in the world frame [m]; used exactly as given (downsample
            beforehand with :mod:`dlgp_cbf_ros.barrier.sampling`). N = 0 is allowed.
        velocities : array_like, shape (N, 2), optional
            Velocities V of the points [m/s]; zeros (static obstacles) if omitted.

        Returns
        -------
        FitStatus

        Raises
        ------
        ValueError
            On wrong shapes or NaN / infinite values.
        """
        points, velocities = validate_fit_inputs(points, velocities)
        count = len(points)
        if count == 0:
            self._points, self._velocities = points, velocities
            self._alpha = self._motion_weights = self._point_dot_velocity = np.zeros(0)
            self._fit_status = FitStatus(0, 0, self.nugget, False, 'no obstacle points')
            return self._fit_status

        full_kernel = np.exp(squared_distances(points, points) / (-2.0 * self.length_scale ** 2))
        keep = np.arange(count)
        kernel = full_kernel
        while True:
            factor, used_nugget = guarded_cholesky(kernel, self.nugget)
            alpha = cholesky_solve(factor, np.ones(len(keep)))
            if self.weights == 'paper' or np.all(alpha > 0):
                break
            # At least one weight is positive: (K + nugget I) a = 1 with K > 0 elementwise rules
            # out a <= 0, so the loop ends.
            keep = keep[alpha > 0]
            kernel = full_kernel[np.ix_(keep, keep)]

        points, velocities = points[keep], velocities[keep]
        self._points, self._velocities, self._alpha = points, velocities, alpha
        self._point_dot_velocity = np.einsum('nk,nk->n', points, velocities)
        self._motion_weights = cholesky_solve(
            factor, self._kernel_motion_vector(kernel, points, velocities, alpha))
        pruned = count - len(keep)
        raised = used_nugget > self.nugget
        notes = []
        if raised:
            notes.append(f'nugget raised to {used_nugget:.1e} for the factorisation')
        if pruned:
            notes.append(f'{pruned} of {count} points pruned for positive weights')
        self._fit_status = FitStatus(count, len(keep), used_nugget, bool(raised),
                                     '; '.join(notes) or f'fitted {count} points')
        return self._fit_status

    @staticmethod
    def _kernel_motion_vector(kernel, points, velocities, alpha):
        """Vector z (N,) such that the K^-1 term of dmu/dt equals b^T z / l^2, b = K^-1 k~.

        sum_r v_r . sum_j K_rj (d_r - d_j) (b_r a_j + a_r b_j) = b^T z with
        z_r = (d_r . v_r) (K a)_r - v_r . (K (a D))_r + (K (a (D . V)))_r - d_r . (K (a V))_r.
        K's diagonal does not matter (it multiplies d_r - d_r = 0); K a etc. use the kernel
        without nugget as the derivative of K + nugget I is that of K.
        """
        point_dot_velocity = np.einsum('nk,nk->n', points, velocities)
        weighted = np.column_stack([alpha, alpha[:, None] * points,
                                    alpha * point_dot_velocity, alpha[:, None] * velocities])
        products = kernel @ weighted
        k_alpha, k_alpha_points = products[:, 0], products[:, 1:3]
        k_alpha_dv, k_alpha_velocities = products[:, 3], products[:, 4:6]
        return (point_dot_velocity * k_alpha
                - np.einsum('nk,nk->n', velocities, k_alpha_points)
                + k_alpha_dv
                - np.einsum('nk,nk->n', points, k_alpha_velocities))

    def _evaluate_rows(self, positions):
        count = len(positions)
        if len(self._points) == 0:
            return no_constraint(count)
        inv_l2 = 1.0 / self.length_scale ** 2
        # Offsets d_i - p, shape (M, N, 2); broadcasting is cheaper than cdist for one query.
        offsets = self._points[None, :, :] - positions[:, None, :]
        scaled = np.einsum('mnk,mnk->mn', offsets, offsets) * (0.5 * inv_l2)
        nearest = scaled.min(axis=1)
        # Kernel values relative to the nearest point: mu = exp(-nearest) * weighted_sum.
        relative_kernel = np.exp(nearest[:, None] - scaled)
        weighted = relative_kernel * self._alpha
        weighted_sum = weighted.sum(axis=1)
        defined = weighted_sum > 0
        # Undefined rows (weights='paper' only) get a dummy divisor and are set to NaN below.
        divisor = np.where(defined, weighted_sum, 1.0)
        h = -self.c_s * (np.log(divisor) - nearest) - self.d_shift
        # grad h = -c_s grad mu / mu = -c_s sum_i a_i k_i (d_i - p) / (l^2 mu).
        grad = np.einsum('mn,mnk->mk', weighted, offsets) * (
            -self.c_s * inv_l2 / divisor[:, None])
        # sum_r dmu/dd_r . v_r / mu = [p . sum_r w_r v_r - sum_r w_r d_r . v_r + k~^T K^-1 z]
        # / (l^2 mu), all terms scaled by the same exp(-nearest).
        dmu_dt = (np.einsum('mk,mk->m', positions, weighted @ self._velocities)
                  - weighted @ self._point_dot_velocity
                  + relative_kernel @ self._motion_weights)
        dh_dt = -self.c_s * inv_l2 * dmu_dt / divisor
        h[~defined] = np.nan
        grad[~defined] = np.nan
        dh_dt[~defined] = np.nan
        status = BarrierStatus.OK if np.all(defined) else BarrierStatus.UNDEFINED
        return BarrierValue(h, grad, dh_dt, status)

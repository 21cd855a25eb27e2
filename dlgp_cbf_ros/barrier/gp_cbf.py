"""GP-CBF baseline (Keyumarsi, Atman, Gusrialdi, RA-L 2024) as its authors published it.

h(p) = m + k~(p)^T (K + noise I)^-1 (Y - m) - robot_radius, with prior mean m = 1 ("safe"),
labels Y = -1 on the unsafe samples (LiDAR returns closer than the sensing distance) and the
kernel sigma_f^2 exp(-|p - q|^2 / (2 l^2)).

Difference from the published code: the noise term is added to K's diagonal only. The published
code also adds it to the cross covariance k~, which biases h near the data and breaks the
interpolation property; that is a bug, not part of the method.

The sample selection (returns within the sensing distance, greedy ``d_sample`` filtering) is an
explicit step in :mod:`dlgp_cbf_ros.barrier.sampling`; :meth:`GPCBF.fit` uses exactly the points
it is given. Obstacle motion is not modelled: the published QP row
grad h . u + gamma h - c >= 0 uses a constant c = ``motion_bound``, which this class exposes as
dh/dt = -motion_bound so that controllers can use the row grad h . u + dh/dt + gamma h >= 0 for
both barriers.
"""

import numpy as np

from dlgp_cbf_ros.barrier.base import (BarrierStatus, BarrierValue, no_constraint, se_kernel,
                                       TabulatedFit)
from dlgp_cbf_ros.barrier.linalg import cholesky_solve, cholesky_with_nugget

MAX_NOISE = 1.0


class GPCBF(TabulatedFit):
    """GP-CBF with the published parameters.

    Parameters
    ----------
    length_scale : float
        SE kernel length scale l [m] (published: 0.17).
    signal_std : float
        Kernel amplitude sigma_f [-] (published: 1).
    noise : float
        Observation noise variance sigma_y^2 added to K's diagonal [-] (published: 1e-4, from
        the authors' hyperparameters [l, sigma_f, sigma_y] = [0.17, 1, 1e-2]).
    prior_mean : float
        Constant prior mean m, the "safe" value far from data [-] (published: 1).
    unsafe_label : float
        Label of every training point [-] (published: -1).
    robot_radius : float
        Subtracted from the GP mean [m] (published: 0.1).
    motion_bound : float
        Constant c standing in for obstacle motion [1/s] (published: 0.4); evaluations report
        dh/dt = -motion_bound.

    ``fit(points, velocities=None)`` takes the unsafe samples, already selected (see
    :func:`sampling.gp_cbf_samples`); velocities are accepted for interface compatibility with
    :class:`DLGPCBF`, validated, and not used.

    Raises
    ------
    ValueError
        If a parameter is out of range.
    """

    diagonal_term = 'noise'

    def __init__(self, length_scale=0.17, signal_std=1.0, noise=1e-4, prior_mean=1.0,
                 unsafe_label=-1.0, robot_radius=0.1, motion_bound=0.4):
        for name, value in (('length_scale', length_scale), ('signal_std', signal_std)):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be positive and finite, got {value}')
        for name, value in (('noise', noise), ('robot_radius', robot_radius),
                            ('motion_bound', motion_bound)):
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f'{name} must be >= 0 and finite, got {value}')
        for name, value in (('prior_mean', prior_mean), ('unsafe_label', unsafe_label)):
            if not np.isfinite(value):
                raise ValueError(f'{name} must be finite, got {value}')
        self.length_scale = float(length_scale)
        self.signal_variance = float(signal_std) ** 2
        self.noise = float(noise)
        self.prior_mean = float(prior_mean)
        self.unsafe_label = float(unsafe_label)
        self.robot_radius = float(robot_radius)
        self.motion_bound = float(motion_bound)
        self._reset(1)

    def _kernel(self, queries, points):
        return self.signal_variance * se_kernel(queries, points, self.length_scale)

    def _solve(self, points, velocities):
        # velocities are validated by fit and not used: the published barrier is static.
        factor, used_noise, factorised = cholesky_with_nugget(
            self._kernel(points, points), self.noise, MAX_NOISE)
        if not factorised:
            return points, np.zeros((0, 1)), used_noise, False
        centred_labels = np.full(len(points), self.unsafe_label - self.prior_mean)
        return points, cholesky_solve(factor, centred_labels)[:, None], used_noise, True

    def _evaluate_rows(self, positions):
        count = len(positions)
        if len(self._points) == 0:
            return no_constraint(count)
        weighted = self._kernel(positions, self._points) * self._table[:, 0]
        weighted_sum = weighted.sum(axis=1)
        h = self.prior_mean + weighted_sum - self.robot_radius
        grad = (weighted @ self._points - weighted_sum[:, None] * positions) / (
            self.length_scale ** 2)
        return BarrierValue(h, grad, np.full(count, -self.motion_bound), BarrierStatus.OK)

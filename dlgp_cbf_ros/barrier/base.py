"""Shared pieces of the GP barriers: result types, input validation, the SE kernel.

No rclpy. Both :class:`~dlgp_cbf_ros.barrier.DLGPCBF` and :class:`~dlgp_cbf_ros.barrier.GPCBF`
return the same :class:`BarrierValue` so that a controller can swap one barrier for the other.
The kernel exponents are compiled with numba, like :mod:`dlgp_cbf_ros.barrier.linalg` (see
there why).
"""

import enum
from dataclasses import dataclass, replace

import numpy as np
from numba import njit

from dlgp_cbf_ros.barrier.linalg import require_factorised
from dlgp_cbf_ros.validation import finite_array


class BarrierStatus(str, enum.Enum):
    """How trustworthy one evaluation is.

    ``OK``
        h, grad and dh/dt are finite and exact for the fitted data.
    ``NO_CONSTRAINT``
        No obstacle data (N = 0): h = +inf, grad = 0, dh/dt = 0. A QP must drop the row.
    ``UNDEFINED``
        Only with ``DLGPCBF(weights='paper')``: mu <= 0 at the query, so log mu and h do not
        exist; h, grad and dh/dt are NaN there. The default weights never produce it.
    """

    OK = 'ok'
    NO_CONSTRAINT = 'no_constraint'
    UNDEFINED = 'undefined'


@dataclass(frozen=True)
class BarrierValue:
    """Barrier value and derivatives at one query point (or at M points, as arrays).

    Attributes
    ----------
    h : float or ndarray, shape (M,)
        Barrier value [-]; the safe set is h >= 0.
    grad : ndarray, shape (2,) or (M, 2)
        dh/dp at the query [1/m].
    dh_dt : float or ndarray, shape (M,)
        Partial time derivative of h from the obstacles' motion [1/s]. For GP-CBF this is the
        constant ``-motion_bound`` its authors use in place of the obstacle motion.
    status : BarrierStatus
        ``UNDEFINED`` if any of the M points is undefined (those entries are NaN).
    """

    h: object
    grad: np.ndarray
    dh_dt: object
    status: BarrierStatus

    @property
    def constrained(self):
        """False when there is no obstacle data and therefore no constraint."""
        return self.status is not BarrierStatus.NO_CONSTRAINT


def without_receding_credit(rows):
    """Return ``rows`` with dh/dt capped at 0: obstacle motion may tighten a row, never relax it.

    A positive dh/dt says the cells move away from the query point and lets the QP certify an
    approach at that rate. The rate comes from the tracked velocity of a cluster, whose centre
    also shifts when the cluster changes shape: a mover leaving the static obstacle it was
    clustered with, a part of the surface turning hidden. ``crowds_0_008`` behind the straight
    driver (2026-12-23): a 0.33 m static cylinder's cluster lost the mover beside it, its
    centre moved 0.6 m/s in the robot's heading, dh/dt = +0.58 m/s, and the robot, standing
    0.01 m from the cylinder, drove into it. Capped, an error of the velocity estimate can only
    make the filter more cautious; the price is that the robot does not close in on a mover
    that recedes faster than the margin allows (h grows as it leaves, and the robot follows).

    Parameters
    ----------
    rows : BarrierValue
        Rows of a fitted barrier (``evaluate_rows``, or rows stacked from several points).

    Returns
    -------
    BarrierValue
        The same rows with ``dh_dt`` replaced by ``min(dh_dt, 0)`` (NaN stays NaN).
    """
    return replace(rows, dh_dt=np.minimum(rows.dh_dt, 0.0))


@dataclass(frozen=True)
class FitStatus:
    """What one ``fit`` did.

    Attributes
    ----------
    n_points : int
        Number of points given to ``fit``.
    n_used : int
        Number of points carrying a weight in the barrier (``n_points`` minus the points
        pruned by ``DLGPCBF(weights='positive')``, which is by design, not a degradation).
    nugget : float
        Diagonal term actually added to K (the requested nugget, or more if the factorisation
        needed it) [-].
    degraded : bool
        True if the factorisation needed a larger nugget than requested.
    message : str
        Human-readable summary, suitable for a diagnostics message.
    """

    n_points: int
    n_used: int
    nugget: float
    degraded: bool
    message: str


def fit_status(n_points, n_used, requested, used, term):
    """Return the :class:`FitStatus` of a fit, with its message.

    Parameters
    ----------
    n_points, n_used : int
        Points given to ``fit`` and points carrying a weight (fewer after pruning).
    requested, used : float
        Diagonal term asked for and the one the factorisation needed [-].
    term : str
        Name of that term in the message (``'nugget'``, ``'noise'``).
    """
    raised = used > requested
    notes = []
    if raised:
        notes.append(f'{term} raised to {used:.1e} for the factorisation')
    if n_used < n_points:
        notes.append(f'{n_points - n_used} of {n_points} points pruned for positive weights')
    default = f'fitted {n_points} points' if n_points else 'no obstacle points'
    return FitStatus(n_points, n_used, used, raised, '; '.join(notes) or default)


def validate_points(points, name='points'):
    """Return ``points`` as a C-contiguous float64 (N, 2) array.

    Raises
    ------
    ValueError
        If the shape is not (N, 2) or an entry is NaN or infinite.
    """
    array = np.ascontiguousarray(points, dtype=float)
    if array.size == 0:
        return np.zeros((0, 2))
    if array.ndim != 2 or array.shape[1] != 2:
        raise ValueError(f'{name} must have shape (N, 2), got {array.shape}')
    if not np.all(np.isfinite(array)):
        raise ValueError(f'{name} contains NaN or infinite values')
    return array


def validate_position(position):
    """Return ``position`` as a finite float64 array of shape (2,) [m] (ValueError otherwise)."""
    return finite_array(position, (2,), 'position')


def validate_fit_inputs(points, velocities):
    """Return ``(points, velocities)`` as float64 (N, 2) arrays for a ``fit``.

    ``velocities`` None means static obstacles (zeros).

    Raises
    ------
    ValueError
        On a wrong shape, NaN or infinite values, or velocities not matching the points.
    """
    points = validate_points(points)
    if velocities is None:
        return points, np.zeros_like(points)
    velocities = validate_points(velocities, 'velocities')
    if velocities.shape != points.shape:
        raise ValueError(f'velocities shape {velocities.shape} differs from points shape '
                         f'{points.shape}')
    return points, velocities


def no_constraint(count):
    """Return the no-data result for ``count`` queries: h = +inf, grad = 0, dh/dt = 0."""
    return BarrierValue(np.full(count, np.inf), np.zeros((count, 2)), np.zeros(count),
                        BarrierStatus.NO_CONSTRAINT)


def no_rows():
    """Return the no-data result of ``evaluate_rows``: zero rows, status ``NO_CONSTRAINT``."""
    return BarrierValue(np.zeros(0), np.zeros((0, 2)), np.zeros(0), BarrierStatus.NO_CONSTRAINT)


class RowEvaluation:
    """``evaluate`` / ``evaluate_many`` for a barrier that implements ``_evaluate_rows``.

    ``_evaluate_rows(positions (M, 2)) -> BarrierValue`` of arrays is the one place where a
    barrier's formula lives; both public calls validate their input and go through it.
    """

    def evaluate(self, position):
        """Evaluate h, grad h and dh/dt at one position.

        Parameters
        ----------
        position : array_like, shape (2,)
            Query point p (the virtual leading point) [m].

        Returns
        -------
        BarrierValue
            ``h`` float [-], ``grad`` (2,) [1/m], ``dh_dt`` float [1/s], ``status``. With no
            data: h = +inf, grad = 0, dh_dt = 0, status ``NO_CONSTRAINT``.

        Raises
        ------
        ValueError
            If ``position`` is not a finite (2,) vector.
        """
        many = self._evaluate_rows(validate_position(position)[None, :])
        return BarrierValue(float(many.h[0]), many.grad[0], float(many.dh_dt[0]), many.status)

    def evaluate_rows(self, position):
        """Constraint rows at one position: one row, or none without data.

        Barriers with one row per obstacle cluster (``DLGPCBFPlus(max_rows > 1)``) return
        several; a controller constrains every row.

        Returns
        -------
        BarrierValue
            ``h`` (R,), ``grad`` (R, 2), ``dh_dt`` (R,) with R = 1, or R = 0 and status
            ``NO_CONSTRAINT``.

        Raises
        ------
        ValueError
            If ``position`` is not a finite (2,) vector.
        """
        many = self._evaluate_rows(validate_position(position)[None, :])
        return many if many.constrained else no_rows()

    def evaluate_many(self, positions):
        """Evaluate at M positions at once (fields and plots).

        Parameters
        ----------
        positions : array_like, shape (M, 2)
            Query points [m].

        Returns
        -------
        BarrierValue
            ``h`` (M,), ``grad`` (M, 2), ``dh_dt`` (M,); ``status`` is ``UNDEFINED`` if any
            point is undefined (those entries are NaN).

        Raises
        ------
        ValueError
            On a wrong shape or NaN / infinite values.
        """
        return self._evaluate_rows(validate_points(positions, 'positions'))


class TabulatedFit(RowEvaluation):
    """``fit``, ``points`` and ``fit_status`` of a GP barrier fitted in one factorisation.

    Subclasses name the attribute holding their requested diagonal term in ``diagonal_term``
    (``'nugget'``, GP-CBF's ``'noise'``), call ``_reset(columns)`` with the number of columns
    of their evaluation table (one row per point carrying a weight) and implement
    ``_solve(points, velocities) -> (kept_points, table, used_diagonal, factorised)``;
    :meth:`fit` validates, handles N = 0, raises on a matrix that is not PSD and reports a
    :class:`FitStatus`.
    """

    diagonal_term = 'nugget'

    def _reset(self, columns):
        self._columns = columns
        self._points = np.zeros((0, 2))
        self._table = np.zeros((0, columns))
        self._fit_status = FitStatus(0, 0, self._requested_diagonal(), False, 'not fitted')

    def _requested_diagonal(self):
        return getattr(self, self.diagonal_term)

    @property
    def points(self):
        """Points carrying a weight after the last fit, shape (n_used, 2) [m]."""
        return self._points.copy()

    @property
    def fit_status(self):
        """The :class:`FitStatus` of the last fit."""
        return self._fit_status

    def fit(self, points, velocities=None):
        """Fit the barrier to obstacle points and their velocities (one factorisation).

        Parameters
        ----------
        points : array_like, shape (N, 2)
            Obstacle cells D in the world frame [m]; used exactly as given (select them
            beforehand, :mod:`dlgp_cbf_ros.barrier.configured`). N = 0 is allowed.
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
        requested = used = self._requested_diagonal()
        if len(points) == 0:
            self._points, self._table = points, np.zeros((0, self._columns))
        else:
            kept_points, table, used, factorised = self._solve(points, velocities)
            require_factorised(factorised, used)
            self._points, self._table = kept_points, table
        self._fit_status = fit_status(len(points), len(self._points), requested, used,
                                      self.diagonal_term)
        return self._fit_status


@njit('float64[:, ::1](float64[:, ::1], float64[:, ::1], float64)', cache=True)
def _kernel_exponents(queries, points, length_scale):
    """-|q_i - d_j|^2 / (2 l^2) from coordinate differences (no cancellation), shape (M, N)."""
    scale = -0.5 / (length_scale * length_scale)
    exponents = np.empty((queries.shape[0], points.shape[0]))
    for i in range(queries.shape[0]):
        for j in range(points.shape[0]):
            dx = queries[i, 0] - points[j, 0]
            dy = queries[i, 1] - points[j, 1]
            exponents[i, j] = scale * (dx * dx + dy * dy)
    return exponents


def se_kernel(queries, points, length_scale):
    """Squared-exponential kernel matrix exp(-|q_i - d_j|^2 / (2 l^2)).

    Parameters
    ----------
    queries : ndarray, shape (M, 2)
        Query points [m].
    points : ndarray, shape (N, 2)
        Data points [m].
    length_scale : float
        l [m].

    Returns
    -------
    ndarray, shape (M, N)
        Kernel values [-]. The exponents are compiled; numpy's vectorised exp runs in place.
    """
    kernel = _kernel_exponents(np.ascontiguousarray(queries, dtype=float),
                               np.ascontiguousarray(points, dtype=float), float(length_scale))
    return np.exp(kernel, out=kernel)

"""Minimum-area bounding ellipse of a planar point set, with a containment guarantee.

Method: the convex hull removes interior points (they never support the ellipse), then the
Todd-Yildirim variant of the Wolfe-Atwood / Khachiyan iteration (Frank-Wolfe with away steps on
the dual D-optimal design problem) runs on the hull vertices until the duality gap is below
``tolerance``. Its linear convergence makes a tight tolerance cheap. The resulting ellipse is then
rescaled so that every input point lies inside it, which makes containment exact (up to floating
point) whatever the tolerance; at a relative gap ``eps`` the area is at most ``(1 + eps)^(3/2)``
times the optimum (Todd and Yildirim, 2007).

Degenerate clusters (all points collinear, such as a wall seen edge-on, or a single point) have a
zero-area minimum ellipse; they fall back to a thin ellipse around the segment whose minor
semi-axis is ``min_semi_axis``.
"""

from dataclasses import dataclass
import math

import numpy as np
from numba import njit
from scipy.spatial import ConvexHull, QhullError


@dataclass(frozen=True)
class Ellipse:
    """Planar ellipse ``{p : |R(-theta) (p - c)| scaled by (1/a, 1/b) <= 1}``.

    Attributes
    ----------
    cx, cy : float
        Centre [m].
    a, b : float
        Semi-axes [m], ``a >= b > 0``.
    theta : float
        Direction of the major axis [rad], in ``(-pi/2, pi/2]``.
    """

    cx: float
    cy: float
    a: float
    b: float
    theta: float

    @property
    def area(self):
        """Area [m^2]."""
        return math.pi * self.a * self.b

    def normalised_radius(self, points):
        """Return ``sqrt((x'/a)^2 + (y'/b)^2)`` per point (<= 1 inside), shape (N,)."""
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        cos, sin = math.cos(self.theta), math.sin(self.theta)
        dx, dy = points[:, 0] - self.cx, points[:, 1] - self.cy
        along = (cos * dx + sin * dy) / self.a
        across = (-sin * dx + cos * dy) / self.b
        return np.hypot(along, across)


def wrap_half_turn(angle):
    """Map an axis direction [rad] into ``(-pi/2, pi/2]`` (an axis is defined modulo pi)."""
    wrapped = angle - math.pi * math.floor(angle / math.pi + 0.5)
    return math.pi / 2 if wrapped <= -math.pi / 2 else wrapped


def ellipse_from_matrix(centre, shape_matrix, min_semi_axis):
    """Convert ``{p : (p - c)^T E (p - c) <= 1}`` into an :class:`Ellipse`.

    Parameters
    ----------
    centre : array_like, shape (2,)
        Centre [m].
    shape_matrix : array_like, shape (2, 2)
        Symmetric positive definite ``E`` [1/m^2].
    min_semi_axis : float
        Lower bound of both semi-axes [m]; enlarging an axis keeps containment.
    """
    eigenvalues, eigenvectors = np.linalg.eigh(shape_matrix)
    # The smallest eigenvalue of E belongs to the major axis.
    a = max(1.0 / math.sqrt(eigenvalues[0]), min_semi_axis)
    b = max(1.0 / math.sqrt(eigenvalues[1]), min_semi_axis)
    major = eigenvectors[:, 0]
    theta = wrap_half_turn(math.atan2(major[1], major[0]))
    if b > a:
        a, b, theta = b, a, wrap_half_turn(theta + math.pi / 2)
    return Ellipse(float(centre[0]), float(centre[1]), float(a), float(b), float(theta))


def _segment_ellipse(points, min_semi_axis):
    """Thin ellipse containing (nearly) collinear ``points`` around their principal axis."""
    mean = points.mean(axis=0)
    centred = points - mean
    if np.allclose(centred, 0.0):
        return Ellipse(float(mean[0]), float(mean[1]), min_semi_axis, min_semi_axis, 0.0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    direction = vt[0]
    along = centred @ direction
    across = centred @ np.array([-direction[1], direction[0]])
    middle = 0.5 * (along.max() + along.min())
    centre = mean + middle * direction
    half_length = float(np.max(np.abs(along - middle)))
    half_width = float(np.max(np.abs(across - across.mean())))
    centre = centre + across.mean() * np.array([-direction[1], direction[0]])
    b = max(min_semi_axis, 2.0 * half_width)
    # With b >= 2 |v|max, a = |u|max / sqrt(1 - (|v|max / b)^2) puts every point inside.
    a = max(half_length / math.sqrt(1.0 - (half_width / b) ** 2), b)
    theta = wrap_half_turn(math.atan2(direction[1], direction[0]))
    return Ellipse(float(centre[0]), float(centre[1]), float(a), float(b), theta)


def _mvee_weights(points, tolerance, max_iterations):
    """Todd-Yildirim iteration on lifted points; return design weights, shape (N,).

    ``gram[i, j] = q_i^T M(u)^-1 q_j`` for the lifted points ``q = (x, y, 1)`` is kept up to date
    by Sherman-Morrison rank-one updates, so one iteration costs O(N^2) without any inverse.
    """
    count = len(points)
    lifted = np.hstack([points, np.ones((count, 1))])   # (N, 3)
    # Kumar-Yildirim start: weight only on the extreme points along the principal axes, so few
    # away steps are needed to clear the non-supporting hull vertices.
    _, _, axes = np.linalg.svd(points - points.mean(axis=0), full_matrices=False)
    projections = points @ axes.T
    extremes = np.unique(np.concatenate([projections.argmin(axis=0), projections.argmax(axis=0)]))
    weights = np.zeros(count)
    weights[extremes] = 1.0 / len(extremes)
    moment = (lifted * weights[:, None]).T @ lifted
    if np.linalg.cond(moment) > 1e12:
        weights[:] = 1.0 / count
        moment = lifted.T @ lifted / count
    gram = np.ascontiguousarray(lifted @ np.linalg.solve(moment, lifted.T))
    _todd_yildirim_steps(gram, weights, float(tolerance), int(max_iterations))
    return weights


# Compiled: the iteration is a few hundred steps of O(N^2) arithmetic on a handful of hull
# points, where numpy's per-call overhead (about ten calls a step) was the whole cost. IEEE
# arithmetic (no fastmath), one scalar operation for each of the numpy version's, in its order,
# and numpy's ties (the first extreme; NaN first) and division by zero (error_model numpy).
@njit('int64(float64[:, ::1], float64[::1], float64, int64)', cache=True, error_model='numpy')
def _todd_yildirim_steps(gram, weights, tolerance, max_iterations):
    """Iterate in place on ``gram`` (N, N) and ``weights`` (N,); return the steps taken."""
    count = weights.shape[0]
    dimension = 3.0
    column = np.empty(count)
    for iteration in range(max_iterations):
        # up: the largest variance; down: the smallest among the support points.
        up, down = 0, 0
        largest = gram[0, 0]
        smallest = gram[0, 0] if weights[0] > 0.0 else np.inf
        up_nan, down_nan = np.isnan(largest), np.isnan(smallest)
        for i in range(1, count):
            variance = gram[i, i]
            if not up_nan and (np.isnan(variance) or variance > largest):
                up, largest, up_nan = i, variance, np.isnan(variance)
            candidate = variance if weights[i] > 0.0 else np.inf
            if not down_nan and (np.isnan(candidate) or candidate < smallest):
                down, smallest, down_nan = i, candidate, np.isnan(candidate)
        gain_up = gram[up, up] / dimension - 1.0
        gain_down = 1.0 - gram[down, down] / dimension
        if (gain_down if gain_down > gain_up else gain_up) <= tolerance:
            return iteration
        if gain_up >= gain_down:
            index = up
            step = (gram[up, up] - dimension) / (dimension * (gram[up, up] - 1.0))
        else:
            # Away step: move weight off the least useful support point, never below zero.
            index = down
            toward = (dimension - gram[down, down]) / (dimension * (gram[down, down] - 1.0))
            floor = weights[down] / (1.0 - weights[down])
            step = -(floor if floor < toward else toward)
        # M' = (1 - step) M + step q q^T  =>  M'^-1 by Sherman-Morrison.
        ratio = step / (1.0 - step)
        for i in range(count):
            column[i] = gram[i, index]
        shrink = 1.0 - step
        factor = ratio / ((1.0 + ratio * column[index]) * (1.0 - step))
        for i in range(count):
            for j in range(count):
                gram[i, j] = gram[i, j] / shrink - column[i] * (column[j] * factor)
        for i in range(count):
            weights[i] *= shrink
        grown = weights[index] + step
        weights[index] = 0.0 if 0.0 > grown else grown
    return max_iterations


def _unique_rows(points):
    """``np.unique(points, axis=0)`` of finite (N, 2) points, without its structured sort.

    The distinct rows in lexicographic order (x, then y), as ``np.unique`` returns them.
    """
    ordered = points[np.lexsort((points[:, 1], points[:, 0]))]
    distinct = np.empty(len(ordered), dtype=bool)
    distinct[0] = True
    np.any(ordered[1:] != ordered[:-1], axis=1, out=distinct[1:])
    return ordered[distinct]


def min_bounding_ellipse(points, min_semi_axis=0.05, tolerance=1e-4, max_iterations=1000):
    """Return the (near-)minimum-area ellipse containing every point.

    Parameters
    ----------
    points : array_like, shape (N, 2)
        Finite points [m], N >= 1.
    min_semi_axis : float
        Lower bound of both semi-axes [m] (also the half-thickness of the fallback ellipse of
        collinear points).
    tolerance : float
        Relative duality gap at which the iteration stops (area within ``(1+tol)^1.5`` of the
        optimum).
    max_iterations : int
        Safety cap; containment holds even if it is reached.

    Returns
    -------
    Ellipse

    Raises
    ------
    ValueError
        If ``points`` is empty, not of shape (N, 2) or not finite, or ``min_semi_axis <= 0``.
    """
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2 or len(points) == 0:
        raise ValueError(f'points must have shape (N, 2) with N >= 1, got {points.shape}')
    if not np.all(np.isfinite(points)):
        raise ValueError('points must be finite')
    if not min_semi_axis > 0.0:
        raise ValueError(f'min_semi_axis must be positive, got {min_semi_axis}')
    unique = _unique_rows(points)
    if len(unique) < 3:
        return _segment_ellipse(unique, min_semi_axis)
    try:
        hull = unique[ConvexHull(unique).vertices]
    except QhullError:
        return _segment_ellipse(unique, min_semi_axis)
    weights = _mvee_weights(hull, tolerance, max_iterations)
    centre = weights @ hull
    offsets = hull - centre
    covariance = (offsets * weights[:, None]).T @ offsets
    if np.linalg.det(covariance) <= 1e-12 * np.trace(covariance) ** 2:
        return _segment_ellipse(unique, min_semi_axis)
    shape_matrix = np.linalg.inv(covariance) / 2.0
    # Rescale so that the farthest point lies exactly on the boundary: exact containment.
    offsets = unique - centre
    reach = np.max(np.einsum('ij,jk,ik->i', offsets, shape_matrix, offsets))
    return ellipse_from_matrix(centre, shape_matrix / reach, min_semi_axis)

"""Least-squares circle fit to the raw endpoints of one cluster (shape-aware centre).

A LiDAR sees only the near side of an obstacle, and the centre of the bounding ellipse of that
arc moves with the viewpoint: the published pipeline turns this into a spurious velocity of static
obstacles. For round obstacles the centre of the fitted circle does not depend on which part of
the rim is visible, so the tracker measures it instead.
"""

import math
from dataclasses import dataclass

import numpy as np
from numba import njit


@dataclass(frozen=True)
class CircleFit:
    """Geometric least-squares circle.

    Attributes
    ----------
    centre : numpy.ndarray, shape (2,)
        [m].
    radius : float
        [m].
    rms : float
        Root-mean-square radial residual of the points [m].
    centre_covariance : numpy.ndarray, shape (2, 2)
        Covariance of ``centre`` [m^2] (Gauss-Newton: residual variance times the centre block
        of ``(J^T J)^-1``). It grows as the visible arc shortens, the geometry of a partial view.
    """

    centre: np.ndarray
    radius: float
    rms: float
    centre_covariance: np.ndarray


def fit_circle(points, iterations=3):
    """Fit a circle: algebraic (Kasa) start, then Gauss-Newton on the geometric residuals.

    Parameters
    ----------
    points : numpy.ndarray, shape (N, 2)
        N >= 4 points [m].
    iterations : int
        Gauss-Newton steps (the Kasa fit is biased towards small radii on short arcs).

    Returns
    -------
    CircleFit or None
        None when the points are (nearly) collinear and no finite circle fits them.
    """
    # Three points fit any circle exactly and leave no residual to estimate the noise from.
    if len(points) < 4:
        return None
    fitted, centre, radius, rms, covariance = _fit(np.ascontiguousarray(points, dtype=float),
                                                   int(iterations))
    if not fitted:
        return None
    return CircleFit(centre, radius, rms, covariance)


@njit('Tuple((boolean, float64[::1], float64, float64, float64[:, ::1]))(float64[:, ::1], int64)',
      cache=True)
def _fit(points, iterations):
    """Kernel of :func:`fit_circle`: (fitted, centre, radius, rms, centre covariance)."""
    count = points.shape[0]
    failed = (False, np.zeros(2), 0.0, 0.0, np.zeros((2, 2)))
    mean = np.zeros(2)
    for i in range(count):
        mean += points[i]
    mean /= count
    local = points - mean          # centring keeps the normal equations well conditioned
    # Kasa: minimise sum (|p|^2 - 2 c.p - (r^2 - |c|^2))^2, linear in (c, r^2 - |c|^2).
    design = np.empty((count, 3))
    design[:, 0] = 2.0 * local[:, 0]
    design[:, 1] = 2.0 * local[:, 1]
    design[:, 2] = 1.0
    target = local[:, 0] * local[:, 0] + local[:, 1] * local[:, 1]
    normal = design.T @ design
    if np.linalg.cond(normal) > 1e12:
        return failed
    solution = np.linalg.solve(normal, design.T @ target)
    centre_x, centre_y = solution[0], solution[1]
    radius_sq = solution[2] + centre_x * centre_x + centre_y * centre_y
    if not radius_sq > 0.0:
        return failed
    radius = math.sqrt(radius_sq)
    jacobian = np.empty((count, 3))
    jacobian[:, 2] = -1.0
    residuals = np.empty(count)
    inverse_information = np.empty((3, 3))
    for iteration in range(iterations + 1):
        for i in range(count):
            offset_x = local[i, 0] - centre_x
            offset_y = local[i, 1] - centre_y
            distance = math.hypot(offset_x, offset_y)
            if distance == 0.0:
                return failed
            residuals[i] = distance - radius
            jacobian[i, 0] = -offset_x / distance
            jacobian[i, 1] = -offset_y / distance
        try:
            inverse_information = np.linalg.inv(jacobian.T @ jacobian)
        except Exception:  # singular: numba catches no narrower class
            return failed
        if iteration == iterations:
            break
        step = -inverse_information @ (jacobian.T @ residuals)
        centre_x += step[0]
        centre_y += step[1]
        radius += step[2]
    rms = math.sqrt(np.mean(residuals * residuals))
    residual_variance = residuals @ residuals / (count - 3)
    centre = np.array([centre_x + mean[0], centre_y + mean[1]])
    return True, centre, radius, rms, residual_variance * inverse_information[:2, :2].copy()

"""Least-squares circle fit to the raw endpoints of one cluster (shape-aware centre).

A LiDAR sees only the near side of an obstacle, and the centre of the bounding ellipse of that
arc moves with the viewpoint: the published pipeline turns this into a spurious velocity of static
obstacles. For round obstacles the centre of the fitted circle does not depend on which part of
the rim is visible, so the tracker measures it instead.
"""

from dataclasses import dataclass

import numpy as np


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
    count = len(points)
    mean = points.mean(axis=0)
    local = points - mean          # centring keeps the normal equations well conditioned
    # Design and Jacobian matrices are filled in place: numpy's per-call overhead, not the
    # arithmetic, is what a fit of a few dozen points costs.
    design = np.empty((count, 3))
    np.multiply(local, 2.0, out=design[:, :2])
    design[:, 2] = 1.0
    target = np.einsum('ij,ij->i', local, local)
    normal = design.T @ design
    if np.linalg.cond(normal) > 1e12:
        return None
    solution = np.linalg.solve(normal, design.T @ target)
    centre = solution[:2]
    radius_sq = solution[2] + centre @ centre
    if not radius_sq > 0.0:
        return None
    radius = np.sqrt(radius_sq)
    jacobian = np.empty((count, 3))
    jacobian[:, 2] = -1.0
    for iteration in range(iterations + 1):
        offsets = local - centre
        distances = np.hypot(offsets[:, 0], offsets[:, 1])
        if not distances.all():
            return None
        residuals = distances - radius
        np.divide(offsets, distances[:, None], out=jacobian[:, :2])
        np.negative(jacobian[:, :2], out=jacobian[:, :2])
        try:
            inverse_information = np.linalg.inv(jacobian.T @ jacobian)
        except np.linalg.LinAlgError:
            return None
        if iteration == iterations:
            break
        step = -inverse_information @ (jacobian.T @ residuals)
        centre = centre + step[:2]
        radius = radius + step[2]
    rms = float(np.sqrt(np.mean(residuals ** 2)))
    residual_variance = residuals @ residuals / (count - 3)
    return CircleFit(centre + mean, float(radius), rms,
                     residual_variance * inverse_information[:2, :2])

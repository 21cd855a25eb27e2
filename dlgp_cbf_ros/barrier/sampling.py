"""Training-set selection for the GP barriers: an explicit step before ``fit``.

DLGP-CBF downsampling (the paper fits on about 30 points):

* :func:`voxel_downsample` - one point per square voxel of the world frame (centroid of the
  voxel's points, mean of their velocities). Keeps the shape of every obstacle, bounds the point
  density and with it the conditioning of K.
* :func:`nearest_to` - the ``max_points`` points nearest to the robot. Bounds N (and the cost).
  With a ``horizon`` tau > 0 a point's distance is counted minus tau times its speed toward the
  robot, so a mover closing in is kept while static surfaces nearer to the robot fill the cap
  (in a crowd the 60 nearest cells can all lie within 0.9 m).
* :func:`downsample` - the strategy the barrier node applies (voxel, then nearest, by default).

GP-CBF selection as published: :func:`gp_cbf_samples` (returns within the sensing distance,
then greedy ``d_sample`` filtering in the given order).

Every function takes and returns ``points`` (N, 2) [m] and ``velocities`` (N, 2) [m/s] in the
world frame, row-aligned.
"""

import math

import numpy as np
from numba import njit, types
from numba.typed import Dict

from dlgp_cbf_ros.barrier.base import validate_points, validate_position

STRATEGIES = ('voxel_nearest', 'voxel', 'nearest', 'none')
VOXEL_KEY = types.UniTuple(types.int64, 2)   # (column, row) of a voxel


def _validated_pair(points, velocities):
    points = validate_points(points)
    velocities = (np.zeros_like(points) if velocities is None
                  else validate_points(velocities, 'velocities'))
    if velocities.shape != points.shape:
        raise ValueError(f'velocities shape {velocities.shape} differs from points shape '
                         f'{points.shape}')
    return points, velocities


def voxel_downsample(points, velocities, voxel_size):
    """Replace the points of each voxel by their centroid and mean velocity.

    Voxels are anchored at the world origin, so a static obstacle keeps the same training points
    while the robot moves.

    Parameters
    ----------
    points, velocities : array_like, shape (N, 2)
        Points [m] and velocities [m/s].
    voxel_size : float
        Edge of a square voxel [m], > 0.

    Returns
    -------
    points, velocities : ndarray, shape (K, 2)
        One row per occupied voxel, in order of first appearance.
    """
    points, velocities = _validated_pair(points, velocities)
    if not voxel_size > 0:
        raise ValueError(f'voxel_size must be positive, got {voxel_size}')
    if len(points) == 0:
        return points, velocities
    return _voxel_means(points, velocities, float(voxel_size))


@njit('UniTuple(float64[:, ::1], 2)(float64[:, ::1], float64[:, ::1], float64)', cache=True)
def _voxel_means(points, velocities, voxel_size):
    """Kernel of :func:`voxel_downsample`: sums in point order, voxels by first appearance."""
    voxel_of = Dict.empty(key_type=VOXEL_KEY, value_type=types.int64)
    voxels = np.empty(points.shape[0], dtype=np.int64)
    for i in range(points.shape[0]):
        key = (np.int64(math.floor(points[i, 0] / voxel_size)),
               np.int64(math.floor(points[i, 1] / voxel_size)))
        if key not in voxel_of:
            voxel_of[key] = len(voxel_of)
        voxels[i] = voxel_of[key]
    count = len(voxel_of)
    summed_points = np.zeros((count, 2))
    summed_velocities = np.zeros((count, 2))
    members = np.zeros(count)
    for i in range(points.shape[0]):
        summed_points[voxels[i]] += points[i]
        summed_velocities[voxels[i]] += velocities[i]
        members[voxels[i]] += 1.0
    for voxel in range(count):
        summed_points[voxel] /= members[voxel]
        summed_velocities[voxel] /= members[voxel]
    return summed_points, summed_velocities


def nearest_to(points, velocities, position, max_points, horizon=0.0):
    """Keep the ``max_points`` points nearest to ``position`` (ties: lower index first).

    Parameters
    ----------
    points, velocities : array_like, shape (N, 2)
        Points [m] and velocities [m/s].
    position : array_like, shape (2,)
        Robot (or leading point) position [m].
    max_points : int
        Number of points kept, >= 1.
    horizon : float
        tau [s], >= 0: a point counts as nearer by tau times its speed toward ``position``
        (a point moving away, or static, counts at its distance). 0 (default): by distance.

    Returns
    -------
    points, velocities : ndarray, shape (min(N, max_points), 2)
        Sorted by that distance.
    """
    points, velocities = _validated_pair(points, velocities)
    position = validate_position(position)
    if max_points < 1:
        raise ValueError(f'max_points must be >= 1, got {max_points}')
    if not (np.isfinite(horizon) and horizon >= 0):
        raise ValueError(f'horizon must be >= 0 and finite, got {horizon}')
    offsets = position - points
    distances = np.linalg.norm(offsets, axis=1)
    if horizon > 0:
        # Speed toward the position; a point on it has no direction and counts at distance 0.
        safe = np.where(distances > 0, distances, 1.0)
        closing = np.einsum('ij,ij->i', velocities, offsets) / safe
        distances = distances - horizon * np.maximum(closing, 0.0)
    order = np.argsort(distances, kind='stable')[:int(max_points)]
    return points[order], velocities[order]


def downsample(points, velocities, position, strategy='voxel_nearest', voxel_size=0.2,
               max_points=30, horizon=0.0):
    """Apply one of :data:`STRATEGIES` (what the barrier node does before ``fit``).

    Parameters
    ----------
    points, velocities : array_like, shape (N, 2)
        Occupied cell centres [m] and their velocities [m/s].
    position : array_like, shape (2,)
        Robot position used by the nearest-point strategies [m].
    strategy : str
        ``'voxel_nearest'`` (default: voxel, then the ``max_points`` nearest), ``'voxel'``,
        ``'nearest'`` or ``'none'``.
    voxel_size : float
        Voxel edge [m].
    max_points : int
        Cap on the number of points for the nearest strategies.
    horizon : float
        The nearest strategies' ``horizon`` [s] (:func:`nearest_to`).

    Returns
    -------
    points, velocities : ndarray, shape (K, 2)
    """
    if strategy not in STRATEGIES:
        raise ValueError(f'strategy must be one of {STRATEGIES}, got {strategy!r}')
    if strategy in ('voxel', 'voxel_nearest'):
        points, velocities = voxel_downsample(points, velocities, voxel_size)
    if strategy in ('nearest', 'voxel_nearest'):
        points, velocities = nearest_to(points, velocities, position, max_points, horizon)
    return _validated_pair(points, velocities)


def gp_cbf_samples(points, position, sensing_distance=1.0, d_sample=0.05):
    """GP-CBF's published sample selection.

    Every return closer than ``sensing_distance`` to the robot is a candidate; candidates are
    kept greedily, in the given order, if farther than ``d_sample`` from every point kept so
    far.

    Parameters
    ----------
    points : array_like, shape (N, 2)
        Obstacle returns (or cell centres) in the world frame [m].
    position : array_like, shape (2,)
        Robot position [m].
    sensing_distance : float
        Selection radius around the robot [m] (published: 1).
    d_sample : float
        Minimum spacing of kept samples [m] (published: 0.05).

    Returns
    -------
    ndarray, shape (K, 2)
        The selected unsafe samples.
    """
    points = validate_points(points)
    position = validate_position(position)
    close = points[np.linalg.norm(points - position, axis=1) < sensing_distance]
    kept = []
    for point in close:
        if not kept or np.min(np.linalg.norm(np.asarray(kept) - point, axis=1)) > d_sample:
            kept.append(point)
    return np.asarray(kept, dtype=float).reshape(-1, 2)

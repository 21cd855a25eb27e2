"""Occlusion test: whether a cluster's silhouette is cut by a nearer object or by the blind zone.

The centre of the bounding ellipse of a partly hidden obstacle moves as the robot's viewpoint
changes how much of it is hidden. Such views are measured with a larger centre noise (see
:func:`~dlgp_cbf_ros.perception.kalman.centre_noise`), so the filter does not turn the drift into
a velocity. A fitted circle's centre does not move with the hidden part; its fit covariance
accounts for the partial view instead.

The sensor's minimum range hides as a nearer object does: the part of an obstacle inside it
returns nothing (a VLP-16 reaches 0.9 m). Without this, the last views of a mover entering the
blind zone, of its far side only, turned the centre's shift into a velocity error of 0.1 m/s
(a 0.3 m/s mover passing 0.35 m beside the robot), and its prediction then ran through the
robot while the mover passed beside it.
"""

import math

import numpy as np
from numba import njit


def is_occluded(ranges, cluster_beams, margin, range_min=0.0):
    """Return whether something nearer, or the blind zone, may hide part of the cluster.

    True if a beam next to either angular end of the cluster hits something nearer, reads
    -inf (REP-117: a return nearer than the minimum range), or if a return of the cluster lies
    within ``margin`` of ``range_min`` (the obstacle may go on inside the blind zone, where a
    real driver reports no return at all).

    Parameters
    ----------
    ranges : numpy.ndarray, shape (K,)
        All ranges of the scan [m] (+inf and NaN count as no return).
    cluster_beams : numpy.ndarray, shape (n,), int
        Indices of the beams whose endpoints belong to the cluster, n >= 1.
    margin : float
        A neighbour must be nearer than the cluster's end beam by more than this [m].
    range_min : float
        The scan's minimum range [m].
    """
    return _occluded(np.ascontiguousarray(ranges, dtype=float),
                     np.ascontiguousarray(cluster_beams, dtype=np.int64), float(margin),
                     float(range_min))


@njit('boolean(float64[::1], int64[::1], float64, float64)', cache=True)
def _occluded(ranges, cluster_beams, margin, range_min):
    """Kernel of :func:`is_occluded`."""
    nearest = np.min(ranges[cluster_beams])      # NaN if any is NaN: then not "near"
    if nearest < range_min + margin:
        return True
    count = ranges.shape[0]
    beams = np.sort(cluster_beams)
    # Angular ends: the beams bordering the largest gap, wrapping around the full turn.
    widest, widest_gap = 0, -1
    for index in range(beams.shape[0]):
        following = beams[index + 1] if index + 1 < beams.shape[0] else beams[0] + count
        if following - beams[index] > widest_gap:
            widest, widest_gap = index, following - beams[index]
    first, last = beams[(widest + 1) % beams.shape[0]], beams[widest]
    for end, neighbour in ((first, (first - 1) % count), (last, (last + 1) % count)):
        if ranges[neighbour] == -np.inf or (math.isfinite(ranges[neighbour])
                                            and ranges[neighbour] < ranges[end] - margin):
            return True
    return False

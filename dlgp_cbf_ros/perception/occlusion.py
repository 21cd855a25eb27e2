"""Occlusion test: whether a cluster's silhouette is cut by a nearer object.

The centre of the bounding ellipse of a partly hidden obstacle moves as the robot's viewpoint
changes how much of it is hidden. Such views are measured with a larger centre noise (see
:func:`~dlgp_cbf_ros.perception.kalman.centre_noise`), so the filter does not turn the drift into
a velocity. A fitted circle's centre does not move with the hidden part; its fit covariance
accounts for the partial view instead.
"""

import numpy as np


def is_occluded(ranges, cluster_beams, margin):
    """Return whether a beam next to either angular end of the cluster hits something nearer.

    Parameters
    ----------
    ranges : numpy.ndarray, shape (K,)
        All ranges of the scan [m] (non-finite values count as no return).
    cluster_beams : numpy.ndarray, shape (n,), int
        Indices of the beams whose endpoints belong to the cluster, n >= 1.
    margin : float
        A neighbour must be nearer than the cluster's end beam by more than this [m].
    """
    count = len(ranges)
    beams = np.sort(cluster_beams)
    # Angular ends: the beams bordering the largest gap, wrapping around the full turn.
    gaps = np.diff(np.r_[beams, beams[0] + count])
    widest = int(np.argmax(gaps))
    first, last = beams[(widest + 1) % len(beams)], beams[widest]
    for end, neighbour in ((first, (first - 1) % count), (last, (last + 1) % count)):
        if np.isfinite(ranges[neighbour]) and ranges[neighbour] < ranges[end] - margin:
            return True
    return False

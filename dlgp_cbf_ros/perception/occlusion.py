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

import numpy as np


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
    if np.min(ranges[cluster_beams]) < range_min + margin:
        return True
    count = len(ranges)
    beams = np.sort(cluster_beams)
    # Angular ends: the beams bordering the largest gap, wrapping around the full turn.
    gaps = np.diff(np.r_[beams, beams[0] + count])
    widest = int(np.argmax(gaps))
    first, last = beams[(widest + 1) % len(beams)], beams[widest]
    for end, neighbour in ((first, (first - 1) % count), (last, (last + 1) % count)):
        if np.isneginf(ranges[neighbour]) or (np.isfinite(ranges[neighbour])
                                              and ranges[neighbour] < ranges[end] - margin):
            return True
    return False

"""DBSCAN segmentation of occupied cell centres into obstacle clusters."""

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree
# scikit-learn's DBSCAN labelling loop, without the estimator around it: the estimator's input
# validation (about 0.2 ms per call of its KD-tree, twice per fit) cost more than the
# clustering itself on a scan's few hundred cells. The neighbourhoods it is given are found by
# scipy's KD-tree (the docstring of dbscan_labels); test_perception_clustering.py compares the
# labels with sklearn.cluster.DBSCAN's.
from sklearn.cluster._dbscan_inner import dbscan_inner

# Relative widening of scipy's candidate search radius: every pair within eps by the exact test
# below is among the candidates, whatever scipy's own rounding of its distances.
CANDIDATE_RADIUS_MARGIN = 1e-9


@dataclass(frozen=True)
class Clusters:
    """Result of segmenting N cell centres.

    Attributes
    ----------
    members : list of numpy.ndarray
        Indices (into the centres) of each kept cluster.
    skipped : list of numpy.ndarray
        Indices of clusters larger than the size limits (walls, buildings), or reaching within
        ``eps`` of the grid edge (cut by it: their visible part, hence their centre, moves with
        the robot). Their cells stay obstacles for the barrier, only without a track or
        velocity.
    noise : numpy.ndarray
        Indices DBSCAN left unclustered (also kept as untracked obstacles).
    """

    members: list
    skipped: list
    noise: np.ndarray


def dbscan_labels(points, eps, min_samples):
    """Return the DBSCAN labels of ``points``, those of scikit-learn's estimator.

    Two points are neighbours when their squared Euclidean distance, summed coordinate by
    coordinate in float64, is at most ``eps * eps``: the test scikit-learn's KD-tree makes point
    by point. Candidate pairs come from scipy's ``cKDTree.query_pairs`` with a radius widened by
    ``CANDIDATE_RADIUS_MARGIN``; scikit-learn's labelling loop (``dbscan_inner``) then numbers
    the clusters. ``sklearn.cluster.DBSCAN(eps=eps, min_samples=min_samples,
    algorithm='kd_tree').fit_predict(points)`` gives the same labels (tested on random points
    and on cell centres whose neighbours are exactly eps apart, and identical on the 868 scenes
    of the paper world's two profiles). One difference is possible: scikit-learn's tree accepts
    a whole node by a square-rooted bound, which can take in a pair whose squared distance
    exceeds ``eps * eps`` by one unit in the last place.

    Parameters
    ----------
    points : numpy.ndarray, shape (N, D)
        Finite points [m], N >= 1 (not checked: :func:`cluster_cells` passes cell centres, with
        a third coordinate when it separates groups).
    eps : float
        Neighbourhood radius [m] (a point is its own neighbour; distance <= eps counts).
    min_samples : int
        Neighbours (the point included) that make a core point.

    Returns
    -------
    numpy.ndarray, shape (N,), intp
        Cluster of each point, numbered in the order of their first core point; -1 noise.
    """
    count = len(points)
    pairs = cKDTree(points).query_pairs(eps * (1.0 + CANDIDATE_RADIUS_MARGIN),
                                        output_type='ndarray')
    difference = points[pairs[:, 0]] - points[pairs[:, 1]]
    squared = difference[:, 0] * difference[:, 0]
    for axis in range(1, points.shape[1]):
        squared = squared + difference[:, axis] * difference[:, axis]
    pairs = pairs[squared <= eps * eps]
    itself = np.arange(count)
    rows = np.concatenate([itself, pairs[:, 0], pairs[:, 1]])
    columns = np.concatenate([itself, pairs[:, 1], pairs[:, 0]])[np.argsort(rows, kind='stable')]
    sizes = np.bincount(rows, minlength=count)
    neighbourhoods = np.empty(count, dtype=object)
    start = 0
    for index, end in enumerate(np.cumsum(sizes).tolist()):
        neighbourhoods[index] = columns[start:end]
        start = end
    labels = np.full(count, -1, dtype=np.intp)
    dbscan_inner((sizes >= min_samples).astype(np.uint8), neighbourhoods, labels)
    return labels


def cluster_cells(centres, eps, min_samples, max_extent, max_cells, interior, groups=None):
    """Segment cell centres with DBSCAN and set aside clusters too large to track.

    Parameters
    ----------
    centres : numpy.ndarray, shape (N, 2)
        Occupied cell centres in ``odom`` [m].
    eps : float
        DBSCAN neighbourhood radius [m] (published: 0.5).
    min_samples : int
        DBSCAN core-point count, the point itself included (published: 4).
    max_extent : float
        Clusters whose axis-aligned bounding-box diagonal exceeds this are skipped [m]
        (published: 3). The diagonal bounds every pairwise distance from above.
    max_cells : int
        Clusters with more cells are skipped (published: 500).
    interior : tuple of float
        ``(x_min, y_min, x_max, y_max)`` [m]: clusters with a centre outside are skipped (the
        grid bounds shrunk by ``eps``).
    groups : numpy.ndarray, shape (N,), optional
        A group label per centre (e.g. background or foreground,
        :mod:`~dlgp_cbf_ros.perception.segmentation`): each group is clustered on its own, so
        no cluster holds centres of two groups. None: one group.

    Returns
    -------
    Clusters

    Raises
    ------
    ValueError
        If ``eps`` is not positive and finite or ``min_samples`` is below 1.
    """
    if not (np.isfinite(eps) and eps > 0.0) or int(min_samples) != min_samples or min_samples < 1:
        raise ValueError(f'DBSCAN needs eps > 0 and an integer min_samples >= 1, got eps={eps}, '
                         f'min_samples={min_samples}')
    if len(centres) == 0:
        return Clusters([], [], np.zeros(0, dtype=np.int64))
    points = centres
    if groups is not None:
        # Each group on its own plane, the planes 2 eps apart: no neighbourhood spans two
        # groups, and within a group the distances (hence the labels) are those of the plane.
        _, plane = np.unique(np.asarray(groups), return_inverse=True)
        points = np.column_stack([centres, 2.0 * eps * plane])
    labels = dbscan_labels(points, eps, min_samples)
    order = np.argsort(labels, kind='stable')
    boundaries = np.flatnonzero(np.diff(labels[order])) + 1
    members, skipped, noise = [], [], np.zeros(0, dtype=np.int64)
    for group in np.split(order, boundaries):
        if labels[group[0]] < 0:
            noise = group
            continue
        span = np.ptp(centres[group], axis=0)
        too_large = len(group) > max_cells or float(np.hypot(*span)) > max_extent
        low, high = centres[group].min(axis=0), centres[group].max(axis=0)
        cut = (low[0] < interior[0] or low[1] < interior[1] or high[0] > interior[2]
               or high[1] > interior[3])
        (skipped if too_large or cut else members).append(group)
    return Clusters(members, skipped, noise)


def split_shared_clusters(centres, members, predicted, ellipses, moving, min_cells, cell):
    """Split each cluster that holds two tracked obstacles, one of them moving.

    DBSCAN joins obstacles less than its radius apart: two people passing each other, or a
    person passing a tracked pillar, become one cluster whose bounding ellipse belongs to
    neither, and whose track takes the velocity of neither. Tracks confirmed before they met
    say where each one is now. A track *claims* the cluster nearest its predicted centre if
    one of the cluster's cells is within its predicted major semi-axis plus one cell
    (``cell``) of that centre. A cluster claimed by two or more tracks, at least one reported
    moving, is split among its claimants: each cell goes to the claimant whose predicted
    outline, taken as a circle of radius ``sqrt(a b)``, is nearest. The cluster is left whole
    if one claimant's predicted centre lies inside another's predicted ellipse: two tracks of
    one obstacle (a duplicate, or two parts of a wall seen growing, whose centres drift along
    it and can look moving) are not cut apart; nor is it if a part would have fewer than
    ``min_cells`` cells.

    Parameters
    ----------
    centres : numpy.ndarray, shape (N, 2)
        Occupied cell centres [m].
    members : list of numpy.ndarray
        Indices into ``centres`` of each cluster (:attr:`Clusters.members`).
    predicted : numpy.ndarray, shape (T, 2)
        Confirmed tracks' predicted centres [m].
    ellipses : numpy.ndarray, shape (T, 3)
        Their predicted semi-axes and orientation ``(a, b, theta)``, ``a >= b > 0`` [m, m,
        rad].
    moving : numpy.ndarray, shape (T,), bool
        Whether each track is reported moving.
    min_cells : int
        Fewest cells of a part (DBSCAN's ``min_samples``).
    cell : float
        Grid cell edge [m].

    Returns
    -------
    parts : list of numpy.ndarray
        The clusters, in their order, a split one replaced by its parts in the order of its
        claimants.
    split : int
        How many clusters were split.
    """
    if len(predicted) < 2 or len(members) == 0 or not np.any(moving):
        return list(members), 0
    gaps = np.full((len(predicted), len(members)), np.inf)
    for index, cluster in enumerate(members):
        offsets = centres[cluster][None, :, :] - predicted[:, None, :]
        gaps[:, index] = np.min(np.hypot(offsets[..., 0], offsets[..., 1]), axis=1)
    nearest = np.argmin(gaps, axis=1)
    claims = gaps[np.arange(len(predicted)), nearest] <= ellipses[:, 0] + cell
    parts, split = [], 0
    for index, cluster in enumerate(members):
        claimants = np.flatnonzero(claims & (nearest == index))
        pieces = _pieces(centres[cluster], predicted[claimants], ellipses[claimants],
                         min_cells) if len(claimants) >= 2 and moving[claimants].any() else None
        if pieces is None:
            parts.append(cluster)
            continue
        parts.extend(cluster[piece] for piece in pieces)
        split += 1
    return parts, split


def _pieces(points, predicted, ellipses, min_cells):
    """Return the indices into ``points`` of each claimant's part, or None to refuse the split."""
    a, b, theta = ellipses.T
    # Row i, column j: claimant j's centre in claimant i's axes.
    offsets = predicted[None, :, :] - predicted[:, None, :]
    cos, sin = np.cos(theta)[:, None], np.sin(theta)[:, None]
    along = offsets[..., 0] * cos + offsets[..., 1] * sin
    across = offsets[..., 1] * cos - offsets[..., 0] * sin
    inside = (along / a[:, None]) ** 2 + (across / b[:, None]) ** 2 <= 1.0
    np.fill_diagonal(inside, False)
    if np.any(inside):
        return None
    outline = np.sqrt(a * b)
    offsets = points[:, None, :] - predicted[None, :, :]
    outline_gap = np.hypot(offsets[..., 0], offsets[..., 1]) - outline[None, :]
    owner = np.argmin(outline_gap, axis=1)
    pieces = [np.flatnonzero(owner == claimant) for claimant in range(len(predicted))]
    if min(len(piece) for piece in pieces) < min_cells:
        return None
    return pieces

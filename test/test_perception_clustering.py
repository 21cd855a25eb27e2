"""DBSCAN segmentation: scikit-learn's labels, and the clusters kept, skipped and left as noise."""

from hypothesis import given, settings, strategies as st
import numpy as np
from sklearn.cluster import DBSCAN

from dlgp_cbf_ros.perception.clustering import cluster_cells, dbscan_labels, split_shared_clusters


def sklearn_labels(points, eps, min_samples):
    return DBSCAN(eps=eps, min_samples=min_samples, algorithm='kd_tree').fit_predict(points)


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), count=st.integers(1, 400),
       eps=st.sampled_from([0.1, 0.3, 0.5, 1.0]), min_samples=st.integers(1, 8))
def test_labels_are_those_of_scikit_learns_dbscan_on_random_points(
        seed, count, eps, min_samples):
    points = np.random.default_rng(seed).uniform(-3.0, 3.0, (count, 2))
    np.testing.assert_array_equal(dbscan_labels(points, eps, min_samples),
                                  sklearn_labels(points, eps, min_samples))


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1),
       origin=st.tuples(st.integers(-500, 500), st.integers(-500, 500)),
       fill=st.floats(0.05, 0.6), min_samples=st.integers(1, 8))
def test_labels_are_those_of_scikit_learns_dbscan_on_cell_centres_at_the_radius(
        seed, origin, fill, min_samples):
    # 0.1 m cells and eps = 0.5 m put neighbour pairs (5, 0) and (3, 4) cells apart exactly on
    # the radius, where rounding decides: the labels must still be scikit-learn's.
    rng = np.random.default_rng(seed)
    cells = np.argwhere(rng.random((30, 30)) < fill)
    if len(cells) == 0:
        return
    centres = (np.asarray(origin) * 0.1 + (cells[:, ::-1] + 0.5) * 0.1)
    np.testing.assert_array_equal(dbscan_labels(centres, 0.5, min_samples),
                                  sklearn_labels(centres, 0.5, min_samples))


def test_obstacles_farther_apart_than_eps_are_separate_clusters_and_nearer_ones_one():
    arc = np.column_stack([np.linspace(0.0, 0.5, 6), np.zeros(6)])
    interior = (-10.0, -10.0, 10.0, 10.0)
    apart = cluster_cells(np.vstack([arc, arc + [1.1, 0.0]]), 0.5, 4, 3.0, 500, interior)
    together = cluster_cells(np.vstack([arc, arc + [0.9, 0.0]]), 0.5, 4, 3.0, 500, interior)
    assert [list(m) for m in apart.members] == [list(range(6)), list(range(6, 12))]
    assert [list(m) for m in together.members] == [list(range(12))]


def test_cells_of_different_groups_are_never_one_cluster():
    arc = np.column_stack([np.linspace(0.0, 0.5, 6), np.zeros(6)])
    interior = (-10.0, -10.0, 10.0, 10.0)
    centres = np.vstack([arc, arc + [0.9, 0.0], [[5.0, 5.0]]])
    groups = np.r_[np.ones(6, dtype=bool), np.zeros(7, dtype=bool)]
    clusters = cluster_cells(centres, 0.5, 4, 3.0, 500, interior, groups)
    assert sorted(sorted(m) for m in clusters.members) == [list(range(6)), list(range(6, 12))]
    assert list(clusters.noise) == [12]
    one_group = cluster_cells(centres, 0.5, 4, 3.0, 500, interior, np.zeros(13, dtype=bool))
    assert [list(m) for m in one_group.members] == [list(range(12))]


def test_large_clusters_and_clusters_at_the_grid_edge_are_skipped_and_strays_are_noise():
    wall = np.column_stack([np.arange(0.0, 4.0, 0.1), np.zeros(40)])
    post = np.array([[0.0, 5.0], [0.1, 5.0], [0.0, 5.1], [0.1, 5.1]])
    stray = np.array([[-5.0, -5.0]])
    clusters = cluster_cells(np.vstack([wall, post, stray]), 0.5, 4, 3.0, 500,
                             (-10.0, -10.0, 10.0, 5.05))
    assert clusters.members == []
    assert sorted(len(group) for group in clusters.skipped) == [4, 40]
    assert list(clusters.noise) == [44]


def two_discs_of_cells(separation, cell=0.1, radius=0.25):
    """Cell centres of two discs ``separation`` [m] apart along x, one cluster."""
    axis = np.arange(-1.0, 1.0 + separation, cell)
    grid = np.stack(np.meshgrid(axis, axis), axis=-1).reshape(-1, 2)
    near = ((np.hypot(grid[:, 0], grid[:, 1]) <= radius)
            | (np.hypot(grid[:, 0] - separation, grid[:, 1]) <= radius))
    centres = grid[near]
    return centres, [np.arange(len(centres))]


def test_a_cluster_claimed_by_two_tracks_one_moving_is_split_between_them():
    centres, members = two_discs_of_cells(0.6)
    predicted = np.array([[0.0, 0.0], [0.6, 0.0]])
    axes = np.array([[0.25, 0.25, 0.0], [0.25, 0.25, 0.0]])
    parts, split = split_shared_clusters(centres, members, predicted, axes,
                                         np.array([True, False]), 4, 0.1)
    assert split == 1
    assert [len(part) for part in parts] == [np.sum(centres[:, 0] < 0.3),
                                             np.sum(centres[:, 0] > 0.3)]
    np.testing.assert_array_less(centres[parts[0], 0], 0.3)
    np.testing.assert_array_less(0.3, centres[parts[1], 0])


def test_a_shared_cluster_is_left_whole_when_it_cannot_be_two_tracked_obstacles():
    centres, members = two_discs_of_cells(0.6)
    axes = np.array([[0.25, 0.25, 0.0], [0.25, 0.25, 0.0]])
    both = np.array([[0.0, 0.0], [0.6, 0.0]])

    def parts_of(predicted, moving=(True, True), ellipses=axes, min_cells=4):
        parts, split = split_shared_clusters(centres, members, np.array(predicted),
                                             np.array(ellipses), np.array(moving), min_cells,
                                             0.1)
        assert (split == 0) == (len(parts) == 1)
        return len(parts)
    assert parts_of(both) == 2
    assert parts_of(both, moving=(False, False)) == 1          # static neighbours
    assert parts_of([[0.0, 0.0], [0.2, 0.0]]) == 1             # two tracks of one disc
    # Two elongated tracks of parts of one wall, 0.45 m apart along it.
    wall_parts = [[1.7, 0.08, 0.3], [1.7, 0.08, 0.3]]
    along_wall = [[0.1, 0.0], [0.1 + 0.45 * np.cos(0.3), 0.45 * np.sin(0.3)]]
    assert parts_of(along_wall, ellipses=wall_parts) == 1
    assert parts_of([[0.0, 0.0], [0.6, 1.0]]) == 1             # the second claims nothing
    assert parts_of(both, min_cells=len(centres)) == 1          # parts too small
    assert parts_of(both[:1], moving=(True,), ellipses=axes[:1]) == 1


def test_each_track_claims_only_the_cluster_nearest_its_prediction():
    # Two clusters (kept apart by background segmentation, say) 0.9 m apart, each with its own
    # track. The second track's prediction, between them, reaches into both: were it to claim
    # the first cluster as well, it would take the first cluster's near half.
    centres, _ = two_discs_of_cells(0.9)
    members = [np.flatnonzero(centres[:, 0] < 0.45), np.flatnonzero(centres[:, 0] > 0.45)]
    predicted = np.array([[-0.3, 0.0], [0.5, 0.0]])
    axes = np.array([[0.3, 0.25, 0.0], [0.3, 0.3, 0.0]])
    _, split_alone = split_shared_clusters(centres, members[:1], predicted, axes,
                                           np.array([True, True]), 4, 0.1)
    assert split_alone == 1
    parts, split = split_shared_clusters(centres, members, predicted, axes,
                                         np.array([True, True]), 4, 0.1)
    assert split == 0
    assert [part.tolist() for part in parts] == [member.tolist() for member in members]

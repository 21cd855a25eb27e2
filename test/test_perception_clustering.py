"""DBSCAN segmentation: scikit-learn's labels, and the clusters kept, skipped and left as noise."""

from hypothesis import given, settings, strategies as st
import numpy as np
from sklearn.cluster import DBSCAN

from dlgp_cbf_ros.perception.clustering import cluster_cells, dbscan_labels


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

"""Barrier fidelity benchmark: metrics on fields with known answers, its LiDAR and its cells."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from dlgp_cbf_ros.barrier import configured
from dlgp_cbf_ros.bench import barrier_fidelity as fidelity

NO_OFFSET = np.zeros(2)


def cylinder_distance(centre, radius):
    """Exact signed distance field of one cylinder and its gradient."""
    centre = np.asarray(centre, dtype=float)

    def distance(points):
        return np.linalg.norm(points - centre, axis=1) - radius

    def gradient(points):
        offset = points - centre
        return offset / np.linalg.norm(offset, axis=1, keepdims=True)
    return distance, gradient


def rays_of(geometry):
    shape = fidelity.outline(geometry.world, geometry.pose)
    origins = shape.ray_origin & shape.seen
    points, normals = shape.points[origins], shape.normals[origins]
    valid = fidelity.ray_valid_lengths(points, normals, lambda q: shape.nearest(q)[0])
    return shape, points, normals, valid


def test_exact_distance_field_crosses_zero_at_its_offset_on_every_ray():
    geometry = fidelity.cylinder(0.3, 0.8, NO_OFFSET)
    distance, _ = cylinder_distance((0.3, 0.0), 0.3)
    _, points, normals, valid = rays_of(geometry)
    crossings = fidelity.zero_crossings(lambda q: distance(q) - 0.3, points, normals, valid)
    assert len(crossings) >= 10
    np.testing.assert_allclose(crossings, 0.3, atol=1e-3)


def test_crossing_is_zero_when_the_surface_is_safe_and_inf_when_never_safe():
    origins, normals = np.zeros((2, 2)), np.array([[1.0, 0.0], [0.0, 1.0]])
    assert np.all(fidelity.zero_crossings(lambda q: np.ones(len(q)), origins, normals,
                                          [1.0, 1.0]) == 0.0)
    assert np.all(np.isinf(fidelity.zero_crossings(lambda q: -np.ones(len(q)), origins,
                                                   normals, [1.0, 1.0])))
    # Beyond the searched length a crossing does not count.
    late = fidelity.zero_crossings(lambda q: q[:, 0] - 0.8, origins[:1], normals[:1], [0.5])
    assert np.isinf(late[0])


def test_ray_towards_the_other_cylinder_stops_halfway_across_the_gap():
    geometry = fidelity.two_cylinders(1.0, 0.8, NO_OFFSET)
    shape = fidelity.outline(geometry.world, geometry.pose)
    # Bottom point of the upper cylinder (centre (0.3, 0.8)), normal towards the lower one.
    origin, normal = np.array([[0.3, 0.5]]), np.array([[0.0, -1.0]])
    valid = fidelity.ray_valid_lengths(origin, normal, lambda q: shape.nearest(q)[0])
    assert valid[0] == pytest.approx(0.5, abs=0.02)
    # A ray away from both obstacles runs its full length.
    outward = fidelity.ray_valid_lengths(np.array([[0.0, 0.8]]), np.array([[-1.0, 0.0]]),
                                         lambda q: shape.nearest(q)[0])
    assert outward[0] == pytest.approx(fidelity.RAY_MAX_LENGTH)


def test_rank_correlation_is_one_for_monotone_fields_and_undefined_for_flat_ones():
    distance = np.linspace(0.01, 3.0, 200)
    assert fidelity.rank_correlation(distance - 0.3, distance) == pytest.approx(1.0)
    assert fidelity.rank_correlation(np.log(distance), distance) == pytest.approx(1.0)
    assert fidelity.rank_correlation(-distance, distance) == pytest.approx(-1.0)
    assert math.isnan(fidelity.rank_correlation(np.full(200, np.inf), distance))
    noisy = distance + np.random.default_rng(0).normal(scale=0.5, size=200)
    assert fidelity.rank_correlation(noisy, distance) < 0.95


def test_exact_gradient_has_no_flat_or_wrong_way_points():
    points = np.random.default_rng(1).uniform(-2.0, 2.0, size=(500, 2))
    _, gradient = cylinder_distance((0.0, 0.0), 0.3)
    direction = gradient(points)
    assert fidelity.gradient_shares(direction, direction) == (0.0, 0.0, 0.0)
    # Scale-free: the same field in other units is just as good.
    assert fidelity.gradient_shares(1e-6 * direction, direction) == (0.0, 0.0, 0.0)


def test_flat_and_reversed_gradients_are_flagged():
    points = np.random.default_rng(2).uniform(-2.0, 2.0, size=(500, 2))
    distance, gradient = cylinder_distance((0.0, 0.0), 0.3)
    direction = gradient(points)
    # h = min(d, 0.5): flat beyond 0.5 m.
    beyond = distance(points) > 0.5
    clipped = np.where(beyond[:, None], 0.0, direction)
    flat, wrong, either = fidelity.gradient_shares(clipped, direction)
    assert flat == pytest.approx(beyond.mean())
    assert wrong == 0.0 and either == pytest.approx(beyond.mean())
    assert fidelity.gradient_shares(np.zeros_like(direction), direction)[0] == 1.0
    assert fidelity.gradient_shares(-direction, direction) == (0.0, 1.0, 1.0)
    # 60 degrees off is wrong, 30 degrees is not.
    for angle, expected in ((math.radians(60), 1.0), (math.radians(30), 0.0)):
        rotation = np.array([[math.cos(angle), -math.sin(angle)],
                             [math.sin(angle), math.cos(angle)]])
        assert fidelity.gradient_shares(direction @ rotation.T, direction)[1] == expected


def test_narrowest_open_gap_is_where_every_wider_gap_opens():
    widths = [0.3, 0.4, 0.5, 0.6, 0.7]
    assert fidelity.narrowest_open_gap(widths, [False, True, False, True, True]) == 0.6
    assert fidelity.narrowest_open_gap(widths, [True] * 5) == 0.3
    assert math.isinf(fidelity.narrowest_open_gap(widths, [True, True, True, True, False]))
    assert fidelity.narrowest_open_gap(widths[::-1], [True, True, False, True, False]) == 0.6


@pytest.mark.parametrize('build', [
    lambda: fidelity.door(1.0, 0.8, np.array([0.03, 0.07])),
    lambda: fidelity.random_cylinders(0.8, np.array([0.01, 0.02]), seed=3),
    lambda: fidelity.corner(0.8, NO_OFFSET),
])
def test_lidar_hits_lie_on_the_surfaces_facing_the_sensor(build):
    geometry = build()
    hits = fidelity.visible_hits(geometry.world, geometry.pose)
    assert len(hits) > 100
    distance = fidelity.signed_distances(geometry.world.snapshot(0.0), hits)
    np.testing.assert_allclose(distance, 0.0, atol=1e-9)


def test_cells_are_one_published_point_per_perception_cell_on_the_surfaces():
    geometry = fidelity.u_shape(0.8, np.array([0.043, 0.018]))
    cells = fidelity.scan_cells(geometry.world, geometry.pose, np.random.default_rng(0))
    resolution, _, _, cell_points = fidelity.perception_config()
    assert (resolution, cell_points) == (0.1, 'mean_return')
    assert len(cells) > 30
    assert len(np.unique(np.floor(cells / resolution), axis=0)) == len(cells)
    distance = np.abs(fidelity.signed_distances(geometry.world.snapshot(0.0), cells))
    # The mean of a cell's returns: 5 sigma of range noise (a cell centre could be half a cell
    # diagonal, 0.07 m, off the surface).
    assert distance.max() <= 5 * 0.008


def test_only_the_near_side_of_a_cylinder_is_seen():
    geometry = fidelity.cylinder(0.3, 0.8, NO_OFFSET)
    shape = fidelity.outline(geometry.world, geometry.pose)
    towards_sensor = shape.normals[:, 0] < 0.0
    assert shape.seen[shape.normals[:, 0] < -0.5].all()
    assert not shape.seen[~towards_sensor].any()
    assert np.min(fidelity.signed_distances(geometry.world.snapshot(0.0),
                                            np.array([geometry.pose[:2]]))) == pytest.approx(0.8)


def test_corner_sensor_is_standoff_from_both_inner_faces():
    geometry = fidelity.corner(0.8, NO_OFFSET)
    distances = geometry.world.snapshot(0.0).surface_distances(np.array(geometry.pose[:2]))
    np.testing.assert_allclose(distances, 0.8)


class ExactCylinderBarrier:
    """h = true distance - zero_distance of one known cylinder, ignoring the fitted cells."""

    zero_distance = 0.3

    def __init__(self, centre, radius, rows=1):
        self.distance, self.gradient = cylinder_distance(centre, radius)
        self.rows = rows

    def fit(self, points, velocities=None):
        self.fitted = len(points)

    def evaluate_many(self, points):
        h = self.distance(points) - self.zero_distance
        grad = self.gradient(points)
        if self.rows > 1:  # a second, looser row that must not bind
            h = np.column_stack([h, h + 1.0])
            grad = np.stack([grad, -grad], axis=1)
        return SimpleNamespace(h=h, grad=grad, dh_dt=np.zeros(len(points)), status='ok')


@pytest.mark.parametrize('rows', [1, 2])
def test_exact_barrier_scores_perfectly_through_the_whole_geometry_evaluation(rows):
    geometry = fidelity.cylinder(0.3, 0.8, NO_OFFSET)
    params = configured.load_barrier_config('dlgp_cbf')
    candidate = fidelity.BarrierUnderTest('exact', params,
                                          ExactCylinderBarrier((0.3, 0.0), 0.3, rows))
    result = fidelity.evaluate_geometry(geometry, [candidate], 0.1, 0)['barriers']['exact']
    assert result['rays'] >= 10 and result['n_fit'] > 0
    np.testing.assert_allclose(result['crossing'], 0.3, atol=1e-3)
    assert result['max_abs_error'] < 1e-3
    assert result['spearman'] > 0.999
    assert result['grad_bad'] == 0.0


def test_paper_barrier_is_fitted_on_the_node_selection():
    geometry = fidelity.wall(0.8, NO_OFFSET)
    cells = fidelity.scan_cells(geometry.world, geometry.pose, np.random.default_rng(0))
    candidate = fidelity.configured_barrier('dlgp_cbf')
    training = candidate.fit(cells, np.array(geometry.pose[:2]))
    assert 0 < len(training[0]) <= candidate.params.max_points < len(cells)
    assert candidate.barrier.fit_status.n_points == len(training[0])


class NearestCellBarrier:
    """h = distance to the nearest fitted point - 0.3: closes gaps narrower than about 0.6 m."""

    def fit(self, points, velocities=None):
        self.points = np.asarray(points, dtype=float)

    def evaluate_many(self, points):
        offset = points[:, None, :] - self.points[None, :, :]
        distance = np.linalg.norm(offset, axis=2)
        nearest = np.argmin(distance, axis=1)
        rows = np.arange(len(points))
        grad = offset[rows, nearest] / distance[rows, nearest][:, None]
        return SimpleNamespace(h=distance[rows, nearest] - 0.3, grad=grad,
                               dh_dt=np.zeros(len(points)), status='ok')


@pytest.mark.parametrize('family', ['two_cylinders', 'door'])
def test_gap_walk_closes_narrow_gaps_and_opens_wide_ones(family):
    params = configured.load_barrier_config('dlgp_cbf')
    candidate = fidelity.BarrierUnderTest('nearest', params, NearestCellBarrier())
    flags, lowest = fidelity.gap_sweep(family, [candidate], 0.8, [0.4, 1.0], 0)['nearest']
    assert flags.tolist() == [False, True]
    assert lowest[0] < 0.0 < lowest[1]


def test_step_cost_is_measured_at_thirty_points_for_every_barrier():
    barriers = [fidelity.configured_barrier(name) for name in configured.BARRIERS]
    costs = fidelity.step_costs(barriers, repeats=2, seed=0)
    assert set(costs) == set(configured.BARRIERS)
    for cost in costs.values():
        assert cost['n'] == fidelity.COST_POINTS
        assert cost['fit_evaluate_ms'] > 0.0 and cost['select_ms'] > 0.0


def test_wall_ends_and_back_are_not_seen_even_beside_a_hit():
    geometry = fidelity.wall(0.8, NO_OFFSET)
    shape = fidelity.outline(geometry.world, geometry.pose)
    front = shape.normals[:, 0] < -0.5
    assert shape.seen[front].mean() > 0.95
    assert not shape.seen[~front].any()


def test_rows_variant_puts_h_zero_where_the_single_barrier_does_on_two_cylinders():
    geometry = fidelity.two_cylinders(1.0, 0.8, NO_OFFSET)
    single = fidelity.configured_barrier('dlgp_cbf_plus')
    rows = fidelity.configured_barrier('dlgp_cbf_plus', 'plus_rows4', plus_max_rows=4)
    assert rows.barrier.max_rows == 4 and rows.name == 'plus_rows4'
    result = fidelity.evaluate_geometry(geometry, [single, rows], 0.1, 0)['barriers']
    assert rows.barrier.cluster_count == 2
    np.testing.assert_allclose(result['plus_rows4']['crossing'],
                               result['dlgp_cbf_plus']['crossing'], atol=1e-6)
    with pytest.raises(ValueError, match='no parameter'):
        fidelity.configured_barrier('dlgp_cbf_plus', plus_max_row=4)

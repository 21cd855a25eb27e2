"""DLGP-CBF+: h is a distance with its zero at radius + margin; exact derivatives; bad input."""

from dataclasses import replace

import numpy as np
import pytest

from dlgp_cbf_ros.barrier import BarrierStatus
from dlgp_cbf_ros.barrier.base import without_receding_credit
from dlgp_cbf_ros.barrier.configured import load_barrier_config, make_barrier, training_set
from dlgp_cbf_ros.barrier.dlgp_cbf_plus import DLGPCBFPlus


def wall(x0, x1, y, spacing=0.1):
    xs = np.arange(x0, x1 + 1e-9, spacing)
    return np.column_stack([xs, np.full(len(xs), y)])


def random_cells(seed, count=30):
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.0, 1.0, size=(count, 2)), rng.normal(scale=0.5, size=(count, 2))


def test_one_cell_gives_the_distance_minus_radius_and_margin():
    cbf = DLGPCBFPlus(robot_radius=0.12, safety_margin=0.1, nugget=0.0)
    cbf.fit([[1.0, 2.0]])
    for distance in (0.05, 0.22, 1.0, 30.0):
        value = cbf.evaluate([1.0 + distance, 2.0])
        assert value.h == pytest.approx(distance - 0.22, abs=1e-12)
        np.testing.assert_allclose(value.grad, [1.0, 0.0], atol=1e-12)


def test_h_stays_between_the_smooth_minimum_bounds_for_any_layout():
    points, _ = random_cells(3)
    cbf = DLGPCBFPlus(length_scale=0.05)
    cbf.fit(points)
    queries = np.random.default_rng(4).uniform(-2.0, 2.0, size=(200, 2))
    h = cbf.evaluate_many(queries).h + cbf.zero_distance
    nearest = np.min(np.linalg.norm(queries[:, None] - cbf.points[None], axis=2), axis=1)
    weights = cbf.weights
    assert np.all(weights > 0)
    assert np.all(h >= nearest - 0.05 * np.log(weights.sum()) - 1e-12)
    assert np.all(h <= nearest - 0.05 * np.log(weights.min()) + 1e-12)


def test_gap_wider_than_twice_the_zero_distance_stays_open_on_its_midline():
    cbf = DLGPCBFPlus()
    for excess, is_open in ((0.05, True), (-0.05, False)):
        gap = 2 * cbf.zero_distance + excess
        cbf.fit(np.vstack([wall(-1.0, 1.0, gap / 2), wall(-1.0, 1.0, -gap / 2)]))
        assert (cbf.evaluate([0.05, 0.0]).h > 0) is is_open


def test_gradient_has_unit_length_far_away_and_never_saturates():
    cbf = DLGPCBFPlus()
    cbf.fit(wall(-1.0, 1.0, 0.0))
    near, far = cbf.evaluate([0.03, 0.5]), cbf.evaluate([0.03, 40.0])
    assert np.linalg.norm(far.grad) == pytest.approx(1.0, abs=1e-3)
    # Far away every cell is nearly as near as the nearest: h + R falls short of the distance
    # by at most l log(sum a) (the smooth-minimum bound), never more.
    assert 40.0 - cbf.length_scale * np.log(cbf.weights.sum()) <= far.h + cbf.zero_distance
    assert far.h + cbf.zero_distance <= 40.0
    assert near.grad[1] > 0.99


def test_gradient_matches_central_differences():
    points, velocities = random_cells(5)
    cbf = DLGPCBFPlus(length_scale=0.1)
    cbf.fit(points, velocities)
    query, step = np.array([1.4, 0.3]), 1e-6
    numeric = [(cbf.evaluate(query + step * e).h - cbf.evaluate(query - step * e).h)
               / (2 * step) for e in np.eye(2)]
    np.testing.assert_allclose(cbf.evaluate(query).grad, numeric, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize('length_scale', [0.02, 0.1, 0.5])
def test_dh_dt_matches_finite_differences_when_cells_move_apart(length_scale):
    points, velocities = random_cells(6)
    query, step = np.array([1.3, -0.4]), 1e-6
    cbf = DLGPCBFPlus(length_scale=length_scale)
    cbf.fit(points, velocities)
    analytic = cbf.evaluate(query).dh_dt
    ahead, behind = DLGPCBFPlus(length_scale=length_scale), DLGPCBFPlus(length_scale=length_scale)
    ahead.fit(points + step * velocities)
    behind.fit(points - step * velocities)
    numeric = (ahead.evaluate(query).h - behind.evaluate(query).h) / (2 * step)
    assert analytic == pytest.approx(numeric, rel=1e-6, abs=1e-9)


def test_rigid_translation_gives_minus_grad_h_dot_v():
    points, _ = random_cells(7)
    velocity = np.array([0.3, -0.2])
    cbf = DLGPCBFPlus(length_scale=0.1)
    cbf.fit(points, np.tile(velocity, (len(points), 1)))
    value = cbf.evaluate([0.2, 1.6])
    assert value.dh_dt == pytest.approx(-value.grad @ velocity, abs=1e-12)


def test_no_cells_means_no_constraint():
    cbf = DLGPCBFPlus()
    cbf.fit(np.zeros((0, 2)))
    value = cbf.evaluate([0.0, 0.0])
    assert value.status is BarrierStatus.NO_CONSTRAINT and value.h == np.inf


def test_a_query_on_a_cell_is_finite():
    cbf = DLGPCBFPlus()
    cbf.fit(wall(0.0, 0.5, 0.0))
    value = cbf.evaluate([0.2, 0.0])
    assert np.isfinite(value.h) and np.all(np.isfinite(value.grad))
    assert value.h < -cbf.zero_distance + 0.01


@pytest.mark.parametrize('kwargs', [{'length_scale': 0.0}, {'length_scale': np.nan},
                                    {'robot_radius': -0.1}, {'safety_margin': np.inf},
                                    {'nugget': -1e-6}])
def test_out_of_range_parameters_are_rejected(kwargs):
    with pytest.raises(ValueError):
        DLGPCBFPlus(**kwargs)


@pytest.mark.parametrize('points, velocities', [
    ([[0.0, np.nan]], None), ([[0.0, 1.0, 2.0]], None), ([[0.0, 1.0]], [[0.0, 1.0], [1.0, 2.0]]),
])
def test_malformed_fit_input_is_a_value_error(points, velocities):
    with pytest.raises(ValueError):
        DLGPCBFPlus().fit(points, velocities)


def test_packaged_configuration_puts_h_zero_at_footprint_plus_margin():
    params = load_barrier_config('dlgp_cbf_plus')
    cbf = make_barrier(params)
    assert cbf.zero_distance == pytest.approx(params.footprint_radius + params.safety_margin)
    cells = wall(-2.0, 2.0, 1.0, spacing=0.05)
    selected, velocities = training_set(params, cells, np.zeros_like(cells), [0.0, 0.0])
    assert len(selected) == params.max_points
    cbf.fit(selected, velocities)
    assert cbf.evaluate([0.0, 1.0 - cbf.zero_distance]).h == pytest.approx(0.0, abs=0.01)


def cylinder(centre, radius=0.3, count=40):
    angles = np.linspace(0.0, 2.0 * np.pi, count, endpoint=False)
    return np.column_stack([centre[0] + radius * np.cos(angles),
                            centre[1] + radius * np.sin(angles)])


def test_clusters_link_points_nearer_than_twice_the_zero_distance():
    cbf = DLGPCBFPlus(robot_radius=0.12, safety_margin=0.1, max_rows=4)
    # Gaps (surface to surface) of 0.40 m < 2 x 0.22 m and 0.50 m > 0.44 m.
    points = np.vstack([wall(0.0, 1.0, 0.0), wall(1.4, 2.0, 0.0), wall(2.5, 3.0, 0.0)])
    cbf.fit(points)
    assert cbf.cluster_count == 2


def test_rows_keep_a_mover_on_one_side_apart_from_a_static_obstacle_on_the_other():
    static, mover = cylinder((0.0, 0.8)), cylinder((0.0, -1.0))
    points = np.vstack([static, mover])
    velocities = np.vstack([np.zeros_like(static), np.tile([0.0, 0.5], (len(mover), 1))])
    one = DLGPCBFPlus(max_rows=1)
    one.fit(points, velocities)
    rows = DLGPCBFPlus(max_rows=4)
    rows.fit(points, velocities)
    single, several = one.evaluate_rows([0.0, 0.0]), rows.evaluate_rows([0.0, 0.0])
    assert len(single.h) == 1 and len(several.h) == 2
    # The single row sees only the nearer, static cylinder: no motion, gradient away from it.
    assert single.dh_dt[0] == pytest.approx(0.0, abs=1e-6)
    # The rows: the same nearest row first, then the mover's, which closes in at 0.5 m/s.
    np.testing.assert_allclose(several.h[0], single.h[0], atol=1e-9)
    np.testing.assert_allclose(several.grad[0], single.grad[0], atol=1e-9)
    # (a 40-gon of cells: the smooth minimum of a few nearly equidistant cells, |grad h| < 1)
    np.testing.assert_allclose(several.grad[1], [0.0, 1.0], atol=5e-3)
    assert several.dh_dt[1] == pytest.approx(-0.5, abs=5e-3)
    assert several.h[1] == pytest.approx(0.7 - rows.zero_distance, abs=2.0 * rows.length_scale)


def mover_beside_static_cylinder():
    """A static cylinder 0.6 m from the origin and a mover 0.3 m behind it, closing in."""
    static, mover = cylinder((0.0, 0.9), radius=0.3), cylinder((0.0, 1.65), radius=0.15)
    velocities = np.vstack([np.zeros_like(static), np.tile([0.0, -0.5], (len(mover), 1))])
    return np.vstack([static, mover]), velocities


def test_a_mover_in_a_static_obstacles_cluster_is_invisible_to_its_row_unless_split_by_speed():
    points, velocities = mover_beside_static_cylinder()
    merged = DLGPCBFPlus(max_rows=4)
    merged.fit(points, velocities)
    split = DLGPCBFPlus(max_rows=4, split_speed=0.05)
    split.fit(points, velocities)
    assert merged.cluster_count == 1 and split.cluster_count == 2
    one, two = merged.evaluate_rows([0.0, 0.0]), split.evaluate_rows([0.0, 0.0])
    # Merged, the static surface is the smooth minimum and the mover does not move the row.
    assert one.dh_dt[0] == pytest.approx(0.0, abs=1e-9)
    # Split: the same static row, and the mover's row, closing in at 0.5 m/s.
    assert two.h[0] == pytest.approx(one.h[0], abs=1e-12)
    assert two.dh_dt[1] == pytest.approx(-0.5, abs=5e-3)
    assert two.h[1] == pytest.approx(1.5 - split.zero_distance, abs=2.0 * split.length_scale)
    # Below the split speed the velocities do not split a cluster.
    slow = DLGPCBFPlus(max_rows=4, split_speed=0.6)
    slow.fit(points, velocities)
    assert slow.cluster_count == 1


def test_row_horizon_adds_a_closing_mover_after_the_nearest_rows():
    statics = [cylinder(c, radius=0.1, count=12) for c in ((0.6, 0.0), (0.0, 0.7), (-0.8, 0.0))]
    mover = cylinder((0.0, -1.5), radius=0.1, count=12)
    receding = cylinder((1.6, 0.0), radius=0.1, count=12)
    points = np.vstack(statics + [mover, receding])
    velocities = np.vstack([np.zeros((36, 2)), np.tile([0.0, 0.75], (12, 1)),
                            np.tile([0.75, 0.0], (12, 1))])
    by_h = DLGPCBFPlus(max_rows=2)
    by_h.fit(points, velocities)
    ahead = DLGPCBFPlus(max_rows=2, row_horizon=1.0)
    ahead.fit(points, velocities)
    rows_h, rows_ahead = by_h.evaluate_rows([0.0, 0.0]), ahead.evaluate_rows([0.0, 0.0])
    # By h the mover (h = 1.4 - 0.224) is the fourth row and left out. With the horizon the two
    # nearest stay and the closing mover follows; the static third cylinder and the receding
    # one do not close in and are not added.
    assert len(rows_h.h) == 2 and len(rows_ahead.h) == 3
    assert by_h.rows_per_point == 2 and ahead.rows_per_point == 4
    np.testing.assert_array_equal(rows_ahead.h[:2], rows_h.h)
    np.testing.assert_array_equal(rows_ahead.grad[:2], rows_h.grad)
    assert rows_ahead.dh_dt[2] == pytest.approx(-0.75, abs=5e-3)
    assert rows_ahead.h[2] == pytest.approx(1.4 - ahead.zero_distance, abs=0.02)
    # The safe set is the same: evaluate is still the smallest h.
    assert ahead.evaluate([0.0, 0.0]).h == rows_h.h[0]


def test_mover_headway_lowers_a_movers_row_by_its_speed_and_leaves_static_rows():
    points, velocities = mover_beside_static_cylinder()
    plain = DLGPCBFPlus(max_rows=4, split_speed=0.05)
    plain.fit(points, velocities)
    headway = DLGPCBFPlus(max_rows=4, split_speed=0.05, mover_headway=0.8)
    headway.fit(points, velocities)
    before, after = plain.evaluate_rows([0.0, 0.0]), headway.evaluate_rows([0.0, 0.0])
    # The mover (0.5 m/s) keeps 0.8 s x 0.5 m/s = 0.4 m more; gradients and rates unchanged.
    np.testing.assert_allclose(after.h, before.h - [0.0, 0.4], atol=1e-12)
    np.testing.assert_array_equal(after.grad, before.grad)
    np.testing.assert_array_equal(after.dh_dt, before.dh_dt)
    assert headway.evaluate_many([[0.0, 0.0]]).h[0] == after.h[0]


def test_the_packaged_barrier_keeps_a_closing_mover_beside_a_static_obstacle_as_a_row():
    params = load_barrier_config('dlgp_cbf_plus')
    barrier = make_barrier(params)
    points, velocities = mover_beside_static_cylinder()
    barrier.fit(*training_set(params, points, velocities, [0.0, 0.0]))
    rows = barrier.evaluate_rows([0.0, 0.0])
    mover = np.argmin(rows.dh_dt)
    assert rows.dh_dt[mover] == pytest.approx(-0.5, abs=5e-3)
    # The row is lowered by the headway: 1.5 m from the mover's cells, h = 1.5 - 0.224 - T x 0.5.
    assert rows.h[mover] == pytest.approx(1.5 - barrier.zero_distance
                                          - 0.5 * params.plus_mover_headway, abs=0.02)


@pytest.mark.parametrize('name', ['split_speed', 'row_horizon', 'mover_headway'])
@pytest.mark.parametrize('value', [-0.1, np.nan, np.inf])
def test_mover_options_must_be_finite_and_non_negative(name, value):
    with pytest.raises(ValueError, match=name):
        DLGPCBFPlus(max_rows=4, **{name: value})


def test_evaluate_with_rows_is_the_smallest_row_and_max_rows_caps_the_rows():
    centres = [(0.0, 1.0), (1.5, 0.0), (0.0, -2.0), (-2.5, 0.0)]
    points = np.vstack([cylinder(c, count=20) for c in centres])
    cbf = DLGPCBFPlus(max_rows=3)
    cbf.fit(points)
    assert cbf.cluster_count == 4
    rows = cbf.evaluate_rows([0.1, 0.0])
    assert len(rows.h) == 3 and np.all(np.diff(rows.h) >= 0.0)
    value = cbf.evaluate([0.1, 0.0])
    assert value.h == rows.h[0]
    np.testing.assert_array_equal(value.grad, rows.grad[0])
    field = cbf.evaluate_many([[0.1, 0.0], [-2.0, 0.0]])
    assert field.h[0] == rows.h[0]
    assert field.h[1] == pytest.approx(0.2 - cbf.zero_distance, abs=1e-3)


def test_rows_without_cells_are_no_rows():
    cbf = DLGPCBFPlus(max_rows=4)
    cbf.fit(np.zeros((0, 2)))
    rows = cbf.evaluate_rows([0.0, 0.0])
    assert rows.status is BarrierStatus.NO_CONSTRAINT and rows.h.shape == (0,)
    assert cbf.cluster_count == 0


@pytest.mark.parametrize('max_rows', [0, -1, 1.5, True])
def test_max_rows_must_be_a_positive_integer(max_rows):
    with pytest.raises(ValueError, match='max_rows'):
        DLGPCBFPlus(max_rows=max_rows)


def test_without_receding_credit_caps_dh_dt_at_zero_and_keeps_h_and_grad():
    barrier = DLGPCBFPlus(max_rows=4)
    # A cluster ahead moving away along x, one behind moving towards the robot.
    barrier.fit(np.array([[1.0, 0.0], [1.05, 0.05], [-1.0, 0.0]]),
                np.array([[0.5, 0.0], [0.5, 0.0], [0.5, 0.0]]))
    rows = barrier.evaluate_rows(np.zeros(2))
    capped = without_receding_credit(rows)
    assert np.sum(rows.dh_dt > 0.0) == 1 and np.sum(rows.dh_dt < 0.0) == 1
    np.testing.assert_array_equal(capped.dh_dt, np.minimum(rows.dh_dt, 0.0))
    np.testing.assert_array_equal(capped.h, rows.h)
    np.testing.assert_array_equal(capped.grad, rows.grad)
    assert capped.status is rows.status
    undefined = without_receding_credit(replace(rows, dh_dt=np.array([np.nan, 1.0])))
    assert np.isnan(undefined.dh_dt[0]) and undefined.dh_dt[1] == 0.0

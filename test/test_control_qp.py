"""CBF-QP safety filter: closed-form agreement, limits, slack, fallback, fixed OSQP pattern."""

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import osqp
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from dlgp_cbf_ros.control.cbf_qp import (CBFQP, FALLBACK, NEAR_RESIDUAL, RELAXED, RobotLimits,
                                         SOLVED)
from dlgp_cbf_ros.control.leading_point import to_unicycle

PAPER_LIMITS = RobotLimits(max_linear_speed=0.8, min_linear_speed=-0.1, max_angular_speed=2.84)
WIDE_LIMITS = RobotLimits(max_linear_speed=50.0, min_linear_speed=-50.0, max_angular_speed=500.0)
L = 0.1
ALPHA = 0.2

finite = st.floats(-1.0, 1.0, allow_nan=False)
angles = st.floats(-math.pi, math.pi, allow_nan=False)


class NonConvergingSolver:
    """Stand-in for OSQP that always stops at its iteration limit far from a solution."""

    def update(self, **_):
        pass

    def warm_start(self, **_):
        pass

    def solve(self, **_):
        info = SimpleNamespace(status='maximum iterations reached', iter=10000,
                               status_val=osqp.SolverStatus.OSQP_MAX_ITER_REACHED,
                               prim_res=0.5, dual_res=0.5)
        return SimpleNamespace(info=info, x=np.array([0.5, 0.5, 0.0]))


def half_plane_projection(u_nom, constraint, alpha):
    """Closed-form solution of min |u - u_nom|^2 s.t. grad . u >= -dh_dt - alpha h."""
    h, grad, dh_dt = constraint
    grad = np.asarray(grad)
    deficit = -dh_dt - alpha * h - grad @ u_nom
    return u_nom + max(0.0, deficit) / (grad @ grad) * grad


@settings(max_examples=150, deadline=None)
@given(theta=angles, ux=finite, uy=finite, h=st.floats(-0.5, 2.0), gx=finite, gy=finite,
       dh_dt=finite)
def test_solution_equals_half_plane_projection_when_only_the_barrier_row_is_active(
        theta, ux, uy, h, gx, gy, dh_dt):
    grad = np.array([gx, gy])
    assume(np.hypot(gx, gy) > 0.1)
    qp = CBFQP(WIDE_LIMITS, L, ALPHA)
    u_nom = np.array([ux, uy])
    u_safe, status = qp.certify([0.0, 0.0, theta], u_nom, (h, grad, dh_dt))
    expected = half_plane_projection(u_nom, (h, grad, dh_dt), ALPHA)
    assert status.status == SOLVED
    assert status.slack == pytest.approx(0.0, abs=1e-6)
    # OSQP's accuracy: when u_nom lies within ~1e-6 of the boundary the row's multiplier is
    # below the solver tolerance, polishing cannot identify the active set and the answer is
    # off by up to about 1e-5 (on the safe side in the cases seen).
    np.testing.assert_allclose(u_safe, expected, atol=2e-5)


@settings(max_examples=300, deadline=None)
@given(theta=angles, ux=st.floats(-3, 3), uy=st.floats(-3, 3), h=st.floats(-1.0, 2.0),
       gx=st.floats(-5, 5), gy=st.floats(-5, 5), dh_dt=st.floats(-2, 2),
       constrained=st.booleans())
def test_returned_command_always_respects_the_speed_limits(
        theta, ux, uy, h, gx, gy, dh_dt, constrained):
    qp = CBFQP(PAPER_LIMITS, L, ALPHA)
    constraint = (h, [gx, gy], dh_dt) if constrained else None
    u_safe, status = qp.certify([1.0, -2.0, theta], [ux, uy], constraint)
    assert status.status in (SOLVED, RELAXED)
    assert PAPER_LIMITS.min_linear_speed <= status.v <= PAPER_LIMITS.max_linear_speed
    assert abs(status.w) <= PAPER_LIMITS.max_angular_speed
    np.testing.assert_allclose(to_unicycle(u_safe, theta, L), (status.v, status.w), atol=1e-9)


def test_conflict_between_barrier_and_limits_is_relaxed_with_the_smallest_slack():
    qp = CBFQP(PAPER_LIMITS, L, ALPHA)
    # Heading +x, h grows toward -x and the row demands u_x <= -0.5, but v >= -0.1 and at
    # theta = 0 the lateral motion cannot help: the best is u_x = -0.1, violating by 0.4.
    h, dh_dt = 0.0, -0.5
    u_safe, status = qp.certify([0.0, 0.0, 0.0], [0.3, 0.0], (h, [-1.0, 0.0], dh_dt))
    assert status.status == RELAXED
    assert status.slack == pytest.approx(0.4, abs=1e-4)
    assert status.v == pytest.approx(-0.1, abs=1e-6)
    assert u_safe[0] == pytest.approx(-0.1, abs=1e-6)


def test_feasible_nominal_input_passes_unchanged_without_the_solver():
    qp = CBFQP(PAPER_LIMITS, L, ALPHA)
    u_nom = np.array([0.3, 0.01])
    u_safe, status = qp.certify([0.0, 0.0, 0.0], u_nom, (1.0, [1.0, 0.0], 0.0))
    np.testing.assert_array_equal(u_safe, u_nom)
    assert (status.status, status.iterations, status.deviation) == (SOLVED, 0, 0.0)


def test_without_constraint_only_the_limits_bind():
    qp = CBFQP(PAPER_LIMITS, L, ALPHA)
    u_safe, status = qp.certify([0.0, 0.0, 0.0], [2.0, 0.0], None)
    assert status.status == SOLVED
    assert status.v == pytest.approx(0.8, abs=1e-6)
    assert math.isnan(status.h) and status.slack == 0.0


def test_flat_barrier_with_a_violated_condition_reports_the_violation_as_slack():
    qp = CBFQP(PAPER_LIMITS, L, ALPHA)
    # grad = 0: no input changes the condition dh_dt + alpha h = -0.3 < 0.
    _, status = qp.certify([0.0, 0.0, 0.0], [0.3, 0.0], (0.5, [0.0, 0.0], -0.4))
    assert status.status == RELAXED
    assert status.slack == pytest.approx(0.3, abs=1e-6)


def test_solver_failure_brakes_with_fallback_status():
    qp = CBFQP(PAPER_LIMITS, L, ALPHA)

    qp._solvers[1, False] = NonConvergingSolver()
    u_safe, status = qp.certify([0.0, 0.0, 0.0], [0.3, 0.0], (0.0, [-1.0, 0.0], -0.5))
    np.testing.assert_array_equal(u_safe, [0.0, 0.0])
    assert (status.status, status.v, status.w) == (FALLBACK, 0.0, 0.0)
    assert 'braking' in status.reason


@pytest.mark.parametrize('theta', [0.484375, 0.48828125])
def test_barrier_line_through_a_corner_of_the_speed_box_is_solved_not_braked(theta):
    # Found by hypothesis: v = v_min and L w = -L w_max and the barrier row all active at
    # once; ADMM ends at its iteration limit a few 1e-5 m/s from the answer.
    qp = CBFQP(PAPER_LIMITS, L, ALPHA)
    u_safe, status = qp.certify([1.0, -2.0, theta], [0.0, 0.0],
                                (-0.7421875, [0.0, -1.0], -0.14949692627778122))
    assert status.status in (SOLVED, RELAXED)
    assert PAPER_LIMITS.contains(status.v, status.w)
    assert status.slack < 1e-3


def test_warm_started_solver_matches_a_fresh_one_when_zero_entries_become_nonzero():
    """theta = 0 makes entries of A zero; later steps make them non-zero (fixed pattern)."""
    rng = np.random.default_rng(3)
    warm = CBFQP(PAPER_LIMITS, L, ALPHA)
    for theta in [0.0, 0.7, 0.0, -2.0, math.pi / 2, 0.0, 1.2]:
        u_nom = rng.normal(size=2) * 0.5
        constraint = (rng.uniform(-0.2, 0.5), rng.normal(size=2), rng.normal() * 0.3)
        u_warm, _ = warm.certify([0.0, 0.0, theta], u_nom, constraint)
        u_fresh, _ = CBFQP(PAPER_LIMITS, L, ALPHA).certify([0.0, 0.0, theta], u_nom,
                                                           constraint)
        np.testing.assert_allclose(u_warm, u_fresh, atol=1e-5)


@pytest.mark.parametrize('state, u_nom, constraint', [
    ([0.0, 0.0, math.nan], [0.1, 0.0], None),
    ([0.0, 0.0, 0.0], [math.inf, 0.0], None),
    ([0.0, 0.0, 0.0], [0.1, 0.0], (math.nan, [1.0, 0.0], 0.0)),
    ([0.0, 0.0, 0.0], [0.1, 0.0], (0.1, [1.0, 0.0, 0.0], 0.0)),
    ([0.0, 0.0], [0.1, 0.0], None),
])
def test_invalid_inputs_raise_value_error(state, u_nom, constraint):
    with pytest.raises(ValueError):
        CBFQP(PAPER_LIMITS, L, ALPHA).certify(state, u_nom, constraint)


def test_limits_that_forbid_stopping_are_rejected():
    with pytest.raises(ValueError, match='braking'):
        RobotLimits(max_linear_speed=0.8, min_linear_speed=0.1, max_angular_speed=1.0)


def test_reachable_bounds_are_the_limits_around_the_previous_command():
    box = PAPER_LIMITS.reachable((0.75, -2.7), 1.0, 4.0, 0.1)
    assert box == pytest.approx((0.65, 0.8, -2.84, -2.3))
    assert PAPER_LIMITS.reachable((0.0, 0.0), 1.0, 4.0, 0.0) == (0.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError):
        PAPER_LIMITS.reachable((math.nan, 0.0), 1.0, 4.0, 0.1)


@settings(max_examples=200, deadline=None)
@given(theta=angles, ux=st.floats(-3, 3), uy=st.floats(-3, 3), h=st.floats(-1.0, 2.0),
       gx=st.floats(-5, 5), gy=st.floats(-5, 5), dh_dt=st.floats(-2, 2),
       v0=st.floats(-0.1, 0.8), w0=st.floats(-2.84, 2.84))
def test_a_reachable_box_bounds_every_certified_command(
        theta, ux, uy, h, gx, gy, dh_dt, v0, w0):
    qp = CBFQP(PAPER_LIMITS, L, ALPHA)
    box = PAPER_LIMITS.reachable((v0, w0), 1.0, 4.0, 0.1)
    _, status = qp.certify([0.0, 0.0, theta], [ux, uy], (h, [gx, gy], dh_dt), box)
    assert status.status in (SOLVED, RELAXED)
    assert box.v_min - 1e-9 <= status.v <= box.v_max + 1e-9
    assert box.w_min - 1e-9 <= status.w <= box.w_max + 1e-9


def test_a_row_missing_the_reachable_box_by_a_micrometre_per_second_is_relaxed_not_braked():
    # Found by hypothesis: OSQP ends "solved inaccurate" with residuals ~5e-7 here.
    qp = CBFQP(PAPER_LIMITS, L, ALPHA)
    box = PAPER_LIMITS.reachable((0.0, 0.0), 1.0, 4.0, 0.1)
    u_safe, status = qp.certify([0.0, 0.0, 0.0], [0.0, 0.0], (-0.5, [0.99999, 0.0], 0.0), box)
    assert status.status == RELAXED
    assert status.v == pytest.approx(0.1, abs=1e-9)
    assert status.slack == pytest.approx(1e-6, abs=1e-7)


def test_braking_in_a_reachable_box_that_excludes_the_stop_slows_down_as_fast_as_it_can():
    qp = CBFQP(PAPER_LIMITS, L, ALPHA)

    qp._solvers[1, False] = NonConvergingSolver()
    box = PAPER_LIMITS.reachable((0.6, 1.0), 1.0, 4.0, 0.1)
    _, status = qp.certify([0.0, 0.0, 0.0], [0.3, 0.0], (0.0, [-1.0, 0.0], -0.5), box)
    assert status.status == FALLBACK
    assert (status.v, status.w) == pytest.approx((0.5, 0.6))


# --- slow_down filter policy -----------------------------------------------------------------

def command_direction(u):
    return u / np.hypot(*u)


@settings(max_examples=150, deadline=None)
@given(theta=angles, ux=finite, uy=finite, h=st.floats(-0.5, 2.0), gx=finite, gy=finite,
       dh_dt=finite)
def test_slow_down_returns_the_nominal_scaled_by_the_largest_admissible_factor(
        theta, ux, uy, h, gx, gy, dh_dt):
    assume(np.hypot(ux, uy) > 1e-3 and np.hypot(gx, gy) > 1e-3)
    qp = CBFQP(WIDE_LIMITS, L, ALPHA)
    u_nom = np.array([ux, uy])
    constraint = (h, np.array([gx, gy]), dh_dt)
    u_safe, status = qp.certify_slow_down([0.0, 0.0, theta], u_nom, constraint)
    condition = lambda u: np.array([gx, gy]) @ u + dh_dt + ALPHA * h  # noqa: E731
    scale = np.hypot(*u_safe) / np.hypot(*u_nom)
    assert 0.0 <= scale <= 1.0 + 1e-12
    # (A subnormal scale, 5e-324 for dh/dt = 5e-324 found by hypothesis, has no direction.)
    if scale > 1e-12:
        np.testing.assert_allclose(command_direction(u_safe), command_direction(u_nom),
                                   atol=1e-9)
    if status.status == SOLVED:
        assert condition(u_safe) >= -1e-9
        # Largest: a slightly larger scale (if any is left) violates the barrier.
        if scale < 1.0 - 1e-9:
            assert condition(min(1.0, scale + 1e-6) * u_nom) < 0.0
    else:
        assert status.status == RELAXED
        # Neither a stop nor the full command satisfies it: the scale is the least violating.
        assert condition(np.zeros(2)) < 0.0 and condition(u_nom) < 0.0
        assert condition(u_safe) >= max(condition(np.zeros(2)), condition(u_nom)) - 1e-12
        assert status.slack == pytest.approx(-condition(u_safe), abs=1e-9)


def test_slow_down_stops_straight_at_the_margin_where_minimal_deviation_swerves():
    qp = CBFQP(PAPER_LIMITS, L, ALPHA)
    # Driving straight at a wall ahead (grad h points back, toward -x), at the margin: h = 0.
    state, u_nom = [0.0, 0.0, 0.0], np.array([0.8, 0.0])
    at_margin = (0.0, np.array([-1.0, 0.0]), 0.0)
    slowed, status = qp.certify_slow_down(state, u_nom, at_margin)
    assert np.allclose(slowed, 0.0) and status.status == SOLVED
    assert 'slowed down to 0 %' in status.reason
    # Further out the approach speed is what alpha allows: alpha * h / |grad h| toward the wall.
    far = (1.0, np.array([-1.0, 0.0]), 0.0)
    slowed, status = qp.certify_slow_down(state, u_nom, far)
    np.testing.assert_allclose(slowed, [ALPHA * 1.0, 0.0], atol=1e-12)
    # A wall seen at an angle: the minimal-deviation QP keeps speed by going sideways along
    # it, slow_down keeps the commanded heading.
    oblique = (1.0, np.array([-0.8, 0.6]), 0.0)
    swerved, _ = qp.certify(state, u_nom, oblique)
    slowed, _ = qp.certify_slow_down(state, u_nom, oblique)
    assert swerved[1] > 0.1 and np.hypot(*swerved) > 2.0 * np.hypot(*slowed)
    assert slowed[1] == 0.0 and 0.0 < slowed[0] < 0.8


def test_slow_down_passes_an_admissible_command_unchanged():
    qp = CBFQP(PAPER_LIMITS, L, ALPHA)
    u_nom = np.array([0.3, 0.1])
    u_safe, status = qp.certify_slow_down([0.0, 0.0, 0.0], u_nom,
                                          (1.0, np.array([1.0, 0.0]), 0.0))
    assert np.array_equal(u_safe, u_nom)
    assert (status.status, status.deviation, status.reason) == (SOLVED, 0.0, '')


def test_slow_down_scales_a_command_beyond_the_limits_into_them():
    qp = CBFQP(PAPER_LIMITS, L, ALPHA)
    u_safe, status = qp.certify_slow_down([0.0, 0.0, 0.0], np.array([1.6, 0.0]), None)
    np.testing.assert_allclose(u_safe, [0.8, 0.0])
    assert status.v == pytest.approx(0.8) and status.status == SOLVED


def test_slow_down_inside_the_margin_stops_rather_than_driving_on():
    qp = CBFQP(PAPER_LIMITS, L, ALPHA)
    # h < 0 and the command leads further in: no scale satisfies the row, a stop violates least.
    inside = (-0.2, np.array([-1.0, 0.0]), 0.0)
    u_safe, status = qp.certify_slow_down([0.0, 0.0, 0.0], np.array([0.5, 0.0]), inside)
    assert np.allclose(u_safe, 0.0)
    assert status.status == RELAXED and status.slack == pytest.approx(ALPHA * 0.2)
    # A command leading out keeps its full speed (the largest scale violates least).
    u_safe, status = qp.certify_slow_down([0.0, 0.0, math.pi], np.array([-0.05, 0.0]), inside)
    np.testing.assert_allclose(u_safe, [-0.05, 0.0])


def test_slow_down_uses_the_qp_when_no_scaled_command_is_reachable():
    qp = CBFQP(PAPER_LIMITS, L, ALPHA)
    # Turning hard left, the driver now asks for a hard right: one step of angular
    # acceleration cannot reach any scale of it.
    bounds = PAPER_LIMITS.reachable((0.2, 2.0), 1.0, 4.0, 0.1)
    u_nom = np.array([0.2, -0.2])
    u_safe, status = qp.certify_slow_down([0.0, 0.0, 0.0], u_nom, None, bounds)
    assert 'no slower command of this direction is reachable' in status.reason
    assert bounds.w_min - 1e-9 <= status.w <= bounds.w_max + 1e-9


@pytest.mark.parametrize('state, u_nom, constraint', [
    ([0.0, 0.0], [0.1, 0.0], None),
    ([0.0, 0.0, 0.0], [math.nan, 0.0], None),
    ([0.0, 0.0, 0.0], [0.1, 0.0], (math.inf, [1.0, 0.0], 0.0)),
])
def test_slow_down_rejects_invalid_inputs_with_value_error(state, u_nom, constraint):
    with pytest.raises(ValueError):
        CBFQP(PAPER_LIMITS, L, ALPHA).certify_slow_down(state, u_nom, constraint)


def test_two_rows_from_opposite_sides_brake_where_the_nearer_row_alone_pushes_across():
    qp = CBFQP(PAPER_LIMITS, L, 1.0)
    # Heading +x at 0.5 m/s between a static obstacle (+y side, at the margin) and a mover
    # closing in from -y (h > 0 but dh/dt < 0).
    static = (0.0, np.array([0.0, -1.0]), 0.0)
    mover = (0.05, np.array([0.0, 1.0]), -0.4)
    u_nom = np.array([0.5, 0.0])
    u_mover_only, _ = qp.certify([0.0, 0.0, 0.0], u_nom, mover)
    assert u_mover_only[1] > 0.25         # pushed towards +y, into the static obstacle
    u_safe, status = qp.certify([0.0, 0.0, 0.0], u_nom, [static, mover])
    # Both rows cannot hold (the mover asks for +0.35 m/s along +y, the static row for <= 0):
    # the shared slack spreads the violation, half each, instead of sacrificing the static row.
    assert status.status == RELAXED
    assert u_safe[1] == pytest.approx(0.175, abs=1e-4)
    assert status.slack == pytest.approx(0.175, abs=1e-4)
    assert status.h == 0.0


@settings(max_examples=150, deadline=None)
@given(theta=angles, ux=finite, uy=finite,
       rows=st.lists(st.tuples(st.floats(-0.5, 2.0), finite, finite, finite), min_size=1,
                     max_size=5))
def test_several_rows_are_all_satisfied_or_relaxed_with_the_reported_largest_violation(
        theta, ux, uy, rows):
    assume(all(np.hypot(gx, gy) > 1e-3 for _, gx, gy, _ in rows))
    qp = CBFQP(WIDE_LIMITS, L, ALPHA)
    constraint = [(h, np.array([gx, gy]), dh_dt) for h, gx, gy, dh_dt in rows]
    u_safe, status = qp.certify([0.0, 0.0, theta], [ux, uy], constraint)
    conditions = [g @ u_safe + dh_dt + ALPHA * h for h, g, dh_dt in constraint]
    assert status.slack == pytest.approx(max(0.0, -min(conditions)), abs=1e-9)
    assert status.h == min(h for h, _, _ in constraint)
    if status.status == SOLVED:
        assert min(conditions) >= -1e-4
    # One row asking for a speed within the wide limits (50 m/s in every direction of u) is
    # feasible: the QP then solves. (A flat gradient can ask for more: |grad| = 0.016 with
    # dh/dt = -1 asks for 64 m/s, found by hypothesis.)
    if len(rows) == 1:
        h, grad, dh_dt = constraint[0]
        if abs(-dh_dt - ALPHA * h) / np.hypot(*grad) < WIDE_LIMITS.max_linear_speed:
            assert status.status == SOLVED


def test_one_row_in_a_list_is_the_same_problem_as_the_row_itself():
    row = (0.1, np.array([-1.0, 0.2]), -0.1)
    single = CBFQP(PAPER_LIMITS, L, ALPHA).certify([0.0, 0.0, 0.3], [0.6, 0.1], row)
    listed = CBFQP(PAPER_LIMITS, L, ALPHA).certify([0.0, 0.0, 0.3], [0.6, 0.1], [row])
    np.testing.assert_array_equal(single[0], listed[0])
    assert replace(single[1], solve_time=0.0) == replace(listed[1], solve_time=0.0)
    empty = CBFQP(PAPER_LIMITS, L, ALPHA).certify([0.0, 0.0, 0.3], [0.6, 0.1], [])
    none = CBFQP(PAPER_LIMITS, L, ALPHA).certify([0.0, 0.0, 0.3], [0.6, 0.1], None)
    np.testing.assert_array_equal(empty[0], none[0])


def test_slow_down_with_rows_takes_the_largest_scale_every_row_admits():
    qp = CBFQP(WIDE_LIMITS, L, 1.0)
    u_nom = np.array([1.0, 0.0])
    # Row 1 admits s <= 0.5, row 2 admits s <= 0.3 (both: approach -1 per unit s).
    rows = [(0.5, np.array([-1.0, 0.0]), 0.0), (0.3, np.array([-1.0, 0.0]), 0.0)]
    u_safe, status = qp.certify_slow_down([0.0, 0.0, 0.0], u_nom, rows)
    assert status.status == SOLVED
    np.testing.assert_allclose(u_safe, [0.3, 0.0], atol=1e-12)


def test_slow_down_with_conflicting_rows_takes_the_scale_of_least_largest_violation():
    qp = CBFQP(WIDE_LIMITS, L, 1.0)
    u_nom = np.array([1.0, 0.0])
    # Row 1 wants s <= -0.2 (inside its margin, the command leads in), row 2 wants s >= 0.4.
    rows = [(-0.2, np.array([-1.0, 0.0]), 0.0), (-0.4, np.array([1.0, 0.0]), 0.0)]
    u_safe, status = qp.certify_slow_down([0.0, 0.0, 0.0], u_nom, rows)
    # Violations: row 1 is 0.2 + s, row 2 is 0.4 - s; equal at s = 0.1 (0.3 each).
    assert status.status == RELAXED
    np.testing.assert_allclose(u_safe, [0.1, 0.0], atol=1e-12)
    assert status.slack == pytest.approx(0.3, abs=1e-12)


def test_braking_distance_slows_down_earlier_when_driving_fast_at_a_wall():
    wall_ahead = (0.2, np.array([-1.0, 0.0]), 0.0)   # 0.2 m beyond the margin, straight ahead
    plain = CBFQP(WIDE_LIMITS, L, 1.0)
    braking = CBFQP(WIDE_LIMITS, L, 1.0, braking_deceleration=1.0)
    u_nom = np.array([0.8, 0.0])
    # At rest the rows are unchanged: approach at alpha h = 0.2 m/s.
    u_rest, _ = braking.certify_slow_down([0.0, 0.0, 0.0], u_nom, wall_ahead, speed=0.0)
    u_plain, _ = plain.certify_slow_down([0.0, 0.0, 0.0], u_nom, wall_ahead, speed=0.5)
    np.testing.assert_allclose(u_rest, [0.2, 0.0], atol=1e-12)
    np.testing.assert_array_equal(u_plain, u_rest)
    # At 0.5 m/s the braking distance 0.125 m is taken off: approach at most 0.075 m/s.
    u_fast, status = braking.certify_slow_down([0.0, 0.0, 0.0], u_nom, wall_ahead, speed=0.5)
    np.testing.assert_allclose(u_fast, [0.075, 0.0], atol=1e-12)
    assert status.h == 0.2 and status.slack == 0.0


@pytest.mark.parametrize('grad, speed', [
    ([0.0, -1.0], 0.8),      # obstacle beside the direction of travel
    ([1.0, 0.0], 0.8),       # obstacle behind, driving away from it
    ([-1.0, 0.0], -0.1),     # obstacle ahead, backing away from it
])
def test_braking_distance_leaves_rows_alone_unless_the_robot_travels_towards_the_surface(
        grad, speed):
    row = (0.05, np.array(grad), -0.1)
    u_nom = np.array([0.3, 0.1])
    plain = CBFQP(PAPER_LIMITS, L, ALPHA).certify([0.0, 0.0, 0.0], u_nom, row)
    braking = CBFQP(PAPER_LIMITS, L, ALPHA, braking_deceleration=1.0).certify(
        [0.0, 0.0, 0.0], u_nom, row, speed=speed)
    np.testing.assert_allclose(braking[0], plain[0], atol=1e-9)


def test_braking_distance_rejects_a_bad_deceleration_or_speed():
    for deceleration in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match='braking_deceleration'):
            CBFQP(PAPER_LIMITS, L, ALPHA, braking_deceleration=deceleration)
    qp = CBFQP(PAPER_LIMITS, L, ALPHA, braking_deceleration=1.0)
    with pytest.raises(ValueError, match='speed'):
        qp.certify([0.0, 0.0, 0.0], [0.3, 0.0], (0.1, [-1.0, 0.0], 0.0), speed=math.nan)


RETREAT_WEIGHT = 10.0


def test_with_retreat_weight_a_squeezed_robot_stops_instead_of_approaching_the_static_obstacle():
    qp = CBFQP(PAPER_LIMITS, L, 1.0, retreat_weight=RETREAT_WEIGHT)
    # The squeeze of the shared-slack test above: static obstacle at the margin on +y, a mover
    # closing in from -y. Moving away from the mover means approaching the static obstacle.
    static = (0.0, np.array([0.0, -1.0]), 0.0)
    mover = (0.05, np.array([0.0, 1.0]), -0.4)
    u_safe, status = qp.certify([0.0, 0.0, 0.0], np.array([0.5, 0.0]), [static, mover])
    assert status.status == RELAXED
    assert 'no obstacle approached' in status.reason
    assert abs(u_safe[1]) < 1e-4           # neither towards the static obstacle nor the mover
    assert status.slack == pytest.approx(0.35, abs=1e-4)   # the mover row's retreat given up


@settings(max_examples=150, deadline=None)
@given(theta=angles, ux=finite, uy=finite,
       rows=st.lists(st.tuples(st.floats(-0.5, 2.0), finite, finite, finite), min_size=1,
                     max_size=5))
# Found by hypothesis: wedges 0.13 and 0.4 degrees wide, where ADMM ends up to 7e-4 m/s into
# the wedge at its iteration limit or, split, does not converge (the one-slack answer stands).
@example(theta=2.0, ux=0.0, uy=1.0, rows=[(0.0, 0.90625, 0.90234375, 0.0),
                                          (0.0, -1.0, 0.0, 0.0), (0.0, -1.0, -1.0, 0.0)])
@example(theta=0.0, ux=0.0, uy=1.0, rows=[(0.0, 0.90625, 0.8984375, 0.0),
                                          (0.0, -1.0, -1.0, 0.0)])
def test_with_retreat_weight_no_row_is_approached_while_a_stop_is_admissible(theta, ux, uy, rows):
    assume(all(np.hypot(gx, gy) > 1e-3 for _, gx, gy, _ in rows))
    qp = CBFQP(PAPER_LIMITS, L, ALPHA, retreat_weight=RETREAT_WEIGHT)
    constraint = [(h, np.array([gx, gy]), dh_dt) for h, gx, gy, dh_dt in rows]
    u_safe, status = qp.certify([0.0, 0.0, theta], [ux, uy], constraint)
    # u = 0 is within the limits and meets min(b_k, 0) of every row, so every returned command
    # keeps each obstacle's approach within what its row allows (the normalised row n . u >=
    # min(b, 0)), to the residual of an iteration-limited answer; only moving away may be given
    # up. A solver failure brakes: a stop.
    for h, grad, dh_dt in constraint:
        bound = (-dh_dt - ALPHA * h) / np.hypot(*grad)
        assert grad @ u_safe / np.hypot(*grad) >= min(bound, 0.0) - NEAR_RESIDUAL
    assert status.status in (SOLVED, RELAXED, FALLBACK)
    if status.status == FALLBACK:
        assert np.all(u_safe == 0.0)


@settings(max_examples=150, deadline=None)
@given(theta=angles, ux=finite, uy=finite, h=st.floats(-0.5, 2.0), gx=finite, gy=finite,
       dh_dt=finite)
def test_with_one_satisfiable_row_the_retreat_weight_gives_the_shared_slack_answer(
        theta, ux, uy, h, gx, gy, dh_dt):
    assume(np.hypot(gx, gy) > 1e-3)
    row = (h, np.array([gx, gy]), dh_dt)
    shared, shared_status = CBFQP(PAPER_LIMITS, L, ALPHA).certify([0.0, 0.0, theta], [ux, uy],
                                                                  row)
    split, split_status = CBFQP(PAPER_LIMITS, L, ALPHA, retreat_weight=RETREAT_WEIGHT).certify(
        [0.0, 0.0, theta], [ux, uy], row)
    # The split QP is solved only when the one-slack QP relaxes a row; otherwise its answer
    # stands. (A split QP from the start traded retreat for less deviation along a box edge
    # nearly parallel to a satisfiable row: its multiplier exceeded retreat_weight.)
    assert split_status.status == shared_status.status
    if shared_status.status == SOLVED:
        np.testing.assert_array_equal(split, shared)


@pytest.mark.parametrize('weight', [0.0, -1.0, 100.0, 150.0, math.nan, math.inf])
def test_a_retreat_weight_outside_zero_to_slack_weight_is_rejected(weight):
    with pytest.raises(ValueError, match='retreat_weight'):
        CBFQP(PAPER_LIMITS, L, ALPHA, slack_weight=100.0, retreat_weight=weight)

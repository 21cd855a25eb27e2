"""Grid planner, path follower, MPC path reference and stall detector (pure cores)."""

from dataclasses import replace
import math

import numpy as np
import pytest

from dlgp_cbf_ros.control.mpc_dcbf import (MPCDCBF, MPCSettings, path_reference_points,
                                           reference_points)
from dlgp_cbf_ros.control.nominal import GoToGoal
from dlgp_cbf_ros.control.planner import (clear_moving_obstacles, follow_path, geometry_of,
                                          GridPlanner, moving_obstacle_zones, NO_PATH, PLANNED,
                                          PlannerSettings, project_on_path)
from dlgp_cbf_ros.control.stall import StallDetector
from dlgp_cbf_ros.perception.grid import robot_centred_geometry

RESOLUTION = 0.1
SETTINGS = PlannerSettings(footprint_radius=0.124, margin=0.1, clearance_distance=0.3,
                           occupied_threshold=50, hysteresis=0.25)


def empty_grid(centre=(0.0, 0.0), size=12.0):
    geometry = robot_centred_geometry(np.asarray(centre, dtype=float), RESOLUTION, size)
    return np.zeros((geometry.height, geometry.width), dtype=np.int8), geometry


def mark_segment(values, geometry, start, end, value=100):
    """Occupy the cells along a segment (what a LiDAR sees of a thin wall)."""
    count = int(math.hypot(end[0] - start[0], end[1] - start[1]) / (0.25 * RESOLUTION)) + 1
    points = np.linspace(start, end, count)
    rows, cols, inside = geometry.cell_of(points)
    values[rows[inside], cols[inside]] = value


def occupied_centres(values, geometry, threshold=50):
    return geometry.centres(np.flatnonzero(values.ravel() >= threshold))


def min_distance(path, centres):
    return float(np.min(np.hypot(*(path[:, None, :] - centres[None, :, :]).transpose(2, 0, 1))))


def test_path_goes_around_a_wall_across_the_route_and_ends_at_the_goal():
    values, geometry = empty_grid()
    mark_segment(values, geometry, (2.0, -1.5), (2.0, 1.5))
    plan = GridPlanner(SETTINGS).plan(values, geometry, [0.0, 0.0], [4.0, 0.0])
    assert plan.status == PLANNED and plan.reaches_goal
    np.testing.assert_allclose(plan.path[0], [0.0, 0.0])
    np.testing.assert_allclose(plan.path[-1], [4.0, 0.0])
    # Around an end of the wall, never closer to a wall cell than the footprint.
    assert np.max(np.abs(plan.path[:, 1])) > 1.5 + SETTINGS.footprint_radius
    assert min_distance(plan.path, occupied_centres(values, geometry)) > SETTINGS.footprint_radius
    length = float(np.sum(np.hypot(*np.diff(plan.path, axis=0).T)))
    assert plan.cost >= length - 1e-9


def test_remembered_cells_at_the_threshold_block_and_unknown_cells_are_free():
    values, geometry = empty_grid()
    values[:] = -1                                            # unknown everywhere
    mark_segment(values, geometry, (2.0, -1.5), (2.0, 1.5), value=50)
    mark_segment(values, geometry, (2.0, -3.0), (2.0, -1.5), value=49)
    plan = GridPlanner(SETTINGS).plan(values, geometry, [0.0, 0.0], [4.0, 0.0])
    assert plan.status == PLANNED
    # The 49-valued part of the wall is free: the path takes the gap it leaves below y = -1.5.
    crossing = plan.path[np.argmin(np.abs(plan.path[:, 0] - 2.0))]
    assert -3.0 < crossing[1] < -1.5


def test_no_path_when_the_goal_is_enclosed_or_blocked():
    values, geometry = empty_grid()
    for corner_a, corner_b in (((2.0, -1.0), (2.0, 1.0)), ((2.0, 1.0), (4.0, 1.0)),
                               ((4.0, 1.0), (4.0, -1.0)), ((4.0, -1.0), (2.0, -1.0))):
        mark_segment(values, geometry, corner_a, corner_b)
    planner = GridPlanner(SETTINGS)
    enclosed = planner.plan(values, geometry, [0.0, 0.0], [3.0, 0.0])
    assert enclosed.status == NO_PATH and 'not reachable' in enclosed.reason
    assert enclosed.path.shape == (0, 2) and enclosed.cost == math.inf
    blocked = planner.plan(values, geometry, [0.0, 0.0], [2.05, 0.0])
    assert blocked.status == NO_PATH and 'inside the inflated obstacles' in blocked.reason
    values[60, 61] = 100                                       # a cell next to the robot
    inside = planner.plan(values, geometry, [0.0, 0.0], [-3.0, 0.0])
    assert inside.status == NO_PATH and 'touches an occupied cell' in inside.reason


def test_goal_off_the_grid_is_approached_through_the_edge_toward_it():
    values, geometry = empty_grid(size=6.0)                   # covers [-3, 3] m
    mark_segment(values, geometry, (1.5, -1.0), (1.5, 3.0))   # wall open below y = -1
    plan = GridPlanner(SETTINGS).plan(values, geometry, [0.0, 0.0], [20.0, 0.0])
    assert plan.status == PLANNED and not plan.reaches_goal
    end = plan.path[-1]
    assert end[0] > 3.0 - 2 * RESOLUTION                      # at the edge facing the goal
    assert np.min(plan.path[:, 1]) < -1.0                     # around the wall's open end
    remaining = math.hypot(*(np.array([20.0, 0.0]) - end))
    assert plan.cost > remaining


def test_a_closed_room_with_the_goal_off_the_grid_is_no_path():
    values, geometry = empty_grid(size=4.0)
    for a, b in (((-1.5, -1.5), (1.5, -1.5)), ((1.5, -1.5), (1.5, 1.5)),
                 ((1.5, 1.5), (-1.5, 1.5)), ((-1.5, 1.5), (-1.5, -1.5))):
        mark_segment(values, geometry, a, b)
    plan = GridPlanner(SETTINGS).plan(values, geometry, [0.0, 0.0], [10.0, 0.0])
    assert plan.status == NO_PATH and 'no edge cell' in plan.reason
    values[15:25, 34:37] = 0                                   # a 1 m door in its east wall
    plan = GridPlanner(SETTINGS).plan(values, geometry, [0.0, 0.0], [10.0, 0.0])
    assert plan.status == PLANNED and plan.path[-1][0] > 1.5


def test_robot_inside_the_margin_band_first_leaves_it():
    values, geometry = empty_grid()
    mark_segment(values, geometry, (-3.0, 0.3), (3.0, 0.3))   # a wall 0.3 m beside the robot
    settings = PlannerSettings(footprint_radius=0.124, margin=0.3, clearance_distance=0.0)
    planner = GridPlanner(settings)
    start_cell = 60 * geometry.width + 60
    assert planner.cell_costs(values, geometry)[0][start_cell] == math.inf   # blocked
    plan = planner.plan(values, geometry, [0.0, 0.0], [2.0, -1.0])
    assert plan.status == PLANNED and plan.reaches_goal
    assert plan.path[3][1] < plan.path[0][1] - 0.1            # away from the wall first
    # Within the footprint of an occupied cell (diagonally next to the robot's cell), too.
    values, geometry = empty_grid()
    values[61, 61] = 100
    plan = GridPlanner(SETTINGS).plan(values, geometry, [0.05, 0.05], [-2.0, -2.0])
    assert plan.status == PLANNED
    assert min_distance(plan.path[3:], occupied_centres(values, geometry)) > 0.3
    assert min_distance(plan.path, occupied_centres(values, geometry)) > settings.footprint_radius


def test_with_escape_beside_occupied_a_robot_beside_a_wall_plans_its_way_out_first():
    # Stopped 0.05 m from a wall (the safety filter let it that near): its cell touches a wall
    # cell along a side, yet the robot stands there; the path leaves the wall by the shortest
    # way, then goes to the goal, and never enters an occupied cell. Without the option there
    # is no path; on an occupied cell there is none either way.
    values, geometry = empty_grid()
    mark_segment(values, geometry, (-3.0, 0.15), (3.0, 0.15))  # the row of cells above y = 0.1
    assert GridPlanner(SETTINGS).plan(values, geometry, [0.05, 0.05], [3.0, -2.0]).status \
        == NO_PATH
    planner = GridPlanner(replace(SETTINGS, escape_beside_occupied=True))
    on_wall = planner.plan(values, geometry, [0.05, 0.15], [3.0, -2.0])
    assert on_wall.status == NO_PATH
    plan = planner.plan(values, geometry, [0.05, 0.05], [3.0, -2.0])
    assert plan.status == PLANNED and plan.reaches_goal
    assert plan.path[3][1] < plan.path[0][1] - 0.1            # away from the wall first
    rows, cols, _ = geometry.cell_of(plan.path)
    assert not np.any(values[rows, cols] >= SETTINGS.occupied_threshold)
    # Walled in on every side it has no way out, and says so.
    for a, b in (((-0.25, -0.05), (0.35, -0.05)), ((-0.05, -0.25), (-0.05, 0.35)),
                 ((0.15, -0.25), (0.15, 0.35))):
        mark_segment(values, geometry, a, b)
    boxed = planner.plan(values, geometry, [0.05, 0.05], [3.0, -2.0])
    assert boxed.status == NO_PATH


# Robot and goal at cell centres, so that neither side of a wall is favoured by rounding.
START, GOAL, WALL_X = np.array([0.05, 0.05]), np.array([4.05, 0.05]), 2.05


def route_side(plan):
    """+1 if the path passes the wall above the robot, -1 below."""
    crossing = plan.path[np.argmin(np.abs(plan.path[:, 0] - WALL_X))]
    return 1 if crossing[1] > START[1] else -1


def wall_with_ends(upper, lower):
    """A wall across x = 2.05 reaching ``upper`` above and ``lower`` below the route [m]."""
    values, geometry = empty_grid()
    mark_segment(values, geometry, (WALL_X, START[1] - lower), (WALL_X, START[1] + upper))
    return values, geometry


def test_hysteresis_keeps_the_route_until_the_other_side_is_much_shorter():
    planner = GridPlanner(SETTINGS)
    first = planner.plan(*wall_with_ends(2.2, 1.6), START, GOAL)
    assert route_side(first) == -1                             # the shorter way, below
    # The way above becomes about 10 % shorter than the route below: the route is kept ...
    kept = planner.plan(*wall_with_ends(1.2, 1.6), START, GOAL)
    assert route_side(kept) == -1
    # ... which a planner without hysteresis would not do,
    fresh = GridPlanner(PlannerSettings(hysteresis=0.0)).plan(*wall_with_ends(1.2, 1.6),
                                                              START, GOAL)
    assert route_side(fresh) == 1
    # and a much shorter way wins.
    switched = planner.plan(*wall_with_ends(0.0, 1.6), START, GOAL)
    assert route_side(switched) == 1


def test_route_is_dropped_as_soon_as_it_is_blocked():
    planner = GridPlanner(SETTINGS)
    assert route_side(planner.plan(*wall_with_ends(2.2, 1.6), START, GOAL)) == -1
    values, geometry = wall_with_ends(2.2, 5.9)                # the way below closes
    assert route_side(planner.plan(values, geometry, START, GOAL)) == 1


@pytest.mark.parametrize('hysteresis', [0.0, SETTINGS.hysteresis])
def test_alternating_near_ties_flip_the_route_only_without_hysteresis(hysteresis):
    planner = GridPlanner(PlannerSettings(hysteresis=hysteresis))
    sides, position = [], START
    for step in range(8):
        # The two sides take turns at being 0.2 m shorter.
        upper, lower = (1.4, 1.6) if step % 2 else (1.6, 1.4)
        plan = planner.plan(*wall_with_ends(upper, lower), position, GOAL)
        sides.append(route_side(plan))
        position = plan.path[1]                                # the robot moves along it
    assert len(set(sides)) == (2 if hysteresis == 0.0 else 1), sides


def wall_with_door(free_cells):
    """A wall across x = 2.05 from 2.5 m below to 2.5 m above the route, with a door of
    ``free_cells`` free cells centred on it."""
    values, geometry = empty_grid()
    rows, cols, _ = geometry.cell_of(np.array([[WALL_X, START[1]]]))
    door = int(rows[0]) - free_cells // 2 + np.arange(free_cells)
    wall = np.setdiff1d(int(rows[0]) + np.arange(-25, 26), door)
    values[wall, int(cols[0])] = 100
    return values, geometry


def crossing_offset(plan):
    """|y - route y| where the path crosses the wall [m]."""
    return abs(plan.path[np.argmin(np.abs(plan.path[:, 0] - WALL_X)), 1] - START[1])


@pytest.mark.parametrize('tolerance', [0.0, 0.1])
def test_a_door_narrowed_by_one_cell_keeps_the_route_through_it_only_with_route_tolerance(
        tolerance):
    # Five free cells: the middle one has 0.25 m clearance, above footprint + margin (0.224 m).
    # One cell less (a jamb's corner cell hit from this viewpoint, missed from the last):
    # 0.15 m, and the door closes for a planner without tolerance, which turns the robot round
    # the wall; the door reopens at the next viewpoint, and so on.
    planner = GridPlanner(replace(SETTINGS, route_tolerance=tolerance))
    assert crossing_offset(planner.plan(*wall_with_door(5), START, GOAL)) < 0.3
    narrowed = planner.plan(*wall_with_door(4), START, GOAL)
    assert narrowed.status == PLANNED
    if tolerance:
        assert crossing_offset(narrowed) < 0.3
    else:
        assert crossing_offset(narrowed) > 2.5


def test_route_tolerance_opens_no_new_route_and_keeps_none_through_a_door_too_narrow():
    planner = GridPlanner(replace(SETTINGS, route_tolerance=0.1))
    assert crossing_offset(planner.plan(*wall_with_door(4), START, GOAL)) > 2.5
    planner.reset()
    assert crossing_offset(planner.plan(*wall_with_door(5), START, GOAL)) < 0.3
    # Two free cells: 0.05 m clearance, below the footprint.
    assert crossing_offset(planner.plan(*wall_with_door(2), START, GOAL)) > 2.5
    with pytest.raises(ValueError, match='route_tolerance'):
        PlannerSettings(margin=0.1, route_tolerance=0.15)


@pytest.mark.parametrize('own_cell_free', [False, True])
def test_a_robot_on_a_remembered_cell_has_a_path_only_when_its_own_cell_counts_as_free(
        own_cell_free):
    # A round outline's cell stored under the robot, and one beside it: the robot stands there,
    # so the map is wrong about its own cell.
    values, geometry = empty_grid()
    rows, cols, _ = geometry.cell_of(np.array([START]))
    values[int(rows[0]), int(cols[0])] = 99
    values[int(rows[0]) - 1, int(cols[0]) - 1] = 99
    planner = GridPlanner(replace(SETTINGS, own_cell_free=own_cell_free,
                                  escape_beside_occupied=True))
    plan = planner.plan(values, geometry, START, GOAL)
    if own_cell_free:
        assert plan.status == PLANNED and plan.reaches_goal
    else:
        assert plan.status == NO_PATH and 'occupied' in plan.reason


def test_moving_tracks_are_cleared_from_the_map_and_static_ones_kept():
    values, geometry = empty_grid()
    mark_segment(values, geometry, (1.0, -0.3), (1.0, 0.3))     # a mover's visible side
    mark_segment(values, geometry, (-2.0, -0.3), (-2.0, 0.3))   # a static obstacle
    tracks = np.array([[1.1, 0.0, 0.3, 0.1, math.pi / 2, 0.0, 0.4, 0.0, 0.0],
                       [-1.9, 0.0, 0.3, 0.1, math.pi / 2, 0.05, 0.0, 0.0, 0.0]])
    cleared = clear_moving_obstacles(values, geometry, tracks, 0.1)
    centres = occupied_centres(cleared, geometry)
    static = occupied_centres(values, geometry)[:, 0] < 0.0
    assert len(centres) == np.sum(static) > 0 and np.all(centres[:, 0] < 0.0)   # all of it
    assert values.max() == 100                                 # the input is not modified
    np.testing.assert_array_equal(clear_moving_obstacles(values, geometry, np.empty((0, 9)), 0.1),
                                  values)
    with pytest.raises(ValueError):
        clear_moving_obstacles(values, geometry, tracks[:, :5], 0.1)


def test_a_movers_zone_is_its_ellipse_grown_by_inflation_and_headway_times_speed():
    _, geometry = empty_grid()
    inflation = SETTINGS.inflation_radius
    # A round mover at 0.5 m/s, a slow one (0.05 m/s: 0.05 m of headway, less than a cell) and
    # an elongated static track.
    tracks = np.array([[1.0, 1.0, 0.2, 0.2, 0.0, 0.5, 0.0, 0.0, 0.0],
                       [-2.0, 2.0, 0.2, 0.2, 0.0, 0.0, 0.05, 0.0, 0.0],
                       [-2.0, -2.0, 1.0, 0.1, 0.3, 0.0, 0.0, 0.0, 0.0]])
    zones = moving_obstacle_zones(geometry, tracks, 1.0, inflation)
    centres = geometry.centres(np.flatnonzero(zones.ravel()))
    distance = np.hypot(*(centres - [1.0, 1.0]).T)
    assert np.all(distance <= 0.2 + inflation + 0.5)           # only the mover's zone
    outside = geometry.centres(np.flatnonzero(~zones.ravel()))
    assert np.all(np.hypot(*(outside - [1.0, 1.0]).T) > 0.2 + inflation + 0.5 - 1e-9)
    assert not moving_obstacle_zones(geometry, tracks[1:], 1.0, inflation).any()
    assert not moving_obstacle_zones(geometry, np.empty((0, 9)), 1.0, inflation).any()
    for headway, bad_tracks in ((0.0, tracks), (math.nan, tracks), (1.0, tracks[:, :5])):
        with pytest.raises(ValueError):
            moving_obstacle_zones(geometry, bad_tracks, headway, inflation)


def test_a_route_keeps_out_of_a_movers_zone_where_there_is_room_and_leaves_one_it_starts_in():
    # A 2 m wide corridor along x with a mover in its lower half walking toward the robot.
    values, geometry = empty_grid()
    mark_segment(values, geometry, (-1.0, 1.0), (4.0, 1.0))
    mark_segment(values, geometry, (-1.0, -1.0), (4.0, -1.0))
    mover = np.array([[2.0, -0.45, 0.2, 0.2, 0.0, -0.3, 0.0, 0.0, 0.0]])
    goal = [3.5, -0.45]
    zones = moving_obstacle_zones(geometry, mover, 1.0, SETTINGS.inflation_radius)
    plain = GridPlanner(SETTINGS).plan(values, geometry, [0.0, -0.45], goal)
    zoned = GridPlanner(SETTINGS).plan(values, geometry, [0.0, -0.45], goal, zones)
    assert plain.found and zoned.found and zoned.reaches_goal

    def gap(path):
        return float(np.min(np.hypot(*(path - mover[0, :2]).T)))
    # Without zones the route runs through the mover's lane; with them it passes on the free
    # side, at least the zone's width from the mover, until it turns back to the goal.
    assert gap(plain.path) < 0.5
    before_goal = zoned.path[zoned.path[:, 0] < 2.0]
    assert gap(before_goal) > 0.2 + SETTINGS.inflation_radius + 0.3 - RESOLUTION
    # A robot standing inside a zone has a path (the zone is costly, not blocked).
    inside = GridPlanner(SETTINGS).plan(values, geometry, [1.6, -0.45], [0.0, -0.45], zones)
    assert inside.found
    with pytest.raises(ValueError):
        GridPlanner(SETTINGS).plan(values, geometry, [0.0, -0.45], goal, zones[1:])


def test_follower_equals_go_to_goal_on_a_straight_path_and_turns_along_a_bend():
    go_to_goal = GoToGoal(0.65, 0.1, 0.5)
    point, goal = np.array([0.0, 0.0]), np.array([3.0, 0.0])
    straight = follow_path(np.array([point, goal]), point, goal, 0.5, go_to_goal)
    np.testing.assert_allclose(straight.u, go_to_goal.command(point, goal).u, atol=1e-12)
    near = follow_path(np.array([[2.7, 0.0], goal]), [2.75, 0.0], goal, 0.5, go_to_goal)
    assert np.hypot(*near.u) == pytest.approx(0.65 * 0.25 / 0.5)   # same slow-down
    bend = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0], [3.0, 2.0]])
    turning = follow_path(bend, [0.9, 0.0], [3.0, 2.0], 0.5, go_to_goal)
    assert turning.u[1] > 0.0 and np.hypot(*turning.u) == pytest.approx(0.65)
    arrived = follow_path(bend, [3.0, 2.05], [3.0, 2.0], 0.5, go_to_goal)
    assert arrived.reached and not np.any(arrived.u)


def test_projection_and_input_checks():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    assert project_on_path(path, np.array([1.2, 0.5])) == pytest.approx(1.5)
    with pytest.raises(ValueError):
        follow_path(np.empty((0, 2)), [0.0, 0.0], [1.0, 0.0], 0.5, GoToGoal(0.2))
    with pytest.raises(ValueError):
        follow_path(path, [0.0, 0.0], [1.0, 0.0], 0.0, GoToGoal(0.2))
    values, geometry = empty_grid()
    with pytest.raises(ValueError):
        GridPlanner().plan(values, geometry, [math.nan, 0.0], [1.0, 0.0])
    with pytest.raises(ValueError):
        GridPlanner().plan(values[:10], geometry, [0.0, 0.0], [1.0, 0.0])
    with pytest.raises(ValueError):
        PlannerSettings(occupied_threshold=0)
    with pytest.raises(ValueError):
        geometry_of(0.0, 0.0, 0.0, 10, 10)
    assert GridPlanner().plan(values, geometry, [50.0, 0.0], [1.0, 0.0]).status == NO_PATH


def test_mpc_reference_follows_a_polyline_and_equals_the_straight_one_on_a_segment():
    bend = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]])
    reference = path_reference_points(np.array([0.62, 0.05, 0.0]), bend, 12, 0.1)
    np.testing.assert_allclose(reference[0, :2], [0.6, 0.0], atol=1e-12)
    steps = np.hypot(*np.diff(reference[:, :2], axis=0).T)
    # 0.1 m apart along the path (the step over the corner is a chord of it).
    np.testing.assert_allclose(steps[steps > 0.09], 0.1, atol=1e-12)
    assert np.all(steps > 0.07)
    np.testing.assert_allclose(reference[:4, 2], 0.0)
    np.testing.assert_allclose(reference[-1], [1.0, 0.7, math.pi / 2], atol=1e-12)
    rng = np.random.default_rng(3)
    for _ in range(200):
        pose, goal, start = rng.uniform(-5, 5, 3), rng.uniform(-5, 5, 2), rng.uniform(-5, 5, 2)
        np.testing.assert_array_equal(path_reference_points(pose, np.array([start, goal]), 26,
                                                            0.1),
                                      reference_points(pose, goal, start, 26, 0.1))


def test_mpc_follows_a_planned_path_that_turns_where_the_straight_reference_does_not():
    mpc = MPCDCBF(MPCSettings(max_linear_speed=0.22, max_angular_speed=2.84, max_obstacles=0))
    pose, goal = np.array([0.0, 0.0, 0.0]), np.array([2.0, 0.0])
    (_, w_straight), _ = mpc.solve(pose, goal, np.empty((0, 9)))
    mpc.reset()
    around = np.array([[0.0, 0.0], [0.3, 0.0], [0.3, 1.0], [2.0, 1.0], [2.0, 0.0]])
    (_, w_around), status = mpc.solve(pose, goal, np.empty((0, 9)), path=around)
    assert abs(w_straight) < 1e-3 and w_around > 0.5 and status.status == 'solved'
    with pytest.raises(ValueError):
        mpc.solve(pose, goal, np.empty((0, 9)), path=np.empty((0, 2)))


def test_mpc_reference_headings_are_unwrapped_along_a_u_turn():
    u_turn = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.5], [0.0, 0.5]])
    reference = path_reference_points(np.array([0.0, 0.0, 3.0]), u_turn, 30, 0.1)
    assert np.all(np.abs(np.diff(reference[:, 2])) <= math.pi / 2 + 1e-12)
    assert reference[-1, 2] - reference[0, 2] == pytest.approx(math.pi)


def test_stall_is_reported_when_the_nominal_asks_and_the_point_stays():
    detector = StallDetector(window=3.0, progress_ratio=0.1, min_nominal_speed=0.02)
    statuses = [detector.update(100.0 + 0.1 * k, [1.0, 2.0 + 1e-4 * k], 0.2)
                for k in range(40)]
    first = next(k for k, status in enumerate(statuses) if status.stalled)
    assert first == 30                                         # once the window is covered
    assert statuses[-1].asked == pytest.approx(0.6)
    assert statuses[-1].travelled == pytest.approx(3e-3)


@pytest.mark.parametrize('case', ['moving', 'nothing asked', 'turning in place'])
def test_no_stall_when_moving_turning_or_not_asked_to_move(case):
    detector = StallDetector(window=3.0, progress_ratio=0.1, min_nominal_speed=0.02)
    for k in range(60):
        t = 0.1 * k
        if case == 'moving':
            point, speed = [0.05 * t, 0.0], 0.2
        elif case == 'nothing asked':
            point, speed = [0.0, 0.0], 0.0
        else:  # the leading point circles the centre at L = 0.1 m, w = 2 rad/s
            point, speed = [0.1 * math.cos(2 * t), 0.1 * math.sin(2 * t)], 0.2
        assert not detector.update(t, point, speed).stalled, (case, t)


def test_stall_history_restarts_after_a_gap_or_a_clock_jump():
    detector = StallDetector(window=1.0)
    for k in range(15):
        status = detector.update(0.1 * k, [0.0, 0.0], 0.2)
    assert status.stalled
    assert not detector.update(5.0, [0.0, 0.0], 0.2).stalled   # gap longer than the window
    assert detector.update(5.0 + 1.0, [0.0, 0.0], 0.2).span == pytest.approx(1.0)
    assert detector.update(0.0, [0.0, 0.0], 0.2).span == 0.0   # clock jumped back
    with pytest.raises(ValueError):
        detector.update(1.0, [0.0, 0.0], -0.1)
    with pytest.raises(ValueError):
        StallDetector(window=0.0)

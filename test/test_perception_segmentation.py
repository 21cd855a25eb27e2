"""Background segmentation: a mover beside a static obstacle is clustered and tracked alone."""

import math

import numpy as np
import pytest

from dlgp_cbf_ros.perception.grid import robot_centred_geometry
from dlgp_cbf_ros.perception.memory import FreeSpace, MemoryParams, ObstacleMemory
from dlgp_cbf_ros.perception.pipeline import PerceptionParams, PerceptionPipeline
from dlgp_cbf_ros.perception.segmentation import background_cells
from perception_scenes import beam_angles, BEAMS, Circle, RANGE_MAX, RANGE_MIN, render, Wall

PERIOD = 0.1
WALL = Wall((-2.0, 1.5), (2.0, 1.5))       # 4 m: too long to track, as a corridor wall
MOVER_RADIUS = 0.25
WALL_SEEN_ALONE = 2.0                     # [s] before the mover comes into view


def flat(geometry, rows_cols):
    return np.array([row * geometry.width + col for row, col in rows_cols], dtype=np.int64)


def test_background_grows_through_touching_occupied_cells_and_stops_at_a_gap():
    geometry = robot_centred_geometry((0.0, 0.0), 0.1, 2.0)
    # Row 3: cols 2..5 touch (5 and 6 diagonally, via row 4); col 9 is one free cell away.
    cells = flat(geometry, [(3, 2), (3, 3), (3, 4), (3, 5), (4, 6), (3, 8), (3, 9)])
    established = np.zeros(len(cells), dtype=bool)
    established[0] = True
    assert list(background_cells(geometry, cells, established)) == [True] * 5 + [False] * 2
    assert not np.any(background_cells(geometry, cells, np.zeros(len(cells), dtype=bool)))


def test_background_does_not_spread_through_newcomer_cells_unless_they_are_established():
    geometry = robot_centred_geometry((0.0, 0.0), 0.1, 2.0)
    # A wall along row 3 (cols 2..5, the first established) and a mover touching its end
    # (cols 6..7): the mover's cells are newcomers, and so is col 4 of the wall, established.
    cells = flat(geometry, [(3, 2), (3, 3), (3, 4), (3, 5), (3, 6), (3, 7)])
    established = np.array([True, False, True, False, False, False])
    newcomers = np.array([False, False, True, False, True, True])
    assert list(background_cells(geometry, cells, established, newcomers)) == [True] * 4 + [
        False] * 2
    assert np.all(background_cells(geometry, cells, established))
    with pytest.raises(ValueError, match='newcomer'):
        background_cells(geometry, cells, established, newcomers[:3])


def test_newcomers_are_cells_occupied_where_the_last_scan_saw_free_space_while_they_stay():
    wall = Wall((-2.0, 1.5), (2.0, 1.5))
    geometry = robot_centred_geometry((0.0, 0.0), 0.1, 8.0)
    memory = ObstacleMemory(MemoryParams(newcomer_cells=True))
    free_space = FreeSpace(render([wall], (0.0, 0.0, 0.0), 0.0, np.random.default_rng(0)),
                           beam_angles(), (0.0, 0.0, 0.0), RANGE_MIN, RANGE_MAX)

    def cells_at(points):
        rows, cols, _ = geometry.cell_of(np.array(points))
        return np.unique(rows * geometry.width + cols)

    wall_cells = cells_at([[x, 1.55] for x in (-0.5, 0.0, 0.5)])
    floor_cells = cells_at([[x, 1.0] for x in (-0.3, 0.3)])
    cells = np.concatenate([floor_cells, wall_cells])
    order = np.argsort(cells)
    assert not np.any(memory.newcomers(geometry, cells[order]))     # no evidence yet
    memory.update(geometry, wall_cells, wall_cells, free_space, (0.0, 0.0, 0.0), 0.0)
    # The floor in front of the wall was crossed by the beams; the wall's cells stopped them.
    newcomer = memory.newcomers(geometry, cells[order])
    assert list(newcomer[np.argsort(order)]) == [True] * len(floor_cells) + [False] * len(
        wall_cells)
    # A scan that proves nothing (all NaN): a newcomer still occupied stays one, a cell that
    # was not one does not become one.
    nothing = FreeSpace(np.full(BEAMS, np.nan), beam_angles(), (0.0, 0.0, 0.0), RANGE_MIN,
                        RANGE_MAX)
    memory.update(geometry, cells[order], cells[order], nothing, (0.0, 0.0, 0.0), 0.1)
    assert list(memory.newcomers(geometry, cells[order])) == list(newcomer)
    memory.update(geometry, cells[order], cells[order], nothing, (0.0, 0.0, 0.0), 0.2)
    assert list(memory.newcomers(geometry, wall_cells)) == [False] * len(wall_cells)
    assert not np.any(ObstacleMemory().newcomers(geometry, cells[order]))   # off by default


def test_a_cell_is_background_after_the_age_unless_a_mover_covers_it_before():
    # The memory's own update bookkeeping, with no scan geometry involved: each update says
    # which cells are seen, and which of them are static.
    geometry = robot_centred_geometry((0.0, 0.0), 0.1, 4.0)
    memory = ObstacleMemory(MemoryParams(background_age=1.0))
    cells = flat(geometry, [(10, 10), (10, 11), (10, 12)])

    def nothing():
        """A scan whose beams all read NaN: they prove nothing free."""
        return FreeSpace(np.full(BEAMS, np.nan), beam_angles(), (0.0, 0.0, 0.0), RANGE_MIN,
                         RANGE_MAX)

    for k in range(16):
        t = k * PERIOD
        # From 0.5 s a mover covers the third cell, not background yet: it never becomes
        # background. From 1.2 s one covers the second, background since 1.0 s: it stays.
        static = cells if k < 5 else cells[:2] if k < 12 else cells[:1]
        if k >= 9:
            assert list(memory.established(geometry, cells, t)) == [k >= 10, k >= 10, False]
        memory.update(geometry, static, cells, nothing(), (0.0, 0.0, 0.0), t)
    assert not np.any(ObstacleMemory(MemoryParams(background_age=0.0)).established(
        geometry, cells, 5.0))
    with pytest.raises(ValueError, match='background_age'):
        ObstacleMemory(MemoryParams(background_age=-1.0))


def mover_beside_wall(background_age, gap, speed, seed=0, counted=None, tolerance=0.1,
                      newcomer_cells=False):
    """Share of scans with a track on the mover at its velocity, while it is beside the wall.

    A robot standing at the origin sees the wall alone for 2 s, then a circle appears 0.5 m
    inside the wall's end and passes along it at ``gap`` [m] (surface to surface; a function
    of the time in view [s] or a number) and ``speed`` [m/s]. Counted after its first second in
    view, while its centre is at least 0.5 m inside the wall's ends (and ``counted(time in
    view)`` is true). A track is on the mover if its centre is within 0.1 m and its velocity
    within ``tolerance`` [m/s] of the truth. ``newcomer_cells``: the memory option.
    """
    gap_at = gap if callable(gap) else (lambda _: gap)

    def position(in_view_for):
        return (WALL.p0[0] + 0.5 + speed * in_view_for,
                WALL.p0[1] - gap_at(in_view_for) - MOVER_RADIUS)
    rng = np.random.default_rng(seed)
    pipeline = PerceptionPipeline(PerceptionParams(
        memory=MemoryParams(background_age=background_age, newcomer_cells=newcomer_cells)))
    correct = []
    for k in range(60):
        t = k * PERIOD
        in_view = t >= WALL_SEEN_ALONE
        in_view_for = t - WALL_SEEN_ALONE
        mover = Circle(position(in_view_for), MOVER_RADIUS)
        ranges = render([WALL] + ([mover] if in_view else []), (0.0, 0.0, 0.0), t, rng)
        result = pipeline.process(ranges, beam_angles(), np.zeros(3), t, RANGE_MIN, RANGE_MAX)
        centre = mover.centre(t)
        velocity = (np.subtract(position(in_view_for + 0.01), position(in_view_for - 0.01))
                    / 0.02)
        if (in_view_for >= 1.0 and WALL.p0[0] + 0.5 <= centre[0] <= WALL.p1[0] - 0.5
                and (counted is None or counted(in_view_for))):
            correct.append(any(
                math.hypot(track.x - centre[0], track.y - centre[1]) < 0.1
                and math.hypot(track.vx - velocity[0], track.vy - velocity[1]) < tolerance
                for track in result.tracks))
    return float(np.mean(correct))


@pytest.mark.parametrize('gap, speed', [(0.3, 0.5), (0.15, 0.5), (0.3, 0.1), (0.3, 1.0)])
def test_a_mover_passing_a_wall_within_the_cluster_radius_is_tracked_at_its_speed(gap, speed):
    # Without segmentation DBSCAN (eps 0.5 m) joins the mover to the wall: to all of it, a
    # cluster too large to track, or to the pieces its shadow cuts the wall into, tracked with
    # centres between the two.
    assert mover_beside_wall(0.0, gap, speed) <= 0.3
    assert mover_beside_wall(1.0, gap, speed) >= 0.9


def test_a_mover_that_brushes_the_wall_is_its_own_obstacle_again_once_it_has_left_it():
    # The gap closes to 0 (one cluster with the wall, reported moving) 1.5 s into view and
    # opens again to 0.3 m by 2.1 s. The wall must stay background through the touch; were its
    # clock restarted, wall and mover would stay one moving cluster from then on. The lateral
    # velocity turns from -0.5 to +0.5 m/s and back to 0 within 0.6 s: the filter's estimate
    # still rings by up to 0.2 m/s a second later, hence the tolerance.
    def gap(in_view_for):
        return min(0.3, 0.5 * abs(in_view_for - 1.5))
    after = mover_beside_wall(1.0, gap, 0.5, counted=lambda in_view_for: in_view_for >= 2.6,
                              tolerance=0.25)
    assert after >= 0.9


@pytest.mark.parametrize('gap, speed', [(0.02, 0.5), (0.05, 0.5), (0.05, 1.0)])
def test_a_mover_within_a_cell_of_a_wall_is_tracked_at_its_speed_with_newcomer_cells(gap, speed):
    # Its cells touch the wall's: background spreads into them through the occupied cells, so
    # it is often clustered with the wall. It covers floor the beams crossed just before.
    assert mover_beside_wall(1.0, gap, speed) <= 0.9
    assert mover_beside_wall(1.0, gap, speed, newcomer_cells=True) >= 0.95

"""Obstacle memory: blind zone, free-space clearing, decay bounds, coasting tracks."""

from dataclasses import dataclass, replace
import math

import numpy as np
import pytest

from dlgp_cbf_ros.perception.grid import robot_centred_geometry
from dlgp_cbf_ros.perception.memory import (ellipse_cells, FreeSpace, MemoryParams,
                                            ObstacleMemory, outline_cells)
from dlgp_cbf_ros.perception.pipeline import PerceptionParams, PerceptionPipeline
from perception_scenes import beam_angles, BEAMS, Circle, RANGE_MAX, render, Wall

PERIOD = 0.1
VLP16_RANGE_MIN = 0.9


def blinded(ranges, fill):
    """Ranges as a LiDAR with the VLP-16's 0.9 m minimum range reports them.

    ``fill`` replaces the returns nearer than that: +inf as a real driver (no return), -inf as
    the simulator (REP-117 'too close').
    """
    ranges = ranges.copy()
    ranges[ranges < VLP16_RANGE_MIN] = fill
    return ranges


def run(scenes, params=None, fill=math.inf, seed=0):
    """Process ``scenes``: (t, pose, shapes) tuples; yield (t, pose, result) per scan."""
    rng = np.random.default_rng(seed)
    pipeline = PerceptionPipeline(params)
    for t, pose, shapes in scenes:
        ranges = blinded(render(shapes, pose, t, rng), fill)
        yield t, pose, pipeline.process(ranges, beam_angles(), pose, t, VLP16_RANGE_MIN,
                                        RANGE_MAX)


def cells_near(cells, centre, radius):
    return cells[np.hypot(*(cells - np.asarray(centre)).T) <= radius]


def approach(shapes, distance=2.0, speed=0.5, duration=6.0):
    """The robot drives along +x from the origin for ``duration`` s; scenes of ``shapes``."""
    return [(k * PERIOD, (min(speed * k * PERIOD, distance), 0.0, 0.0), shapes)
            for k in range(int(round(duration / PERIOD)))]


POST = Circle((2.3, 0.45), 0.15)


@pytest.mark.parametrize('fill', [math.inf, -math.inf])
def test_post_in_the_blind_zone_persists_in_the_memory_and_not_without_it(fill):
    # The robot stops 0.45 m beside a post (surface 0.3 m away): inside the 0.9 m blind zone the
    # scan has nothing of it; the memory keeps its cells at 100 % (>= 50: occupied) and hands
    # them to the barrier (cell centres) with zero velocity.
    scenes = approach([POST], distance=2.3, duration=7.0)
    memoryless = list(run(scenes, PerceptionParams(memory=None), fill))
    remembering = list(run(scenes, fill=fill))
    _, _, last = memoryless[-1]
    assert len(cells_near(last.cell_centres, POST.start, 0.3)) == 0
    _, _, last = remembering[-1]
    assert len(cells_near(last.cell_centres, POST.start, 0.3)) == 0    # not in the scan
    memory = last.memory
    near = np.hypot(*(memory.cell_centres - POST.start).T) <= 0.3
    assert near.sum() >= 4
    assert np.all(memory.cell_values[near] >= 50) and np.all(memory.cell_values[near] < 100)
    assert not np.any(memory.cell_velocities[near])
    assert last.status.blind_cells >= near.sum()
    # Every remembered post cell is a cell the post's outline passes through (0.5 cell margin).
    distance = np.abs(np.hypot(*(memory.cell_centres[near] - POST.start).T) - POST.radius)
    assert np.all(distance <= 0.1 / math.sqrt(2.0) + 0.02)
    rows, cols = np.divmod(np.flatnonzero(memory.grid), memory.grid.shape[1])
    assert len(rows) == len(memory.cell_values)


def test_remembered_cells_that_become_visible_and_free_are_cleared_at_once():
    # Seen for 1 s, then the post is gone while in plain view: the next scan's beams pass
    # through its cells, which leave the memory (no ghost).
    scenes = [(k * PERIOD, (0.0, 0.0, 0.0), [POST] if k < 10 else []) for k in range(12)]
    results = [result for _, _, result in run(scenes)]
    assert len(cells_near(results[9].memory.cell_centres, POST.start, 0.3)) >= 4
    assert len(cells_near(results[10].memory.cell_centres, POST.start, 0.3)) == 0
    assert not results[10].memory.tracks        # its track is refuted too


def test_hidden_cells_persist_and_beams_through_blind_cells_prove_nothing():
    # A wall drops in front of the post: the post's cells are occluded, so they stay; and a
    # post in the blind zone blocks the beams behind it (with +inf a real driver gives the same
    # reading whether or not it is there), so what it hides stays remembered too.
    wall = Wall((1.5, -1.0), (1.5, 1.5))
    scenes = [(k * PERIOD, (0.0, 0.0, 0.0), [POST] if k < 10 else [wall]) for k in range(20)]
    _, _, last = list(run(scenes))[-1]
    assert len(cells_near(last.memory.cell_centres, POST.start, 0.3)) >= 4
    near_post = Circle((0.6, 0.0), 0.1)
    far_post = Circle((2.0, 0.25), 0.15)
    scenes = [(k * PERIOD, (-1.0 + 0.1 * min(k, 12), 0.0, 0.0), [near_post, far_post])
              for k in range(20)]
    _, _, last = list(run(scenes))[-1]
    # The robot stands 0.4 m from the near post; the far post is wholly in its shadow.
    assert len(cells_near(last.cell_centres, far_post.start, 0.25)) == 0
    assert len(cells_near(last.memory.cell_centres, near_post.start, 0.2)) >= 2
    assert len(cells_near(last.memory.cell_centres, far_post.start, 0.25)) >= 2


def one_cell_memory(params, range_min=VLP16_RANGE_MIN):
    """A memory that saw one cell at (0.55, 0.05), 0.55 m from a sensor at the origin."""
    memory = ObstacleMemory(params)
    geometry = robot_centred_geometry((0.0, 0.0), 0.1, 4.0)
    cell = geometry.cell_of(np.array([[0.55, 0.05]]))
    flat = cell[0] * geometry.width + cell[1]
    no_evidence = np.full(BEAMS, np.nan)
    return memory, geometry, flat, no_evidence, range_min


def test_blind_cell_is_forgotten_after_its_time_bound_with_trust_decaying():
    params = MemoryParams(static_timeout=1.0, blind_timeout=3.0, max_travel=100.0)
    memory, geometry, flat, no_evidence, range_min = one_cell_memory(params)
    values = []
    for k in range(40):
        t = k * PERIOD
        free = FreeSpace(no_evidence, beam_angles(), (0.0, 0.0, 0.0), range_min, RANGE_MAX)
        kept = memory.update(geometry, flat if k == 0 else flat[:0], flat if k == 0 else flat[:0],
                             free, (0.0, 0.0, 0.0), t)
        values.append(int(kept.values[0]) if len(kept.cells) else 0)
    # Kept (>= 50) up to 3 s, decaying; forgotten after.
    assert all(v >= 50 for v in values[1:31]) and values[31:] == [0] * 9
    assert values[1] == 50 + math.floor(49 * (1.0 - 0.1 / 3.0)) and values[30] == 50
    assert all(a >= b for a, b in zip(values[1:31], values[2:31]))


def hidden_cell_kept(params, scans, too_close_on_cell=False):
    """Cells kept per scan of :func:`one_cell_memory`'s cell with a 0.1 m minimum range, seen
    once and then hidden: no beam reads anything, or the beam on its bearing reads too close."""
    memory, geometry, flat, ranges, _ = one_cell_memory(params, range_min=0.1)
    if too_close_on_cell:
        cell_bearing = math.atan2(*geometry.centres(flat)[0][::-1])
        ranges[np.argmin(np.abs(beam_angles() - cell_bearing))] = -math.inf
    kept = []
    for k in range(scans):
        free = FreeSpace(ranges, beam_angles(), (0.0, 0.0, 0.0), 0.1, RANGE_MAX)
        update = memory.update(geometry, flat if k == 0 else flat[:0], flat[:0], free,
                               (0.0, 0.0, 0.0), k * PERIOD)
        kept.append(len(update.cells))
    return kept


def test_hidden_cell_outside_the_blind_zone_is_forgotten_after_the_static_timeout():
    # The same cell with a 0.1 m minimum range is outside the blind zone: the 1 s bound applies.
    params = MemoryParams(static_timeout=1.0, blind_timeout=3.0, max_travel=100.0)
    kept = hidden_cell_kept(params, 15)
    assert kept[1:11] == [1] * 10 and kept[11:] == [0] * 4


@pytest.mark.parametrize('range_min', [VLP16_RANGE_MIN, 0.1])
def test_remembered_cell_is_forgotten_after_the_travel_bound(range_min):
    # The robot turns in place: a turn counts as the arc it sweeps at the cell (0.55 m from the
    # sensor), at most range_min: 0.55 m per radian with the VLP-16's 0.9 m, 0.1 m per radian
    # with a 0.1 m minimum range; 1 m of travel is the bound.
    params = MemoryParams(static_timeout=100.0, blind_timeout=100.0, max_travel=1.0)
    memory, geometry, flat, no_evidence, _ = one_cell_memory(params, range_min)
    lever = min(float(np.hypot(*geometry.centres(flat)[0])), range_min)
    kept = []
    for k in range(200):
        yaw = math.remainder(0.1 * k, 2.0 * math.pi)
        free = FreeSpace(no_evidence, beam_angles(), (0.0, 0.0, yaw), range_min, RANGE_MAX)
        update = memory.update(geometry, flat if k == 0 else flat[:0], flat[:0], free,
                               (0.0, 0.0, yaw), k * PERIOD)
        kept.append(len(update.cells))
    turned = [0.1 * k * lever for k in range(200)]
    assert kept == [1 if travel <= 1.0 + 1e-9 else 0 for travel in turned]
    assert 0 in kept


def turn_beside_blind_cell(params, scan, scans=200):
    """Turn on the spot 0.1 rad per scan beside :func:`one_cell_memory`'s cell; cells kept.

    ``scan(bearing)`` gives the ranges, ``bearing`` (K,) being each beam's angle from the
    cell's bearing [rad].
    """
    memory, geometry, flat, _, range_min = one_cell_memory(params)
    cell_bearing = math.atan2(*geometry.centres(flat)[0][::-1])
    kept = []
    for k in range(scans):
        yaw = math.remainder(0.1 * k, 2.0 * math.pi)
        bearing = np.remainder(beam_angles() + yaw - cell_bearing + math.pi, 2.0 * math.pi)
        free = FreeSpace(scan(bearing - math.pi), beam_angles(), (0.0, 0.0, yaw), range_min,
                         RANGE_MAX)
        update = memory.update(geometry, flat if k == 0 else flat[:0], flat[:0], free,
                               (0.0, 0.0, yaw), k * PERIOD)
        kept.append(len(update.cells))
    return kept


def too_close_around_cell(bearing, gap=None):
    """-inf (REP-117 too close) within 0.3 rad of the cell's bearing, NaN elsewhere; NaN on
    the beam nearest ``gap`` [rad] too."""
    ranges = np.where(np.abs(bearing) < 0.3, -math.inf, math.nan)
    if gap is not None:
        ranges[np.argmin(np.abs(bearing - gap))] = math.nan
    return ranges


def test_turns_do_not_age_a_blind_cell_whose_beams_all_read_too_close():
    # 20 rad of turning on the spot at 0.55 m is 11 m of travel, beyond the 1 m bound; but every
    # beam through the cell reads too close, so the obstacle is seen on the cell's bearing.
    params = MemoryParams(static_timeout=100.0, blind_timeout=100.0, max_travel=1.0)
    assert turn_beside_blind_cell(params, too_close_around_cell) == [1] * 200
    # A beam through the cell that reads nothing (NaN) leaves the bearing unconfirmed (without
    # too-close shadows, next test), and so does the option off: the turns count as before and
    # the cell is forgotten.
    alone = MemoryParams(static_timeout=100.0, blind_timeout=100.0, max_travel=1.0,
                         too_close_shadows=False)
    for without, scan in ((alone, lambda bearing: too_close_around_cell(bearing, gap=0.0)),
                          (MemoryParams(static_timeout=100.0, blind_timeout=100.0,
                                        max_travel=1.0, too_close_bearings=False,
                                        too_close_shadows=False),
                           too_close_around_cell)):
        kept = turn_beside_blind_cell(without, scan)
        assert kept[:10] == [1] * 10 and kept[-100:] == [0] * 100


def test_turns_do_not_age_a_blind_cell_one_beam_of_which_reads_too_close():
    # One beam through the cell reads nothing (NaN), the others too close: the cell is on the
    # rim of what the blind zone hides. Too-close bearings alone forget it (above); with
    # too-close shadows (the default) its turns do not count.
    shadows = MemoryParams(static_timeout=100.0, blind_timeout=100.0, max_travel=1.0)
    rim = lambda bearing: too_close_around_cell(bearing, gap=0.0)   # noqa: E731
    assert turn_beside_blind_cell(shadows, rim) == [1] * 200
    # A cell no beam of which reads too close is not in a shadow: the turns count.
    nothing = lambda bearing: np.full(bearing.shape, math.nan)   # noqa: E731
    kept = turn_beside_blind_cell(shadows, nothing)
    assert kept[:10] == [1] * 10 and kept[-100:] == [0] * 100


@pytest.mark.parametrize('shadows', [False, True])
def test_hidden_cell_behind_a_too_close_beam_is_kept_as_a_blind_one(shadows):
    # With a 0.1 m minimum range the cell (0.55 m) is outside the blind zone; a beam through it
    # reads too close: something nearer than 0.1 m hides it. In its shadow it is a blind cell,
    # kept to the 3 s blind bound; otherwise the 1 s static bound applies.
    params = MemoryParams(static_timeout=1.0, blind_timeout=3.0, max_travel=100.0,
                          too_close_shadows=shadows)
    kept = hidden_cell_kept(params, 40, too_close_on_cell=True)
    last = 30 if shadows else 10
    assert kept[1:last + 1] == [1] * last and kept[last + 1:] == [0] * (39 - last)


def test_the_path_still_ages_a_blind_cell_whose_beams_all_read_too_close():
    # Too-close beams tell the bearing, not the range: the path driven still counts.
    params = MemoryParams(static_timeout=100.0, blind_timeout=100.0, max_travel=1.0)
    memory, geometry, flat, _, range_min = one_cell_memory(params)
    too_close = np.full(BEAMS, -math.inf)
    kept = []
    for k in range(60):
        pose = (0.05 * (k % 2), 0.0, 0.0)     # back and forth: 0.05 m per scan
        free = FreeSpace(too_close, beam_angles(), pose, range_min, RANGE_MAX)
        update = memory.update(geometry, flat if k == 0 else flat[:0], flat[:0], free, pose,
                               k * PERIOD)
        kept.append(len(update.cells))
    assert kept == [1 if 0.05 * k <= 1.0 + 1e-9 else 0 for k in range(60)]


def test_a_robot_turning_on_the_spot_beside_a_blind_obstacle_keeps_it_longer_than_a_far_one():
    # 10 rad of turning and 1.3 m of driving (crowds_0_004): an obstacle 0.3 m from the sensor
    # has moved by at most 0.3 m x the heading error, so it is kept; one 5 m away is not.
    params = MemoryParams(static_timeout=1000.0, blind_timeout=1000.0, max_travel=10.0)
    memory = ObstacleMemory(params)
    geometry = robot_centred_geometry((0.0, 0.0), 0.1, 12.0)
    near, far = (geometry.cell_of(np.array([point])) for point in ([0.3, 0.05], [0.05, 5.0]))
    cells = np.array([near[0][0] * geometry.width + near[1][0],
                      far[0][0] * geometry.width + far[1][0]])
    no_evidence = np.full(BEAMS, np.nan)
    for k in range(101):
        # Back and forth by 0.1 rad and 0.013 m per scan: 10 rad and 1.3 m in 100 scans.
        pose = (0.013 * (k % 2), 0.0, 0.05 * (-1) ** k)
        free = FreeSpace(no_evidence, beam_angles(), pose, VLP16_RANGE_MIN, RANGE_MAX)
        kept = memory.update(geometry, cells if k == 0 else cells[:0], cells[:0], free, pose,
                             k * PERIOD)
    assert list(kept.cells) == [cells[0]]


def test_remembered_cells_stay_on_the_odom_lattice_while_the_grid_moves():
    params = MemoryParams(static_timeout=100.0, blind_timeout=100.0, max_travel=100.0)
    memory = ObstacleMemory(params)
    point = np.array([[1.23, -0.47]])
    no_evidence = np.full(BEAMS, np.nan)
    for k in range(30):
        robot = (0.137 * k, 0.051 * k, 0.0)
        geometry = robot_centred_geometry(robot[:2], 0.1, 6.0)
        rows, cols, _ = geometry.cell_of(point)
        flat = rows * geometry.width + cols
        free = FreeSpace(no_evidence, beam_angles(), robot, 0.1, RANGE_MAX)
        update = memory.update(geometry, flat if k == 0 else flat[:0], flat[:0], free, robot,
                               k * PERIOD)
        (centre,) = geometry.centres(update.cells) if k else geometry.centres(flat)
        assert centre == pytest.approx((1.25, -0.45))


MOVER = Circle((2.5, -1.2), 0.25, (0.0, 0.5))
SCREEN = Wall((1.5, -0.2), (1.5, 3.0))


def coast_behind_screen(params=None):
    """A circle crossing at 0.5 m/s goes behind a screen at t = 2 s; the robot stands still.

    Returns the id of its track, the time it was last measured [s] and the results after it.
    """
    scenes = [(k * PERIOD, (0.0, 0.0, 0.0), [MOVER] + ([SCREEN] if k >= 20 else []))
              for k in range(50)]
    results = list(run(scenes, params))
    (seen,) = results[19][2].tracks
    assert math.hypot(seen.vx - 0.0, seen.vy - 0.5) < 0.1
    last_seen = max(t for t, _, result in results if any(tr.id == seen.id for tr in result.tracks))
    return seen, last_seen, [(t, result) for t, _, result in results if t > last_seen]


def test_coasting_track_moves_with_its_prediction_and_contains_the_obstacle():
    # Its reported ellipse is the prediction grown by its uncertainty: it must still contain
    # the circle; its cells move with it, with its velocity and a value >= 50.
    seen, last_seen, after = coast_behind_screen()
    coasted = 0
    for t, result in after:
        mine = [track for track in result.memory.tracks if track.id == seen.id]
        if not mine:
            break
        (track,) = mine
        assert track.unseen_time == pytest.approx(t - last_seen)
        truth = MOVER.centre(t)
        assert math.hypot(track.x - truth[0], track.y - truth[1]) + MOVER.radius <= track.b
        assert math.hypot(track.vx - seen.vx, track.vy - seen.vy) < 0.15
        own = result.memory.cell_track_ids == seen.id
        cells = result.memory.cell_centres[own]
        assert len(cells) >= 8 and np.all(result.memory.cell_values[own] >= 50)
        assert np.hypot(*(cells.mean(axis=0) - (track.x, track.y))) < 0.1
        assert np.allclose(result.memory.cell_velocities[own], (track.vx, track.vy))
        coasted += 1
    assert coasted >= 15
    assert not any(track.id == seen.id for track in after[-1][1].memory.tracks)


def test_coasting_track_is_dropped_after_its_time_budget():
    seen, last_seen, after = coast_behind_screen(
        PerceptionParams(memory=MemoryParams(track_timeout=1.0, track_max_std=10.0)))
    alive = [t - last_seen for t, result in after
             if any(track.id == seen.id for track in result.memory.tracks)]
    assert alive == pytest.approx([PERIOD * k for k in range(1, 11)])


def test_coasting_track_is_dropped_when_its_covariance_exceeds_the_bound():
    loose = list(coast_behind_screen(
        PerceptionParams(memory=MemoryParams(track_timeout=10.0, track_max_std=0.5)))[2])
    tight = list(coast_behind_screen(
        PerceptionParams(memory=MemoryParams(track_timeout=10.0, track_max_std=0.2)))[2])

    def lifetime(after):
        return sum(1 for _, result in after if result.status.coasting_tracks)
    assert 0 < lifetime(tight) < lifetime(loose) < len(loose)


# A slow mover passing 0.55 m beside a stopped robot: its centre is in the 0.9 m blind zone for
# about 11 s (0.15 m/s), far longer than the 2 s track_timeout. A wall 3 m away on its far side
# returns the beams that pass where it is not.
BLIND_PASSER = Circle((2.5, 0.55), 0.2, (-0.15, 0.0))
FAR_WALL = Wall((-6.0, 3.0), (6.0, 3.0))


def pass_through_blind_zone(params=None, vanish_at=None):
    """Scenes of BLIND_PASSER (gone from ``vanish_at`` s on) and FAR_WALL; the robot stands."""
    scenes = [(k * PERIOD, (0.0, 0.0, 0.0),
               [FAR_WALL] + ([BLIND_PASSER] if vanish_at is None or k * PERIOD < vanish_at
                             else []))
              for k in range(300)]
    return [(t, result) for t, _, result in run(scenes, params)]


def hidden_reports(results, track_id):
    """(t, TrackEstimate) of ``track_id`` while it coasts as a mover."""
    return [(t, track) for t, result in results for track in result.memory.tracks
            if track.id == track_id and track.unseen_time > 0.0
            and math.hypot(track.vx, track.vy) > 0.0]


def passer_track_id(results):
    (moving,) = {track.id for _, result in results[:60] for track in result.tracks
                 if math.hypot(track.vx, track.vy) > 0.1}
    return moving


def test_mover_hidden_in_the_blind_zone_coasts_at_constant_velocity_until_it_is_seen_again():
    results = pass_through_blind_zone()
    track_id = passer_track_id(results)
    coasting = hidden_reports(results, track_id)
    longest = max(track.unseen_time for _, track in coasting)
    assert longest > 2.0 * MemoryParams().track_timeout       # beyond the ordinary budget
    first_size = coasting[0][1].a
    for t, track in coasting:
        truth = BLIND_PASSER.centre(t)
        assert math.hypot(track.x - truth[0], track.y - truth[1]) < 0.15
        assert track.a <= first_size + 0.05                  # the outline does not balloon
        own = [result for time, result in results if time == t][0].memory
        assert np.count_nonzero(own.cell_track_ids == track_id) >= 8
    # Out of the blind zone on the other side, the same track is measured again.
    assert any(track.id == track_id for t, result in results if t > coasting[-1][0]
               for track in result.tracks)


def test_without_the_blind_budget_a_hidden_mover_is_forgotten_after_track_timeout():
    results = pass_through_blind_zone(PerceptionParams(memory=MemoryParams(
        blind_track_timeout=0.0)))
    coasting = hidden_reports(results, passer_track_id(results))
    assert max(track.unseen_time for _, track in coasting) <= (
        MemoryParams().track_timeout + 1e-9)


def test_hidden_mover_is_dropped_once_the_beams_through_it_return_from_beyond():
    kept = pass_through_blind_zone()
    track_id = passer_track_id(kept)
    vanish_at = hidden_reports(kept, track_id)[0][0] + 3.0   # hidden for 3 s by then
    gone = pass_through_blind_zone(vanish_at=vanish_at)
    assert passer_track_id(gone) == track_id
    last = max(t for t, _ in hidden_reports(gone, track_id))
    assert vanish_at - PERIOD - 1e-9 <= last <= vanish_at + 1e-9


@pytest.mark.parametrize('needs_shadow', [False, True])
def test_a_hidden_mover_out_of_the_blind_zone_stays_hidden_only_in_a_too_close_shadow(
        needs_shadow):
    # Two movers marked hidden, both predicted 1.5 m away, out of the blind zone: behind a ring
    # of returns at 1.0 m ahead (nothing refutes that prediction), and behind too-close beams
    # to the left (something inside the minimum range may hide it). A third is still in the
    # blind zone. Only the first is released, and only with the option.
    from types import SimpleNamespace
    ranges = np.full(BEAMS, 1.0)
    left = np.abs(np.remainder(beam_angles() - math.pi / 2 + math.pi, 2 * math.pi) - math.pi)
    ranges[left < 0.3] = -math.inf
    free = FreeSpace(ranges, beam_angles(), (0.0, 0.0, 0.0), VLP16_RANGE_MIN, RANGE_MAX)
    movers = [SimpleNamespace(moving=True, hidden=True) for _ in range(3)]
    cores = np.array([[1.5, 0.0], [0.0, 1.5], [0.5, 0.0]])
    pipeline = PerceptionPipeline(PerceptionParams(memory=MemoryParams(
        hidden_needs_shadow=needs_shadow)))
    outline_blind, candidate = pipeline._blind_candidates(
        movers, cores, np.full(3, 0.1), np.full(3, 0.3), free)
    assert list(outline_blind) == [False, False, True]
    assert list(candidate) == [not needs_shadow, True, True]


def test_memory_off_reports_no_coasting_track_and_no_remembered_cell():
    scenes = [(k * PERIOD, (0.0, 0.0, 0.0), [MOVER] + ([SCREEN] if k >= 20 else []))
              for k in range(25)]
    for _, _, result in run(scenes, PerceptionParams(memory=None)):
        assert result.memory is None and result.status.coasting_tracks == 0


def test_outlines_rasterised_together_are_each_outline_rasterised_alone():
    # Several ellipses in one pass (round outlines of a scan) give each one's own cells, in
    # ellipse order, and drop the parts outside the grid.
    geometry = robot_centred_geometry((0.0, 0.0), 0.1, 4.0)
    rng = np.random.default_rng(3)
    centres = rng.uniform(-2.5, 2.5, (6, 2))
    a = rng.uniform(0.05, 0.8, 6)
    b, theta = a * rng.uniform(0.3, 1.0, 6), rng.uniform(-math.pi, math.pi, 6)
    cells, owner = outline_cells(geometry, centres, a, b, theta)
    for k in range(6):
        alone = ellipse_cells(geometry, centres[k], a[k], b[k], theta[k])
        assert np.array_equal(cells[owner == k], alone)
        assert np.all(alone < geometry.width * geometry.height)
    assert np.all(np.diff(owner) >= 0) and len(set(owner)) > 1


def test_ellipse_cells_cover_the_outline():
    geometry = robot_centred_geometry((0.0, 0.0), 0.1, 4.0)
    cells = ellipse_cells(geometry, (0.5, -0.3), 0.4, 0.2, 0.3)
    centres = geometry.centres(cells)
    local = centres - (0.5, -0.3)
    cos, sin = math.cos(0.3), math.sin(0.3)
    u, v = (local @ np.array([[cos, -sin], [sin, cos]])).T
    radius = np.hypot(u / 0.4, v / 0.2)
    assert len(cells) >= 16 and np.all(np.abs(radius - 1.0) < 0.5)


def test_bad_memory_bounds_and_bad_scans_raise_clear_errors():
    with pytest.raises(ValueError, match='static_timeout'):
        ObstacleMemory(MemoryParams(static_timeout=0.0))
    with pytest.raises(ValueError, match='track_max_std'):
        PerceptionPipeline(PerceptionParams(memory=MemoryParams(track_max_std=-1.0)))
    with pytest.raises(ValueError, match='footprint_radius'):
        PerceptionPipeline(PerceptionParams(memory=MemoryParams(footprint_radius=math.nan)))
    pipeline = PerceptionPipeline()
    with pytest.raises(ValueError, match='ranges'):
        pipeline.process(np.ones(5), beam_angles(), (0.0, 0.0, 0.0), 1.0, 0.9, RANGE_MAX)
    with pytest.raises(ValueError, match='finite'):
        pipeline.process(np.ones(BEAMS), beam_angles(), (math.nan, 0.0, 0.0), 1.0, 0.9,
                         RANGE_MAX)
    pipeline.process(np.full(BEAMS, np.nan), beam_angles(), (0.0, 0.0, 0.0), 1.0, 0.9, RANGE_MAX)
    with pytest.raises(ValueError, match='not after'):
        pipeline.process(np.ones(BEAMS), beam_angles(), (0.0, 0.0, 0.0), 1.0, 0.9, RANGE_MAX)


@pytest.mark.parametrize('no_return', [math.inf, -math.inf, math.nan],
                         ids=['dropped', 'too_close', 'nan'])
def test_blind_cell_of_a_stalled_robot_persists_until_a_return_from_beyond_refutes_it(no_return):
    # The robot stands still for 300 s beside a cell in its blind zone; the beams through the
    # cell read "no return" (a real driver, the simulator or a broken beam): the cell stays.
    # Then the obstacle has left and the same beams return from a wall 3 m away: it is cleared.
    memory, geometry, flat, _, range_min = one_cell_memory(MemoryParams())
    silent = np.full(BEAMS, no_return)
    for k in range(3000):
        free = FreeSpace(silent, beam_angles(), (0.0, 0.0, 0.0), range_min, RANGE_MAX)
        kept = memory.update(geometry, flat if k == 0 else flat[:0], flat if k == 0 else flat[:0],
                             free, (0.0, 0.0, 0.0), k * PERIOD)
        if k:
            assert list(kept.cells) == list(flat) and kept.blind == 1
    far_wall = np.full(BEAMS, 3.0)
    free = FreeSpace(far_wall, beam_angles(), (0.0, 0.0, 0.0), range_min, RANGE_MAX)
    kept = memory.update(geometry, flat[:0], flat[:0], free, (0.0, 0.0, 0.0), 300.0)
    assert len(kept.cells) == 0 and kept.cleared == 1


def test_blind_cell_is_kept_while_one_beam_through_it_has_no_return_beyond():
    # A partly occupied blind cell: most beams through it pass, the one that hits is dropped.
    memory, geometry, flat, _, range_min = one_cell_memory(MemoryParams())
    memory.update(geometry, flat, flat,
                  FreeSpace(np.full(BEAMS, 3.0), beam_angles(), (0.0, 0.0, 0.0), range_min,
                            RANGE_MAX), (0.0, 0.0, 0.0), 0.0)
    angles = beam_angles()
    ranges = np.full(BEAMS, 3.0)
    ranges[np.argmin(np.abs(angles - math.atan2(0.05, 0.55)))] = math.inf
    free = FreeSpace(ranges, angles, (0.0, 0.0, 0.0), range_min, RANGE_MAX)
    kept = memory.update(geometry, flat[:0], flat[:0], free, (0.0, 0.0, 0.0), PERIOD)
    assert list(kept.cells) == list(flat) and kept.cleared == 0


@pytest.mark.parametrize('field_of_view', [2.0 * math.pi, 1.5 * math.pi])
def test_reach_is_the_smallest_free_range_of_the_beams_through_each_disc(field_of_view):
    # Brute force over the beams: those whose bearing lies within the disc's angular half-width
    # of its centre's bearing (across the wrap of a full turn). Random discs, some overlapping,
    # some wide (coasting tracks), none nearer than range_min.
    rng = np.random.default_rng(3)
    count = 720
    angles = -0.5 * field_of_view + field_of_view * np.arange(count) / count
    ranges = rng.uniform(0.5, 8.0, count)
    sensor = (0.3, -0.2, 0.7)
    free = FreeSpace(ranges, angles, sensor, 0.2, 10.0)
    centres = np.array(sensor[:2]) + rng.uniform(-6.0, 6.0, (300, 2))
    half = rng.choice([0.07, 0.3, 1.0], 300)
    reach, rho = free.reach(centres, half)
    offsets = centres - np.array(sensor[:2])
    bearing = np.remainder(np.arctan2(offsets[:, 1], offsets[:, 0]) - sensor[2] + math.pi,
                           2.0 * math.pi) - math.pi
    width = np.arcsin(np.minimum(half / rho, 1.0))
    checked = 0
    for k in range(len(centres)):
        gap = np.abs(np.remainder(angles - bearing[k] + math.pi, 2.0 * math.pi) - math.pi)
        through = gap <= width[k]
        inside_view = (field_of_view == 2.0 * math.pi
                       or abs(bearing[k]) + width[k] < 0.5 * field_of_view - 0.01)
        if rho[k] - half[k] < 0.2 or not inside_view:
            continue
        checked += 1
        expected = ranges[through].min() if through.any() else ranges[np.argmin(gap)]
        assert reach[k] == expected
    assert checked > 100


def test_round_outlines_remember_the_side_of_a_post_the_scans_never_showed():
    # Driving past a post (surface 0.25 m from the path) the LiDAR sees its side facing the
    # start; the quadrant the robot's flank meets last (towards +x) is behind the visible rim
    # until the post is in the 0.9 m blind zone. With round_outlines (the default) the fitted
    # circle's outline is remembered there too, its points on the fitted rim (within the fit's
    # error of the true outline, not at the cell centres) and nowhere in the free space.
    post = Circle((2.5, 0.55), 0.3)
    unseen_side = np.array(post.start) + 0.3 * np.array([math.cos(-math.pi / 3),
                                                         math.sin(-math.pi / 3)])
    scenes = approach([post], distance=2.9, duration=7.0)
    without = PerceptionParams(memory=MemoryParams(round_outlines=False))
    plain = list(run(scenes, without))[-1][2].memory
    memory = list(run(scenes))[-1][2].memory
    assert len(cells_near(plain.cell_points, unseen_side, 0.08)) == 0
    assert len(cells_near(memory.cell_points, unseen_side, 0.08)) >= 1
    near = np.hypot(*(memory.cell_points - post.start).T) <= 0.5
    distance = np.abs(np.hypot(*(memory.cell_points[near] - post.start).T) - post.radius)
    assert np.all(distance <= 0.04)
    assert not np.any(memory.cell_velocities[near])


def test_round_parts_remember_the_unseen_side_of_a_post_clustered_with_another():
    # A second post 0.3 m beyond the first (surfaces): DBSCAN's 0.5 m joins them into one
    # cluster, which is no circle, so round outlines alone remember nothing on the unseen side
    # (the scene of the test above). With round parts each post's arc is fitted on its own.
    post = Circle((2.5, 0.55), 0.3)
    beyond = Circle((2.5, 0.55 + 0.3 + 0.3 + 0.2), 0.2)
    unseen_side = np.array(post.start) + 0.3 * np.array([math.cos(-math.pi / 3),
                                                         math.sin(-math.pi / 3)])
    scenes = approach([post, beyond], distance=2.9, duration=7.0)
    plain = list(run(scenes))[-1][2].memory
    parts = PerceptionParams(memory=MemoryParams(round_parts=True))
    memory = list(run(scenes, parts))[-1][2].memory
    assert len(cells_near(plain.cell_points, unseen_side, 0.08)) == 0
    assert len(cells_near(memory.cell_points, unseen_side, 0.08)) >= 1
    for obstacle in (post, beyond):
        near = np.hypot(*(memory.cell_points - obstacle.start).T) <= obstacle.radius + 0.1
        distance = np.abs(np.hypot(*(memory.cell_points[near] - obstacle.start).T)
                          - obstacle.radius)
        assert np.all(distance <= 0.04)


def facing_arc(centre, radius, span, count, rng, noise):
    """``count`` points [m] of a circle's arc, ``span`` (lo, hi) [rad] either side of its
    bearing towards the origin, with radial noise [m]."""
    facing = math.atan2(-centre[1], -centre[0])
    angle = facing + rng.uniform(*span, count)
    distance = radius + rng.normal(0.0, noise, count)
    return np.asarray(centre) + distance[:, None] * np.stack([np.cos(angle), np.sin(angle)], 1)


def grid_cells_of(points):
    """(geometry, cells, endpoint_cells): the 0.1 m cells of endpoints seen from the origin."""
    geometry = robot_centred_geometry((0.0, 0.0), 0.1, 8.0)
    rows, cols, _ = geometry.cell_of(points)
    cells, endpoint_cells = np.unique(rows * geometry.width + cols, return_inverse=True)
    return geometry, cells, endpoint_cells


def split_of(points):
    """(cell centres, :func:`round_part_split` of them) for endpoints seen from the origin."""
    from dlgp_cbf_ros.perception.measurement import round_part_split, ShapeParams
    geometry, cells, endpoint_cells = grid_cells_of(points)
    return geometry.centres(cells), round_part_split(
        cells, geometry.width, geometry.centres(cells), points, endpoint_cells, np.zeros(2),
        ShapeParams())


def test_round_parts_fits_each_separate_arc_and_nothing_in_one_part():
    # Two arcs of posts (radius 0.2 m, 0.4 m apart, 5 mm noise) seen from the origin: two
    # circles, each on its post; the cells of one arc alone are one part, so no circle (the
    # cluster's own measurement decides then); a short arc fixes no centre, so no circle.
    from dlgp_cbf_ros.perception.measurement import round_parts, ShapeParams
    rng = np.random.default_rng(1)
    centres = [np.array([2.0, 0.0]), np.array([2.0, 0.8])]
    points = np.concatenate([facing_arc(centre, 0.2, (-1.0, 1.0), 40, rng, 0.005)
                             for centre in centres])

    def parts(points):
        geometry, cells, endpoint_cells = grid_cells_of(points)
        return round_parts(cells, geometry.width, geometry.centres(cells),
                           np.ones(len(cells), dtype=bool), points, endpoint_cells, np.zeros(2),
                           ShapeParams())

    found = parts(points)
    assert len(found) == 2
    for measurement, centre in zip(sorted(found, key=lambda m: m.ellipse.cy), centres):
        assert np.hypot(measurement.ellipse.cx - centre[0],
                        measurement.ellipse.cy - centre[1]) < 0.02
        assert abs(measurement.rim_radius - 0.2) < 0.02
    assert parts(points[:40]) == []
    offsets = points[:40] - centres[0]
    facing = np.abs(np.arctan2(offsets[:, 1], -offsets[:, 0])) < 0.25    # towards the origin
    short = np.concatenate([points[:40][facing], points[40:]])
    assert np.count_nonzero(facing) >= 6 and len(parts(short)) == 1


@pytest.mark.parametrize('seed', range(3))
def test_a_cluster_of_two_separate_circles_is_split_into_them(seed):
    rng = np.random.default_rng(seed)
    centres = ((2.0, 0.0), (2.0, 0.8))       # posts of radius 0.2 m, 0.4 m apart
    points = np.concatenate([facing_arc(c, 0.2, (-1.0, 1.0), 40, rng, 0.005) for c in centres])
    cell_centres, parts = split_of(points)
    assert parts is not None and len(parts) == 2
    for part in parts:
        nearest = np.argmin([np.hypot(*(cell_centres[part].mean(axis=0) - c)) for c in centres])
        assert np.all(np.hypot(*(cell_centres[part] - centres[nearest]).T) < 0.2 + 0.1)
    assert sorted(np.concatenate(parts)) == list(range(len(cell_centres)))


@pytest.mark.parametrize('seed', range(3))
def test_a_circle_clustered_with_a_wall_is_left_whole(seed):
    rng = np.random.default_rng(seed)
    wall = np.column_stack([2.5 + rng.normal(0.0, 0.005, 30), np.linspace(0.5, 2.0, 30)])
    post = facing_arc((2.0, 0.0), 0.2, (-1.0, 1.0), 40, rng, 0.005)
    assert split_of(np.concatenate([post, wall]))[1] is None


@pytest.mark.parametrize('seed', range(3))
def test_the_two_flanks_of_one_circle_whose_middle_is_hidden_are_left_whole(seed):
    # Each flank fits a firm circle on its own; the two circles overlap (one obstacle).
    rng = np.random.default_rng(seed)
    points = np.concatenate([facing_arc((2.0, 0.0), 0.3, span, 40, rng, 0.003)
                             for span in ((-1.57, -0.6), (0.6, 1.57))])
    assert split_of(points)[1] is None


def test_round_outline_cells_a_beam_passes_through_are_not_remembered():
    # The robot stands 1.7 m before a post with a wall behind it: the far side of the fitted
    # outline is remembered (no beam reaches it) once its track has been static for
    # background_age (1 s), and no remembered cell lies where a beam of the last scan passed
    # beyond it.
    shapes = [Circle((2.0, 0.0), 0.3), Wall((3.5, -2.0), (3.5, 2.0))]
    pose = (0.0, 0.0, 0.0)
    pipeline = PerceptionPipeline()
    rng = np.random.default_rng(0)
    for k in range(20):
        ranges = blinded(render(shapes, pose, k * PERIOD, rng), math.inf)
        result = pipeline.process(ranges, beam_angles(), pose, k * PERIOD, VLP16_RANGE_MIN,
                                  RANGE_MAX)
    centres = result.memory.cell_centres
    far_side = cells_near(centres, (2.3, 0.0), 0.08)
    assert len(far_side) >= 1 and len(cells_near(result.cell_centres, (2.3, 0.0), 0.08)) == 0
    free = FreeSpace(ranges, beam_angles(), pose, VLP16_RANGE_MIN, RANGE_MAX)
    assert not np.any(free.visible_free(centres, np.full(len(centres), 0.1 / math.sqrt(2.0))))


@pytest.mark.parametrize('gap, outlined', [(-0.01, False), (0.01, True)])
def test_a_fitted_circle_overlapping_the_robot_footprint_gives_no_outline(gap, outlined):
    # A wide arc fitted to the end of a wall can put the circle's rim through the robot; its
    # outline cells beside the sensor could never be refuted (a planner then finds the robot's
    # own cell occupied for good). Such a fit gives no outline; one just clear of it does.
    from types import SimpleNamespace
    pipeline = PerceptionPipeline()
    footprint = pipeline.params.memory.footprint_radius
    radius = 0.9
    centre = (radius + footprint + gap, 0.0)
    circle = SimpleNamespace(ellipse=SimpleNamespace(cx=centre[0], cy=centre[1]),
                             rim_radius=radius)
    ranges = np.full(len(beam_angles()), math.inf)
    free = FreeSpace(ranges, beam_angles(), (0.0, 0.0, 0.0), VLP16_RANGE_MIN, RANGE_MAX)
    geometry = robot_centred_geometry((0.0, 0.0), 0.1, 12.0)
    cells, _ = pipeline._round_outlines(geometry, free, [circle], np.zeros(0, dtype=np.int64))
    assert (len(cells) > 0) == outlined


@pytest.mark.parametrize('clear_footprint', [False, True])
def test_a_circle_just_clear_of_the_footprint_outlines_no_cell_under_the_robot_with_clearing(
        clear_footprint):
    # The rim passes 0.01 m outside the footprint, so the cell holding its nearest point has
    # its centre under the robot: stored as if seen, it would stay for the blind timeout.
    from types import SimpleNamespace
    pipeline = PerceptionPipeline(PerceptionParams(
        memory=MemoryParams(clear_footprint=clear_footprint)))
    footprint = pipeline.params.memory.footprint_radius
    radius = 0.9
    # The sensor 0.02 m short of its cell's centre plane, the rim point 0.134 m ahead of it,
    # in the next cell, whose centre is 0.12 m from the sensor.
    sensor = (0.03, 0.05)
    circle = SimpleNamespace(ellipse=SimpleNamespace(cx=sensor[0] + radius + footprint + 0.01,
                                                     cy=sensor[1]), rim_radius=radius)
    free = FreeSpace(np.full(len(beam_angles()), math.inf), beam_angles(), (*sensor, 0.0),
                     VLP16_RANGE_MIN, RANGE_MAX)
    geometry = robot_centred_geometry((0.0, 0.0), 0.1, 12.0)
    cells, _ = pipeline._round_outlines(geometry, free, [circle], np.zeros(0, dtype=np.int64))
    under = np.hypot(*(geometry.centres(cells) - sensor).T) <= footprint
    assert len(cells) > 0 and bool(np.any(under)) != clear_footprint


@pytest.mark.parametrize('clear_footprint', [False, True])
def test_a_remembered_cell_under_the_robot_is_cleared_only_with_footprint_clearing(
        clear_footprint):
    # The robot drives onto the cell it remembered 0.55 m ahead (a wrong memory: it would have
    # hit it); no beam can refute a cell under the sensor.
    memory, geometry, flat, no_evidence, range_min = one_cell_memory(
        MemoryParams(clear_footprint=clear_footprint))
    for k, x in enumerate((0.0, 0.3, 0.55)):
        pose = (x, 0.05, 0.0)
        free = FreeSpace(no_evidence, beam_angles(), pose, range_min, RANGE_MAX)
        kept = memory.update(geometry, flat if k == 0 else flat[:0], flat if k == 0 else flat[:0],
                             free, pose, k * PERIOD)
    if clear_footprint:
        assert len(kept.cells) == 0 and kept.cleared == 1 and kept.blind == 0
        assert len(memory.records) == 0
    else:
        assert list(kept.cells) == list(flat) and kept.blind == 1


@dataclass(frozen=True)
class StoppingCircle(Circle):
    """A Circle that stops at ``stop_time`` [s] and stays."""

    stop_time: float = math.inf

    def centre(self, t):
        return super().centre(min(t, self.stop_time))


# A mover walks past a stopped robot 0.55 m to its side and stops beside it, inside the 0.9 m
# blind zone (at x = 0.2 m from 7.67 s on); its constant-velocity prediction walks on, leaves
# the blind zone and is refuted by the returns from a long far wall.
STOPPER = StoppingCircle((2.5, 0.55), 0.2, (-0.3, 0.0), stop_time=2.3 / 0.3)
LONG_FAR_WALL = Wall((-30.0, 3.0), (30.0, 3.0))


def stop_beside_robot(params, vanish_at=None):
    scenes = [(k * PERIOD, (0.0, 0.0, 0.0),
               [LONG_FAR_WALL] + ([STOPPER] if vanish_at is None or k * PERIOD < vanish_at
                                  else []))
              for k in range(150)]
    return [(t, result.memory) for t, _, result in run(scenes, params)]


def test_hidden_lanes_keep_a_mover_that_stopped_in_the_blind_zone_where_it_stopped():
    plain = stop_beside_robot(PerceptionParams())
    lanes = stop_beside_robot(PerceptionParams(memory=MemoryParams(hidden_lanes=True)))
    stopped_at = STOPPER.centre(math.inf)
    for t, memory in plain[-20:]:     # 13 s on: the prediction is 1.6 m past the mover
        assert len(cells_near(memory.cell_centres, stopped_at, 0.3)) == 0
    # While it walks, hidden, its prediction's outline moves with it, at the track velocity.
    walking = [memory for t, memory in lanes if 6.5 <= t <= 7.5]
    for memory in walking:
        moving = np.any(memory.cell_velocities != 0.0, axis=1)
        assert np.count_nonzero(moving) >= 8
        assert np.all(np.abs(memory.cell_velocities[moving] - (-0.3, 0.0)) < 0.1)
    for t, memory in lanes[-20:]:
        near = np.hypot(*(memory.cell_centres - stopped_at).T) <= 0.3
        assert np.count_nonzero(near) >= 8
        # The hypotheses where it stopped are at rest (its prediction, the one that moves, is
        # refuted by now).
        assert not np.any(memory.cell_velocities[near])
        # tracked_obstacles reports it at its hypothesis nearest the robot, not at the
        # refuted prediction.
        (hidden,) = [track for track in memory.tracks if track.unseen_time > 0.0]
        assert math.hypot(hidden.x - stopped_at[0], hidden.y - stopped_at[1]) < 0.3


def test_a_hidden_lane_refuted_everywhere_by_the_scan_is_dropped():
    vanish_at = 10.0      # the mover is gone 2.3 s after it stopped
    lanes = stop_beside_robot(PerceptionParams(memory=MemoryParams(hidden_lanes=True)),
                              vanish_at)
    assert any(np.any(memory.cell_track_ids >= 0) for t, memory in lanes if t < vanish_at)
    for t, memory in lanes:
        if t >= vanish_at + PERIOD - 1e-9:
            assert not np.any(memory.cell_track_ids >= 0)
            assert len(memory.tracks) == 0 or all(track.unseen_time == 0.0
                                                  for track in memory.tracks)


def test_a_hidden_lane_ends_where_the_mover_would_run_into_the_robot():
    # A mover comes head-on and stops 0.5 m in front of the robot; its prediction runs on
    # through the robot. The lane holds only the hypotheses the mover reaches without touching
    # the robot: none on it, none behind it.
    stopper = StoppingCircle((2.5, 0.0), 0.2, (-0.3, 0.0), stop_time=2.0 / 0.3)
    scenes = [(k * PERIOD, (0.0, 0.0, 0.0), [LONG_FAR_WALL, stopper]) for k in range(110)]
    results = list(run(scenes, PerceptionParams(memory=MemoryParams(hidden_lanes=True))))
    behind = 0
    for t, _, result in results[-20:]:
        memory = result.memory
        lane = memory.cell_centres[memory.cell_track_ids >= 0]
        assert len(cells_near(lane, stopper.centre(t), 0.3)) >= 8
        behind += np.count_nonzero(lane[:, 0] < -0.1)
        # Nor on the robot: no hypothesis overlaps its footprint (to within a cell).
        assert np.all(np.hypot(*lane.T) > MemoryParams().footprint_radius - 0.08)
    assert behind == 0


@pytest.mark.parametrize('fill', [math.inf, -math.inf])
@pytest.mark.parametrize('lateral', [0.3, 0.35, 0.45])
def test_a_mover_passing_close_beside_a_standing_robot_is_tracked_all_through_the_blind_zone(
        lateral, fill):
    # A 0.3 m/s mover passes 0.3-0.45 m beside the robot, through the 0.9 m blind zone. It was
    # lost there in three ways: its near side in the blind zone but not its core, so the beams
    # through its core read as free (no return); its outline reaching the sensor, so the beams
    # with no return read as ending on it (seen, merged into another cluster); and its last
    # views, of its far side only, turned into a 0.1 m/s velocity error that walked the
    # prediction through the robot while the mover passed beside it.
    passer = Circle((2.5, lateral), 0.2, (-0.3, 0.0))
    scenes = [(k * PERIOD, (0.0, 0.0, 0.0), [LONG_FAR_WALL, passer]) for k in range(160)]
    for t, _, result in run(scenes, PerceptionParams(), fill=fill):
        truth = passer.centre(t)
        if t >= 1.0:
            assert any(math.hypot(track.x - truth[0], track.y - truth[1]) < 0.3
                       for track in result.memory.tracks), f'mover lost at t = {t:.1f} s'


@dataclass(frozen=True)
class TurningCircle(Circle):
    """A Circle that turns back at ``turn_time`` [s] and retraces its path at the same speed."""

    turn_time: float = math.inf

    def centre(self, t):
        start, velocity = np.asarray(self.start, float), np.asarray(self.velocity, float)
        return start + (min(t, self.turn_time) - max(t - self.turn_time, 0.0)) * velocity


# A 0.3 m/s mover walks towards the side of a standing robot, 0.55 m beside it, and turns back
# 0.2 m short of the robot's axis, well inside the 0.9 m blind zone; it is seen again 2.5 s
# later, on its way out.
TURNER = TurningCircle((2.0, 0.55), 0.2, (-0.3, 0.0), turn_time=1.8 / 0.3)


def turn_back_in_blind_zone(params, fill):
    scenes = [(k * PERIOD, (0.0, 0.0, 0.0), [LONG_FAR_WALL, TURNER]) for k in range(110)]
    return [(t, result.memory) for t, _, result in run(scenes, params, fill=fill)]


def mover_error(memory, t):
    """Distance [m] from TURNER's centre to the nearest moving track, inf if there is none."""
    truth = TURNER.centre(t)
    return min((math.hypot(track.x - truth[0], track.y - truth[1]) for track in memory.tracks
                if math.hypot(track.vx, track.vy) > 0.0), default=math.inf)


def test_silhouettes_follow_a_hidden_mover_that_turns_back_in_the_blind_zone():
    followed = turn_back_in_blind_zone(PerceptionParams(), -math.inf)
    coasting = turn_back_in_blind_zone(
        PerceptionParams(memory=MemoryParams(blind_silhouettes=False)), -math.inf)
    hidden = [k for k, (t, memory) in enumerate(followed)
              if 4.0 <= t <= 8.2 and any(track.unseen_time > 0.0 for track in memory.tracks)]
    assert followed[hidden[0]][0] < 4.5 and followed[hidden[-1]][0] > 8.0
    for k in hidden:
        t, memory = followed[k]
        # Within 0.15 m through the turn, and half a second after it the mover's cells carry
        # its new direction of travel.
        assert mover_error(memory, t) < 0.15, f't = {t:.1f} s'
        if t >= 6.5:
            ids = {track.id for track in memory.tracks if track.unseen_time > 0.0}
            moving = np.isin(memory.cell_track_ids, list(ids))
            assert np.count_nonzero(moving) >= 8
            assert np.all(memory.cell_velocities[moving, 0] > 0.1)
    # Without them the prediction walks on through the robot and the mover is lost.
    assert all(mover_error(memory, t) > 0.3 for t, memory in coasting if 7.0 <= t <= 8.0)


# A 0.25 m mover walks head-on at 0.5 m/s towards a standing robot and turns back 1.0 m in front
# of it: its near side is inside the 0.9 m minimum range, its sides beyond, so its run of
# too-close beams is cut by its own returns, too few to be measured.
STRADDLER = TurningCircle((3.0, 0.0), 0.25, (-0.5, 0.0), turn_time=2.0 / 0.5)


def straddler_errors(params):
    """(t, distance [m] from STRADDLER's centre to the nearest moving track) while one coasts."""
    scenes = [(k * PERIOD, (0.0, 0.0, 0.0), [LONG_FAR_WALL, STRADDLER]) for k in range(60)]
    errors = []
    for t, _, result in run(scenes, params, fill=-math.inf):
        truth = STRADDLER.centre(t)
        tracks = [track for track in result.memory.tracks if math.hypot(track.vx, track.vy) > 0.0]
        if any(track.unseen_time > 0.0 for track in tracks):
            errors.append((t, min(math.hypot(track.x - truth[0], track.y - truth[1])
                                  for track in tracks)))
    return errors


def test_cut_silhouettes_follow_a_mover_that_turns_back_while_straddling_the_minimum_range():
    followed = straddler_errors(PerceptionParams())
    coasting = straddler_errors(PerceptionParams(memory=MemoryParams(cut_silhouettes=False)))
    assert followed and coasting and followed[0][0] == coasting[0][0] < 4.2
    # Without them the track coasts on towards the robot while the mover walks away.
    assert max(error for _, error in followed) < 0.1
    assert max(error for _, error in coasting) > 0.15


# A robot drives slowly towards a mover crossing in front of it, then speeds up (poses every
# 0.5 s, from a closed-loop crowd run, crowds_0_059). The 0.44 m/s mover turns back at its
# waypoint as its near side enters the 0.9 m blind zone: the last partial views catch the
# filter's estimate passing through zero (0.08 m/s), and the mover walks back unseen towards
# the robot's path.
CROSSING_ROBOT = ((4.0, -1.25, 2.74, -1.57), (4.5, -1.24, 2.46, -1.47), (5.0, -1.22, 2.31, -1.40),
                  (5.5, -1.21, 2.23, -1.49), (6.0, -1.21, 2.17, -1.80), (6.5, -1.24, 2.09, -2.01),
                  (7.0, -1.30, 1.97, -1.95), (7.5, -1.40, 1.70, -1.93), (8.0, -1.47, 1.40, -1.67))
CROSSER = TurningCircle((-3.578, 0.297), 0.241, (0.4203, 0.1198), turn_time=6.8)


def crosser_errors(peak_speed, seed=0):
    """(t, distance [m] from CROSSER to the nearest moving track) after its turn."""
    times, *pose_columns = np.array(CROSSING_ROBOT).T
    scenes = [(t, tuple(np.interp(t, times, column) for column in pose_columns),
               [CROSSER, Wall((-4.0, -3.0), (4.0, -3.0))])
              for t in np.round(np.arange(times[0], times[-1] + 1e-9, PERIOD), 1)]
    params = PerceptionParams(memory=MemoryParams(silhouette_peak_speed=peak_speed))
    errors = []
    for t, _, result in run(scenes, params, fill=-math.inf, seed=seed):
        truth = CROSSER.centre(t)
        if t >= CROSSER.turn_time:
            errors.append((t, min((math.hypot(track.x - truth[0], track.y - truth[1])
                                   for track in result.memory.tracks
                                   if math.hypot(track.vx, track.vy) > 0.0), default=math.inf)))
    return errors


def test_peak_speed_silhouettes_follow_a_mover_that_turns_back_as_it_goes_blind():
    # Range noise decides which of the last views the filter gets, hence five seeds.
    followed = [max(error for _, error in crosser_errors(True, seed)) for seed in range(5)]
    coasting = [max(error for _, error in crosser_errors(False, seed)) for seed in range(5)]
    assert max(followed) < 0.25
    # With the gate of the estimated speed the silhouettes are refused from the second scan
    # after the turn (in most runs): the track stays where the mover turned while the mover
    # walks back.
    assert sum(error > 0.4 for error in coasting) >= 3


def test_renewing_silhouettes_keep_a_hidden_mover_beyond_its_blind_budget():
    # TURNER is hidden for about 4 s; with a 1.5 s budget it is dropped unless each silhouette
    # that corrects it restarts the budget.
    short = MemoryParams(blind_track_timeout=1.5)
    renewed = turn_back_in_blind_zone(
        PerceptionParams(memory=replace(short, silhouette_renews=True)), -math.inf)
    dropped = turn_back_in_blind_zone(PerceptionParams(memory=short), -math.inf)
    hidden = [(t, memory) for t, memory in renewed
              if 4.0 <= t <= 8.2 and any(track.unseen_time > 0.0 for track in memory.tracks)]
    assert hidden[0][0] < 4.5 and hidden[-1][0] > 8.0
    assert max(track.unseen_time for _, memory in hidden for track in memory.tracks) > 3.0
    assert all(mover_error(memory, t) < 0.15 for t, memory in hidden)
    assert all(mover_error(memory, t) == math.inf for t, memory in dropped if 7.0 <= t <= 8.0)


def test_renewal_changes_nothing_when_the_driver_drops_too_close_returns():
    short = MemoryParams(blind_track_timeout=1.5)
    renewed = turn_back_in_blind_zone(
        PerceptionParams(memory=replace(short, silhouette_renews=True)), math.inf)
    plain = turn_back_in_blind_zone(PerceptionParams(memory=short), math.inf)
    for (_, a), (_, b) in zip(renewed, plain):
        assert np.array_equal(a.grid, b.grid) and a.tracks == b.tracks


def test_silhouettes_change_nothing_when_the_driver_drops_too_close_returns():
    followed = turn_back_in_blind_zone(PerceptionParams(), math.inf)
    coasting = turn_back_in_blind_zone(
        PerceptionParams(memory=MemoryParams(blind_silhouettes=False)), math.inf)
    for (_, a), (_, b) in zip(followed, coasting):
        assert np.array_equal(a.grid, b.grid) and a.tracks == b.tracks


def test_a_hidden_mover_that_vanishes_does_not_jump_to_the_silhouette_of_a_post_beside_it():
    # The mover walks into the blind zone beside the robot and vanishes there (at x = 0.3 m);
    # a post 0.3 m in front of the robot, never outside the blind zone, casts a run of
    # too-close beams all along. Fitted with the mover's radius, that run would put the mover
    # 0.6 m from the robot, 0.6 m from its prediction: within gate_distance, but far outside
    # what it can have moved since the last scan.
    post = Circle((0.3, 0.0), 0.1)
    vanish_at = 1.7 / 0.3
    scenes = [(k * PERIOD, (0.0, 0.0, 0.0),
               [LONG_FAR_WALL, post] + ([TURNER] if k * PERIOD < vanish_at else []))
              for k in range(90)]
    results = [(t, result.memory) for t, _, result in run(scenes, fill=-math.inf)]
    followed = [t for t, memory in results
                if 4.5 <= t < vanish_at and mover_error(memory, t) < 0.1]
    assert len(followed) >= 10
    for t, memory in results:
        for track in memory.tracks:
            if math.hypot(track.vx, track.vy) > 0.0:
                assert math.hypot(track.x - 0.6, track.y) > 0.3, f't = {t:.1f} s'

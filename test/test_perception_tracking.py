"""Tracking: filter conventions, track life cycle, and the velocity acceptance figures."""

import math

import numpy as np
import pytest

from dlgp_cbf_ros.perception.kalman import EllipseKalmanFilter, KalmanParams
from dlgp_cbf_ros.perception.measurement import Measurement, ShapeParams
from dlgp_cbf_ros.perception.memory import MemoryParams
from dlgp_cbf_ros.perception.min_ellipse import Ellipse
from dlgp_cbf_ros.perception.occlusion import is_occluded
from dlgp_cbf_ros.perception.pipeline import PerceptionParams, PerceptionPipeline
from dlgp_cbf_ros.perception.tracking import Tracker, TrackerParams
from perception_scenes import beam_angles, Circle, RANGE_MAX, RANGE_MIN, render, Wall

PERIOD = 0.1


def weaving(t):
    """Robot pose at ``t`` [s]: 0.65 m/s along x, weaving."""
    return (-2.0 + 0.65 * t, 0.3 * math.sin(t), 0.3 * math.cos(t))


def drive(shapes, duration, params=None, seed=0, path=weaving):
    """Scan ``shapes`` from the robot's ``path``; yield (t, result) per scan."""
    rng = np.random.default_rng(seed)
    pipeline = PerceptionPipeline(params)
    for step in range(int(round(duration / PERIOD))):
        t = step * PERIOD
        pose = path(t)
        result = pipeline.process(render(shapes, pose, t, rng), beam_angles(), pose, t,
                                  RANGE_MIN, RANGE_MAX)
        yield t, result


def standing(t):
    """Robot pose at ``t`` [s]: still at the origin, facing +x."""
    return (0.0, 0.0, 0.0)


def track_near(result, centre, radius=0.4):
    near = [tr for tr in result.tracks if math.hypot(tr.x - centre[0], tr.y - centre[1]) < radius]
    return near[0] if near else None


MOVING = [Circle((0.0, 3.0), 0.3, (1.0, 0.0)), Circle((1.0, -2.5), 0.4, (0.0, 0.6)),
          Circle((-3.0, -2.0), 0.25, (0.5 * math.cos(2.0), 0.5 * math.sin(2.0))),
          Circle((3.0, 1.0), 0.35, (-0.3, 0.0)), Circle((-3.5, 2.5), 0.3, (0.0, 0.0))]


def test_moving_circles_velocity_error_below_a_tenth_within_one_second():
    # Every circle is in view from the first scan (t = 0): from t = 1 s on each must be tracked
    # with a velocity error below 0.1 m/s.
    worst = 0.0
    for t, result in drive(MOVING, duration=3.0):
        if t < 1.0 - 1e-9:
            continue
        for circle in MOVING:
            track = track_near(result, circle.centre(t))
            assert track is not None, f'no track for {circle} at t={t}'
            error = math.hypot(track.vx - circle.velocity[0], track.vy - circle.velocity[1])
            worst = max(worst, error)
    assert worst < 0.1


@pytest.mark.parametrize('seed', [0, 1])
def test_partly_hidden_moving_circle_keeps_its_velocity(seed):
    # A short wall in front hides the lower half of a circle moving away at 0.3 m/s for the
    # whole run. The fitted circle's centre does not depend on the hidden part, so hiding must not
    # inflate its noise until the significance test reports the circle static (it did: 0.3 m/s
    # error throughout).
    mover = Circle((2.5, 0.0), 0.3, (0.3, 0.0))
    scene = [mover, Wall((1.5, -1.0), (1.5, 0.0))]
    for t, result in drive(scene, duration=3.0, seed=seed, path=standing):
        if t < 1.0 - 1e-9:
            continue
        track = track_near(result, mover.centre(t))
        assert track is not None, f'no track at t={t}'
        assert math.hypot(track.vx - 0.3, track.vy) < 0.1, f't={t}'


def test_tracks_do_not_jump_onto_the_merged_cluster_of_a_passing_obstacle():
    # A circle at 0.5 m/s passes 0.25 m beside a static one: for about 2 s DBSCAN merges them
    # into one cluster (without background segmentation, which keeps them apart). Neither
    # track may take that cluster's centre (it did, within d_max, and the static obstacle got a
    # velocity of about 1 m/s); the merged cluster gets its own track. (Splitting shared
    # clusters between the two tracks, on by default, would not merge them at all.)
    still = Circle((3.0, 0.0), 0.35)
    passer = Circle((1.0, 0.9), 0.3, (0.5, 0.0))
    unsegmented = PerceptionParams(memory=MemoryParams(background_age=0.0),
                                   split_shared_clusters=False)
    scenes = list(drive([still, passer], duration=7.0, params=unsegmented, path=standing))
    assert sum(result.status.clusters == 1 for _, result in scenes) > 10
    segmented = list(drive([still, passer], duration=7.0, path=standing))
    assert not any(result.status.clusters == 1 for t, result in segmented if t >= 1.0)
    _, settled = scenes[10]
    own = {track_near(settled, still.centre(1.0)).id: still,
           track_near(settled, passer.centre(1.0)).id: passer}
    reports = 0
    for t, result in scenes:
        for track in result.tracks:
            if track.id in own:
                obstacle = own[track.id]
                assert math.hypot(track.x - obstacle.centre(t)[0],
                                  track.y - obstacle.centre(t)[1]) < 0.1, f't={t}'
                assert math.hypot(track.vx - obstacle.velocity[0],
                                  track.vy - obstacle.velocity[1]) < 0.1, f't={t}'
                reports += 1
    assert reports > 40


STATIC = [Circle((0.0, 2.0), 0.3), Circle((2.0, -2.0), 0.5), Circle((-1.0, -2.5), 0.2),
          Wall((1.0, 3.5), (2.5, 4.0)), Wall((-6.0, -4.5), (6.0, -4.5))]


def static_speeds(params=None):
    speeds = []
    for _, result in drive(STATIC, duration=4.0, params=params):
        speeds += [math.hypot(tr.vx, tr.vy) for tr in result.tracks]
    return np.array(speeds)


def test_static_obstacles_seen_from_a_moving_robot_stay_still():
    speeds = static_speeds()
    assert len(speeds) > 40        # four trackable obstacles over most of 40 scans
    assert np.median(speeds) < 0.05


def test_short_wall_emerging_from_occlusion_never_moves():
    # While a nearer obstacle hides one end of the short wall, the wall's bounding-ellipse centre
    # slides along it as more comes into view. Treated as isotropic noise, that slide was
    # integrated into a velocity reported at 0.9 m/s once the view cleared; the hidden part
    # extends the wall along its own axis, which is where its centre is now uncertain.
    assert np.max(static_speeds()) < 0.05


def test_published_pipeline_makes_static_obstacles_move():
    # The same scene with ellipse centres only and no significance test (published behaviour):
    # the drift of partial views shows up as velocity, which is what the defaults remove.
    published = PerceptionParams(shape=ShapeParams(shape_aware_centres=False),
                                 tracker=TrackerParams(velocity_significance=0.0))
    assert np.median(static_speeds(published)) > 0.05


def test_long_wall_is_an_untracked_obstacle():
    _, result = list(drive([Wall((-6.0, -1.5), (6.0, -1.5))], duration=0.3))[-1]
    assert result.status.skipped_clusters == 1 and not result.tracks
    assert len(result.cell_centres) > 50
    assert np.all(result.cell_track_ids == -1) and not np.any(result.cell_velocities)


def measurement(a, b, theta, centre=(0.0, 0.0)):
    return Measurement(Ellipse(centre[0], centre[1], a, b, theta), round=False)


def test_theta_wraps_and_axis_swaps_do_not_jump():
    kalman = EllipseKalmanFilter(Ellipse(0.0, 0.0, 1.0, 0.5, math.pi / 2 - 0.01), KalmanParams())
    # Same ellipse written across the wraparound, then with swapped axes.
    for observed in (measurement(1.0, 0.5, -math.pi / 2 + 0.01),
                     measurement(0.5, 1.0, 0.01)):
        kalman.predict(PERIOD)
        kalman.update(observed)
        estimate = kalman.ellipse(0.05)
        assert (estimate.a, estimate.b) == pytest.approx((1.0, 0.5), abs=0.02)
        assert abs(math.remainder(estimate.theta - math.pi / 2, math.pi)) < 0.03


def test_tracks_confirm_after_hits_and_die_after_misses():
    tracker = Tracker(TrackerParams(confirm_hits=3, max_misses=2))
    obstacle = [measurement(0.3, 0.3, 0.0, centre=(1.0, 1.0))]
    for hit in range(3):
        (track,) = tracker.step(obstacle, PERIOD if hit else None)
        assert track.confirmed(3) == (hit == 2)
    for _ in range(2):
        tracker.step([], PERIOD)
        assert tracker.tracks == [track]
    tracker.step([], PERIOD)
    assert tracker.tracks == []


def test_far_measurement_starts_a_new_track_beyond_the_gate():
    tracker = Tracker(TrackerParams(gate_distance=1.0))
    (first,) = tracker.step([measurement(0.3, 0.3, 0.0, centre=(0.0, 0.0))], None)
    (second,) = tracker.step([measurement(0.3, 0.3, 0.0, centre=(1.5, 0.0))], PERIOD)
    assert second is not first and second.id != first.id


def settled_track(tracker, centre, frames=30):
    """Feed ``frames`` identical measurements at ``centre``; return the (converged) track."""
    for frame in range(frames):
        (track,) = tracker.step([measurement(0.3, 0.3, 0.0, centre=centre)],
                                PERIOD if frame else None)
    return track


def test_settled_track_rejects_an_implausible_jump_within_the_distance_gate():
    # 0.4 m in one 0.1 s frame is within d_max = 1 m but far outside what a track that has sat
    # still for 3 s can explain (its predicted centre is known to about 2 cm).
    tracker = Tracker(TrackerParams(gate_distance=1.0))
    track = settled_track(tracker, (0.0, 0.0))
    (jumped,) = tracker.step([measurement(0.3, 0.3, 0.0, centre=(0.4, 0.0))], PERIOD)
    assert jumped is not track
    without_test = Tracker(TrackerParams(gate_distance=1.0, gate_mahalanobis=0.0))
    track = settled_track(without_test, (0.0, 0.0))
    (jumped,) = without_test.step([measurement(0.3, 0.3, 0.0, centre=(0.4, 0.0))], PERIOD)
    assert jumped is track


def test_young_track_accepts_the_same_jump():
    # After one frame the velocity is unknown (prior 1.5 m/s), so 0.4 m in 0.1 s is plausible.
    tracker = Tracker(TrackerParams(gate_distance=1.0))
    (first,) = tracker.step([measurement(0.3, 0.3, 0.0, centre=(0.0, 0.0))], None)
    (second,) = tracker.step([measurement(0.3, 0.3, 0.0, centre=(0.4, 0.0))], PERIOD)
    assert second is first


def test_labels_stay_in_a_bounded_pool():
    tracker = Tracker(TrackerParams(max_tracks=3))
    seen = set()
    for frame in range(20):
        # Four obstacles each frame, at fresh places: tracks never match and are replaced.
        obstacles = [measurement(0.2, 0.2, 0.0, centre=(10.0 * frame, 3.0 * k)) for k in range(4)]
        assigned = tracker.step(obstacles, PERIOD if frame else None)
        assert tracker.limit_reached and assigned.count(None) == 1
        seen |= {track.id for track in tracker.tracks}
    assert seen == {0, 1, 2}


def following(t):
    """Robot pose at ``t`` [s]: 0.65 m/s along +x from the origin."""
    return (0.65 * t, 0.0, 0.0)


def slow_mover_reports(speed, params=None):
    """Speeds reported from 1 s after first sight for a circle ahead moving away at ``speed``."""
    mover = Circle((3.0, 0.0), 0.3, (speed, 0.0))
    speeds = []
    for t, result in drive([mover], duration=3.0, params=params, path=following):
        track = track_near(result, mover.centre(t))
        if t >= 1.0 - 1e-9:
            assert track is not None, f't={t}'
            speeds.append(math.hypot(track.vx, track.vy))
    return np.array(speeds)


@pytest.mark.parametrize('speed', [0.1, 0.15])
def test_slow_mover_ahead_is_reported_moving_within_one_second_of_first_sight(speed):
    # In view from the first scan; from 1 s on every report must carry its velocity.
    speeds = slow_mover_reports(speed)
    assert np.all(np.abs(speeds - speed) < 0.05)


def test_filter_test_alone_reports_a_slow_mover_static_for_many_scans():
    # The filter's velocity covariance includes the process noise (std ~0.06 m/s settled), so
    # 0.15 m/s sits at the significance threshold: what the window test fixes.
    speeds = slow_mover_reports(0.15, PerceptionParams(tracker=TrackerParams(velocity_window=0.0)))
    assert np.mean(speeds == 0.0) > 0.3


def test_a_hidden_track_does_not_take_a_background_measurement():
    # A confirmed mover hidden in the blind zone, and a measurement of a long-static obstacle
    # 0.1 m from its prediction: inside the gate, taken without the background rule, refused
    # with it (a new track starts instead), while a foreground one is still taken.
    def tracker_with_hidden_mover():
        tracker = Tracker(TrackerParams(coast_time=5.0, blind_coast_time=20.0))
        for k in range(10):
            tracker.step([measurement(0.2, 0.2, 0.0, (0.3 * 0.1 * k, 0.0))],
                         None if k == 0 else 0.1)
        (track,) = tracker.tracks
        tracker.step([], 0.1)
        track.set_hidden(True)
        return tracker, track
    nearby = measurement(0.2, 0.2, 0.0, (0.3 * 1.1 + 0.1, 0.0))
    for background, taken in ((None, True), ([True], False), ([False], True)):
        tracker, track = tracker_with_hidden_mover()
        (assigned,) = tracker.step([nearby], 0.1, background)
        assert (assigned is track) == taken


def test_the_blind_zone_hides_part_of_a_cluster_as_a_nearer_object_does():
    ranges = np.full(12, 5.0)
    ranges[4:7] = 2.0                       # the cluster: beams 4-6
    cluster = np.arange(4, 7)
    assert not is_occluded(ranges, cluster, 0.1, range_min=0.9)
    for too_close in (3, 7):                # REP-117 -inf beside either end
        beside = ranges.copy()
        beside[too_close] = -np.inf
        assert is_occluded(beside, cluster, 0.1, range_min=0.9)
    edge = ranges.copy()
    edge[5] = 0.95                          # a return within the margin of range_min
    assert is_occluded(edge, cluster, 0.1, range_min=0.9)
    assert not is_occluded(edge, cluster, 0.1, range_min=0.1)
    no_return = ranges.copy()
    no_return[[3, 7]] = np.inf              # beside it nothing at all: not hidden
    assert not is_occluded(no_return, cluster, 0.1, range_min=0.9)


def two_settled_tracks(params):
    """A tracker with static tracks at (0, 0) and (-0.5, 0), in that order."""
    tracker = Tracker(params)
    pair = [measurement(0.2, 0.2, 0.0, (0.0, 0.0)), measurement(0.2, 0.2, 0.0, (-0.5, 0.0))]
    for frame in range(10):
        tracks = tracker.step(pair, PERIOD if frame else None)
    return tracker, tracks


@pytest.mark.parametrize('unpaired_cost', [0.0, 0.5])
def test_with_an_unpaired_cost_two_far_pairs_never_replace_a_close_one(unpaired_cost):
    # The second track's obstacle is gone; a new one appears 0.9 m from the first track (1.4 m
    # from the second, beyond the 1 m gate). Pairing as many as the gates allow swaps: the
    # first track takes the new obstacle, the second the first's. With the cost of leaving
    # each unpaired the first keeps its own, the second misses, the new one starts a track.
    params = TrackerParams(gate_distance=1.0, gate_mahalanobis=0.0,
                           unpaired_cost=unpaired_cost)
    tracker, (first, second) = two_settled_tracks(params)
    own, new = tracker.step([measurement(0.2, 0.2, 0.0, (0.0, 0.0)),
                             measurement(0.2, 0.2, 0.0, (0.9, 0.0))], PERIOD)
    if unpaired_cost > 0.0:
        assert own is first and new not in (first, second)
        assert second.misses == 1
    else:
        assert (own, new) == (second, first)


@pytest.mark.parametrize('max_growth', [0.0, 0.25])
def test_a_moving_track_does_not_take_the_cluster_of_the_mover_merged_with_a_wall(max_growth):
    # A 0.2 m mover at 0.5 m/s, then one view in which DBSCAN has merged it with the wall it
    # passes: a 1 m ellipse whose centre is 0.3 m off the mover's. With the growth gate the
    # track coasts and the merged cluster starts a track of its own.
    tracker = Tracker(TrackerParams(gate_mahalanobis=0.0, gate_max_growth=max_growth))
    for frame in range(15):
        (mover,) = tracker.step([measurement(0.2, 0.2, 0.0, (0.05 * frame, 0.0))],
                                PERIOD if frame else None)
    assert mover.moving
    (merged,) = tracker.step([measurement(1.0, 0.2, 0.0, (0.75, 0.3))], PERIOD)
    if max_growth > 0.0:
        assert merged is not mover and mover.misses == 1
    else:
        assert merged is mover


@pytest.mark.parametrize('round_mover', [False, True])
def test_the_round_tracks_only_growth_gate_spares_a_track_never_fitted_as_a_circle(round_mover):
    # As above, but the gate applies only to tracks once fitted as circles: a mover seen only
    # as an ellipse (a wall fragment DBSCAN split off and rejoined) still takes the big cluster.
    tracker = Tracker(TrackerParams(gate_mahalanobis=0.0, gate_max_growth=0.25,
                                    gate_round_tracks_only=True))
    for frame in range(15):
        view = Measurement(Ellipse(0.05 * frame, 0.0, 0.2, 0.2, 0.0), round=round_mover,
                           rim_radius=0.2 if round_mover else 0.0)
        (mover,) = tracker.step([view], PERIOD if frame else None)
    assert mover.moving and (mover.rim_radius > 0.0) == round_mover
    (merged,) = tracker.step([measurement(1.0, 0.2, 0.0, (0.75, 0.3))], PERIOD)
    if round_mover:
        assert merged is not mover and mover.misses == 1
    else:
        assert merged is mover


@pytest.mark.parametrize('constant_velocity', [False, True])
def test_partly_hidden_views_after_a_turn_back_do_not_extrapolate_the_turn(constant_velocity):
    # A mover at 0.25 m/s turns back; three clear views later it is only seen partly hidden
    # (a bounding ellipse, its centre noise inflated). The acceleration of the turn is then
    # barely observed: extrapolated, the speed runs past 0.5 m/s within a second.
    tracker = Tracker(TrackerParams(gate_mahalanobis=0.0,
                                    occluded_constant_velocity=constant_velocity))
    x, speeds = 0.0, []
    for frame in range(40):
        x += (-0.25 if frame < 20 else 0.25) * PERIOD
        view = Measurement(Ellipse(x, 0.0, 0.2, 0.2, 0.0), round=False, occluded=frame >= 23)
        (track,) = tracker.step([view], PERIOD if frame else None)
        speeds.append(float(np.hypot(*track.filter.velocity)))
    if constant_velocity:
        assert max(speeds[23:]) < 0.35
    else:
        assert max(speeds[23:]) > 0.5


def movers_passing_each_other(split, gap, speed, seed=0, radius=0.25, distance=3.0):
    """Share of scans within 1 s of the meeting in which both movers are tracked.

    Two circles walk towards each other along x in lanes ``gap`` [m] apart (surface to surface)
    at ``speed`` [m/s] and meet 3 s in, ``distance`` [m] ahead of a standing robot that looks
    along the lanes (a corridor). A mover is tracked if a track (measured or coasting) is within
    0.15 m of its centre and 0.25 m/s of its velocity. ``split``: ``split_shared_clusters``.
    """
    rng = np.random.default_rng(seed)
    pipeline = PerceptionPipeline(PerceptionParams(split_shared_clusters=split))
    lane = radius + gap / 2.0
    movers = (Circle((distance - 3.0 * speed, lane), radius, (speed, 0.0)),
              Circle((distance + 3.0 * speed, -lane), radius, (-speed, 0.0)))
    tracked = []
    for step in range(60):
        t = step * PERIOD
        result = pipeline.process(render(movers, standing(t), t, rng), beam_angles(),
                                  standing(t), t, RANGE_MIN, RANGE_MAX)
        if abs(t - 3.0) <= 1.0 + 1e-9:
            tracked.append(all(
                any(math.hypot(track.x - mover.centre(t)[0], track.y - mover.centre(t)[1]) < 0.15
                    and math.hypot(track.vx - speed * np.sign(mover.velocity[0]), track.vy) < 0.25
                    for track in result.memory.tracks)
                for mover in movers))
    return float(np.mean(tracked))


@pytest.mark.parametrize('gap, speed', [(0.1, 0.3), (0.2, 0.5), (0.3, 0.5)])
def test_two_movers_passing_within_the_cluster_radius_stay_two_tracks_with_split_clusters(
        gap, speed):
    # While they pass DBSCAN (eps 0.5 m) joins them: without the split the merged cluster gets
    # a track of its own, static between the two lanes, which stays behind after they part.
    assert movers_passing_each_other(False, gap, speed) <= 0.8
    assert movers_passing_each_other(True, gap, speed) >= 0.95


def movers_side_by_side(split, gap, seed=0, radius=0.25, speed=0.4):
    """Share of scans from 1 s on in which both movers are tracked.

    Two circles walk side by side, ``gap`` [m] apart (surface to surface), towards a standing
    robot, from 4.5 m to 1.7 m ahead of it; tracked as in :func:`movers_passing_each_other`.
    ``split``: ``split_round_parts``.
    """
    rng = np.random.default_rng(seed)
    pipeline = PerceptionPipeline(PerceptionParams(split_round_parts=split))
    lane = radius + gap / 2.0
    movers = tuple(Circle((4.5, side * lane), radius, (-speed, 0.0)) for side in (-1, 1))
    tracked = []
    for step in range(70):
        t = step * PERIOD
        result = pipeline.process(render(movers, standing(t), t, rng), beam_angles(),
                                  standing(t), t, RANGE_MIN, RANGE_MAX)
        if t >= 1.0:
            tracked.append(all(
                any(math.hypot(track.x - mover.centre(t)[0], track.y - mover.centre(t)[1]) < 0.15
                    and math.hypot(track.vx + speed, track.vy) < 0.25
                    for track in result.memory.tracks)
                for mover in movers))
    return float(np.mean(tracked))


@pytest.mark.parametrize('gap', [0.25, 0.4])
def test_two_movers_side_by_side_within_the_cluster_radius_are_two_tracks_with_round_parts(gap):
    # DBSCAN (eps 0.5 m) joins them from the first scan, so no two tracks ever claim the
    # cluster and split_shared_clusters cannot part them: one ellipse between them.
    assert movers_side_by_side(False, gap) <= 0.1
    assert movers_side_by_side(True, gap) >= 0.9


def test_peak_speed_is_the_fastest_estimate_of_the_last_views_however_long_unseen():
    tracker = Tracker(TrackerParams(coast_time=5.0))
    # 0.5 m/s for 2 s, then stopping over 1 s, then unseen (coasting) for 2 s.
    x = 0.0
    for frame in range(30):
        x += PERIOD * (0.5 if frame < 20 else 0.5 * (30 - frame) / 10)
        (track,) = tracker.step([measurement(0.3, 0.3, 0.0, centre=(x, 0.0))],
                                PERIOD if frame else None)
    for _ in range(20):
        tracker.step([], PERIOD)
    assert track.unseen_time == pytest.approx(2.0)
    speed = math.hypot(*track.filter.velocity)
    assert track.peak_speed(1.0) > speed + 0.2
    assert track.peak_speed(1.0) == pytest.approx(max(s for t, s in track.speeds if t >= 1.9))
    assert track.peak_speed(3.0) >= track.peak_speed(1.0)


def slide(params, shape, along, across, frames=20):
    """Track one non-round ellipse ``shape`` (a, b, theta) whose centre moves by ``along`` and
    ``across`` its major axis [m/s]; return the last estimate."""
    tracker = Tracker(params)
    a, b, theta = shape
    axis = np.array([math.cos(theta), math.sin(theta)])
    normal = np.array([-axis[1], axis[0]])
    for frame in range(frames):
        centre = frame * PERIOD * (along * axis + across * normal)
        tracker.step([measurement(a, b, theta, centre)], PERIOD if frame else None)
    (track,) = tracker.tracks
    return track, tracker.estimate(track)


WALL_PIECE = (0.8, 0.1, 0.6)


@pytest.mark.parametrize('elongation', [0.0, 3.0])
def test_a_wall_piece_sliding_along_itself_is_static_with_the_axial_rule(elongation):
    track, estimate = slide(TrackerParams(axial_velocity_elongation=elongation), WALL_PIECE,
                            along=0.5, across=0.0)
    if elongation:
        assert not track.moving and estimate.vx == estimate.vy == 0.0
    else:
        assert track.moving and math.hypot(estimate.vx, estimate.vy) > 0.4


def test_only_the_motion_across_a_wall_piece_is_reported_with_the_axial_rule():
    _, estimate = slide(TrackerParams(axial_velocity_elongation=3.0), WALL_PIECE,
                        along=0.4, across=0.3)
    theta = WALL_PIECE[2]
    velocity = np.array([estimate.vx, estimate.vy])
    assert velocity @ [math.cos(theta), math.sin(theta)] == pytest.approx(0.0, abs=1e-12)
    assert velocity @ [-math.sin(theta), math.cos(theta)] == pytest.approx(0.3, abs=0.05)


@pytest.mark.parametrize('shape', [(0.25, 0.2, 0.6), (0.8, 0.3, 0.6)])
def test_the_axial_rule_spares_tracks_shorter_than_the_elongation(shape):
    # a < 3 b: a compact obstacle (a person, a box end-on), whose centre moves with it.
    track, estimate = slide(TrackerParams(axial_velocity_elongation=3.0), shape,
                            along=0.5, across=0.0)
    assert track.moving and track.observable_direction is None
    assert math.hypot(estimate.vx, estimate.vy) > 0.4


def door_walls(half_width, thickness=0.15):
    """Two 2.1-2.5 m walls along y = 0 with a door of ``2 * half_width`` [m] at x = 0."""
    walls = []
    for side in (-1.0, 1.0):
        near, far = side * half_width, side * 2.5
        walls += [Wall((near, 0.0), (far, 0.0)), Wall((near, thickness), (far, thickness)),
                  Wall((near, 0.0), (near, thickness))]
    return walls


def through_the_door(t):
    """Robot pose at ``t`` [s]: 0.6 m/s along +y through the door at x = 0, weaving."""
    return (0.15 * math.sin(1.3 * t), -3.0 + 0.6 * t, math.pi / 2)


def test_wall_pieces_seen_through_a_door_move_much_less_with_the_axial_rule():
    # Approaching and crossing a 0.8 m door, the visible parts of the walls change from scan to
    # scan and their bounding-ellipse centres slide along them: the published tracker reported
    # pieces moving at up to 3.8 m/s (measured). Left with the rule: the view from inside the
    # door, where the visible face of a wall changes side (0.75 m/s across it, measured).
    reports = {}
    for elongation in (0.0, 3.0):
        params = PerceptionParams(tracker=TrackerParams(axial_velocity_elongation=elongation))
        reports[elongation] = np.array([
            math.hypot(track.vx, track.vy)
            for _, result in drive(door_walls(0.4), 10.0, params=params, path=through_the_door)
            for track in result.tracks])
    assert reports[0.0].size > 100 and reports[3.0].size > 100
    assert reports[0.0].max() > 2.0 and reports[3.0].max() < 1.0
    assert np.mean(reports[3.0] > 0.1) < 0.5 * np.mean(reports[0.0] > 0.1)

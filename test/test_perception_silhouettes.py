"""Silhouettes of too-close beams: the runs, and the centre of the circle that casts one."""

import math

import numpy as np
import pytest

from dlgp_cbf_ros.perception.memory import FreeSpace
from dlgp_cbf_ros.perception.silhouettes import (cut_silhouette_centre,
                                                 round_silhouette_centre, too_close_runs)
from perception_scenes import ANGLE_INCREMENT, beam_angles, Circle, RANGE_MAX, render

RANGE_MIN = 0.9


def runs_of(ranges, angles, yaw):
    """The too-close runs of a scan taken at heading ``yaw`` [rad] from the origin."""
    return too_close_runs(FreeSpace(ranges, angles, (0.0, 0.0, yaw), RANGE_MIN, RANGE_MAX))


def blinded_scan(circles, pose=(0.0, 0.0, 0.0)):
    """Noise-free ranges with every return nearer than RANGE_MIN read as -inf (REP-117)."""
    ranges = render(circles, pose, 0.0, np.random.default_rng(0), noise=0.0)
    ranges[ranges < RANGE_MIN] = -np.inf
    return ranges


@pytest.mark.parametrize('centre, radius', [((0.5, 0.3), 0.2), ((-0.2, -0.6), 0.15),
                                            ((0.0, 0.7), 0.1), ((0.45, 0.0), 0.3)])
@pytest.mark.parametrize('yaw', [0.0, 2.0])
def test_a_run_of_too_close_beams_gives_the_centre_of_the_circle_that_casts_it(
        centre, radius, yaw):
    pose = (1.0, -2.0, yaw)
    world_centre = np.add(pose[:2], centre)
    runs = runs_of(blinded_scan([Circle(tuple(world_centre), radius)], pose), beam_angles(),
                   yaw)
    assert len(runs.bearings) == 1
    assert np.all(np.isposinf(runs.edge_ranges))
    found, covariance, distance = round_silhouette_centre(
        np.array(pose[:2]), runs.bearings[0], runs.half_widths[0], radius, 0.0,
        runs.increment)
    assert distance == pytest.approx(math.hypot(*centre), abs=0.01)
    error = found - world_centre
    # Within 4 standard deviations of the edges' quantisation, and within 1 cm.
    assert error @ np.linalg.solve(covariance, error) < 16.0
    assert math.hypot(*error) < 0.01


def test_the_radius_uncertainty_widens_the_centre_along_the_line_of_sight_only():
    centre, tight, _ = round_silhouette_centre(np.zeros(2), 0.0, 0.4, 0.2, 0.0, ANGLE_INCREMENT)
    same, loose, distance = round_silhouette_centre(np.zeros(2), 0.0, 0.4, 0.2, 0.02,
                                                    ANGLE_INCREMENT)
    assert np.array_equal(centre, same)
    assert loose[0, 0] - tight[0, 0] == pytest.approx((distance / 0.2 * 0.02) ** 2)
    assert loose[1, 1] == pytest.approx(tight[1, 1])


def test_a_run_across_the_start_of_a_full_turn_is_one_run():
    # The first beam points at -pi: a circle behind the sensor spans both ends of the scan.
    runs = runs_of(blinded_scan([Circle((-0.5, 0.0), 0.2)]), beam_angles(), 0.0)
    assert len(runs.bearings) == 1
    assert math.cos(runs.bearings[0]) == pytest.approx(-1.0)
    assert runs.half_widths[0] == pytest.approx(math.asin(0.2 / 0.5), abs=ANGLE_INCREMENT)


def test_a_clockwise_scan_gives_the_same_runs():
    ranges = blinded_scan([Circle((0.3, 0.4), 0.2), Circle((-0.4, -0.3), 0.1)])
    forward = runs_of(ranges, beam_angles(), 0.5)
    backward = runs_of(ranges[::-1], beam_angles()[::-1], 0.5)
    assert len(forward.bearings) == 2
    order = np.argsort(np.mod(backward.bearings, 2 * math.pi))
    assert np.allclose(np.mod(forward.bearings, 2 * math.pi)[np.argsort(
        np.mod(forward.bearings, 2 * math.pi))], np.mod(backward.bearings, 2 * math.pi)[order])
    assert np.allclose(np.sort(forward.half_widths), np.sort(backward.half_widths))


def test_a_run_at_an_end_of_a_partial_scan_has_no_edge_and_is_left_out():
    ranges = blinded_scan([Circle((0.5, 0.0), 0.2), Circle((0.0, 0.5), 0.2)])
    angles = beam_angles()
    # A 90 degree field of view from -45 degrees: the first circle is inside, the second
    # (at 90 degrees) outside it; then one that ends inside the first circle's silhouette.
    inside = (angles >= -math.pi / 4) & (angles < math.pi / 4)
    assert len(runs_of(ranges[inside], angles[inside], 0.0).bearings) == 1
    cut = (angles >= -math.pi / 4) & (angles < 0.1)
    assert len(runs_of(ranges[cut], angles[cut], 0.0).bearings) == 0


def test_edge_beams_report_what_the_sensor_saw_beside_the_silhouette():
    ranges = blinded_scan([Circle((0.5, 0.0), 0.2), Circle((2.0, 0.0), 1.0)])
    runs = runs_of(ranges, beam_angles(), 0.0)
    assert len(runs.bearings) == 1
    assert np.all(np.isfinite(runs.edge_ranges)) and np.all(runs.edge_ranges > 1.0)
    ranges[np.flatnonzero(np.isneginf(ranges))[0] - 1] = np.nan
    assert np.isnan(runs_of(ranges, beam_angles(), 0.0).edge_ranges).sum() == 1


@pytest.mark.parametrize('fill', [-np.inf, np.inf])
def test_no_run_when_every_beam_or_none_is_too_close(fill):
    ranges = np.full(len(beam_angles()), fill)
    assert len(runs_of(ranges, beam_angles(), 0.0).bearings) == 0
    assert len(runs_of(ranges[:2], beam_angles()[:2], 0.0).bearings) == 0


def test_a_run_too_wide_for_the_circle_gives_no_centre():
    centre, covariance, distance = round_silhouette_centre(np.zeros(2), 0.0, 0.5 * math.pi,
                                                           0.2, 0.01, ANGLE_INCREMENT)
    assert distance == math.inf and np.all(np.isnan(centre)) and np.all(np.isnan(covariance))


@pytest.mark.parametrize('centre, radius', [((0.9, 0.35), 0.2), ((0.0, -1.0), 0.25),
                                            ((1.0, 0.0), 0.2), ((-0.9, 0.45), 0.15)])
@pytest.mark.parametrize('yaw', [0.0, 2.0])
def test_a_run_cut_by_the_circles_own_returns_gives_its_centre(centre, radius, yaw):
    pose = (1.0, -2.0, yaw)
    world_centre = np.add(pose[:2], centre)
    runs = runs_of(blinded_scan([Circle(tuple(world_centre), radius)], pose), beam_angles(),
                   yaw)
    assert len(runs.bearings) == 1
    edges = runs.edge_ranges[0]
    assert np.all(np.isfinite(edges)) and np.all(edges >= RANGE_MIN)
    # Taken as the whole silhouette, the run's edges would end inside its circle: rejected.
    _, _, whole = round_silhouette_centre(np.array(pose[:2]), runs.bearings[0],
                                          runs.half_widths[0], radius, 0.0, runs.increment)
    assert np.all(edges < whole + radius)
    found, covariance, distance = cut_silhouette_centre(
        np.array(pose[:2]), runs.bearings[0], runs.half_widths[0], edges, RANGE_MIN, radius,
        0.005, runs.increment)
    error = found - world_centre
    assert math.hypot(*error) < 0.01
    assert error @ np.linalg.solve(covariance, error) < 16.0
    assert distance == pytest.approx(math.hypot(*centre), abs=0.01)


def test_a_run_with_an_edge_beyond_or_short_of_the_circle_gives_no_cut_centre():
    # A circle wholly inside range_min beside a far wall: the edges return from 3 m and from
    # nowhere, or one is NaN; and two returns farther apart than the circle's diameter.
    runs = runs_of(blinded_scan([Circle((0.5, 0.3), 0.2)]), beam_angles(), 0.0)
    for edges in ([3.0, math.inf], [math.nan, 1.0], [3.0, 3.0], [0.5, 1.0]):
        _, _, distance = cut_silhouette_centre(np.zeros(2), runs.bearings[0],
                                               runs.half_widths[0], np.array(edges), RANGE_MIN,
                                               0.2, 0.02, runs.increment)
        assert distance == math.inf


def test_a_cut_centres_uncertainty_grows_with_the_range_noise_most_along_the_line_of_sight():
    runs = runs_of(blinded_scan([Circle((1.0, 0.0), 0.2)]), beam_angles(), 0.0)
    args = (np.zeros(2), runs.bearings[0], runs.half_widths[0], runs.edge_ranges[0], RANGE_MIN,
            0.2)
    centre, tight, _ = cut_silhouette_centre(*args, 0.001, runs.increment)
    same, loose, _ = cut_silhouette_centre(*args, 0.002, runs.increment)
    assert np.array_equal(centre, same)
    assert np.all(np.linalg.eigvalsh(loose - tight) > 0.0)
    assert loose[0, 0] > loose[1, 1]

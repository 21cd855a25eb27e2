"""Phantoms of too-close beams that no held cell explains (perception/phantoms.py)."""

from dataclasses import replace
import math

import numpy as np
import pytest

from dlgp_cbf_ros.perception.grid import robot_centred_geometry
from dlgp_cbf_ros.perception.memory import FreeSpace, MemoryParams
from dlgp_cbf_ros.perception.phantoms import phantom_points, unexplained_too_close
from dlgp_cbf_ros.perception.pipeline import PerceptionParams, PerceptionPipeline
from perception_scenes import beam_angles, Circle, RANGE_MAX, render

VLP16_RANGE_MIN = 0.9
CELL_DISC = 0.1 / math.sqrt(2.0)   # radius of a 0.1 m cell's disc [m]
PHANTOM_DISTANCE = 0.224           # footprint 0.124 m + clearance 0.1 m


def scan_with_too_close_sector(half_width=0.2, fill=-math.inf):
    """A full-turn scan whose beams within ``half_width`` [rad] of bearing 0 read ``fill``."""
    angles = beam_angles()
    ranges = np.full(len(angles), math.inf)
    ranges[np.abs(angles) < half_width] = fill
    return ranges, angles


def free_space(ranges, angles, pose=(0.0, 0.0, 0.0)):
    return FreeSpace(ranges, angles, pose, VLP16_RANGE_MIN, RANGE_MAX)


def test_too_close_beams_through_no_held_cell_give_phantoms_at_the_phantom_distance():
    ranges, angles = scan_with_too_close_sector()
    space = free_space(ranges, angles)
    unexplained = unexplained_too_close(space, np.zeros((0, 2)), CELL_DISC)
    assert np.array_equal(unexplained, np.isneginf(ranges))
    geometry = robot_centred_geometry((0.0, 0.0), 0.1, 12.0)
    points = phantom_points(space, unexplained, PHANTOM_DISTANCE, geometry)
    # One point per cell the 0.4 rad arc at 0.224 m crosses, each on a too-close bearing.
    rows, cols, _ = geometry.cell_of(points)
    assert len(points) == len(np.unique(rows * geometry.width + cols)) >= 2
    np.testing.assert_allclose(np.hypot(*points.T), PHANTOM_DISTANCE)
    assert np.all(np.abs(np.arctan2(points[:, 1], points[:, 0])) < 0.2)


def test_a_held_cell_inside_the_minimum_range_explains_the_beams_through_it_only():
    ranges, angles = scan_with_too_close_sector()
    space = free_space(ranges, angles)
    unexplained = unexplained_too_close(space, np.array([[0.5, 0.0]]), CELL_DISC)
    # The cell's disc spans asin(0.0707 / 0.5) = 0.142 rad either side of bearing 0.
    spread = math.asin(CELL_DISC / 0.5)
    inside = np.abs(angles) < spread - space.increment
    outside = np.isneginf(ranges) & (np.abs(angles) > spread + space.increment)
    assert not unexplained[inside].any()
    assert unexplained[outside].all()


def test_a_held_cell_beyond_the_minimum_range_explains_no_too_close_beam():
    # Whatever is nearer than 0.9 m on those bearings is not the cell 1.5 m away.
    ranges, angles = scan_with_too_close_sector()
    unexplained = unexplained_too_close(free_space(ranges, angles), np.array([[1.5, 0.0]]),
                                        CELL_DISC)
    assert np.array_equal(unexplained, np.isneginf(ranges))


@pytest.mark.parametrize('fill', [math.inf, math.nan, 0.5])
def test_a_driver_that_drops_too_close_returns_gives_no_phantom(fill):
    ranges, angles = scan_with_too_close_sector(fill=fill)
    assert not unexplained_too_close(free_space(ranges, angles), np.zeros((0, 2)),
                                     CELL_DISC).any()


def pipeline_params(phantoms):
    params = PerceptionParams()
    return replace(params, memory=replace(params.memory or MemoryParams(),
                                          too_close_phantoms=phantoms))


def scans_of_a_mover_appearing_inside_the_blind_zone(phantoms):
    """A robot at rest; a cylinder that was never seen appears 0.6 m ahead and stays.

    Its returns are nearer than the 0.9 m minimum range, so the scan reads -inf on its bearings
    and the memory holds nothing there.
    """
    pipeline = PerceptionPipeline(pipeline_params(phantoms))
    rng = np.random.default_rng(0)
    pose = (1.0, 2.0, 0.5)
    ahead = (pose[0] + 0.8 * math.cos(pose[2]), pose[1] + 0.8 * math.sin(pose[2]))
    results = []
    for k in range(5):
        shapes = [Circle(ahead, 0.2)] if k >= 2 else []
        ranges = render(shapes, pose, 0.1 * k, rng)
        ranges[ranges < VLP16_RANGE_MIN] = -math.inf
        results.append(pipeline.process(ranges, beam_angles(), pose, 0.1 * k, VLP16_RANGE_MIN,
                                        RANGE_MAX))
    return pose, results


def test_an_obstacle_first_met_inside_the_blind_zone_gets_phantoms_towards_it():
    pose, results = scans_of_a_mover_appearing_inside_the_blind_zone(phantoms=True)
    assert len(results[1].memory.phantom_points) == 0
    last = results[-1]
    phantoms = last.memory.phantom_points
    assert last.status.phantom_points == len(phantoms) >= 2
    offsets = phantoms - np.asarray(pose[:2])
    np.testing.assert_allclose(np.hypot(*offsets.T), PHANTOM_DISTANCE, atol=1e-9)
    bearing_error = np.angle(np.exp(1j * (np.arctan2(offsets[:, 1], offsets[:, 0]) - pose[2])))
    assert np.all(np.abs(bearing_error) < math.asin(0.2 / 0.8) + 0.01)
    # Not remembered: the memory grid and its cells hold nothing there.
    assert len(last.memory.cell_centres) == 0 and not last.memory.grid.any()


def test_without_the_option_an_obstacle_first_met_in_the_blind_zone_is_not_there():
    _, results = scans_of_a_mover_appearing_inside_the_blind_zone(phantoms=False)
    last = results[-1]
    assert len(last.memory.phantom_points) == 0 and last.status.phantom_points == 0
    assert len(last.memory.cell_centres) == 0

"""Unobserved space: what a scan proves free, the frontier behind obstacles, odom-fixed cells."""

import math

import numpy as np
import pytest

from dlgp_cbf_ros.perception.grid import occupy, robot_centred_geometry
from dlgp_cbf_ros.perception.memory import FreeSpace
from dlgp_cbf_ros.perception.unobserved import ObservedSpace
from dlgp_cbf_ros.sim.world import world_from_dict

RESOLUTION = 0.1
GRID_SIZE = 12.0


def scan_free_space(make_sim, obstacles, pose=(0.0, 0.0, 0.0), range_min=None):
    sensor = {'type': 'vlp16'} if range_min is None else {'type': 'vlp16', 'range_min': range_min}
    sim = make_sim(world_from_dict({
        'name': 'unobserved', 'robot': {'model': 'burger', 'preset': 'paper',
                                        'start': list(pose)},
        'goal': [9.0, 0.0], 'sensor': sensor, 'obstacles': obstacles}))
    scan = sim.scan()
    return FreeSpace(scan.ranges, scan.angles, sim.pose, scan.range_min, scan.range_max)


def test_open_space_is_observed_everywhere_and_has_no_frontier(make_sim):
    space = ObservedSpace()
    free = scan_free_space(make_sim, [])
    cells = space.update(robot_centred_geometry((0.0, 0.0), RESOLUTION, GRID_SIZE), free,
                         np.zeros(0, dtype=np.int64))
    assert len(cells) == 0
    geometry = space.geometry
    centres = geometry.centres(np.arange(geometry.width * geometry.height))
    near = np.hypot(*centres.T) <= space.observe_radius - RESOLUTION
    assert space.observed.ravel()[near].all()


def seen_cells(free, geometry):
    """Cells of the valid returns of the scan behind ``free`` (sensor at the odom origin)."""
    angles = free.start + free.increment * np.arange(free.count)
    returned = free.returned > 0.0
    points = np.column_stack([free.returned * np.cos(angles),
                              free.returned * np.sin(angles)])[returned] + free.sensor_xy
    return occupy(points, geometry).cells


def test_frontier_is_the_unseen_side_beside_an_obstacle_seen_from_one_side(make_sim):
    space = ObservedSpace()
    post = {'name': 'post', 'shape': 'cylinder', 'radius': 0.3, 'position': [1.2, 0.0]}
    free = scan_free_space(make_sim, [post], range_min=0.1)
    geometry = robot_centred_geometry((0.0, 0.0), RESOLUTION, GRID_SIZE)
    seen = seen_cells(free, geometry)
    cells = space.update(geometry, free, seen)
    points = space.geometry.centres(cells)
    assert len(points) > 0 and not np.isin(cells, seen).any()
    # Every frontier cell is in the post's shadow, beyond its near rim, within its bearing,
    # and touches a cell seen occupied.
    assert np.all(np.hypot(*points.T) > 0.9 - RESOLUTION)
    assert np.all(np.abs(np.arctan2(points[:, 1], points[:, 0]))
                  <= math.asin(0.3 / 1.2) + RESOLUTION / 0.9)
    seen_points = geometry.centres(seen)
    nearest = np.min(np.hypot(*(points[:, None, :] - seen_points[None, :, :]).T), axis=0)
    assert np.all(nearest <= math.sqrt(2.0) * RESOLUTION + 1e-9)
    # Nothing is reported beside an obstacle nobody reported.
    assert len(ObservedSpace().update(geometry, free, np.zeros(0, dtype=np.int64))) == 0


def test_blind_zone_only_reports_the_frontier_the_lidar_can_no_longer_reach(make_sim):
    post = {'name': 'post', 'shape': 'cylinder', 'radius': 0.3, 'position': [1.2, 0.0]}
    geometry = robot_centred_geometry((0.0, 0.0), RESOLUTION, GRID_SIZE)
    seen_from_afar = scan_free_space(make_sim, [post], range_min=0.1)
    seen = seen_cells(seen_from_afar, geometry)
    # Then 0.1 m nearer with the VLP-16's 0.9 m minimum range: its near rim is in the blind zone.
    near = scan_free_space(make_sim, [post], pose=(0.1, 0.0, 0.0))
    reported = {}
    for blind_zone_only in (False, True):
        space = ObservedSpace(blind_zone_only=blind_zone_only)
        space.update(geometry, seen_from_afar, seen)
        reported[blind_zone_only] = space.update(geometry, near, seen)
    distance = np.hypot(*(geometry.centres(reported[False]) - near.sensor_xy).T)
    blind_zone = near.range_min + RESOLUTION / math.sqrt(2.0)
    assert np.any(distance > blind_zone) and np.any(distance <= blind_zone)
    np.testing.assert_array_equal(reported[True], reported[False][distance <= blind_zone])
    # From afar, with a 0.1 m minimum range, the frontier is all beyond the blind zone.
    space = ObservedSpace(blind_zone_only=True)
    assert len(space.update(geometry, seen_from_afar, seen)) == 0


def test_observed_cells_stay_fixed_in_odom_when_the_grid_moves(make_sim):
    space = ObservedSpace()
    post = {'name': 'post', 'shape': 'cylinder', 'radius': 0.3, 'position': [1.2, 0.0]}
    space.update(robot_centred_geometry((0.0, 0.0), RESOLUTION, GRID_SIZE),
                 scan_free_space(make_sim, [post], range_min=0.1), np.zeros(0, dtype=np.int64))
    before = space.geometry.centres(np.flatnonzero(space.observed.ravel()))
    # The grid moves 5 cells along x and 3 along y: what was observed stays observed, at the
    # same odom positions.
    space.update(robot_centred_geometry((0.5, 0.3), RESOLUTION, GRID_SIZE),
                 scan_free_space(make_sim, [post], pose=(0.5, 0.3, 0.0), range_min=0.1),
                 np.zeros(0, dtype=np.int64))
    after = {tuple(np.round(c, 6)) for c in
             space.geometry.centres(np.flatnonzero(space.observed.ravel()))}
    assert {tuple(np.round(c, 6)) for c in before} <= after


def test_blind_zone_at_the_first_scan_counts_as_observed(make_sim):
    space = ObservedSpace()
    free = scan_free_space(make_sim, [])     # VLP-16 default: 0.9 m minimum range
    space.update(robot_centred_geometry((0.0, 0.0), RESOLUTION, GRID_SIZE), free,
                 np.zeros(0, dtype=np.int64))
    geometry = space.geometry
    centres = geometry.centres(np.arange(geometry.width * geometry.height))
    assert space.observed.ravel()[np.hypot(*centres.T) <= 0.9].all()


def test_radii_must_be_ordered():
    with pytest.raises(ValueError, match='report_radius'):
        ObservedSpace(observe_radius=1.0, report_radius=2.0)


def test_pipeline_reports_the_unseen_side_as_lowest_trust_cells_only_with_the_option(make_sim):
    from dlgp_cbf_ros.perception.memory import MemoryParams
    from dlgp_cbf_ros.perception.pipeline import PerceptionParams, PerceptionPipeline
    post = {'name': 'post', 'shape': 'cylinder', 'radius': 0.3, 'position': [1.2, 0.0]}
    sim = make_sim(world_from_dict({
        'name': 'unobserved', 'robot': {'model': 'burger', 'preset': 'paper', 'start': [0, 0, 0]},
        'goal': [9.0, 0.0], 'sensor': {'type': 'vlp16', 'range_min': 0.1},
        'obstacles': [post]}))
    scan = sim.scan()
    values = {}
    for option in (False, True):
        pipeline = PerceptionPipeline(PerceptionParams(
            memory=MemoryParams(unobserved_frontier=option)))
        result = pipeline.process(scan.ranges, scan.angles, sim.pose, scan.stamp,
                                  scan.range_min, scan.range_max)
        values[option] = result.memory
    assert not np.any(values[False].cell_values == 50)
    frontier = values[True].cell_values == 50
    assert np.any(frontier)
    # The same seen cells, plus the frontier ones behind the post's visible rim.
    assert np.sum(~frontier) == len(values[False].cell_values)
    points = values[True].cell_points[frontier]
    assert np.all(np.hypot(*(points - post['position']).T) <= 0.3 + 2 * RESOLUTION)
    assert np.all(points[:, 0] > 0.9 - RESOLUTION)     # from the visible rim on
    assert np.all(values[True].cell_velocities[frontier] == 0.0)

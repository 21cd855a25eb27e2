"""Scan projection (REP-117, frames) and grid conventions against hand-computed cells."""

import math

import numpy as np
import pytest

from dlgp_cbf_ros.perception.grid import GridGeometry, occupy, robot_centred_geometry
from dlgp_cbf_ros.perception.scan_projection import scan_endpoints


def test_rep117_special_values_and_out_of_range_returns_are_dropped():
    ranges = [1.0, math.inf, -math.inf, math.nan, 0.05, 31.0, 2.0]
    angles = np.zeros(len(ranges))
    endpoints = scan_endpoints(ranges, angles, (0.0, 0.0, 0.0), 0.1, 30.0)
    assert endpoints.points.tolist() == [[1.0, 0.0], [2.0, 0.0]]
    assert endpoints.dropped == 5


def test_endpoints_use_robot_pose_and_lidar_offset():
    # Robot at (1, 2) facing +y; LiDAR 0.5 m ahead of base_footprint, turned left by 90 deg.
    endpoints = scan_endpoints([1.0], [0.0], (1.0, 2.0, math.pi / 2), 0.0, 10.0,
                               scan_offset=(0.5, 0.0, math.pi / 2))
    assert endpoints.sensor_xy == pytest.approx([1.0, 2.5])
    assert endpoints.points[0] == pytest.approx([0.0, 2.5])


@pytest.mark.parametrize('ranges, angles, pose', [
    ([1.0, 2.0], [0.0], (0.0, 0.0, 0.0)),
    ([1.0], [math.nan], (0.0, 0.0, 0.0)),
    ([1.0], [0.0], (0.0, math.inf, 0.0)),
])
def test_malformed_scans_are_rejected(ranges, angles, pose):
    with pytest.raises(ValueError):
        scan_endpoints(ranges, angles, pose, 0.0, 10.0)


def test_grid_is_robot_centred_on_the_odom_lattice():
    geometry = robot_centred_geometry((0.23, -0.41), resolution=0.1, size=1.0)
    # Robot cell centre lattice index (2, -4); five cells on each side.
    assert geometry.width == geometry.height == 10
    assert geometry.origin_x == pytest.approx(-0.3)
    assert geometry.origin_y == pytest.approx(-0.9)


def test_cells_are_row_major_from_the_bottom_left_corner():
    geometry = GridGeometry(0.1, -0.3, -0.9, 10, 10)
    points = np.array([
        [-0.25, -0.85],    # cell (row 0, col 0) -> flat 0
        [0.65, -0.85],     # row 0, col 9 -> flat 9
        [-0.25, 0.05],     # row 9, col 0 -> flat 90
        [0.02, -0.51],     # col floor(0.32/0.1)=3, row floor(0.39/0.1)=3 -> flat 33
        [0.02, -0.52],     # same cell again: one occupied cell, two endpoints
        [0.75, 0.0],       # outside (col 10)
    ])
    occupancy = occupy(points, geometry)
    assert occupancy.cells.tolist() == [0, 9, 33, 90]
    assert occupancy.centres == pytest.approx(np.array(
        [[-0.25, -0.85], [0.65, -0.85], [0.05, -0.55], [-0.25, 0.05]]))
    assert occupancy.point_cell.tolist() == [0, 1, 3, 2, 2, -1]
    grid = occupancy.as_array()
    assert grid.shape == (10, 10) and grid.sum() == 4
    assert grid[0, 0] == grid[0, 9] == grid[9, 0] == grid[3, 3] == 1


@pytest.mark.parametrize('eps, min_samples', [(0.0, 4), (-0.5, 4), (float('nan'), 4),
                                              (0.5, 0), (0.5, 2.5)])
def test_clustering_rejects_a_bad_neighbourhood_with_value_error(eps, min_samples):
    from dlgp_cbf_ros.perception.clustering import cluster_cells
    with pytest.raises(ValueError, match='DBSCAN needs'):
        cluster_cells(np.zeros((3, 2)), eps, min_samples, 3.0, 500, (-1.0, -1.0, 1.0, 1.0))

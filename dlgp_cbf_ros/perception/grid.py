"""Robot-centred obstacle grid M_o, axis-aligned with ``odom`` (paper section III-A).

Conventions (those of ``nav_msgs/OccupancyGrid``): cell ``(row, col)`` covers
``[origin_x + col * res, origin_x + (col + 1) * res) x [origin_y + row * res, ...)``, so the
origin is the bottom-left corner of cell (0, 0), columns run along +x, rows along +y and the flat
index is ``row * width + col`` (row-major). The origin snaps to a fixed lattice of the odom frame
(a multiple of the resolution), so a static obstacle keeps its cells while the robot moves; the
robot is then within half a cell of the grid centre.
"""

from dataclasses import dataclass
import math

import numpy as np


@dataclass(frozen=True)
class GridGeometry:
    """Placement of the grid in ``odom``.

    Attributes
    ----------
    resolution : float
        Cell edge [m].
    origin_x, origin_y : float
        Bottom-left corner of cell (0, 0) in ``odom`` [m].
    width, height : int
        Number of columns (along x) and rows (along y).
    """

    resolution: float
    origin_x: float
    origin_y: float
    width: int
    height: int

    def cell_of(self, points):
        """Return ``(rows, cols, inside)`` of points (N, 2) [m]; ``inside`` is a bool mask."""
        cols = np.floor((points[:, 0] - self.origin_x) / self.resolution).astype(np.int64)
        rows = np.floor((points[:, 1] - self.origin_y) / self.resolution).astype(np.int64)
        inside = (cols >= 0) & (cols < self.width) & (rows >= 0) & (rows < self.height)
        return rows, cols, inside

    def centres(self, flat_indices):
        """Return the (N, 2) centres [m] of the cells with the given row-major flat indices."""
        rows, cols = np.divmod(np.asarray(flat_indices, dtype=np.int64), self.width)
        return np.column_stack([self.origin_x + (cols + 0.5) * self.resolution,
                                self.origin_y + (rows + 0.5) * self.resolution])


def robot_centred_geometry(robot_xy, resolution, size):
    """Grid of about ``size`` x ``size`` metres around the robot, on the odom lattice.

    Parameters
    ----------
    robot_xy : array_like, shape (2,)
        Robot position in ``odom`` [m].
    resolution : float
        Cell edge [m], > 0.
    size : float
        Edge length of the square grid [m]; rounded to an even number of cells.

    Returns
    -------
    GridGeometry
    """
    if not (resolution > 0.0 and size >= 2.0 * resolution):
        raise ValueError(f'need resolution > 0 and size >= 2 resolution ({resolution}, {size})')
    half = max(1, int(round(size / (2.0 * resolution))))
    centre_col = math.floor(robot_xy[0] / resolution + 0.5)
    centre_row = math.floor(robot_xy[1] / resolution + 0.5)
    return GridGeometry(float(resolution), (centre_col - half) * resolution,
                        (centre_row - half) * resolution, 2 * half, 2 * half)


@dataclass(frozen=True)
class Occupancy:
    """Cells hit by at least one endpoint this step.

    Attributes
    ----------
    geometry : GridGeometry
    cells : numpy.ndarray, shape (N,), int64
        Sorted row-major flat indices of occupied cells.
    centres : numpy.ndarray, shape (N, 2)
        Their centres in ``odom`` [m].
    mean_returns : numpy.ndarray, shape (N, 2)
        The mean of the endpoints that fell in each cell [m]: on the surface to within the range
        noise, where a centre can be up to half a cell off it.
    point_cell : numpy.ndarray, shape (M,), int64
        For each input endpoint, the position in ``cells`` of its cell, or -1 outside the grid.
    """

    geometry: GridGeometry
    cells: np.ndarray
    centres: np.ndarray
    mean_returns: np.ndarray
    point_cell: np.ndarray

    def as_array(self):
        """Return M_o as a (height, width) uint8 array, 1 = occupied (row = y index)."""
        grid = np.zeros(self.geometry.height * self.geometry.width, dtype=np.uint8)
        grid[self.cells] = 1
        return grid.reshape(self.geometry.height, self.geometry.width)


def occupy(points, geometry):
    """Mark the cells hit by ``points`` (N, 2) [m] in ``odom``; endpoints outside are ignored."""
    rows, cols, inside = geometry.cell_of(points)
    flat = rows[inside] * geometry.width + cols[inside]
    cells, inverse = np.unique(flat, return_inverse=True)
    inverse = inverse.reshape(-1)
    point_cell = np.full(len(points), -1, dtype=np.int64)
    point_cell[inside] = inverse
    counts = np.bincount(inverse, minlength=len(cells)).astype(float)
    inside_points = points[inside]
    mean_returns = np.column_stack([
        np.bincount(inverse, weights=inside_points[:, axis], minlength=len(cells)) / counts
        for axis in (0, 1)]).reshape(-1, 2)
    return Occupancy(geometry, cells, geometry.centres(cells), mean_returns, point_cell)

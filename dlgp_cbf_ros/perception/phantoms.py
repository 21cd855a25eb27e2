"""Phantoms: too-close beams that nothing the perception holds explains.

A REP-117 scan reads -inf on a beam that hit something nearer than its minimum range (0.9 m for a
VLP-16). With the obstacle memory, most such beams pass through a cell the perception still holds
inside the minimum range: an obstacle seen before it came that near, remembered, or a coasting
mover's outline. A too-close beam through none of them is an obstacle the memory never had: a
mover that entered the blind zone untracked (merged with a wall or with another mover, so held as
static and left behind), or the end of a thin wall first met inside the blind zone. The beam says
its bearing, not its range, which is anywhere between the robot's footprint and the minimum range.

The safe reading is the nearest range that is not yet a contact: each such beam gets a *phantom*
point ``distance`` from the sensor along it (the footprint radius plus a clearance, so that a
barrier whose zero level is at footprint + margin lets the robot neither approach nor stand still
towards it, only turn or back away), at most one per grid cell. Phantoms are not remembered and
not in the memory grid (they move with the robot; a planner would see its own start blocked):
they are published with the scan's cells to the barrier, at rest. Backing away or turning until
the obstacle is beyond the minimum range lets the scan see it, and the memory then holds it.

A driver that drops the returns inside its minimum range (+inf or NaN) leaves no -inf beam, and
nothing here applies. A beam that reads -inf because of something the 2-D scan should ignore (the
robot's own body, a low obstacle outside the scan's height window) makes a phantom too: on such a
sensor, leave the option off.
"""

import numpy as np


def unexplained_too_close(free_space, centres, half_size):
    """Which beams read too close (-inf) with no held cell inside the minimum range through them.

    Parameters
    ----------
    free_space : ~dlgp_cbf_ros.perception.memory.FreeSpace
        The scan (its counter-clockwise ranges and their bearings in ``odom``).
    centres : numpy.ndarray, shape (N, 2)
        Centres of the cells the perception holds (seen, remembered, coasting) [m].
    half_size : float
        Radius of a cell's disc [m] (half its diagonal), as the memory's beam queries use.

    Returns
    -------
    numpy.ndarray, shape (K,), bool
        Per beam of ``free_space.ranges``: too close and through no cell whose disc reaches
        inside the minimum range. All False for a scan of fewer than two beams.
    """
    too_close = np.isneginf(free_space.ranges)
    if free_space.count < 2 or not too_close.any():
        return np.zeros(free_space.count, dtype=bool)
    centres = np.asarray(centres, dtype=float).reshape(-1, 2)
    near = np.hypot(*(centres - free_space.sensor_xy).T) - half_size < free_space.range_min
    flags = too_close.astype(float)
    free_space.clear_beams(centres[near], np.full(int(near.sum()), half_size), flags)
    return flags > 0.0


def phantom_points(free_space, unexplained, distance, geometry):
    """Points ``distance`` [m] from the sensor along the ``unexplained`` beams, one per cell.

    Parameters
    ----------
    free_space : ~dlgp_cbf_ros.perception.memory.FreeSpace
    unexplained : numpy.ndarray, shape (K,), bool
        Beams of ``free_space.ranges`` (:func:`unexplained_too_close`).
    distance : float
        Range of the phantoms from the sensor [m].
    geometry : ~dlgp_cbf_ros.perception.grid.GridGeometry
        The scan's grid: of the beams whose phantoms fall in one cell, the first
        counter-clockwise is kept; phantoms outside the grid are dropped.

    Returns
    -------
    numpy.ndarray, shape (P, 2)
        Phantom points in ``odom`` [m], in row-major order of their cells.
    """
    beams = np.flatnonzero(unexplained)
    bearings = free_space.start + beams * free_space.increment
    points = free_space.sensor_xy + distance * np.column_stack([np.cos(bearings),
                                                                np.sin(bearings)])
    rows, cols, inside = geometry.cell_of(points)
    _, first = np.unique((rows * geometry.width + cols)[inside], return_index=True)
    return points[inside][first]

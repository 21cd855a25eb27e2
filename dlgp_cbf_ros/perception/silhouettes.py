"""Silhouettes of what is too close to range: where a mover hidden in the blind zone is.

A LiDAR with a minimum range (0.9 m for a VLP-16) returns nothing usable from an obstacle
nearer than that, but a REP-117 scan still says *where* it is: the beams that hit it read -inf
("detected, too close to quantify"). A run of consecutive -inf beams is the silhouette of what
is inside the minimum range at those bearings. For a round obstacle of known radius ``rho``
whose whole silhouette is in the run, the run's half-width ``w`` and middle bearing ``phi``
fix its centre: it lies at ``d = rho / sin(w)`` from the sensor along ``phi`` (the two edge
beams are tangent to it). The pipeline uses that as a measurement of a hidden round mover's
track (``MemoryParams.blind_silhouettes``), so that its prediction follows the mover while it
turns back or stops unseen, instead of coasting on the velocity it had when it entered the
blind zone.

A mover that straddles the minimum range has a run *cut* by its own returns: the beams just
outside the run hit the same circle beyond ``range_min``, and the run is only the part of the
silhouette inside it. Both edges are then cut (a circle's two tangent points are equally far
from the sensor), and the circle of known radius through the two edge returns is where it is
(:func:`cut_silhouette_centre`, ``MemoryParams.cut_silhouettes``).

What a run does not say: which obstacle it is (the caller gates it against a track's
prediction), or whether two obstacles are side by side in it (a wider run puts the centre
nearer to the sensor: the belief errs towards the robot). A driver that drops the returns
inside its minimum range (a real VLP-16 driver, ``sensor.too_close: drop``) leaves no -inf
beam, and nothing here applies.
"""

from dataclasses import dataclass
import math

import numpy as np


@dataclass(frozen=True)
class Runs:
    """Runs of consecutive too-close (-inf) beams of one scan, in ``odom``.

    Attributes
    ----------
    bearings : numpy.ndarray, shape (S,)
        Bearing of each run's middle from the sensor [rad].
    half_widths : numpy.ndarray, shape (S,)
        Half the angle the run spans, each beam counted as one increment wide [rad].
    edge_ranges : numpy.ndarray, shape (S, 2)
        Range of the beam just outside each end [m]: what the sensor saw past the silhouette's
        edges (+inf no return, a finite range, NaN unknown).
    increment : float
        Angle between beams [rad] (the quantisation of the edges).
    """

    bearings: np.ndarray
    half_widths: np.ndarray
    edge_ranges: np.ndarray
    increment: float


def too_close_runs(free_space):
    """Find the runs of -inf beams whose both ends are beams that read something else.

    Parameters
    ----------
    free_space : ~dlgp_cbf_ros.perception.memory.FreeSpace
        The scan: its counter-clockwise ranges [m] (REP-117) and their bearings in ``odom``.

    Returns
    -------
    Runs
        A run that reaches an end of a scan that does not cover the full turn, or a scan whose
        every beam reads -inf, has no edge and is left out.
    """
    ranges, count, increment = free_space.ranges, free_space.count, free_space.increment
    empty = Runs(np.zeros(0), np.zeros(0), np.zeros((0, 2)), 0.0)
    if count < 3:
        return empty
    too_close = np.isneginf(ranges)
    if too_close.all() or not too_close.any():
        return empty
    # In a full turn, start at a beam that is not too close, so no run crosses the seam.
    shift = int(np.argmin(too_close)) if free_space.wraps else 0
    order = (np.arange(count) + shift) % count
    flags = np.concatenate([[False], too_close[order], [False]]).astype(np.int8)
    steps = np.diff(flags)
    first = np.flatnonzero(steps == 1)
    last = np.flatnonzero(steps == -1) - 1
    if not free_space.wraps:
        bounded = (first > 0) & (last < count - 1)
        first, last = first[bounded], last[bounded]
    edges = np.stack([ranges[order[(first - 1) % count]], ranges[order[(last + 1) % count]]],
                     axis=1)
    middle = 0.5 * (first + last) + shift
    bearings = free_space.start + middle * increment
    half_widths = 0.5 * (last - first + 1) * increment
    return Runs(bearings, half_widths, edges.reshape(-1, 2), float(increment))


def round_silhouette_centre(sensor_xy, bearing, half_width, radius, radius_std, increment):
    """Centre of a circle of ``radius`` whose silhouette from the sensor is one run.

    Parameters
    ----------
    sensor_xy : numpy.ndarray, shape (2,)
        Sensor position in ``odom`` [m].
    bearing, half_width : float
        The run's middle bearing and half-width [rad] (:func:`too_close_runs`).
    radius, radius_std : float
        The circle's radius and its standard deviation [m].
    increment : float
        Angle between beams [rad].

    Returns
    -------
    centre : numpy.ndarray, shape (2,)
        Centre [m], at ``radius / sin(half_width)`` from the sensor along ``bearing``.
    covariance : numpy.ndarray, shape (2, 2)
        Its covariance [m^2]: along the line of sight from the radius' uncertainty and the
        quantised edges (each edge uniform over one increment: variance increment^2 / 24 of the
        half-width and of the middle bearing), across it from the middle bearing's.
    distance : float
        Centre distance from the sensor [m]; ``inf`` when the run is too wide for the circle
        (``half_width >= pi / 2``), and then centre and covariance are NaN.
    """
    if not 0.0 < half_width < 0.5 * math.pi:
        return np.full(2, np.nan), np.full((2, 2), np.nan), math.inf
    sin_w = math.sin(half_width)
    distance = radius / sin_w
    edge_var = increment * increment / 24.0
    along_var = ((distance / radius * radius_std) ** 2
                 + (radius * math.cos(half_width) / (sin_w * sin_w)) ** 2 * edge_var)
    across_var = distance * distance * edge_var
    direction = np.array([math.cos(bearing), math.sin(bearing)])
    normal = np.array([-direction[1], direction[0]])
    covariance = along_var * np.outer(direction, direction) + across_var * np.outer(normal, normal)
    return np.asarray(sensor_xy, dtype=float) + distance * direction, covariance, distance


def _two_points(first, second, radius):
    """Centre of the circle of ``radius`` through ``first`` and ``second`` (2,) [m], or None.

    The one beyond their chord as seen from the origin, where beams from the origin enter it
    at both points.
    """
    chord = second - first
    half = 0.5 * math.hypot(*chord)
    if not 0.0 < half <= radius:
        return None
    middle = 0.5 * (first + second)
    normal = np.array([-chord[1], chord[0]]) / (2.0 * half)
    if float(normal @ middle) < 0.0:
        normal = -normal
    centre = middle + math.sqrt(radius * radius - half * half) * normal
    if float((centre - first) @ first) > 0.0 and float((centre - second) @ second) > 0.0:
        return centre
    return None


def cut_silhouette_centre(sensor_xy, bearing, half_width, edge_ranges, range_min, radius,
                          range_std, increment):
    """Centre of a circle of ``radius`` that straddles the minimum range and casts one run.

    The two tangent points of a circle are equally far from the sensor, so when they are beyond
    ``range_min`` both edge beams of its run return from the circle itself (the run is only its
    part inside the minimum range). The circle through both returns, beyond their chord, is
    kept if its near side is inside ``range_min``.

    Parameters
    ----------
    sensor_xy : numpy.ndarray, shape (2,)
        Sensor position in ``odom`` [m].
    bearing, half_width : float
        The run's middle bearing and half-width [rad] (:func:`too_close_runs`).
    edge_ranges : numpy.ndarray, shape (2,)
        The run's edge beams, clockwise then counter-clockwise [m] (:attr:`Runs.edge_ranges`):
        both must be finite and at least ``range_min``.
    range_min : float
        The scan's minimum range [m].
    radius : float
        The circle's radius [m].
    range_std : float
        Standard deviation of a return's range [m].
    increment : float
        Angle between beams [rad].

    Returns
    -------
    centre : numpy.ndarray, shape (2,)
        Centre [m]; NaN where no circle fits.
    covariance : numpy.ndarray, shape (2, 2)
        Its covariance [m^2] from the two ranges, propagated by central differences (it grows
        along the line of sight as the chord nears the diameter); NaN where a change of one
        range by ``range_std`` loses the solution.
    distance : float
        Centre distance from the sensor [m]; ``inf`` where no circle fits.
    """
    nothing = np.full(2, np.nan), np.full((2, 2), np.nan), math.inf
    edges = np.asarray(edge_ranges, dtype=float)
    if not (np.all(np.isfinite(edges)) and np.all(edges >= range_min)):
        return nothing
    # The edge beams are half an increment outside the run's ends.
    directions = [np.array([math.cos(edge), math.sin(edge)])
                  for edge in (bearing - half_width - 0.5 * increment,
                               bearing + half_width + 0.5 * increment)]
    centre = _two_points(edges[0] * directions[0], edges[1] * directions[1], radius)
    if centre is None or not math.hypot(*centre) - radius < range_min:
        return nothing
    covariance = np.zeros((2, 2))
    for side in (0, 1):
        ends = []
        for step in (-range_std, range_std):
            moved = edges.copy()
            moved[side] += step
            solution = _two_points(moved[0] * directions[0], moved[1] * directions[1], radius)
            if solution is None:
                return nothing
            ends.append(solution)
        column = 0.5 * (ends[1] - ends[0])
        covariance += np.outer(column, column)
    return np.asarray(sensor_xy, dtype=float) + centre, covariance, math.hypot(*centre)

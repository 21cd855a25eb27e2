"""Odom-fixed local obstacle memory: what was seen persists while no scan can confirm or refute it.

A LiDAR returns nothing nearer than its minimum range (0.9 m for a VLP-16), so a memoryless grid
loses an obstacle as the robot comes close to it. The memory keeps, on the grid's odom lattice
(so a remembered cell does not move with the robot), every cell seen occupied with no significant
velocity, and decides for each one not seen in this scan:

- **blind**: part of the cell is nearer than ``range_min`` to the sensor: no beam can see it. It
  is cleared only when every beam through it returned from beyond it (a finite, valid range past
  its far corner: an obstacle in the cell would have hidden that return); otherwise it persists.
  A beam with no return proves nothing here, because a real VLP-16 driver drops the returns of an
  obstacle inside its minimum range and such a beam reads exactly as one into open space;
- **visible and free**: all of it is within the valid range and every beam through it passed
  beyond its far corner (free-space ray evidence): it is cleared at once, so the memory keeps no
  ghost of an obstacle that has left;
- **otherwise** (hidden behind something nearer, beyond the range, outside the field of view, or a
  beam through it returned nothing usable): it persists.

Beams through a remembered blind cell count as blocked: a real VLP-16 driver drops the returns of
an obstacle inside its minimum range (the beam reads as "no return"), so such a beam proves
nothing about what lies behind.

Every remembered cell decays. Its trust is ``1 - max(age / T, travel / S)`` where ``age`` [s] and
``travel`` [m] are counted since it was last seen occupied; ``T`` is ``static_timeout`` for a cell
outside the blind zone and ``blind_timeout`` inside it, ``S`` is ``max_travel`` (odometry
drift grows with the distance driven; a turn counts as the arc it sweeps at the cell, at its
distance from the sensor but at most ``range_min``: a heading error moves a cell by its distance
times the error).
Inside the blind zone the travel bound is the one that matters: a robot stopped in front of a
wall has no odometry drift and must not forget the wall however long it waits, and an obstacle
that left is refuted by the returns through its cells (above), so ``blind_timeout`` is only a
long backstop (600 s by default; it was 60 s, and a robot stalled in a U trap for 60 s forgot
the trap's wall and drove into it). With ``too_close_bearings``, a blind cell every beam through
which reads too close (-inf, REP-117: something is nearer than ``range_min`` on that bearing) is
seen on its bearing, so the scan's turn does not add to its travel (a heading error would have
moved the cell off those beams); the path still does (the beams do not tell the range). A robot
jammed beside an obstacle, swinging its heading back and forth, otherwise forgot it by turning
alone. With ``too_close_shadows``, a cell one beam through which reads too close is in the
blind zone's shadow (on the unseen side or the rim of an obstacle in the blind zone, or behind
one): it is treated as a blind cell, and its turn does not count either. Otherwise a cylinder
hidden behind another in the blind zone was forgotten after ``static_timeout``, and the far
side of one the robot stood beside by turning, since a rim cell has beams through it that pass
the obstacle. A
cell is forgotten when its trust falls below 0, so the bounds are hard: no static cell outlives
``blind_timeout`` seconds or ``max_travel`` metres without confirmation, none outside the blind
zone outlives ``static_timeout``. The memory spans the perception grid; cells leaving it are
forgotten.

Tracked obstacles are remembered by the tracker (``TrackerParams.coast_time``): a coasting track
is reported at its prediction. It coasts only while it cannot be seen: the pipeline drops one
whose predicted core is visible and free (:meth:`FreeSpace.visible_free`), and one whose beams
end on it, so that it is seen but merged into another cluster, after ``max_misses`` frames as
without memory (a coasting track's wide gate would otherwise take the merged cluster).
:func:`ellipse_cells` rasterises a coasting mover's outline, so its cells move with the
prediction; a coasting static track needs none (its cells are remembered).

A mover inside the blind zone cannot be seen at all, and a slow one stays there for longer than
``track_timeout``: the robot then forgot a mover beside it and drove into it (21 of the 25
at-fault mover collisions of the 325-world campaign of 2026-12-22 were in worlds with the
VLP-16's 0.9 m). With ``blind_track_timeout`` a coasting mover whose predicted outline reaches
into the blind zone is kept for up to that long unseen, whatever its covariance, until every
beam through its core returns from beyond it (the evidence that clears a blind cell) or, once
its prediction has left the blind zone, the core is visible and free (the prediction may leave
before the mover, which is then partly visible and re-measured). The outline, not the core:
the beams through the core of a mover whose near side is in the blind zone end there and read
as no return. Nothing else drops it: once its outline reaches the sensor, the beams through it
(no return) would otherwise read as ending on it, the rule for a track seen but merged into
another cluster, and a mover passing 0.3 m beside the robot was dropped there (2026-12-23;
``test_perception_memory.py``). Its last views before it is hidden, of its far side only, are
partial (:mod:`~dlgp_cbf_ros.perception.occlusion`). From when it is hidden it
is predicted at constant velocity (its acceleration extrapolated over seconds drifts) and its
outline stops growing: the mover's cells are the outline, and one grown around the robot
marked the robot's surroundings, where the mover was, free (measured in ``clutter_0_035``).
20 s by default: a mover reported moving (0.1 m/s or faster) crosses the 1.8 m of a VLP-16's
blind zone in at most 18 s beside a stopped robot.

A constant-velocity prediction is wrong as soon as the hidden mover stops, slows or turns back:
in 8 of the 15 at-fault mover contacts of DLGP-CBF+ in worlds with the 0.9 m (2026-12-22,
``results/campaign/blind_zone_movers``) the mover reversed while hidden, or just before, and
the prediction went on the other way while the mover came back beside the robot. With
``hidden_lanes`` a hidden mover last measured at ``P`` and predicted at ``C`` is taken to be
anywhere on its lane, the segment from ``P - (C - P)`` to ``C`` (at most its speed, either way
along its line of travel), except where this scan refutes it (the core test above, per
hypothesis), where its outline would overlap the robot's footprint (``footprint_radius``:
impossible short of a collision) and beyond (it cannot pass through the robot). The track
stays hidden while any hypothesis is left, even once ``C`` is refuted; its cells are the
outlines of all of them, ``C``'s moving at the track's velocity and the others at rest (a
version that moved every hypothesis towards the sensor along the lane, the worse direction for
the barrier's dh/dt, had more at-fault contacts with static obstacles), and
``tracked_obstacles`` reports it at the hypothesis nearest the sensor. A turn off the lane is
not covered. Off by default: docs/perception.md, "Hidden movers", has the measurements.

In 2 of those 15 contacts a hidden track was taken over by the measurement of a static obstacle
0.8-1.0 m away. With ``hidden_skip_background`` a hidden track is not associated with a
measurement of background cells (:mod:`~dlgp_cbf_ros.perception.segmentation`): a hidden mover
does not reappear as a long-static obstacle.

A LiDAR sees the side of a round obstacle that faces it; the side the robot passes is seen at
a grazing angle, if at all, before it enters the blind zone, so the memory can lack the very
cells the robot's flank meets (17 of the 20 at-fault contacts of DLGP-CBF+ in the 325-world
campaign of 2026-12-22 were 38-77 degrees off the heading, 16 of them with h > 0 one step
before, all in worlds with the VLP-16's 0.9 m). With ``round_outlines`` the cells on the
outline of every track measured as a circle in this scan (the shape-aware centre of
:mod:`~dlgp_cbf_ros.perception.measurement`) and static for ``background_age`` (a mover is
reported static until its velocity test has evidence) are stored as if seen, at the nearest
point of the fitted circle, except those this scan proves free (visible and passed by every
beam through them); from then on they are remembered cells like any other, kept in the blind
zone until returns from beyond them refute them. A fitted circle whose disc overlaps the
robot's footprint (``footprint_radius``) is a wrong fit (the end of a wall measured as a wide
arc): it gives no outline, since its cells beside the sensor could never be refuted and a
planner would find the robot's own cell occupied for as long as it stands there (2026-12-25).
On by default since 2026-12-24 (DLGP-CBF+:
static at-fault contacts 10 -> 2 over 325 worlds, the other methods unchanged within noise):
docs/perception.md, "Round outlines", has the measurements.

What no scan ever saw is not in the memory at all, whatever its shape. With
``unobserved_frontier`` the pipeline also reports the cells beside an obstacle that no scan has
proven free (:mod:`~dlgp_cbf_ros.perception.unobserved`), with the lowest remembered value. Off
by default: docs/perception.md, "Unobserved frontier", has the measurements.

Each remembered cell also keeps when it was stored (first seen static since it was last not
remembered): :meth:`ObstacleMemory.established` tells the segmentation
(:mod:`~dlgp_cbf_ros.perception.segmentation`) which cells of a scan have been static for
``background_age``. A cell a moving track covers restarts that clock unless it is already
established.

The robot's body is free space: with ``clear_footprint`` no cell whose centre lies within
``footprint_radius`` of the sensor is remembered or stored (as Nav2's costmaps clear the
footprint). A cell there is a wrong memory: a round outline's cell whose rim point lies just
outside the footprint, or a cell the odometry has moved. Left in place it stays for
``blind_timeout``, since no beam can refute a cell under the sensor, and a planner finds the
robot's own cell occupied and has no path for as long (``corridors_0_040``, 2026-12-25: a
stop of 60 s until the time limit). Off by default: a cell whose centre is under the robot also
holds the surface of an obstacle within 0.07 m of it, and clearing those let a jammed robot
creep into a cylinder (docs/perception.md, "The robot's own cells").

Values (those of the ``obstacle_memory`` grid): 100 seen in this scan; ``50 + floor(49 trust)``
(50..99) remembered; 0 free or unknown. Every value > 0 is an obstacle for the barrier while it
is in the memory, hence >= 50 (occupied by the usual threshold).
"""

from dataclasses import dataclass
import math

from numba import from_dtype, njit, types
import numpy as np

SEEN = 100
REMEMBERED_MIN = 50
REMEMBERED_SPAN = 49


@dataclass(frozen=True)
class MemoryParams:
    """Decay bounds of :class:`ObstacleMemory` (module docstring).

    Attributes
    ----------
    static_timeout : float
        A remembered cell outside the blind zone is forgotten this long after it was last seen
        occupied [s].
    blind_timeout : float
        The same bound for a cell in the blind zone [s]: a backstop (module docstring).
    max_travel : float
        Every remembered cell is forgotten once the robot has travelled this far since it was
        last seen [m] (path length plus the rotation times the cell's distance from the
        sensor, at most ``range_min``).
    track_timeout : float
        A confirmed track unseen for longer is deleted [s] (``TrackerParams.coast_time``;
        replaces ``max_misses``).
    track_max_std : float
        A coasting track whose predicted centre has a larger standard deviation (major axis)
        is deleted [m] (``TrackerParams.coast_max_std``).
    background_age : float
        Background segmentation (:mod:`~dlgp_cbf_ros.perception.segmentation`): a cell seen
        occupied in this scan that the memory has held as static for at least this long
        without a refutation is background, and no cluster joins background and foreground
        cells [s]. 0 turns it off (one clustering of all cells, as published).
    blind_track_timeout : float
        A coasting mover whose predicted outline reaches into the blind zone, with no beam
        through its core returning from beyond it, is kept this long unseen [s] instead of
        ``track_timeout``, whatever its covariance; 0 turns this off (module docstring).
    round_outlines : bool
        Remember the whole outline of an obstacle measured as a circle in this scan and static
        for ``background_age``, not only its cells seen, except where a beam proves a cell free
        (module docstring).
    round_parts : bool
        With ``round_outlines``, a static cluster that is not one circle (DBSCAN joined
        obstacles less than its radius apart) gives the outlines of those of its 8-connected
        parts that are circles (:func:`~dlgp_cbf_ros.perception.measurement.round_parts`).
    hidden_lanes : bool
        A mover hidden in the blind zone (``blind_track_timeout``) may be anywhere on its lane,
        the line it was last measured moving along, within its speed times its unseen time of
        where it was last measured, either way, except where this scan refutes it; all of that
        is reported, not only its constant-velocity prediction (module docstring).
    footprint_radius : float
        Radius of the robot's footprint about the sensor [m] (``hidden_lanes``: a lane
        hypothesis whose outline would overlap the robot is impossible short of a collision).
    hidden_skip_background : bool
        A track hidden in the blind zone is not associated with a measurement of background
        cells (needs ``background_age`` > 0; module docstring).
    newcomer_cells : bool
        Background segmentation: a cell occupied where the previous scan proved free space,
        and one that was such a newcomer in the previous scan and is still occupied, is not
        background unless held as static for ``background_age`` itself, and background does
        not spread through it (:meth:`ObstacleMemory.newcomers`; needs ``background_age`` > 0).
    unobserved_frontier : bool
        Also report, as remembered cells, the cells near the sensor that no scan has proven
        free and that border cells one has (:mod:`~dlgp_cbf_ros.perception.unobserved`).
    frontier_blind_only : bool
        With ``unobserved_frontier``, report only the frontier cells in the blind zone, which
        no scan can prove free any more.
    blind_silhouettes : bool
        A coasting mover last measured as a circle whose outline reaches into the blind zone
        is corrected by the silhouette of too-close (-inf) beams that fits its radius and
        prediction (:mod:`~dlgp_cbf_ros.perception.silhouettes`; needs
        ``blind_track_timeout`` > 0).
    cut_silhouettes : bool
        With ``blind_silhouettes``, a run of too-close beams whose two edge beams return from
        the circle itself (a mover straddling ``range_min``) also corrects its track, by the
        circle of the track's radius through the two returns
        (:func:`~dlgp_cbf_ros.perception.silhouettes.cut_silhouette_centre`).
    silhouette_peak_speed : bool
        With ``blind_silhouettes``: False, a silhouette may lie off the prediction by a turn back
        at the track's estimated speed within the scan period. True: at the largest speed it
        was estimated at over its last ``TrackerParams.velocity_window`` of views
        (:meth:`~dlgp_cbf_ros.perception.tracking.Track.peak_speed`), since a mover seen
        slowing to turn back at the edge of the blind zone has an estimate that is still
        passing through zero while it already walks back at its speed.
    silhouette_renews : bool
        With ``blind_silhouettes``: False, a coasting mover followed by its silhouettes is still
        dropped ``blind_track_timeout`` after its last view. True: a silhouette that corrects it
        restarts that budget, which then bounds the time since the last view or fitting
        silhouette (a mover beside a robot jammed in a crowd can stay hidden for longer).
    hidden_needs_shadow : bool
        False: a mover marked hidden in the blind zone (``blind_track_timeout``) stays hidden
        after its predicted outline has left the blind zone, until evidence drops it. True:
        it then stays hidden only while a beam through its core reads too close (-inf), i.e.
        something inside the minimum range may hide it; otherwise it coasts under
        ``track_timeout`` like any other track (a prediction that drifted away, behind a wall,
        was otherwise kept for the whole budget). No effect with ``hidden_lanes``, whose
        lanes decide.
    too_close_bearings : bool
        A blind cell every beam through which reads too close (-inf) is seen on its bearing:
        the scan's turn does not add to its travel, only the path does (module docstring).
    too_close_shadows : bool
        A remembered cell one beam through which reads too close (-inf) is in the blind zone's
        shadow: it is treated as a blind cell (``blind_timeout``, cleared only by returns from
        beyond it) and the scan's turn does not add to its travel (module docstring).
    too_close_phantoms : bool
        A too-close (-inf) beam through no cell the perception holds inside the minimum range
        gets a phantom point ``footprint_radius + phantom_clearance`` from the sensor, published
        with the cells but not remembered (:mod:`~dlgp_cbf_ros.perception.phantoms`).
    phantom_clearance : float
        Where a phantom is, beyond the footprint [m]: 0 puts it on the footprint's edge.
    clear_footprint : bool
        No cell whose centre lies within ``footprint_radius`` of the sensor is remembered, nor
        stored from a round outline: the robot's body is free space (module docstring).
    """

    static_timeout: float = 10.0
    blind_timeout: float = 600.0
    max_travel: float = 10.0
    track_timeout: float = 2.0
    track_max_std: float = 0.5
    background_age: float = 1.0
    blind_track_timeout: float = 20.0
    round_outlines: bool = True
    round_parts: bool = False
    hidden_lanes: bool = False
    footprint_radius: float = 0.124
    hidden_skip_background: bool = False
    newcomer_cells: bool = False
    unobserved_frontier: bool = False
    frontier_blind_only: bool = False
    blind_silhouettes: bool = True
    cut_silhouettes: bool = True
    silhouette_peak_speed: bool = False
    silhouette_renews: bool = False
    hidden_needs_shadow: bool = False
    too_close_bearings: bool = True
    too_close_shadows: bool = True
    too_close_phantoms: bool = True
    phantom_clearance: float = 0.1
    clear_footprint: bool = False


def trust_value(trust):
    """Grid value 50..99 of remembered content with trust in [0, 1] (module docstring)."""
    bounded = np.minimum(np.maximum(trust, 0.0), 1.0)
    return (REMEMBERED_MIN + np.floor(REMEMBERED_SPAN * bounded)).astype(np.uint8)


class FreeSpace:
    """What the beams of one scan prove free: ray evidence queried per disc.

    Parameters
    ----------
    ranges : numpy.ndarray, shape (K,)
        LaserScan ranges [m]. A finite range >= ``range_min`` proves the beam free up to it
        (capped at ``range_max``); +inf (no return) up to ``range_max``; -inf (too close), NaN
        and ranges below ``range_min`` prove nothing.
    angles : numpy.ndarray, shape (K,)
        Beam angles in the sensor frame [rad], evenly spaced (LaserScan).
    sensor : array_like, shape (3,)
        Sensor pose ``(x, y, yaw)`` in ``odom`` [m, m, rad].
    range_min, range_max : float
        Valid range interval [m].

    Attributes
    ----------
    ranges : numpy.ndarray, shape (K,)
        The ranges counter-clockwise (a clockwise scan reversed) [m]: beam ``k`` points at
        ``start + k * increment`` in ``odom``.
    count, start, increment, wraps
        Beam count, bearing of the first beam [rad], angle between beams [rad] (>= 0), and
        whether the beams cover the full turn.
    """

    def __init__(self, ranges, angles, sensor, range_min, range_max):
        ranges = np.asarray(ranges, dtype=float)
        angles = np.asarray(angles, dtype=float)
        self.sensor_xy = np.asarray(sensor[:2], dtype=float)
        self.range_min = float(range_min)
        count = len(ranges)
        increment = (angles[-1] - angles[0]) / (count - 1) if count > 1 else 0.0
        if increment < 0.0:     # clockwise scan: index the beams counter-clockwise
            ranges, angles, increment = ranges[::-1], angles[::-1], -increment
        self.count = count
        self.increment = increment
        self.start = float(sensor[2]) + (float(angles[0]) if count else 0.0)
        self.wraps = count > 1 and count * increment >= 2.0 * math.pi - 0.5 * increment
        self.ranges = np.ascontiguousarray(ranges)
        with np.errstate(invalid='ignore'):
            usable = np.isfinite(ranges) & (ranges >= range_min)
            free = np.where(usable, np.minimum(ranges, range_max), 0.0)
        # A finite valid return proves the beam free up to it even through the blind zone; +inf
        # does not (a dropped too-close return reads as +inf on a real VLP-16).
        self.returned = free.copy()
        free[np.isposinf(ranges)] = range_max
        self.free = free

    def _discs(self, points, half_sizes):
        """``points`` (N, 2) and ``half_sizes`` (N,) as the kernels take them."""
        return (np.ascontiguousarray(points, dtype=float).reshape(-1, 2),
                np.ascontiguousarray(half_sizes, dtype=float).reshape(-1))

    def block(self, points, half_sizes):
        """Mark the beams through discs (centres (N, 2) [m], radii (N,) [m]) as proving nothing."""
        self.clear_beams(points, half_sizes, self.free)

    def clear_beams(self, points, half_sizes, per_beam):
        """Set ``per_beam`` (K,) to 0 on the beams through discs (centres (N, 2), radii (N,) [m]).

        ``per_beam`` is indexed as :attr:`ranges`; a disc containing the sensor, or outside the
        field of view of a scan that does not cover the full turn, clears nothing.
        """
        if self.count < 2 or len(points) == 0:
            return
        _clear_windows(per_beam, *self._discs(points, half_sizes), *self._frame())

    def _frame(self):
        """Sensor position, first beam's bearing, increment and wrap, as the kernels take them."""
        return (float(self.sensor_xy[0]), float(self.sensor_xy[1]), self.start, self.increment,
                bool(self.wraps))

    def reach(self, points, half_sizes):
        """How far the beams through each disc are known free, where that can tell anything.

        Parameters
        ----------
        points : numpy.ndarray, shape (N, 2)
            Disc centres in ``odom`` [m].
        half_sizes : numpy.ndarray, shape (N,)
            Disc radii [m] (a cell: half its diagonal).

        Returns
        -------
        reach : numpy.ndarray, shape (N,)
            Smallest free range of the beams through the disc [m]; 0 where the disc is not
            wholly in the valid range (blind zone), outside the field of view, or contains the
            sensor.
        rho : numpy.ndarray, shape (N,)
            Range of the disc centres [m].
        """
        points, half_sizes = self._discs(points, half_sizes)
        if self.count < 2 or len(points) == 0:
            return np.zeros(len(points)), np.hypot(*(points - self.sensor_xy).T)
        return _window_minimum(self.free, points, half_sizes, *self._frame(), self.range_min)

    def visible_free(self, points, half_sizes):
        """Whether each disc is wholly in the valid range and every beam through it passed it.

        Same parameters as :meth:`reach`; returns a bool array (N,).
        """
        reach, rho = self.reach(points, half_sizes)
        return reach > rho + half_sizes

    def too_close(self, points, half_sizes):
        """Whether at least one beam through each disc reads too close (-inf).

        Same parameters as :meth:`reach`; returns a bool array (N,), False for a disc
        containing the sensor or outside the field of view.
        """
        points, half_sizes = self._discs(points, half_sizes)
        if self.count < 2:
            return np.zeros(len(points), dtype=bool)
        return np.array([_too_close(self.ranges, x, y, radius, *self._frame(), True)
                         for (x, y), radius in zip(points, half_sizes)], dtype=bool)

    def returned_beyond(self, points, half_sizes):
        """Whether every beam through each disc returned from beyond it (a finite valid range).

        The evidence that clears a blind cell (module docstring); same parameters as
        :meth:`reach`, returns a bool array (N,). False for a disc containing the sensor or
        outside the field of view.
        """
        points, half_sizes = self._discs(points, half_sizes)
        if self.count < 2 or len(points) == 0:
            return np.zeros(len(points), dtype=bool)
        beyond, rho = _window_minimum(self.returned, points, half_sizes, *self._frame(),
                                      -math.inf)
        return beyond > rho + half_sizes


# The beam queries are compiled: a scan asks several, of tens to hundreds of discs each, and the
# numpy version's few dozen calls per query cost 0.1 ms of overhead against microseconds of
# arithmetic. The same IEEE operations in the same order as numpy's, no fastmath.
@njit('Tuple((int64, int64, boolean, float64))(float64, float64, float64, float64, float64,'
      ' float64, float64, int64, boolean)', cache=True)
def _beam_window(x, y, radius, sensor_x, sensor_y, start, increment, count, wraps):
    """Beams ``lo..hi`` through a disc, its validity and its range ``rho`` [m].

    ``lo..hi`` is unwrapped: beam ``j`` is ``j mod count``.

    A disc of radius ``r`` at range ``rho`` and bearing ``phi`` (from the first beam) covers the
    beams ``ceil((phi - s) / increment) .. floor((phi + s) / increment)``, ``s = asin(r / rho)``
    (the nearest beam if none falls inside). With a wrapping scan, bearings are in [0, 2 pi) and
    a window starting below 0 is moved up one turn, so every window lies in [0, 2 count).
    Otherwise a window reaching outside the scan is invalid. A disc containing the sensor
    (``rho <= r``) is invalid.
    """
    dx, dy = x - sensor_x, y - sensor_y
    rho = np.hypot(dx, dy)
    if not rho > radius:
        return 0, 0, False, rho
    centre = np.mod(np.arctan2(dy, dx) - start, 2.0 * math.pi) / increment
    spread = np.arcsin(min(radius / rho, 1.0)) / increment
    first, last = np.ceil(centre - spread), np.floor(centre + spread)
    if first > last:
        first = last = np.rint(centre)
    lo, hi = int(first), int(last)
    if wraps:
        if lo < 0:
            lo, hi = lo + count, hi + count
        return lo, min(hi, lo + count - 1), True, rho
    return (min(max(lo, 0), count - 1), min(max(hi, 0), count - 1), lo >= 0 and hi < count,
            rho)


@njit('float64(float64[::1], int64, int64)', cache=True)
def _smallest(per_beam, lo, hi):
    """Smallest of ``per_beam`` (K,) over the beams ``lo..hi`` (unwrapped, mod K)."""
    smallest = np.inf
    for beam in range(lo, hi + 1):
        smallest = min(smallest, per_beam[beam % per_beam.shape[0]])
    return smallest


@njit('void(float64[::1], int64, int64)', cache=True)
def _clear(per_beam, lo, hi):
    """Set ``per_beam`` (K,) to 0 on the beams ``lo..hi`` (unwrapped, mod K)."""
    for beam in range(lo, hi + 1):
        per_beam[beam % per_beam.shape[0]] = 0.0


@njit('boolean(float64[::1], float64, float64, float64, float64, float64, float64, float64,'
      ' float64, boolean)', cache=True)
def _proven(per_beam, x, y, radius, nearest, sensor_x, sensor_y, start, increment, wraps):
    """Whether every beam through a valid disc (:func:`_beam_window`) reached beyond it.

    Per beam, how far it is known free or returned (``per_beam``, K >= 2); False for a disc
    nearer than ``nearest`` [m] (its near edge, ``rho - r``).
    """
    lo, hi, valid, rho = _beam_window(x, y, radius, sensor_x, sensor_y, start, increment,
                                      per_beam.shape[0], wraps)
    return valid and rho - radius >= nearest and _smallest(per_beam, lo, hi) > rho + radius


@njit('boolean(float64[::1], float64, float64, float64, float64, float64, float64, float64,'
      ' boolean, boolean)', cache=True)
def _too_close(ranges, x, y, radius, sensor_x, sensor_y, start, increment, wraps, any_beam):
    """Whether the beams through a valid disc (:func:`_beam_window`) read too close (-inf).

    Every one of them, or with ``any_beam`` at least one. ``ranges`` (K >= 2) are the scan's
    ranges counter-clockwise.
    """
    lo, hi, valid, _ = _beam_window(x, y, radius, sensor_x, sensor_y, start, increment,
                                    ranges.shape[0], wraps)
    if not valid:
        return False
    for beam in range(lo, hi + 1):
        if (ranges[beam % ranges.shape[0]] == -np.inf) == any_beam:
            return any_beam
    return not any_beam


@njit('void(float64[::1], float64, float64, float64, float64, float64, float64, float64,'
      ' boolean)', cache=True)
def _clear_disc(per_beam, x, y, radius, sensor_x, sensor_y, start, increment, wraps):
    """Set ``per_beam`` (K >= 2) to 0 on the beams through a valid disc (:func:`_beam_window`)."""
    lo, hi, valid, _ = _beam_window(x, y, radius, sensor_x, sensor_y, start, increment,
                                    per_beam.shape[0], wraps)
    if valid:
        _clear(per_beam, lo, hi)


@njit('Tuple((float64[::1], float64[::1]))(float64[::1], float64[:, ::1], float64[::1], float64,'
      ' float64, float64, float64, boolean, float64)', cache=True)
def _window_minimum(per_beam, points, half_sizes, sensor_x, sensor_y, start, increment, wraps,
                    nearest):
    """Smallest of ``per_beam`` (K,) over the beams through each disc, and the discs' ranges.

    0 for an invalid disc (:func:`_beam_window`) and for one nearer than ``nearest`` [m] (its
    near edge, ``rho - r``).
    """
    count = per_beam.shape[0]
    smallest = np.zeros(points.shape[0])
    rho = np.empty(points.shape[0])
    for i in range(points.shape[0]):
        lo, hi, valid, rho[i] = _beam_window(points[i, 0], points[i, 1], half_sizes[i],
                                             sensor_x, sensor_y, start, increment, count, wraps)
        if not (valid and rho[i] - half_sizes[i] >= nearest):
            continue
        smallest[i] = _smallest(per_beam, lo, hi)
    return smallest, rho


@njit('void(float64[::1], float64[:, ::1], float64[::1], float64, float64, float64, float64,'
      ' boolean)', cache=True)
def _clear_windows(per_beam, points, half_sizes, sensor_x, sensor_y, start, increment, wraps):
    """Set ``per_beam`` (K,) to 0 on the beams through every valid disc (:func:`_beam_window`)."""
    for i in range(points.shape[0]):
        _clear_disc(per_beam, points[i, 0], points[i, 1], half_sizes[i], sensor_x, sensor_y,
                    start, increment, wraps)


@dataclass(frozen=True)
class MemoryCells:
    """Remembered static cells not seen in this scan.

    Attributes
    ----------
    cells : numpy.ndarray, shape (N,), int64
        Sorted row-major flat indices in the current grid.
    points : numpy.ndarray, shape (N, 2)
        Where each cell's obstacle was seen last: the mean of its returns then [m] (fixed in
        ``odom``, as the cell).
    values : numpy.ndarray, shape (N,), uint8
        Their grid values, 50..99 (module docstring).
    blind : int
        How many of them are in the blind zone.
    cleared, forgotten : int
        Cells removed in this scan by free-space evidence (and under the robot's body,
        ``MemoryParams.clear_footprint``) and by decay.
    """

    cells: np.ndarray
    points: np.ndarray
    values: np.ndarray
    blind: int
    cleared: int
    forgotten: int


def reindexed_cells(cells, old, new):
    """Flat indices in grid ``new`` of cells given in grid ``old``, and which lie in ``new``.

    Both grids lie on one odom lattice with the same resolution.
    """
    dc = int(round((new.origin_x - old.origin_x) / new.resolution))
    dr = int(round((new.origin_y - old.origin_y) / new.resolution))
    rows, cols = np.divmod(np.asarray(cells, dtype=np.int64), old.width)
    rows, cols = rows - dr, cols - dc
    inside = (rows >= 0) & (rows < new.height) & (cols >= 0) & (cols < new.width)
    return rows * new.width + cols, inside


def find_sorted(sorted_cells, cells):
    """Positions of ``cells`` in the sorted array ``sorted_cells``, and which are there."""
    positions = np.searchsorted(sorted_cells, cells)
    found = positions < len(sorted_cells)
    found[found] = sorted_cells[positions[found]] == cells[found]
    return positions, found


# One record per remembered cell: its flat index in the grid of the last update, when it was last
# seen occupied [s], when it was stored while not remembered before [s], the travel since it was
# last seen (module docstring) [m] and the mean of its returns then [m].
RECORD = np.dtype([('cell', np.int64), ('seen_time', float), ('stored_since', float),
                   ('travel', float), ('point', float, (2,))])


RECORD_TYPE = from_dtype(RECORD)


@njit('UniTuple(float64, 2)(int64, float64, float64, float64, int64)', cache=True)
def _cell_centre(cell, resolution, origin_x, origin_y, width):
    """Centre of the flat index ``cell`` [m], as :meth:`GridGeometry.centres` computes it."""
    return (origin_x + (cell % width + 0.5) * resolution,
            origin_y + (cell // width + 0.5) * resolution)


@njit(types.UniTuple(types.int64, 5)(
    RECORD_TYPE[::1], types.int64[::1], types.float64[:, ::1], types.int64[::1],
    types.float64, types.float64, types.float64, types.float64[::1],
    types.float64, types.float64, types.float64, types.int64,
    types.float64[::1], types.float64[::1], types.float64, types.float64, types.float64,
    types.float64, types.boolean, types.float64, types.float64[::1], types.boolean,
    types.boolean, RECORD_TYPE[::1], types.int64[::1], types.float64[:, ::1],
    types.float64[::1]), cache=True)
def _update_records(records, seen_static, static_points, seen_cells, stamp, path, turn, bounds,
                    resolution, origin_x, origin_y, width, free, returned, sensor_x, sensor_y,
                    start, increment, wraps, range_min, ranges, too_close_bearings,
                    too_close_shadows, updated, kept_cells, kept_points, kept_trust):
    """:meth:`ObstacleMemory.update` on the records, once they are on this scan's grid.

    ``bounds`` holds ``static_timeout``, ``blind_timeout``, ``max_travel``, ``background_age``;
    ``ranges`` the scan's ranges counter-clockwise (:attr:`FreeSpace.ranges`).
    Writes the new records into ``updated`` (room for ``len(records) + len(seen_static)``) and
    the remembered cells not in ``seen_cells`` into ``kept_*`` (room for the same); blocks the
    beams through the blind ones in ``free``. Returns the number of records, of kept cells, of
    those in the blind zone, of cells cleared and of cells forgotten.
    """
    static_timeout, blind_timeout, max_travel, background_age = bounds
    half = resolution / math.sqrt(2.0)
    count = free.shape[0]
    # Merge the records and this scan's cells, all sorted by cell. Every record's travel since
    # it was last seen grows by the step's: the path plus the turn times the module docstring's
    # lever (the cell's range, at most range_min). Static cells are refreshed or stored; a
    # record under a mover has its clock restarted; the records not in seen_cells are kept for
    # the evidence below, which their travel waits for.
    capacity = updated.shape[0]
    unseen = np.empty(capacity, dtype=np.int64)
    travelled = np.empty(capacity, dtype=np.bool_)     # an old record, not refreshed
    centres = np.empty((capacity, 2))
    rho = np.empty(capacity)
    unseen_count = size = old = static = seen = 0
    past_last = np.iinfo(np.int64).max      # the next cell of an exhausted array
    while (old < records.shape[0] or static < seen_static.shape[0]
           or seen < seen_cells.shape[0]):
        cell = min(records[old].cell if old < records.shape[0] else past_last,
                   seen_static[static] if static < seen_static.shape[0] else past_last,
                   seen_cells[seen] if seen < seen_cells.shape[0] else past_last)
        is_record = old < records.shape[0] and records[old].cell == cell
        is_static = static < seen_static.shape[0] and seen_static[static] == cell
        is_seen = seen < seen_cells.shape[0] and seen_cells[seen] == cell
        old, static, seen = old + is_record, static + is_static, seen + is_seen
        if not (is_record or is_static):
            continue
        x, y = _cell_centre(cell, resolution, origin_x, origin_y, width)
        centres[unseen_count, 0], centres[unseen_count, 1] = x, y
        rho[unseen_count] = np.hypot(x - sensor_x, y - sensor_y)
        if is_record:
            updated[size] = records[old - 1]
            if is_seen:     # an unseen record's travel waits for the evidence below
                updated[size].travel += path + min(rho[unseen_count], range_min) * turn
        if is_static:
            if not is_record:
                updated[size].cell = cell
                updated[size].stored_since = stamp
            updated[size].seen_time = stamp
            updated[size].travel = 0.0
            updated[size].point[0] = static_points[static - 1, 0]
            updated[size].point[1] = static_points[static - 1, 1]
        elif is_seen and not stamp - updated[size].stored_since >= background_age - 1e-9:
            # A cell a mover covers and that is not background yet restarts its clock
            # (stamps are sums of floats: the age is inclusive).
            updated[size].stored_since = stamp
        if not is_seen:
            unseen[unseen_count] = size
            travelled[unseen_count] = is_record and not is_static
            unseen_count += 1
        size += 1
    # The evidence (none from a scan of fewer than two beams). A blind cell is cleared only if
    # every beam through it returned from beyond it; the beams through the blind cells left then
    # prove nothing beyond them; any other cell is cleared once visible and free. With
    # too_close_shadows a cell one beam through which reads too close is blind too: something
    # nearer than range_min hides it, as the blind zone does, and it is on its bearing.
    evidence = count >= 2
    blind = rho[:unseen_count] - half < range_min
    frame = (sensor_x, sensor_y, start, increment, wraps)
    shadowed = np.zeros(unseen_count, dtype=np.bool_)
    if too_close_shadows and evidence:
        for index in range(unseen_count):
            shadowed[index] = _too_close(ranges, centres[index, 0], centres[index, 1], half,
                                         *frame, True)
    blind |= shadowed
    cleared = np.zeros(unseen_count, dtype=np.bool_)
    for index in range(unseen_count):
        if evidence and blind[index]:
            cleared[index] = _proven(returned, centres[index, 0], centres[index, 1], half,
                                     -np.inf, *frame)
    for index in range(unseen_count):
        if evidence and blind[index] and not cleared[index]:
            _clear_disc(free, centres[index, 0], centres[index, 1], half, *frame)
    for index in range(unseen_count):
        if evidence and not blind[index]:
            cleared[index] = _proven(free, centres[index, 0], centres[index, 1], half,
                                     range_min, *frame)
    # The step's travel; a blind cell every beam of which reads too close is seen on its bearing
    # (too_close_bearings), so the heading error a turn adds to its place is observed; so is a
    # shadowed one.
    for index in range(unseen_count):
        record = updated[unseen[index]]
        if not travelled[index]:
            continue
        if shadowed[index] or (
                too_close_bearings and evidence and blind[index]
                and _too_close(ranges, centres[index, 0], centres[index, 1], half, *frame,
                               False)):
            record.travel += path
        else:
            record.travel += path + min(rho[index], range_min) * turn
    # Decay, then drop the cleared and the forgotten records.
    dropped = np.zeros(size, dtype=np.bool_)
    kept = blind_kept = cleared_count = forgotten_count = 0
    for index in range(unseen_count):
        record = updated[unseen[index]]
        timeout = blind_timeout if blind[index] else static_timeout
        trust = 1.0 - max((stamp - record.seen_time) / timeout, record.travel / max_travel)
        if cleared[index]:
            cleared_count += 1
            dropped[unseen[index]] = True
        elif trust < -1e-9:     # stamps are sums of floats: T is inclusive
            forgotten_count += 1
            dropped[unseen[index]] = True
        else:
            kept_cells[kept] = record.cell
            kept_points[kept, 0] = record.point[0]
            kept_points[kept, 1] = record.point[1]
            kept_trust[kept] = trust
            kept += 1
            blind_kept += blind[index]
    stored = 0
    for index in range(size):
        if not dropped[index]:
            updated[stored] = updated[index]
            stored += 1
    return stored, kept, blind_kept, cleared_count, forgotten_count


class ObstacleMemory:
    """Remembered static cells on the odom lattice (module docstring).

    The state is one :data:`RECORD` per remembered cell (a few hundred in a scene, against the
    grid's 14,400 cells), sorted by cell: a scan's cost grows with what is remembered, not with
    the grid.
    """

    def __init__(self, params=None):
        self.params = params or MemoryParams()
        for name in ('static_timeout', 'blind_timeout', 'max_travel', 'track_timeout',
                     'track_max_std'):
            value = getattr(self.params, name)
            if not value > 0.0:
                raise ValueError(f'memory {name} must be > 0, got {value}')
        for name in ('background_age', 'blind_track_timeout', 'footprint_radius',
                     'phantom_clearance'):
            value = getattr(self.params, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'memory {name} must be finite and >= 0, got {value}')
        self._bounds = np.array([self.params.static_timeout, self.params.blind_timeout,
                                 self.params.max_travel, self.params.background_age])
        self.geometry = None
        self.records = np.zeros(0, dtype=RECORD)
        self.last_pose = None
        # newcomer_cells: the last scan's ray evidence, and its newcomers (grid, flat indices).
        self._previous_free_space = None
        self._newcomers = None

    def _follow(self, geometry, pose):
        """Re-index the records in ``geometry`` (forget cells outside it); the step's motion.

        Returns the path length [m] and the absolute heading change [rad] since the last
        update (0, 0 at the first).
        """
        if self.geometry is None or self.geometry.resolution != geometry.resolution:
            self.records = np.zeros(0, dtype=RECORD)
        elif self.geometry != geometry:
            cells, inside = reindexed_cells(self.records['cell'], self.geometry, geometry)
            self.records = self.records[inside]
            self.records['cell'] = cells[inside]
            if geometry.width != self.geometry.width:
                self.records = self.records[np.argsort(self.records['cell'], kind='stable')]
        self.geometry = geometry
        path = turn = 0.0
        if self.last_pose is not None:
            turn = abs(math.remainder(pose[2] - self.last_pose[2], 2.0 * math.pi))
            path = math.hypot(pose[0] - self.last_pose[0], pose[1] - self.last_pose[1])
        self.last_pose = tuple(float(value) for value in pose)
        return path, turn

    def update(self, geometry, seen_static, seen_cells, free_space, pose, stamp,
               seen_points=None):
        """Remember this scan's static cells and sort out the rest (module docstring).

        Parameters
        ----------
        geometry : GridGeometry
            This scan's grid.
        seen_static : numpy.ndarray, shape (M,), int64
            Flat indices of cells seen occupied in this scan with no significant velocity,
            sorted and unique (as :attr:`Occupancy.cells`).
        seen_cells : numpy.ndarray, shape (P,), int64
            Flat indices of every cell seen occupied in this scan (they are not reported as
            remembered), sorted and unique.
        free_space : FreeSpace
            This scan's ray evidence; beams through remembered blind cells are blocked in it.
        pose : array_like, shape (3,)
            Robot pose ``(x, y, yaw)`` in ``odom`` [m, m, rad].
        stamp : float
            Scan stamp [s].
        seen_points : numpy.ndarray, shape (M, 2), optional
            Where in the ``seen_static`` cells the obstacle was seen (the mean of the returns)
            [m]; their centres if omitted. A remembered cell reports the last of them.

        Returns
        -------
        MemoryCells
        """
        seen_static = np.ascontiguousarray(seen_static, dtype=np.int64)
        seen_cells = np.ascontiguousarray(seen_cells, dtype=np.int64)
        points = np.ascontiguousarray(geometry.centres(seen_static) if seen_points is None
                                      else seen_points, dtype=float).reshape(-1, 2)
        path, turn = self._follow(geometry, pose)
        records = self.records
        updated = np.empty(len(records) + len(seen_static), dtype=RECORD)
        kept_cells = np.empty(len(updated), dtype=np.int64)
        kept_points = np.empty((len(updated), 2))
        kept_trust = np.empty(len(updated))
        # A kernel with the rest: a scan's few hundred cells are microseconds of arithmetic,
        # and the numpy version's sixty calls were 0.3 ms of overhead.
        stored, kept, blind, cleared, forgotten = _update_records(
            records, seen_static, points, seen_cells, stamp, path, turn,
            self._bounds,
            float(geometry.resolution), float(geometry.origin_x), float(geometry.origin_y),
            int(geometry.width), free_space.free, free_space.returned, *free_space._frame(),
            free_space.range_min, free_space.ranges, self.params.too_close_bearings,
            self.params.too_close_shadows, updated, kept_cells, kept_points, kept_trust)
        self.records = updated[:stored]
        self._previous_free_space = free_space
        kept_cells, kept_points, kept_trust = (kept_cells[:kept], kept_points[:kept],
                                               kept_trust[:kept])
        if self.params.clear_footprint:
            sensor, radius = free_space.sensor_xy, self.params.footprint_radius
            self.records = self.records[
                cell_distances(geometry, self.records['cell'], sensor) > radius]
            rho = cell_distances(geometry, kept_cells, sensor)
            body = rho <= radius
            # The kernel counted them as blind by its own rule (part of the cell within
            # range_min).
            blind -= int(np.count_nonzero(body & (rho - geometry.resolution / math.sqrt(2.0)
                                                  < free_space.range_min)))
            cleared += int(np.count_nonzero(body))
            kept_cells, kept_points, kept_trust = (kept_cells[~body], kept_points[~body],
                                                   kept_trust[~body])
        return MemoryCells(kept_cells, kept_points, trust_value(kept_trust), blind, cleared,
                           forgotten)

    def established(self, geometry, cells, stamp):
        """Whether each cell has been remembered as static for ``background_age`` or longer.

        Reads the memory as the previous scan left it (call before :meth:`update`).

        Parameters
        ----------
        geometry : GridGeometry
            This scan's grid (its resolution must be the memory's; otherwise nothing is).
        cells : numpy.ndarray, shape (N,), int64
            Flat indices in ``geometry``.
        stamp : float
            This scan's stamp [s].

        Returns
        -------
        numpy.ndarray, shape (N,), bool
            False for every cell when ``background_age`` is 0.
        """
        old = self.geometry
        if (self.params.background_age <= 0.0 or old is None
                or old.resolution != geometry.resolution):
            return np.zeros(len(cells), dtype=bool)
        # Cells outside the previous grid are not remembered, so not background.
        previous, inside = reindexed_cells(cells, geometry, old)
        positions, found = find_sorted(self.records['cell'], previous)
        found &= inside
        established = np.zeros(len(cells), dtype=bool)
        established[found] = self._aged(self.records['stored_since'][positions[found]], stamp)
        return established

    def newcomers(self, geometry, cells):
        """Whether each occupied cell came where the beams had just seen free space.

        With ``newcomer_cells``: a cell is a newcomer when every beam of the previous scan
        through its disc (half its diagonal) passed it (:meth:`FreeSpace.visible_free`), or when
        it was a newcomer in the previous scan (it is occupied again now). A person walking
        beside a wall covers floor the beams crossed a moment before; a part of the wall the
        robot only now comes to see was hidden, or in the blind zone, or out of range, and
        never proven free. Reads the evidence the previous :meth:`update` left, and remembers
        this answer for the next scan's: call once per scan, before :meth:`update`.

        Parameters
        ----------
        geometry : GridGeometry
            This scan's grid.
        cells : numpy.ndarray, shape (N,), int64
            Flat indices of this scan's occupied cells, sorted and unique.

        Returns
        -------
        numpy.ndarray, shape (N,), bool
            False for every cell without ``newcomer_cells`` or before the first update.
        """
        cells = np.ascontiguousarray(cells, dtype=np.int64)
        newcomer = np.zeros(len(cells), dtype=bool)
        if not self.params.newcomer_cells:
            return newcomer
        if self._previous_free_space is not None and len(cells):
            half = np.full(len(cells), geometry.resolution / math.sqrt(2.0))
            newcomer = self._previous_free_space.visible_free(geometry.centres(cells), half)
            if self._newcomers is not None:
                old_geometry, old_cells = self._newcomers
                if old_geometry.resolution == geometry.resolution:
                    previous, inside = reindexed_cells(old_cells, old_geometry, geometry)
                    newcomer |= np.isin(cells, previous[inside])
        self._newcomers = (geometry, cells[newcomer])
        return newcomer

    def _aged(self, since, stamp):
        """Whether cells stored at ``since`` [s] are ``background_age`` old at ``stamp`` [s].

        Stamps are sums of floats: the age is inclusive, as the decay bounds are.
        """
        return stamp - since >= self.params.background_age - 1e-9


def cell_distances(geometry, cells, point):
    """Distance of each cell's centre from ``point`` (x, y) [m], shape (N,) [m].

    ``cells`` are flat indices, shape (N,). Cells within ``footprint_radius`` of the sensor are
    under the robot's body (``MemoryParams.clear_footprint``).
    """
    centres = geometry.centres(np.asarray(cells, dtype=np.int64)).reshape(-1, 2)
    return np.hypot(centres[:, 0] - point[0], centres[:, 1] - point[1])


def ellipse_cells(geometry, centre, a, b, theta):
    """Flat indices (sorted, unique) of the grid cells on an ellipse's outline.

    Parameters
    ----------
    geometry : GridGeometry
    centre : array_like, shape (2,)
        Ellipse centre in ``odom`` [m].
    a, b : float
        Semi-axes [m].
    theta : float
        Orientation of the ``a`` axis [rad].
    """
    return outline_cells(geometry, [centre], [a], [b], [theta])[0]


def outline_cells(geometry, centres, a, b, theta):
    """Cells on the outlines of K ellipses, each as :func:`ellipse_cells` gives them.

    One compiled pass over all outlines: a scan has several to rasterise, and per-call numpy
    overhead, not arithmetic, is what a numpy version costs.

    Parameters
    ----------
    geometry : GridGeometry
    centres : array_like, shape (K, 2)
        Ellipse centres in ``odom`` [m].
    a, b, theta : array_like, shape (K,)
        Semi-axes [m] and orientations of the ``a`` axes [rad].

    Returns
    -------
    cells : numpy.ndarray, shape (N,), int64
        Each ellipse's cells, sorted and unique, ellipse after ellipse.
    owner : numpy.ndarray, shape (N,), int64
        Index of the ellipse of each cell.
    """
    centres = np.ascontiguousarray(centres, dtype=float).reshape(-1, 2)
    a, b, theta = (np.ascontiguousarray(values, dtype=float).reshape(-1)
                   for values in (a, b, theta))
    if not math.isfinite(float(np.sum(centres) + np.sum(a) + np.sum(b) + np.sum(theta))):
        raise ValueError('ellipse centres, semi-axes and orientations must be finite')
    size = geometry.width * geometry.height
    keys = np.sort(_outline_keys(centres, a, b, theta, float(geometry.resolution),
                                 float(geometry.origin_x), float(geometry.origin_y),
                                 int(geometry.width), int(geometry.height)))
    distinct = np.ones(len(keys), dtype=bool)
    np.not_equal(keys[1:], keys[:-1], out=distinct[1:])
    owner, cells = np.divmod(keys[distinct], size)
    return cells, owner


@njit('int64[::1](float64[:, ::1], float64[::1], float64[::1], float64[::1], float64, float64,'
      ' float64, int64, int64)', cache=True)
def _outline_keys(centres, a, b, theta, resolution, origin_x, origin_y, width, height):
    """``ellipse * width * height + cell`` of every outline sample inside the grid.

    The samples of :func:`outline_cells`, in the cells :meth:`GridGeometry.cell_of` gives them,
    bit for bit, ellipse after ellipse; unsorted, with repeats (each caller sorts them as it
    needs: a sort compiled here would add seconds to the first import).
    """
    # Outline samples at most half a cell apart along the arc: no cell on it is skipped.
    counts = np.empty(a.shape[0], dtype=np.int64)
    for k in range(a.shape[0]):
        counts[k] = max(8, math.ceil(2.0 * math.pi * max(a[k], b[k]) / (0.5 * resolution)))
    size = width * height
    keys = np.empty(counts.sum(), dtype=np.int64)
    found = 0
    for k in range(a.shape[0]):
        cos, sin, step = np.cos(theta[k]), np.sin(theta[k]), 2.0 * math.pi / counts[k]
        for index in range(counts[k]):
            u, v = a[k] * np.cos(index * step), b[k] * np.sin(index * step)
            col = np.floor((centres[k, 0] + cos * u - sin * v - origin_x) / resolution)
            row = np.floor((centres[k, 1] + sin * u + cos * v - origin_y) / resolution)
            if 0 <= col < width and 0 <= row < height:
                keys[found] = k * size + int(row) * width + int(col)
                found += 1
    return keys[:found]


def round_outline_cells(geometry, free_space, centres, radii, seen):
    """Cells of circles' outlines not in ``seen`` nor proven free, and the points of the rims.

    The ``round_outlines`` option (module docstring): what is stored as if seen, for the circles
    fitted in this scan.

    Parameters
    ----------
    geometry : GridGeometry
    free_space : FreeSpace
        This scan's ray evidence, before the memory blocks the beams through its blind cells.
    centres : array_like, shape (K, 2)
        Circle centres in ``odom`` [m].
    radii : array_like, shape (K,)
        Their radii [m].
    seen : numpy.ndarray, shape (P,), int64
        Cells seen occupied in this scan, sorted.

    Returns
    -------
    cells : numpy.ndarray, shape (N,), int64
        Sorted flat indices of the cells on the outlines, except those in ``seen`` and those
        this scan proves free (:meth:`FreeSpace.visible_free`).
    points : numpy.ndarray, shape (N, 2)
        Per cell, the point of its circle nearest to the cell's centre (of the first circle
        that has the cell on its outline) [m]: on the fitted rim, not at the cell centre (up
        to half a cell diagonal off it), so that the barrier sees the surface where the fit
        puts it.
    """
    centres = np.ascontiguousarray(centres, dtype=float).reshape(-1, 2)
    radii = np.ascontiguousarray(radii, dtype=float).reshape(-1)
    if not math.isfinite(float(np.sum(centres) + np.sum(radii))):
        raise ValueError('circle centres and radii must be finite')
    keys = _outline_keys(centres, radii, radii, np.zeros(len(radii)), float(geometry.resolution),
                         float(geometry.origin_x), float(geometry.origin_y),
                         int(geometry.width), int(geometry.height))
    return _unseen_rim_cells(keys, int(geometry.width * geometry.height), centres, radii,
                             np.ascontiguousarray(seen, dtype=np.int64),
                             float(geometry.resolution), float(geometry.origin_x),
                             float(geometry.origin_y), int(geometry.width), free_space.free,
                             *free_space._frame(), free_space.range_min)


@njit('Tuple((int64[::1], float64[:, ::1]))(int64[::1], int64, float64[:, ::1], float64[::1],'
      ' int64[::1], float64, float64, float64, int64, float64[::1], float64, float64, float64,'
      ' float64, boolean, float64)', cache=True)
def _unseen_rim_cells(keys, size, centres, radii, seen, resolution, origin_x, origin_y, width,
                      free, sensor_x, sensor_y, start, increment, wraps, range_min):
    """:func:`round_outline_cells` on the outlines' samples (:func:`_outline_keys`)."""
    cells, owners = keys % size, keys // size
    # Stable, and the samples come circle after circle: of a cell on several outlines, the
    # first circle's sample comes first.
    order = np.argsort(cells, kind='mergesort')
    half = resolution / math.sqrt(2.0)
    count = free.shape[0]
    kept_cells = np.empty(cells.shape[0], dtype=np.int64)
    points = np.empty((cells.shape[0], 2))
    kept = 0
    for rank in range(order.shape[0]):
        cell = cells[order[rank]]
        if rank > 0 and cells[order[rank - 1]] == cell:
            continue
        position = np.searchsorted(seen, cell)
        if position < seen.shape[0] and seen[position] == cell:
            continue
        x, y = _cell_centre(cell, resolution, origin_x, origin_y, width)
        # Proven free: wholly in the valid range and passed by every beam through it.
        if count >= 2 and _proven(free, x, y, half, range_min, sensor_x, sensor_y, start,
                                  increment, wraps):
            continue
        circle = owners[order[rank]]
        dx, dy = x - centres[circle, 0], y - centres[circle, 1]
        distance = np.hypot(dx, dy)
        kept_cells[kept] = cell
        points[kept, 0] = centres[circle, 0] + radii[circle] * dx / distance
        points[kept, 1] = centres[circle, 1] + radii[circle] * dy / distance
        kept += 1
    return kept_cells[:kept], points[:kept]

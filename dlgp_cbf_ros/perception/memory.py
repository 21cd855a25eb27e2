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
the trap's wall and drove into it). A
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
zone until returns from beyond them refute them. On by default since 2026-12-24 (DLGP-CBF+:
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

Values (those of the ``obstacle_memory`` grid): 100 seen in this scan; ``50 + floor(49 trust)``
(50..99) remembered; 0 free or unknown. Every value > 0 is an obstacle for the barrier while it
is in the memory, hence >= 50 (occupied by the usual threshold).
"""

from dataclasses import dataclass
import math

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
    unobserved_frontier : bool
        Also report, as remembered cells, the cells near the sensor that no scan has proven
        free and that border cells one has (:mod:`~dlgp_cbf_ros.perception.unobserved`).
    """

    static_timeout: float = 10.0
    blind_timeout: float = 600.0
    max_travel: float = 10.0
    track_timeout: float = 2.0
    track_max_std: float = 0.5
    background_age: float = 1.0
    blind_track_timeout: float = 20.0
    round_outlines: bool = True
    hidden_lanes: bool = False
    footprint_radius: float = 0.124
    hidden_skip_background: bool = False
    unobserved_frontier: bool = False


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
        with np.errstate(invalid='ignore'):
            usable = np.isfinite(ranges) & (ranges >= range_min)
            free = np.where(usable, np.minimum(ranges, range_max), 0.0)
        # A finite valid return proves the beam free up to it even through the blind zone; +inf
        # does not (a dropped too-close return reads as +inf on a real VLP-16).
        self.returned = free.copy()
        free[np.isposinf(ranges)] = range_max
        self.free = free

    def _windows(self, points, half_sizes):
        """Beam index windows ``[lo, hi]`` (unwrapped), ranges and validity of discs."""
        offsets = points - self.sensor_xy
        rho = np.hypot(offsets[:, 0], offsets[:, 1])
        bearing = np.mod(np.arctan2(offsets[:, 1], offsets[:, 0]) - self.start, 2.0 * math.pi)
        centre = bearing / self.increment
        with np.errstate(divide='ignore', invalid='ignore'):
            spread = np.arcsin(np.minimum(half_sizes / rho, 1.0)) / self.increment
        lo = np.ceil(centre - spread).astype(np.int64)
        hi = np.floor(centre + spread).astype(np.int64)
        narrow = lo > hi
        lo[narrow] = hi[narrow] = np.rint(centre[narrow]).astype(np.int64)
        if self.wraps:
            # Bearings are in [0, 2 pi): a window starting below 0 is moved up one turn, so
            # every window lies in the doubled beam array [0, 2K).
            shift = np.where(lo < 0, self.count, 0)
            lo, hi = lo + shift, np.minimum(hi + shift, lo + shift + self.count - 1)
            valid = np.ones(len(points), dtype=bool)
        else:
            valid = (lo >= 0) & (hi < self.count)
            lo, hi = np.clip(lo, 0, self.count - 1), np.clip(hi, 0, self.count - 1)
        return lo, hi, rho, valid & (rho > half_sizes)

    def block(self, points, half_sizes):
        """Mark the beams through discs (centres (N, 2) [m], radii (N,) [m]) as proving nothing."""
        if self.count < 2 or len(points) == 0:
            return
        lo, hi, _, valid = self._windows(points, half_sizes)
        lo, hi = lo[valid], hi[valid]
        span = 2 * self.count if self.wraps else self.count
        steps = np.zeros(span + 1, dtype=np.int64)
        np.add.at(steps, lo, 1)
        np.add.at(steps, hi + 1, -1)
        covered = np.cumsum(steps[:-1]) > 0
        if self.wraps:
            covered = covered[:self.count] | covered[self.count:]
        self.free[covered] = 0.0

    def _minimum(self, per_beam, lo, hi):
        """Smallest of ``per_beam`` (K,) over each window of beams ``lo..hi`` (unwrapped)."""
        values = np.concatenate([per_beam, per_beam, [np.inf]] if self.wraps
                                else [per_beam, [np.inf]])
        # One reduceat over the windows sorted by start: the even segments are the windows, the
        # odd ones the stretches between them, so the work is O(N log N + K) however the
        # windows overlap (the appended inf makes hi + 1 a valid index).
        order = np.argsort(lo, kind='stable')
        bounds = np.empty(2 * len(lo), dtype=np.int64)
        bounds[0::2] = lo[order]
        bounds[1::2] = hi[order] + 1
        result = np.empty(len(lo))
        result[order] = np.minimum.reduceat(values, bounds)[0::2]
        return result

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
        reach = np.zeros(len(points))
        if self.count < 2 or len(points) == 0:
            return reach, np.hypot(*(np.reshape(points, (-1, 2)) - self.sensor_xy).T)
        lo, hi, rho, valid = self._windows(points, half_sizes)
        eligible = valid & (rho - half_sizes >= self.range_min)
        if np.any(eligible):
            reach[eligible] = self._minimum(self.free, lo[eligible], hi[eligible])
        return reach, rho

    def visible_free(self, points, half_sizes):
        """Whether each disc is wholly in the valid range and every beam through it passed it.

        Same parameters as :meth:`reach`; returns a bool array (N,).
        """
        reach, rho = self.reach(points, half_sizes)
        return reach > rho + half_sizes

    def returned_beyond(self, points, half_sizes):
        """Whether every beam through each disc returned from beyond it (a finite valid range).

        The evidence that clears a blind cell (module docstring); same parameters as
        :meth:`reach`, returns a bool array (N,). False for a disc containing the sensor or
        outside the field of view.
        """
        refuted = np.zeros(len(points), dtype=bool)
        if self.count < 2 or len(points) == 0:
            return refuted
        lo, hi, rho, valid = self._windows(points, half_sizes)
        if np.any(valid):
            beyond = self._minimum(self.returned, lo[valid], hi[valid])
            refuted[valid] = beyond > rho[valid] + half_sizes[valid]
        return refuted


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
        Cells removed in this scan by free-space evidence and by decay.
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
        for name in ('background_age', 'blind_track_timeout', 'footprint_radius'):
            value = getattr(self.params, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'memory {name} must be finite and >= 0, got {value}')
        self.geometry = None
        self.records = np.zeros(0, dtype=RECORD)
        self.last_pose = None

    def _follow(self, geometry, pose, sensor_xy, range_min):
        """Re-index the records in ``geometry`` (forget cells outside it) and add the travel."""
        if self.geometry is None or self.geometry.resolution != geometry.resolution:
            self.records = np.zeros(0, dtype=RECORD)
        elif self.geometry != geometry:
            cells, inside = reindexed_cells(self.records['cell'], self.geometry, geometry)
            self.records = self.records[inside]
            self.records['cell'] = cells[inside]
            if geometry.width != self.geometry.width:
                self.records = self.records[np.argsort(self.records['cell'], kind='stable')]
        self.geometry = geometry
        if self.last_pose is not None:
            turn = abs(math.remainder(pose[2] - self.last_pose[2], 2.0 * math.pi))
            path = math.hypot(pose[0] - self.last_pose[0], pose[1] - self.last_pose[1])
            lever = np.minimum(
                np.hypot(*(geometry.centres(self.records['cell']) - sensor_xy).T), range_min)
            self.records['travel'] += path + lever * turn
        self.last_pose = tuple(float(value) for value in pose)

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
        p = self.params
        points = geometry.centres(seen_static) if seen_points is None else seen_points
        self._follow(geometry, pose, free_space.sensor_xy, free_space.range_min)
        records = self.records
        # A cell a mover covers now and that is not background yet does not become background
        # from what was stored there before its track was confirmed moving: its clock restarts.
        # A background cell stays background: it has been static for background_age, and a
        # mover touching it (one cluster with it, reported moving) must not turn a wall into
        # foreground, where it would stay merged with the mover.
        _, static = find_sorted(seen_static, seen_cells)
        positions, found = find_sorted(records['cell'], seen_cells[~static])
        covered = positions[found]
        since = records['stored_since']
        since[covered[~self._aged(since[covered], stamp)]] = stamp
        # This scan's static cells: the remembered ones are refreshed, the others stored.
        positions, found = find_sorted(records['cell'], seen_static)
        refreshed = positions[found]
        records['seen_time'][refreshed] = stamp
        records['travel'][refreshed] = 0.0
        records['point'][refreshed] = points[found]
        stored = np.zeros(len(positions) - int(np.count_nonzero(found)), dtype=RECORD)
        stored['cell'], stored['point'] = seen_static[~found], points[~found]
        stored['seen_time'] = stored['stored_since'] = stamp
        records = np.insert(records, positions[~found], stored)
        # The remembered cells not seen in this scan: blind, cleared or decaying.
        _, seen = find_sorted(seen_cells, records['cell'])
        unseen = records[~seen]
        cells = unseen['cell']
        centres = geometry.centres(cells)
        half = np.full(len(cells), geometry.resolution / math.sqrt(2.0))
        rho = np.hypot(*(centres - free_space.sensor_xy).T)
        blind = rho - half < free_space.range_min
        cleared = np.zeros(len(cells), dtype=bool)
        cleared[blind] = free_space.returned_beyond(centres[blind], half[blind])
        free_space.block(centres[blind & ~cleared], half[blind & ~cleared])
        cleared[~blind] = free_space.visible_free(centres[~blind], half[~blind])
        age = stamp - unseen['seen_time']
        timeout = np.where(blind, p.blind_timeout, p.static_timeout)
        trust = 1.0 - np.maximum(age / timeout, unseen['travel'] / p.max_travel)
        forgotten = ~cleared & (trust < -1e-9)     # stamps are sums of floats: T is inclusive
        kept = ~(cleared | forgotten)
        keep = seen.copy()
        keep[~seen] = kept
        self.records = records[keep]
        return MemoryCells(cells[kept], unseen['point'][kept], trust_value(trust[kept]),
                           int(np.count_nonzero(blind & kept)), int(np.count_nonzero(cleared)),
                           int(np.count_nonzero(forgotten)))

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

    def _aged(self, since, stamp):
        """Whether cells stored at ``since`` [s] are ``background_age`` old at ``stamp`` [s].

        Stamps are sums of floats: the age is inclusive, as the decay bounds are.
        """
        return stamp - since >= self.params.background_age - 1e-9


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

    One pass over all outlines: a scan has several to rasterise, and per-call numpy overhead,
    not arithmetic, is what one costs.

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
    centres = np.asarray(centres, dtype=float).reshape(-1, 2)
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    # Outline samples at most half a cell apart along the arc: no cell on it is skipped.
    counts = [max(8, int(math.ceil(2.0 * math.pi * max(ak, bk) / (0.5 * geometry.resolution))))
              for ak, bk in zip(a, b)]
    sample_owner = np.repeat(np.arange(len(counts)), counts)
    # np.linspace(0, 2 pi, count, endpoint=False), element for element.
    first = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    index = np.arange(len(sample_owner)) - first[sample_owner]
    phase = index * np.repeat([2.0 * math.pi / count for count in counts], counts)
    cos = np.repeat([math.cos(angle) for angle in theta], counts)
    sin = np.repeat([math.sin(angle) for angle in theta], counts)
    u, v = a[sample_owner] * np.cos(phase), b[sample_owner] * np.sin(phase)
    points = np.column_stack([centres[sample_owner, 0] + cos * u - sin * v,
                              centres[sample_owner, 1] + sin * u + cos * v])
    rows, cols, inside = geometry.cell_of(points)
    size = geometry.width * geometry.height
    keys = np.unique(sample_owner[inside] * size + rows[inside] * geometry.width + cols[inside])
    owner, cells = np.divmod(keys, size)
    return cells, owner

"""Multi-obstacle tracking: Kuhn-Munkres association, track life cycle, bounded labels.

Static or moving: a track's velocity is reported only if it is significant, by either of two
tests made at each update. The filter test compares the Kalman velocity with the filter's velocity
covariance; that covariance includes the process (jerk) noise that lets the filter follow a
manoeuvre, so it settles at about 0.06 m/s and a slow mover (0.15 m/s, Mahalanobis ~2.4) is
reported static about half of the time. The window test fits a constant velocity by generalised
least squares to the centres measured in the last ``velocity_window`` seconds, each with its own
measurement covariance (the filter's measurement model) and no process noise: it answers "has
the obstacle moved?" from the measurements alone and resolves 0.1 m/s within a second. It uses
only fitted-circle centres: their covariance (the fit's own plus ``position_noise``) describes
their scatter. A bounding-ellipse centre of cells moves with the viewpoint and the cell
quantisation by up to a cell (measured: +-0.06 m for a short wall seen from a weaving robot), far
beyond ``position_noise``, so the window test would call such an obstacle moving; non-round
obstacles are judged by the filter test alone.

An elongated track that was never round (a wall piece seen through a door, cut by the grid's
edge, an occluder or a grazing view) is a visible part of a longer outline: its centre slides
along its major axis whenever the visible part changes, and that motion says nothing of the
obstacle's (the aperture problem of a line seen through a window). With
``axial_velocity_elongation`` > 0, only the velocity across such a track is tested and
reported (:meth:`Track.classify`, :meth:`Tracker.estimate`).
"""

from collections import deque
from dataclasses import dataclass
import math

import numpy as np
from scipy.optimize import linear_sum_assignment

from dlgp_cbf_ros.perception.kalman import (centre_noise, EllipseKalmanFilter,
                                            inflates_centre_noise, KalmanParams)

# Most circle fits a track keeps for the window test (the longest velocity_window, 10 s, at
# 50 Hz scans; the default 1 s window at 10 Hz holds 11).
MAX_WINDOW_SAMPLES = 500


@dataclass(frozen=True)
class TrackerParams:
    """Parameters of :class:`Tracker`.

    Attributes
    ----------
    gate_distance : float
        d_max: a measurement farther than this from a track's predicted centre is not its [m].
    gate_mahalanobis : float
        A measurement is not a track's either if its centre is farther than this from the
        predicted centre in the metric of the innovation covariance (predicted centre covariance
        plus the measurement's centre noise). 3.72 = sqrt of the 99.9 % quantile of chi-square
        with 2 degrees of freedom; 0 disables the test. It keeps a track from jumping onto the
        merged cluster of two nearby obstacles, a jump d_max alone allows.
    unpaired_cost : float
        0: the assignment makes as many gated pairs as it can (published behaviour), so it
        may break a close pair to make two distant ones: a track that lost sight of its
        measurement takes a neighbour's, and the neighbour's track takes another. > 0: leaving
        a track or a measurement unpaired costs this [m] each, and the assignment minimises
        the total cost, so two pairs replace a pair only if they cost less than it plus twice
        this. At half ``gate_distance`` every gated pair is still preferred to two unpaired.
    gate_max_growth : float
        0: off (published behaviour). > 0: a confirmed track reported moving is not associated
        with a measurement whose major semi-axis exceeds the track's by more than this [m]:
        such a measurement is the mover merged with what it passes (a wall, another obstacle;
        DBSCAN joins cells within 0.5 m), whose centre and velocity belong to neither. The
        track coasts on its prediction instead, and the merged cluster gets a track of its own.
    gate_round_tracks_only : bool
        False: ``gate_max_growth`` applies to every moving track. True: only to a moving track
        fitted as a circle at least once (``Track.rim_radius`` > 0). A wall fragment that
        DBSCAN splits and rejoins can be reported moving; the gate would keep its track off the
        whole wall, and the track would coast on as a mover the barrier follows.
    occluded_constant_velocity : bool
        False: published behaviour. True: after an update with a partly hidden bounding
        ellipse (its centre noise inflated, ``KalmanParams.occluded_noise_factor``) the track's
        acceleration estimate is zeroed, as on hiding in the blind zone: such a centre barely
        corrects the filter, which would otherwise extrapolate the acceleration of the last
        clear views (a mover turning back: 0.25 m/s estimated as 0.6 m/s within 0.5 s).
    confirm_hits : int
        Updates before a track is confirmed (published as an obstacle with a velocity).
    max_misses : int
        Consecutive frames without a measurement after which a confirmed track is deleted
        (a tentative track is deleted at its first miss).
    max_tracks : int
        Bound on simultaneous tracks; labels are taken from ``[0, max_tracks)``.
    velocity_significance : float
        A velocity is reported only if its Mahalanobis norm under the filter covariance, or the
        one of the window test (module docstring), is at least this; otherwise the obstacle is
        reported static (0 disables both tests: every velocity is reported).
    velocity_window : float
        Span of the window test [s] (0 disables it: the filter test alone, as before).
    axial_velocity_elongation : float
        0: off (published behaviour). > 0: a track never fitted as a circle whose ellipse has
        ``a >= axial_velocity_elongation * b`` (at its last measurement) is tested and
        reported with the velocity component across its major axis only (module docstring):
        wall pieces whose visible part slides along the wall are not reported moving. An
        elongated mover moving along its own long axis is then reported slower than it is
        (docs/perception.md, Velocity along a wall piece).
    coast_time : float
        0: a confirmed track is deleted after ``max_misses`` frames without a measurement and
        is not reported while unseen. > 0 (perception memory): an unseen confirmed track coasts
        and is reported, for at most this long [s] and while the standard deviation of its
        predicted centre is at most ``coast_max_std``; ``max_misses`` does not apply. A track
        reported moving coasts on its Kalman prediction; one reported static keeps its place
        and covariance (see :meth:`Tracker.predict`).
    coast_max_std : float
        Largest standard deviation (major axis) of a coasting track's predicted centre [m].
    blind_coast_time : float
        0: off. > 0 (perception memory): a coasting track reported moving that the caller
        marked hidden in the sensor's blind zone is deleted only after this long
        unseen [s] (or since a silhouette renewed it, :meth:`Track.follow`), however wide its
        covariance; from when it was hidden its reported growth
        is frozen and its prediction continues at constant velocity (:meth:`Track.set_hidden`;
        module :mod:`~dlgp_cbf_ros.perception.memory`).
    min_semi_axis : float
        Lower bound of reported semi-axes [m].
    kalman : KalmanParams
    """

    gate_distance: float = 1.0
    gate_mahalanobis: float = 3.72
    unpaired_cost: float = 0.0
    gate_max_growth: float = 0.0
    gate_round_tracks_only: bool = False
    occluded_constant_velocity: bool = False
    confirm_hits: int = 3
    max_misses: int = 5
    max_tracks: int = 128
    velocity_significance: float = 2.5
    velocity_window: float = 1.0
    axial_velocity_elongation: float = 3.0
    coast_time: float = 0.0
    coast_max_std: float = math.inf
    blind_coast_time: float = 0.0
    min_semi_axis: float = 0.05
    kalman: KalmanParams = KalmanParams()


@dataclass(frozen=True)
class TrackEstimate:
    """Reported state of a confirmed track (``odom``; velocity zero if not significant).

    ``a >= b`` [m], ``theta`` in (-pi/2, pi/2] [rad], velocity [m/s], acceleration [m/s^2].
    ``unseen_time`` [s] is 0 for a track measured in this frame; a coasting track reports its
    prediction, with both semi-axes grown by the growth of its centre's standard deviation since
    its last measurement.
    """

    id: int
    x: float
    y: float
    a: float
    b: float
    theta: float
    vx: float
    vy: float
    ax: float
    ay: float
    unseen_time: float = 0.0


def centre_std(covariance):
    """Return the standard deviation along the major axis of a (2, 2) centre covariance [m]."""
    return math.sqrt(max(float(np.linalg.eigvalsh(covariance)[-1]), 0.0))


def window_velocity_significance(times, centres, noises):
    """Mahalanobis norm of the constant velocity fitted to measured centres.

    Generalised least squares of ``c_i = p + v (t_i - t_mean) + e_i``, ``e_i ~ N(0, R_i)``.

    Parameters
    ----------
    times : numpy.ndarray, shape (n,)
        Measurement times [s], not all equal.
    centres : numpy.ndarray, shape (n, 2)
        Measured centres [m].
    noises : numpy.ndarray, shape (n, 2, 2)
        Their covariances R_i [m^2], positive definite.

    Returns
    -------
    float
        ``sqrt(v^T S v)`` where ``S`` is the information of ``v`` (the inverse of its
        covariance, the Schur complement of the normal equations).
    """
    tau = times - times.mean()
    weights = np.linalg.inv(noises)
    w0 = weights.sum(axis=0)
    w1 = np.einsum('i,ijk->jk', tau, weights)
    w2 = np.einsum('i,ijk->jk', tau * tau, weights)
    weighted = np.einsum('ijk,ik->ij', weights, centres)
    b0 = weighted.sum(axis=0)
    b1 = tau @ weighted
    normal = np.empty((4, 4))
    normal[:2, :2], normal[:2, 2:], normal[2:, :2], normal[2:, 2:] = w0, w1, w1, w2
    velocity = np.linalg.solve(normal, np.concatenate([b0, b1]))[2:]
    information = w2 - w1 @ np.linalg.solve(w0, w1)
    return math.sqrt(max(float(velocity @ information @ velocity), 0.0))


class Track:
    """One obstacle hypothesis: filter, label, life-cycle counters and recent measurements."""

    def __init__(self, track_id, measurement, kalman_params):
        self.id = track_id
        self.filter = EllipseKalmanFilter(measurement.ellipse, kalman_params)
        self.hits = 1
        self.misses = 0
        self.time = 0.0             # [s] since the first measurement
        self.unseen_time = 0.0      # [s] since the last measurement
        # [s] since the last measurement or renewing silhouette (follow): the blind budget's clock
        self.unsupported_time = 0.0
        self.moving = False         # velocity significant at the last measurement
        # Unit vector across the major axis when only that velocity component is observable
        # (TrackerParams.axial_velocity_elongation), else None; set at each measurement.
        self.observable_direction = None
        self.static_time = 0.0      # [s] since it was last found moving (or first measured)
        # Set by the caller while the track coasts (set_hidden): its predicted outline reaches
        # into the sensor's blind zone and no beam refutes it (TrackerParams.blind_coast_time).
        self.hidden = False
        self.std_at_hiding = 0.0    # [m] centre std when it was last marked hidden
        self.std_at_update = centre_std(self.filter.centre_covariance)
        self.centre_at_update = self.filter.centre     # [m] estimated centre, last measured
        self.rim_radius = 0.0       # [m] radius of the last circle fit, 0 if never round
        # (time, centre (2,), noise (2, 2)) of recent circle fits; bounded in count too, for
        # stamps closer together than any sensor's.
        self.window = deque(maxlen=MAX_WINDOW_SAMPLES)
        # (time, estimated speed [m/s]) after each update, for peak_speed; bounded as window.
        self.speeds = deque(maxlen=MAX_WINDOW_SAMPLES)
        self._remember(measurement)

    def confirmed(self, confirm_hits):
        """Whether the track has been updated at least ``confirm_hits`` times."""
        return self.hits >= confirm_hits

    def predict(self, dt, propagate=True):
        """Advance the track clocks and (``propagate``) the filter by ``dt`` [s]."""
        if propagate:
            self.filter.predict(dt)
        self.time += dt
        self.unseen_time += dt
        self.unsupported_time += dt
        self.static_time += dt

    def set_hidden(self, hidden):
        """Mark the coasting track as hidden in the blind zone, or not (``blind_coast_time``).

        On being hidden it continues at its current velocity (a constant acceleration
        extrapolated over seconds drifts), and its outline stops growing (see
        :meth:`Tracker.estimate`).
        """
        if hidden and not self.hidden:
            self.filter.stop_accelerating()
            self.std_at_hiding = centre_std(self.filter.centre_covariance)
        self.hidden = hidden

    def update(self, measurement):
        """Correct the filter with ``measurement`` and restart the unseen clock."""
        self.filter.update(measurement)
        self.hits += 1
        self.misses = 0
        self.unseen_time = 0.0
        self.unsupported_time = 0.0
        self.hidden = False
        self.std_at_update = centre_std(self.filter.centre_covariance)
        self.centre_at_update = self.filter.centre
        self._remember(measurement)

    def follow(self, measurement, renew=False):
        """Correct the filter with ``measurement`` while the track goes on coasting.

        For evidence that is not a view of the obstacle's cells (a silhouette in the blind
        zone, :mod:`~dlgp_cbf_ros.perception.silhouettes`): the unseen clock, the miss count,
        the hidden mark and the velocity window are left as they are. With ``renew`` the
        blind-zone budget (``TrackerParams.blind_coast_time``) starts again: it counts the
        time since the last measurement or renewing silhouette (``unsupported_time``).
        """
        self.filter.update(measurement)
        if renew:
            self.unsupported_time = 0.0

    def peak_speed(self, span):
        """Largest estimated speed [m/s] after the updates of the last ``span`` [s] it was seen.

        ``span`` is counted back from the last update, not from now: a track coasting unseen
        keeps the peak of the views before it was lost (a mover slowing to turn back keeps the
        speed it walks at).
        """
        last = self.time - self.unseen_time
        return max((speed for time, speed in self.speeds if time >= last - span - 1e-9),
                   default=0.0)

    def _remember(self, measurement):
        self.speeds.append((self.time, float(np.hypot(*self.filter.velocity))))
        if measurement.round:
            self.rim_radius = measurement.rim_radius
            ellipse = measurement.ellipse
            self.window.append((self.time, np.array([ellipse.cx, ellipse.cy]),
                                centre_noise(measurement, self.filter.params)))

    def classify(self, significance, window, axial_elongation, min_semi_axis):
        """Set ``moving`` from the filter and window tests (module docstring).

        ``axial_elongation`` and ``min_semi_axis`` [m] are
        ``TrackerParams.axial_velocity_elongation`` and ``min_semi_axis``: they decide
        ``observable_direction``, along which alone the filter test is then made.
        """
        while self.window and self.window[0][0] < self.time - window - 1e-9:
            self.window.popleft()
        self.observable_direction = None
        if axial_elongation > 0.0 and self.rim_radius == 0.0:
            ellipse = self.filter.ellipse(min_semi_axis)
            if ellipse.a >= axial_elongation * ellipse.b:
                self.observable_direction = np.array([-math.sin(ellipse.theta),
                                                      math.cos(ellipse.theta)])
        if significance <= 0.0:
            self.moving = True
            self.static_time = 0.0
            return
        kalman = self.filter
        velocity = kalman.velocity
        if self.observable_direction is None:
            filter_sq = velocity @ np.linalg.solve(kalman.velocity_covariance, velocity)
        else:
            across = self.observable_direction
            filter_sq = (across @ velocity) ** 2 / (across @ kalman.velocity_covariance @ across)
        moving = filter_sq >= significance ** 2
        if not moving and window > 0.0 and len(self.window) >= 3:
            times, centres, noises = (np.array(column) for column in zip(*self.window))
            moving = window_velocity_significance(times, centres, noises) >= significance
        self.moving = bool(moving)
        if self.moving:
            self.static_time = 0.0


class Tracker:
    """Associates each frame's measurements with tracks and filters them.

    Labels are recycled from a bounded pool ``[0, max_tracks)`` in round-robin order, so a label
    is reused as late as possible (RViz and consumers do not confuse a new obstacle with one just
    lost) and never overflows.
    """

    def __init__(self, params):
        self.params = params
        self.tracks = []
        self._next_label = 0
        self.limit_reached = False

    def reset(self):
        """Forget every track (after a time gap or a jump in time)."""
        self.tracks = []

    def remove(self, track_ids):
        """Delete the tracks with the given ids (e.g. refuted by free space)."""
        removed = set(track_ids)
        self.tracks = [track for track in self.tracks if track.id not in removed]

    def _free_label(self):
        used = {track.id for track in self.tracks}
        for offset in range(self.params.max_tracks):
            label = (self._next_label + offset) % self.params.max_tracks
            if label not in used:
                self._next_label = (label + 1) % self.params.max_tracks
                return label
        return None

    def step(self, measurements, dt, background=None):
        """Predict every track by ``dt`` [s], then :meth:`associate` ``measurements``.

        ``dt`` is the time since the previous frame [s]; None for the first frame (no
        prediction). Returns what :meth:`associate` returns.
        """
        self.predict(dt)
        return self.associate(measurements, background)

    def predict(self, dt):
        """Advance every track to this frame, ``dt`` [s] after the previous one (None: none)."""
        if dt is None:
            return
        p = self.params
        for track in self.tracks:
            # A coasting track reported static is a static obstacle until measured again: it
            # keeps its place and covariance. Propagating its insignificant velocity and the
            # process noise would widen its gate until it took a neighbour's (or a merged
            # cluster's) measurement, the jump the Mahalanobis gate exists to prevent.
            track.predict(dt, propagate=not (p.coast_time > 0.0 and track.misses
                                             and not track.moving))

    def predicted_claims(self):
        """Return the confirmed tracks' predicted centres and sizes (to split clusters by).

        Call after :meth:`predict`.

        Returns
        -------
        centres : numpy.ndarray, shape (T, 2)
            Predicted centres [m].
        ellipses : numpy.ndarray, shape (T, 3)
            Predicted major and minor semi-axes and orientation ``(a, b, theta)``, the axes
            bounded below by ``min_semi_axis`` [m, m, rad].
        moving : numpy.ndarray, shape (T,), bool
            Whether each track is reported moving.
        """
        confirmed = [track for track in self.tracks
                     if track.confirmed(self.params.confirm_hits)]
        ellipses = [track.filter.ellipse(self.params.min_semi_axis) for track in confirmed]
        return (np.array([[e.cx, e.cy] for e in ellipses]).reshape(-1, 2),
                np.array([[e.a, e.b, e.theta] for e in ellipses]).reshape(-1, 3),
                np.array([track.moving for track in confirmed], dtype=bool))

    def associate(self, measurements, background=None):
        """Associate this frame's measurements with the predicted tracks, update, create, delete.

        Parameters
        ----------
        measurements : list of Measurement
            This frame's obstacles.
        background : sequence of bool, optional
            Per measurement, whether it is of background cells (held static for a while,
            :mod:`~dlgp_cbf_ros.perception.segmentation`): a track hidden in the blind zone
            (:meth:`Track.set_hidden`) is then not associated with it, since a hidden mover
            does not reappear as a long-static obstacle. None: no such rule.

        Returns
        -------
        list of Track or None
            The track of each measurement (None if the track limit left it without one).
        """
        p = self.params
        assigned = [None] * len(measurements)
        matched_tracks = set()
        if self.tracks and measurements:
            predicted = np.array([track.filter.centre for track in self.tracks])
            measured = np.array([[m.ellipse.cx, m.ellipse.cy] for m in measurements])
            offsets = measured[None, :, :] - predicted[:, None, :]
            distance = np.hypot(offsets[..., 0], offsets[..., 1])
            admissible = distance <= p.gate_distance
            if p.gate_mahalanobis > 0.0:
                mahalanobis_sq = self._mahalanobis_sq(offsets, measurements)
                admissible &= mahalanobis_sq <= p.gate_mahalanobis ** 2
            if background is not None:
                hidden = np.array([track.hidden for track in self.tracks])
                admissible &= ~(hidden[:, None] & np.asarray(background, dtype=bool)[None, :])
            if p.gate_max_growth > 0.0:
                admissible &= ~self._merged(measurements)
            rows, cols = linear_sum_assignment(self._assignment_cost(distance, admissible))
            for row, col in zip(rows, cols):
                if (row < len(self.tracks) and col < len(measurements)
                        and admissible[row, col]):
                    track = self.tracks[row]
                    measurement = measurements[col]
                    track.update(measurement)
                    if p.occluded_constant_velocity and inflates_centre_noise(measurement):
                        # Its inflated centre noise leaves the acceleration unobserved.
                        track.filter.stop_accelerating()
                    assigned[col] = track
                    matched_tracks.add(row)
        survivors = []
        for index, track in enumerate(self.tracks):
            if index not in matched_tracks:
                track.misses += 1
                if self._expired(track):
                    continue
            survivors.append(track)
        self.tracks = survivors
        self.limit_reached = False
        for index, measurement in enumerate(measurements):
            if assigned[index] is None:
                label = self._free_label()
                if label is None:
                    self.limit_reached = True
                    continue
                track = Track(label, measurement, p.kalman)
                self.tracks.append(track)
                assigned[index] = track
        for track in assigned:
            if track is not None:
                track.classify(p.velocity_significance, p.velocity_window,
                               p.axial_velocity_elongation, p.min_semi_axis)
        return assigned

    def _assignment_cost(self, distance, admissible):
        """Cost matrix of the assignment; a row is a track, a column a measurement.

        Gated pairs cost more than any admissible set of pairs, so they are chosen only when
        nothing else is left, and are then rejected by the caller. With ``unpaired_cost`` the
        matrix is augmented with a dummy column per track and a dummy row per measurement
        (the standard global-nearest-neighbour form): a track paired with its own dummy
        column, or a measurement with its own dummy row, is left unpaired at that cost; dummy
        pairs among themselves are free.
        """
        tracks, measurements = distance.shape
        gated = self.params.gate_distance * (1 + tracks + measurements)
        cost = np.where(admissible, distance, gated)
        miss = self.params.unpaired_cost
        if miss <= 0.0:
            return cost
        forbidden = gated + 2.0 * miss * (tracks + measurements)
        track_miss = np.full((tracks, tracks), forbidden)
        np.fill_diagonal(track_miss, miss)
        measurement_miss = np.full((measurements, measurements), forbidden)
        np.fill_diagonal(measurement_miss, miss)
        return np.block([[cost, track_miss],
                         [measurement_miss, np.zeros((measurements, tracks))]])

    def _expired(self, track):
        """Whether an unseen track is deleted now (see ``TrackerParams.coast_time``)."""
        p = self.params
        if not track.confirmed(p.confirm_hits):
            return True
        if p.coast_time <= 0.0:
            return track.misses > p.max_misses
        if self.hidden_in_blind_zone(track):
            return track.unsupported_time > p.blind_coast_time + 1e-9
        return (track.unseen_time > p.coast_time + 1e-9
                or centre_std(track.filter.centre_covariance) > p.coast_max_std)

    def hidden_in_blind_zone(self, track):
        """Whether ``track`` coasts under the blind-zone budget (``blind_coast_time``)."""
        return (self.params.blind_coast_time > 0.0 and track.hidden and track.moving
                and track.misses > 0)

    def coast_trust(self, track):
        """Trust in [0, 1] of a coasting track: 1 minus its used share of the coasting budget.

        The budget is ``coast_time`` and ``coast_max_std``, or ``blind_coast_time`` alone for a
        track hidden in the blind zone (:meth:`hidden_in_blind_zone`).
        """
        p = self.params
        if self.hidden_in_blind_zone(track):
            used = track.unsupported_time / p.blind_coast_time
        else:
            used = max(track.unseen_time / p.coast_time,
                       centre_std(track.filter.centre_covariance) / p.coast_max_std)
        return min(max(1.0 - used, 0.0), 1.0)

    def coasting(self):
        """Return the confirmed tracks without a measurement in the last frame (memory on)."""
        if self.params.coast_time <= 0.0:
            return []
        return [track for track in self.tracks
                if track.misses > 0 and track.confirmed(self.params.confirm_hits)]

    def _merged(self, measurements):
        """(T, M) whether measurement m is too large for track t (``gate_max_growth``)."""
        p = self.params
        moving = np.array([track.moving and track.confirmed(p.confirm_hits)
                           and (track.rim_radius > 0.0 or not p.gate_round_tracks_only)
                           for track in self.tracks])
        track_axes = np.array([track.filter.ellipse(p.min_semi_axis).a for track in self.tracks])
        measured_axes = np.array([m.ellipse.a for m in measurements])
        return moving[:, None] & (measured_axes[None, :] > track_axes[:, None] + p.gate_max_growth)

    def _mahalanobis_sq(self, offsets, measurements):
        """Squared Mahalanobis norms (T, M) of the centre innovations ``offsets`` (T, M, 2)."""
        predicted = np.array([track.filter.centre_covariance for track in self.tracks])
        noise = np.array([centre_noise(m, self.params.kalman) for m in measurements])
        innovation = predicted[:, None, :, :] + noise[None, :, :, :]
        return np.einsum('tmi,tmi->tm', offsets,
                         np.linalg.solve(innovation, offsets[..., None])[..., 0])

    def estimate(self, track):
        """Report a track, with its velocity zeroed when not significant (see params).

        A coasting track keeps the static/moving decision of its last measurement (its growing
        covariance would otherwise turn every coasting mover static) and is grown by its
        uncertainty (see :class:`TrackEstimate`). Where only the motion across the track is
        observable (``Track.observable_direction``), velocity and acceleration are reported
        along that direction only.
        """
        kalman = track.filter
        velocity, acceleration = kalman.velocity, kalman.acceleration
        if not track.moving:
            velocity = np.zeros(2)
            acceleration = np.zeros(2)
        elif track.observable_direction is not None:
            across = track.observable_direction
            velocity = (across @ velocity) * across
            acceleration = (across @ acceleration) * across
        ellipse = kalman.ellipse(self.params.min_semi_axis)
        growth = 0.0
        if track.misses:
            std = centre_std(kalman.centre_covariance)
            if self.hidden_in_blind_zone(track):
                # The cells are the outline: one grown around the robot would mark the
                # robot's surroundings, where the mover is, free.
                std = min(std, track.std_at_hiding)
            growth = max(0.0, std - track.std_at_update)
        return TrackEstimate(track.id, ellipse.cx, ellipse.cy, ellipse.a + growth,
                             ellipse.b + growth, ellipse.theta, float(velocity[0]),
                             float(velocity[1]), float(acceleration[0]), float(acceleration[1]),
                             track.unseen_time)

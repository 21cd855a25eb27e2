"""Multi-obstacle tracking: Kuhn-Munkres association, track life cycle, bounded labels."""

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from dlgp_cbf_ros.perception.kalman import centre_noise, EllipseKalmanFilter, KalmanParams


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
    confirm_hits : int
        Updates before a track is confirmed (published as an obstacle with a velocity).
    max_misses : int
        Consecutive frames without a measurement after which a confirmed track is deleted
        (a tentative track is deleted at its first miss).
    max_tracks : int
        Bound on simultaneous tracks; labels are taken from ``[0, max_tracks)``.
    velocity_significance : float
        A velocity is reported only if its Mahalanobis norm under the filter covariance is at
        least this; otherwise the obstacle is reported static (0 disables the test).
    min_semi_axis : float
        Lower bound of reported semi-axes [m].
    kalman : KalmanParams
    """

    gate_distance: float = 1.0
    gate_mahalanobis: float = 3.72
    confirm_hits: int = 3
    max_misses: int = 5
    max_tracks: int = 128
    velocity_significance: float = 2.5
    min_semi_axis: float = 0.05
    kalman: KalmanParams = KalmanParams()


@dataclass(frozen=True)
class TrackEstimate:
    """Reported state of a confirmed track (``odom``; velocity zero if not significant).

    ``a >= b`` [m], ``theta`` in (-pi/2, pi/2] [rad], velocity [m/s], acceleration [m/s^2].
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


class Track:
    """One obstacle hypothesis: filter, label and life-cycle counters."""

    def __init__(self, track_id, measurement, kalman_params):
        self.id = track_id
        self.filter = EllipseKalmanFilter(measurement.ellipse, kalman_params)
        self.hits = 1
        self.misses = 0

    def confirmed(self, confirm_hits):
        """Whether the track has been updated at least ``confirm_hits`` times."""
        return self.hits >= confirm_hits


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

    def _free_label(self):
        used = {track.id for track in self.tracks}
        for offset in range(self.params.max_tracks):
            label = (self._next_label + offset) % self.params.max_tracks
            if label not in used:
                self._next_label = (label + 1) % self.params.max_tracks
                return label
        return None

    def step(self, measurements, dt):
        """Predict every track by ``dt`` [s], associate, update, create and delete tracks.

        Parameters
        ----------
        measurements : list of Measurement
            This frame's obstacles.
        dt : float
            Time since the previous frame [s]; None for the first frame (no prediction).

        Returns
        -------
        list of Track or None
            The track of each measurement (None if the track limit left it without one).
        """
        p = self.params
        if dt is not None:
            for track in self.tracks:
                track.filter.predict(dt)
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
            # Gated pairs cost more than any admissible set of pairs, so they are chosen only
            # when nothing else is left, and are then rejected below.
            cost = np.where(admissible, distance,
                            p.gate_distance * (1 + len(measurements) + len(self.tracks)))
            rows, cols = linear_sum_assignment(cost)
            for row, col in zip(rows, cols):
                if admissible[row, col]:
                    track = self.tracks[row]
                    track.filter.update(measurements[col])
                    track.hits += 1
                    track.misses = 0
                    assigned[col] = track
                    matched_tracks.add(row)
        survivors = []
        for index, track in enumerate(self.tracks):
            if index not in matched_tracks:
                track.misses += 1
                if not track.confirmed(p.confirm_hits) or track.misses > p.max_misses:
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
        return assigned

    def _mahalanobis_sq(self, offsets, measurements):
        """Squared Mahalanobis norms (T, M) of the centre innovations ``offsets`` (T, M, 2)."""
        predicted = np.array([track.filter.centre_covariance for track in self.tracks])
        noise = np.array([centre_noise(m, self.params.kalman) for m in measurements])
        innovation = predicted[:, None, :, :] + noise[None, :, :, :]
        return np.einsum('tmi,tmi->tm', offsets,
                         np.linalg.solve(innovation, offsets[..., None])[..., 0])

    def estimate(self, track):
        """Report a track, with its velocity zeroed when not significant (see params)."""
        kalman = track.filter
        velocity, acceleration = kalman.velocity, kalman.acceleration
        if self.params.velocity_significance > 0.0:
            covariance = kalman.velocity_covariance
            mahalanobis_sq = velocity @ np.linalg.solve(covariance, velocity)
            if mahalanobis_sq < self.params.velocity_significance ** 2:
                velocity = np.zeros(2)
                acceleration = np.zeros(2)
        ellipse = kalman.ellipse(self.params.min_semi_axis)
        return TrackEstimate(track.id, ellipse.cx, ellipse.cy, ellipse.a, ellipse.b,
                             ellipse.theta, float(velocity[0]), float(velocity[1]),
                             float(acceleration[0]), float(acceleration[1]))

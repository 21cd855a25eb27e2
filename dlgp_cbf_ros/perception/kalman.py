"""Constant-acceleration Kalman filter of one tracked ellipse (filterpy).

State (paper order): ``[cx, cy, vx, vy, ax, ay, a, b, theta]`` in ``odom`` [m, m/s, m/s^2, m, m,
rad]; measurement ``[cx, cy, a, b, theta]``. The centre follows a continuous white-jerk
constant-acceleration model, the shape a random walk.

An ellipse is unchanged by ``theta -> theta + pi`` and by ``(a, b, theta) -> (b, a, theta +
pi/2)``. Each measurement is rewritten in the equivalent form closest to the prediction before
the update, so neither wraparound nor a swap of the axes of a near-round obstacle makes theta jump.
"""

from dataclasses import dataclass
from functools import lru_cache
import math

import numpy as np
from filterpy.kalman import KalmanFilter

from dlgp_cbf_ros.perception.min_ellipse import Ellipse, wrap_half_turn

MEASURED_STATES = (0, 1, 6, 7, 8)


@dataclass(frozen=True)
class KalmanParams:
    """Noise model of the filter (all standard deviations, densities per second).

    Attributes
    ----------
    jerk_noise_density : float
        Spectral density of the white jerk driving the centre [m^2/s^5].
    shape_noise_density : float
        Random-walk density of the semi-axes [m^2/s].
    theta_noise_density : float
        Random-walk density of the orientation [rad^2/s].
    position_noise : float
        Measurement noise of the centre [m].
    axis_noise : float
        Measurement noise of the semi-axes [m].
    theta_noise : float
        Measurement noise of the orientation [rad].
    initial_speed_std : float
        Prior standard deviation of a new track's velocity [m/s] (its mean is zero).
    initial_accel_std : float
        Prior standard deviation of a new track's acceleration [m/s^2].
    occluded_noise_factor : float
        Centre measurement noise of a bounding ellipse is multiplied by this for partly hidden
        obstacles, which also get a standard deviation of the major semi-axis along that axis
        (a circle fit's own covariance already accounts for a partial view).
    """

    jerk_noise_density: float = 0.05
    shape_noise_density: float = 0.01
    theta_noise_density: float = 0.1
    position_noise: float = 0.02
    axis_noise: float = 0.05
    theta_noise: float = 0.2
    initial_speed_std: float = 1.5
    initial_accel_std: float = 1.0
    occluded_noise_factor: float = 10.0


@lru_cache(maxsize=16)
def transition_model(dt, params):
    """Return ``(F, Q)`` (9, 9) for a step of ``dt`` [s] (cached: scans come at a fixed rate).

    Q of the centre is the continuous white-jerk model integrated over ``dt``, per axis
    ``q [[dt^5/20, dt^4/8, dt^3/6], [dt^4/8, dt^3/3, dt^2/2], [dt^3/6, dt^2/2, dt]]``.
    """
    motion = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    jerk = params.jerk_noise_density * np.array([
        [dt ** 5 / 20.0, dt ** 4 / 8.0, dt ** 3 / 6.0],
        [dt ** 4 / 8.0, dt ** 3 / 3.0, dt ** 2 / 2.0],
        [dt ** 3 / 6.0, dt ** 2 / 2.0, dt]])
    transition = np.eye(9)
    noise = np.zeros((9, 9))
    # Interleaved axes: kron(., eye(2)) orders the centre block as [cx, cy, vx, vy, ax, ay].
    transition[:6, :6] = np.kron(motion, np.eye(2))
    noise[:6, :6] = np.kron(jerk, np.eye(2))
    noise[6:, 6:] = np.diag([params.shape_noise_density, params.shape_noise_density,
                             params.theta_noise_density]) * dt
    transition.setflags(write=False)
    noise.setflags(write=False)
    return transition, noise


def inflates_centre_noise(measurement):
    """Whether ``measurement``'s centre gets the partly-hidden noise of :func:`centre_noise`.

    A bounding ellipse of a partly hidden obstacle does; a fitted circle never does.
    """
    return measurement.occluded and not measurement.round


def centre_noise(measurement, params):
    """Return the covariance of a measurement's centre, shape (2, 2) [m^2].

    ``position_noise`` (what no model explains: cell quantisation, non-round shapes) plus the
    circle fit's covariance. The centre of a bounding ellipse of a partly hidden obstacle moves
    with what is hidden, so its noise is multiplied by ``occluded_noise_factor`` and widened
    along the major axis; a fitted circle's centre does not move (every visible rim point lies on
    the same circle), so a partial view enters only through the fit's covariance.

    Parameters
    ----------
    measurement : ~dlgp_cbf_ros.perception.measurement.Measurement
    params : KalmanParams
    """
    noise = params.position_noise ** 2 * np.eye(2) + measurement.centre_covariance
    if inflates_centre_noise(measurement):
        noise = noise * params.occluded_noise_factor ** 2
        # What is hidden extends the visible outline along its major axis (the ends of a wall
        # seen past a nearer object), so the centre is unknown by up to the semi-axis that way.
        ellipse = measurement.ellipse
        axis = np.array([math.cos(ellipse.theta), math.sin(ellipse.theta)])
        noise = noise + ellipse.a ** 2 * np.outer(axis, axis)
    return noise


class EllipseKalmanFilter:
    """Kalman filter of one ellipse track; see the module docstring for the model."""

    def __init__(self, ellipse, params):
        self.params = params
        self.filter = KalmanFilter(dim_x=9, dim_z=5)
        self.filter.x = np.array([ellipse.cx, ellipse.cy, 0.0, 0.0, 0.0, 0.0,
                                  ellipse.a, ellipse.b, ellipse.theta])
        measurement_var = np.array([params.position_noise, params.position_noise,
                                    params.axis_noise, params.axis_noise,
                                    params.theta_noise]) ** 2
        self.filter.R = np.diag(measurement_var)
        self.filter.H = np.zeros((5, 9))
        self.filter.H[np.arange(5), MEASURED_STATES] = 1.0
        prior = np.zeros(9)
        prior[list(MEASURED_STATES)] = measurement_var
        prior[2:4] = params.initial_speed_std ** 2
        prior[4:6] = params.initial_accel_std ** 2
        self.filter.P = np.diag(prior)

    def predict(self, dt):
        """Propagate the state by ``dt`` [s] (> 0)."""
        self.filter.F, self.filter.Q = transition_model(dt, self.params)
        self.filter.predict()

    def stop_accelerating(self):
        """Zero the acceleration estimate, keeping its covariance: predict at constant velocity."""
        self.filter.x[4:6] = 0.0

    def update(self, measurement):
        """Correct the state with a :class:`~dlgp_cbf_ros.perception.measurement.Measurement`."""
        a_pred, b_pred, theta_pred = self.filter.x[6:9]
        ellipse = measurement.ellipse
        if measurement.round:
            # A circle has no orientation: measure the predicted one (no correction of theta).
            a, b, delta = ellipse.a, ellipse.b, 0.0
        else:
            candidates = [(ellipse.a, ellipse.b, ellipse.theta),
                          (ellipse.b, ellipse.a, ellipse.theta + math.pi / 2)]
            p = self.params

            def mismatch(candidate):
                a, b, theta = candidate
                return (((a - a_pred) ** 2 + (b - b_pred) ** 2) / p.axis_noise ** 2
                        + wrap_half_turn(theta - theta_pred) ** 2 / p.theta_noise ** 2)
            a, b, theta = min(candidates, key=mismatch)
            delta = wrap_half_turn(theta - theta_pred)
        noise = self.filter.R.copy()
        noise[:2, :2] = centre_noise(measurement, self.params)
        self.filter.update(np.array([ellipse.cx, ellipse.cy, a, b, theta_pred + delta]), R=noise)
        # Keep the internal angle bounded; a half-turn leaves the ellipse unchanged.
        self.filter.x[8] = wrap_half_turn(self.filter.x[8])

    @property
    def velocity(self):
        """Return the estimated centre velocity, shape (2,) [m/s]."""
        return self.filter.x[2:4].copy()

    @property
    def acceleration(self):
        """Return the estimated centre acceleration, shape (2,) [m/s^2]."""
        return self.filter.x[4:6].copy()

    @property
    def velocity_covariance(self):
        """Return the covariance of the velocity estimate, shape (2, 2) [m^2/s^2]."""
        return self.filter.P[2:4, 2:4].copy()

    @property
    def centre_covariance(self):
        """Return the covariance of the centre estimate, shape (2, 2) [m^2]."""
        return self.filter.P[0:2, 0:2].copy()

    @property
    def axes(self):
        """Return the estimated ``(a, b, theta)`` as filtered [m, m, rad] (not bounded)."""
        a, b, theta = self.filter.x[6:9]
        return float(a), float(b), float(theta)

    @property
    def centre(self):
        """Return the estimated centre, shape (2,) [m]."""
        return self.filter.x[0:2].copy()

    def ellipse(self, min_semi_axis):
        """Return the current estimate as an :class:`Ellipse` with ``a >= b >= min_semi_axis``."""
        cx, cy = self.filter.x[0:2]
        a, b, theta = self.filter.x[6:9]
        a, b = max(a, min_semi_axis), max(b, min_semi_axis)
        if b > a:
            a, b, theta = b, a, theta + math.pi / 2
        return Ellipse(float(cx), float(cy), float(a), float(b), wrap_half_turn(float(theta)))

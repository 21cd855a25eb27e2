"""Virtual leading point of a unicycle and the near-identity diffeomorphism (paper, sec. IV-A).

The barrier has relative degree two in the angular velocity of a unicycle. Following Cortes and
Egerstedt, the controllers steer the point p_L = p + L [cos th, sin th] ahead of the robot, whose
velocity u = dp_L/dt is a free 2-vector (single integrator), and recover the unicycle command by

    [v, w]^T = [[cos th, sin th], [-sin th / L, cos th / L]] u,

whose inverse is u = v [cos th, sin th] + L w [-sin th, cos th].
"""

import math

import numpy as np

from dlgp_cbf_ros.validation import finite_array

# docs/design.md: a constraint evaluated farther than this from our own leading point was
# computed for another pose or another L and must not be used.
EVALUATION_POINT_TOLERANCE = 1e-6


def validate_pose(pose):
    """Return ``pose`` as a finite float array of shape (3,).

    Parameters
    ----------
    pose : array_like, shape (3,)
        ``(x, y, theta)`` in the odom frame [m, m, rad].

    Raises
    ------
    ValueError
        If the shape is wrong or a component is NaN or infinite.
    """
    return finite_array(pose, (3,), 'pose')


def validate_distance(distance):
    """Return the leading point distance L as a float; raise ValueError unless 0 < L < inf [m]."""
    distance = float(distance)
    if not (math.isfinite(distance) and distance > 0.0):
        raise ValueError(f'leading point distance must be positive and finite, got {distance}')
    return distance


def leading_point(pose, distance):
    """Virtual leading point p + L [cos th, sin th].

    Parameters
    ----------
    pose : array_like, shape (3,)
        ``(x, y, theta)`` [m, m, rad].
    distance : float
        L [m], positive.

    Returns
    -------
    numpy.ndarray, shape (2,)
        Leading point in the pose's frame [m].
    """
    x, y, theta = validate_pose(pose)
    distance = validate_distance(distance)
    return np.array([x + distance * math.cos(theta), y + distance * math.sin(theta)])


def unicycle_map(theta, distance):
    """Matrix M with ``[v, w] = M u`` (the near-identity diffeomorphism).

    Parameters
    ----------
    theta : float
        Heading [rad].
    distance : float
        L [m], positive.

    Returns
    -------
    numpy.ndarray, shape (2, 2)
        First row in [1], second in [1/m].
    """
    distance = validate_distance(distance)
    cos_theta, sin_theta = math.cos(theta), math.sin(theta)
    return np.array([[cos_theta, sin_theta],
                     [-sin_theta / distance, cos_theta / distance]])


def to_unicycle(u, theta, distance):
    """Map a leading point velocity to the unicycle command.

    Parameters
    ----------
    u : array_like, shape (2,)
        Leading point velocity in the odom frame [m/s].
    theta : float
        Heading [rad].
    distance : float
        L [m].

    Returns
    -------
    tuple of float
        ``(v, w)`` [m/s, rad/s].
    """
    v, w = unicycle_map(theta, distance) @ np.asarray(u, dtype=float)
    return float(v), float(w)


def from_unicycle(v, w, theta, distance):
    """Leading point velocity produced by the unicycle command ``(v, w)`` (inverse map).

    Parameters
    ----------
    v, w : float
        Linear [m/s] and angular [rad/s] velocity.
    theta : float
        Heading [rad].
    distance : float
        L [m].

    Returns
    -------
    numpy.ndarray, shape (2,)
        ``v [cos th, sin th] + L w [-sin th, cos th]`` [m/s].
    """
    distance = validate_distance(distance)
    cos_theta, sin_theta = math.cos(theta), math.sin(theta)
    return np.array([v * cos_theta - distance * w * sin_theta,
                     v * sin_theta + distance * w * cos_theta])


def check_evaluation_point(point, pose, distance, tolerance=EVALUATION_POINT_TOLERANCE):
    """Verify that a barrier constraint was evaluated at this controller's leading point.

    Parameters
    ----------
    point : array_like, shape (2,)
        Evaluation point stated by the barrier [m].
    pose : array_like, shape (3,)
        Robot pose the command is computed for [m, m, rad].
    distance : float
        This controller's L [m].
    tolerance : float
        Largest accepted distance between the two points [m].

    Raises
    ------
    ValueError
        If the points differ by more than ``tolerance`` (different pose or different L).
    """
    point = np.asarray(point, dtype=float)
    own = leading_point(pose, distance)
    gap = float(np.hypot(*(point - own)))
    if not gap <= tolerance:
        raise ValueError(
            f'constraint evaluated at ({point[0]:.6f}, {point[1]:.6f}), {gap:.3g} m from this '
            f'controller leading point ({own[0]:.6f}, {own[1]:.6f}): check that '
            f'leading_point_distance (L = {distance} m) is the same for barrier and controller')

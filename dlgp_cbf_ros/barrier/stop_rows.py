"""Barrier rows at the leading point's braking stop point: the surface the robot would stop at.

The controller's ``braking_distance`` imposes each leading point row at the stop point to first
order, h + d min(0, grad h . e), with d = v^2 / (2 a) the braking distance at speed v and
deceleration a, along the gradient of the surface nearest to the leading point. Where that
surface is not the one ahead, the extrapolation misses the one ahead: sliding along the margin
of one obstacle into the corner where it meets another (a concave corner of one cluster, or two
clusters), the gradient points away from the first surface, the term is 0, and the second
surface enters the rows only when it becomes the nearest to the leading point, nearer than the
braking distance (``random_0_008`` of DLGP-CBF+ under a 20 % scan drop and 150 ms of command
latency, 2026-12-22: the row's gradient turned 105-165 degrees at 0.65 m/s with 0.23-0.26 m of
clearance left, 0.21 m needed to stop).

Stop rows evaluate the barrier at the stop point itself, p_S = p_L + d sgn(v) e (p_L the leading
point, e the heading), so h(p_S) is the clearance the robot would have if it braked now, from
whichever surface is nearest to that point. The stop point moves with the leading point at u
(its velocity, the QP's variable) plus the change of d as the speed changes (negative while
braking, moving p_S back from what is ahead) and the swing of e with the turn rate; the row
takes dp_S/dt = u, the rows of the leading point written at p_S:

    grad h(p_S) . u + dh/dt(p_S) >= -alpha h(p_S).

At rest d = 0 and the stop rows are the leading point rows, so the robot still stops at h = 0.
They replace the first-order term (the DLGP-CBF+ configuration with stop rows sets the
controller's ``braking_distance`` false: with both, the stop rows would be extrapolated a second
time).
"""

import math

import numpy as np


def stop_point(leading, yaw, speed, deceleration):
    """Where the leading point stops if the robot brakes now.

    Parameters
    ----------
    leading : array_like, shape (2,)
        Leading point in ``odom`` [m].
    yaw : float
        Heading [rad].
    speed : float
        Linear speed, signed (negative reversing) [m/s].
    deceleration : float
        Braking deceleration [m/s^2], > 0.

    Returns
    -------
    numpy.ndarray, shape (2,)
        ``leading + v |v| / (2 a) e`` [m].

    Raises
    ------
    ValueError
        On a non-finite speed or a deceleration that is not positive and finite.
    """
    if not math.isfinite(speed):
        raise ValueError(f'speed must be finite, got {speed}')
    if not (math.isfinite(deceleration) and deceleration > 0.0):
        raise ValueError(f'deceleration must be positive and finite, got {deceleration}')
    distance = speed * abs(speed) / (2.0 * deceleration)
    return np.asarray(leading, dtype=float) + distance * np.array([math.cos(yaw), math.sin(yaw)])


def stop_rows(barrier, leading, yaw, speed, deceleration):
    """Rows of ``barrier`` at :func:`stop_point` (module docstring), for the leading point's u.

    Parameters as :func:`stop_point`; ``barrier`` is a fitted barrier with ``evaluate_rows``.

    Returns
    -------
    BarrierValue
        ``evaluate_rows`` at the stop point: ``h`` (R,), ``grad`` (R, 2), ``dh_dt`` (R,).
    """
    return barrier.evaluate_rows(stop_point(leading, yaw, speed, deceleration))

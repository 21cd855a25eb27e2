"""Barrier rows of the robot's body disc, written for the leading point's velocity.

The QP constrains the velocity u [m/s] of the virtual leading point p_L = p + L e (p the robot
centre, e the heading). A row of a barrier at p_L keeps the disc of ``footprint_radius`` around
p_L at the margin; the body disc around p can then be up to L nearer an obstacle than the margin,
which it is when the leading point moves away from an obstacle beside or behind the robot: at
the 11 static-obstacle at-fault contacts of DLGP-CBF+ in 225 clutter, crowd and corridor worlds
(2026-12-22, with the blind-zone coasting of the memory) the obstacle was 22-85 degrees off the
heading, and in 7 of them the last h at the leading point was above -0.01 m.

A row of the same barrier at p keeps the body disc itself off the obstacles. With the same
margin as the leading point, such rows stopped the go-to-goal robot in front of obstacles it
used to drive around (14 time limits in the first 29 clutter worlds, against none): the leading
point can slide along the margin while the centre, behind it, may not. The body rows therefore
have their own margin (``body_margin``, default 0: the body disc must not reach the cells) and
bind only where the leading point rows let the body come nearer than that. The centre moves as
dp/dt = e v, and the unicycle speed is v = e . u, so

    dh(p)/dt = (grad h(p) . e) e . u + dh/dt

is a row in u with gradient (grad h(p) . e) e and the same h and dh/dt. It has no turn rate in
it: turning on the spot does not move the body disc. The controller takes it as any other row
(its braking distance, latency prediction and retreat rule read grad . e, which is grad h(p) . e
here, as it should be).
"""

import math

import numpy as np

from dlgp_cbf_ros.barrier.base import BarrierStatus, BarrierValue


def body_rows(barrier, centre, yaw, h_offset=0.0):
    """Rows of ``barrier`` at the robot centre, for the leading point's velocity (module doc).

    Parameters
    ----------
    barrier : a fitted barrier with ``evaluate_rows``
    centre : array_like, shape (2,)
        Robot centre in ``odom`` [m].
    yaw : float
        Heading [rad].
    h_offset : float
        Added to every h [units of h]: for DLGP-CBF+, whose h is in metres, ``safety_margin -
        body_margin`` keeps the body disc ``body_margin`` from the cells instead.

    Returns
    -------
    BarrierValue
        ``h`` (R,) + ``h_offset``, ``grad`` (R, 2) = (grad h(centre) . e) e, ``dh_dt`` (R,);
        R = 0 and status ``NO_CONSTRAINT`` without data (as ``evaluate_rows``).
    """
    rows = barrier.evaluate_rows(centre)
    if not rows.constrained:
        return rows
    heading = np.array([math.cos(yaw), math.sin(yaw)])
    along = np.asarray(rows.grad) @ heading
    return BarrierValue(np.asarray(rows.h) + h_offset, along[:, None] * heading, rows.dh_dt,
                        rows.status)


def stacked_rows(first, second):
    """Return the rows of two ``evaluate_rows`` results, ``first``'s before ``second``'s."""
    if not second.constrained:
        return first
    if not first.constrained:
        return second
    status = (BarrierStatus.UNDEFINED if BarrierStatus.UNDEFINED in (first.status, second.status)
              else BarrierStatus.OK)
    return BarrierValue(np.concatenate([first.h, second.h]),
                        np.concatenate([first.grad, second.grad]),
                        np.concatenate([first.dh_dt, second.dh_dt]), status)

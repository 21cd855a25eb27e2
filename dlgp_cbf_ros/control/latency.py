"""Known command latency: certify the command for the pose at which it will act.

A first-order CBF certifies u for the state it was computed at. When a command takes ``tau``
seconds to act (transport, drive dead time), the robot meanwhile executes the commands already
sent, and the certified one acts at another pose: with 150 ms of latency the at-fault
collisions of the random-world fault campaign grow (docs/robustness.md). This module predicts
that pose from the commands in flight (a predictor, as for delayed systems) and moves each
barrier row to the leading point there, to first order:

    h(p', t + tau) ~ h(p, t) + grad h . (p' - p) + dh/dt tau

``grad h`` and ``dh/dt`` are kept. The prediction assumes each command is executed as sent
(no acceleration limits, lag or slip), so it is only as good as that model and as the latency
the user states.
"""

from dataclasses import dataclass

import numpy as np

from dlgp_cbf_ros.control.leading_point import leading_point
from dlgp_cbf_ros.sim.robot import integrate_pose


@dataclass(frozen=True)
class SentCommand:
    """A command as published.

    Attributes
    ----------
    time : float
        Message time it was sent at [s].
    v : float
        Linear speed [m/s].
    w : float
        Turn rate [rad/s].
    """

    time: float
    v: float
    w: float


def predict_pose(pose, now, sent, latency):
    """Pose at ``now + latency``, when a command sent at ``now`` starts to act.

    Command i, sent at ``s_i``, acts over ``[s_i + latency, s_(i+1) + latency)``; the last one
    until ``now + latency``. Before the first known command the robot is taken at rest.

    Parameters
    ----------
    pose : array_like, shape (3,)
        ``(x, y, theta)`` at ``now`` [m, m, rad].
    now : float
        Message time of ``pose`` [s].
    sent : sequence of SentCommand
        Commands sent before ``now``, oldest first (older than ``now - latency`` may be kept:
        only the newest of those matters).
    latency : float
        Delay from sending a command to its effect [s], >= 0.

    Returns
    -------
    numpy.ndarray, shape (3,)
        Predicted ``(x, y, theta)`` [m, m, rad].
    """
    predicted = tuple(float(value) for value in pose)
    if latency <= 0.0:
        return np.asarray(predicted)
    horizon_start, horizon_end = now, now + latency
    for index, command in enumerate(sent):
        acts_from = command.time + latency
        acts_until = (sent[index + 1].time if index + 1 < len(sent) else now) + latency
        start, end = max(acts_from, horizon_start), min(acts_until, horizon_end)
        if end > start:
            predicted = integrate_pose(predicted, (command.v, command.w), end - start)
    return np.asarray(predicted)


def advance_rows(rows, displacement, latency):
    """Move barrier rows ``(h, grad (2,), dh_dt)`` by ``displacement`` and ``latency``.

    Parameters
    ----------
    rows : list of tuple
        ``(h, grad, dh_dt)`` at the leading point now [m or -, 1/m, 1/s].
    displacement : numpy.ndarray, shape (2,)
        Predicted leading point minus the one now [m].
    latency : float
        [s].

    Returns
    -------
    list of tuple
        The rows with h advanced to first order; ``grad`` and ``dh_dt`` unchanged.
    """
    return [(float(h + np.dot(grad, displacement) + dh_dt * latency), grad, dh_dt)
            for h, grad, dh_dt in rows]


def rows_at_effect(pose, now, sent, latency, rows, distance):
    """Pose at the command's effect and the barrier rows moved there.

    Parameters
    ----------
    pose : array_like, shape (3,)
        [m, m, rad] at ``now`` [s].
    now, sent, latency
        As :func:`predict_pose`.
    rows : list of tuple or None
        Barrier rows at the leading point of ``pose`` (None: no constraint).
    distance : float
        Leading point distance L [m].

    Returns
    -------
    tuple
        ``(predicted pose (3,), rows or None)``.
    """
    predicted = predict_pose(pose, now, sent, latency)
    if rows is None:
        return predicted, None
    displacement = leading_point(predicted, distance) - leading_point(pose, distance)
    return predicted, advance_rows(rows, displacement, latency)

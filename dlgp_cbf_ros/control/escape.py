"""Boundary following out of a go-to-goal deadlock (goal mode, option ``stall_escape``).

Go-to-goal behind a CBF-QP has equilibria on the boundary of the safe set where the nominal
points straight against the barrier's gradient (Reis, Aguiar and Tabuada, IEEE L-CSS 2021; Tan
and Dimarogonas, arXiv 2104.14895). Before a round obstacle the equilibrium is unstable in
theory, but the filter's command decays with alpha h as the margin is approached, so a robot
that drives at the obstacle's centre stops on the line and stays there: DLGP-CBF+ in the paper
world, whose first cylinder lies on the straight line from the start to the goal. In front of
a wall or inside a U the equilibrium is stable.

When the stall detector (:mod:`dlgp_cbf_ros.control.stall`) reports a stall and the row with
the smallest h is a static one (dh/dt = 0: perception reports the obstacle static), the
nominal is replaced by boundary following, as in the Bug algorithms (Lumelsky and Stepanov,
Algorithmica 1987): the leading point is asked to move at the go-to-goal speed along the
tangent of the blocking barrier row (the static row with the smallest h, or the row with the
smallest h when none is static; its gradient turned by 90 degrees), on the side where the
go-to-goal command has a component along the tangent (counter-clockwise around the obstacle
when it has none: a robot facing it turns right), keeping that sense of rotation as the row's
gradient turns. The safety filter stays in front of it, unchanged. The escape ends

- **done**: once the leading point is ``leave_distance`` closer to the goal than where the
  escape began; go-to-goal takes over;
- **side failed**: when the escape itself stalls (the caller resets its stall detector when an
  escape starts or changes side) or once the leading point has travelled ``side_length`` on
  one side; the other side is tried from where the robot is, once;
- **given up**: when both sides failed, or no usable row is left; go-to-goal takes over.

A robot held by a mover (the nearest row moves) waits, as without this option: that stall is
not an equilibrium of the static problem and ends when the mover has passed. Once escaping,
movers are left to the filter: the boundary followed is the nearest static row's (following
the nearest row of any kind, a robot in a crowd followed one mover after another for 28 s and
onto the path of the last), or the nearest row's when none is static, because a wall whose
visible part changes shape can be reported moving for a while (docs/limitations.md): giving
up there stopped the escape beside a thin wall. The measurements of each version are in
docs/experiment_and_campaigns.md, "Stall escape".

A new escape starts only from a stall ``leave_distance`` closer to the goal than where the last
escape began, so the escapes of one approach begin at strictly decreasing distances and the
robot never cycles between a deadlock and an escape: a stall that no escape can leave is
reported as a stall, as without this option. Nothing depends on the wall clock, so lockstep
runs stay deterministic.
"""

from dataclasses import dataclass
import math

import numpy as np

from dlgp_cbf_ros.control.cbf_qp import GRADIENT_FLOOR, validate_constraints
from dlgp_cbf_ros.validation import finite_array

# Sense of rotation around the blocking obstacle (the tangent is its row's gradient turned by
# +90 degrees times this).
COUNTERCLOCKWISE = 1
CLOCKWISE = -1


@dataclass(frozen=True)
class EscapeStep:
    """What :meth:`BoundaryEscape.update` asks for.

    Attributes
    ----------
    u : numpy.ndarray, shape (2,)
        Nominal leading point velocity to certify [m/s]: the go-to-goal one when not escaping.
    active : bool
        Whether ``u`` is the boundary-following command.
    restarted : bool
        An escape started or changed side at this update: the caller resets its stall
        detector, so that a stall reported later is one of the escape.
    reason : str
        What happened, for the status topic ('' when nothing to say).
    """

    u: np.ndarray
    active: bool
    restarted: bool
    reason: str


def counterclockwise_tangent(normal):
    """Return ``normal`` (2,) turned by +90 degrees: counter-clockwise around its obstacle."""
    return np.array([-normal[1], normal[0]])


def blocking_normal(constraints, static_nearest=False):
    """Return the unit gradient of the row to follow (module docstring), or None.

    Parameters
    ----------
    constraints : None, BarrierConstraint, tuple or list of them
        The rows given to the QP (:func:`~dlgp_cbf_ros.control.cbf_qp.validate_constraints`).
        Each row's gradient points away from its obstacle; a static row has dh/dt = 0.
    static_nearest : bool
        Require the row with the smallest h of all to be static (to start an escape); otherwise
        the static row with the smallest h, or the row with the smallest h when none is static.

    Returns
    -------
    numpy.ndarray, shape (2,), or None
        None without a row, when ``static_nearest`` fails, or when the row's gradient is below
        ``GRADIENT_FLOOR`` (no direction to follow).
    """
    rows = validate_constraints(constraints)
    if not rows:
        return None
    nearest = min(rows, key=lambda row: row.h)
    static = [row for row in rows if row.dh_dt == 0.0]
    if static_nearest and nearest.dh_dt != 0.0:
        return None
    blocking = min(static, key=lambda row: row.h) if static else nearest
    norm = float(np.hypot(*blocking.grad))
    return None if norm < GRADIENT_FLOOR else blocking.grad / norm


class BoundaryEscape:
    """Stall-triggered boundary following (module docstring).

    Parameters
    ----------
    leave_distance : float
        The escape is done once the leading point is this much closer to the goal than where
        it began [m], > 0; also the least progress between the starts of two escapes.
    side_length : float
        Longest path of the leading point along one side [m], > 0.
    """

    def __init__(self, leave_distance=0.2, side_length=6.0):
        for name, value in (('leave_distance', leave_distance), ('side_length', side_length)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name} must be positive and finite, got {value}')
        self.leave_distance = float(leave_distance)
        self.side_length = float(side_length)
        self.reset()

    def reset(self):
        """Forget every escape (new goal, clock reset)."""
        self.side = None            # COUNTERCLOCKWISE or CLOCKWISE while escaping
        self.sides_tried = ()
        self.side_travel = 0.0      # path of the leading point along the current side [m]
        self.last_point = None
        self.start_distance = None  # distance to the goal where the last escape began [m]

    def update(self, point, goal, u_goal, constraints, stalled):
        """Return the nominal for this step: the go-to-goal one or the boundary-following one.

        Parameters
        ----------
        point, goal : array_like, shape (2,)
            Leading point and goal in odom [m].
        u_goal : array_like, shape (2,)
            The go-to-goal nominal of this step [m/s]; its speed is the escape's.
        constraints : None, BarrierConstraint, tuple or list of them
            The barrier rows of this step.
        stalled : bool
            The stall detector's verdict of the previous step.

        Returns
        -------
        EscapeStep

        Raises
        ------
        ValueError
            On non-finite inputs.
        """
        point = finite_array(point, (2,), 'point')
        goal = finite_array(goal, (2,), 'goal')
        u_goal = finite_array(u_goal, (2,), 'u_goal')
        normal = blocking_normal(constraints, static_nearest=self.side is None)
        distance = float(np.hypot(*(goal - point)))
        if self.last_point is not None:
            self.side_travel += float(np.hypot(*(point - self.last_point)))
        self.last_point = point
        if self.side is None:
            may_start = self.start_distance is None or self._progressed(distance)
            if not stalled or normal is None or not may_start:
                return EscapeStep(u_goal, False, False, '')
            self.start_distance = distance
            self.sides_tried = ()
            leaning = counterclockwise_tangent(normal) @ u_goal
            side = COUNTERCLOCKWISE if leaning >= 0.0 else CLOCKWISE
            return self._follow(side, normal, u_goal, 'stall: escaping')
        if self._progressed(distance):
            self.side = None
            return EscapeStep(u_goal, False, False, 'escape done: back to the goal')
        if normal is None:
            self.side = None
            return EscapeStep(u_goal, False, False, 'escape given up: no barrier row to follow')
        if stalled or self.side_travel > self.side_length:
            if -self.side in self.sides_tried:
                self.side = None
                return EscapeStep(u_goal, False, False, 'escape given up: both sides failed')
            return self._follow(-self.side, normal, u_goal, 'escape side failed: escaping')
        return self._command(normal, u_goal, False, self._describe('escaping'))

    def _progressed(self, distance):
        """Whether ``distance`` to the goal [m] is leave_distance below the last start's."""
        return distance <= self.start_distance - self.leave_distance

    def _follow(self, side, normal, u_goal, what):
        """Start following ``side`` from here."""
        self.side = side
        self.sides_tried += (side,)
        self.side_travel = 0.0
        return self._command(normal, u_goal, True, self._describe(what))

    def _command(self, normal, u_goal, restarted, reason):
        tangent = self.side * counterclockwise_tangent(normal)
        return EscapeStep(float(np.hypot(*u_goal)) * tangent, True, restarted, reason)

    def _describe(self, what):
        sense = 'counter-clockwise' if self.side == COUNTERCLOCKWISE else 'clockwise'
        return (f'{what} {sense} along the boundary until {self.leave_distance:.2f} m closer '
                f'to the goal than {self.start_distance:.2f} m')

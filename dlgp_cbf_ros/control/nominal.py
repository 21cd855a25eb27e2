"""The paper's nominal go-to-goal controller for the virtual leading point (sec. IV-A).

u_nom = u_max (p_goal - p_L) / |p_goal - p_L|, with two additions the paper leaves open: the
speed falls linearly to zero inside ``slowdown_distance`` so that a discrete-time loop does not
overshoot, and the command is exactly zero once the leading point is within ``goal_tolerance``.
The controlled point is the leading point, so on arrival the robot's centre is within
``goal_tolerance + L`` of the goal.
"""

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class NominalCommand:
    """Result of one go-to-goal evaluation.

    Attributes
    ----------
    u : numpy.ndarray, shape (2,)
        Desired leading point velocity in the odom frame [m/s].
    distance_to_goal : float
        |p_goal - p_L| [m].
    reached : bool
        True when the leading point is within the goal tolerance (then ``u`` is zero).
    """

    u: np.ndarray
    distance_to_goal: float
    reached: bool


class GoToGoal:
    """Constant-speed go-to-goal controller with a slow-down zone and a stop tolerance.

    Parameters
    ----------
    nominal_speed : float
        u_max, cruise speed of the leading point [m/s], > 0.
    goal_tolerance : float
        Stop when the leading point is this close to the goal [m], >= 0.
    slowdown_distance : float
        Inside this distance the speed is ``nominal_speed * d / slowdown_distance`` [m], >= 0
        (0 disables the slow-down).
    """

    def __init__(self, nominal_speed, goal_tolerance=0.1, slowdown_distance=0.5):
        values = {'nominal_speed': nominal_speed, 'goal_tolerance': goal_tolerance,
                  'slowdown_distance': slowdown_distance}
        for name, value in values.items():
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'{name} must be finite and >= 0, got {value}')
        if nominal_speed <= 0.0:
            raise ValueError(f'nominal_speed must be positive, got {nominal_speed}')
        self.nominal_speed = float(nominal_speed)
        self.goal_tolerance = float(goal_tolerance)
        self.slowdown_distance = float(slowdown_distance)

    def command(self, point, goal):
        """Desired velocity of ``point`` toward ``goal``.

        Parameters
        ----------
        point : array_like, shape (2,)
            Current leading point [m].
        goal : array_like, shape (2,)
            Goal position [m].

        Returns
        -------
        NominalCommand

        Raises
        ------
        ValueError
            If an input has the wrong shape or is not finite.
        """
        point = np.asarray(point, dtype=float)
        goal = np.asarray(goal, dtype=float)
        if point.shape != (2,) or goal.shape != (2,):
            raise ValueError(f'point and goal must have shape (2,), got {point.shape}, '
                             f'{goal.shape}')
        if not (np.all(np.isfinite(point)) and np.all(np.isfinite(goal))):
            raise ValueError('point and goal must be finite')
        offset = goal - point
        distance = float(np.hypot(*offset))
        if distance <= self.goal_tolerance:
            return NominalCommand(np.zeros(2), distance, True)
        speed = self.nominal_speed
        if distance < self.slowdown_distance:
            speed *= distance / self.slowdown_distance
        return NominalCommand(speed * offset / distance, distance, False)

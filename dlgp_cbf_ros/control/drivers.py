"""Scripted reckless drivers: the velocity commands a careless teleoperator would send (pure).

They stand in for the nominal controller when the safety controller runs in filter mode
(``launch_all --driver``): whatever they ask for goes to ``cmd_vel_in``, and the filter has to
keep the robot out of the obstacles. A driver's command is a function of message time only,
so a lockstep run with a driver repeats exactly.

- ``straight``: full speed straight ahead, ``(max_linear_speed, 0)``, all the time.
- ``random_walk``: piecewise-constant commands like a person pressing teleop keys: every
  segment lasts a random 0.5..1.5 ``change_period``, and from one segment to the next v and w
  each move by -1, 0 or +1 steps (``linear_step`` of ``max_linear_speed``, ``angular_step`` of
  ``max_angular_speed``), clipped to ``[0, max_linear_speed]`` and
  ``[-max_angular_speed, max_angular_speed]``. It starts at full speed straight ahead. The
  segments come from ``numpy.random.default_rng(seed)``: same seed, same commands.
"""

import math

import numpy as np

DRIVERS = ('straight', 'random_walk')
# random_walk: shortest and longest segment, as fractions of change_period.
SEGMENT_RANGE = (0.5, 1.5)


def _check_positive(**values):
    for name, value in values.items():
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f'{name} must be finite and positive, got {value}')


class StraightDriver:
    """Full speed straight ahead.

    Parameters
    ----------
    max_linear_speed : float
        The robot's largest forward speed [m/s], > 0.
    """

    def __init__(self, max_linear_speed):
        _check_positive(max_linear_speed=max_linear_speed)
        self.max_linear_speed = float(max_linear_speed)

    def command(self, time):
        """Return ``(v, w)`` [m/s, rad/s] to send at message time ``time`` [s]."""
        return self.max_linear_speed, 0.0


class RandomWalkDriver:
    """Seeded random walk of piecewise-constant teleop commands (module docstring).

    Parameters
    ----------
    seed : int
        Seed of the segment durations and steps, >= 0.
    max_linear_speed, max_angular_speed : float
        The robot's limits [m/s, rad/s], > 0; v stays in [0, max], w in [-max, max].
    change_period : float
        Mean segment duration [s], > 0.
    linear_step, angular_step : float
        Size of one step of v and w as a fraction of its limit, in (0, 1].
    """

    def __init__(self, seed, max_linear_speed, max_angular_speed, change_period=1.0,
                 linear_step=0.25, angular_step=0.25):
        _check_positive(max_linear_speed=max_linear_speed, max_angular_speed=max_angular_speed,
                        change_period=change_period, linear_step=linear_step,
                        angular_step=angular_step)
        if linear_step > 1.0 or angular_step > 1.0:
            raise ValueError(f'linear_step and angular_step must be at most 1, got '
                             f'{linear_step}, {angular_step}')
        self.max_linear_speed = float(max_linear_speed)
        self.max_angular_speed = float(max_angular_speed)
        self.change_period = float(change_period)
        self.steps = (linear_step * self.max_linear_speed, angular_step * self.max_angular_speed)
        self._rng = np.random.default_rng(seed)
        # Segment k covers [self._starts[k], self._starts[k + 1]) with command self._commands[k].
        self._starts = [0.0]
        self._commands = [(self.max_linear_speed, 0.0)]

    def _extend(self):
        """Draw the next segment: its start and its command."""
        duration = self.change_period * self._rng.uniform(*SEGMENT_RANGE)
        moves = self._rng.integers(-1, 2, size=2)
        v, w = self._commands[-1]
        v = min(max(v + moves[0] * self.steps[0], 0.0), self.max_linear_speed)
        w = min(max(w + moves[1] * self.steps[1], -self.max_angular_speed),
                self.max_angular_speed)
        self._starts.append(self._starts[-1] + duration)
        self._commands.append((float(v), float(w)))

    def command(self, time):
        """Return ``(v, w)`` [m/s, rad/s] of the segment holding message time ``time`` [s].

        Times before 0 get the first segment's command; the answer for a time does not depend
        on the times asked before.
        """
        if not math.isfinite(time):
            raise ValueError(f'time must be finite, got {time}')
        while self._starts[-1] <= time:
            self._extend()
        # The last start is beyond time: the segment is the last one starting at or before it.
        index = int(np.searchsorted(self._starts, time, side='right')) - 1
        return self._commands[max(index, 0)]


def make_driver(name, seed, max_linear_speed, max_angular_speed, change_period=1.0):
    """Return the driver called ``name`` (one of :data:`DRIVERS`)."""
    if name == 'straight':
        return StraightDriver(max_linear_speed)
    if name == 'random_walk':
        return RandomWalkDriver(seed, max_linear_speed, max_angular_speed, change_period)
    raise ValueError(f'unknown driver {name!r}, expected one of {DRIVERS}')

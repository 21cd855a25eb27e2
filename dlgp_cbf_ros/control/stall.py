"""Stall detection: the nominal asks for motion, the safety filter lets none through.

A CBF safety filter in front of a nominal command can hold the robot still for good (a wall
across the way, a teleop command pushing into an obstacle). The detector only reports it; it
never changes a command. Over the last ``window`` seconds (message stamps, so sim time in
simulation) it compares

- asked: the distance the nominal command asked the leading point to travel,
  sum of |u_nom| dt, and
- travelled: the length of the leading point's path, sum of |p_L(k) - p_L(k-1)|,

and reports a stall when asked >= ``min_nominal_speed * window`` and travelled <
``progress_ratio * asked``. Travelled path length rather than net displacement, so turning in
place (the leading point circles) is progress, braking to a standstill is not.
"""

from collections import deque
from dataclasses import dataclass
import math

import numpy as np

from dlgp_cbf_ros.validation import finite_array

# Most samples kept (a 3 s window at 20 Hz holds 61).
MAX_SAMPLES = 10_000


@dataclass(frozen=True)
class StallStatus:
    """What :meth:`StallDetector.update` measured over the window.

    Attributes
    ----------
    stalled : bool
    asked : float
        Distance the nominal asked for [m].
    travelled : float
        Distance the leading point travelled [m].
    span : float
        Time covered by the samples [s] (< window until the history is long enough).
    """

    stalled: bool
    asked: float
    travelled: float
    span: float


class StallDetector:
    """Sliding-window stall test (module docstring).

    Parameters
    ----------
    window : float
        Observation window [s], > 0.
    progress_ratio : float
        Stall when travelled < this fraction of asked, in [0, 1].
    min_nominal_speed : float
        The nominal asks for motion when its mean speed over the window is at least this
        [m/s], > 0.
    """

    def __init__(self, window=3.0, progress_ratio=0.1, min_nominal_speed=0.02):
        if not (math.isfinite(window) and window > 0.0):
            raise ValueError(f'window must be positive and finite, got {window}')
        if not 0.0 <= progress_ratio <= 1.0:
            raise ValueError(f'progress_ratio must be in [0, 1], got {progress_ratio}')
        if not (math.isfinite(min_nominal_speed) and min_nominal_speed > 0.0):
            raise ValueError(f'min_nominal_speed must be positive, got {min_nominal_speed}')
        self.window = float(window)
        self.progress_ratio = float(progress_ratio)
        self.min_nominal_speed = float(min_nominal_speed)
        # (time [s], point (2,), nominal speed [m/s]); bounded in count too, for stamps closer
        # together than any controller's period.
        self._samples = deque(maxlen=MAX_SAMPLES)

    def reset(self):
        """Forget the history (new goal, time jump)."""
        self._samples.clear()

    def update(self, time, point, nominal_speed):
        """Add one sample and test the window.

        Parameters
        ----------
        time : float
            Stamp of the sample [s]; a stamp not after the previous one, or more than a window
            after it, restarts the history.
        point : array_like, shape (2,)
            Leading point [m].
        nominal_speed : float
            |u_nom| of the command computed at this sample [m/s], >= 0.

        Returns
        -------
        StallStatus

        Raises
        ------
        ValueError
            On non-finite inputs or a negative speed.
        """
        point = finite_array(point, (2,), 'point')
        if not (math.isfinite(time) and math.isfinite(nominal_speed) and nominal_speed >= 0.0):
            raise ValueError(f'time and nominal_speed must be finite, speed >= 0, got {time}, '
                             f'{nominal_speed}')
        if self._samples and not 0.0 < time - self._samples[-1][0] <= self.window:
            self._samples.clear()
        self._samples.append((float(time), point, float(nominal_speed)))
        # Keep one sample at or before the window's start, so the window is covered whole.
        while len(self._samples) > 2 and self._samples[1][0] <= time - self.window:
            self._samples.popleft()
        times = np.array([sample[0] for sample in self._samples])
        points = np.array([sample[1] for sample in self._samples])
        speeds = np.array([sample[2] for sample in self._samples])
        asked = float(np.sum(speeds[:-1] * np.diff(times)))
        travelled = float(np.sum(np.hypot(*np.diff(points, axis=0).T)))
        span = float(times[-1] - times[0])
        stalled = (span >= self.window - 1e-9 and asked >= self.min_nominal_speed * self.window
                   and travelled < self.progress_ratio * asked)
        return StallStatus(stalled, asked, travelled, span)

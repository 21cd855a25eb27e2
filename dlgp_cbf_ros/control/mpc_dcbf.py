"""MPC-DCBF baseline (Jian et al., ICRA 2023) as published, with CasADi + IPOPT.

Nonlinear MPC on the unicycle x = (p_x, p_y, theta), Euler step T, horizon N:

    minimise   sum_{i<=N} 0.1 e_i^T Q_i e_i + sum_{i<N} u_i^T R u_i + e_N^T Q_T e_N,
               e_i = x_i - r_i
    subject to x_{i+1} = x_i + T (v_i cos th_i, v_i sin th_i, w_i),   x_0 = current pose
               v_low <= v_i <= v_high,   |w_i| <= w_high
               h(x_{k+1}, ob_j(k+1)) >= (1 - gamma) h(x_k, ob_j(k))   for every k < N, slot j

with Q_i = diag(1 + 0.05 i, 1 + 0.05 i, 0.02 + 0.005 i), R = diag(0.1, 0.02),
Q_T = 5 diag(1, 1, 0.02) and the ellipse barrier
h(x, ob) = b (sqrt((x'/a)^2 + (y'/b)^2) - 1) - safe_distance, (x', y') the robot position in the
ellipse frame. The published code sets N = 25 but its last input and state enter no cost and no
barrier row, so it optimises 24 steps: N = 24 here is the same problem (the terminal state
carries its stage weight and Q_T, as published). ob_j(k) is ellipse j predicted to time t + k T
with its tracked velocity and acceleration, so every state is paired with the prediction for its
own instant (the published code is one step off). The references r_i are consecutive points,
``reference_spacing`` apart, of the straight path from the start to the goal, beginning at the
point nearest to the robot; with the planner nominal, of the planned path instead
(:func:`path_reference_points`; the straight path is its two-point case), at most
``v_high T`` apart so that the reference moves no faster than the robot can.

The NLP is built once for ``max_obstacles`` ellipse slots; unused slots hold an ellipse parked
far from the robot, whose rows are then inactive. The pose, references and ellipses are NLP
parameters and the bounds are numeric, so nothing is rebuilt between steps. IPOPT is warm
started from the previous solution shifted by one step; a cold start (first call, after a reset
or a failure) holds the pose with zero input, which satisfies the dynamics and every barrier row
with h >= 0 (the published code starts every solve from all-zero variables). When IPOPT fails,
the previous plan is shifted and its next input used (as published); once it is used up the robot
brakes.
"""

import math
import time
from dataclasses import dataclass

import casadi
import numpy as np

from dlgp_cbf_ros.control.cbf_qp import FALLBACK, SOLVED
from dlgp_cbf_ros.control.leading_point import validate_pose

# Ellipse columns of the tracked_obstacles message (docs/design.md, Topics).
TRACK_FIELDS = ('x', 'y', 'a', 'b', 'theta', 'vx', 'vy', 'ax', 'ay')
# Unused slots hold a unit circle this far from the robot [m]: its barrier is about this large
# and moves by at most a few metres over the horizon, so h_{k+1} >= (1 - gamma) h_k holds.
PARKING_DISTANCE = 1e3
_ELLIPSE_PARAMS = 5


@dataclass(frozen=True)
class MPCSettings:
    """Published MPC-DCBF settings and the robot limits they are clipped to.

    Attributes
    ----------
    horizon : int
        N, number of steps (the published N = 25 is 24 steps and an unused one).
    time_step : float
        T, Euler step [s].
    gamma : float
        DCBF decay rate, in (0, 1].
    safe_distance : float
        Margin subtracted from the ellipse barrier [m] (robot radius plus clearance).
    max_obstacles : int
        Number of ellipse slots in the NLP; the nearest ellipses fill them.
    reference_spacing : float
        Distance between consecutive reference points [m].
    max_linear_speed, max_angular_speed : float
        Robot limits [m/s, rad/s]; the published bounds 1.2 are clipped to them.
    min_linear_speed : float
        Robot's lowest v [m/s]; bounds the published reverse speed near the goal.
    cruise_min_speed : float
        Published lower bound of v away from the goal [m/s].
    reverse_speed : float
        Published reverse speed allowed near the goal [m/s].
    goal_slow_radius : float
        Within this distance of the goal v may be as low as -reverse_speed [m].
    goal_tolerance : float
        Within this distance of the goal the command is zero [m].
    max_iter : int
        IPOPT iteration limit.
    acceptable_tol : float
        IPOPT acceptable tolerance.
    """

    horizon: int = 24
    time_step: float = 0.1
    gamma: float = 0.3
    safe_distance: float = 0.15
    max_obstacles: int = 8
    reference_spacing: float = 0.1
    max_linear_speed: float = 1.2
    max_angular_speed: float = 1.2
    min_linear_speed: float = -0.1
    cruise_min_speed: float = 0.1
    reverse_speed: float = 0.1
    goal_slow_radius: float = 1.0
    goal_tolerance: float = 0.1
    max_iter: int = 2000
    acceptable_tol: float = 1e-3

    def __post_init__(self):
        """Check ranges."""
        if self.horizon < 1 or self.max_obstacles < 0 or self.max_iter < 1:
            raise ValueError('horizon and max_iter must be >= 1, max_obstacles >= 0')
        positive = ('time_step', 'reference_spacing', 'max_linear_speed', 'max_angular_speed',
                    'acceptable_tol')
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name} must be positive and finite, got {value}')
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f'gamma must be in (0, 1], got {self.gamma}')

    @property
    def speed_bounds(self):
        """``(v_low_far, v_low_near, v_high, w_high)`` after clipping to the robot [m/s, rad/s]."""
        v_high = min(1.2, self.max_linear_speed)
        w_high = min(1.2, self.max_angular_speed)
        v_low_far = min(self.cruise_min_speed, v_high)
        v_low_near = max(-self.reverse_speed, min(self.min_linear_speed, v_low_far))
        return v_low_far, v_low_near, v_high, w_high


@dataclass(frozen=True)
class MPCStatus:
    """What one :meth:`MPCDCBF.solve` call did.

    Attributes
    ----------
    status : str
        ``solved``, or ``fallback`` (IPOPT failed: a step of the previous plan, or a stop).
    reason : str
        Why the command degraded or stopped ('' when solved normally).
    solver_status : str
        IPOPT return status ('' when IPOPT was not called).
    iterations : int
        IPOPT iterations.
    solve_time : float
        Wall time of the IPOPT call [s].
    min_barrier : float
        Smallest ellipse barrier h at the current pose [m] (+inf without obstacles).
    num_obstacles : int
        Ellipses constrained (at most ``max_obstacles``).
    goal_reached : bool
        True when the robot is within the goal tolerance (the command is zero).
    """

    status: str
    reason: str
    solver_status: str
    iterations: int
    solve_time: float
    min_barrier: float
    num_obstacles: int
    goal_reached: bool


def validate_tracks(tracks):
    """Return tracked ellipses as a finite (M, 9) float array (columns ``TRACK_FIELDS``).

    Raises
    ------
    ValueError
        On a wrong shape, non-finite values or non-positive semi-axes.
    """
    tracks = np.asarray(tracks, dtype=float).reshape(-1, len(TRACK_FIELDS))
    if not np.all(np.isfinite(tracks)):
        raise ValueError('tracked obstacles must be finite')
    if np.any(tracks[:, 2:4] <= 0.0):
        raise ValueError('ellipse semi-axes must be positive')
    return tracks


def predict_ellipses(tracks, steps, time_step):
    """Predict ellipses with constant acceleration; shape and orientation are kept.

    Parameters
    ----------
    tracks : ndarray, shape (M, 9)
        ``x, y, a, b, theta, vx, vy, ax, ay`` [m, m, m, m, rad, m/s, m/s, m/s^2, m/s^2].
    steps : int
        Number of instants, k = 0 .. steps - 1 at t + k time_step.
    time_step : float
        [s].

    Returns
    -------
    ndarray, shape (M, steps, 5)
        ``x, y, a, b, theta`` of each ellipse at each instant.
    """
    tracks = validate_tracks(tracks)
    times = np.arange(steps) * time_step
    prediction = np.empty((len(tracks), steps, _ELLIPSE_PARAMS))
    for axis in range(2):
        prediction[:, :, axis] = (tracks[:, [axis]] + tracks[:, [5 + axis]] * times
                                  + 0.5 * tracks[:, [7 + axis]] * times ** 2)
    prediction[:, :, 2:5] = tracks[:, None, 2:5]
    return prediction


def ellipse_barrier(position, ellipse, safe_distance, sqrt=np.sqrt, cos=np.cos, sin=np.sin):
    """Ellipse barrier h = b (sqrt((x'/a)^2 + (y'/b)^2) - 1) - safe_distance [m].

    Works on numpy values and on CasADi symbols (pass ``casadi.sqrt`` etc.).

    Parameters
    ----------
    position : sequence of 2
        Robot position [m].
    ellipse : sequence of 5
        ``x, y, a, b, theta`` [m, m, m, m, rad].
    safe_distance : float
        [m].
    """
    dx, dy = position[0] - ellipse[0], position[1] - ellipse[1]
    cos_t, sin_t = cos(ellipse[4]), sin(ellipse[4])
    along = (cos_t * dx + sin_t * dy) / ellipse[2]
    across = (-sin_t * dx + cos_t * dy) / ellipse[3]
    return ellipse[3] * (sqrt(along ** 2 + across ** 2) - 1.0) - safe_distance


def reference_points(pose, goal, path_start, count, spacing):
    """Consecutive points of the straight path ``path_start -> goal`` ahead of the robot.

    Parameters
    ----------
    pose : ndarray, shape (3,)
        Robot pose [m, m, rad].
    goal, path_start : ndarray, shape (2,)
        [m].
    count : int
        Number of points (N + 1).
    spacing : float
        [m].

    Returns
    -------
    ndarray, shape (count, 3)
        Positions and the path heading, unwrapped to within pi of the robot's heading.
    """
    return path_reference_points(pose, np.array([path_start, goal]), count, spacing)


def path_reference_points(pose, path, count, spacing):
    """Consecutive points, ``spacing`` apart along the polyline ``path``, ahead of the robot.

    The first point is the path point nearest to the robot's projection on the path (its
    nearest point); the last one repeats the end of the path. A two-point path is the straight
    reference of :func:`reference_points`.

    Parameters
    ----------
    pose : ndarray, shape (3,)
        Robot pose [m, m, rad].
    path : ndarray, shape (K, 2), K >= 1
        Polyline vertices [m], e.g. a planned path ending at (or toward) the goal.
    count : int
        Number of points (N + 1).
    spacing : float
        [m].

    Returns
    -------
    ndarray, shape (count, 3)
        Positions and the heading of the path segment each lies on, unwrapped along the path
        and starting within pi of the robot's heading.
    """
    starts, units, lengths = [], [], []
    for start, end in zip(path[:-1], path[1:]):
        direction = end - start
        length = float(np.hypot(*direction))
        if length > 0.0:
            starts.append(start)
            units.append(direction / length)
            lengths.append(length)
    if not lengths:
        positions = np.repeat(path[-1][None, :], count, axis=0)
        headings = np.full(count, pose[2])
    else:
        offsets = np.concatenate([[0.0], np.cumsum(lengths)])
        best = None
        for index, (start, unit, length) in enumerate(zip(starts, units, lengths)):
            along = float(np.clip((pose[:2] - start) @ unit, 0.0, length))
            miss = float(np.hypot(*(pose[:2] - (start + along * unit))))
            if best is None or miss < best[0]:
                best = (miss, offsets[index] + along)
        progress, total = best[1], offsets[-1]
        below = math.floor(progress / spacing)
        # The nearer of the path points just behind and just ahead (the last one is the end).
        first = below + int(min((below + 1) * spacing, total) - progress
                            < progress - below * spacing)
        distances = np.minimum((first + np.arange(count)) * spacing, total)
        segment = np.clip(np.searchsorted(offsets, distances, side='right') - 1, 0,
                          len(lengths) - 1)
        directions = np.array([math.atan2(unit[1], unit[0]) for unit in units])
        starts, units = np.array(starts), np.array(units)
        positions = starts[segment] + (distances - offsets[segment])[:, None] * units[segment]
        headings = directions[segment]
        turns = np.concatenate([[0.0], [math.remainder(turn, 2.0 * math.pi)
                                        for turn in np.diff(headings)]])
        headings = headings[0] + np.cumsum(turns)
    headings = headings - headings[0] + (
        pose[2] + math.remainder(headings[0] - pose[2], 2.0 * math.pi))
    return np.column_stack([positions, headings])


class MPCDCBF:
    """MPC-DCBF controller; the NLP is built once at construction.

    Parameters
    ----------
    settings : MPCSettings
    """

    def __init__(self, settings=MPCSettings()):
        self.settings = settings
        self._solver, self._num_states = self._build()
        self._plan = None
        self._plan_step = 0
        self._warm_x = None
        self._warm_lam_g = None

    def reset(self):
        """Forget the previous plan and warm start (for a new goal)."""
        self._plan = None
        self._plan_step = 0
        self._warm_x = None
        self._warm_lam_g = None

    def _build(self):
        settings = self.settings
        steps, slots = settings.horizon, settings.max_obstacles
        states = casadi.SX.sym('x', 3, steps + 1)
        inputs = casadi.SX.sym('u', 2, steps)
        reference = casadi.SX.sym('r', 3, steps + 1)
        ellipses = casadi.SX.sym('ob', _ELLIPSE_PARAMS, slots * (steps + 1))
        cost = 0
        dynamics, barriers = [], []
        for i in range(steps + 1):
            weight = casadi.diag(casadi.DM([1.0 + 0.05 * i, 1.0 + 0.05 * i, 0.02 + 0.005 * i]))
            error = states[:, i] - reference[:, i]
            cost += 0.1 * casadi.mtimes([error.T, weight, error])
        for i in range(steps):
            cost += 0.1 * inputs[0, i] ** 2 + 0.02 * inputs[1, i] ** 2
            heading = states[2, i]
            step = casadi.vertcat(inputs[0, i] * casadi.cos(heading),
                                  inputs[0, i] * casadi.sin(heading), inputs[1, i])
            dynamics.append(states[:, i + 1] - (states[:, i] + settings.time_step * step))
        terminal = states[:, steps] - reference[:, steps]
        cost += 5.0 * (terminal[0] ** 2 + terminal[1] ** 2 + 0.02 * terminal[2] ** 2)
        for slot in range(slots):
            values = [ellipse_barrier(states[:2, k], ellipses[:, slot * (steps + 1) + k],
                                      settings.safe_distance, casadi.sqrt, casadi.cos,
                                      casadi.sin)
                      for k in range(steps + 1)]
            barriers += [values[k + 1] - (1.0 - settings.gamma) * values[k]
                         for k in range(steps)]
        variables = casadi.vertcat(casadi.vec(states), casadi.vec(inputs))
        parameters = casadi.vertcat(casadi.vec(reference), casadi.vec(ellipses))
        problem = {'x': variables, 'p': parameters, 'f': cost,
                   'g': casadi.vertcat(*dynamics, *barriers)}
        options = {'print_time': False, 'ipopt.print_level': 0, 'ipopt.sb': 'yes',
                   'ipopt.max_iter': settings.max_iter,
                   'ipopt.acceptable_tol': settings.acceptable_tol,
                   'ipopt.acceptable_obj_change_tol': settings.acceptable_tol,
                   'ipopt.warm_start_init_point': 'yes'}
        solver = casadi.nlpsol('mpc_dcbf', 'ipopt', problem, options)
        return solver, 3 * (steps + 1)

    def solve(self, pose, goal, tracks, path_start=None, path=None):
        """Compute the next unicycle command.

        Parameters
        ----------
        pose : array_like, shape (3,)
            ``(x, y, theta)`` in odom at the instant of ``tracks`` [m, m, rad].
        goal : array_like, shape (2,)
            [m].
        tracks : array_like, shape (M, 9)
            Tracked ellipses (columns ``TRACK_FIELDS``) at the same instant.
        path_start : array_like, shape (2,), optional
            Start of the straight reference path (default: the current position).
        path : array_like, shape (K, 2), optional
            Reference path instead of the straight one (e.g. planned around obstacles) [m].

        Returns
        -------
        command : tuple of float
            ``(v, w)`` [m/s, rad/s], within the bounds.
        status : MPCStatus

        Raises
        ------
        ValueError
            If an input has the wrong shape or is not finite.
        """
        settings = self.settings
        pose = validate_pose(pose)
        goal = np.asarray(goal, dtype=float)
        start = pose[:2] if path_start is None else np.asarray(path_start, dtype=float)
        if goal.shape != (2,) or start.shape != (2,) or not (
                np.all(np.isfinite(goal)) and np.all(np.isfinite(start))):
            raise ValueError('goal and path_start must be finite arrays of shape (2,)')
        if path is not None:
            path = np.asarray(path, dtype=float)
            if path.ndim != 2 or path.shape[1] != 2 or len(path) == 0 or not np.all(
                    np.isfinite(path)):
                raise ValueError(f'path must be a finite (K >= 1, 2) array, got shape '
                                 f'{path.shape}')
        prediction = predict_ellipses(tracks, settings.horizon + 1, settings.time_step)
        barrier_now = np.array([ellipse_barrier(pose[:2], ellipse[0], settings.safe_distance)
                                for ellipse in prediction])
        min_barrier = float(barrier_now.min()) if len(barrier_now) else math.inf
        order = np.argsort(barrier_now)[:settings.max_obstacles]
        distance = float(np.hypot(*(goal - pose[:2])))
        if distance <= settings.goal_tolerance:
            self.reset()
            return (0.0, 0.0), MPCStatus(SOLVED, 'goal reached', '', 0, 0.0, min_barrier,
                                         len(order), True)

        if path is None:
            reference = reference_points(pose, goal, start, settings.horizon + 1,
                                         settings.reference_spacing)
        else:
            # A planned path bends: its reference advances at most at the robot's top speed,
            # so that the MPC follows it rather than cutting its corners (the straight
            # reference keeps the published spacing).
            spacing = min(settings.reference_spacing,
                          settings.speed_bounds[2] * settings.time_step)
            reference = path_reference_points(pose, path, settings.horizon + 1, spacing)
        slots = np.empty((settings.max_obstacles, settings.horizon + 1, _ELLIPSE_PARAMS))
        slots[:] = [pose[0] + PARKING_DISTANCE, pose[1], 1.0, 1.0, 0.0]
        slots[:len(order)] = prediction[order]
        # casadi.vec stacks columns: both layouts are row-major (step, value) in numpy.
        parameters = np.concatenate([reference.reshape(-1), slots.reshape(-1)])
        lower, upper = self._bounds(pose, distance)
        initial = self._initial_guess(pose)
        arguments = {'x0': initial, 'p': parameters, 'lbx': lower, 'ubx': upper,
                     'lbg': self._lbg, 'ubg': self._ubg}
        if self._warm_lam_g is not None:
            arguments['lam_g0'] = self._warm_lam_g
        timer = time.perf_counter()
        result = self._solver(**arguments)
        solve_time = time.perf_counter() - timer
        stats = self._solver.stats()
        solver_status = str(stats.get('return_status', ''))
        iterations = int(stats.get('iter_count', 0))
        solution = np.asarray(result['x']).reshape(-1)
        if stats.get('success', False) and np.all(np.isfinite(solution)):
            inputs = solution[self._num_states:].reshape(settings.horizon, 2)
            self._plan, self._plan_step = inputs, 0
            self._warm_x = solution
            self._warm_lam_g = np.asarray(result['lam_g']).reshape(-1)
            command = (float(inputs[0, 0]), float(inputs[0, 1]))
            return command, MPCStatus(SOLVED, '', solver_status, iterations, solve_time,
                                      min_barrier, len(order), False)
        return self._fallback(solver_status, iterations, solve_time, min_barrier, len(order))

    @property
    def _lbg(self):
        settings = self.settings
        return np.concatenate([np.zeros(3 * settings.horizon),
                               np.zeros(settings.max_obstacles * settings.horizon)])

    @property
    def _ubg(self):
        settings = self.settings
        return np.concatenate([np.zeros(3 * settings.horizon),
                               np.full(settings.max_obstacles * settings.horizon, np.inf)])

    def _bounds(self, pose, distance):
        """Box bounds of (X, U): x_0 fixed to the pose, v and w per the published bounds."""
        settings = self.settings
        v_low_far, v_low_near, v_high, w_high = settings.speed_bounds
        v_low = v_low_near if distance <= settings.goal_slow_radius else v_low_far
        lower = np.concatenate([np.full(self._num_states, -np.inf),
                                np.tile([v_low, -w_high], settings.horizon)])
        upper = np.concatenate([np.full(self._num_states, np.inf),
                                np.tile([v_high, w_high], settings.horizon)])
        lower[:3] = upper[:3] = pose
        return lower, upper

    def _initial_guess(self, pose):
        """Previous solution shifted by one step, or the pose held with zero input.

        Starting from the reference instead puts the states inside every ellipse on the path,
        from which IPOPT may declare a feasible problem infeasible.
        """
        settings = self.settings
        if self._warm_x is None:
            return np.concatenate([np.tile(pose, settings.horizon + 1),
                                   np.zeros(2 * settings.horizon)])
        states = self._warm_x[:self._num_states].reshape(settings.horizon + 1, 3)
        inputs = self._warm_x[self._num_states:].reshape(settings.horizon, 2)
        states = np.vstack([states[1:], states[-1:]])
        states[0] = pose
        inputs = np.vstack([inputs[1:], inputs[-1:]])
        return np.concatenate([states.reshape(-1), inputs.reshape(-1)])

    def _fallback(self, solver_status, iterations, solve_time, min_barrier, num_obstacles):
        """Use the next input of the previous plan, or brake once it is used up."""
        self._warm_x, self._warm_lam_g = None, None
        if self._plan is not None and self._plan_step + 1 < len(self._plan):
            self._plan_step += 1
            v, w = self._plan[self._plan_step]
            reason = (f'IPOPT failed ({solver_status}): step {self._plan_step} of the previous '
                      f'plan')
            command = (float(v), float(w))
        else:
            self._plan = None
            reason = f'IPOPT failed ({solver_status}) and no previous plan is left: braking'
            command = (0.0, 0.0)
        return command, MPCStatus(FALLBACK, reason, solver_status, iterations, solve_time,
                                  min_barrier, num_obstacles, False)

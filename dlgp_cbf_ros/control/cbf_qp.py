"""CBF-QP safety filter on the virtual leading point, solved with OSQP (paper, eq. (qp)).

Decision variable z = (u_x, u_y, s): the leading point velocity u [m/s] and a slack s >= 0 on the
barrier row, in the row's normalised units (the row divided by |grad h|, so s is a speed [m/s]).

    minimise   |u - u_nom|^2 + slack_weight * (s + s^2)
    subject to n . u + s >= (-dh/dt - alpha_gain * h) / |grad h|   (barrier, n = grad h / |grad h|)
               min_linear_speed <= cos th u_x + sin th u_y <= max_linear_speed        (v)
               -L max_angular_speed <= -sin th u_x + cos th u_y <= L max_angular_speed (L w)
               s >= 0

The speed rows are the unicycle limits written on u through v = c u_x + s u_y and
w = (-s u_x + c u_y) / L, so every solution is a command the robot can execute. Because
``min_linear_speed <= 0 <= max_linear_speed``, u = 0 satisfies them and the problem with the
slack is always feasible. The slack penalty has a linear part (an exact penalty): s stays exactly
zero whenever the hard problem is feasible and the row's multiplier is below ``slack_weight``
(the multiplier of the normalised row is about 2 |u - u_nom|, a few m/s, far below the default
100); when the barrier and the limits conflict, s is close to the smallest violation the limits
allow (the penalty dominates the deviation cost). The reported ``slack`` is measured on the
command actually returned: the violation of grad h . u + dh/dt + alpha h >= 0 [1/s].
When u_nom already satisfies every row it is the solution and is returned unchanged, without
calling the solver. If OSQP does not converge (after one cold retry), the command is a stop
(u = 0), status ``fallback``.

That is the ``minimal_deviation`` filter policy. :meth:`CBFQP.certify_slow_down` is the
``slow_down`` policy: the nominal command scaled by the largest s in [0, 1] that satisfies the
same rows, so it keeps its direction and only slows down (no solver needed: each row is linear
in s).

Several barrier rows (one per obstacle cluster, ``DLGPCBFPlus(max_rows > 1)``) share the one
slack: every row is n_k . u + s >= b_k, so a relaxed solution spreads the least largest
violation over them, and ``slow_down`` intersects the rows' scale intervals.

With ``retreat_weight`` (the DLGP-CBF+ configuration) a relaxation has two levels. The QP above
is solved first; only when it has to relax a row is it solved again, split: a row with b_k > 0
asks the leading point to move away from its obstacle (it is inside the margin, or the obstacle
approaches); that part becomes a row of its own with its own slack r_k at the lower weight, and
the shared slack s only relaxes "do not approach" (b_k capped at 0):

    n_k . u + s >= min(b_k, 0),   n_k . u + r_k >= b_k,   r_k >= 0
    cost + retreat_weight r_k + r_k^2 per row

so when the rows conflict (a mover pushing the robot towards a static obstacle: the one shared
slack splits the violation and the robot approaches both) the QP gives up moving away, not the
"do not approach" part. While the step's box holds the stop (which meets every such part) s is
fixed at 0 and no obstacle is approached at all; when it does not (acceleration limits while
moving) s is weighted, and the priority holds approximately (K (w_r + 2 v_max) < slack_weight
bounds what K retreats may buy). A stop between obstacles is preferred to driving into either.
Whenever the one-slack QP satisfies every row its answer is returned unchanged, and when the
split QP does not converge the one-slack answer stands.

OSQP is set up once per number of barrier rows K (the first time K occurs) with a dense
(K + 3) x 3 constraint pattern (the split one (3K + 3) x (K + 3)) whose entries are
all stored, including the ones that are currently zero: OSQP 1.x assigns ``update(Ax=...)`` by
position in the stored pattern, so a dropped explicit zero would shift every later value. Each
step updates q, A, l, u and warm-starts from the previous solution.
"""

import math
import time
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np
import osqp
import scipy.sparse as sparse

from dlgp_cbf_ros.control.leading_point import (from_unicycle, to_unicycle, validate_distance,
                                                validate_pose)
from dlgp_cbf_ros.validation import finite_array

SOLVED = 'solved'
RELAXED = 'relaxed'
FALLBACK = 'fallback'

# Below this |grad h| [1/m] the row cannot be normalised: u has no influence on it, and the
# slack then measures the violation directly.
GRADIENT_FLOOR = 1e-9
# Normalised barrier residual [m/s] below which a solution counts as satisfying the row.
SLACK_TOLERANCE = 1e-6
# Largest |bound| of the barrier row [m/s]: far beyond any speed limit, so a row clipped to it
# admits the same commands, and far inside OSQP's data range (1e30; beyond it OSQP refuses the
# update and would solve the previous problem again).
ROW_BOUND_LIMIT = 1e6
# Residual [m/s] under which an iteration-limited OSQP result is used (see _nearly_converged).
NEAR_RESIDUAL = 1e-3
# Constraint rows besides the barrier rows: v, L w, slack >= 0.
_LIMIT_ROWS = 3
# Fixed ADMM step size: OSQP's adaptive step stalls on this problem's near-degenerate
# vertices (a barrier line through a corner of the speed rectangle), a fixed 1.0 does not.
_RHO = 1.0
_NUM_VARIABLES = 3


class BarrierConstraint(NamedTuple):
    """Barrier value and derivatives at the leading point (a plain ``(h, grad, dh_dt)`` works).

    Attributes
    ----------
    h : float
        Barrier value [-].
    grad : numpy.ndarray, shape (2,)
        dh/dp at the leading point [1/m].
    dh_dt : float
        Partial time derivative of h [1/s].
    """

    h: float
    grad: np.ndarray
    dh_dt: float


@dataclass(frozen=True)
class RobotLimits:
    """Speed limits of the unicycle.

    Attributes
    ----------
    max_linear_speed : float
        Upper bound of v [m/s], > 0.
    min_linear_speed : float
        Lower bound of v [m/s], <= 0 so that stopping is always admissible.
    max_angular_speed : float
        Bound of |w| [rad/s], > 0.
    """

    max_linear_speed: float
    min_linear_speed: float
    max_angular_speed: float

    def __post_init__(self):
        """Check signs and finiteness."""
        values = (self.max_linear_speed, self.min_linear_speed, self.max_angular_speed)
        if not all(math.isfinite(value) for value in values):
            raise ValueError(f'robot limits must be finite, got {values}')
        if self.max_linear_speed <= 0.0 or self.max_angular_speed <= 0.0:
            raise ValueError('max_linear_speed and max_angular_speed must be positive')
        if self.min_linear_speed > 0.0:
            raise ValueError(f'min_linear_speed must be <= 0 so that braking is admissible, '
                             f'got {self.min_linear_speed}')

    def contains(self, v, w):
        """Return whether the command ``(v, w)`` is within the limits."""
        return (self.min_linear_speed <= v <= self.max_linear_speed
                and abs(w) <= self.max_angular_speed)

    def reachable(self, command, max_linear_accel, max_angular_accel, dt):
        """Return the limits narrowed to the commands reachable from ``command`` within ``dt``.

        Parameters
        ----------
        command : tuple of float
            The previous command ``(v, w)`` [m/s, rad/s], within the limits.
        max_linear_accel, max_angular_accel : float
            The robot's acceleration limits [m/s^2, rad/s^2], > 0.
        dt : float
            Time until the next command [s], >= 0.

        Returns
        -------
        CommandBounds
        """
        v, w = command
        if not (math.isfinite(v) and math.isfinite(w) and math.isfinite(dt) and dt >= 0.0):
            raise ValueError(f'need a finite command and dt >= 0, got {command}, {dt}')
        dv, dw = max_linear_accel * dt, max_angular_accel * dt
        return CommandBounds(max(self.min_linear_speed, min(v - dv, self.max_linear_speed)),
                             min(self.max_linear_speed, max(v + dv, self.min_linear_speed)),
                             max(-self.max_angular_speed, min(w - dw, self.max_angular_speed)),
                             min(self.max_angular_speed, max(w + dw, -self.max_angular_speed)))

    def bounds(self):
        """Return the limits as :class:`CommandBounds`."""
        return CommandBounds(self.min_linear_speed, self.max_linear_speed,
                             -self.max_angular_speed, self.max_angular_speed)


class CommandBounds(NamedTuple):
    """Box of admissible commands for one step: v in [v_min, v_max], w in [w_min, w_max].

    Either the robot's limits (:meth:`RobotLimits.bounds`) or, with acceleration limits, the
    part of them reachable from the previous command (:meth:`RobotLimits.reachable`), so that
    the certified command is one the robot can actually execute within the step.
    """

    v_min: float
    v_max: float
    w_min: float
    w_max: float


@dataclass(frozen=True)
class CertifyStatus:
    """What one :meth:`CBFQP.certify` call did.

    Attributes
    ----------
    status : str
        ``solved`` (barrier and limits satisfied), ``relaxed`` (the limits forced a barrier
        violation of ``slack``) or ``fallback`` (the solver failed; the command is a stop).
    v, w : float
        Unicycle command realising ``u_safe`` [m/s, rad/s]; always within the limits.
    slack : float
        max(0, -(grad h . u + dh/dt + alpha h)) for the returned u [1/s], the largest over the
        rows as imposed (h at the braking stop point with ``braking_deceleration``); 0 without
        constraint.
    deviation : float
        |u_safe - u_nom| [m/s].
    h, dh_dt : float
        The constraint's values (NaN when there is no constraint).
    iterations : int
        OSQP iterations (0 when the nominal input was already admissible).
    solve_time : float
        OSQP solve time [s] (0 when not called).
    reason : str
        Why the command differs from the nominal one, or why it degraded ('' when unchanged).
    """

    status: str
    v: float
    w: float
    slack: float
    deviation: float
    h: float
    dh_dt: float
    iterations: int
    solve_time: float
    reason: str


def _succeeded(result):
    """Whether an OSQP result is a converged, finite solution."""
    return (result.info.status_val == osqp.SolverStatus.OSQP_SOLVED
            and bool(np.all(np.isfinite(result.x))))


def _nearly_converged(result):
    """Whether ADMM stopped at its iteration limit, or "solved inaccurate", this close to it.

    At a degenerate vertex (the barrier line through a corner of the speed rectangle) ADMM
    can creep towards the answer for more than ``max_iter`` iterations, and a barrier row that
    misses the speed box by about 1e-6 m/s ends "solved inaccurate" (found by hypothesis: at
    rest, the reachable box v <= 0.1 m/s, the row asking for u_x >= 0.100001 m/s); a residual
    below ``NEAR_RESIDUAL`` is then an answer, clipped into the limits by the caller, with the
    slack measured on the returned command.
    """
    return (result.info.status_val in (osqp.SolverStatus.OSQP_MAX_ITER_REACHED,
                                       osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
            and bool(np.all(np.isfinite(result.x)))
            and result.info.prim_res <= NEAR_RESIDUAL and result.info.dual_res <= NEAR_RESIDUAL)


def _scale_interval(low, high, rate, row_low, row_high):
    """Narrow the scale interval [low, high] to the s with row_low <= s * rate <= row_high.

    Returns an empty interval (low > high) when no s qualifies.
    """
    if rate > 0.0:
        return max(low, row_low / rate), min(high, row_high / rate)
    if rate < 0.0:
        return max(low, row_high / rate), min(high, row_low / rate)
    if row_low <= 0.0 <= row_high:
        return low, high
    return 1.0, 0.0


def _least_violation_scale(low, high, rates, bounds):
    """Return the s in [low, high] minimising max_k (bounds_k - rates_k s), smallest on a tie.

    The objective is convex and piecewise linear, so its minimum lies at an end of the
    interval or where two rows cross.
    """
    candidates = [low, high]
    for k in range(len(rates)):
        for j in range(k + 1, len(rates)):
            if rates[k] != rates[j]:
                crossing = (bounds[k] - bounds[j]) / (rates[k] - rates[j])
                if low < crossing < high:
                    candidates.append(crossing)
    violations = [max(b - r * c for r, b in zip(rates, bounds)) for c in candidates]
    least = min(violations)
    return min(c for c, v in zip(candidates, violations) if v == least)


def validate_constraint(constraint):
    """Return ``constraint`` as a :class:`BarrierConstraint` of finite floats, or None.

    Raises
    ------
    ValueError
        If it is not ``None`` or ``(h, grad (2,), dh_dt)`` with finite values.
    """
    if constraint is None:
        return None
    h, grad, dh_dt = constraint
    grad = finite_array(grad, (2,), 'constraint gradient')
    h, dh_dt = float(h), float(dh_dt)
    if not (math.isfinite(h) and math.isfinite(dh_dt)):
        raise ValueError(f'constraint must be finite, got h={h}, dh_dt={dh_dt}')
    return BarrierConstraint(h, grad, dh_dt)


def validate_constraints(constraint):
    """Return the barrier rows of ``constraint`` as a tuple of :class:`BarrierConstraint`.

    Parameters
    ----------
    constraint : None, BarrierConstraint, tuple (h, grad, dh_dt) or list of those
        No row, one row, or one row per list entry (an empty list is no row).

    Raises
    ------
    ValueError
        If a row is not ``(h, grad (2,), dh_dt)`` with finite values.
    """
    if constraint is None:
        return ()
    if isinstance(constraint, list):
        return tuple(validate_constraint(row) for row in constraint)
    return (validate_constraint(constraint),)


class CBFQP:
    """Minimum-deviation safety filter for the leading point velocity.

    Parameters
    ----------
    limits : RobotLimits
        Speed limits every returned command satisfies.
    leading_point_distance : float
        L [m], the same as the barrier's evaluation point.
    alpha_gain : float
        Gain of the extended class-K function alpha(h) = alpha_gain * h [1/s], > 0
        (0.2 for DLGP-CBF, 1 for GP-CBF as published).
    slack_weight : float
        Linear penalty on the normalised slack [m/s per m/s], > 0.
    braking_deceleration : float or None
        With a deceleration a [m/s^2] (> 0), every row's h is taken at the point where the
        robot would stop if it braked now: h + d min(0, grad h . e), d = v^2 / (2 a) the braking
        distance at the current speed v (``speed`` of :meth:`certify`) and e the direction of
        travel (a first-order Taylor step along it; moving away earns nothing). The filter then
        slows down before a surface it approaches fast, and the stop is still at h = 0 (d = 0 at
        rest). None (default): the rows as given, the paper's CBF-QP.
    retreat_weight : float or None
        With a weight w_r (0 < w_r < ``slack_weight``), the part of a row that asks the leading
        point to move away (b_k > 0) becomes a row with a slack of its own, r_k >= 0, penalised
        by w_r r_k + r_k^2: when the rows and the limits conflict, the QP first gives up moving
        away from an obstacle and only then (at ``slack_weight``) lets the leading point
        approach one: exactly while ``bounds`` hold the stop, by the weights otherwise (K rows
        need K (w_r + 2 v_max) < ``slack_weight``, v_max the fastest leading point speed). Used
        only when the one-slack QP relaxes a row (module docstring); otherwise its answer is
        returned. None (default): the one shared slack of the paper's CBF-QP.
    """

    def __init__(self, limits, leading_point_distance, alpha_gain, slack_weight=100.0,
                 braking_deceleration=None, retreat_weight=None):
        if not (math.isfinite(alpha_gain) and alpha_gain > 0.0):
            raise ValueError(f'alpha_gain must be positive and finite, got {alpha_gain}')
        if not (math.isfinite(slack_weight) and slack_weight > 0.0):
            raise ValueError(f'slack_weight must be positive and finite, got {slack_weight}')
        self.limits = limits
        self.distance = validate_distance(leading_point_distance)
        self.alpha_gain = float(alpha_gain)
        if braking_deceleration is not None and not (math.isfinite(braking_deceleration)
                                                     and braking_deceleration > 0.0):
            raise ValueError('braking_deceleration must be None or positive and finite, got '
                             f'{braking_deceleration}')
        self.slack_weight = float(slack_weight)
        self.braking_deceleration = braking_deceleration
        if retreat_weight is not None and not (math.isfinite(retreat_weight)
                                               and 0.0 < retreat_weight < self.slack_weight):
            raise ValueError('retreat_weight must be None or in (0, slack_weight) so that '
                             'moving away is given up before approaching, got '
                             f'{retreat_weight} with slack_weight {self.slack_weight}')
        self.retreat_weight = None if retreat_weight is None else float(retreat_weight)
        self._solvers = {(1, False): self._setup_solver(1, False)}

    def _solver_for(self, barrier_rows, split):
        """Return the OSQP instance for ``barrier_rows`` rows, split into two levels or not.

        Each is set up on first use, then kept.
        """
        if (barrier_rows, split) not in self._solvers:
            self._solvers[barrier_rows, split] = self._setup_solver(barrier_rows, split)
        return self._solvers[barrier_rows, split]

    def _setup_solver(self, barrier_rows, split):
        # The cost is 1/2 z^T P z + q^T z. The shared slack also gets a quadratic term of its
        # linear weight: it does not change the exact-penalty property (the slope at 0 is still
        # slack_weight) but gives ADMM the curvature it needs to converge on this LP-like row.
        # A retreat slack's quadratic term has the deviation's unit weight, not retreat_weight:
        # its slope w_r + 2 r_k stays near w_r, so that several retreating rows together still
        # cost less than one approach (K (w_r + 2 r_max) < slack_weight).
        retreats = barrier_rows if split else 0
        cost = sparse.triu(sparse.diags([2.0, 2.0, 2.0 * self.slack_weight] + [2.0] * retreats),
                           format='csc')
        # Every entry of the pattern is stored with a placeholder value: the real values,
        # zeros included, arrive through update(Ax=...), which relies on this exact pattern.
        rows = barrier_rows + _LIMIT_ROWS + 2 * retreats
        variables = _NUM_VARIABLES + retreats
        pattern = sparse.csc_matrix(np.ones((rows, variables)))
        solver = osqp.OSQP()
        solver.setup(P=cost, q=np.zeros(variables), A=pattern,
                     l=np.full(rows, -np.inf), u=np.full(rows, np.inf),
                     verbose=False, rho=_RHO, adaptive_rho=False, warm_starting=True,
                     polishing=True, eps_abs=1e-7, eps_rel=1e-7, max_iter=10000)
        return solver

    def _problem(self, u_nom, normals, bounds_b, cos_theta, sin_theta, box, lateral, split):
        """Return the QP data ``(q, Ax, l, u)`` for the stored dense pattern of the solver.

        Columns: u_x, u_y, s, then, ``split`` (with ``retreat_weight``), one r_k per barrier
        row. Rows: barrier (K), v, L w, s >= 0, then, ``split``, the retreat rows
        n_k . u + r_k >= min(b_k, v_max) (K) and r_k >= 0 (K), the barrier rows then asking only
        n_k . u + s >= min(b_k, 0), with s = 0 while the box holds the stop. ``Ax`` is the
        dense matrix in CSC (column) order. The retreat demand is capped at the fastest leading
        point speed v_max of the box: no command moves away faster, and an uncapped b_k (a flat
        gradient makes it huge) would raise the slope of r_k's penalty, w_r + 2 r_k, above
        ``slack_weight``.
        """
        count = len(bounds_b)
        retreats = count if split else 0
        matrix = np.zeros((count + _LIMIT_ROWS + 2 * retreats, _NUM_VARIABLES + retreats))
        matrix[:count, :2] = normals
        matrix[count:count + 2, :2] = [[cos_theta, sin_theta], [-sin_theta, cos_theta]]
        matrix[:count, 2] = 1.0
        matrix[count + 2, 2] = 1.0
        lower = [bounds_b, [box.v_min, lateral[0], 0.0]]
        upper = [np.full(count, np.inf), [box.v_max, lateral[1], np.inf]]
        cost = [-2.0 * u_nom[0], -2.0 * u_nom[1], self.slack_weight]
        if retreats:
            fastest = math.hypot(max(abs(box.v_min), abs(box.v_max)), max(map(abs, lateral)))
            lower[0] = np.minimum(bounds_b, 0.0)
            first = count + _LIMIT_ROWS
            diagonal = np.arange(retreats)
            matrix[first:first + retreats, :2] = normals
            matrix[first + diagonal, _NUM_VARIABLES + diagonal] = 1.0
            matrix[first + retreats + diagonal, _NUM_VARIABLES + diagonal] = 1.0
            lower += [np.minimum(bounds_b, fastest), np.zeros(retreats)]
            upper.append(np.full(2 * retreats, np.inf))
            cost.extend([self.retreat_weight] * retreats)
            if box.v_min <= 0.0 <= box.v_max and box.w_min <= 0.0 <= box.w_max:
                # The stop meets every "do not approach" row: they hold exactly (s = 0), and
                # no weight ratio can trade an approach for retreats from other obstacles.
                upper[1][2] = 0.0
        return (np.array(cost), matrix.ravel(order='F'), np.concatenate(lower),
                np.concatenate(upper))

    def certify(self, state, u_nom, constraint, bounds=None, speed=0.0):
        """Return the admissible leading point velocity closest to ``u_nom``.

        Parameters
        ----------
        state : array_like, shape (3,)
            Robot pose ``(x, y, theta)`` [m, m, rad]; only theta enters the limits.
        u_nom : array_like, shape (2,)
            Nominal leading point velocity in the odom frame [m/s].
        constraint : BarrierConstraint, tuple (h, grad, dh_dt), list of them, or None
            Barrier at the leading point, one row, or a list of rows (one per obstacle
            cluster) all of which must hold; None or [] means no obstacle data, no row.
        bounds : CommandBounds, optional
            Commands admissible in this step (default: the robot's limits). Narrower bounds
            that exclude the stop (acceleration limits) make ``fallback`` return the
            admissible command nearest to a stop instead of the stop.
        speed : float
            The robot's current linear speed v [m/s] (the command being executed); used only
            with ``braking_deceleration``.

        Returns
        -------
        u_safe : numpy.ndarray, shape (2,)
            Certified leading point velocity [m/s].
        status : CertifyStatus

        Raises
        ------
        ValueError
            If an input has the wrong shape or is not finite.
        """
        theta = validate_pose(state)[2]
        u_nom = finite_array(u_nom, (2,), 'u_nom')
        constraints = validate_constraints(constraint)
        imposed = self._imposed(constraints, theta, speed)
        normals, bounds_b = self._barrier_rows(imposed)
        cos_theta, sin_theta = math.cos(theta), math.sin(theta)
        box = self.limits.bounds() if bounds is None else bounds
        lateral = (self.distance * box.w_min, self.distance * box.w_max)

        if self._admissible(u_nom, normals, bounds_b, cos_theta, sin_theta, box, lateral):
            v, w = to_unicycle(u_nom, theta, self.distance)
            return u_nom.copy(), self._status((v, w), u_nom, u_nom, constraints, imposed,
                                              SOLVED, 0, 0.0, '')

        problem = (u_nom, normals, bounds_b, cos_theta, sin_theta, box, lateral)
        start = time.perf_counter()
        result, iterations = self._solve(problem, split=False)
        usable = _succeeded(result) or _nearly_converged(result)
        if (usable and self.retreat_weight is not None and constraints
                and max(bounds_b - normals @ result.x[:2]) > SLACK_TOLERANCE):
            # The one slack had to relax a row: solve again giving up moving away before
            # approaching (module docstring). If that fails, the one-slack answer stands.
            split_result, split_iterations = self._solve(problem, split=True)
            iterations += split_iterations
            if _succeeded(split_result) or _nearly_converged(split_result):
                result = split_result
        solve_time = time.perf_counter() - start
        if not usable:
            # Brake: the admissible command nearest to a stop (the stop itself by default).
            v, w = min(max(0.0, box.v_min), box.v_max), min(max(0.0, box.w_min), box.w_max)
            u_brake = (np.zeros(2) if (v, w) == (0.0, 0.0)
                       else from_unicycle(v, w, theta, self.distance))
            return u_brake, self._status(
                (v, w), u_brake, u_nom, constraints, imposed, FALLBACK, iterations, solve_time,
                f'OSQP failed ({result.info.status}): braking')
        u_safe, v, w = self._within_limits(np.asarray(result.x[:2], dtype=float), theta, box)
        if not constraints:
            status, reason = SOLVED, 'speed limits active'
        elif max(min(b, 0.0) - n @ u_safe for n, b in zip(normals, bounds_b)) > SLACK_TOLERANCE:
            status, reason = RELAXED, 'barrier conflicts with the speed limits: row relaxed'
        elif max(b - n @ u_safe for n, b in zip(normals, bounds_b)) > SLACK_TOLERANCE:
            status, reason = RELAXED, ('barrier conflicts with the speed limits: moving away '
                                       'relaxed, no obstacle approached')
        else:
            status, reason = SOLVED, 'barrier or speed limits active'
        return u_safe, self._status((v, w), u_safe, u_nom, constraints, imposed, status,
                                    iterations, solve_time, reason)

    def _solve(self, problem, split):
        """Solve ``problem`` (the arguments of :meth:`_problem`); return (result, iterations)."""
        q, matrix, lower, upper = self._problem(*problem, split)
        solver = self._solver_for(len(problem[2]), split)
        solver.update(q=q, Ax=matrix, l=lower, u=upper)
        result = solver.solve(raise_error=False)
        iterations = int(result.info.iter)
        if not _succeeded(result):
            # A warm start from a very different previous problem can stall ADMM near a
            # degenerate vertex; the same problem converges from a cold start.
            solver.warm_start(x=np.zeros(len(q)), y=np.zeros(len(lower)))
            result = solver.solve(raise_error=False)
            iterations += int(result.info.iter)
        return result, iterations

    def certify_slow_down(self, state, u_nom, constraint, bounds=None, speed=0.0):
        """Return ``s * u_nom`` with the largest speed scale s in [0, 1] the rows admit.

        The ``slow_down`` filter policy (Nav2's collision monitor slows down the same way): the
        command keeps its direction and curvature, only its speed falls, down to a stop at the
        margin. Each row (barrier rows, v, L w) is linear in s, so the admissible scales are an
        interval; the largest one is returned. When the barrier admits no scale within the
        limits (the robot is already inside the margin and backing off is not in the command's
        direction) the scale with the least largest row violation is returned (the smallest
        such scale), status ``relaxed``. When the
        narrowed ``bounds`` admit no scale at all (acceleration limits exclude every command of
        this direction in one step) the answer is :meth:`certify`'s, and the reason says so.

        Parameters and returns as :meth:`certify`.
        """
        theta = validate_pose(state)[2]
        u_nom = finite_array(u_nom, (2,), 'u_nom')
        constraints = validate_constraints(constraint)
        imposed = self._imposed(constraints, theta, speed)
        normals, bounds_b = self._barrier_rows(imposed)
        box = self.limits.bounds() if bounds is None else bounds
        v_nom, w_nom = to_unicycle(u_nom, theta, self.distance)
        low, high = 0.0, 1.0
        for rate, row_low, row_high in ((v_nom, box.v_min, box.v_max),
                                        (w_nom, box.w_min, box.w_max)):
            low, high = _scale_interval(low, high, rate, row_low, row_high)
        if low > high:
            u_safe, status = self.certify(state, u_nom, constraint, bounds, speed)
            return u_safe, replace(status, reason='slow_down: no slower command of this '
                                   'direction is reachable; minimal deviation: ' + status.reason)
        approaches = [float(normal @ u_nom) for normal in normals]
        barrier_low, barrier_high = low, high
        for approach, bound in zip(approaches, bounds_b):
            barrier_low, barrier_high = _scale_interval(barrier_low, barrier_high,
                                                        approach, bound, math.inf)
        if barrier_low <= barrier_high:
            scale, status = barrier_high, SOLVED
        else:
            scale, status = _least_violation_scale(low, high, approaches, bounds_b), RELAXED
        u_safe = scale * u_nom
        if scale == 1.0:
            reason = ''
        elif status == SOLVED:
            reason = f'slowed down to {100.0 * scale:.0f} % of the commanded speed'
        else:
            reason = ('inside the margin and the command does not lead out: slowed down to '
                      f'{100.0 * scale:.0f} %')
        return u_safe, self._status((scale * v_nom, scale * w_nom), u_safe, u_nom, constraints,
                                    imposed, status, 0, 0.0, reason)

    def _barrier_row(self, constraint):
        """Normalised barrier row ``(n, b)`` meaning n . u >= b (b = -inf without constraint).

        ``b`` is clipped to +-``ROW_BOUND_LIMIT`` (huge barrier values).
        """
        if constraint is None:
            return np.zeros(2), -np.inf
        bound = -constraint.dh_dt - self.alpha_gain * constraint.h
        norm = float(np.hypot(*constraint.grad))
        if norm < GRADIENT_FLOOR:
            return np.zeros(2), float(np.clip(bound, -ROW_BOUND_LIMIT, ROW_BOUND_LIMIT))
        return constraint.grad / norm, float(np.clip(bound / norm, -ROW_BOUND_LIMIT,
                                                     ROW_BOUND_LIMIT))

    def _imposed(self, constraints, theta, speed):
        """Return the rows as imposed: h at the braking stop point (``braking_deceleration``)."""
        if self.braking_deceleration is None or not constraints:
            return constraints
        speed = float(speed)
        if not math.isfinite(speed):
            raise ValueError(f'speed must be finite, got {speed}')
        distance = speed * speed / (2.0 * self.braking_deceleration)
        direction = math.copysign(1.0, speed) * np.array([math.cos(theta), math.sin(theta)])
        return tuple(row._replace(h=row.h + distance * min(0.0, float(row.grad @ direction)))
                     for row in constraints)

    def _barrier_rows(self, constraints):
        """Rows ``(normals (K, 2), bounds (K,))`` of the constraints; one inactive row if none."""
        rows = [self._barrier_row(row) for row in constraints] or [self._barrier_row(None)]
        return np.array([row[0] for row in rows]), np.array([row[1] for row in rows])

    def _admissible(self, u, normals, bounds, cos_theta, sin_theta, box, lateral_bounds):
        """Whether ``u`` satisfies every row exactly (then it is the QP's solution)."""
        v = cos_theta * u[0] + sin_theta * u[1]
        lateral = -sin_theta * u[0] + cos_theta * u[1]
        return (all(n @ u >= b for n, b in zip(normals, bounds)) and box.v_min <= v <= box.v_max
                and lateral_bounds[0] <= lateral <= lateral_bounds[1])

    def _within_limits(self, u, theta, box):
        """Return ``(u, v, w)`` without the solver's residual violation of ``box``.

        The residual is of the order of the solver tolerance. v and w are returned as clipped
        because mapping the clipped u back to (v, w) could round outside the limits again.
        """
        v, w = to_unicycle(u, theta, self.distance)
        clipped_v = min(max(v, box.v_min), box.v_max)
        clipped_w = min(max(w, box.w_min), box.w_max)
        if (clipped_v, clipped_w) == (v, w):
            return u, v, w
        return from_unicycle(clipped_v, clipped_w, theta, self.distance), clipped_v, clipped_w

    def _status(self, command, u_safe, u_nom, constraints, imposed, status, iterations,
                solve_time, reason):
        """Assemble the status of the returned command; the slack is measured on it.

        With several rows, h and dh/dt are those of the row with the smallest h (as given, not
        as imposed) and the slack is the largest violation of an imposed row.
        """
        v, w = command
        if not constraints:
            slack, h, dh_dt = 0.0, math.nan, math.nan
        else:
            nearest = min(constraints, key=lambda row: row.h)
            h, dh_dt = nearest.h, nearest.dh_dt
            slack = max(max(0.0, -(float(row.grad @ u_safe) + row.dh_dt
                                   + self.alpha_gain * row.h)) for row in imposed)
        return CertifyStatus(status=status, v=v, w=w, slack=slack,
                             deviation=float(np.hypot(*(u_safe - u_nom))), h=h, dh_dt=dh_dt,
                             iterations=iterations, solve_time=solve_time, reason=reason)

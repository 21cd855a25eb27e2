"""Episode metrics of one run, computed from its per-step trajectory rows (pure, no rclpy).

Definitions (also in docs/experiment_and_campaigns.md):

- clearance: distance between the robot's footprint circle (radius of the world's robot model)
  and the nearest obstacle surface, ground truth from the simulator; negative = overlap.
- centre distance: distance from the robot's centre to the nearest obstacle surface.
- arrival time: sim time at which the simulator declared ``goal_reached`` (None otherwise),
  resolved to the simulator's 0.01 s substep (the trajectory rows are on the 0.1 s step grid).
- speed variances: population variance of the robot's linear speed v [m/s] and angular speed
  w [rad/s], sampled once per control step from the start to the end of the episode.
- path length: sum of the distances between consecutive robot positions.
- step compute time: wall time from the sensors of a step being published to the command for that
  step arriving (perception + barrier + controller, transport included), averaged over steps.

Collision accounting (the simulator reports the first contact at the 0.01 s substep it detected
it, see :class:`dlgp_cbf_ros.sim.simulator.Contact`; the rows of the step it happened in carry it
in the ``contact_*`` columns):

- min. clearance / min. centre distance: minimum over the step samples and the contact instant
  (a moving obstacle can touch the robot and be gone by the end of the step).
- at-fault collision: at first contact the contacted obstacle is static (its velocity is exactly
  zero: static obstacles and waypoint ones that reached their last point), or the robot centre's
  speed toward the contact point (its velocity projected on the unit vector from the centre to
  the contact point, the obstacle's own motion excluded) exceeds
  :data:`AT_FAULT_APPROACH_SPEED` = 0.05 m/s. Not-at-fault collision: every other collision.
  Both are False without a collision, None for a collision without a contact record.
- unsafe-belief fraction: among the steps with a finite h (the barrier value the controller used
  for that step's command; stopped steps report none), the share with h < 0 while the true
  clearance at that step exceeds :data:`UNSAFE_BELIEF_CLEARANCE` = 0.5 m. None if no step has h.
- max. speed toward an obstacle in the unsafe set [m/s]: over the steps with h < 0, the largest
  ``speed_toward_obstacle``, i.e. the robot centre's actual velocity at the step instant (v along
  the heading, the same instant as the sensors behind that h) projected on the unit vector from
  the centre to the closest outline point of the obstacle nearest to the centre. The obstacle's
  own motion is not included, so it measures what the robot itself does while its barrier says
  unsafe. Floored at 0 (moving away or standing still counts as 0); None if no step has h < 0.
- filter pass-through fraction: among the steps with a controller status, the share whose
  certified leading-point velocity equals the nominal one (filter mode: ``cmd_vel_in``) within
  :data:`PASSTHROUGH_TOLERANCE`, i.e. ``deviation`` = |u_out - u_in| < 1e-6 m/s; a stopped step
  (no deviation) counts as changed. None when no step has a deviation (MPC-DCBF).
"""

import csv
import math

import numpy as np

AT_FAULT_APPROACH_SPEED = 0.05  # [m/s]
UNSAFE_BELIEF_CLEARANCE = 0.5  # [m]
PASSTHROUGH_TOLERANCE = 1e-6  # [m/s]

# The simulator's first contact (keys of sim/state from the contact step on; units as Contact).
CONTACT_COLUMNS = (
    'contact_time', 'contact_clearance', 'contact_center_distance', 'contact_obstacle',
    'contact_obstacle_vx', 'contact_obstacle_vy', 'contact_x', 'contact_y', 'contact_robot_x',
    'contact_robot_y', 'contact_robot_vx', 'contact_robot_vy', 'contact_approach_speed')
# One row per control step; the CSV columns in this order.
TRAJECTORY_COLUMNS = (
    'time', 'x', 'y', 'yaw', 'v', 'w', 'cmd_v', 'cmd_w', 'h', 'dh_dt', 'slack', 'deviation',
    'status',
    'min_clearance', 'min_center_distance', 'collided', 'step_compute_ms',
    'speed_toward_obstacle') + CONTACT_COLUMNS
TEXT_COLUMNS = ('status', 'contact_obstacle')

METRIC_KEYS = (
    'world', 'method', 'seed', 'reached_goal', 'collided', 'at_fault_collision',
    'not_at_fault_collision', 'contact_obstacle', 'contact_time_s', 'contact_approach_speed_m_s',
    'contact_obstacle_speed_m_s', 'arrival_time_s', 'min_clearance_m', 'min_center_distance_m',
    'unsafe_belief_fraction', 'max_speed_toward_obstacle_in_unsafe_set',
    'filter_passthrough_fraction', 'linear_velocity_variance', 'angular_velocity_variance',
    'path_length_m', 'mean_step_compute_ms', 'sim_time_s', 'wall_time_s')


def _column(rows, key):
    values = [row.get(key) for row in rows]
    return np.array([np.nan if v is None or v == '' else float(v) for v in values])


def is_at_fault(obstacle_velocity, approach_speed):
    """Whether a first contact is the robot's fault (module docstring).

    Parameters
    ----------
    obstacle_velocity : array_like, shape (2,)
        The contacted obstacle's velocity at contact [m/s].
    approach_speed : float
        The robot centre's speed toward the contact point [m/s].
    """
    static = not np.any(np.asarray(obstacle_velocity, dtype=float) != 0.0)
    return bool(static or approach_speed > AT_FAULT_APPROACH_SPEED)


def first_contact(rows):
    """Return the ``contact_*`` values of the first row that has them, or None."""
    for row in rows:
        if row.get('contact_time') is not None:
            return {key: row.get(key) for key in CONTACT_COLUMNS}
    return None


def unsafe_belief_fraction(h, clearance):
    """Share of the steps with a finite h where h < 0 while the clearance exceeds 0.5 m.

    Parameters
    ----------
    h, clearance : numpy.ndarray, shape (K,)
        Barrier value per step (NaN where none) and true clearance per step [m].

    Returns
    -------
    float or None
        None when no step has a finite h.
    """
    known = np.isfinite(h)
    if not known.any():
        return None
    unsafe = (h[known] < 0.0) & (clearance[known] > UNSAFE_BELIEF_CLEARANCE)
    return float(np.count_nonzero(unsafe) / np.count_nonzero(known))


def max_speed_toward_obstacle_in_unsafe_set(h, speed_toward):
    """Largest speed toward the nearest obstacle over the steps with h < 0, floored at 0 [m/s].

    Parameters
    ----------
    h, speed_toward : numpy.ndarray, shape (K,)
        Barrier value per step (NaN where none) and the robot centre's signed speed toward the
        nearest obstacle surface per step [m/s] (NaN where unknown).

    Returns
    -------
    float or None
        None when no step has h < 0 with a known speed.
    """
    speeds = speed_toward[(h < 0.0) & np.isfinite(speed_toward)]
    return max(float(speeds.max()), 0.0) if speeds.size else None


def filter_passthrough_fraction(deviation, commanded):
    """Share of the commanded steps whose command the filter passed unchanged.

    Parameters
    ----------
    deviation : numpy.ndarray, shape (K,)
        |u_out - u_in| of each step's command [m/s] (NaN where none: stopped, MPC-DCBF, or
        no command recorded).
    commanded : numpy.ndarray of bool, shape (K,)
        Whether the step has a controller status.

    Returns
    -------
    float or None
        None when no step has a finite deviation.
    """
    if not np.isfinite(deviation).any():
        return None
    passed = np.isfinite(deviation) & (deviation < PASSTHROUGH_TOLERANCE)
    return float(np.count_nonzero(passed & commanded) / np.count_nonzero(commanded))


def _collision_accounting(contact, collided):
    """Fault keys of the metrics from the first contact's values (None: no contact record)."""
    if contact is None:
        # Without a collision nothing is anyone's fault; a collision without a contact record
        # (rows from before the simulator reported contacts) cannot be classified.
        fault = None if collided else False
        return {'at_fault_collision': fault, 'not_at_fault_collision': fault,
                'contact_obstacle': None, 'contact_time_s': None,
                'contact_approach_speed_m_s': None, 'contact_obstacle_speed_m_s': None}
    obstacle_velocity = (contact['contact_obstacle_vx'], contact['contact_obstacle_vy'])
    at_fault = is_at_fault(obstacle_velocity, contact['contact_approach_speed'])
    return {'at_fault_collision': at_fault, 'not_at_fault_collision': not at_fault,
            'contact_obstacle': contact['contact_obstacle'],
            'contact_time_s': contact['contact_time'],
            'contact_approach_speed_m_s': contact['contact_approach_speed'],
            'contact_obstacle_speed_m_s': math.hypot(*obstacle_velocity)}


def compute_metrics(rows, episode, world, method, seed, wall_time_s, episode_time=None):
    """Summarise one episode.

    Parameters
    ----------
    rows : list of dict
        Trajectory rows with the keys of :data:`TRAJECTORY_COLUMNS` (missing values None).
    episode : str
        Final episode state: ``goal_reached``, ``collision``, ``time_limit`` or other.
    world, method : str
        Names recorded in the result.
    seed : int
        Random seed of the run.
    wall_time_s : float
        Wall-clock duration of the run [s].
    episode_time : float, optional
        Sim time of the episode's end as reported by the simulator [s]; defaults to the time of
        the last row.

    Returns
    -------
    dict
        The keys of :data:`METRIC_KEYS` (JSON-serialisable; NaN replaced by None).
    """
    if not rows:
        raise ValueError('no trajectory rows recorded: the simulator never reported a step')
    time = _column(rows, 'time')
    xy = np.column_stack([_column(rows, 'x'), _column(rows, 'y')])
    clearance = _column(rows, 'min_clearance')
    centre = _column(rows, 'min_center_distance')
    collided_rows = _column(rows, 'collided')
    compute = _column(rows, 'step_compute_ms')
    h = _column(rows, 'h')
    contact = first_contact(rows)
    collided = bool(episode == 'collision' or np.nansum(collided_rows) > 0
                    or contact is not None)
    # The contact instant lies between step samples: the minima include it.
    contact_clearance, contact_centre = ((np.nan, np.nan) if contact is None else
                                         (contact['contact_clearance'],
                                          contact['contact_center_distance']))
    metrics = {
        'world': world,
        'method': method,
        'seed': int(seed),
        'reached_goal': episode == 'goal_reached',
        'collided': collided,
        **_collision_accounting(contact, collided),
        'arrival_time_s': (float(time[-1] if episode_time is None else episode_time)
                           if episode == 'goal_reached' else None),
        'min_clearance_m': float(np.nanmin(np.append(clearance, contact_clearance))),
        'min_center_distance_m': float(np.nanmin(np.append(centre, contact_centre))),
        'unsafe_belief_fraction': unsafe_belief_fraction(h, clearance),
        'max_speed_toward_obstacle_in_unsafe_set': max_speed_toward_obstacle_in_unsafe_set(
            h, _column(rows, 'speed_toward_obstacle')),
        'filter_passthrough_fraction': filter_passthrough_fraction(
            _column(rows, 'deviation'), np.array([row.get('status') is not None
                                                  for row in rows])),
        'linear_velocity_variance': float(np.nanvar(_column(rows, 'v'))),
        'angular_velocity_variance': float(np.nanvar(_column(rows, 'w'))),
        'path_length_m': float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1))),
        'mean_step_compute_ms': (float(np.nanmean(compute))
                                 if np.isfinite(compute).any() else None),
        'sim_time_s': float(time[-1]),
        'wall_time_s': float(wall_time_s),
    }
    return {key: (None if isinstance(value, float) and math.isnan(value) else value)
            for key, value in metrics.items()}


def write_trajectory_csv(path, rows):
    """Write rows to ``path`` with the columns of :data:`TRAJECTORY_COLUMNS`."""
    with open(path, 'w', newline='') as handle:
        writer = csv.DictWriter(handle, fieldnames=TRAJECTORY_COLUMNS, extrasaction='ignore')
        writer.writeheader()
        for row in rows:
            writer.writerow({key: ('' if row.get(key) is None else row[key])
                             for key in TRAJECTORY_COLUMNS})


def read_trajectory_csv(path):
    """Read a trajectory CSV back into rows (numbers as float, empty cells as None)."""
    rows = []
    with open(path, newline='') as handle:
        for raw in csv.DictReader(handle):
            row = {}
            for key, value in raw.items():
                if value == '':
                    row[key] = None
                elif key in TEXT_COLUMNS:
                    row[key] = value
                else:
                    row[key] = float(value)
            rows.append(row)
    return rows

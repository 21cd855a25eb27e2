"""Episode metrics of one run, computed from its per-step trajectory rows (pure, no rclpy).

Definitions (also in the README):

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
"""

import csv
import math

import numpy as np

# One row per control step; the CSV columns in this order.
TRAJECTORY_COLUMNS = (
    'time', 'x', 'y', 'yaw', 'v', 'w', 'cmd_v', 'cmd_w', 'h', 'dh_dt', 'slack', 'status',
    'min_clearance', 'min_center_distance', 'collided', 'step_compute_ms')

METRIC_KEYS = (
    'world', 'method', 'seed', 'reached_goal', 'collided', 'arrival_time_s', 'min_clearance_m',
    'min_center_distance_m', 'linear_velocity_variance', 'angular_velocity_variance',
    'path_length_m', 'mean_step_compute_ms', 'sim_time_s', 'wall_time_s')


def _column(rows, key):
    values = [row.get(key) for row in rows]
    return np.array([np.nan if v is None or v == '' else float(v) for v in values])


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
    metrics = {
        'world': world,
        'method': method,
        'seed': int(seed),
        'reached_goal': episode == 'goal_reached',
        'collided': bool(episode == 'collision' or np.nansum(collided_rows) > 0),
        'arrival_time_s': (float(time[-1] if episode_time is None else episode_time)
                           if episode == 'goal_reached' else None),
        'min_clearance_m': float(np.nanmin(clearance)),
        'min_center_distance_m': float(np.nanmin(centre)),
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
                elif key == 'status':
                    row[key] = value
                else:
                    row[key] = float(value)
            rows.append(row)
    return rows

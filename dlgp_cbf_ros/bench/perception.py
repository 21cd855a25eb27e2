r"""Benchmark of the perception pipeline on a simulated world (script, not a test).

Drives the simulator's robot and prints the cost per scan and the velocity estimates against
ground truth, in total and per obstacle. With ``--replay`` the robot replays the commands of a
recorded run (the ``trajectory.csv`` of a lockstep ``launch_all`` run with the same world and seed
reproduces that run exactly, so perception is measured along the path the stack really drove);
without it, the robot drives straight at the goal with no avoidance until the episode ends (e.g.
a collision)::

    PYTHONPATH=. .venv/bin/python -m dlgp_cbf_ros.bench.perception --world paper \
        --replay results/paper/dlgp_cbf/trajectory.csv

Every confirmed track within ``--match`` metres of an obstacle's true centre is compared with that
obstacle: ``|v_est - v_true|`` for moving obstacles, ``|v_est|`` for static ones. Each comparison
falls in one phase:

- ``first second``: within 1 s of the start of a sighting. An obstacle is *seen* in a scan when at
  least ``cluster_min_samples`` occupied cells lie within its radius plus one cell of its true
  centre, all farther than ``cluster_eps`` from the grid edge (closer clusters are cut by the
  edge and never tracked, by design); a sighting starts when it is seen after more than
  ``max_misses`` scans unseen (long enough for any track of it to be deleted, so the filter must
  start afresh);
- ``manoeuvre``: within 1 s after its true velocity changed (the waypoint obstacles reverse
  instantly, which no causal estimator follows at once);
- ``steady``: the rest. The acceptance figures (velocity error < 0.1 m/s within 1 s of first
  sight, static median < 0.05 m/s) are the steady ones.
"""

import argparse
import math
import time

import numpy as np

from dlgp_cbf_ros.metrics import read_trajectory_csv
from dlgp_cbf_ros.perception.pipeline import PerceptionPipeline
from dlgp_cbf_ros.resources import world_path
from dlgp_cbf_ros.sim.simulator import Simulator
from dlgp_cbf_ros.sim.world import load_world

PHASES = ('first second', 'manoeuvre', 'steady')
SETTLING_TIME = 1.0     # [s] the acceptance's 'within 1 s'
VELOCITY_CHANGE = 1e-6  # [m/s] a larger change of the true velocity between scans is a manoeuvre


def heading_command(pose, goal, speed, gain=2.0):
    """Unicycle command steering straight at ``goal`` at ``speed`` [m/s]."""
    bearing = math.atan2(goal[1] - pose[1], goal[0] - pose[0])
    return speed, gain * math.remainder(bearing - pose[2], 2.0 * math.pi)


class ObstacleRecord:
    """What happened to one obstacle: sightings, tracks, and errors per phase [m/s]."""

    def __init__(self, obstacle):
        self.obstacle = obstacle
        self.errors = {phase: [] for phase in PHASES}
        self.track_ids = set()
        self.sightings = 0
        self.seen_scans = 0
        self.reported_scans = 0
        self.sighting_start = None
        self.unseen_scans = math.inf
        self.last_velocity = None
        self.manoeuvre_time = -math.inf

    def observe(self, stamp, seen, velocity, max_misses):
        """Update the sighting and manoeuvre clocks for one scan."""
        if self.last_velocity is not None and np.any(
                np.abs(velocity - self.last_velocity) > VELOCITY_CHANGE):
            self.manoeuvre_time = stamp
        self.last_velocity = velocity
        if not seen:
            self.unseen_scans += 1
            return
        self.seen_scans += 1
        if self.unseen_scans > max_misses:
            self.sightings += 1
            self.sighting_start = stamp
        self.unseen_scans = 0

    def phase(self, stamp):
        """Phase of a comparison made at ``stamp`` [s]."""
        if self.sighting_start is None or stamp - self.sighting_start < SETTLING_TIME:
            return 'first second'
        if stamp - self.manoeuvre_time < SETTLING_TIME:
            return 'manoeuvre'
        return 'steady'


def observe_visibility(records, result, params, truth_xy, truth_v, seen_radius):
    """Tell each obstacle's record whether perception could see it in this scan.

    An obstacle counts as seen when at least ``cluster_min_samples`` occupied cells lie within
    its ``seen_radius`` [m] and all of them inside the grid's interior (``cluster_eps`` from
    the edge, where clusters are cut).
    """
    cells = result.cell_centres
    geometry = result.geometry
    origin = np.array([geometry.origin_x, geometry.origin_y])
    low = origin + params.cluster_eps
    high = (origin + np.array([geometry.width, geometry.height]) * geometry.resolution
            - params.cluster_eps)
    for index, record in enumerate(records):
        near = cells[np.hypot(*(cells - truth_xy[index]).T) <= seen_radius[index]]
        seen = (len(near) >= params.cluster_min_samples
                and np.all((near >= low) & (near <= high)))
        record.observe(result.stamp, seen, truth_v[index], params.tracker.max_misses)


def run(world_name, duration, speed, seed, match, replay=None):
    """Drive, perceive and collect per-scan costs [s] and one ObstacleRecord per obstacle.

    ``replay`` is a list of recorded commands (v, w), one per step, used instead of the
    straight drive; the run then lasts as long as the recording.
    """
    world = load_world(world_path(world_name))
    if replay is not None:
        duration = len(replay) * world.step_period
    simulator = Simulator(world, seed=seed)
    pipeline = PerceptionPipeline()
    params = pipeline.params
    records = [ObstacleRecord(obstacle) for obstacle in world.obstacles]
    seen_radius = np.array([o.bounding_radius for o in world.obstacles]) + params.resolution
    costs = []
    try:
        while simulator.time < duration and simulator.episode.running:
            scan = simulator.scan()
            start = time.perf_counter()
            result = pipeline.process(scan.ranges, scan.angles, simulator.pose, scan.stamp,
                                      scan.range_min, scan.range_max)
            costs.append(time.perf_counter() - start)
            truth_xy = world.obstacle_poses(scan.stamp)[:, :2]
            truth_v = world.obstacle_velocities(scan.stamp)
            observe_visibility(records, result, params, truth_xy, truth_v, seen_radius)
            for track in result.tracks:
                distance = np.hypot(*(truth_xy - (track.x, track.y)).T)
                index = int(np.argmin(distance))
                if distance[index] > match:
                    continue
                record = records[index]
                record.track_ids.add(track.id)
                record.reported_scans += 1
                error = math.hypot(track.vx - truth_v[index, 0], track.vy - truth_v[index, 1])
                record.errors[record.phase(scan.stamp)].append(error)
            if replay is None:
                simulator.step(*heading_command(simulator.pose, world.goal, speed))
            else:
                simulator.step(*replay[simulator.steps])
    finally:
        simulator.close()
    return np.array(costs), records


def describe(name, values, unit):
    """One line: count, median, 90th percentile and maximum."""
    if len(values) == 0:
        return f'{name}: none'
    return (f'{name}: n={len(values)} median={np.median(values):.4f} '
            f'p90={np.percentile(values, 90):.4f} max={np.max(values):.4f} {unit}')


def obstacle_table(records):
    """Markdown table, one row per obstacle, of sightings, tracks and errors per phase."""
    lines = ['| obstacle | speed [m/s] | sightings | tracks | seen / reported scans | '
             'steady n, median, p90, max [m/s] | first second max | manoeuvre max |',
             '|---|---|---|---|---|---|---|---|']

    def maximum(values):
        return f'{max(values):.3f}' if values else '-'
    for record in records:
        obstacle = record.obstacle
        speed = obstacle.speed if obstacle.motion == 'waypoints' else float(
            np.hypot(*obstacle.velocity))
        steady = record.errors['steady']
        summary = (f'{len(steady)}, {np.median(steady):.3f}, {np.percentile(steady, 90):.3f}, '
                   f'{max(steady):.3f}' if steady else '0')
        lines.append(f'| {obstacle.name} | {speed:.2f} | {record.sightings} | '
                     f'{len(record.track_ids)} | {record.seen_scans} / {record.reported_scans} | '
                     f'{summary} | {maximum(record.errors["first second"])} | '
                     f'{maximum(record.errors["manoeuvre"])} |')
    return '\n'.join(lines)


def pooled(records, dynamic, phase):
    """Errors of one phase over the moving (``dynamic``) or the static obstacles."""
    return np.array([error for record in records if record.obstacle.is_dynamic == dynamic
                     for error in record.errors[phase]])


def main(args=None):
    """Parse arguments, run, print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--world', default='paper')
    parser.add_argument('--duration', type=float, default=20.0, help='simulated time [s]')
    parser.add_argument('--speed', type=float, default=0.65, help='robot speed [m/s]')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--match', type=float, default=0.5,
                        help='track-to-truth association radius [m]')
    parser.add_argument('--replay', default=None,
                        help='trajectory.csv of a launch_all run whose commands are replayed')
    options = parser.parse_args(args)
    replay = None
    if options.replay is not None:
        replay = [(row['cmd_v'] or 0.0, row['cmd_w'] or 0.0)
                  for row in read_trajectory_csv(options.replay)]
    costs, records = run(options.world, options.duration, options.speed, options.seed,
                         options.match, replay)
    drive = (f'replaying {options.replay}' if replay is not None
             else f'straight drive at {options.speed} m/s')
    print(f'world {options.world}, {len(costs)} scans ({drive})')
    print(describe('cost per scan', costs * 1e3, 'ms'))
    moving = pooled(records, True, 'steady')
    static = pooled(records, False, 'steady')
    print('acceptance (steady phase: >= 1 s after the start of a sighting and after a '
          'manoeuvre):')
    print('  ' + describe('moving obstacles, velocity error', moving, 'm/s'))
    if len(moving):
        print(f'  moving obstacles, share with error < 0.1 m/s: '
              f'{np.mean(moving < 0.1):.3f}')
    print('  ' + describe('static obstacles, estimated speed', static, 'm/s'))
    print('other phases:')
    for dynamic, kind in ((True, 'moving'), (False, 'static')):
        for phase in PHASES[:2]:
            values = pooled(records, dynamic, phase)
            if not dynamic and phase == 'manoeuvre':
                continue
            print('  ' + describe(f'{kind} obstacles, {phase}', values, 'm/s'))
    all_static = np.concatenate([pooled(records, False, phase) for phase in PHASES])
    print('  ' + describe('static obstacles, every phase', all_static, 'm/s'))
    print('per obstacle:')
    print(obstacle_table(records))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

r"""Benchmark of the obstacle memory and the slow-mover test (script, not a test).

Run: ``PYTHONPATH=. .venv/bin/python -m dlgp_cbf_ros.bench.memory [--odom-noise 0.01]
[--repeats 5]``

Three measurements in the simulator, all with the VLP-16's own 0.9 m minimum range (the sensor
sections below omit ``range_min``), the robot driven by scripted commands (no controller):

1. **Blind zone** (world ``ORBIT``): the robot drives past a post of radius 0.15 m and then
   circles it at 0.6 m from its centre, at 0.3 m/s, for 10 s: the post's surface stays 0.45 m
   from the sensor, inside the blind zone, for the whole orbit. Every scan, each memory cell
   within 0.4 m of the post is compared with the true outline: the distance from its published
   point (perception's ``cell_points``: by default the mean of the cell's returns when it was
   last seen; a cell centre is up to half a diagonal, 0.071 m, off) to the circle, and that
   distance beyond the cell itself (0 if the outline passes through the cell); the first for
   the cells seen in the scans of the approach too (the floor of a fresh scan). With
   ``--odom-noise`` the pipeline gets the simulator's noisy odometry (white noise of that standard
   deviation on x, y [m] and yaw [rad]) instead of the true pose.
2. **Cost** (the drive of measurement 3, 250 scans of nine obstacles, recorded once): every scan
   goes through two pipelines, memory on and memory off (same velocity test), in alternating
   order, and the whole drive is replayed ``--repeats`` times (default 5) with fresh pipelines;
   each scan's cost is its minimum over the repeats (other load on the machine only adds). The
   per-scan cost of each and the median of the per-scan differences are reported.
3. **Slow movers** (world ``MOVERS``): circles moving at 0.10-0.20 m/s (along, across and against
   the robot's direction) and static ones, passed by the robot at 0.5 m/s. A sighting starts
   as in :mod:`dlgp_cbf_ros.bench.perception`; for each, the time from its start to the first
   report of the obstacle as moving, and from 1 s on the share of reports that are moving. For
   static obstacles the reported speeds (every report). The filter test alone
   (``velocity_window`` 0, the published configuration) is measured on the same scans.
"""

import argparse
import math
import time

import numpy as np

from dlgp_cbf_ros.bench.perception import heading_command, ObstacleRecord, observe_visibility
from dlgp_cbf_ros.perception.pipeline import PerceptionParams, PerceptionPipeline
from dlgp_cbf_ros.perception.tracking import TrackerParams
from dlgp_cbf_ros.sim.simulator import Simulator
from dlgp_cbf_ros.sim.world import world_from_dict

POST = {'name': 'post', 'shape': 'cylinder', 'radius': 0.15, 'position': [2.03, 0.62]}
ORBIT = {
    'name': 'memory_orbit', 'robot': {'model': 'burger', 'preset': 'paper', 'start': [0, 0, 0]},
    'goal': [9.0, 0.0], 'sensor': {'type': 'vlp16'}, 'time_limit': 60.0,
    'obstacles': [POST,
                  {'name': 'far_post', 'shape': 'cylinder', 'radius': 0.3,
                   'position': [4.5, -1.5]},
                  {'name': 'wall', 'shape': 'box', 'size': [0.2, 4.0, 1.0],
                   'position': [5.5, 1.0]}]}
APPROACH_SPEED = 0.3        # [m/s] along +x until abeam the post
ORBIT_RADIUS = 0.6          # [m] robot centre to post centre
ORBIT_TIME = 10.0           # [s]

MOVERS = {
    # Movers in lanes 1.5 m beside the path, static circles 2.9 m beside it: no two obstacles come
    # within DBSCAN's eps of each other (a merged cluster is another known limit).
    'name': 'memory_slow_movers',
    'robot': {'model': 'burger', 'preset': 'paper', 'start': [0, 0, 0]},
    'goal': [14.0, 0.0], 'sensor': {'type': 'vlp16'}, 'time_limit': 60.0,
    'obstacles': [
        {'name': 'along_0.10', 'shape': 'cylinder', 'radius': 0.3, 'position': [3.0, 1.5],
         'velocity': [0.10, 0.0]},
        {'name': 'along_0.15', 'shape': 'cylinder', 'radius': 0.3, 'position': [6.0, -1.5],
         'velocity': [0.15, 0.0]},
        {'name': 'across_0.10', 'shape': 'cylinder', 'radius': 0.25, 'position': [8.0, 1.8],
         'velocity': [0.0, 0.10]},
        {'name': 'against_0.20', 'shape': 'cylinder', 'radius': 0.3, 'position': [13.0, 1.5],
         'velocity': [-0.20, 0.0]},
        {'name': 'along_0.12', 'shape': 'cylinder', 'radius': 0.2, 'position': [10.0, -1.5],
         'velocity': [0.12, 0.0]},
        {'name': 'static_a', 'shape': 'cylinder', 'radius': 0.3, 'position': [2.5, -2.9]},
        {'name': 'static_b', 'shape': 'cylinder', 'radius': 0.35, 'position': [4.5, -2.9]},
        {'name': 'static_c', 'shape': 'cylinder', 'radius': 0.3, 'position': [11.0, 3.0]},
        {'name': 'static_d', 'shape': 'cylinder', 'radius': 0.4, 'position': [12.5, -2.9]}]}
MOVERS_SPEED = 0.5          # [m/s]
MOVERS_DURATION = 25.0      # [s]


def scan_inputs(simulator, odom_noise):
    """One scan and the pose handed to perception: ``(ranges, angles, pose, scan)``."""
    scan = simulator.scan()
    pose = simulator.pose
    if odom_noise > 0.0:
        pose, _ = simulator.odometry(odom_noise, odom_noise, 0.0)
    return np.asarray(scan.ranges, dtype=float), scan.angles, pose, scan


def outline_errors(points, post_xy, radius, half_cell):
    """Distances [m] of published cell points to a circle outline, and beyond the cell."""
    distance = np.abs(np.hypot(*(points - post_xy).T) - radius)
    return distance, np.maximum(distance - half_cell, 0.0)


def blind_zone(seed, odom_noise):
    """Measurement 1 (module docstring): per-scan records during the orbit."""
    world = world_from_dict(ORBIT)
    simulator = Simulator(world, seed=seed)
    pipeline = PerceptionPipeline()
    post_xy = np.array(POST['position'])
    half_cell = pipeline.params.resolution / math.sqrt(2.0)
    abeam = (POST['position'][0] - world.robot.start[0]) / APPROACH_SPEED
    records, approach = [], []
    try:
        while simulator.time < abeam + ORBIT_TIME - 1e-9 and simulator.episode.running:
            ranges, angles, pose, scan = scan_inputs(simulator, odom_noise)
            result = pipeline.process(ranges, angles, pose, scan.stamp, scan.range_min,
                                      scan.range_max)
            if simulator.time >= abeam:
                memory = result.memory
                near = np.hypot(*(memory.cell_points - post_xy).T) <= 0.4
                seen = np.hypot(*(result.cell_points - post_xy).T) <= 0.4
                distance, beyond = outline_errors(memory.cell_points[near], post_xy,
                                                  POST['radius'], half_cell)
                records.append({'time': simulator.time - abeam, 'cells': int(near.sum()),
                                'seen': int(seen.sum()), 'distance': distance,
                                'beyond': beyond, 'values': memory.cell_values[near],
                                'sensor_range': float(np.hypot(*(post_xy - pose[:2])))})
                command = (APPROACH_SPEED, APPROACH_SPEED / ORBIT_RADIUS)
            else:
                seen = result.cell_points[np.hypot(*(result.cell_points - post_xy).T) <= 0.4]
                approach.append(outline_errors(seen, post_xy, POST['radius'], half_cell)[0])
                command = (APPROACH_SPEED, 0.0)
            simulator.step(*command)
        outcome = simulator.episode.state
    finally:
        simulator.close()
    return records, np.concatenate(approach), outcome


def cost(seed, repeats):
    """Measurement 2 (module docstring): per-scan costs [s] with and without memory.

    The drive is recorded once; its scans then go through ``repeats`` fresh pairs of pipelines,
    each scan through both, the order alternating per scan. Each scan's cost is its minimum over
    the repeats (the timeit convention: what other load on the machine adds only ever raises a
    time).
    """
    world = world_from_dict(MOVERS)
    simulator = Simulator(world, seed=seed)
    scans = []
    try:
        while simulator.time < MOVERS_DURATION and simulator.episode.running:
            ranges, angles, pose, scan = scan_inputs(simulator, 0.0)
            scans.append((ranges, angles, pose, scan.stamp, scan.range_min, scan.range_max))
            simulator.step(*heading_command(simulator.pose, world.goal, MOVERS_SPEED))
    finally:
        simulator.close()
    costs = {'on': np.full(len(scans), np.inf), 'off': np.full(len(scans), np.inf)}
    for repeat in range(repeats):
        order = (('on', PerceptionPipeline()),
                 ('off', PerceptionPipeline(PerceptionParams(memory=None))))
        for index, scan in enumerate(scans):
            for name, pipeline in (order if (index + repeat) % 2 == 0 else order[::-1]):
                start = time.perf_counter()
                pipeline.process(*scan)
                costs[name][index] = min(costs[name][index], time.perf_counter() - start)
    return costs


class MoverRecord(ObstacleRecord):
    """An :class:`ObstacleRecord` that also logs when each sighting was first reported moving."""

    def __init__(self, obstacle):
        super().__init__(obstacle)
        self.first_moving = []      # per sighting: delay [s] to the first moving report, or None
        self.reports = []           # (time since the sighting started [s], reported speed)

    def observe(self, stamp, seen, velocity, max_misses):
        """Update the clocks; open a new per-sighting entry when a sighting starts."""
        before = self.sightings
        super().observe(stamp, seen, velocity, max_misses)
        if self.sightings > before:
            self.first_moving.append(None)

    def report(self, stamp, speed):
        """Log one report of this obstacle's speed [m/s] at ``stamp`` [s]."""
        if self.sighting_start is None:
            return
        since = stamp - self.sighting_start
        self.reports.append((since, speed))
        if speed > 0.0 and self.first_moving and self.first_moving[-1] is None:
            self.first_moving[-1] = since


def slow_movers(seed, velocity_window, match=0.5):
    """Measurement 3 (module docstring): one MoverRecord per obstacle."""
    world = world_from_dict(MOVERS)
    simulator = Simulator(world, seed=seed)
    params = PerceptionParams(tracker=TrackerParams(velocity_window=velocity_window))
    pipeline = PerceptionPipeline(params)
    records = [MoverRecord(obstacle) for obstacle in world.obstacles]
    seen_radius = np.array([o.bounding_radius for o in world.obstacles]) + params.resolution
    try:
        while simulator.time < MOVERS_DURATION and simulator.episode.running:
            ranges, angles, pose, scan = scan_inputs(simulator, 0.0)
            result = pipeline.process(ranges, angles, pose, scan.stamp, scan.range_min,
                                      scan.range_max)
            truth_xy = world.obstacle_poses(scan.stamp)[:, :2]
            truth_v = world.obstacle_velocities(scan.stamp)
            observe_visibility(records, result, params, truth_xy, truth_v, seen_radius)
            for track in result.tracks:
                distance = np.hypot(*(truth_xy - (track.x, track.y)).T)
                index = int(np.argmin(distance))
                if distance[index] <= match:
                    records[index].report(scan.stamp, math.hypot(track.vx, track.vy))
            simulator.step(*heading_command(simulator.pose, world.goal, MOVERS_SPEED))
        outcome = simulator.episode.state
    finally:
        simulator.close()
    return records, outcome


def describe(name, values, unit, digits=4):
    """One line: count, median, 90th percentile and maximum."""
    values = np.asarray(values, dtype=float)
    if len(values) == 0:
        return f'{name}: none'
    return (f'{name}: n={len(values)} median={np.median(values):.{digits}f} '
            f'p90={np.percentile(values, 90):.{digits}f} max={np.max(values):.{digits}f} {unit}')


def print_blind_zone(records, approach, outcome, odom_noise):
    """Print measurement 1."""
    noise = f'odometry with {odom_noise} white noise' if odom_noise else 'exact odometry'
    print(f'1. blind zone: post r={POST["radius"]} m circled at {ORBIT_RADIUS} m for '
          f'{ORBIT_TIME} s ({noise}; episode {outcome}), {len(records)} scans')
    ranges = [r['sensor_range'] for r in records]
    print(f'   sensor to post centre {min(ranges):.2f}-{max(ranges):.2f} m (surface inside the '
          f'0.9 m blind zone); post cells in the scan: max {max(r["seen"] for r in records)}')
    counts = [r['cells'] for r in records]
    print(f'   remembered post cells per scan: min {min(counts)}, max {max(counts)}; values '
          f'{min(int(v.min()) for r in records for v in [r["values"]] if len(v))}-'
          f'{max(int(v.max()) for r in records for v in [r["values"]] if len(v))}')
    distance = np.concatenate([r['distance'] for r in records])
    beyond = np.concatenate([r['beyond'] for r in records])
    print('   ' + describe('published cell point to true outline', distance, 'm'))
    print('   ' + describe('outline beyond the cell', beyond, 'm'))
    print('   ' + describe('same for the cells seen in the scans of the approach', approach, 'm'))
    last = [r for r in records if r['time'] >= ORBIT_TIME - 1.0]
    print('   ' + describe('published cell point to true outline, last second',
                           np.concatenate([r['distance'] for r in last]), 'm'))


def print_cost(costs, repeats):
    """Print measurement 2."""
    on, off = costs['on'] * 1e3, costs['off'] * 1e3
    print(f'2. cost per scan, {MOVERS["name"]} drive, {len(on)} scans of '
          f'{len(MOVERS["obstacles"])} obstacles, both pipelines on each scan, alternating '
          f'order, minimum over {repeats} repeats')
    print('   ' + describe('memory on ', on, 'ms', 3))
    print('   ' + describe('memory off', off, 'ms', 3))
    print('   ' + describe('difference on - off (per scan)', on - off, 'ms', 3))


def print_movers(records, outcome, label):
    """Print measurement 3 for one configuration."""
    print(f'3. slow movers, {label} (episode {outcome})')
    moving_share = []
    for record in records:
        obstacle = record.obstacle
        if not obstacle.is_dynamic:
            continue
        speed = float(np.hypot(*obstacle.velocity))
        later = [s for since, s in record.reports if since >= 1.0]
        share = float(np.mean([s > 0.0 for s in later])) if later else math.nan
        moving_share.append(share)
        delays = ', '.join('never' if d is None else f'{d:.1f} s' for d in record.first_moving)
        print(f'   {obstacle.name}: {speed:.2f} m/s, sightings {record.sightings}, first '
              f'reported moving after [{delays}], moving in {share:.3f} of {len(later)} '
              f'reports from 1 s on')
    static = [s for record in records if not record.obstacle.is_dynamic
              for _, s in record.reports]
    print('   ' + describe('static obstacles, reported speed (every report)', static, 'm/s'))
    return moving_share


def main(argv=None):
    """Parse arguments, run the three measurements, print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--odom-noise', type=float, default=0.0,
                        help='white odometry noise for measurement 1 [m and rad]')
    parser.add_argument('--repeats', type=int, default=5,
                        help='passes over the recorded drive in measurement 2 (>= 1)')
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f'--repeats must be >= 1, got {args.repeats}')
    print_blind_zone(*blind_zone(args.seed, args.odom_noise), args.odom_noise)
    print_cost(cost(args.seed, args.repeats), args.repeats)
    print_movers(*slow_movers(args.seed, 1.0), 'window test on (default)')
    print_movers(*slow_movers(args.seed, 0.0), 'filter test alone (velocity_window 0)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

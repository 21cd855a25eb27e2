"""Benchmark of the perception pipeline on a simulated world (script, not a test).

Drives the simulator's robot along the straight line to the goal (a simple scripted drive, no
avoidance: the run stops at the episode's end, for example a collision) and prints
the cost per scan and the velocity estimates against ground truth::

    PYTHONPATH=. .venv/bin/python -m dlgp_cbf_ros.bench.perception --world paper --duration 20

Velocity errors are taken for every obstacle of the world that has a confirmed track within
``--match`` metres of its true centre, separately for moving obstacles (|v_est - v_true|) and
static ones (|v_est|); scans in the first second after an obstacle is first tracked are reported
apart (the filter's transient).
"""

import argparse
import math
import time

import numpy as np

from dlgp_cbf_ros.perception.pipeline import PerceptionPipeline
from dlgp_cbf_ros.resources import world_path
from dlgp_cbf_ros.sim.simulator import Simulator
from dlgp_cbf_ros.sim.world import load_world


def heading_command(pose, goal, speed, gain=2.0):
    """Unicycle command steering straight at ``goal`` at ``speed`` [m/s]."""
    bearing = math.atan2(goal[1] - pose[1], goal[0] - pose[0])
    return speed, gain * math.remainder(bearing - pose[2], 2.0 * math.pi)


def run(world_name, duration, speed, seed, match):
    """Drive, perceive and collect per-scan costs and velocity errors."""
    world = load_world(world_path(world_name))
    simulator = Simulator(world, seed=seed)
    pipeline = PerceptionPipeline()
    costs, moving, static, transient = [], [], [], []
    first_tracked = {}
    try:
        while simulator.time < duration and simulator.episode.running:
            scan = simulator.scan()
            angles = scan.angle_min + scan.angle_increment * np.arange(len(scan.ranges))
            start = time.perf_counter()
            result = pipeline.process(scan.ranges, angles, simulator.pose, scan.stamp,
                                      scan.range_min, scan.range_max)
            costs.append(time.perf_counter() - start)
            truth_xy = world.obstacle_poses(scan.stamp)[:, :2]
            truth_v = world.obstacle_velocities(scan.stamp)
            for track in result.tracks:
                distance = np.hypot(*(truth_xy - (track.x, track.y)).T)
                index = int(np.argmin(distance))
                if distance[index] > match:
                    continue
                first_tracked.setdefault(index, scan.stamp)
                error = math.hypot(track.vx - truth_v[index, 0], track.vy - truth_v[index, 1])
                if scan.stamp - first_tracked[index] < 1.0:
                    transient.append(error)
                elif world.obstacles[index].is_dynamic:
                    moving.append(error)
                else:
                    static.append(error)
            simulator.step(*heading_command(simulator.pose, world.goal, speed))
    finally:
        simulator.close()
    return np.array(costs), np.array(moving), np.array(static), np.array(transient)


def describe(name, values, unit):
    """One line: count, median, 90th percentile and maximum."""
    if len(values) == 0:
        return f'{name}: none'
    return (f'{name}: n={len(values)} median={np.median(values):.4f} '
            f'p90={np.percentile(values, 90):.4f} max={np.max(values):.4f} {unit}')


def main(args=None):
    """Parse arguments, run, print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--world', default='paper')
    parser.add_argument('--duration', type=float, default=20.0, help='simulated time [s]')
    parser.add_argument('--speed', type=float, default=0.65, help='robot speed [m/s]')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--match', type=float, default=0.5,
                        help='track-to-truth association radius [m]')
    options = parser.parse_args(args)
    costs, moving, static, transient = run(options.world, options.duration, options.speed,
                                           options.seed, options.match)
    print(f'world {options.world}, {len(costs)} scans (until {len(costs) * 0.1:.1f} s at '
          f'10 Hz), robot speed {options.speed} m/s')
    print(describe('cost per scan', costs * 1e3, 'ms'))
    print(describe('moving obstacles, velocity error (>= 1 s after first track)', moving, 'm/s'))
    print(describe('static obstacles, estimated speed (>= 1 s after first track)', static,
                   'm/s'))
    print(describe('first second of each track, velocity error', transient, 'm/s'))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

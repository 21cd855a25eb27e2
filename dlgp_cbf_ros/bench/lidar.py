"""Benchmark the simulated VLP-16 and the simulator's speed-up over real time.

Run: ``PYTHONPATH=. .venv/bin/python -m dlgp_cbf_ros.bench.lidar [--scans 200] [--no-node]``

Measures on the paper world, with the robot posed along the straight start -> goal path:
1. the full VLP-16 scan (28,800 rays: analytic cast + noise + flattening), median and p95;
2. pybullet's ``rayTestBatch`` on the same rays (the reference caster);
3. the core's speed-up: one ``step`` + one ``scan`` per step period for 30 simulated seconds;
4. the sim node's lockstep speed-up with a trivial in-process controller (ROS overhead
   included; skip with ``--no-node``).
For 3 and 4 the robot turns in place at the start (v = 0, w = 0.5 rad/s) so that no collision
ends the run early; the scan cost hardly depends on the pose (see 1), the obstacles keep moving.

"""

import argparse
import os
import statistics
import time

import numpy as np

from dlgp_cbf_ros.resources import world_path
from dlgp_cbf_ros.sim.simulator import Simulator
from dlgp_cbf_ros.sim.world import load_world


# Command of the speed-up runs: turn in place (collision-free at the paper world's start).
TURN_IN_PLACE = (0.0, 0.5)
SPEEDUP_STEPS = 300


def time_scans(sim, count, caster):
    """Return per-scan wall times [ms] at ``count`` poses spread along the start -> goal path."""
    start = np.array(sim.world.robot.start[:2])
    durations = []
    for fraction in np.linspace(0.0, 1.0, count):
        position = start + fraction * (sim.world.goal - start)
        sim.pose = (float(position[0]), float(position[1]), sim.world.robot.start[2])
        sim.scene.update(sim.time, sim.pose)
        began = time.perf_counter()
        if caster == 'analytic':
            sim.scan()
        else:
            sim.cast('pybullet')
        durations.append(1e3 * (time.perf_counter() - began))
    return durations


def core_speedup(world, steps):
    """Run the core for ``steps`` steps; return (sim seconds, wall seconds, episode state)."""
    sim = Simulator(world)
    try:
        began = time.perf_counter()
        while sim.episode.running and sim.steps < steps:
            sim.scan()
            sim.step(*TURN_IN_PLACE)
        return sim.time, time.perf_counter() - began, sim.episode.state
    finally:
        sim.close()


def node_speedup(world_name, steps):
    """Lockstep sim node + a controller answering each odometry: (sim s, wall s, timeouts)."""
    from dlgp_cbf_ros.domain import localhost_environment, reserve_domain_id
    os.environ.update(localhost_environment(reserve_domain_id()))
    import rclpy
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import LaserScan

    from dlgp_cbf_ros.nodes.managed import spin_until
    from dlgp_cbf_ros.nodes.qos import RELIABLE_QOS, SENSOR_SUB_QOS
    from dlgp_cbf_ros.nodes.twists import make_twist
    from dlgp_cbf_ros.nodes.sim_node import SimNode

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        with SingleThreadedExecutor(context=context) as executor:
            node = SimNode(context=context,
                           parameter_overrides=[Parameter('world', value=world_name)])
            controller = rclpy.create_node('bench_controller', context=context)
            publisher = controller.create_publisher(Twist, 'cmd_vel', RELIABLE_QOS)
            controller.create_subscription(
                Odometry, 'odom',
                lambda _: publisher.publish(make_twist(*TURN_IN_PLACE, stamped=False)),
                SENSOR_SUB_QOS)
            controller.create_subscription(LaserScan, 'scan', lambda _: None, SENSOR_SUB_QOS)
            executor.add_node(node)
            executor.add_node(controller)
            spin_until(executor, lambda: node.sim.steps >= 1, timeout=30.0)
            began, first_time = time.perf_counter(), node.sim.time
            spin_until(executor, lambda: node.sim.steps >= steps or node.finished, timeout=600.0)
            result = (node.sim.time - first_time, time.perf_counter() - began,
                      node.counters['lockstep_timeouts'])
            for member in (node, controller):
                executor.remove_node(member)
                member.destroy_node()
            return result
    finally:
        context.try_shutdown()


def main(argv=None):
    """Print the measured figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scans', type=int, default=200, help='analytic scans to time')
    parser.add_argument('--reference-scans', type=int, default=10, help='pybullet scans to time')
    parser.add_argument('--no-node', action='store_true', help='skip the ROS node measurement')
    args = parser.parse_args(argv)
    world = load_world(world_path('paper'))
    sim = Simulator(world)
    rays = sim.lidar.elevations.size * sim.lidar.columns
    try:
        time_scans(sim, 5, 'analytic')  # warm-up
        analytic = time_scans(sim, args.scans, 'analytic')
        reference = time_scans(sim, args.reference_scans, 'pybullet')
    finally:
        sim.close()
    print(f'paper world, {world.sensor.type}, {rays} rays per scan')
    print(f'analytic scan (cast + noise + flatten): median {statistics.median(analytic):.2f} ms, '
          f'p95 {np.percentile(analytic, 95):.2f} ms over {len(analytic)} scans')
    print(f'pybullet rayTestBatch (reference):      median {statistics.median(reference):.1f} ms '
          f'over {len(reference)} scans')
    sim_seconds, wall_seconds, outcome = core_speedup(world, SPEEDUP_STEPS)
    print(f'core, step + scan, turning in place: {sim_seconds:.1f} s simulated in '
          f'{wall_seconds:.2f} s wall = {sim_seconds / wall_seconds:.1f}x real time ({outcome})')
    if not args.no_node:
        sim_seconds, wall_seconds, timeouts = node_speedup('paper', SPEEDUP_STEPS)
        print(f'sim_node lockstep + trivial controller: {sim_seconds:.1f} s simulated in '
              f'{wall_seconds:.2f} s wall = {sim_seconds / wall_seconds:.1f}x real time '
              f'({timeouts} lockstep timeouts)')


if __name__ == '__main__':
    main()

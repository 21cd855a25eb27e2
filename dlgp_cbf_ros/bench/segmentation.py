r"""Benchmark of background segmentation: movers beside walls and posts (script, not a test).

Run: ``PYTHONPATH=. .venv/bin/python -m dlgp_cbf_ros.bench.segmentation [--seed 0]``

The robot drives at 0.5 m/s for 30 s down a 4.8 m wide corridor of the simulator (VLP-16, its
own 0.9 m minimum range) while four people (r 0.25 m, 0.3-0.6 m/s, with and against the robot)
walk along its walls, 0.15-0.35 m from them (surface to surface: within DBSCAN's 0.5 m), two of
them past a post 0.3 m from their lane; two more posts stand alone by the route. The
same scans and poses go through five pipelines (memory on in all):

- ``off``: one clustering of every cell (``background_age`` 0, as published);
- ``age 1 s``: background segmentation (``background_age`` 1 s, the default,
  :mod:`~dlgp_cbf_ros.perception.segmentation`);
- ``age 1 s + newcomers``: the same with ``newcomer_cells`` (off by default): cells occupied
  where the previous scan saw free space do not take background from what they touch;
- ``off + split clusters`` and ``age 1 s + split clusters``: ``split_shared_clusters`` (on by
  default, off in the three above) without and with segmentation: a cluster holding two
  confirmed tracks' predictions, one moving (a person passing a post), is split between
  them.

What the barrier reads is the velocity of each occupied cell of this scan (``cell_velocities``),
so that is what is scored. Each cell is given to the obstacle whose surface is nearest (within
0.15 m; cells farther from every surface are not scored). Reported per configuration:

- **mover cells at the mover's velocity**: share of the movers' cells whose velocity is within
  0.2 m/s of the truth, counted from 1 s after the mover is first in view (the tracker's
  confirmation and velocity test take that long with or without segmentation);
- **static cells reported moving**: share of the cells of walls and posts with a non-zero
  velocity, and the largest such speed;
- the per-scan cost of the perception pipeline (median).
"""

import argparse
import time

import numpy as np

from dlgp_cbf_ros.bench.memory import scan_inputs
from dlgp_cbf_ros.bench.perception import heading_command
from dlgp_cbf_ros.perception.memory import MemoryParams
from dlgp_cbf_ros.perception.pipeline import PerceptionParams, PerceptionPipeline
from dlgp_cbf_ros.sim.simulator import Simulator
from dlgp_cbf_ros.sim.world import world_from_dict


WALL_Y = 2.5            # [m] corridor walls' centre lines at +-WALL_Y (0.2 m thick)
WALL_FACE = WALL_Y - 0.1
PERSON_RADIUS = 0.25


def _wall(y):
    return {'shape': 'box', 'size': [30.0, 0.2, 1.0], 'position': [10.0, y]}


def _lane(side, gap):
    """Centre line [m] of a person walking ``gap`` [m] from the wall on ``side`` (+1 or -1)."""
    return side * (WALL_FACE - gap - PERSON_RADIUS)


def _person(x, side, gap, vx):
    return {'shape': 'cylinder', 'radius': PERSON_RADIUS, 'position': [x, _lane(side, gap)],
            'velocity': [vx, 0.0]}


def _post(x, y, radius):
    return {'shape': 'cylinder', 'radius': radius, 'position': [x, y]}


# No two people meet within the drive, nobody touches a post; each post by a lane leaves 0.3 m
# to its person's surface (within DBSCAN's 0.5 m), the posts by the route stand alone.
CORRIDOR = {
    'name': 'segmentation_corridor',
    'robot': {'model': 'burger', 'preset': 'paper', 'start': [0, 0, 0]},
    'goal': [18.0, 0.0], 'sensor': {'type': 'vlp16'}, 'time_limit': 60.0,
    'obstacles': [
        _wall(WALL_Y), _wall(-WALL_Y),
        _person(1.0, +1, 0.25, 0.5),     # along the robot, 0.25 m from the wall
        _person(9.0, +1, 0.35, 0.3),     # along, 0.35 m from the wall
        _person(14.0, -1, 0.15, -0.4),   # oncoming, 0.15 m from the wall
        _person(22.0, -1, 0.35, -0.6),   # oncoming, 0.35 m from the wall
        _post(7.0, _lane(+1, 0.25) - PERSON_RADIUS - 0.3 - 0.2, 0.2),
        _post(8.0, _lane(-1, 0.15) + PERSON_RADIUS + 0.3 + 0.2, 0.2),
        _post(5.5, 0.6, 0.15), _post(11.0, -0.6, 0.2)]}
SPEED = 0.5             # [m/s]
DURATION = 30.0         # [s]
ASSIGN_DISTANCE = 0.15  # [m] a cell farther than this from every surface is not scored
VELOCITY_TOLERANCE = 0.2    # [m/s]
SETTLE = 1.0            # [s] after a mover is first in view

CONFIGURATIONS = (
    ('off', PerceptionParams(memory=MemoryParams(background_age=0.0),
                             split_shared_clusters=False)),
    ('age 1 s', PerceptionParams(memory=MemoryParams(background_age=1.0),
                                 split_shared_clusters=False)),
    ('age 1 s + newcomers',
     PerceptionParams(memory=MemoryParams(background_age=1.0, newcomer_cells=True),
                      split_shared_clusters=False)),
    ('off + split clusters', PerceptionParams(memory=MemoryParams(background_age=0.0),
                                              split_shared_clusters=True)),
    ('age 1 s + split clusters', PerceptionParams(memory=MemoryParams(background_age=1.0),
                                                  split_shared_clusters=True)),
)


def score(result, world, stamp, first_seen):
    """Per-cell scores of one scan: (mover cell correct (bool array), static speeds (array))."""
    cells = result.cell_points
    if len(cells) == 0:
        return np.zeros(0, dtype=bool), np.zeros(0)
    distances = world.snapshot(stamp).surface_distances_many(cells)
    nearest = np.argmin(distances, axis=1)
    scored = distances[np.arange(len(cells)), nearest] <= ASSIGN_DISTANCE
    truth = world.obstacle_velocities(stamp)[nearest]
    dynamic = np.array([world.obstacles[i].is_dynamic for i in nearest], dtype=bool)
    for index in np.unique(nearest[scored & dynamic]):
        first_seen.setdefault(int(index), stamp)
    settled = np.array([stamp - first_seen.get(int(i), stamp) >= SETTLE for i in nearest])
    error = np.hypot(*(result.cell_velocities - truth).T)
    movers = scored & dynamic & settled
    statics = scored & ~dynamic
    return error[movers] <= VELOCITY_TOLERANCE, np.hypot(*result.cell_velocities[statics].T)


def run(seed):
    """Drive the corridor once; every scan through each configuration. Returns the records."""
    world = world_from_dict(CORRIDOR)
    simulator = Simulator(world, seed=seed)
    pipelines = [(name, PerceptionPipeline(params)) for name, params in CONFIGURATIONS]
    records = {name: {'mover': [], 'static': [], 'cost': [], 'first_seen': {}}
               for name, _ in CONFIGURATIONS}
    try:
        while simulator.time < DURATION and simulator.episode.running:
            ranges, angles, pose, scan = scan_inputs(simulator, 0.0)
            order = pipelines if simulator.steps % 2 == 0 else pipelines[::-1]
            for name, pipeline in order:
                record = records[name]
                start = time.perf_counter()
                result = pipeline.process(ranges, angles, pose, scan.stamp,
                                          scan.range_min, scan.range_max)
                record['cost'].append(time.perf_counter() - start)
                correct, static_speeds = score(result.memory, world, scan.stamp,
                                               record['first_seen'])
                record['mover'].append(correct)
                record['static'].append(static_speeds)
            simulator.step(*heading_command(simulator.pose, world.goal, SPEED))
        outcome = simulator.episode.state
    finally:
        simulator.close()
    return records, outcome


def main(argv=None):
    """Parse arguments, run the drive, print one line per configuration."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seed', type=int, default=0)
    args = parser.parse_args(argv)
    records, outcome = run(args.seed)
    scans = len(next(iter(records.values()))['cost'])
    print(f'{CORRIDOR["name"]}: {scans} scans at {SPEED} m/s (episode {outcome}), seed '
          f'{args.seed}; memory cells, velocity as published on obstacle_cells')
    print("| configuration | mover cells at the mover's velocity | static cells reported "
          'moving | largest static speed (m/s) | perception per scan, median (ms) |')
    print('|---|---|---|---|---|')
    for name, record in records.items():
        mover = np.concatenate(record['mover'])
        static = np.concatenate(record['static'])
        moving = static > 0.0
        largest = float(static.max()) if len(static) else 0.0
        print(f'| {name} | {mover.mean():.3f} of {len(mover)} | {moving.mean():.4f} of '
              f'{len(static)} | {largest:.2f} | {1e3 * np.median(record["cost"]):.2f} |')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

"""Seeded generator of random navigation worlds for campaigns (pure, no rclpy).

Each world is a straight start-to-goal task of 10-16 m with 2-5 static cylinders scattered
around the straight path and 1-3 moving cylinders that shuttle across it. Moving obstacles go
back and forth between two waypoints 6 m apart, centred on a point of the path and tilted up to
45 deg from its normal, at speeds up to the robot's nominal speed, starting at a randomly chosen
end. Feasibility is guaranteed by construction: no
obstacle, static or along the whole sweep of a moving one, comes within ``CLEAR_MARGIN`` of the
robot's footprint at the start or the goal, static obstacles do not overlap each other and no
moving obstacle sweeps through a static one.
World ``i`` of seed ``s`` depends only on ``(s, i)``.
"""

import math
from pathlib import Path

import numpy as np
import yaml

from dlgp_cbf_ros.sim.robot import MODELS, PRESETS
from dlgp_cbf_ros.sim.world import world_from_dict

MODEL = 'burger'
PRESET = 'paper'
# Free space required around the footprint at the start and the goal [m].
CLEAR_MARGIN = 0.5
SWEEP_HALF_LENGTH = 3.0
MAX_PLACEMENT_TRIES = 200


def _segment_distance(point, a, b):
    """Distance from ``point`` to the segment ``a``-``b`` (all shape (2,)) [m]."""
    ab = b - a
    s = np.clip(np.dot(point - a, ab) / np.dot(ab, ab), 0.0, 1.0)
    return float(np.linalg.norm(point - (a + s * ab)))


def random_world_dict(index, seed=0):
    """Return world ``index`` of ``seed`` as a world mapping (see docs for the schema).

    Parameters
    ----------
    index : int
        Index of the world within the campaign (>= 0).
    seed : int
        Campaign seed.

    Returns
    -------
    dict
        A mapping accepted by :func:`dlgp_cbf_ros.sim.world.world_from_dict`.
    """
    rng = np.random.default_rng([int(seed), int(index)])
    footprint = MODELS[MODEL].footprint_radius
    nominal = PRESETS[PRESET]['nominal_speed']
    length = rng.uniform(10.0, 16.0)
    start = np.array([-length / 2, rng.uniform(-2.0, 2.0)])
    goal = np.array([length / 2, rng.uniform(-2.0, 2.0)])
    path = goal - start
    direction = path / np.linalg.norm(path)
    normal = np.array([-direction[1], direction[0]])
    keep_clear = [start, goal]

    def clear_of_ends(distance_to):
        return all(distance_to(end) >= footprint + CLEAR_MARGIN for end in keep_clear)

    obstacles, statics = [], []
    for _ in range(int(rng.integers(2, 6))):
        for _ in range(MAX_PLACEMENT_TRIES):
            radius = rng.uniform(0.2, 0.5)
            centre = start + rng.uniform(0.15, 0.85) * path + rng.normal(0.0, 1.0) * normal
            if (clear_of_ends(lambda p: np.linalg.norm(p - centre) - radius)
                    and all(np.linalg.norm(centre - c) > radius + r + 0.3 for c, r in statics)):
                statics.append((centre, radius))
                obstacles.append({'shape': 'cylinder', 'radius': round(float(radius), 3),
                                  'position': [round(float(v), 3) for v in centre]})
                break
    for _ in range(int(rng.integers(1, 4))):
        for _ in range(MAX_PLACEMENT_TRIES):
            radius = rng.uniform(0.2, 0.4)
            speed = rng.uniform(0.1, nominal)
            crossing = start + rng.uniform(0.25, 0.75) * path
            tilt = rng.uniform(-math.pi / 4, math.pi / 4)
            axis = math.cos(tilt) * normal + math.sin(tilt) * direction
            ends = [crossing - SWEEP_HALF_LENGTH * axis, crossing + SWEEP_HALF_LENGTH * axis]
            if rng.random() < 0.5:
                ends.reverse()
            if (clear_of_ends(lambda p: _segment_distance(p, *ends) - radius)
                    and all(_segment_distance(c, *ends) > radius + r + 0.1 for c, r in statics)):
                obstacles.append({
                    'shape': 'cylinder', 'radius': round(float(radius), 3),
                    'waypoints': [[round(float(v), 3) for v in end] for end in ends],
                    'speed': round(float(speed), 3), 'loop': True})
                break
    heading = math.atan2(path[1], path[0])
    return {
        'name': f'random_{seed}_{index:03d}',
        'robot': {'model': MODEL, 'preset': PRESET,
                  'start': [round(float(start[0]), 3), round(float(start[1]), 3),
                            round(heading, 4)]},
        'goal': [round(float(goal[0]), 3), round(float(goal[1]), 3)],
        # Same sensor as worlds/paper.yaml (range_min 0.1 m, see the README).
        'sensor': {'type': 'vlp16', 'range_min': 0.1},
        'time_limit': round(float(3.0 * length / nominal + 20.0), 1),
        'obstacles': obstacles,
    }


def write_random_worlds(count, seed, out_dir):
    """Generate, validate and write ``count`` worlds as YAML files; return their paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for index in range(count):
        data = random_world_dict(index, seed)
        world_from_dict(data, source=f'generated world {data["name"]}')
        path = out_dir / f'{data["name"]}.yaml'
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        paths.append(path)
    return paths

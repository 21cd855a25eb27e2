"""Rebuild DLGP-CBF+'s fit from a bag: every cluster's h and dh/dt at the leading point.

The analysis behind docs/barrier.md, Rows for movers. Re-run an episode with a bag, e.g.

    python -m dlgp_cbf_ros.launch_all --world W.yaml --method dlgp_cbf_plus --bag \
        --out RUN --quiet --no-figures

then

    python results/campaign/rows_for_movers/fit_clusters.py RUN W.yaml OBSTACLE T0 T1 \
        [--params results/campaign/rows_for_movers/rows_for_movers_on.yaml]

prints, for every recorded step in [T0, T1] s: the true clearance of the leading point's disc
from OBSTACLE (a name of the world file), the distance of the 60th nearest cell (the training
set's reach), and every cluster's h / dh/dt at the leading point, smallest h first, ``*`` on the
rows the node publishes and ``O`` on clusters holding a cell within 0.1 m of OBSTACLE's true
outline. The barrier is the packaged DLGP-CBF+ configuration with the ``--params`` overrides.
"""

import argparse
import math
from types import SimpleNamespace

import numpy as np
import yaml
from rosbags.rosbag2 import Reader

from dlgp_cbf_ros.bag import TYPESTORE
from dlgp_cbf_ros.barrier.configured import load_barrier_config, make_barrier, training_set
from dlgp_cbf_ros.nodes.clouds import read_cloud
from dlgp_cbf_ros.sim.world import load_world


def steps(bag):
    """{time [s]: (cells, sim state)} of the recorded steps that have both.

    Keyed by the bag's receive time, which in lockstep is the simulated time of the step
    (``/sim/state`` is a DiagnosticStatus, without a header).
    """
    cells, states = {}, {}
    with Reader(bag) as reader:
        wanted = [c for c in reader.connections if c.topic in ('/obstacle_cells', '/sim/state')]
        for connection, received_ns, data in reader.messages(connections=wanted):
            msg = TYPESTORE.deserialize_cdr(data, connection.msgtype)
            time = round(received_ns * 1e-9, 2)
            if connection.topic == '/obstacle_cells':
                cells[time] = read_cloud(msg)
            else:
                states[time] = {kv.key: kv.value for kv in msg.values}
    return {t: (cells[t], states[t]) for t in sorted(set(cells) & set(states))}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('run')
    parser.add_argument('world')
    parser.add_argument('obstacle')
    parser.add_argument('t0', type=float)
    parser.add_argument('t1', type=float)
    parser.add_argument('--params')
    args = parser.parse_args()
    params = SimpleNamespace(**vars(load_barrier_config('dlgp_cbf_plus')))
    if args.params:
        for section in yaml.safe_load(open(args.params)).values():
            for key, value in section['ros__parameters'].items():
                setattr(params, key, value)
    barrier = make_barrier(params)
    world = load_world(args.world)
    obstacle = next(o for o in world.obstacles if o.name == args.obstacle)
    for t, (cells, state) in steps(f'{args.run}/bag').items():
        if not args.t0 <= t <= args.t1:
            continue
        robot = np.array([float(state['x']), float(state['y'])])
        yaw = float(state['yaw'])
        points = np.column_stack([cells['x'], cells['y']]).astype(float)
        velocities = np.column_stack([cells['vx'], cells['vy']]).astype(float)
        barrier.fit(*training_set(params, points, velocities, robot))
        leading = robot + params.leading_point_distance * np.array([math.cos(yaw), math.sin(yaw)])
        h, _, dh_dt = barrier._cluster_values(leading[None, :])
        published = barrier.evaluate_rows(leading).h
        centre = obstacle.position_at(t)[:2]
        starts = barrier._cluster_starts
        entries = []
        for k in np.argsort(h[:, 0], kind='stable'):
            members = barrier.points[starts[k]:starts[k + 1]]
            on_obstacle = np.any(np.hypot(*(members - centre).T) < obstacle.bounding_radius + 0.1)
            entries.append('%s%.2f/%.2f%s' % ('*' if np.any(published == h[k, 0]) else ' ',
                                              h[k, 0], dh_dt[k, 0], 'O' if on_obstacle else ''))
        clearance = (math.hypot(*(centre - leading)) - obstacle.bounding_radius
                     - barrier.zero_distance)
        reach = np.sort(np.hypot(*(points - robot).T))[min(params.max_points, len(points)) - 1]
        print(f'{t:6.2f} true h {clearance:5.2f} reach {reach:4.2f} | ' + ' '.join(entries))


if __name__ == '__main__':
    main()

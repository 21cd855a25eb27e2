"""Benchmark: the DLGP-CBF+ barrier node's cost per step with each set of rows (script).

``python -m dlgp_cbf_ros.bench.row_sets [--steps 2000] [--seed 0]``

One step is what the barrier node computes per odometry message in lockstep: the fit on the
cells (60 cells on the visible arcs of four posts around the robot, four clusters) and the rows
of ``plus_max_rows: 4``: at the leading point; with the body rows at the robot centre too
(:mod:`~dlgp_cbf_ros.barrier.body_rows`); with the stop rows at the braking stop point as well
(:mod:`~dlgp_cbf_ros.barrier.stop_rows`, 0.5 m/s, 1 m/s^2). Poses are random near the origin;
the three variants run in rotating order, step by step, so that they meet the same machine load;
the medians and 90th percentiles are printed, with the ratios to the leading point rows alone.
"""

import argparse
import math
import time

import numpy as np

from dlgp_cbf_ros.barrier.body_rows import body_rows, stacked_rows
from dlgp_cbf_ros.barrier.dlgp_cbf_plus import DLGPCBFPlus
from dlgp_cbf_ros.barrier.stop_rows import stop_rows

LEADING = 0.1               # [m] leading point distance
POSTS = ((1.0, 0.3), (0.2, 1.1), (-0.9, -0.4), (0.5, -1.2))     # [m]
POST_RADIUS = 0.25          # [m]
CELLS_PER_POST = 15
SPEED, DECELERATION = 0.5, 1.0      # [m/s], [m/s^2]


def visible_arcs():
    """Cells (60, 2) [m] on the sides of the posts that face the origin."""
    arcs = []
    for centre in POSTS:
        facing = math.atan2(-centre[1], -centre[0])
        angles = facing + np.linspace(-1.2, 1.2, CELLS_PER_POST)
        arcs.append(np.asarray(centre) + POST_RADIUS * np.column_stack([np.cos(angles),
                                                                        np.sin(angles)]))
    return np.vstack(arcs)


def one_step(barrier, cells, robot, yaw, row_sets):
    """Fit and evaluate the rows of ``row_sets`` (1 leading, 2 + body, 3 + stop); row count."""
    barrier.fit(cells, np.zeros_like(cells))
    leading = robot + LEADING * np.array([math.cos(yaw), math.sin(yaw)])
    rows = barrier.evaluate_rows(leading)
    if row_sets >= 2:
        rows = stacked_rows(rows, body_rows(barrier, robot, yaw, 0.1))
    if row_sets >= 3:
        rows = stacked_rows(rows, stop_rows(barrier, leading, yaw, SPEED, DECELERATION))
    return len(rows.h)


def measure(steps, seed):
    """Per-step wall times [s] of the three variants: {name: (times (steps,), rows)}."""
    rng = np.random.default_rng(seed)
    cells = visible_arcs()
    barrier = DLGPCBFPlus(max_rows=4)
    names = ('leading point rows', '+ body rows', '+ stop rows')
    times = {name: np.empty(steps) for name in names}
    counts = {}
    for step in range(steps):
        robot, yaw = rng.normal(scale=0.05, size=2), rng.uniform(-math.pi, math.pi)
        for offset in range(3):
            index = (step + offset) % 3
            start = time.perf_counter()
            counts[names[index]] = one_step(barrier, cells, robot, yaw, index + 1)
            times[names[index]][step] = time.perf_counter() - start
    return {name: (times[name], counts[name]) for name in names}


def main(argv=None):
    """Parse arguments, measure, print one line per variant."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=2000)
    parser.add_argument('--seed', type=int, default=0)
    args = parser.parse_args(argv)
    if args.steps < 1:
        parser.error(f'--steps must be >= 1, got {args.steps}')
    results = measure(args.steps, args.seed)
    reference = np.median(results['leading point rows'][0])
    print(f'{len(visible_arcs())} cells, {len(POSTS)} clusters, plus_max_rows 4, '
          f'{args.steps} steps per variant, rotating order')
    for name, (times, rows) in results.items():
        print(f'{name:20s} {rows:2d} rows: median {np.median(times) * 1e3:.3f} ms, '
              f'p90 {np.percentile(times, 90) * 1e3:.3f} ms, '
              f'{np.median(times) / reference:.2f} x the leading point rows')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

"""Benchmark: one replan of the grid planner on a 12 m grid at 0.1 m (120 x 120 cells).

``python -m dlgp_cbf_ros.bench.planner [--maps 1000] [--seed 0]``

Each random map holds what a LiDAR and the memory leave in the grid: 4-12 cylinder outlines
(r 0.2-0.6 m, full rings as the memory keeps them), 1-4 thin walls (1-5 m, any direction) and
random remembered values (50-99) on a third of the occupied cells; the robot is at the centre
(cells within 0.5 m of it are cleared), the goal 2-20 m away in a random direction (inside or
outside the grid). One planner replans on every map in turn, so the hysteresis corridor of the
previous path is rasterised as it is in the node.

Measured on each map, interleaved so that machine load affects all alike:

- ``GridPlanner.plan`` (the whole replan: inflation, costs, hysteresis, search, path);
- the library calls alone on the same map: ``scipy.ndimage.distance_transform_edt`` and
  ``scipy.sparse.csgraph.dijkstra`` on the same weighted graph (without the hysteresis
  discount): the floor any csgraph-based planner pays;
- a naive replan that rebuilds the sparse graph of the free cells from scratch (COO -> CSR) and
  runs the same Dijkstra: what the cached CSR pattern saves.
"""

import argparse
import math
import time

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_array, csr_array
from scipy.sparse.csgraph import dijkstra

from dlgp_cbf_ros.control.planner import GridPlanner, grid_structure, PLANNED, PlannerSettings
from dlgp_cbf_ros.perception.grid import robot_centred_geometry

RESOLUTION, SIZE = 0.1, 12.0


def random_map(rng, geometry):
    """Occupancy values (height, width) int8 of one random scene around the origin."""
    values = np.zeros((geometry.height, geometry.width), dtype=np.int8)
    centres = geometry.centres(np.arange(values.size))
    for _ in range(rng.integers(4, 13)):
        centre, radius = rng.uniform(-6.0, 6.0, 2), rng.uniform(0.2, 0.6)
        ring = np.abs(np.hypot(*(centres - centre).T) - radius) < 0.6 * RESOLUTION
        values.ravel()[ring] = 100
    for _ in range(rng.integers(1, 5)):
        start = rng.uniform(-6.0, 6.0, 2)
        heading, length = rng.uniform(0.0, 2.0 * math.pi), rng.uniform(1.0, 5.0)
        direction = np.array([math.cos(heading), math.sin(heading)])
        points = start + np.linspace(0.0, length, 200)[:, None] * direction
        rows, cols, inside = geometry.cell_of(points)
        values[rows[inside], cols[inside]] = 100
    occupied = np.flatnonzero(values.ravel())
    remembered = occupied[rng.random(len(occupied)) < 1.0 / 3.0]
    values.ravel()[remembered] = rng.integers(50, 100, len(remembered))
    values.ravel()[np.hypot(*centres.T) < 0.5] = 0
    return values


def naive_replan(values, geometry, settings, start_cell):
    """Inflate, then build the free-cell graph from scratch and search it (the comparison)."""
    occupied = values >= settings.occupied_threshold
    clearance = (ndimage.distance_transform_edt(~occupied).ravel() * geometry.resolution
                 - 0.5 * geometry.resolution)
    free = clearance >= settings.inflation_radius
    indptr, targets, lengths = grid_structure(geometry.height, geometry.width,
                                              geometry.resolution)
    sources = np.repeat(np.arange(values.size), np.diff(indptr))
    keep = free[sources] & free[targets]
    graph = coo_array((lengths[keep], (sources[keep], targets[keep])),
                      shape=(values.size, values.size)).tocsr()
    return dijkstra(graph, indices=start_cell)


def main(args=None):
    """Run the benchmark and print a Markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--maps', type=int, default=1000)
    parser.add_argument('--seed', type=int, default=0)
    options = parser.parse_args(args)
    rng = np.random.default_rng(options.seed)
    geometry = robot_centred_geometry(np.zeros(2), RESOLUTION, SIZE)
    settings = PlannerSettings()
    planner = GridPlanner(settings)
    start_cell = (geometry.height // 2) * geometry.width + geometry.width // 2
    start = geometry.centres([start_cell])[0]
    indptr, indices, lengths = grid_structure(geometry.height, geometry.width, RESOLUTION)
    times = {name: [] for name in ('plan', 'edt', 'dijkstra', 'naive')}
    found = 0
    for _ in range(options.maps):
        values = random_map(rng, geometry)
        distance, heading = rng.uniform(2.0, 20.0), rng.uniform(0.0, 2.0 * math.pi)
        goal = start + distance * np.array([math.cos(heading), math.sin(heading)])
        timer = time.perf_counter()
        plan = planner.plan(values, geometry, start, goal)
        times['plan'].append(time.perf_counter() - timer)
        found += plan.status == PLANNED
        occupied = values >= settings.occupied_threshold
        timer = time.perf_counter()
        ndimage.distance_transform_edt(~occupied)
        times['edt'].append(time.perf_counter() - timer)
        cost, _ = planner.cell_costs(values, geometry, start_cell)
        graph = csr_array((lengths * cost[indices], indices, indptr),
                          shape=(values.size, values.size))
        timer = time.perf_counter()
        dijkstra(graph, indices=start_cell, return_predecessors=True)
        times['dijkstra'].append(time.perf_counter() - timer)
        timer = time.perf_counter()
        naive_replan(values, geometry, settings, start_cell)
        times['naive'].append(time.perf_counter() - timer)
    labels = {'plan': 'GridPlanner.plan (whole replan)',
              'edt': 'distance_transform_edt alone',
              'dijkstra': 'csgraph.dijkstra alone (same graph)',
              'naive': 'naive replan (graph rebuilt each time)'}
    print(f'{options.maps} random maps, {geometry.width} x {geometry.height} cells at '
          f'{RESOLUTION} m; a path found on {found} ({found / options.maps:.0%})')
    print()
    print('| measured | median [ms] | p95 [ms] | max [ms] |')
    print('|---|---|---|---|')
    for name, label in labels.items():
        values = np.array(times[name]) * 1e3
        print(f'| {label} | {np.median(values):.2f} | {np.percentile(values, 95):.2f} | '
              f'{values.max():.2f} |')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

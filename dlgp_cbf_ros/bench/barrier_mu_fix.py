"""Compare fixes for mu <= 0 of the DLGP-CBF on simulated LiDAR scenes.

``python -m dlgp_cbf_ros.bench.barrier_mu_fix [--scenes 20]``

Scenes: a robot at the origin, 3 to 5 circular obstacles (radius 0.2 to 0.5 m, 1.5 to 7 m away)
and one wall segment, seen by a 360-beam planar LiDAR (1 deg, range 10 m, Gaussian range noise
sigma 8 mm), so every obstacle is a partial arc; the returns are snapped to the centres of
0.05 m grid cells as perception does. Each candidate barrier is evaluated on a 0.2 m grid over
[-10, 10]^2 m and scored by:

* finite: share of grid points 4 to 10 m from the robot where h is finite (mu > 0);
* away: share of points farther than 0.5 m from every cell where grad h has a positive component
  along the direction away from the nearest cell;
* shift mean / max: distance [m] between the boundary of the candidate's unsafe set {h <= 0} and
  that of the reference {mu >= exp(-d_shift / c_s)} of the literal barrier (nugget 1e-4) on all
  cells (defined even where that barrier's h is not).
"""

import argparse

import numpy as np
from scipy import ndimage

from dlgp_cbf_ros.barrier import DLGPCBF
from dlgp_cbf_ros.barrier.sampling import downsample, voxel_downsample

GRID_STEP, HALF_WIDTH, CELL = 0.2, 10.0, 0.05
D_SHIFT, C_S = 0.1, 1.0


def lidar_scene(seed):
    """Occupied cell centres (N, 2) [m] of one simulated scan around the origin."""
    rng = np.random.default_rng(seed)
    angles = np.radians(np.arange(360.0))
    directions = np.column_stack([np.cos(angles), np.sin(angles)])
    ranges = np.full(len(angles), np.inf)
    for _ in range(rng.integers(3, 6)):
        distance, bearing = rng.uniform(1.5, 7.0), rng.uniform(0, 2 * np.pi)
        centre = distance * np.array([np.cos(bearing), np.sin(bearing)])
        radius = rng.uniform(0.2, 0.5)
        along = directions @ centre
        disc = along ** 2 - (centre @ centre - radius ** 2)
        hit = (disc >= 0) & (along > 0)
        ranges[hit] = np.minimum(ranges[hit], along[hit] - np.sqrt(disc[hit]))
    # A wall: the line n . x = offset, seen where it faces the robot.
    normal_angle = rng.uniform(0, 2 * np.pi)
    normal = np.array([np.cos(normal_angle), np.sin(normal_angle)])
    offset, half_length = rng.uniform(2.0, 6.0), rng.uniform(1.0, 3.0)
    facing = directions @ normal
    with np.errstate(divide='ignore'):
        wall_range = np.where(facing > 1e-6, offset / facing, np.inf)
    tangent = np.array([-normal[1], normal[0]])
    finite_range = np.where(np.isfinite(wall_range), wall_range, 0.0)
    on_wall = np.isfinite(wall_range) & (
        np.abs((directions * finite_range[:, None]) @ tangent) <= half_length)
    ranges = np.where(on_wall, np.minimum(ranges, wall_range), ranges)
    seen = np.isfinite(ranges) & (ranges < 10.0)
    noisy = ranges[seen] + rng.normal(scale=0.008, size=seen.sum())
    returns = directions[seen] * noisy[:, None]
    return np.unique((np.floor(returns / CELL) + 0.5) * CELL, axis=0)


def raw_mu(cbf, queries):
    """Return mu = k~^T a straight from the fitted weights (may be <= 0)."""
    squared = np.sum((queries[:, None, :] - cbf.points[None]) ** 2, axis=-1)
    return np.exp(-squared / (2 * cbf.length_scale ** 2)) @ cbf.alpha


def floored(cbf, queries, floor=1e-6):
    """Return h with mu floored smoothly, floor * log(1 + exp(mu / floor)), and its gradient."""
    step = 1e-4

    def h_of(points):
        mu = raw_mu(cbf, points)
        soft = floor * np.logaddexp(0.0, mu / floor)
        return -C_S * np.log(soft) - D_SHIFT

    h = h_of(queries)
    grad = np.column_stack([(h_of(queries + step * e) - h_of(queries - step * e)) / (2 * step)
                            for e in np.eye(2)])
    return h, grad


def candidates(cells):
    """Return {name: (h (M,), grad (M, 2))} on the evaluation grid, for every candidate."""
    grid = evaluation_grid()

    def literal(points, nugget, weights='paper'):
        cbf = DLGPCBF(nugget=nugget, weights=weights)
        cbf.fit(points)
        value = cbf.evaluate_many(grid)
        return value.h, value.grad

    paper = DLGPCBF(nugget=1e-4, weights='paper')
    paper.fit(cells)
    voxel, _ = voxel_downsample(cells, None, 0.2)
    default, _ = downsample(cells, None, [0.0, 0.0])
    return {
        'literal, nugget 1e-4': literal(cells, 1e-4),
        'literal, nugget 1e-2': literal(cells, 1e-2),
        'smooth floor 1e-6 on mu': floored(paper, grid),
        'literal on 0.2 m voxels': literal(voxel, 1e-4),
        'positive weights (default)': literal(cells, 1e-4, 'positive'),
        'literal on voxel_nearest 30': literal(default, 1e-4),
        'positive weights on voxel_nearest 30 (node default)': literal(default, 1e-4, 'positive'),
    }


def evaluation_grid():
    axis = np.arange(-HALF_WIDTH, HALF_WIDTH + 1e-9, GRID_STEP)
    grid_x, grid_y = np.meshgrid(axis, axis)
    return np.column_stack([grid_x.ravel(), grid_y.ravel()])


def boundary_shift(mask, reference):
    """Mean and max distance [m] from each boundary of one mask to the other's boundary."""
    def boundary(m):
        return m & ~ndimage.binary_erosion(m)
    own, other = boundary(mask), boundary(reference)
    if not own.any() or not other.any():
        return np.nan, np.nan
    to_other = ndimage.distance_transform_edt(~other) * GRID_STEP
    to_own = ndimage.distance_transform_edt(~own) * GRID_STEP
    distances = np.concatenate([to_other[own], to_own[other]])
    return float(distances.mean()), float(distances.max())


def score(cells, h, grad, reference_unsafe):
    grid = evaluation_grid()
    side = int(round(np.sqrt(len(grid))))
    radius = np.linalg.norm(grid, axis=1)
    ring = (radius >= 4.0) & (radius <= 10.0)
    squared = np.sum((grid[:, None, :] - cells[None]) ** 2, axis=-1)
    nearest = cells[np.argmin(squared, axis=1)]
    clearance = np.sqrt(squared.min(axis=1))
    finite = np.isfinite(h)
    away_region = clearance > 0.5
    outward = np.einsum('mk,mk->m', np.nan_to_num(grad), grid - nearest) > 0
    unsafe = (np.nan_to_num(h, nan=np.inf) <= 0).reshape(side, side)
    shift_mean, shift_max = boundary_shift(unsafe, reference_unsafe.reshape(side, side))
    return (finite[ring].mean(), (outward & finite)[away_region].mean(), shift_mean, shift_max)


def run(scene_count):
    """Print the comparison table (means over scenes; worst scene for shares and max shift)."""
    results = {}
    for seed in range(scene_count):
        cells = lidar_scene(seed)
        reference = DLGPCBF(nugget=1e-4, weights='paper')
        reference.fit(cells)
        reference_unsafe = raw_mu(reference, evaluation_grid()) >= np.exp(-D_SHIFT / C_S)
        for name, (h, grad) in candidates(cells).items():
            results.setdefault(name, []).append(score(cells, h, grad, reference_unsafe))
    print(f'{scene_count} scenes, cells per scene: '
          f'{np.mean([len(lidar_scene(s)) for s in range(scene_count)]):.0f} on average')
    print('| candidate | finite 4-10 m (mean / worst) | grad away (mean / worst) '
          '| level-set shift mean [m] | level-set shift max [m] |')
    print('|---|---|---|---|---|')
    for name, rows in results.items():
        rows = np.array(rows)
        print(f'| {name} | {rows[:, 0].mean():.3f} / {rows[:, 0].min():.3f} '
              f'| {rows[:, 1].mean():.3f} / {rows[:, 1].min():.3f} '
              f'| {np.nanmean(rows[:, 2]):.3f} | {np.nanmax(rows[:, 3]):.2f} |')


def zero_level_clearance(cells, robot, obstacle_centre, obstacle_radius):
    """Distance [m] from the obstacle surface to h = 0 on the segment towards the robot.

    The cells go through the node's default pipeline (downsample, then DLGPCBF defaults).
    """
    points, velocities = downsample(cells, None, robot)
    cbf = DLGPCBF()
    cbf.fit(points, velocities)
    direction = (robot - obstacle_centre) / np.linalg.norm(robot - obstacle_centre)
    inside, outside = 0.0, float(np.linalg.norm(robot - obstacle_centre))
    for _ in range(60):
        middle = 0.5 * (inside + outside)
        if cbf.evaluate(obstacle_centre + middle * direction).h <= 0:
            inside = middle
        else:
            outside = middle
    return inside - obstacle_radius


def print_clearances():
    """Clearances where h = 0 at the defaults: one point, a 0.3 m obstacle (full / seen)."""
    robot = np.array([-2.0, 0.0])
    angles = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    ring = 0.3 * np.column_stack([np.cos(angles), np.sin(angles)])
    full = np.unique((np.floor(ring / CELL) + 0.5) * CELL, axis=0)
    seen = full[full[:, 0] < 0]
    print('| obstacle (node defaults) | cells | clearance where h = 0 [m] |')
    print('|---|---|---|')
    print(f'| single point | 1 | {zero_level_clearance(np.zeros((1, 2)), robot, 0, 0):.3f} |')
    for name, cells in (('0.3 m radius, all cells of its rim', full),
                        ('0.3 m radius, half facing the robot (LiDAR view)', seen)):
        print(f'| {name} | {len(cells)} | '
              f'{zero_level_clearance(cells, robot, np.zeros(2), 0.3):.3f} |')


def main(args=None):
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenes', type=int, default=20)
    run(parser.parse_args(args).scenes)
    print_clearances()


if __name__ == '__main__':
    main()

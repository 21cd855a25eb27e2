"""Barrier field figure in the style of the paper's Fig. 1: DLGP-CBF beside GP-CBF.

``python -m dlgp_cbf_ros.figures.barrier_field --out barrier_field.png``

Three circular obstacles and a wall are seen by a 1 deg LiDAR at the origin (partial arcs, 8 mm
noise, 0.05 m cells). Each panel shows h over the region, the zero level set and grad h arrows;
DLGP-CBF uses the node's default downsampling, GP-CBF its published sample selection with the
sensing distance widened to the whole region so that every obstacle appears.
"""

import argparse

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from dlgp_cbf_ros.barrier import DLGPCBF, GPCBF  # noqa: E402
from dlgp_cbf_ros.barrier.sampling import downsample, gp_cbf_samples  # noqa: E402

OBSTACLES = ((1.6, 0.6, 0.3), (-1.2, 1.4, 0.25), (0.2, -1.7, 0.4))
WALL = ((-2.5, -2.6), (2.5, -2.6))
HALF_WIDTH = 3.0


def scan_cells(seed=0):
    """Occupied 0.05 m cell centres of one noisy scan from the origin [m]."""
    rng = np.random.default_rng(seed)
    angles = np.radians(np.arange(0.0, 360.0, 1.0))
    directions = np.column_stack([np.cos(angles), np.sin(angles)])
    ranges = np.full(len(angles), np.inf)
    for x, y, radius in OBSTACLES:
        centre = np.array([x, y])
        along = directions @ centre
        disc = along ** 2 - (centre @ centre - radius ** 2)
        hit = (disc >= 0) & (along > 0)
        ranges[hit] = np.minimum(ranges[hit], along[hit] - np.sqrt(disc[hit]))
    (x0, y0), (x1, y1) = WALL
    below = directions[:, 1] < -1e-9
    wall_range = np.where(below, y0 / np.where(below, directions[:, 1], -1.0), np.inf)
    wall_x = directions[:, 0] * np.where(np.isfinite(wall_range), wall_range, 0.0)
    on_wall = below & (wall_x >= x0) & (wall_x <= x1)
    ranges = np.where(on_wall, np.minimum(ranges, wall_range), ranges)
    seen = np.isfinite(ranges)
    returns = directions[seen] * (ranges[seen] + rng.normal(scale=0.008, size=seen.sum()))[:, None]
    return np.unique((np.floor(returns / 0.05) + 0.5) * 0.05, axis=0)


def _panel(axes, barrier, training, cells, title):
    axis = np.linspace(-HALF_WIDTH, HALF_WIDTH, 241)
    grid_x, grid_y = np.meshgrid(axis, axis)
    value = barrier.evaluate_many(np.column_stack([grid_x.ravel(), grid_y.ravel()]))
    h = value.h.reshape(grid_x.shape)
    image = axes.pcolormesh(grid_x, grid_y, h, shading='auto', cmap='viridis')
    plt.colorbar(image, ax=axes, label='h')
    axes.contour(grid_x, grid_y, h, levels=[0.0], colors='red', linewidths=1.5)
    step = 12
    grad = value.grad.reshape(grid_x.shape + (2,))
    norm = np.linalg.norm(grad, axis=-1, keepdims=True)
    # Unit arrows, omitted where the gradient has vanished (GP-CBF away from its data).
    unit = np.where(norm > 1e-3, grad / np.where(norm > 0, norm, 1.0), np.nan)
    axes.quiver(grid_x[::step, ::step], grid_y[::step, ::step], unit[::step, ::step, 0],
                unit[::step, ::step, 1], color='white', scale=30, width=0.003)
    axes.plot(cells[:, 0], cells[:, 1], '.', color='0.6', markersize=2, label='occupied cells')
    axes.plot(training[:, 0], training[:, 1], 'k+', markersize=5, label='training points')
    axes.plot(0, 0, 'r^', markersize=7, label='LiDAR / robot')
    axes.set_title(title)
    axes.set_aspect('equal')
    axes.set_xlabel('x [m]')
    axes.set_ylabel('y [m]')
    axes.legend(loc='upper right', fontsize=7)


def draw_barrier_field(out_path):
    """Draw the two barrier fields side by side and write a PNG to ``out_path``."""
    cells = scan_cells()
    robot = np.zeros(2)
    dlgp_points, dlgp_velocities = downsample(cells, None, robot)
    dlgp = DLGPCBF()
    dlgp.fit(dlgp_points, dlgp_velocities)
    gp_points = gp_cbf_samples(cells, robot, sensing_distance=2 * HALF_WIDTH)
    gp = GPCBF()
    gp.fit(gp_points)
    figure, (left, right) = plt.subplots(1, 2, figsize=(13, 5.5))
    _panel(left, dlgp, dlgp_points, cells,
           f'DLGP-CBF (l = 0.9, c_s = 1, d_shift = 0.1), {len(dlgp_points)} points')
    _panel(right, gp, gp_points, cells,
           f'GP-CBF (l = 0.17, published), {len(gp_points)} samples')
    figure.suptitle('h (colour), h = 0 (red), direction of grad h (arrows; none where '
                    '|grad h| < 1e-3)')
    figure.tight_layout()
    figure.savefig(out_path, dpi=110)
    plt.close(figure)
    return out_path


def main(args=None):
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--out', default='barrier_field.png')
    draw_barrier_field(parser.parse_args(args).out)


if __name__ == '__main__':
    main()

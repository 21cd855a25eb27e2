"""Gallery of generated worlds: a row per family, the first worlds of one seed.

``python -m dlgp_cbf_ros.figures.world_gallery --per-family 4 --seed 0 --out families.png``

Each panel shows the static obstacles (black), every moving obstacle at t = 0 (coloured) with
its sweep (thin line) and its initial direction (arrow), the start (square) and goal (star)
joined by the straight line a go-to-goal robot would drive (dotted), the arena the feasibility
check searched (dashed rectangle) and the route it found (green, footprint + ``ROUTE_MARGIN``
clear of every static obstacle). The title gives the world's name, its route length and
whether ``range_min`` is the VLP-16 default (0.9 m) or 0.1 m.
"""

import argparse
from pathlib import Path
import sys

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402  (backend must be chosen first)
import numpy as np  # noqa: E402

from dlgp_cbf_ros.figures.runs import draw_obstacles  # noqa: E402
from dlgp_cbf_ros.sim.world import world_from_dict  # noqa: E402
from dlgp_cbf_ros.worldgen import ARENA_PAD, BUILDERS, generate  # noqa: E402


def _arena_corners(arena):
    frame = arena.frame
    along = (-ARENA_PAD, frame.length + ARENA_PAD)
    lateral = (-arena.half_width, arena.half_width)
    corners = [(along[0], lateral[0]), (along[1], lateral[0]), (along[1], lateral[1]),
               (along[0], lateral[1]), (along[0], lateral[0])]
    return frame.points(np.array(corners))


def draw_world(axes, generated):
    """Draw one :class:`dlgp_cbf_ros.worldgen.GeneratedWorld` into ``axes``."""
    world = world_from_dict(generated.data)
    for obstacle, colour in draw_obstacles(axes, world):
        sweep = obstacle.waypoints
        axes.plot(sweep[:, 0], sweep[:, 1], color=colour, linewidth=0.8, alpha=0.6)
        start, velocity = obstacle.position_at(0.0), obstacle.velocity_at(0.0)
        arrow = 0.8 * velocity / max(np.linalg.norm(velocity), 1e-9)
        axes.annotate('', xy=start + arrow, xytext=start,
                      arrowprops=dict(arrowstyle='->', color=colour, linewidth=1.2))
    corners = _arena_corners(generated.arena)
    axes.plot(corners[:, 0], corners[:, 1], color='grey', linestyle='--', linewidth=0.7)
    route = generated.route.points
    axes.plot(route[:, 0], route[:, 1], color='tab:green', linewidth=1.3)
    straight = np.array([world.robot.start[:2], world.goal])
    axes.plot(straight[:, 0], straight[:, 1], color='black', linestyle=':', linewidth=0.7)
    axes.plot(*world.robot.start[:2], 'ks', markersize=5)
    axes.plot(*world.goal, 'k*', markersize=10)
    sensor = generated.data['sensor']
    range_min = (f'range_min {sensor["range_min"]} m' if 'range_min' in sensor
                 else 'range_min 0.9 m (default)')
    axes.set_title(f'{world.name}: route {generated.route.length:.1f} m\n{range_min}',
                   fontsize=8)
    low, high = corners.min(axis=0) - 0.3, corners.max(axis=0) + 0.3
    axes.set_xlim(low[0], high[0])
    axes.set_ylim(low[1], high[1])
    axes.set_aspect('equal')
    axes.tick_params(labelsize=6)
    axes.grid(alpha=0.3)


def draw_gallery(path, families=tuple(BUILDERS), per_family=4, seed=0):
    """Draw the first ``per_family`` worlds of each family in ``families``; save to ``path``."""
    figure, grid = plt.subplots(len(families), per_family,
                                figsize=(3.6 * per_family, 3.4 * len(families)), squeeze=False)
    for row, family in zip(grid, families):
        for index, axes in enumerate(row):
            draw_world(axes, generate(family, index, seed))
    figure.suptitle(f'Generated worlds, seed {seed} (x, y in odom [m]; green: route with '
                    f'footprint + 0.1 m clearance; dashed: arena searched)', fontsize=10)
    figure.tight_layout(rect=(0, 0, 1, 1 - 0.3 / (3.4 * len(families))))
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return Path(path)


def main(argv=None):
    """Entry point; returns the exit code."""
    parser = argparse.ArgumentParser(prog='world_gallery', description=__doc__.split('\n')[0])
    parser.add_argument('--families', nargs='+', choices=tuple(BUILDERS), default=list(BUILDERS))
    parser.add_argument('--per-family', type=int, default=4)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--out', type=Path, required=True)
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    if args.per_family < 1:
        parser.error('--per-family must be at least 1')
    print(draw_gallery(args.out, args.families, args.per_family, args.seed))
    return 0


if __name__ == '__main__':
    sys.exit(main())

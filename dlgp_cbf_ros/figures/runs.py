"""Figures of recorded runs, in the style of the paper's Figs. 2-4.

- ``trajectories.png``: robot paths of every method over the world's obstacles, with snapshots of
  the robot (dotted squares) and of the moving obstacles (dotted circles) at the snapshot times.
- ``distance_dhdt.png``: minimum clearance and the barrier's dh/dt over time, snapshot times as
  green vertical lines.

Snapshot times are chosen from the data, not by hand: for each moving obstacle, the instant the
first method's robot came closest to it (at most four, in time order).
"""

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402  (backend must be chosen first)
from matplotlib.patches import Circle, Polygon, Rectangle  # noqa: E402
import numpy as np  # noqa: E402

from dlgp_cbf_ros.sim.robot import MODELS  # noqa: E402

METHOD_STYLE = {'dlgp_cbf': ('DLGP-CBF', 'tab:red'), 'gp_cbf': ('GP-CBF', 'tab:blue'),
                'mpc_dcbf': ('MPC-DCBF', 'tab:green'),
                'dlgp_cbf_plus': ('DLGP-CBF+', 'magenta')}
DYNAMIC_COLOURS = ('tab:orange', 'tab:purple', 'tab:cyan', 'tab:olive', 'tab:pink', 'tab:brown')
MAX_SNAPSHOTS = 4
FRAME_MARGIN = 1.5  # [m] around the robots' paths, start, goal and static obstacles


def _series(rows, key):
    return np.array([np.nan if row.get(key) is None else float(row[key]) for row in rows])


def snapshot_times(world, rows):
    """Return the times at which the robot of ``rows`` came closest to each moving obstacle [s]."""
    times = _series(rows, 'time')
    xy = np.column_stack([_series(rows, 'x'), _series(rows, 'y')])
    picked = []
    for obstacle in world.obstacles:
        if not obstacle.is_dynamic:
            continue
        centres = np.array([obstacle.position_at(t) for t in times])
        picked.append(float(times[int(np.nanargmin(np.linalg.norm(xy - centres, axis=1)))]))
    return sorted(set(picked))[:MAX_SNAPSHOTS]


def _obstacle_patch(obstacle, t, **style):
    centre = obstacle.position_at(t)
    if obstacle.shape == 'cylinder':
        return Circle(centre, obstacle.radius, **style)
    half = np.array(obstacle.size[:2]) / 2.0
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half
    rotation = np.array([[np.cos(obstacle.yaw), -np.sin(obstacle.yaw)],
                         [np.sin(obstacle.yaw), np.cos(obstacle.yaw)]])
    return Polygon(corners @ rotation.T + centre, closed=True, **style)


def _robot_patch(x, y, yaw, radius, colour):
    return Rectangle((x - radius, y - radius), 2 * radius, 2 * radius,
                     angle=float(np.degrees(yaw)), rotation_point='center', fill=False,
                     linestyle=':', edgecolor=colour, linewidth=1.2)


def draw_obstacles(axes, world):
    """Draw every obstacle at t = 0 (static black, movers in colour); return the movers.

    Returns
    -------
    list of (Obstacle, str)
        Each moving obstacle with its colour, for the caller's sweeps and snapshots.
    """
    movers = []
    for obstacle in world.obstacles:
        if not obstacle.is_dynamic:
            axes.add_patch(_obstacle_patch(obstacle, 0.0, color='black'))
            continue
        colour = DYNAMIC_COLOURS[len(movers) % len(DYNAMIC_COLOURS)]
        axes.add_patch(_obstacle_patch(obstacle, 0.0, color=colour, alpha=0.8))
        movers.append((obstacle, colour))
    return movers


def draw_trajectories(world, runs, path, snapshots):
    """Draw every run's path over the obstacles and save to ``path``."""
    radius = MODELS[world.robot.model].footprint_radius
    figure, axes = plt.subplots(figsize=(9, 5.5))
    horizon = max((float(_series(rows, 'time')[-1]) for rows in runs.values()), default=0.0)
    for obstacle, colour in draw_obstacles(axes, world):
        track = np.array([obstacle.position_at(t) for t in np.linspace(0, horizon, 200)])
        axes.plot(track[:, 0], track[:, 1], color=colour, linewidth=0.8, alpha=0.5)
        for t in snapshots:
            axes.add_patch(_obstacle_patch(obstacle, t, fill=False, linestyle=':',
                                           edgecolor=colour, linewidth=1.2))
    start, goal = world.robot.start, world.goal
    for method, rows in runs.items():
        label, colour = METHOD_STYLE[method]
        times = _series(rows, 'time')
        x, y, yaw = _series(rows, 'x'), _series(rows, 'y'), _series(rows, 'yaw')
        axes.plot(x, y, color=colour, linewidth=1.8, label=label)
        for t in snapshots:
            if t > times[-1]:
                continue
            k = int(np.argmin(np.abs(times - t)))
            axes.add_patch(_robot_patch(x[k], y[k], yaw[k], radius, colour))
            axes.annotate(f'{t:.1f} s', (x[k], y[k]), textcoords='offset points',
                          xytext=(4, 6), fontsize=7, color=colour)
    axes.plot(start[0], start[1], 'ks', markersize=6, label='start')
    axes.plot(goal[0], goal[1], 'k*', markersize=12, label='goal')
    # Frame the robots' region; moving obstacles' full sweeps may extend far beyond it.
    region = np.vstack([np.column_stack([_series(rows, 'x'), _series(rows, 'y')])
                        for rows in runs.values()]
                       + [np.array([start[:2], goal])]
                       + [o.position_at(0.0)[None, :] for o in world.obstacles
                          if not o.is_dynamic])
    low, high = np.nanmin(region, axis=0) - FRAME_MARGIN, np.nanmax(region, axis=0) + FRAME_MARGIN
    axes.set_xlim(low[0], high[0])
    axes.set_ylim(low[1], high[1])
    axes.set_aspect('equal')
    axes.set_xlabel('x [m]')
    axes.set_ylabel('y [m]')
    title = f'{world.name}: trajectories'
    if snapshots:
        title += ' (dotted: snapshots at ' + ', '.join(f'{t:.1f}' for t in snapshots) + ' s)'
    axes.set_title(title)
    axes.grid(alpha=0.3)
    axes.legend(loc='best', fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=130)
    plt.close(figure)
    return path


def draw_distance_and_dhdt(runs, path, snapshots):
    """Plot minimum clearance and dh/dt over time for every run; save to ``path``."""
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for method, rows in runs.items():
        label, colour = METHOD_STYLE[method]
        times = _series(rows, 'time')
        top.plot(times, _series(rows, 'min_clearance'), color=colour, label=label)
        if method in ('dlgp_cbf', 'dlgp_cbf_plus'):
            bottom.plot(times, _series(rows, 'dh_dt'), color=colour, label=label)
    for axes in (top, bottom):
        for t in snapshots:
            axes.axvline(t, color='green', linewidth=1.0)
        axes.grid(alpha=0.3)
    top.axhline(0.0, color='black', linewidth=0.8)
    top.set_ylabel('min. clearance [m]')
    top.legend(fontsize=8)
    bottom.axhline(0.0, color='black', linewidth=0.8)
    bottom.set_ylabel('dh/dt (DLGP-CBF) [1/s]')
    bottom.set_xlabel('time [s]')
    figure.tight_layout()
    figure.savefig(path, dpi=130)
    plt.close(figure)
    return path


def draw_run_figures(world, runs, out_dir):
    """Draw both figures for ``runs`` (method name -> trajectory rows) into ``out_dir``.

    Returns
    -------
    list of pathlib.Path
        The written PNG files.
    """
    first = next(iter(runs.values()))
    snapshots = snapshot_times(world, first)
    return [draw_trajectories(world, runs, out_dir / 'trajectories.png', snapshots),
            draw_distance_and_dhdt(runs, out_dir / 'distance_dhdt.png', snapshots)]

r"""Filter mode behind a straight driver: stop distance and gap passage per method and policy.

A teleop user driving straight at a wall expects the filter to slow the robot down and stop it
in front of the wall, in the direction it was driven; driven straight at a gap wide enough for
the robot, to let it through. This benchmark measures both in lockstep episodes
(``launch_all --driver straight``, the ``paper`` preset: up to 0.8 m/s) for every CBF method
(MPC-DCBF has no filter mode) and both ``filter_policy`` values:

- **stop**: the robot starts 3 m (surface to robot centre) in front of a 4 m wall or of a
  cylinder of radius 0.3 m, the driver asks for ``v`` = 0.2, 0.4, 0.6 or 0.8 m/s straight on.
  Reported: the clearance (robot footprint to surface) at the end of the 40 s episode, whether
  the robot stopped there (speed < 0.01 m/s), the largest sideways offset and heading change
  (a swerve), collisions;
- **gap**: a wall with a 1.0 m opening (surface to surface) centred on the robot's line, the
  driver asks for 0.4 or 0.8 m/s. Reported: the time until the robot is through (its centre a
  footprint radius beyond the wall), or that it did not pass within the episode.

The sensor is the VLP-16 with its default 0.9 m minimum range and the default profile (with
the obstacle memory), as a user would run it. Each episode is one ``launch_all`` process
(:func:`dlgp_cbf_ros.campaign.run_job`); the worlds, runs and parameter files stay in
``--out``. Writes ``summary.md``, ``summary.json`` and ``filter_mode.png`` there::

    python -m dlgp_cbf_ros.bench.filter_mode --out results/filter_mode --workers 2
"""

import argparse
from concurrent.futures import as_completed, ThreadPoolExecutor
import json
import math
from pathlib import Path
import sys

import numpy as np
import yaml

from dlgp_cbf_ros.campaign import Job, run_job
from dlgp_cbf_ros.metrics import read_trajectory_csv
from dlgp_cbf_ros.nodes.controller_node import CBF_METHODS, FILTER_POLICIES
from dlgp_cbf_ros.sim.robot import MODELS

MODEL = 'burger'
PRESET = 'paper'
# Robot centre to the obstacle's near surface at the start [m].
START_DISTANCE = 3.0
WALL_THICKNESS = 0.1  # [m]
WALL_LENGTH = 4.0  # [m]
CYLINDER_RADIUS = 0.3  # [m]
GAP_WIDTH = 1.0  # opening, surface to surface [m]
EPISODE_TIME = 40.0  # [s]
STOP_SPEEDS = (0.2, 0.4, 0.6, 0.8)  # [m/s]
GAP_SPEEDS = (0.4, 0.8)  # [m/s]
# Below this speed at the end of the episode the robot has stopped [m/s].
STOPPED_SPEED = 0.01
OBSTACLES = ('wall', 'cylinder')


def world_dict(scene):
    """World of ``scene`` (``wall``, ``cylinder`` or ``gap``) for the schema of sim.world."""
    near = START_DISTANCE
    box_x = near + WALL_THICKNESS / 2.0
    if scene == 'wall':
        obstacles = [{'shape': 'box', 'size': [WALL_THICKNESS, WALL_LENGTH, 1.0],
                      'position': [box_x, 0.0], 'yaw': 0.0}]
    elif scene == 'cylinder':
        obstacles = [{'shape': 'cylinder', 'radius': CYLINDER_RADIUS,
                      'position': [near + CYLINDER_RADIUS, 0.0]}]
    elif scene == 'gap':
        half = (WALL_LENGTH - GAP_WIDTH) / 4.0  # half length of each side [m]
        obstacles = [{'shape': 'box', 'size': [WALL_THICKNESS, 2.0 * half, 1.0],
                      'position': [box_x, side * (GAP_WIDTH / 2.0 + half)], 'yaw': 0.0}
                     for side in (1.0, -1.0)]
    else:
        raise ValueError(f'unknown scene {scene!r}')
    return {'name': f'filter_{scene}', 'robot': {'model': MODEL, 'preset': PRESET,
                                                 'start': [0.0, 0.0, 0.0]},
            # Behind the obstacle: the driver, not the goal, decides where the robot goes.
            'goal': [near + 5.0, 0.0], 'sensor': {'type': 'vlp16'},
            'time_limit': EPISODE_TIME, 'obstacles': obstacles}


def plan_jobs(out, methods=CBF_METHODS, policies=FILTER_POLICIES):
    """Write the worlds and parameter files into ``out``; return ``[(case, Job)]``.

    A case is ``{'scene', 'speed', 'method', 'policy'}``.
    """
    out = Path(out)
    (out / 'worlds').mkdir(parents=True, exist_ok=True)
    (out / 'params').mkdir(parents=True, exist_ok=True)
    worlds = {}
    for scene in OBSTACLES + ('gap',):
        worlds[scene] = out / 'worlds' / f'filter_{scene}.yaml'
        worlds[scene].write_text(yaml.safe_dump(world_dict(scene), sort_keys=False))
    planned = []
    for scene in OBSTACLES + ('gap',):
        for speed in (GAP_SPEEDS if scene == 'gap' else STOP_SPEEDS):
            for policy in policies:
                params = out / 'params' / f'{policy}_{speed:.1f}.yaml'
                params.write_text(yaml.safe_dump({
                    'driver_node': {'ros__parameters': {'max_linear_speed': speed}},
                    'controller_node': {'ros__parameters': {'filter_policy': policy}}}))
                for method in methods:
                    run = out / 'runs' / f'{scene}_{speed:.1f}' / f'{method}_{policy}'
                    planned.append(({'scene': scene, 'speed': speed, 'method': method,
                                     'policy': policy},
                                    Job(world=str(worlds[scene]), method=method, seed=0,
                                        out=str(run), params=(str(params),),
                                        driver='straight')))
    return planned


def measure(case, rows, metrics):
    """Stop or gap measurements of one run from its trajectory rows and metrics."""
    x = np.array([row['x'] for row in rows])
    y = np.array([row['y'] for row in rows])
    yaw = np.array([row['yaw'] for row in rows])
    times = np.array([row['time'] for row in rows])
    result = {**case, 'collided': bool(metrics['collided']),
              'at_fault_collision': metrics.get('at_fault_collision'),
              'max_sideways_m': float(np.max(np.abs(y))),
              'max_heading_change_deg': float(np.degrees(np.max(np.abs(yaw)))),
              'filter_passthrough_fraction': metrics.get('filter_passthrough_fraction')}
    if case['scene'] == 'gap':
        through = START_DISTANCE + WALL_THICKNESS + MODELS[MODEL].footprint_radius
        passed = np.flatnonzero(x >= through)
        result['pass_time_s'] = float(times[passed[0]] - times[0]) if passed.size else None
    else:
        last = rows[-1]
        result['final_clearance_m'] = float(last['min_clearance'])
        result['final_speed_m_s'] = float(abs(last['v']))
        result['stopped'] = bool(abs(last['v']) < STOPPED_SPEED and not metrics['collided'])
        # Passed by: the robot went beyond the obstacle's far side instead of stopping.
        result['went_past'] = bool(x[-1] > START_DISTANCE)
    return result


def run(out, workers, methods=CBF_METHODS, policies=FILTER_POLICIES, report=print):
    """Run every case (module docstring) and return the measurement rows."""
    planned = plan_jobs(out, methods, policies)
    results = [None] * len(planned)
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(run_job, job): index for index, (_, job) in enumerate(planned)}
        for done, future in enumerate(as_completed(futures), start=1):
            index = futures[future]
            case, job = planned[index]
            outcome = future.result()
            if 'error' in outcome:
                results[index] = {**case, 'error': outcome['error']}
            else:
                rows = read_trajectory_csv(Path(job.out) / 'trajectory.csv')
                results[index] = measure(case, rows, outcome['metrics'])
            report(f'[{done:>2}/{len(planned)}] {case["scene"]} {case["speed"]:.1f} m/s '
                   f'{case["method"]} {case["policy"]}: {describe(results[index])}')
    return results


def describe(result):
    """One-line outcome of a measurement row."""
    if 'error' in result:
        return f'error {result["error"]}'
    if result['collided']:
        return 'collision' + (' (at fault)' if result['at_fault_collision'] else '')
    swerve = (f'sideways {result["max_sideways_m"]:.2f} m, heading '
              f'{result["max_heading_change_deg"]:.0f} deg')
    if result['scene'] == 'gap':
        passed = result['pass_time_s']
        return (f'through in {passed:.1f} s' if passed is not None else 'did not pass') + \
            f'; {swerve}'
    if result['went_past']:
        return f'went past; {swerve}'
    state = 'stopped' if result['stopped'] else f'moving at {result["final_speed_m_s"]:.2f} m/s'
    return f'{state} {result["final_clearance_m"]:.2f} m from it; {swerve}'


def summary_markdown(results):
    """Tables of the stop and gap cases."""
    lines = ['### Stop in front of an obstacle (driver straight at it, 3 m away)', '',
             '| obstacle | method | policy | ' + ' | '.join(f'{v:.1f} m/s' for v in STOP_SPEEDS)
             + ' |', '|---|---|---|' + '---|' * len(STOP_SPEEDS)]
    keyed = {(r['scene'], r['speed'], r['method'], r['policy']): r for r in results}
    methods = sorted({r['method'] for r in results}, key=CBF_METHODS.index)
    policies = sorted({r['policy'] for r in results}, key=FILTER_POLICIES.index)
    for scene in OBSTACLES:
        for method in methods:
            for policy in policies:
                cells = [describe(keyed[(scene, speed, method, policy)])
                         for speed in STOP_SPEEDS if (scene, speed, method, policy) in keyed]
                lines.append(f'| {scene} | {method} | {policy} | ' + ' | '.join(cells) + ' |')
    lines += ['', f'### Through a {GAP_WIDTH:.1f} m gap (driver straight through its middle)',
              '', '| method | policy | ' + ' | '.join(f'{v:.1f} m/s' for v in GAP_SPEEDS) + ' |',
              '|---|---|' + '---|' * len(GAP_SPEEDS)]
    for method in methods:
        for policy in policies:
            cells = [describe(keyed[('gap', speed, method, policy)])
                     for speed in GAP_SPEEDS if ('gap', speed, method, policy) in keyed]
            lines.append(f'| {method} | {policy} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def draw_figure(results, path):
    """Draw the stop clearance against driver speed: a panel per obstacle, a line per run kind."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    figure, axes = plt.subplots(1, len(OBSTACLES), figsize=(10, 3.8), sharey=True)
    styles = {'slow_down': '-', 'minimal_deviation': '--'}
    colours = dict(zip(CBF_METHODS, ('tab:blue', 'tab:orange', 'tab:green')))
    for axis, scene in zip(axes, OBSTACLES):
        for method in CBF_METHODS:
            for policy in FILTER_POLICIES:
                rows = [r for r in results if (r['scene'], r['method'], r['policy'])
                        == (scene, method, policy) and 'final_clearance_m' in r]
                if not rows:
                    continue
                rows.sort(key=lambda r: r['speed'])
                # A run that went past or collided has no stop distance: not drawn.
                values = [r['final_clearance_m'] if r['stopped'] else math.nan for r in rows]
                if all(math.isnan(value) for value in values):
                    continue  # never stopped: in the table, not in the figure
                axis.plot([r['speed'] for r in rows], values, styles[policy], marker='o',
                          color=colours[method], label=f'{method}, {policy}')
        axis.set_title(f'{scene}: clearance where the robot stopped')
        axis.set_xlabel('driver speed (m/s)')
        axis.grid(alpha=0.3)
        axis.legend(fontsize=7, loc='center left')
    axes[0].set_ylabel('clearance at stop (m); gap = went past or hit')
    axes[0].text(0.02, 0.02, 'not drawn: runs that never stopped (swerved past, or hit)',
                 transform=axes[0].transAxes, fontsize=7)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def main(argv=None):
    parser = argparse.ArgumentParser(prog='bench.filter_mode', description=__doc__.split('\n')[0])
    parser.add_argument('--out', type=Path, default=Path('results/filter_mode'))
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--methods', nargs='+', default=list(CBF_METHODS), choices=CBF_METHODS)
    parser.add_argument('--policies', nargs='+', default=list(FILTER_POLICIES),
                        choices=FILTER_POLICIES)
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error('--workers must be at least 1')
    results = run(args.out, args.workers, tuple(args.methods), tuple(args.policies))
    (args.out / 'summary.json').write_text(json.dumps(results, indent=2) + '\n')
    table = summary_markdown(results)
    (args.out / 'summary.md').write_text(table)
    draw_figure(results, args.out / 'filter_mode.png')
    print(table)
    return 0


if __name__ == '__main__':
    sys.exit(main())

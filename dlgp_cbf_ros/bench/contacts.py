r"""Where each collision of a campaign touched the robot, and what the barrier believed before.

For every run of a campaign output directory that collided, one line: the world, the method,
at fault or not, the bearing of the first contact point from the robot's heading [deg] (0 ahead,
+-180 behind, positive to the left), h one step before the contact, the robot's v and w then,
and the obstacle's speed. A contact far off the heading with h > 0 one step before is the robot
turning into something beside it that the barrier did not hold against it; h < 0 is a robot that
knew and could not stop. Run::

    python -m dlgp_cbf_ros.bench.contacts OUT [OUT ...]

(``OUT``: a ``--out`` directory of :mod:`dlgp_cbf_ros.campaign`; its ``runs/*/*/metrics.json``
and ``trajectory.csv`` are read.) The analysis in docs/experiment_and_campaigns.md, "Where the
at-fault collisions of DLGP-CBF+ come from", was made with it.
"""

import argparse
import json
import math
from pathlib import Path

from dlgp_cbf_ros.metrics import read_trajectory_csv


def contact_record(run_dir):
    """Return the contact of the run in ``run_dir`` as a dict, or None without a collision.

    Keys: ``world``, ``method``, ``at_fault`` (bool), ``bearing_deg`` (contact point from the
    heading, (-180, 180]), ``h_before`` (h one step before, None if not recorded), ``v``,
    ``w`` [m/s, rad/s] one step before, ``obstacle_speed`` [m/s].
    """
    run_dir = Path(run_dir)
    metrics = json.loads((run_dir / 'metrics.json').read_text())
    if not metrics.get('collided'):
        return None
    rows = read_trajectory_csv(run_dir / 'trajectory.csv')
    index = next(i for i, row in enumerate(rows) if row.get('contact_time') is not None)
    contact, before = rows[index], rows[max(index - 1, 0)]
    bearing = math.degrees(math.atan2(contact['contact_y'] - contact['contact_robot_y'],
                                      contact['contact_x'] - contact['contact_robot_x'])
                           - contact['yaw'])
    return {'world': metrics['world'], 'method': metrics['method'],
            'at_fault': bool(metrics['at_fault_collision']),
            'bearing_deg': -math.remainder(-bearing, 360.0),
            'h_before': before.get('h'), 'v': before['v'], 'w': before['w'],
            'obstacle_speed': metrics['contact_obstacle_speed_m_s']}


def campaign_contacts(out):
    """Return :func:`contact_record` of every collided run under ``out/runs``, sorted."""
    records = (contact_record(path.parent) for path in sorted(
        Path(out).glob('runs/*/*/metrics.json')))
    return [record for record in records if record is not None]


def format_record(record):
    """One text line of a :func:`contact_record`."""
    h = 'nan' if record['h_before'] is None else f"{record['h_before']:6.3f}"
    return (f"{record['world']:18s} {record['method']:14s} "
            f"{'at fault' if record['at_fault'] else 'not at fault':12s} "
            f"bearing {record['bearing_deg']:7.1f} deg  h before {h}  v {record['v']:5.2f}  "
            f"w {record['w']:5.2f}  obstacle {record['obstacle_speed']:.2f} m/s")


def main(argv=None):
    """Print the contacts of the campaign directories given on the command line."""
    parser = argparse.ArgumentParser(prog='contacts', description=__doc__.splitlines()[0])
    parser.add_argument('out', nargs='+', type=Path, help='campaign --out directories')
    args = parser.parse_args(argv)
    for out in args.out:
        if not (out / 'runs').is_dir():
            parser.error(f'{out} has no runs/ directory (not a campaign --out)')
        for record in campaign_contacts(out):
            print(format_record(record))


if __name__ == '__main__':
    main()

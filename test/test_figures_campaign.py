"""Campaign figures are rebuilt from a runs.jsonl: rates, clearance, one thumbnail per failure."""

import json

from campaign_results import crashed_result, make_result
import matplotlib.image
import pytest

from dlgp_cbf_ros.figures import campaign as figures
from dlgp_cbf_ros.metrics import write_trajectory_csv

WORLD = '''name: {name}
robot: {{model: burger, preset: paper, start: [0.0, 0.0, 0.0]}}
goal: [4.0, 0.0]
sensor: {{type: vlp16}}
time_limit: 10.0
obstacles:
  - {{name: pole, shape: cylinder, radius: 0.3, position: [2.0, 0.1]}}
  - {{name: mover, shape: cylinder, radius: 0.2, position: [3.0, -2.0], velocity: [0.0, 0.3]}}
'''


def _campaign(out):
    """Write a campaign of two families x two methods into ``out``; return its results."""
    results = []
    outcomes = {('clutter_0_000', 'dlgp_cbf'): (True, False),
                ('clutter_0_000', 'gp_cbf'): (False, True),
                ('clutter_0_001', 'dlgp_cbf'): (True, False),
                ('clutter_0_001', 'gp_cbf'): (False, False),
                ('walls_0_000', 'dlgp_cbf'): None,  # crashed: no metrics
                ('walls_0_000', 'gp_cbf'): (False, True)}
    for (name, method), outcome in outcomes.items():
        world = out / 'worlds' / f'{name}.yaml'
        world.parent.mkdir(parents=True, exist_ok=True)
        world.write_text(WORLD.format(name=name))
        if outcome is None:
            result = crashed_result(method, world=str(world))
        else:
            reached, collided = outcome
            result = make_result(method, reached, collided, -0.01 if collided else 0.2,
                                 8.0 if reached else None, at_fault=collided or None,
                                 world=str(world))
        run_dir = out / 'runs' / name / method
        result['job']['out'] = str(run_dir)
        if name != 'walls_0_000':  # the failed walls run lost its trajectory
            run_dir.mkdir(parents=True)
            write_trajectory_csv(run_dir / 'trajectory.csv', [
                {'time': 0.1 * k, 'x': 0.2 * k, 'y': 0.01 * k, 'yaw': 0.0} for k in range(12)])
        results.append(result)
    (out / 'runs.jsonl').write_text(''.join(json.dumps(r) + '\n' for r in results))
    return results


def test_figures_are_rebuilt_from_runs_jsonl_with_a_thumbnail_per_failed_run(tmp_path):
    results = _campaign(tmp_path)
    assert figures.main([str(tmp_path)]) == 0
    names = sorted(p.name for p in (tmp_path / 'figures').iterdir())
    assert names == ['clearance.png', 'failures.png', 'outcomes.png']
    assert [(r['job']['world'], r['job']['method']) for r in figures.failed_runs(results)] == [
        (results[i]['job']['world'], 'gp_cbf') for i in (1, 3, 5)]
    gallery = matplotlib.image.imread(tmp_path / 'figures' / 'failures.png')
    columns = 3  # the three failed runs side by side
    assert gallery.shape[1] == round(columns * figures.THUMBNAIL_SIZE[0] * 110)
    for name in ('outcomes.png', 'clearance.png'):
        assert matplotlib.image.imread(tmp_path / 'figures' / name).shape[0] > 100


def test_a_campaign_without_failures_gets_a_gallery_that_says_so(tmp_path):
    result = make_result('dlgp_cbf', True, False, 0.3, 9.0, world=str(tmp_path / 'w.yaml'))
    paths = figures.draw_campaign_figures([result], ['dlgp_cbf'], tmp_path / 'figures')
    assert [p.name for p in paths] == ['outcomes.png', 'clearance.png', 'failures.png']
    assert figures.draw_campaign_figures([], ['dlgp_cbf'], tmp_path / 'none') == []


def test_the_figures_command_needs_a_campaign_directory(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        figures.main([str(tmp_path)])
    assert exit_info.value.code == 2
    assert 'no runs.jsonl' in capsys.readouterr().err

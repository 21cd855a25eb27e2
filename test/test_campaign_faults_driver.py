"""campaign --faults and --driver: every run gets them, the summaries record them."""

import json
from pathlib import Path

from campaign_results import make_result
import pytest

from dlgp_cbf_ros import campaign

REPO = Path(__file__).resolve().parent.parent
WORLD = REPO / 'worlds' / 'one_static.yaml'


def fake_launches(monkeypatch, passthrough):
    """Make every ``launch_all`` store metrics with ``passthrough[method]``; return commands."""
    commands = []

    def run(command, timeout):
        commands.append(command)
        method = command[command.index('--method') + 1]
        out = Path(command[command.index('--out') + 1])
        out.mkdir(parents=True, exist_ok=True)
        metrics = dict(make_result(method, True, False, 0.3, 12.0)['metrics'],
                       filter_passthrough_fraction=passthrough[method])
        (out / 'metrics.json').write_text(json.dumps(metrics))
        return 0, ''
    monkeypatch.setattr(campaign, 'run_launch_all', run)
    return commands


def test_every_run_gets_the_faults_and_the_driver_and_the_summaries_record_them(
        tmp_path, monkeypatch):
    commands = fake_launches(monkeypatch, {'dlgp_cbf': 0.75, 'gp_cbf': 0.5,
                                           'dlgp_cbf_plus': 0.25})
    assert campaign.main(['--worlds', str(WORLD), '--out', str(tmp_path), '--driver',
                          'random_walk', '--faults', 'scan_latency=0.2',
                          'odom_noise.position=0.01']) == 0
    # --methods all behind a driver: the methods that have a filter mode.
    assert sorted(command[command.index('--method') + 1] for command in commands) == [
        'dlgp_cbf', 'dlgp_cbf_plus', 'gp_cbf']
    for command in commands:
        at = command.index('--faults')
        assert command[at + 1:at + 3] == ['scan_latency=0.2', 'odom_noise.position=0.01']
        assert command[command.index('--driver') + 1] == 'random_walk'
        assert Path(command[command.index('--out') + 1]).name.endswith(
            '_random_walk_faults_odom_noise.position=0.01,scan_latency=0.2')
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['driver'] == 'random_walk'
    assert summary['faults'] == {'scan_latency': 0.2, 'odom_noise': {'position': 0.01}}
    assert summary['filter_passthrough_fraction']['gp_cbf'] == [0.5, None, None]
    table = (tmp_path / 'summary.md').read_text()
    assert ', driver `random_walk`, faults `scan_latency=0.2` `odom_noise.position=0.01`.' in (
        table.splitlines()[0])
    assert '| dlgp_cbf_plus | 25.0 |' in table


def test_a_campaign_without_driver_or_faults_passes_neither(tmp_path, monkeypatch):
    commands = fake_launches(monkeypatch, {'gp_cbf': None})
    assert campaign.main(['--worlds', str(WORLD), '--methods', 'gp_cbf',
                          '--out', str(tmp_path)]) == 0
    [command] = commands
    assert '--faults' not in command and '--driver' not in command
    assert Path(command[command.index('--out') + 1]).name == 'gp_cbf'
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['driver'] is None and summary['faults'] == {}
    assert 'filter_passthrough_fraction' not in summary
    assert 'pass-through' not in (tmp_path / 'summary.md').read_text()


@pytest.mark.parametrize('arguments, message', [
    (['--driver', 'straight', '--methods', 'mpc_dcbf'], '--driver needs CBF methods'),
    (['--driver', 'straight', '--nominal', 'planner'], '--driver replaces the nominal'),
    (['--faults', 'scan_latency'], "fault 'scan_latency': expected key=value"),
])
def test_impossible_campaigns_are_usage_errors(capsys, arguments, message):
    with pytest.raises(SystemExit) as exit_info:
        campaign.parse_args(['--worlds', str(WORLD), *arguments])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_a_bad_fault_value_ends_the_campaign_before_any_run(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(campaign, 'run_launch_all', lambda *a: pytest.fail('ran'))
    assert campaign.main(['--worlds', str(WORLD), '--out', str(tmp_path),
                          '--faults', 'scan_drop_probability=2']) == 2
    assert 'faults.scan_drop_probability' in capsys.readouterr().err

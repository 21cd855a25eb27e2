"""launch_all runs forked from the warm server behave like python -m dlgp_cbf_ros.launch_all."""

import multiprocessing
import subprocess

import pytest

from dlgp_cbf_ros.launcher.warm import run_launch_all

WORLD = '''name: short
robot: {model: burger, preset: paper, start: [0.0, 0.0, 0.0]}
goal: [%s, 0.0]
sensor: {type: vlp16, range_min: 0.1}
time_limit: %s
obstacles:
  - {name: static_1, shape: cylinder, radius: 0.2, position: [2.5, 1.0]}
'''


def test_a_run_returns_the_exit_code_and_the_error_message_of_launch_all(tmp_path):
    code, stderr = run_launch_all(['--world', str(tmp_path / 'missing.yaml')], 60.0)
    assert code == 2
    assert 'launch_all: error' in stderr and 'missing.yaml' in stderr
    assert 'while shutting down' not in stderr


def test_an_exit_code_that_changed_after_main_returned_is_said():
    code, stderr = run_launch_all([], 60.0, entry='teardown_failure:exit_during_shutdown')
    assert code == 1
    assert stderr.endswith('launch_all: main returned 0, then its process exited with 1 while '
                           'shutting down\n')


def test_a_run_works_in_the_callers_directory_and_stores_its_metrics(tmp_path, monkeypatch):
    (tmp_path / 'short.yaml').write_text(WORLD % (5.0, 0.5))
    monkeypatch.chdir(tmp_path)
    code, stderr = run_launch_all(['--world', 'short.yaml', '--method', 'gp_cbf',
                                   '--out', 'run', '--quiet', '--no-figures'], 120.0)
    assert code == 0, stderr
    assert (tmp_path / 'run' / 'metrics.json').is_file()


def test_a_run_past_its_timeout_is_killed(tmp_path):
    (tmp_path / 'long.yaml').write_text(WORLD % (100.0, 600.0))
    with pytest.raises(subprocess.TimeoutExpired):
        run_launch_all(['--world', str(tmp_path / 'long.yaml'), '--method', 'gp_cbf',
                        '--out', str(tmp_path / 'run'), '--quiet', '--no-figures'], 3.0)
    assert not (tmp_path / 'run' / 'metrics.json').exists()


def _missing_world_run(directory, results):
    results.put(run_launch_all(['--world', f'{directory}/missing.yaml'], 60.0))


def test_a_daemonic_caller_gets_the_same_result_from_a_plain_process(tmp_path):
    # A daemonic process may not start multiprocessing children (Dask's workers).
    context = multiprocessing.get_context('spawn')
    results = context.Queue()
    caller = context.Process(target=_missing_world_run, args=(str(tmp_path), results),
                             daemon=True)
    caller.start()
    code, stderr = results.get(timeout=60.0)
    caller.join()
    assert (code, stderr) == run_launch_all(['--world', f'{tmp_path}/missing.yaml'], 60.0)

"""Campaign engines give the local pool's results; lost workers and SIGKILL lose no run.

Dask (and Ray, when it is installed) give exactly the results of the local thread pool, a job
whose worker dies runs again, and a campaign killed with SIGKILL resumes to the results of an
uninterrupted one.

Every campaign here is two short worlds (6 s and 9 s of simulated time) x two methods, run as
``python -m dlgp_cbf_ros.campaign`` like a user would.
"""

import importlib.util
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest

from dlgp_cbf_ros import campaign
from dlgp_cbf_ros.engines import make_executor

REPO = Path(__file__).resolve().parent.parent
METHODS = ('dlgp_cbf', 'gp_cbf')
# Metrics that measure the machine (its load), not the episode.
MACHINE_METRICS = {'wall_time_s', 'mean_step_compute_ms', 'real_time_factor',
                   'lockstep_timeouts'}
WORLDS = {
    # Ends at the time limit before the static cylinder it swerves around.
    'tiny_a': '''name: tiny_a
robot: {model: burger, preset: paper, start: [0.0, 0.0, 0.0]}
goal: [5.0, 0.0]
sensor: {type: vlp16, range_min: 0.1}
time_limit: 6.0
obstacles:
  - {name: static_1, shape: cylinder, radius: 0.4, position: [2.5, 0.3]}
''',
    # Reached in about 5 s past a cylinder off the path.
    'tiny_b': '''name: tiny_b
robot: {model: burger, preset: paper, start: [0.0, 0.0, 0.0]}
goal: [2.5, 0.0]
sensor: {type: vlp16, range_min: 0.1}
time_limit: 9.0
obstacles:
  - {name: static_1, shape: cylinder, radius: 0.2, position: [1.2, 0.8]}
'''}
RUN_JOB = campaign.run_job
# Checked without importing ray: the engine sets Ray's environment before the first import.
requires_ray = pytest.mark.skipif(importlib.util.find_spec('ray') is None,
                                  reason='ray is not installed (requirements-ray.txt)')


@pytest.fixture(scope='module')
def worlds(tmp_path_factory):
    """Paths of the two world files."""
    directory = tmp_path_factory.mktemp('worlds')
    paths = []
    for name, text in WORLDS.items():
        paths.append(directory / f'{name}.yaml')
        paths[-1].write_text(text)
    return paths


def campaign_command(worlds, out, *options):
    """Command line of a campaign of every world and method into ``out``."""
    return [sys.executable, '-m', 'dlgp_cbf_ros.campaign', '--worlds', *map(str, worlds),
            '--methods', *METHODS, '--out', str(out), *options]


def run_campaign(worlds, out, *options):
    """Run a campaign to its end; return the completed process."""
    return subprocess.run(campaign_command(worlds, out, *options), cwd=REPO,
                          capture_output=True, text=True)


def episode_results(out):
    """{(world, method): metrics less the machine's} of a campaign's runs.jsonl."""
    episodes = {}
    for line in (out / 'runs.jsonl').read_text().splitlines():
        result = json.loads(line)
        job = result['job']
        episodes[(Path(job['world']).stem, job['method'])] = {
            key: value for key, value in result['metrics'].items()
            if key not in MACHINE_METRICS}
    return episodes


@pytest.fixture(scope='module')
def local_campaign(worlds, tmp_path_factory):
    """Output directory of the campaign on the local thread pool (the reference)."""
    out = tmp_path_factory.mktemp('local')
    finished = run_campaign(worlds, out, '--workers', '2')
    assert finished.returncode == 0, finished.stdout + finished.stderr
    return out


def assert_same_results(out, reference):
    assert episode_results(out) == episode_results(reference)
    assert len(episode_results(out)) == len(WORLDS) * len(METHODS)
    assert (json.loads((out / 'summary.json').read_text())
            == json.loads((reference / 'summary.json').read_text()))


def test_the_reference_campaign_has_both_outcomes(local_campaign):
    outcomes = {key: metrics['reached_goal'] for key, metrics in
                episode_results(local_campaign).items()}
    assert outcomes == {('tiny_a', 'dlgp_cbf'): False, ('tiny_a', 'gp_cbf'): False,
                        ('tiny_b', 'dlgp_cbf'): True, ('tiny_b', 'gp_cbf'): True}


def test_a_dask_local_cluster_gives_the_results_of_the_local_pool(
        worlds, local_campaign, tmp_path):
    finished = run_campaign(worlds, tmp_path, '--executor', 'dask', '--workers', '2')
    assert finished.returncode == 0, finished.stdout + finished.stderr
    assert 'on 2 workers (dask)' in finished.stdout
    assert_same_results(tmp_path, local_campaign)


@requires_ray
def test_a_ray_local_instance_gives_the_results_of_the_local_pool(
        worlds, local_campaign, tmp_path):
    finished = run_campaign(worlds, tmp_path, '--executor', 'ray', '--workers', '2')
    assert finished.returncode == 0, finished.stdout + finished.stderr
    assert 'on 2 workers (ray)' in finished.stdout
    assert_same_results(tmp_path, local_campaign)


def kill_own_worker_on_first_attempt(job, resume):
    """Job body (on a cluster worker) whose first attempt SIGKILLs the worker process itself."""
    marker = Path(job.out) / 'first_attempt'
    if not marker.exists():
        marker.parent.mkdir(parents=True, exist_ok=True)
        marker.touch()
        os.kill(os.getpid(), signal.SIGKILL)
    return RUN_JOB(job, resume)


@pytest.mark.parametrize('engine, loss', [('dask', 'KilledWorker'),
                                          pytest.param('ray', 'WorkerCrashedError',
                                                       marks=requires_ray)])
def test_a_job_whose_worker_dies_runs_again_and_is_reported(engine, loss, worlds, local_campaign,
                                                            tmp_path, monkeypatch):
    monkeypatch.setattr(campaign, 'run_job', kill_own_worker_on_first_attempt)
    # The workers import the job body from this module.
    monkeypatch.setenv('PYTHONPATH', os.pathsep.join(
        [str(Path(__file__).parent), *filter(None, [os.environ.get('PYTHONPATH')])]))
    job = campaign.Job(str(worlds[1]), 'gp_cbf', 0, str(tmp_path / 'tiny_b' / 'gp_cbf'))
    lines = []
    executor = make_executor(engine, 1)
    try:
        [result] = campaign.run_campaign([job], executor, report=lines.append)
    finally:
        executor.shutdown()
    assert result['retried'].startswith(f'run lost ({loss}')
    assert f'run lost ({loss}' in lines[0] and lines[0].endswith('running it again')
    assert {key: value for key, value in result['metrics'].items()
            if key not in MACHINE_METRICS} == episode_results(local_campaign)[('tiny_b',
                                                                              'gp_cbf')]


def live_descendants(pid):
    """PIDs of the live (not zombie) processes descended from process ``pid``.

    A forked run's command line is its server's, so runs are found by ancestry.
    """
    children = {}
    for entry in Path('/proc').iterdir():
        try:
            if entry.name.isdigit():
                state, parent = (entry / 'stat').read_text().rsplit(')', 1)[1].split()[:2]
                if state != 'Z':
                    children.setdefault(int(parent), []).append(int(entry.name))
        except OSError:  # ended meanwhile
            continue
    found, queue = [], [pid]
    while queue:
        for child in children.get(queue.pop(), []):
            found.append(child)
            queue.append(child)
    return found


def alive(pid):
    """Whether process ``pid`` exists and is not a zombie."""
    try:
        return Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0] != 'Z'
    except OSError:
        return False


def stored_and_running(out):
    """Return the run directories with a stored result and those of a run under way."""
    stored = [path.parent for path in out.glob('runs/*/*/metrics.json')]
    running = [path.parent for path in out.glob('runs/*/*/params.yaml')
               if path.parent not in stored]
    return stored, running


def test_a_campaign_killed_with_sigkill_resumes_to_the_uninterrupted_results(
        worlds, local_campaign, tmp_path):
    process = subprocess.Popen(campaign_command(worlds, tmp_path, '--workers', '1'), cwd=REPO,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:  # kill it once one run is stored and the next one started
        while process.poll() is None and not all(stored_and_running(tmp_path)):
            time.sleep(0.05)
        started = live_descendants(process.pid)
        _, running = stored_and_running(tmp_path)
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait()
    assert process.returncode == -signal.SIGKILL, 'the campaign ended before it was killed'
    assert not (tmp_path / 'runs.jsonl').exists()
    # The run under way (seconds from its end) died with the campaign, within moments, and
    # never completed.
    assert started, 'no run process found under the campaign'
    for _ in range(200):
        if not any(map(alive, started)):
            break
        time.sleep(0.05)
    assert [pid for pid in started if alive(pid)] == []
    assert [path for path in running if (path / 'metrics.json').exists()] == []
    stored = {path: path.stat() for path in tmp_path.glob('runs/*/*/metrics.json')}
    assert 1 <= len(stored) < len(WORLDS) * len(METHODS)

    finished = run_campaign(worlds, tmp_path, '--workers', '1', '--resume')
    assert finished.returncode == 0, finished.stdout + finished.stderr
    for path in tmp_path.glob('runs/*/*/metrics.json'):
        json.loads(path.read_text())
    for path, before in stored.items():
        after = path.stat()
        assert (after.st_ino, after.st_mtime_ns) == (before.st_ino, before.st_mtime_ns)
    assert_same_results(tmp_path, local_campaign)

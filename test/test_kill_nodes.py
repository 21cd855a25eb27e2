"""Killed node processes in realtime mode: the robot is stopped, says why, and drives on when
``launch_all --respawn`` restarts the node.

Each test runs the stack for a few seconds of realtime simulation, one process per node
(:mod:`dlgp_cbf_ros.bench.kill_nodes` starts it as ``launch_all --processes`` does), in this
session's ROS domain. Only behaviour is asserted; the delays are the benchmark's to measure.

The benchmark runs in a process of its own, as its users run it: its observer is then the only
DDS participant there. In the pytest process, beside a participant an earlier test had left, the
observer's teardown hung once in a Fast DDS lock cycle between two participants of one process
(eProsima/Fast-DDS#6502, docs/robustness.md); a hang there would end in a timeout, not a stuck
run.
"""

import json
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

from dlgp_cbf_ros.bench.kill_nodes import KillResult

REPO = Path(__file__).resolve().parent.parent
DOMAIN_ID = int(os.environ['ROS_DOMAIN_ID'])
KILL_AT = 2.0  # [s] sim time
PHASE_TIMEOUT = 120.0  # [s] wall time allowed per phase on a loaded machine (not asserted)
RUN_TIMEOUT = 3 * PHASE_TIMEOUT + 60.0  # [s] the whole benchmark process, start-up included
DRIVING = 0.05  # [m/s]


@pytest.fixture(autouse=True)
def localhost_only():
    from conftest import require_localhost_discovery
    require_localhost_discovery()


def run_kill(victim, log_dir):
    """Run ``bench.kill_nodes`` on one victim in its own process; its :class:`KillResult`."""
    rows = log_dir / 'result.json'
    completed = subprocess.run(
        [sys.executable, '-m', 'dlgp_cbf_ros.bench.kill_nodes', '--nodes', victim,
         '--kill-at', str(KILL_AT), '--domain-id', str(DOMAIN_ID), '--timeout',
         str(PHASE_TIMEOUT), '--log-dir', str(log_dir), '--json', str(rows)],
        cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        timeout=RUN_TIMEOUT)
    assert completed.returncode == 0, completed.stderr[-3000:]
    (row,) = json.loads(rows.read_text())
    return KillResult(**row)


@pytest.mark.parametrize('victim', ['perception_node', 'barrier_node'])
def test_a_killed_stage_stops_the_robot_for_stale_barrier_data(tmp_path, victim):
    result = run_kill(victim, tmp_path)
    if result.reason.startswith('clock stopped'):
        # The simulator itself paused after the kill (its publish waited on the dead process's
        # shared-memory port, see the benchmark): the clock watchdog stopped the robot first.
        assert result.longest_sim_pause is None or result.longest_sim_pause > 0.5
    else:
        assert result.reason == 'barrier/constraint older than 0.5 s (stale)'


def test_a_killed_simulator_stops_the_robot_although_its_clock_stopped(tmp_path):
    result = run_kill('sim_node', tmp_path)
    assert result.reason.startswith('clock stopped: sim time stood still for 0.5 s')
    assert result.stop_sim == 0.0  # no sim time passed: only the wall-clock watchdog saw it


def test_a_killed_controller_is_stopped_by_the_simulators_command_timeout(tmp_path):
    result = run_kill('controller_node', tmp_path)
    # Standing still in sim time: the command timeout (0.5 s) and then braking from at most
    # 0.8 m/s at 1 m/s^2 (2.84 rad/s at 4 rad/s^2 meanwhile), plus a step of resolution.
    assert result.stop_sim <= result.source_timeouts + 0.8 + 0.2


def statuses_node(context, statuses):
    """A node collecting (wall time, status, v) of every ``controller/status``."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.node import Node
    from dlgp_cbf_ros.nodes.messages import read_status
    from dlgp_cbf_ros.nodes.qos import RELIABLE_QOS
    node = Node('respawn_watcher', context=context)

    def on_status(msg):
        values = read_status(msg)
        statuses.append((time.monotonic(), values['status'], float(values['v'])))
    node.create_subscription(DiagnosticStatus, 'controller/status', on_status, RELIABLE_QOS)
    return node


def test_a_killed_perception_process_is_respawned_and_the_robot_drives_on(tmp_path):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from dlgp_cbf_ros.nodes.managed import spin_until
    world = tmp_path / 'long_empty.yaml'
    world.write_text(re.sub(r'time_limit: .*', 'time_limit: 120.0',
                            (REPO / 'worlds' / 'empty.yaml').read_text())
                     .replace('goal: [4.0, 0.0]', 'goal: [6.0, 0.0]'))
    env = dict(os.environ)
    env.pop('ROS_DOMAIN_ID', None)  # the launcher chooses its own and says which
    launcher = subprocess.Popen(
        [sys.executable, '-m', 'dlgp_cbf_ros.launch_all', '--world', str(world),
         '--method', 'dlgp_cbf_plus', '--mode', 'realtime', '--processes', '--respawn',
         '--respawn-delay', '0.5', '--out', str(tmp_path / 'out'), '--quiet', '--no-figures'],
        cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(launcher.stderr), daemon=True)
    reader.start()
    statuses = []
    context = rclpy.Context()
    try:
        deadline = time.monotonic() + PHASE_TIMEOUT
        while not any('started perception_node' in line for line in lines):
            assert time.monotonic() < deadline and launcher.poll() is None, ''.join(lines)
            time.sleep(0.1)
        started = next(line for line in lines if 'started perception_node' in line)
        pid, domain_id = map(int, re.search(r'pid (\d+), ROS_DOMAIN_ID (\d+)',
                                            started).groups())
        rclpy.init(context=context, domain_id=domain_id)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(statuses_node(context, statuses))

        def spin(condition):
            return spin_until(executor, condition, timeout=PHASE_TIMEOUT)

        def first(condition, since):
            return next((entry for entry in statuses if entry[0] > since and condition(entry)),
                        None)
        assert spin(lambda: first(lambda e: e[2] > DRIVING, -1.0)), 'the robot never drove'
        killed = time.monotonic()
        os.kill(pid, signal.SIGKILL)
        assert spin(lambda: first(lambda e: e[1] == 'stopped', killed)), 'no stop'
        stopped = first(lambda e: e[1] == 'stopped', killed)[0]
        assert spin(lambda: first(lambda e: e[1] != 'stopped' and e[2] > DRIVING, stopped)), \
            'the robot did not drive again'
        assert launcher.wait(timeout=PHASE_TIMEOUT) == 0, ''.join(lines[-30:])
    finally:
        if launcher.poll() is None:
            launcher.send_signal(signal.SIGINT)
            launcher.wait(timeout=30)
        context.try_shutdown()
    reader.join(timeout=10)
    assert any(f'perception_node (pid {pid}) exited with code -9; restarting it in 0.5 s'
               in line for line in lines)
    metrics = json.loads((tmp_path / 'out' / 'metrics.json').read_text())
    assert metrics['reached_goal'] and not metrics['collided']
    assert metrics['respawns'] == {'perception_node': 1}

"""The controller's wall-clock watchdog: a sim clock that ran and stopped (dead simulator) stops
the robot in latest sync, and never touches a lockstep run, whose simulator holds sim time still.
"""

import pytest
from test_control_node import Harness, TIMEOUT

from dlgp_cbf_ros.nodes.messages import read_status


def started(executor, make_node, ros_context, spin, sync_mode, clock_runs=True):
    harness = Harness(executor, make_node, ros_context, goal=[5.0, 0.0], sync_mode=sync_mode)
    harness.wait_for_connections(spin)
    harness.set_time(100.0, spin)
    if clock_runs:  # the watchdog (0.05 s) reads it at 100 s, then later
        spin(executor, lambda: False, timeout=0.2)
        harness.set_time(100.1, spin)
    harness.publish_pair(harness.time, [0.0, 0.0, 0.0])
    harness.wait_commands(spin, 1)
    assert harness.commands[-1].twist.linear.x > 0.0
    return harness


def stop_statuses(harness):
    return [status for status in harness.statuses
            if read_status(status)['status'] == 'stopped']


def test_latest_sync_stops_the_robot_when_the_running_clock_stops(
        executor, make_node, ros_context, spin):
    harness = started(executor, make_node, ros_context, spin, 'latest')
    # No clock, no inputs from now on: sim time stands at 100.1 s.
    assert spin(executor, lambda: stop_statuses(harness), timeout=10.0)
    assert read_status(stop_statuses(harness)[0])['reason'] == (
        f'clock stopped: sim time stood still for {TIMEOUT} s of wall time (simulator gone?)')
    assert all(c.twist.linear.x == 0.0 for c in harness.commands[1:])


@pytest.mark.parametrize('sync_mode, clock_runs', [('exact', True), ('latest', False)])
def test_no_stop_for_a_lockstep_clock_or_one_that_never_ran(
        executor, make_node, ros_context, spin, sync_mode, clock_runs):
    # Exact sync: the lockstep simulator holds sim time while a step is computed, and a stop
    # would be taken as the answer to the next step. A clock set once (a test harness, a
    # paused bag) never ran.
    harness = started(executor, make_node, ros_context, spin, sync_mode, clock_runs)
    spin(executor, lambda: False, timeout=5 * TIMEOUT)
    assert len(harness.commands) == 1 and not stop_statuses(harness)

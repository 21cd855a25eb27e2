"""Scripted reckless drivers (pure) and the filter pass-through metric."""

import numpy as np
import pytest

from dlgp_cbf_ros.control.drivers import (make_driver, RandomWalkDriver, SEGMENT_RANGE,
                                          StraightDriver)
from dlgp_cbf_ros.metrics import filter_passthrough_fraction

V_MAX, W_MAX = 0.8, 2.84
TIMES = np.round(np.arange(0.0, 120.0, 0.1), 10)


def commands(driver, times=TIMES):
    return np.array([driver.command(t) for t in times])


def test_straight_driver_asks_for_full_speed_ahead_at_any_time():
    assert set(map(tuple, commands(StraightDriver(V_MAX)))) == {(V_MAX, 0.0)}


def test_random_walk_starts_at_full_speed_ahead_and_stays_within_the_limits():
    values = commands(RandomWalkDriver(0, V_MAX, W_MAX))
    assert tuple(values[0]) == (V_MAX, 0.0)
    assert values[:, 0].min() >= 0.0 and values[:, 0].max() <= V_MAX
    assert np.abs(values[:, 1]).max() <= W_MAX
    # It explores: slower, faster, both turning directions.
    assert values[:, 0].min() < V_MAX / 2 and values[:, 1].min() < 0.0 < values[:, 1].max()


def test_random_walk_changes_by_at_most_one_step_about_every_change_period():
    driver = RandomWalkDriver(1, V_MAX, W_MAX, change_period=1.0)
    values = commands(driver)
    changes = np.flatnonzero(np.any(np.diff(values, axis=0) != 0.0, axis=1))
    gaps = np.diff(TIMES[changes + 1])
    # A segment can repeat the command (both moves 0): gaps of several segments happen.
    assert gaps.min() >= SEGMENT_RANGE[0] - 0.1 - 1e-9
    assert 80 <= len(driver._starts) <= 240  # 120 s at 0.5..1.5 s per segment
    steps = np.abs(np.diff(values, axis=0))[changes]
    assert np.all(steps[:, 0] <= 0.25 * V_MAX + 1e-12)
    assert np.all(steps[:, 1] <= 0.25 * W_MAX + 1e-12)


def test_random_walk_is_a_function_of_seed_and_time_only():
    forward = commands(RandomWalkDriver(7, V_MAX, W_MAX))
    late_first = RandomWalkDriver(7, V_MAX, W_MAX)
    late_first.command(119.0)
    backward = commands(late_first, TIMES[::-1])[::-1]
    assert np.array_equal(forward, backward)
    assert not np.array_equal(forward, commands(RandomWalkDriver(8, V_MAX, W_MAX)))


def test_drivers_refuse_bad_settings():
    with pytest.raises(ValueError, match='unknown driver'):
        make_driver('drunk', 0, V_MAX, W_MAX)
    with pytest.raises(ValueError, match='max_linear_speed'):
        StraightDriver(0.0)
    with pytest.raises(ValueError, match='change_period'):
        RandomWalkDriver(0, V_MAX, W_MAX, change_period=float('nan'))
    with pytest.raises(ValueError, match='time'):
        RandomWalkDriver(0, V_MAX, W_MAX).command(float('inf'))


def test_passthrough_counts_unchanged_commands_among_the_commanded_steps():
    deviation = np.array([0.0, 5e-7, 0.2, np.nan, np.nan])
    commanded = np.array([True, True, True, True, False])  # a stop, then a step without status
    assert filter_passthrough_fraction(deviation, commanded) == pytest.approx(2 / 4)
    assert filter_passthrough_fraction(np.full(3, np.nan), np.ones(3, bool)) is None

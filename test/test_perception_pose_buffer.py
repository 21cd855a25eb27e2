"""Pose at a scan stamp from buffered odometry: exact, interpolated, refused."""

import math

import pytest

from dlgp_cbf_ros.perception.pose_buffer import (EXACT, EXTRAPOLATED, INTERPOLATED,
                                                 NO_EXACT_MATCH, NOT_YET, PoseBuffer, TOO_OLD)


def buffer_with(*entries, **kwargs):
    poses = PoseBuffer(**kwargs)
    for stamp, pose in entries:
        assert poses.add(stamp, pose)
    return poses


def test_exact_stamp_returns_the_stored_pose():
    poses = buffer_with((1.0, (1.0, 2.0, 0.5)), (1.1, (2.0, 2.0, 0.5)))
    lookup = poses.lookup(1.1, exact=True)
    assert lookup.status == EXACT and lookup.pose == (2.0, 2.0, 0.5)


def test_interpolation_takes_the_short_way_round_in_yaw():
    poses = buffer_with((1.0, (0.0, 0.0, math.pi - 0.1)), (2.0, (1.0, 2.0, -math.pi + 0.1)))
    lookup = poses.lookup(1.25)
    assert lookup.status == INTERPOLATED
    assert lookup.pose[:2] == pytest.approx((0.25, 0.5))
    assert abs(math.remainder(lookup.pose[2] - (math.pi - 0.05), 2 * math.pi)) < 1e-12


def test_exact_mode_refuses_to_interpolate():
    poses = buffer_with((1.0, (0.0, 0.0, 0.0)), (2.0, (1.0, 0.0, 0.0)))
    assert poses.lookup(1.5, exact=True).status == NO_EXACT_MATCH
    assert poses.lookup(2.5, exact=True).status == NOT_YET


def test_stamps_outside_the_history_are_refused_or_bounded_extrapolation():
    poses = buffer_with((1.0, (0.0, 0.0, 0.0)), (2.0, (1.0, 0.0, 0.0)), max_extrapolation=0.2)
    assert poses.lookup(0.5).status == TOO_OLD
    extrapolated = poses.lookup(2.1)
    assert extrapolated.status == EXTRAPOLATED and extrapolated.pose[0] == pytest.approx(1.1)
    assert poses.lookup(2.3).pose is None and poses.lookup(2.3).status == NOT_YET


def test_old_odometry_is_ignored_and_history_is_trimmed():
    poses = buffer_with((1.0, (0.0, 0.0, 0.0)), (5.0, (1.0, 0.0, 0.0)), history=2.0)
    assert not poses.add(4.0, (9.0, 9.0, 0.0))
    assert poses.lookup(1.0).status == TOO_OLD
    with pytest.raises(ValueError):
        poses.add(6.0, (math.nan, 0.0, 0.0))

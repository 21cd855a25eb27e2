"""LaserScan endpoints in the ``odom`` frame (REP-117 range semantics)."""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ScanEndpoints:
    """Valid returns of one scan.

    Attributes
    ----------
    points : numpy.ndarray, shape (M, 2)
        Endpoints in ``odom`` [m].
    beams : numpy.ndarray, shape (M,), int64
        Index in the scan of the beam of each endpoint.
    sensor_xy : numpy.ndarray, shape (2,)
        LiDAR position in ``odom`` at the scan stamp [m].
    dropped : int
        Beams without a usable return (+inf no return, -inf too close, NaN invalid, or outside
        ``[range_min, range_max]``).
    """

    points: np.ndarray
    beams: np.ndarray
    sensor_xy: np.ndarray
    dropped: int


def sensor_pose(robot_pose, scan_offset):
    """Compose the robot pose in ``odom`` with the LiDAR pose in ``base_footprint``.

    Parameters
    ----------
    robot_pose : array_like, shape (3,)
        ``(x, y, yaw)`` of ``base_footprint`` in ``odom`` [m, m, rad].
    scan_offset : array_like, shape (3,)
        ``(x, y, yaw)`` of ``base_scan`` in ``base_footprint`` [m, m, rad].

    Returns
    -------
    numpy.ndarray, shape (3,)
        ``(x, y, yaw)`` of ``base_scan`` in ``odom``.
    """
    x, y, yaw = robot_pose
    dx, dy, dyaw = scan_offset
    cos, sin = np.cos(yaw), np.sin(yaw)
    return np.array([x + cos * dx - sin * dy, y + sin * dx + cos * dy, yaw + dyaw])


def scan_endpoints(ranges, angles, robot_pose, range_min, range_max, scan_offset=(0.0, 0.0, 0.0)):
    """Project the valid returns of a planar scan into ``odom``.

    Parameters
    ----------
    ranges : array_like, shape (K,)
        Measured ranges [m]; REP-117 values (+inf, -inf, NaN) are allowed and dropped.
    angles : array_like, shape (K,)
        Beam angles in ``base_scan`` [rad], counter-clockwise, 0 ahead; must be finite.
    robot_pose : array_like, shape (3,)
        ``(x, y, yaw)`` of ``base_footprint`` in ``odom`` at the scan stamp [m, m, rad].
    range_min, range_max : float
        Valid range interval [m] of the sensor (LaserScan fields); returns outside are dropped.
    scan_offset : array_like, shape (3,)
        LiDAR pose in ``base_footprint`` [m, m, rad].

    Returns
    -------
    ScanEndpoints

    Raises
    ------
    ValueError
        On shape mismatch, non-finite angles or pose, or an empty/invalid range interval.
    """
    ranges = np.asarray(ranges, dtype=float)
    angles = np.asarray(angles, dtype=float)
    if ranges.ndim != 1 or ranges.shape != angles.shape:
        raise ValueError(f'ranges {ranges.shape} and angles {angles.shape} must be equal 1-D')
    if not np.all(np.isfinite(angles)):
        raise ValueError('beam angles must be finite')
    pose = np.asarray(robot_pose, dtype=float)
    offset = np.asarray(scan_offset, dtype=float)
    if pose.shape != (3,) or offset.shape != (3,) or not np.all(np.isfinite(np.r_[pose, offset])):
        raise ValueError('robot_pose and scan_offset must be finite (x, y, yaw)')
    if not (np.isfinite(range_min) and range_min >= 0.0 and range_max > range_min):
        raise ValueError(f'invalid range interval [{range_min}, {range_max}]')
    with np.errstate(invalid='ignore'):
        valid = (ranges >= range_min) & (ranges <= range_max)   # False for NaN and +-inf
    sx, sy, syaw = sensor_pose(pose, offset)
    beams = angles[valid] + syaw
    kept = ranges[valid]
    points = np.column_stack([sx + kept * np.cos(beams), sy + kept * np.sin(beams)])
    return ScanEndpoints(points, np.flatnonzero(valid), np.array([sx, sy]),
                         int(ranges.size - kept.size))

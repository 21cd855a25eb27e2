"""Conversions of small ROS messages: stamps, planar quaternions and diagnostics statuses.

Stamps: :func:`stamp_to_sec`, :func:`sec_to_stamp`, :func:`stamp_key`. Quaternions (REP-103, yaw
about z): :func:`yaw_of`, :func:`quaternion_from_yaw`. Diagnostics: :func:`make_status`,
:func:`read_status`. None of them validates its input (see
:mod:`dlgp_cbf_ros.nodes.input_checks`).
"""

import math

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import Quaternion


# --- time -------------------------------------------------------------------------------------

def stamp_to_sec(stamp):
    """Convert a ``builtin_interfaces/Time`` to seconds (float)."""
    return stamp.sec + stamp.nanosec * 1e-9


def sec_to_stamp(seconds):
    """Convert seconds to ``builtin_interfaces/Time`` (rounded to the nanosecond)."""
    nanoseconds = int(round(seconds * 1e9))
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def stamp_key(stamp):
    """Exact, hashable key of a stamp, for matching messages of the same instant."""
    return (stamp.sec, stamp.nanosec)


# --- planar orientation (REP-103: yaw about z) ---------------------------------------------------

def yaw_of(quaternion):
    """Return the yaw [rad] of a ``geometry_msgs/Quaternion`` (rotation about z)."""
    q = quaternion
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def quaternion_from_yaw(yaw):
    """Return the ``geometry_msgs/Quaternion`` of a rotation by ``yaw`` [rad] about z."""
    return Quaternion(z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))


# --- diagnostics ------------------------------------------------------------------------------

def make_status(name, level, message, values):
    """Build a ``DiagnosticStatus``; floats are written with ``repr`` so they round-trip."""
    status = DiagnosticStatus(name=name, level=level, message=message)
    status.values = [KeyValue(key=str(k), value=repr(v) if isinstance(v, float) else str(v))
                     for k, v in values.items()]
    return status


def read_status(status):
    """Return the key/values of a ``DiagnosticStatus`` as a dict of str (caller converts)."""
    return {kv.key: kv.value for kv in status.values}

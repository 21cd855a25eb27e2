"""Velocity commands: ``Twist`` or ``TwistStamped`` (:func:`twist_type`), built and read.

:func:`read_twist` rejects a non-finite command with
:class:`~dlgp_cbf_ros.nodes.input_checks.InputRejected`.
"""

import math

from geometry_msgs.msg import Twist, TwistStamped

from dlgp_cbf_ros.nodes.input_checks import InputRejected


def twist_type(stamped):
    """Return ``TwistStamped`` if ``stamped`` else ``Twist``."""
    return TwistStamped if stamped else Twist


def make_twist(linear, angular, stamped, stamp=None, frame_id='base_footprint'):
    """Build a planar velocity command, stamped or not (REP-103: x forward, z up)."""
    twist = Twist()
    twist.linear.x = float(linear)
    twist.angular.z = float(angular)
    if not stamped:
        return twist
    msg = TwistStamped()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.twist = twist
    return msg


def read_twist(msg):
    """Return ``(v, w)`` of a ``Twist`` or ``TwistStamped``.

    Raises
    ------
    InputRejected
        ``non_finite`` if a component is NaN or infinite (a ValueError).
    """
    twist = msg.twist if isinstance(msg, TwistStamped) else msg
    linear, angular = twist.linear.x, twist.angular.z
    if not (math.isfinite(linear) and math.isfinite(angular)):
        raise InputRejected('non_finite', f'non-finite velocity command (v={linear}, '
                            f'w={angular})')
    return linear, angular

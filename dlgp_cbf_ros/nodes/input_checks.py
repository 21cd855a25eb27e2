"""Validation of incoming messages: input limits, :class:`InputRejected` and the checks.

A message that fails a check raises :class:`InputRejected` with a reason, and the node drops it
and counts it under that reason (:class:`DropCounter`, on ``diagnostics``). Also here: the limits
(largest coordinate, speed, cloud, ...), the order of input stamps (:class:`StampOrder`, clock
resets) and the checked readers :func:`stamp_seconds` and :func:`odometry_pose`.
"""

from collections import Counter

import numpy as np

from dlgp_cbf_ros.nodes.messages import stamp_to_sec, yaw_of

# Largest coordinate accepted in odom [m]: float32 cell coordinates keep a resolution below 1 cm
# up to 100 km, beyond it positions are garbage for a local planner.
MAX_COORDINATE = 1e5
# Largest speed accepted for a robot or an obstacle [m/s], and acceleration [m/s^2].
MAX_SPEED = 1e3
MAX_ACCELERATION = 1e4
# Largest accepted |q|^2 - 1 of an orientation quaternion (tf2's test for a normalised one).
QUATERNION_TOLERANCE = 0.01
# Largest PointCloud2 accepted (points); the stack's clouds hold at most a grid's cells.
MAX_CLOUD_POINTS = 200_000
# A stamp more than this before the newest stamp of its topic is a clock reset [s].
CLOCK_RESET_JUMP = 1.0
# The REP-105 world frames (a sensor frame is none of them).
WORLD_FRAMES = ('earth', 'map', 'odom')
# Frame of every world-frame input of the controller (odometry, constraint, tracks, map, goal).
WORLD_FRAME = 'odom'

IN_ORDER = 'in_order'
CLOCK_RESET = 'clock_reset'


class InputRejected(ValueError):
    """A message failed validation; it is dropped and counted under ``reason``.

    Parameters
    ----------
    reason : str
        Short name of the check that failed (``non_finite``, ``wrong_frame``, ...): the key of
        the drop counter on ``diagnostics``.
    detail : str
        What was wrong, for the log and the diagnostics message.
    """

    def __init__(self, reason, detail):
        super().__init__(detail)
        self.reason = reason


class DropCounter:
    """Dropped messages of a node by topic and reason, and the clock resets it went through.

    Attributes
    ----------
    counts : collections.Counter
        ``(topic, reason) -> messages dropped``.
    clock_resets : int
        Times the stamps of an input jumped back
        (:meth:`dlgp_cbf_ros.nodes.managed.ManagedNode.accept_stamp`).
    """

    def __init__(self):
        self.counts = Counter()
        self.clock_resets = 0

    def count(self, topic, reason):
        """Count one dropped message of ``topic``."""
        self.counts[(topic, reason)] += 1

    @property
    def total(self):
        """Messages dropped, all topics and reasons."""
        return sum(self.counts.values())

    def values(self):
        """Return the diagnostics key/values.

        ``dropped`` (total), ``clock_resets`` and one ``dropped:<topic>:<reason>`` per reason
        that occurred.
        """
        values = {'dropped': self.total, 'clock_resets': self.clock_resets}
        values.update({f'dropped:{topic}:{reason}': count
                       for (topic, reason), count in sorted(self.counts.items())})
        return values


class StampOrder:
    """Order of the stamps of each input topic of a node.

    Parameters
    ----------
    reset_jump : float
        A stamp more than this before the newest of its topic is a clock reset [s]; a stamp
        not after the newest but within this is out of order.
    """

    def __init__(self, reset_jump=CLOCK_RESET_JUMP):
        self.reset_jump = reset_jump
        self.newest = {}

    def forget(self):
        """Forget every stamp (activation, clock reset)."""
        self.newest.clear()

    def check(self, topic, stamp, allow_repeat=True):
        """Classify ``stamp`` [s] of a new message of ``topic`` and remember it.

        Parameters
        ----------
        topic : str
        stamp : float
        allow_repeat : bool
            Whether the newest stamp may come again (the same instant: a pose or a pairing
            entry is replaced); false: a repeated stamp is out of order.

        Returns
        -------
        str
            ``IN_ORDER`` (not before the newest of the topic, or the first), or
            ``CLOCK_RESET`` (more than ``reset_jump`` before it: every topic's stamps are
            forgotten and this one starts the new timeline).

        Raises
        ------
        InputRejected
            ``out_of_order``: before the newest stamp of the topic (or equal to it, without
            ``allow_repeat``), within ``reset_jump``.
        """
        newest = self.newest.get(topic)
        result = IN_ORDER
        if newest is not None and (stamp < newest or (stamp == newest and not allow_repeat)):
            if newest - stamp <= self.reset_jump:
                raise InputRejected('out_of_order', f'out-of-order {topic}: stamp {stamp!r} s '
                                    f'is not after the newest {newest!r} s')
            self.forget()
            result = CLOCK_RESET
        self.newest[topic] = stamp
        return result


def stamp_seconds(stamp):
    """Return a ``builtin_interfaces/Time`` in seconds after checking it is a valid time.

    Raises
    ------
    InputRejected
        ``bad_stamp`` if ``nanosec`` is 1e9 or more or ``sec`` is negative.
    """
    if stamp.sec < 0 or stamp.nanosec >= 1_000_000_000:
        raise InputRejected('bad_stamp', f'invalid stamp sec={stamp.sec}, '
                            f'nanosec={stamp.nanosec}')
    return stamp_to_sec(stamp)


def check_frame(frame_id, expected, what):
    """Accept ``frame_id`` if it is empty or ``expected``; else raise ``wrong_frame``."""
    if frame_id not in ('', expected):
        raise InputRejected('wrong_frame', f'{what} in frame {frame_id!r}, need {expected!r}')


def check_values(values, what, limit=None):
    """Check that every entry of ``values`` is finite (and, with ``limit``, |entry| <= limit).

    Raises
    ------
    InputRejected
        ``non_finite`` or ``out_of_range``.
    """
    with np.errstate(invalid='ignore'):     # a signalling NaN (garbage bytes) becomes a NaN
        values = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(values)):
        raise InputRejected('non_finite', f'NaN or infinite {what}')
    if limit is not None and values.size and np.max(np.abs(values)) > limit:
        raise InputRejected('out_of_range', f'{what} beyond +-{limit:g}')
    return values


def odometry_pose(msg, world_frame=None):
    """Return the planar pose ``(x, y, yaw)`` [m, m, rad] of a ``nav_msgs/Odometry``.

    Parameters
    ----------
    msg : nav_msgs.msg.Odometry
    world_frame : str, optional
        Frame the pose must be given in (an empty frame_id is accepted); None: any.

    Raises
    ------
    InputRejected
        ``wrong_frame``, ``non_finite`` (position or quaternion), ``out_of_range`` (position
        beyond :data:`MAX_COORDINATE`) or ``bad_quaternion`` (|q|^2 further than
        :data:`QUATERNION_TOLERANCE` from 1).
    """
    if world_frame is not None:
        check_frame(msg.header.frame_id, world_frame, 'odometry')
    pose = msg.pose.pose
    position = check_values([pose.position.x, pose.position.y, pose.position.z],
                            'odometry position', MAX_COORDINATE)
    q = pose.orientation
    norm_sq = float(np.sum(check_values([q.x, q.y, q.z, q.w], 'odometry orientation') ** 2))
    if abs(norm_sq - 1.0) > QUATERNION_TOLERANCE:
        raise InputRejected('bad_quaternion', f'odometry quaternion has |q|^2 = {norm_sq:g}, '
                            'not 1')
    return np.array([position[0], position[1], yaw_of(q)])


def odometry_speed(msg):
    """Return the forward speed [m/s] of a ``nav_msgs/Odometry``, negative reversing.

    REP-105: ``twist`` is given in the child frame, so ``linear.x`` is along the heading.

    Raises
    ------
    InputRejected
        ``non_finite``, or ``out_of_range`` beyond :data:`MAX_SPEED`.
    """
    return float(check_values([msg.twist.twist.linear.x], 'odometry speed', MAX_SPEED)[0])

"""Write serialized ROS 2 messages into a rosbag2 (MCAP storage) from a thread of its own.

The bag is written with `rosbags <https://gitlab.com/ternaris/rosbags>`_ (pure Python): a
rosbag2 directory holding ``<name>.mcap`` and ``metadata.yaml`` (rosbag2 metadata version 9, as
ROS 2 Jazzy writes it), which ``ros2 bag info`` / ``ros2 bag play`` and Foxglove open. The
message definitions come from rosbags' ROS 2 Jazzy type store, whose type hashes equal those of
the installed Jazzy message packages (checked by the tests).

:class:`BagWriter` keeps the recording off the caller's loop: :meth:`BagWriter.put` only appends
the message's CDR bytes and its send time to a queue; a writer thread gives each message its log
time and writes it. Log time is simulation time: the value of the newest ``clock`` message sent
before the message was (0 before the first one), so a bag of a lockstep episode plays back at
the episode's own pace, and a message keeps the step it was sent in even when the recorder took
it after the next step's clock. MCAP chunks are compressed with zstd (chunk compression: readers
decompress transparently).

This module does not import rclpy: the subscriptions that feed it live in
:class:`dlgp_cbf_ros.recorder.BagRecorder`.
"""

from bisect import bisect_right
from dataclasses import dataclass
from pathlib import Path
import queue
import shutil
import threading

from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                QosReliability, QosTime)
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
CLOCK_TOPIC = 'clock'
CLOCK_TYPE = 'rosgraph_msgs/msg/Clock'
# rosbag2 metadata version written by ROS 2 Jazzy.
METADATA_VERSION = 9
_STOP = object()


class BagError(Exception):
    """The bag could not be opened or written."""


@dataclass(frozen=True)
class BagTopic:
    """One topic to record.

    Attributes
    ----------
    name : str
        Topic name relative to the recording node (``'scan'``, ``'sim/state'``); the bag stores
        it absolute (``'/scan'``).
    msgtype : str
        ROS 2 type name, e.g. ``'sensor_msgs/msg/LaserScan'``.
    latched : bool
        The publisher is transient local (maps, stage outputs, episode state): subscribe
        transient local so that messages sent before the subscription matched are recorded too.
    """

    name: str
    msgtype: str
    latched: bool = False


def stack_topics(points=False, stamped_cmd=False, stamped_cmd_in=False):
    """Return every topic of the stack that :mod:`dlgp_cbf_ros.launch_all` records.

    Parameters
    ----------
    points : bool
        Also the simulator's 3-D cloud ``points`` (large: about 30k points a scan for a VLP-16).
    stamped_cmd, stamped_cmd_in : bool
        ``cmd_vel`` / ``cmd_vel_in`` are ``TwistStamped`` rather than ``Twist`` (the
        controller's parameters of the same names).

    Returns
    -------
    tuple of BagTopic
        Topics whose publisher is optional (``points`` aside) are included: ``barrier/field``,
        ``cmd_vel_in`` and ``goal_pose`` are recorded when something publishes them.
    """
    def twist(stamped):
        return 'geometry_msgs/msg/TwistStamped' if stamped else 'geometry_msgs/msg/Twist'
    topics = [
        BagTopic(CLOCK_TOPIC, CLOCK_TYPE),
        BagTopic('odom', 'nav_msgs/msg/Odometry'),
        BagTopic('scan', 'sensor_msgs/msg/LaserScan'),
        BagTopic('sim/obstacles', 'visualization_msgs/msg/MarkerArray'),
        BagTopic('sim/state', 'diagnostic_msgs/msg/DiagnosticStatus'),
        BagTopic('sim/episode', 'diagnostic_msgs/msg/DiagnosticStatus', latched=True),
        BagTopic('obstacle_grid', 'nav_msgs/msg/OccupancyGrid', latched=True),
        BagTopic('obstacle_memory', 'nav_msgs/msg/OccupancyGrid', latched=True),
        BagTopic('obstacle_cells', 'sensor_msgs/msg/PointCloud2', latched=True),
        BagTopic('tracked_obstacles', 'sensor_msgs/msg/PointCloud2', latched=True),
        BagTopic('tracked_obstacles/markers', 'visualization_msgs/msg/MarkerArray'),
        BagTopic('barrier/constraint', 'sensor_msgs/msg/PointCloud2', latched=True),
        BagTopic('barrier/field', 'nav_msgs/msg/OccupancyGrid', latched=True),
        BagTopic('cmd_vel', twist(stamped_cmd)),
        BagTopic('cmd_vel_in', twist(stamped_cmd_in)),
        BagTopic('goal_pose', 'geometry_msgs/msg/PoseStamped'),
        BagTopic('controller/status', 'diagnostic_msgs/msg/DiagnosticStatus'),
        BagTopic('diagnostics', 'diagnostic_msgs/msg/DiagnosticArray'),
    ]
    if points:
        topics.insert(3, BagTopic('points', 'sensor_msgs/msg/PointCloud2'))
    return tuple(topics)


def offered_qos(profile):
    """Convert a publisher's QoS as the ROS graph reports it into rosbags' form.

    Parameters
    ----------
    profile : rclpy.qos.QoSProfile
        Or any object with its attributes: policies with a ``name`` (``KEEP_LAST``,
        ``RELIABLE``, ...), an int ``depth`` and durations with ``nanoseconds``.

    Returns
    -------
    rosbags.interfaces.Qos
        For the bag's ``offered_qos_profiles`` (``ros2 bag play`` republishes with it).
    """
    def duration(value):
        return QosTime(*divmod(int(value.nanoseconds), 1_000_000_000))
    return Qos(history=QosHistory[profile.history.name], depth=int(profile.depth),
               reliability=QosReliability[profile.reliability.name],
               durability=QosDurability[profile.durability.name],
               deadline=duration(profile.deadline), lifespan=duration(profile.lifespan),
               liveliness=QosLiveliness[profile.liveliness.name],
               liveliness_lease_duration=duration(profile.liveliness_lease_duration),
               avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def clock_nanoseconds(data):
    """Time carried by a serialized ``rosgraph_msgs/msg/Clock`` message [ns]."""
    clock = TYPESTORE.deserialize_cdr(bytes(data), CLOCK_TYPE).clock
    return clock.sec * 1_000_000_000 + clock.nanosec


def _remove_old_bag(path):
    """Delete an earlier bag at ``path``; BagError if ``path`` holds anything else."""
    if not path.exists():
        return
    if not path.is_dir() or any(
            entry.name != 'metadata.yaml' and entry.suffix != '.mcap'
            for entry in path.iterdir()):
        raise BagError(f'{path} exists and is not a bag directory (only metadata.yaml and '
                       '*.mcap): not replacing it')
    shutil.rmtree(path)


class BagWriter:
    """Write messages handed over by :meth:`put` into a rosbag2 directory, on a writer thread.

    Parameters
    ----------
    path : str or pathlib.Path
        Bag directory to create; it gets ``<name>.mcap`` and ``metadata.yaml``. An earlier bag
        there (a directory holding only those files) is replaced.
    topics : sequence of BagTopic
        The topics :meth:`put` may be given. A topic's connection is added to the bag with its
        first message, so topics that got no message are not in the bag.

    Raises
    ------
    BagError
        ``path`` holds something other than a bag, or the bag cannot be created.
    """

    def __init__(self, path, topics):
        self.path = Path(path)
        self.topics = {topic.name: topic for topic in topics}
        # Messages handed to put() and messages written, by topic.
        self.queued = dict.fromkeys(self.topics, 0)
        self.written = dict.fromkeys(self.topics, 0)
        _remove_old_bag(self.path)
        try:
            self._writer = Writer(self.path, version=METADATA_VERSION,
                                  storage_plugin=StoragePlugin.MCAP)
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
            self._writer.open()
        except Exception as error:
            raise BagError(f'cannot create the bag {self.path}: {error}') from error
        self._connections = {}
        self._offered = {}
        self._queue = queue.SimpleQueue()
        self._error = None
        self._closed = False
        self._thread = threading.Thread(target=self._run, name='bag-writer', daemon=True)
        self._thread.start()

    def put(self, topic, data, sent_ns, offered=()):
        """Queue one serialized message of ``topic`` for writing (returns at once).

        Parameters
        ----------
        topic : str
            One of the writer's topic names.
        data : bytes
            The message in CDR, as an rclpy subscription with ``raw=True`` delivers it.
        sent_ns : int
            When it was sent, on one clock for every topic [ns] (the DDS source timestamp,
            ``source_timestamp`` of rclpy's message info); ``clock`` messages must be put in
            the order they were sent.
        offered : sequence of rosbags.interfaces.Qos
            The publishers' QoS (:func:`offered_qos`); read with the topic's first message
            only.
        """
        if topic not in self.topics:
            raise KeyError(f'topic {topic!r} is not one this bag records')
        if self._error is not None:
            raise self._failure()
        if self._closed:
            raise BagError(f'the bag {self.path} is closed')
        self.queued[topic] += 1
        self._queue.put((topic, data, sent_ns, tuple(offered)))

    def close(self):
        """Write what is queued, close the bag (writes metadata.yaml) and stop the thread.

        Returns
        -------
        dict
            {topic name: messages written}, every topic of the writer (0 if none).

        Raises
        ------
        BagError
            Writing failed (the bag may be incomplete); :meth:`put` raises it too once the
            writer thread has failed.
        """
        if not self._closed:
            self._closed = True
            self._queue.put(_STOP)
            self._thread.join()
        if self._error is not None:
            raise self._failure()
        return dict(self.written)

    def _failure(self):
        error = BagError(f'writing the bag {self.path} failed: {self._error!r}')
        error.__cause__ = self._error
        return error

    def _run(self):
        clock_sent = []      # send times of the clock messages [ns], increasing
        clock_values = []    # their simulation times [ns]
        # Messages sent at or after the newest clock known: a clock sent before them may still
        # be in the queue, so they wait for the next clock (or the end).
        pending = []
        try:
            while (item := self._queue.get()) is not _STOP:
                topic, data, sent_ns, offered = item
                if offered:
                    self._offered.setdefault(topic, offered)
                if topic == CLOCK_TOPIC:
                    clock_sent.append(sent_ns)
                    clock_values.append(clock_nanoseconds(data))
                    waiting, pending = pending, []
                    for message in waiting:
                        if message[2] < sent_ns:
                            self._write(*message, clock_sent, clock_values)
                        else:
                            pending.append(message)
                    self._write(topic, data, sent_ns, clock_sent, clock_values)
                elif clock_sent and sent_ns < clock_sent[-1]:
                    self._write(topic, data, sent_ns, clock_sent, clock_values)
                else:
                    pending.append((topic, data, sent_ns))
            for message in pending:
                self._write(*message, clock_sent, clock_values)
            self._writer.close()
        except Exception as error:  # reported by close(); the thread must not die silently
            self._error = error
            self._writer.abort()

    def _write(self, topic, data, sent_ns, clock_sent, clock_values):
        newest_clock = bisect_right(clock_sent, sent_ns) - 1
        log_time = clock_values[newest_clock] if newest_clock >= 0 else 0
        connection = self._connections.get(topic)
        if connection is None:
            connection = self._writer.add_connection(
                '/' + topic, self.topics[topic].msgtype, typestore=TYPESTORE,
                offered_qos_profiles=self._offered.get(topic, ()))
            self._connections[topic] = connection
        self._writer.write(connection, log_time, data)
        self.written[topic] += 1

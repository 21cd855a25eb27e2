"""Nodes that record one simulated episode: trajectory rows, and optionally a rosbag2.

:class:`EpisodeRecorder` makes one row per simulator step (``sim/state``), completed by the
controller's status for the command computed at that step (``controller/status``) and by the
step's compute time: the wall time from the step's odometry arriving here to the command for it
arriving here. The simulator's first contact (``contact_*`` keys of ``sim/state``, sent from the
contact step on) goes into the ``contact_*`` columns of those rows.

:class:`BagRecorder` subscribes to the stack's topics with ``raw=True`` and hands the CDR bytes
to a :class:`dlgp_cbf_ros.bag.BagWriter`, which writes the bag on a thread of its own.
"""

from functools import partial
import importlib
import time

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from dlgp_cbf_ros.bag import offered_qos
from dlgp_cbf_ros.metrics import CONTACT_COLUMNS, TEXT_COLUMNS
from dlgp_cbf_ros.nodes.messages import read_status
from dlgp_cbf_ros.nodes.qos import LATCHED_QOS, RELIABLE_QOS, SENSOR_SUB_QOS

STATE_FIELDS = ('time', 'x', 'y', 'yaw', 'v', 'w', 'min_clearance', 'min_center_distance',
                'collided', 'speed_toward_obstacle') + CONTACT_COLUMNS
STATUS_FIELDS = {'h': 'h', 'dh_dt': 'dh_dt', 'slack': 'slack', 'deviation': 'deviation',
                 'v': 'cmd_v', 'w': 'cmd_w'}
PROGRESS_PERIOD_S = 5.0
# A controller status is filed in the row of its stamp, searched among this many newest rows,
# matched within this tolerance [s] (stamps are rounded to the nanosecond, steps are 0.1 s).
STATUS_ROW_SEARCH = 50
STAMP_TOLERANCE_S = 1e-6
BAG_NODE_NAME = 'bag_recorder'
# Reliable (every publisher of the stack is), deep enough that no message waiting to be taken
# is overwritten; transient local for latched topics, volatile for the others (a
# transient-local reader does not match a volatile writer).
BAG_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     history=HistoryPolicy.KEEP_LAST)
BAG_LATCHED_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                             history=HistoryPolicy.KEEP_LAST,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _number(text):
    if text in ('True', 'False'):
        return float(text == 'True')
    try:
        return float(text)
    except (TypeError, ValueError):
        return None


def _wall_clock(node_kwargs):
    """``node_kwargs`` with ``use_sim_time`` forced off, for nodes that never read ROS time.

    The recorders time with ``time.monotonic`` (or not at all); with sim time each would take
    every ``/clock`` message for nothing.
    """
    overrides = [*node_kwargs.get('parameter_overrides', ()),
                 Parameter('use_sim_time', Parameter.Type.BOOL, False)]
    return {**node_kwargs, 'parameter_overrides': overrides}


class EpisodeRecorder(Node):
    """Collect ``sim/state``, ``controller/status`` and command timing until the episode ends."""

    def __init__(self, method='', progress=True, stamped_cmd=False, **node_kwargs):
        super().__init__('episode_recorder', **_wall_clock(node_kwargs))
        self.method = method
        self.progress = progress
        self.rows = []
        # Statuses that came before the state of their step (between processes): stamp -> values.
        self._early_statuses = {}
        self.episode = 'running'
        self.episode_time = None
        self.state_wall_times = []
        self.lockstep_timeouts = 0
        self._odom_arrival = None
        self._started = time.monotonic()
        self._next_progress = 0.0
        self.create_subscription(DiagnosticStatus, 'sim/state', self._on_state, RELIABLE_QOS)
        self.create_subscription(DiagnosticStatus, 'sim/episode', self._on_episode, LATCHED_QOS)
        self.create_subscription(DiagnosticStatus, 'controller/status', self._on_status,
                                 RELIABLE_QOS)
        # Odometry and commands only time the step: taken serialized (raw), without the
        # conversion into Python messages (about 0.1 ms for an Odometry on this machine).
        self.create_subscription(Odometry, 'odom', self._on_odom, SENSOR_SUB_QOS, raw=True)
        self.create_subscription(TwistStamped if stamped_cmd else Twist, 'cmd_vel',
                                 self._on_command, RELIABLE_QOS, raw=True)

    @property
    def episode_wall_time(self):
        """Wall time between the first and the last simulator step [s] (start-up excluded)."""
        if len(self.state_wall_times) < 2:
            return None
        return self.state_wall_times[-1] - self.state_wall_times[0]

    @property
    def finished(self):
        """Whether the simulator declared the episode over."""
        return self.episode in ('goal_reached', 'collision', 'time_limit')

    def _on_state(self, msg):
        values = read_status(msg)
        row = {key: (values.get(key) if key in TEXT_COLUMNS else _number(values.get(key)))
               for key in STATE_FIELDS}
        row.update({'cmd_v': None, 'cmd_w': None, 'h': None, 'dh_dt': None, 'slack': None,
                    'deviation': None, 'status': None, 'step_compute_ms': None})
        self.lockstep_timeouts = int(_number(values.get('lockstep_timeouts')) or 0)
        self.rows.append(row)
        if row['time'] is not None:
            early = [stamp for stamp in self._early_statuses
                     if abs(stamp - row['time']) < STAMP_TOLERANCE_S]
            for stamp in early:
                self._fill_status(row, self._early_statuses.pop(stamp))
            # What is older than this row can no longer find one (the steps come in order).
            for stamp in [stamp for stamp in self._early_statuses if stamp < row['time']]:
                del self._early_statuses[stamp]
        self.state_wall_times.append(time.monotonic())
        if self.progress and row['time'] is not None and row['time'] >= self._next_progress:
            self._next_progress = row['time'] + PROGRESS_PERIOD_S
            elapsed = time.monotonic() - self._started
            speed = row['time'] / elapsed if elapsed > 0 else float('nan')
            print(f'[{self.method}] t={row["time"]:6.1f} s  x={row["x"]:6.2f} y={row["y"]:6.2f}'
                  f'  clearance={row["min_clearance"]:5.2f} m  ({speed:.1f}x real time)',
                  flush=True)

    def _on_episode(self, msg):
        self.episode = msg.message
        # The simulator resolves the end of an episode to its 0.01 s substep.
        self.episode_time = _number(read_status(msg).get('time'))

    def _pending_row(self, key):
        # The command for step k is computed after state k was published: fill the newest row.
        if self.rows and self.rows[-1][key] is None:
            return self.rows[-1]
        return None

    def _status_row(self, stamp):
        # Between processes the status of step k can come after the state of step k + 1: the
        # stamp (of the step's odometry, published with its state) names the row. A status
        # without one, or of no recent row, fills the newest row.
        if stamp is not None:
            for row in reversed(self.rows[-STATUS_ROW_SEARCH:]):
                if row['time'] is not None and abs(row['time'] - stamp) < STAMP_TOLERANCE_S:
                    return row if row['status'] is None else None
        return self._pending_row('status')

    def _on_status(self, msg):
        values = read_status(msg)
        stamp = _number(values.get('stamp'))
        if self._is_next_step(stamp) and len(self._early_statuses) < STATUS_ROW_SEARCH:
            # ... or before the state of step k: it waits for that row.
            self._early_statuses[stamp] = values
            return
        row = self._status_row(stamp)
        if row is not None:
            self._fill_status(row, values)

    def _is_next_step(self, stamp):
        """Whether ``stamp`` [s] is that of the step after the newest row (one step period on)."""
        times = [row['time'] for row in self.rows[-2:]]
        if stamp is None or len(times) < 2 or None in times:
            return False
        newest, period = times[1], times[1] - times[0]
        return newest + STAMP_TOLERANCE_S < stamp <= newest + period + STAMP_TOLERANCE_S

    @staticmethod
    def _fill_status(row, values):
        for source, target in STATUS_FIELDS.items():
            row[target] = _number(values.get(source))
        row['status'] = values.get('status')

    def _on_odom(self, msg):
        self._odom_arrival = time.monotonic()

    def _on_command(self, msg):
        row = self._pending_row('step_compute_ms')
        if row is not None and self._odom_arrival is not None:
            row['step_compute_ms'] = (time.monotonic() - self._odom_arrival) * 1e3


def message_class(msgtype):
    """Python class of a ROS 2 type name such as ``'nav_msgs/msg/Odometry'``."""
    package, interface, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.{interface}'), name)


class BagRecorder(Node):
    """Record the serialized messages of the writer's topics into its bag.

    Each message's bytes and DDS source timestamp go to
    :meth:`dlgp_cbf_ros.bag.BagWriter.put` (which counts them in ``writer.queued``); with the
    first message of a topic the node also reads its publishers' QoS from the ROS graph for
    the bag's ``offered_qos_profiles``. Messages are taken either by an executor spinning the
    node (a subscription callback per message) or, cheaper, by :meth:`take_waiting` called in
    a loop of the caller's own, without an executor.

    Parameters
    ----------
    writer : dlgp_cbf_ros.bag.BagWriter
        Open writer; every one of its topics is subscribed.
    """

    def __init__(self, writer, **node_kwargs):
        super().__init__(BAG_NODE_NAME, **_wall_clock(node_kwargs))
        self.writer = writer
        self._bag_subscriptions = [
            (topic.name, self.create_subscription(
                message_class(topic.msgtype), topic.name, partial(self._on_message, topic.name),
                BAG_LATCHED_QOS if topic.latched else BAG_QOS, raw=True))
            for topic in writer.topics.values()]

    def take_waiting(self):
        """Take and record every message waiting in the subscriptions; return how many.

        One executor round costs far more than a take, so a recording loop that only records
        (no callback runs) calls this instead of spinning the node.
        """
        taken = 0
        for topic, subscription in self._bag_subscriptions:
            with subscription.handle:
                while (message := subscription.handle.take_message(
                        subscription.msg_type, True)) is not None:
                    self._on_message(topic, *message)
                    taken += 1
        return taken

    def _on_message(self, topic, data, message_info):
        offered = ()
        if self.writer.queued[topic] == 0:
            offered = [offered_qos(info.qos_profile) for info in
                       self.get_publishers_info_by_topic(self.resolve_topic_name(topic))]
        self.writer.put(topic, data, message_info['source_timestamp'], offered)

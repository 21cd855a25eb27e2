"""Node that records one simulated episode into trajectory rows for the metrics and figures.

One row per simulator step (``sim/state``), completed by the controller's status for the command
computed at that step (``controller/status``) and by the step's compute time: the wall time from
the step's odometry arriving here to the command for it arriving here. The simulator's first
contact (``contact_*`` keys of ``sim/state``, sent from the contact step on) goes into the
``contact_*`` columns of those rows.
"""

import time

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node

from dlgp_cbf_ros.metrics import CONTACT_COLUMNS, TEXT_COLUMNS
from dlgp_cbf_ros.nodes.common import (LATCHED_QOS, RELIABLE_QOS, SENSOR_SUB_QOS, read_status)

STATE_FIELDS = ('time', 'x', 'y', 'yaw', 'v', 'w', 'min_clearance', 'min_center_distance',
                'collided', 'speed_toward_obstacle') + CONTACT_COLUMNS
STATUS_FIELDS = {'h': 'h', 'dh_dt': 'dh_dt', 'slack': 'slack', 'v': 'cmd_v', 'w': 'cmd_w'}
PROGRESS_PERIOD_S = 5.0


def _number(text):
    if text in ('True', 'False'):
        return float(text == 'True')
    try:
        return float(text)
    except (TypeError, ValueError):
        return None


class EpisodeRecorder(Node):
    """Collect ``sim/state``, ``controller/status`` and command timing until the episode ends."""

    def __init__(self, method='', progress=True, stamped_cmd=False, **node_kwargs):
        super().__init__('episode_recorder', **node_kwargs)
        self.method = method
        self.progress = progress
        self.rows = []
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
        self.create_subscription(Odometry, 'odom', self._on_odom, SENSOR_SUB_QOS)
        self.create_subscription(TwistStamped if stamped_cmd else Twist, 'cmd_vel',
                                 self._on_command, RELIABLE_QOS)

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
                    'status': None, 'step_compute_ms': None})
        self.lockstep_timeouts = int(_number(values.get('lockstep_timeouts')) or 0)
        self.rows.append(row)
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

    def _on_status(self, msg):
        row = self._pending_row('status')
        if row is None:
            return
        values = read_status(msg)
        for source, target in STATUS_FIELDS.items():
            row[target] = _number(values.get(source))
        row['status'] = values.get('status')

    def _on_odom(self, msg):
        self._odom_arrival = time.monotonic()

    def _on_command(self, msg):
        row = self._pending_row('step_compute_ms')
        if row is not None and self._odom_arrival is not None:
            row['step_compute_ms'] = (time.monotonic() - self._odom_arrival) * 1e3

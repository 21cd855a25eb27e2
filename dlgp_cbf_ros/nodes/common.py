"""Shared node plumbing: parameter tables, lifecycle base, QoS, message conversions, ``main``.

Every node describes its parameters once, as a tuple of :class:`ParamSpec`; the same table declares
them (with ``ParameterDescriptor`` ranges), prints ``--help`` and feeds the README tables. The
perception, barrier and controller nodes are lifecycle nodes built on :class:`ManagedNode`.
"""

import math
import sys
import time
import traceback
from dataclasses import dataclass

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import Quaternion, Twist, TwistStamped
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)
from sensor_msgs.msg import PointCloud2, PointField

# REP-2003: drivers publish with the default (reliable) profile, consumers of sensor streams
# subscribe best-effort so that they accept both reliable and best-effort publishers.
SENSOR_PUB_QOS = QoSProfile(depth=10)
SENSOR_SUB_QOS = qos_profile_sensor_data
# Stage outputs (grid, constraint, commands) must not be dropped: reliable, shallow queue.
RELIABLE_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                          history=HistoryPolicy.KEEP_LAST)

# Stage-to-stage topics of this stack (obstacle_cells, tracked_obstacles, barrier/constraint):
# reliable and transient local, so that a reader that matches its writer late (discovery between
# processes can take seconds) still receives the message it missed; in lockstep every stage
# waits for that message.
STAGE_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       history=HistoryPolicy.KEEP_LAST,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)


def sensor_qos(sync_mode):
    """Return the QoS for subscribing to ``scan`` / ``odom`` under ``sync_mode``.

    ``latest`` (robots) uses sensor-data QoS (REP-2003). ``exact`` (lockstep simulation) must not
    lose a single message, since every stage waits for the stamp it pairs on: it subscribes
    reliably, which the simulator's default-QoS publishers honour.
    """
    return RELIABLE_QOS if sync_mode == 'exact' else SENSOR_SUB_QOS


# REP-2003 maps: reliable + transient local so a late subscriber (RViz) gets the last one.
MAP_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Latched state such as the episode outcome.
LATCHED_QOS = MAP_QOS


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter: name, default, description, optional inclusive range and unit."""

    name: str
    default: object
    description: str
    low: float = None
    high: float = None
    choices: tuple = ()
    unit: str = ''

    def descriptor(self):
        """Build the ``ParameterDescriptor`` (with a range when one is given)."""
        text = self.description + (f' [{self.unit}]' if self.unit else '')
        if self.choices:
            text += ' (one of: ' + ', '.join(str(c) for c in self.choices) + ')'
        descriptor = ParameterDescriptor(description=text)
        if self.low is not None and self.high is not None and not isinstance(self.default, bool):
            if isinstance(self.default, int):
                descriptor.integer_range = [
                    IntegerRange(from_value=int(self.low), to_value=int(self.high), step=1)]
            elif isinstance(self.default, float):
                descriptor.floating_point_range = [
                    FloatingPointRange(from_value=float(self.low), to_value=float(self.high),
                                       step=0.0)]
        return descriptor


class Params:
    """Read-only attribute view of declared parameter values."""

    def __init__(self, values):
        self.__dict__.update(values)

    def as_dict(self):
        """Return the values as a plain dict."""
        return dict(self.__dict__)


def declare_specs(node, specs):
    """Declare every spec on ``node`` with its descriptor (rclpy enforces the number ranges)."""
    for spec in specs:
        node.declare_parameter(spec.name, spec.default, spec.descriptor())


def read_parameters(node, specs):
    """Return the current values of the declared ``specs``.

    Raises
    ------
    ValueError
        If a string parameter is not one of its ``choices``.
    """
    values = {}
    for spec in specs:
        value = node.get_parameter(spec.name).value
        if spec.choices and value not in spec.choices:
            raise ValueError(f'parameter {spec.name}={value!r} must be one of {spec.choices}')
        values[spec.name] = value
    return Params(values)


def declare_parameters(node, specs):
    """Declare every spec on ``node`` and return the resulting values (see read_parameters)."""
    declare_specs(node, specs)
    return read_parameters(node, specs)


def format_parameter_table(specs):
    """Render specs as a Markdown table (used by ``--help`` and the README)."""
    lines = ['| parameter | default | range | unit | meaning |', '|---|---|---|---|---|']
    for spec in specs:
        if spec.choices:
            allowed = ' / '.join(str(c) for c in spec.choices)
        elif spec.low is not None:
            allowed = f'[{spec.low}, {spec.high}]'
        else:
            allowed = ''
        lines.append(f'| `{spec.name}` | `{spec.default!r}` | {allowed} | {spec.unit} | '
                     f'{spec.description} |')
    return '\n'.join(lines)


# --- managed (lifecycle) nodes ----------------------------------------------------------------

# Declared by every ManagedNode besides its own table; listed by --help after that table.
MANAGED_PARAMETERS = (
    ParamSpec('autostart', True, 'configure and activate at start (false: stay unconfigured '
              'until a lifecycle transition is requested, e.g. by a lifecycle manager)'),
)


class ManagedNode(LifecycleNode):
    """Lifecycle node of this stack, in the manner of Nav2's servers.

    The parameters are declared at construction and read at every configure, so a configure
    that failed on a bad value can be retried after ``ros2 param set``. The ROS interfaces
    live from configure to cleanup: publishers are lifecycle publishers (silent unless
    active), subscription callbacks run only while active (other messages are dropped) and
    timers tick only while active (restarted from zero at every activation).

    A subclass passes its name and parameter table to ``__init__`` and implements
    ``build(params)`` (core objects and interfaces, made with the ``create_managed_*``
    methods; raises ValueError on inconsistent parameters) and ``reset_inputs()`` (called at
    every activation: forget what arrived before). It may override ``stop_outputs()``, called
    while the publishers are still enabled when the node leaves the active state.

    With ``autostart`` (default) the constructor configures and activates the node and
    raises the error of a failed configure, as an unmanaged node would.

    Attributes
    ----------
    params : Params
        Parameter values read by the last configure.
    is_active : bool
        Whether the node is in the active state.
    configure_failure : Exception or None
        Why the last configure failed (None after a successful one).
    """

    def __init__(self, node_name, specs, **node_kwargs):
        super().__init__(node_name, **node_kwargs)
        self.specs = tuple(specs)
        self.params = None
        self.is_active = False
        self.configure_failure = None
        self._managed_publishers = []
        self._managed_subscriptions = []
        self._managed_timers = []
        declare_specs(self, self.specs + MANAGED_PARAMETERS)
        if read_parameters(self, MANAGED_PARAMETERS).autostart:
            if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                raise self.configure_failure
            if self.trigger_activate() != TransitionCallbackReturn.SUCCESS:
                raise RuntimeError(f'{node_name}: activation failed')

    # --- interfaces between configure and cleanup ------------------------------------------

    def create_managed_publisher(self, msg_type, topic, qos):
        """Create a lifecycle publisher (publishes only while active), destroyed at cleanup."""
        publisher = self.create_lifecycle_publisher(msg_type, topic, qos)
        self._managed_publishers.append(publisher)
        return publisher

    def create_managed_subscription(self, msg_type, topic, callback, qos):
        """Create a subscription whose ``callback`` runs only while active."""
        def while_active(msg):
            if self.is_active:
                callback(msg)
        subscription = self.create_subscription(msg_type, topic, while_active, qos)
        self._managed_subscriptions.append(subscription)
        return subscription

    def create_managed_timer(self, period, callback, clock=None):
        """Create a timer [s] that ticks only while active, one ``period`` after activation."""
        timer = self.create_timer(period, callback, clock=clock, autostart=False)
        self._managed_timers.append(timer)
        return timer

    def _destroy_interfaces(self):
        self.is_active = False
        for publisher in self._managed_publishers:
            self.destroy_lifecycle_publisher(publisher)
        for subscription in self._managed_subscriptions:
            self.destroy_subscription(subscription)
        for timer in self._managed_timers:
            self.destroy_timer(timer)
        self._managed_publishers, self._managed_subscriptions, self._managed_timers = [], [], []

    def _leave_active(self):
        self.stop_outputs()
        self.is_active = False
        for timer in self._managed_timers:
            timer.cancel()

    # --- hooks of the subclass -------------------------------------------------------------

    def build(self, params):
        """Build the core objects and the interfaces from ``params`` (subclass)."""
        raise NotImplementedError

    def reset_inputs(self):
        """Forget every input received before this activation (subclass)."""
        raise NotImplementedError

    def stop_outputs(self):
        """Leave the outputs in a safe state before the publishers are disabled (optional)."""

    # --- transitions -----------------------------------------------------------------------

    def on_configure(self, state):
        """Read the parameters and build; FAILURE (and nothing built) on a bad parameter."""
        try:
            self.params = read_parameters(self, self.specs)
            self.build(self.params)
        except Exception as error:  # reported as the transition's result, not raised
            self.configure_failure = error
            self._destroy_interfaces()
            if isinstance(error, ValueError):
                self.get_logger().error(f'configure failed: {error}')
                return TransitionCallbackReturn.FAILURE
            self.get_logger().error(f'configure failed: {error!r}\n{traceback.format_exc()}')
            return TransitionCallbackReturn.ERROR
        self.configure_failure = None
        return super().on_configure(state)

    def on_activate(self, state):
        """Forget earlier inputs, start the timers, process inputs and enable the publishers."""
        self.reset_inputs()
        for timer in self._managed_timers:
            timer.reset()
        self.is_active = True
        return super().on_activate(state)

    def on_deactivate(self, state):
        """Stop the outputs, the timers and input processing; disable the publishers."""
        self._leave_active()
        return super().on_deactivate(state)

    def on_cleanup(self, state):
        """Destroy the publishers, subscriptions and timers made by configure."""
        self._destroy_interfaces()
        return super().on_cleanup(state)

    def on_shutdown(self, state):
        """From any state: stop the outputs if active, then destroy the interfaces."""
        if state.label == 'active':
            self._leave_active()
        self._destroy_interfaces()
        return super().on_shutdown(state)

    def on_error(self, state):
        """Destroy the interfaces after a transition raised, and return to unconfigured."""
        self._destroy_interfaces()
        return super().on_error(state)


def run_node(node_factory, specs, description, args=None):
    """Run one node until shutdown, in the ros2/examples idiom.

    ``--help`` / ``-h`` (outside ``--ros-args``) prints the description and the parameter table
    and exits 0 without touching rclpy, so ``ros2 run dlgp_cbf_ros <exe> --help`` is cheap.

    Parameters
    ----------
    node_factory : callable
        Called with no arguments after ``rclpy.init``; returns the node.
    specs : sequence of ParamSpec
        The node's parameter table, for ``--help``.
    description : str
        One paragraph printed by ``--help``.
    args : list of str, optional
        Command line; defaults to ``sys.argv``.
    """
    argv = list(sys.argv if args is None else args)
    user_args = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    if '--help' in user_args or '-h' in user_args:
        print(description)
        print()
        print('Parameters (set with --ros-args -p name:=value or --params-file):')
        print(format_parameter_table(specs))
        return 0
    rclpy.init(args=argv)
    node = None
    try:
        node = node_factory()
        with SingleThreadedExecutor() as executor:
            executor.add_node(node)
            executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def spin_until(executor, condition, timeout=5.0, step=0.01):
    """Spin ``executor`` until ``condition()`` is true; return whether it became true in time.

    Parameters
    ----------
    executor : rclpy.executors.Executor
        Executor holding every node taking part.
    condition : callable
        Polled between callbacks.
    timeout : float
        Wall-clock limit [s].
    step : float
        Upper bound of one ``spin_once`` wait [s].
    """
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=step)
    return True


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


# --- point clouds with named scalar fields ----------------------------------------------------

_NP_TO_POINTFIELD = {
    np.dtype(np.float32): PointField.FLOAT32,
    np.dtype(np.float64): PointField.FLOAT64,
    np.dtype(np.int32): PointField.INT32,
    np.dtype(np.uint32): PointField.UINT32,
    np.dtype(np.uint16): PointField.UINT16,
    np.dtype(np.uint8): PointField.UINT8,
}
_POINTFIELD_TO_NP = {code: dtype for dtype, code in _NP_TO_POINTFIELD.items()}


def make_cloud(header, columns, dtype=np.float32):
    """Pack equal-length 1-D columns into an unorganised ``PointCloud2`` (height 1).

    Parameters
    ----------
    header : std_msgs.msg.Header
        Stamp and frame of the cloud.
    columns : dict of str to array_like
        Field name to values, in field order; all of length ``n``. A value that is already a
        numpy array of a supported dtype keeps that dtype, others are cast to ``dtype``.
    dtype : numpy dtype
        Default dtype for columns given as lists.

    Returns
    -------
    sensor_msgs.msg.PointCloud2
    """
    arrays = {}
    for name, values in columns.items():
        array = np.asarray(values)
        if array.dtype not in _NP_TO_POINTFIELD:
            array = array.astype(dtype)
        arrays[name] = array.reshape(-1)
    lengths = {len(a) for a in arrays.values()}
    if len(lengths) > 1:
        raise ValueError(f'cloud columns differ in length: {sorted(lengths)}')
    count = lengths.pop() if lengths else 0
    record = np.dtype([(name, array.dtype) for name, array in arrays.items()])
    packed = np.empty(count, dtype=record)
    for name, array in arrays.items():
        packed[name] = array
    msg = PointCloud2()
    msg.header = header
    msg.height = 1
    msg.width = count
    msg.fields = [PointField(name=name, offset=record.fields[name][1],
                             datatype=_NP_TO_POINTFIELD[array.dtype], count=1)
                  for name, array in arrays.items()]
    msg.is_bigendian = sys.byteorder != 'little'
    msg.point_step = record.itemsize
    msg.row_step = record.itemsize * count
    msg.is_dense = True
    msg.data = packed.tobytes()
    return msg


def read_cloud(msg, required=()):
    """Unpack a ``PointCloud2`` into a dict of 1-D numpy arrays, one per field.

    Raises
    ------
    ValueError
        If a field in ``required`` is missing, a field type is unsupported or the data length
        does not match ``width * height * point_step``.
    """
    names = [f.name for f in msg.fields]
    missing = [name for name in required if name not in names]
    if missing:
        raise ValueError(f'PointCloud2 lacks fields {missing} (has {names})')
    count = msg.width * msg.height
    if len(msg.data) != count * msg.point_step:
        raise ValueError(f'PointCloud2 data has {len(msg.data)} bytes, expected '
                         f'{count * msg.point_step}')
    formats, offsets = [], []
    for field in msg.fields:
        if field.datatype not in _POINTFIELD_TO_NP or field.count != 1:
            raise ValueError(f'unsupported PointCloud2 field {field.name!r}')
        dtype = _POINTFIELD_TO_NP[field.datatype]
        formats.append(dtype.newbyteorder('>' if msg.is_bigendian else '<'))
        offsets.append(field.offset)
    record = np.dtype({'names': names, 'formats': formats, 'offsets': offsets,
                       'itemsize': msg.point_step})
    packed = np.frombuffer(bytes(msg.data), dtype=record, count=count)
    return {name: packed[name].astype(packed[name].dtype.newbyteorder('='))
            for name in names}


# --- velocity commands ------------------------------------------------------------------------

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
    ValueError
        If a component is NaN or infinite.
    """
    twist = msg.twist if isinstance(msg, TwistStamped) else msg
    linear, angular = twist.linear.x, twist.angular.z
    if not (math.isfinite(linear) and math.isfinite(angular)):
        raise ValueError(f'non-finite velocity command (v={linear}, w={angular})')
    return linear, angular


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

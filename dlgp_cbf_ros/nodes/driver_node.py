"""Reckless driver node: scripted teleop commands on ``cmd_vel_in`` for the filter-mode controller.

Thin wrapper of :mod:`dlgp_cbf_ros.control.drivers`. It sends the driver's command for the
newest odometry stamp (sim time in simulation) once when the controller's ``cmd_vel_in`` reader
is matched, then one answer to every ``cmd_vel`` of the controller (for that command's stamp
when it is stamped): the controller filters it at its next step, so the command filtered at
step k + 1 is the driver's command at the time of step k. In lockstep the launcher sets the
controller's ``cmd_in_sync: answer``: each step waits for the answer to the previous command,
so which command a step filters does not depend on timing, in one process or several. It also
makes ``cmd_vel`` stamped: an unstamped command is answered for the newest odometry, and in
separate processes the next step's odometry can arrive before the command it follows.

Why an answer to the command, not a timer or an answer to each odometry message: a timer's
commands are not tied to steps, and an answer to odometry could only be paired with its step by
stamp, which plain ``Twist`` lacks; the step after a command takes the first ``cmd_vel_in``
after it, of either type. The answer is never early (step k + 1's odometry exists only after
the command of step k) and usually arrives before the next constraint, so a lockstep step
rarely waits. (Reading: the ``cmd_vel`` subscription is made before the odometry one, so that a
command and the next step's odometry waiting together are taken in that order.)
"""

from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from dlgp_cbf_ros.control.drivers import DRIVERS, make_driver
from dlgp_cbf_ros.nodes.managed import run_node
from dlgp_cbf_ros.nodes.messages import stamp_to_sec
from dlgp_cbf_ros.nodes.parameters import declare_parameters, ParamSpec
from dlgp_cbf_ros.nodes.qos import RELIABLE_QOS, sensor_qos
from dlgp_cbf_ros.nodes.twists import make_twist, twist_type

# How often the node checks whether the controller's cmd_vel_in reader is matched [s].
MATCH_POLL_PERIOD = 0.01

PARAMETERS = (
    ParamSpec('driver', 'straight', 'straight: full speed ahead; random_walk: seeded '
              'piecewise-constant teleop commands', choices=DRIVERS),
    ParamSpec('seed', 0, 'random_walk: seed of the commands', 0, 2 ** 31 - 1),
    ParamSpec('max_linear_speed', 0.22, 'largest v asked for (the launcher sets the preset '
              'value)', 0.01, 5.0, unit='m/s'),
    ParamSpec('max_angular_speed', 2.84, 'random_walk: largest turn rate asked for, either '
              'way (the launcher sets the preset value)', 0.01, 20.0, unit='rad/s'),
    ParamSpec('change_period', 1.0, 'random_walk: mean time between command changes (message '
              'time)', 0.01, 60.0, unit='s'),
    ParamSpec('stamped_cmd_in', False, 'publish cmd_vel_in as TwistStamped instead of Twist'),
    ParamSpec('stamped_cmd', False, "the controller's cmd_vel is TwistStamped instead of Twist"),
    ParamSpec('sync_mode', 'exact', 'exact: subscribe to odom reliably (lockstep: no step may '
              'go unanswered); latest: with sensor-data QoS', choices=('exact', 'latest')),
)

DESCRIPTION = __doc__.strip().splitlines()[0]


class DriverNode(Node):
    """Publish the driver's command on ``cmd_vel_in``: once matched, then per ``cmd_vel``."""

    def __init__(self, **node_kwargs):
        super().__init__('driver_node', **node_kwargs)
        self.params = declare_parameters(self, PARAMETERS)
        p = self.params
        self.driver = make_driver(p.driver, p.seed, p.max_linear_speed, p.max_angular_speed,
                                  p.change_period)
        self.command_publisher = self.create_publisher(twist_type(p.stamped_cmd_in),
                                                       'cmd_vel_in', RELIABLE_QOS)
        self.stamp = Time()  # newest odometry stamp (0 before the first)
        # First the commands, then odometry: the order in which waiting messages are taken.
        self.create_subscription(twist_type(p.stamped_cmd), 'cmd_vel', self.on_command,
                                 RELIABLE_QOS)
        self.create_subscription(Odometry, 'odom', self.on_odometry, sensor_qos(p.sync_mode))
        # The steady clock: sim time only starts with the simulator, after the first command.
        self.match_timer = self.create_timer(MATCH_POLL_PERIOD, self.send_first,
                                             clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.send_first()

    def send_first(self):
        """Send the first command as soon as a ``cmd_vel_in`` reader is matched."""
        if self.match_timer.is_canceled() or self.command_publisher.get_subscription_count() == 0:
            return
        self.match_timer.cancel()
        self.send()

    def on_odometry(self, msg):
        """Remember the stamp of the newest odometry."""
        self.stamp = msg.header.stamp

    def on_command(self, msg):
        """Answer the controller's command: the command it filters at its next step.

        A stamped command carries the stamp of the step it answered, which the answer is
        computed for; an unstamped one is answered for the newest odometry stamp.
        """
        self.send(msg.header.stamp if self.params.stamped_cmd else self.stamp)

    def send(self, stamp=None):
        """Publish the driver's command for ``stamp`` (default: the newest odometry's)."""
        stamp = self.stamp if stamp is None else stamp
        v, w = self.driver.command(stamp_to_sec(stamp))
        self.command_publisher.publish(make_twist(v, w, self.params.stamped_cmd_in, stamp))


def main(args=None):
    """Run the driver node (``--help`` lists the parameters)."""
    return run_node(DriverNode, PARAMETERS, DESCRIPTION, args=args)


if __name__ == '__main__':
    main()

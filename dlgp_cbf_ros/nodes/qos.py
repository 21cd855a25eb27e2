"""QoS profiles of the stack's topics, and :func:`sensor_qos` (the profile for a sensor input).

Sensor streams follow REP-2003 (reliable publishers, best-effort subscribers), stage-to-stage
topics are reliable and transient local, maps and latched state keep their last message for late
subscribers.
"""

from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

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

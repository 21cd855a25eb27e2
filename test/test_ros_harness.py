"""The test harness confines ROS traffic and refuses a run that would leave this machine."""

import os
from pathlib import Path
import subprocess
import sys

from std_msgs.msg import String

REPO = Path(__file__).resolve().parent.parent


def test_session_is_confined_to_localhost_and_a_private_domain():
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert 1 <= int(os.environ['ROS_DOMAIN_ID']) <= 100


def test_fixtures_deliver_a_message_between_two_nodes(make_node, executor, spin):
    talker, listener = make_node('talker'), make_node('listener')
    received = []
    listener.create_subscription(String, 'chatter', lambda msg: received.append(msg.data), 10)
    publisher = talker.create_publisher(String, 'chatter', 10)

    def delivered():
        publisher.publish(String(data='hello'))
        return bool(received)
    assert spin(executor, delivered, timeout=10.0)
    assert received[0] == 'hello'


def test_rclpy_test_without_localhost_discovery_is_refused_with_a_message():
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET')
    result = subprocess.run(
        [sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
         'test/test_ros_harness.py::test_fixtures_deliver_a_message_between_two_nodes'],
        cwd=REPO, env=env, capture_output=True, text=True, timeout=120)
    assert result.returncode != 0
    assert 'refusing to run rclpy tests' in result.stdout
    assert "'SUBNET'" in result.stdout


def test_domain_reservation_gives_distinct_ids_within_one_process():
    from dlgp_cbf_ros.domain import release_domain_id, reserve_domain_id
    first, second = reserve_domain_id(), reserve_domain_id()
    try:
        assert first != second
        assert str(first) != os.environ['ROS_DOMAIN_ID']
    finally:
        release_domain_id(first)
        release_domain_id(second)

"""Test harness: confine ROS traffic to this machine and a private domain; rclpy fixtures.

Importing this file (pytest does so before any test module) sets
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` if the caller left it unset and reserves a
``ROS_DOMAIN_ID`` of its own for the whole session, so concurrent test runs never hear each other.
An explicit non-LOCALHOST setting is refused: every rclpy fixture fails at once with the reason.
"""

import os
import signal

import pytest

from dlgp_cbf_ros.domain import reserve_domain_id
from dlgp_cbf_ros.sim.simulator import Simulator

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
if 'DLGP_TEST_DOMAIN_ID' not in os.environ:
    os.environ['DLGP_TEST_DOMAIN_ID'] = str(reserve_domain_id())
os.environ['ROS_DOMAIN_ID'] = os.environ['DLGP_TEST_DOMAIN_ID']

# A shell starts a background job (`make test &`, some CI runners) with SIGINT ignored, and a
# child inherits an ignored signal: every launch_all a test interrupts would then ignore the
# interrupt and run on. The tests interrupt their children as a user's Ctrl-C does.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

LOCALHOST_REFUSAL = (
    'refusing to run rclpy tests: ROS_AUTOMATIC_DISCOVERY_RANGE is {value!r}, not LOCALHOST. '
    'Tests must never send DDS traffic off this machine; unset it or set it to LOCALHOST.')


def require_localhost_discovery():
    """Fail the calling test unless ROS discovery is confined to this machine."""
    value = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')
    if value != 'LOCALHOST':
        pytest.fail(LOCALHOST_REFUSAL.format(value=value), pytrace=False)


@pytest.fixture
def ros_context():
    """Yield an initialised ``rclpy.Context`` private to one test, shut down afterwards."""
    require_localhost_discovery()
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        context.try_shutdown()


@pytest.fixture
def executor(ros_context):
    """Yield a ``SingleThreadedExecutor`` on the test's context; its nodes are destroyed after."""
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor(context=ros_context)
    try:
        yield executor
    finally:
        for node in list(executor.get_nodes()):
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()


@pytest.fixture
def make_node(ros_context, executor):
    """Return a factory that creates plain nodes on the test context (kwargs go to the node)."""
    import rclpy

    def factory(name, **kwargs):
        node = rclpy.create_node(name, context=ros_context, **kwargs)
        executor.add_node(node)
        return node
    return factory


@pytest.fixture
def spin():
    """Return :func:`dlgp_cbf_ros.nodes.managed.spin_until` (imported lazily: it needs rclpy)."""
    require_localhost_discovery()
    from dlgp_cbf_ros.nodes.managed import spin_until
    return spin_until


@pytest.fixture
def make_sim():
    """Build simulators with ``make(world, **kwargs)``; every one is closed after the test."""
    created = []

    def make(world, **kwargs):
        created.append(Simulator(world, **kwargs))
        return created[-1]
    yield make
    for sim in created:
        sim.close()

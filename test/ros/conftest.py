"""Fixtures of the ROS tests: the node as its own process, and a probe node to talk to it.

Each test run, and each of its pytest-xdist workers (SFM_TEST_WORKERS=N scripts/test), gets its own
ROS_DOMAIN_ID and keeps discovery on this machine, so that parallel or leftover processes
do not cross-talk. Waits are on events (a message, a
matched subscription, a service), bounded by generous timeouts, never on sleeps.
"""

import os
import zlib

import pytest


def _domain_id() -> int:
    """This process's ROS domain: 1-100, and a worker's differs from its run's others."""
    worker = os.environ.get('PYTEST_XDIST_WORKER')          # gw0, gw1, ...
    if worker is None:
        return 1 + os.getpid() % 100
    run = zlib.crc32(os.environ.get('PYTEST_XDIST_TESTRUNUID', '').encode())
    return 1 + (run % 25) * 4 + int(worker[2:]) % 4


# before rclpy is imported anywhere: this process and the node share the domain
os.environ['ROS_DOMAIN_ID'] = str(_domain_id())
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import rclpy  # noqa: E402

from rostest_support import (NodeProcess, Probe, start_ros2cli_build,  # noqa: E402
                             stop_ros2cli_build)


def pytest_collection_modifyitems(session, config, items):
    """Start the ros2 CLI's build now, and run its tests last.

    The build (1-3 min, once per clone) then runs beside the rest of the suite, whose
    ROS tests mostly wait on the middleware, instead of before its own tests. Its tests
    are every test that stands on the ``ros2`` fixture (test_ros2cli.py's, also
    test_lifecycle.py's and test_launch_supervised.py's), wherever its file sorts.
    """
    cli = [item for item in items if 'ros2' in getattr(item, 'fixturenames', ())]
    if not cli:
        return
    items[:] = [item for item in items if item not in cli] + cli
    start_ros2cli_build()


def pytest_sessionfinish(session, exitstatus):
    """A build still running when the session ends (an interrupted run) is stopped."""
    stop_ros2cli_build()


@pytest.fixture(scope='session')
def ros_context():
    rclpy.init()
    yield
    rclpy.try_shutdown()


@pytest.fixture(scope='module')
def muscle_node(ros_context):
    """The node in namespace /muscle, shared by a module's tests; must exit cleanly."""
    node = NodeProcess('/muscle')
    yield node
    code, output = node.stop()
    assert code == 0, f'muscle_node exited with {code}:\n{output}'


@pytest.fixture(scope='session')
def shared_probe(ros_context):
    """One probe node for the run, its service clients kept.

    A new participant waits for discovery, a new endpoint of a known one does not: a
    service request sent before its reply path is matched waits for the middleware's
    3 s heartbeat.
    """
    node = Probe()
    yield node
    node.destroy_node()


@pytest.fixture
def probe(shared_probe):
    """The shared probe, with what a test adds to it (but its clients) removed after."""
    before = (set(shared_probe.subscriptions), set(shared_probe.publishers))
    yield shared_probe
    for subscription in set(shared_probe.subscriptions) - before[0]:
        shared_probe.destroy_subscription(subscription)
    for publisher in set(shared_probe.publishers) - before[1]:
        shared_probe.destroy_publisher(publisher)
    shared_probe.received.clear()

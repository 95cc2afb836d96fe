"""Session-wide test set-up: DDS on loopback and a ROS domain of this test run's own.

Set before anything imports rclpy, so in-process nodes and every child process (which inherits
the environment through stewart_sim.engines.procs.ros_environment) stay on 127.0.0.1 and never
cross-talk with another run on this machine.
"""
from __future__ import annotations

import os

import domain_coordinator
import pytest
from stewart_ros.discovery import with_discovery_profile

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
with_discovery_profile(os.environ)   # in-process nodes discover as the suite's processes do
_domain_ctx = domain_coordinator.domain_id()
os.environ['ROS_DOMAIN_ID'] = str(_domain_ctx.__enter__())


@pytest.fixture(scope='session')
def ros_domain_id() -> int:
    """Return the ROS_DOMAIN_ID this test session holds."""
    return int(os.environ['ROS_DOMAIN_ID'])


@pytest.fixture
def graph_env(ros_domain_id: int) -> dict[str, str]:
    """Environment for node processes started by a graph test."""
    from stewart_sim.engines.procs import ros_environment

    return ros_environment(domain_id=ros_domain_id)


@pytest.hookimpl(trylast=True)
def pytest_runtest_teardown(item: pytest.Item) -> None:
    """Fail the test that left this process on a realtime policy, and put it back.

    A node built in the test's own process may put the whole process on SCHED_FIFO
    (``stewart_ros.realtime``); left so, the rest of the suite would run, and start its node
    processes, at realtime priority on a two-core machine.
    """
    if os.sched_getscheduler(0) & ~os.SCHED_RESET_ON_FORK == os.SCHED_OTHER:
        return
    from stewart_ros.realtime import make_process_normal

    make_process_normal()
    pytest.fail(f'{item.nodeid} left the test process on a realtime scheduling policy '
                '(call stewart_ros.realtime.make_process_normal when done)', pytrace=False)


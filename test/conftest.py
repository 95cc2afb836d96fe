"""Session-wide test set-up: DDS on loopback and a ROS domain of this test run's own.

Set before anything imports rclpy, so in-process nodes and every child process (which inherits
the environment through stewart_sim.engines.procs.ros_environment) stay on 127.0.0.1 and never
cross-talk with another run on this machine.
"""
from __future__ import annotations

import os

import domain_coordinator
import pytest

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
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

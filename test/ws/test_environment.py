"""The loopback rule and domain handling of every process the project starts."""
from __future__ import annotations

import pytest

from stewart_sim.engines.procs import ros_environment


def test_defaults_to_localhost_discovery() -> None:
    env = ros_environment({'PATH': '/bin'}, domain_id=17)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert env['ROS_DOMAIN_ID'] == '17'


def test_respects_a_range_the_user_chose() -> None:
    env = ros_environment({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_DOMAIN_ID': '5'})
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'
    assert env['ROS_DOMAIN_ID'] == '5'


def test_rejects_an_invalid_domain() -> None:
    with pytest.raises(ValueError, match='ROS_DOMAIN_ID must be in'):
        ros_environment({}, domain_id=300)


def test_this_session_is_on_loopback(graph_env: dict[str, str], ros_domain_id: int) -> None:
    assert graph_env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert graph_env['ROS_DOMAIN_ID'] == str(ros_domain_id)
    assert 1 <= ros_domain_id <= 100  # domain_coordinator's private range

"""Graph tests: the controller as `ros2 run stewart_control controller` starts it."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from ament_index_python.packages import get_package_share_directory
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from stewart_ros import convert, topics
from stewart_interfaces.msg import ActuatorCurrents, LegState, PlatformMotion
from stewart_model import default_platform
from stewart_sim.engines.procs import start_node

pytestmark = pytest.mark.graph


def _installed_config() -> Path:
    return Path(get_package_share_directory('stewart_control')) / 'config' / 'controller.yaml'


def test_installed_params_file_lockstep_command(graph_env, tmp_path):
    proc = start_node('stewart_control', 'controller',
                      ['--ros-args', '--params-file', str(_installed_config()),
                       # this test node stands in for the plant (the default gate names it)
                       '-p', "wait_for_subscribers:=['/legs/currents=1']"],
                      env=graph_env, log_path=tmp_path / 'controller.log')
    ctx = Context()
    rclpy.init(context=ctx)
    node = Node('controller_graph_test', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    currents: list = []
    pub_legs = node.create_publisher(LegState, topics.TOPIC_LEG_STATE, topics.QOS_STREAM)
    pub_demand = node.create_publisher(PlatformMotion, topics.TOPIC_DEMAND, topics.QOS_STREAM)
    node.create_subscription(ActuatorCurrents, topics.TOPIC_CURRENTS, currents.append,
                             topics.QOS_STREAM)
    platform = default_platform()

    def spin_until(cond, timeout_s):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not cond():
            ex.spin_once(timeout_sec=0.01)
            assert proc.poll() is None, proc.log_tail()
        return cond()

    try:
        assert spin_until(lambda: pub_legs.get_subscription_count() >= 1
                          and pub_demand.get_subscription_count() >= 1
                          and node.count_publishers(topics.TOPIC_CURRENTS) >= 1,
                          30.0), proc.log_tail()
        for k in range(3):
            stamp_ns = k * 1_000_000
            pub_demand.publish(convert.motion_to_msg(stamp_ns, np.zeros(6), np.zeros(6),
                                                     np.zeros(6), platform.neutral_height_m))
            pub_legs.publish(convert.legs_to_msg(stamp_ns, platform.neutral_lengths_m,
                                                 np.zeros(6), np.zeros(6)))
            assert spin_until(lambda: len(currents) == k + 1, 10.0), proc.log_tail()
            assert currents[-1].step == k
        assert currents[-1].feedforward_model == 'enhanced'
        assert all(c > 0.0 for c in currents[-1].feedforward_a)   # carries the weight
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        assert proc.stop() in (0, -2), proc.log_tail()


def test_invalid_parameter_exits_non_zero_naming_it(graph_env, tmp_path):
    proc = start_node('stewart_control', 'controller',
                      ['--ros-args', '-p', 'feedforward_model:=magic'],
                      env=graph_env, log_path=tmp_path / 'controller.log')
    try:
        code = proc.popen.wait(30.0)
    finally:
        proc.stop()
    assert code != 0
    assert "feedforward_model: 'magic' is not valid" in proc.log_tail()

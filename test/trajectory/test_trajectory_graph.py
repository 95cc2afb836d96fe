"""Graph tests: the trajectory node as `ros2 run stewart_sim trajectory` starts it."""
from __future__ import annotations

import time
from pathlib import Path

import pytest
import rclpy
from ament_index_python.packages import get_package_share_directory
from builtin_interfaces.msg import Time
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from stewart_ros import topics
from stewart_ros.convert import ns_from_stamp
from stewart_interfaces.msg import PlatformMotion, TrajectoryStatus
from stewart_sim.engines.procs import start_node

pytestmark = pytest.mark.graph
STATUS_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _installed_config() -> Path:
    return Path(get_package_share_directory('stewart_sim')) / 'config' / 'trajectory.yaml'


def test_installed_params_file_lockstep_stream(graph_env, tmp_path):
    args = ['--ros-args', '--params-file', str(_installed_config()),
            '-p', 'use_sim_time:=true', '-p', 'start_delay_s:=0.0', '-p', 'final_hold_s:=0.0',
            # this test node stands in for the controller (the default gate names it)
            '-p', "wait_for_subscribers:=['/platform/demand=1']"]
    proc = start_node('stewart_sim', 'trajectory', args, env=graph_env,
                      log_path=tmp_path / 'trajectory.log')
    ctx = Context()
    rclpy.init(context=ctx)
    node = Node('trajectory_graph_test', context=ctx)
    demands, statuses = [], []
    pub = node.create_publisher(Clock, topics.TOPIC_CLOCK, topics.QOS_CLOCK)
    node.create_subscription(PlatformMotion, topics.TOPIC_DEMAND, demands.append,
                             topics.QOS_STREAM)
    node.create_subscription(TrajectoryStatus, topics.TOPIC_TRAJECTORY_STATUS, statuses.append,
                             STATUS_QOS)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)

    def spin_until(cond, timeout_s):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not cond():
            ex.spin_once(timeout_sec=0.01)
            assert proc.poll() is None, proc.log_tail()
        return cond()

    try:
        # the node's own /clock subscription and the demand topic both matched, status latched
        assert spin_until(lambda: pub.get_subscription_count() >= 2
                          and node.count_publishers(topics.TOPIC_DEMAND) >= 1
                          and statuses, 30.0), proc.log_tail()
        assert statuses[-1].state == TrajectoryStatus.STATE_WAITING
        assert statuses[-1].profile == 'heave_300mm'
        assert statuses[-1].duration_s == pytest.approx(6.0)
        # The start gate holds the first demand until its reader (this node) has matched, so
        # one tick is enough; the node publishes LOOKAHEAD_STEPS ahead of each tick.
        ahead = topics.LOOKAHEAD_STEPS
        pub.publish(Clock(clock=Time(sec=0, nanosec=0)))
        assert spin_until(lambda: len(demands) == ahead + 1, 10.0), proc.log_tail()
        for k in range(1, 51):
            n = len(demands)
            pub.publish(Clock(clock=Time(sec=0, nanosec=k * 1_000_000)))
            assert spin_until(lambda: len(demands) > n, 5.0), f'no demand after tick {k}'
        assert [ns_from_stamp(m.header.stamp) for m in demands] == [
            k * 1_000_000 for k in range(51 + ahead)]
        assert spin_until(lambda: statuses[-1].state == TrajectoryStatus.STATE_RUNNING, 5.0)
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        code = proc.stop()
    assert code == 0, proc.log_tail()


def test_bad_profile_name_exits_non_zero(graph_env, tmp_path):
    proc = start_node('stewart_sim', 'trajectory', ['--ros-args', '-p', 'profile:=bogus'],
                      env=graph_env, log_path=tmp_path / 'trajectory.log')
    try:
        proc.popen.wait(30)
    finally:
        proc.stop()
    assert proc.popen.returncode == 2
    assert "trajectory: invalid configuration: parameter profile: 'bogus' is not valid; " \
        "valid: one of 'heave_300mm', 'roll_13deg', 'sine', 'waypoints'" in proc.log_tail()

"""recorder: in-process node tests (private context) and graph tests (the `recorder` process)."""
from __future__ import annotations

import signal
from pathlib import Path
from typing import Callable, Iterator

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from stewart_ros.convert import legs_to_msg
from stewart_ros.topics import QOS_STATUS, TOPIC_LEG_STATE, TOPIC_PLANT_STATUS
from stewart_interfaces.msg import LegState, PlantStatus
from stewart_model.errors import ParameterError
from support.spin import spin_until
from stewart_sim import bags as B
from stewart_sim.bags.recorder_node import (DEFAULT_TOPICS, Recorder, parse_key_values,
                                            parse_topic_rates)

TIMEOUT_S = 15.0


def _spin_until(executor: SingleThreadedExecutor, cond: Callable[[], bool],
                timeout_s: float = TIMEOUT_S) -> bool:
    return spin_until(executor, cond, timeout_s, period_s=0.02)


@pytest.fixture
def context() -> Iterator[Context]:
    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def test_pure_parsers() -> None:
    assert parse_topic_rates(['/a=10', '', '/b = 2.5']) == {'/a': 10.0, '/b': 2.5}
    with pytest.raises(ParameterError, match="topic_max_rate_hz: rate of /a .* got 'x'"):
        parse_topic_rates(['/a=x'])
    with pytest.raises(ParameterError, match='>= 0'):
        parse_topic_rates(['/a=-1'])
    with pytest.raises(ParameterError, match="custom_data: expected 'key=value'"):
        parse_key_values(['novalue'], 'custom_data')
    # The loop, the monitors and the statuses; /clock repeats LegState's stamps, markers are
    # display only: neither costs a callback per step unless asked for.
    assert '/plant/markers' not in DEFAULT_TOPICS and '/clock' not in DEFAULT_TOPICS
    assert {'/legs/state', '/legs/currents', '/platform/demand'} <= set(DEFAULT_TOPICS)


def test_records_suite_and_discovered_topics(context: Context, tmp_path: Path) -> None:
    from std_msgs.msg import String

    bag = tmp_path / 'rec'
    rec = Recorder(context=context, parameter_overrides=[
        Parameter('output', value=str(bag)),
        Parameter('topics', value=[TOPIC_LEG_STATE, TOPIC_PLANT_STATUS, '/test/chatter']),
        Parameter('log_time', value='header'),
        Parameter('topic_max_rate_hz', value=['/legs/state=100']),
        Parameter('discovery_period_s', value=0.05),
        Parameter('custom_data', value=['stewart/neutral_height_m=1.0'])])
    pub_node = Node('bag_test_pub', context=context)
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(rec)
    ex.add_node(pub_node)
    try:
        # deep history: a reliable writer must not drop part of the 100-message burst
        legs = pub_node.create_publisher(LegState, TOPIC_LEG_STATE, QoSProfile(depth=1000))
        status = pub_node.create_publisher(PlantStatus, TOPIC_PLANT_STATUS, QOS_STATUS)
        best_effort = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
        chatter = pub_node.create_publisher(String, '/test/chatter', best_effort)
        assert _spin_until(ex, lambda: legs.get_subscription_count() >= 1
                           and status.get_subscription_count() >= 1
                           and chatter.get_subscription_count() >= 1)
        ps = PlantStatus()
        ps.header.stamp.sec = 7
        ps.watchdog_trips = 3
        status.publish(ps)
        sent = []
        for k in range(100):  # 1 kHz stamps, decimated to 100 Hz by header stamp
            msg = legs_to_msg(k * 1_000_000, [1.0 + k] * 6, [0.0] * 6, [float(k)] * 6)
            legs.publish(msg)
            sent.append(msg)
            if k % 10 == 0:
                ex.spin_once(timeout_sec=0.0)
        assert _spin_until(ex, lambda: rec.message_counts[TOPIC_LEG_STATE] >= 10
                           and rec.message_counts[TOPIC_PLANT_STATUS] >= 1)
        # best effort may drop a sample: publish until one is recorded (bounded)
        for _ in range(50):
            chatter.publish(String(data='hello'))
            if _spin_until(ex, lambda: rec.message_counts['/test/chatter'] >= 1, 0.1):
                break
        _spin_until(ex, lambda: False, 0.3)  # nothing more should arrive
        rec.close_bag()
    finally:
        ex.shutdown()
        rec.destroy_node()
        pub_node.destroy_node()

    topics = B.bag_topics(bag)
    assert topics[TOPIC_LEG_STATE].msgtype == 'stewart_interfaces/msg/LegState'
    assert topics['/test/chatter'].msgtype == 'std_msgs/msg/String'
    msgs = list(B.read_messages(bag, [TOPIC_LEG_STATE]))
    assert [m.log_time_ns for m in msgs] == [k * 1_000_000 for k in range(0, 100, 10)]
    assert [m.msg.force_n[0] for m in msgs] == [float(k) for k in range(0, 100, 10)]
    status_msgs = list(B.read_messages(bag, [TOPIC_PLANT_STATUS]))
    assert len(status_msgs) == 1 and status_msgs[0].msg.watchdog_trips == 3
    assert status_msgs[0].log_time_ns == 7_000_000_000  # header stamp as log time
    q_status = topics[TOPIC_PLANT_STATUS].offered_qos[0]
    assert q_status.durability.name == 'TRANSIENT_LOCAL' and q_status.reliability.name == \
        'RELIABLE'
    assert topics['/test/chatter'].offered_qos[0].reliability.name == 'BEST_EFFORT'
    assert B.bag_custom_data(bag) == {'stewart/neutral_height_m': '1.0'}


def test_parameter_validation(context: Context, tmp_path: Path) -> None:
    (tmp_path / 'exists').mkdir()
    with pytest.raises(ParameterError, match='output: .* exists already'):
        Recorder(context=context, parameter_overrides=[
            Parameter('output', value=str(tmp_path / 'exists'))])
    with pytest.raises(ParameterError, match="parameter log_time: 'wall' is not valid; "
                       "valid: one of 'receive', 'header'"):
        Recorder(context=context, parameter_overrides=[
            Parameter('output', value=str(tmp_path / 'a')), Parameter('log_time', value='wall')])
    with pytest.raises(ParameterError, match='not an absolute topic name'):
        Recorder(context=context, parameter_overrides=[
            Parameter('output', value=str(tmp_path / 'b')), Parameter('topics', value=['rel'])])
    rec = Recorder(context=context, parameter_overrides=[
        Parameter('output', value=str(tmp_path / 'c'))])
    try:
        res = rec.set_parameters([Parameter('topic_max_rate_hz', value=['/legs/state=abc'])])
        assert not res[0].successful and 'rate of /legs/state' in res[0].reason
        res = rec.set_parameters([Parameter('max_rate_hz', value=-1.0)])
        assert not res[0].successful
        assert rec.set_parameters([Parameter('max_rate_hz', value=50.0)])[0].successful
        assert rec.config.max_rate_hz == 50.0
        res = rec.set_parameters([Parameter('chunk_size_bytes', value=4096)])
        assert not res[0].successful  # read-only
    finally:
        rec.destroy_node()
    assert (tmp_path / 'c' / 'metadata.yaml').exists()  # destroy_node closes the bag


# ------------------------------------------------------------------------------------------
# graph tests: the recorder as a process
# ------------------------------------------------------------------------------------------
def _recorded_count(bag: Path) -> int:
    files = list(bag.glob('*.mcap'))
    return len(B.scan_mcap(files[0]).messages) if files else 0


def _publish_and_wait_flushed(pub_node: Node, n: int, bag: Path, start: int = 0) -> None:
    from rclpy.executors import SingleThreadedExecutor as Ex

    ex = Ex(context=pub_node.context)
    ex.add_node(pub_node)
    # A burst of n messages: the publisher's history must hold them all until acknowledged
    # (QOS_STREAM's depth 10 would let a reliable writer drop the oldest of a burst).
    pub = pub_node.create_publisher(LegState, TOPIC_LEG_STATE, QoSProfile(depth=1000))
    try:
        assert _spin_until(ex, lambda: pub.get_subscription_count() >= 1), 'recorder not matched'
        for k in range(start, start + n):
            pub.publish(legs_to_msg(k * 1_000_000, [float(k)] * 6, [0.0] * 6, [0.0] * 6))
        # the recorder flushes a chunk every flush_period_s: wait until all are on disk
        assert _spin_until(ex, lambda: _recorded_count(bag) >= start + n), \
            f'only {_recorded_count(bag)} of {start + n} messages flushed'
    finally:
        ex.remove_node(pub_node)
        ex.shutdown()
        pub_node.destroy_publisher(pub)


def _start_recorder(bag: Path, graph_env: dict[str, str], log: Path):
    from stewart_sim.engines.procs import start_node

    return start_node('stewart_sim', 'recorder', [
        '--ros-args', '-p', f'output:={bag}', '-p', f"topics:=['{TOPIC_LEG_STATE}']",
        '-p', 'flush_period_s:=0.1'], env=graph_env, log_path=log)


@pytest.fixture
def pub_node(context: Context) -> Iterator[Node]:
    node = Node('bag_graph_pub', context=context)
    yield node
    node.destroy_node()


@pytest.mark.graph
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signal_closes_bag_cleanly(sig: signal.Signals, graph_env, pub_node: Node,
                                   tmp_path: Path) -> None:
    bag = tmp_path / 'graph_rec'
    proc = _start_recorder(bag, graph_env, tmp_path / 'recorder.log')
    try:
        _publish_and_wait_flushed(pub_node, 30, bag)
        proc.popen.send_signal(sig)
        code = proc.popen.wait(timeout=TIMEOUT_S)
    finally:
        proc.stop()
    assert code == 0, proc.log_tail()
    assert (bag / 'metadata.yaml').exists(), proc.log_tail()
    msgs = list(B.read_messages(bag))
    assert [m.msg.length_m[0] for m in msgs] == [float(k) for k in range(30)]
    assert B.bag_topics(bag)[TOPIC_LEG_STATE].offered_qos[0].reliability.name == 'RELIABLE'


@pytest.mark.graph
def test_sigkilled_recorder_bag_is_recoverable(graph_env, pub_node: Node,
                                               tmp_path: Path) -> None:
    bag = tmp_path / 'killed_rec'
    proc = _start_recorder(bag, graph_env, tmp_path / 'recorder.log')
    try:
        _publish_and_wait_flushed(pub_node, 25, bag)
        proc.popen.send_signal(signal.SIGKILL)
        proc.popen.wait(timeout=TIMEOUT_S)
    finally:
        proc.stop()
    assert not (bag / 'metadata.yaml').exists()
    with pytest.raises(B.BagError, match='stewart-sim bag recover'):
        list(B.read_messages(bag))
    report = B.recover_bag(bag)
    assert report.message_count == 25
    assert [m.msg.length_m[0] for m in B.read_messages(bag)] == [float(k) for k in range(25)]


@pytest.mark.graph
def test_recorder_bad_parameter_exits_nonzero(graph_env, tmp_path: Path) -> None:
    from stewart_sim.engines.procs import start_node

    (tmp_path / 'exists').mkdir()
    proc = start_node('stewart_sim', 'recorder', [
        '--ros-args', '-p', f'output:={tmp_path / "exists"}'], env=graph_env,
        log_path=tmp_path / 'bad.log')
    try:
        code = proc.popen.wait(timeout=TIMEOUT_S)
    finally:
        proc.stop()
    assert code == 2                 # bad configuration: the exit code every node uses
    assert 'exists already' in proc.log_tail()

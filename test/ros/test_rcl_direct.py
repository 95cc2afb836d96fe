"""stewart_ros.rcl_direct: compiled code takes and publishes serialized messages through rcl.

Checked against rclpy in the same process: what the port publishes rclpy deserializes, what
rclpy publishes the port takes byte for byte; a wait with nothing sent times out, a trigger of
the port's guard condition ends it; a message
larger than the inbox is refused and the next one still arrives whole.
"""
from __future__ import annotations

import threading
import time
from typing import Iterator

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.guard_condition import GuardCondition
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import String

from stewart_ros import rcl_direct
from stewart_ros.topics import QOS_STREAM

TIMEOUT_NS = 2_000_000_000


@pytest.fixture
def loop(ros_domain_id: int) -> Iterator[tuple]:
    """Yield a port on a node no executor spins (its publisher and subscription share a topic)."""
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node('rcl_direct_test', context=context)
    pub = node.create_publisher(String, '/rcl_direct_test/loop', QOS_STREAM)
    sub = node.create_subscription(String, '/rcl_direct_test/loop', lambda _m: None,
                                   QOS_STREAM, raw=True)
    deadline = time.monotonic() + 10.0
    while sub.get_publisher_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.01)
    guard = GuardCondition(None, None, context)
    port = rcl_direct.SerializedPort(context, sub, pub, capacity_bytes=256, guard=guard)
    try:
        yield port, pub, guard
    finally:
        port.close()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def _take(port: rcl_direct.SerializedPort) -> int:
    return int(rcl_direct.take(port.addresses, port.words, TIMEOUT_NS))


def test_the_port_takes_what_rclpy_publishes_byte_for_byte(loop: tuple) -> None:
    port, pub, _guard = loop
    data = serialize_message(String(data='one step'))
    pub.publish(data)
    length = _take(port)
    assert length == len(data)
    assert bytes(port.inbox[:length]) == data


def test_rclpy_reads_what_the_port_publishes(loop: tuple) -> None:
    port, _pub, _guard = loop
    data = serialize_message(String(data='an answer'))
    port.outbox[:len(data)] = np.frombuffer(data, np.uint8)
    assert rcl_direct.publish(port.addresses, port.words, len(data)) == rcl_direct.RET_OK
    length = _take(port)
    assert deserialize_message(bytes(port.inbox[:length]), String).data == 'an answer'


def test_a_wait_with_nothing_sent_times_out(loop: tuple) -> None:
    port, _pub, _guard = loop
    t0 = time.monotonic()
    assert rcl_direct.take(port.addresses, port.words, 50_000_000) == 0
    assert time.monotonic() - t0 >= 0.04


def test_a_trigger_of_the_guard_wakes_the_wait_and_a_message_still_arrives(loop: tuple) -> None:
    port, pub, guard = loop
    threading.Timer(0.05, guard.trigger).start()
    t0 = time.monotonic()
    assert rcl_direct.take(port.addresses, port.words, 5_000_000_000) == 0
    assert time.monotonic() - t0 < 2.0               # woken, not the 5 s timeout
    data = serialize_message(String(data='still here'))
    pub.publish(data)
    length = _take(port)
    assert bytes(port.inbox[:length]) == data


def test_a_message_larger_than_the_inbox_is_refused_and_the_next_arrives(loop: tuple) -> None:
    port, pub, _guard = loop
    big = serialize_message(String(data='x' * 1000))           # > 256 bytes
    pub.publish(big)
    assert _take(port) == -rcl_direct.RET_TOO_LARGE
    assert port.taken() == big                                 # whole, from rcutils' buffer
    small = serialize_message(String(data='after'))
    pub.publish(small)
    length = _take(port)
    assert bytes(port.inbox[:length]) == small


def test_the_steady_clock_is_rcutils_and_monotonic() -> None:
    scratch = np.zeros(1, np.int64)
    first = rcl_direct.steady_ns(scratch)
    assert abs(first - time.monotonic_ns()) < 1_000_000_000   # CLOCK_MONOTONIC, as Python's
    assert rcl_direct.steady_ns(scratch) >= first

"""The one node ``main()`` and the one publish helper of the nodes.

``stewart_ros.node.run_node`` is run as users run it (in a process);
``stewart_ros.lockstep.publish_outputs`` on a private context.
"""
from __future__ import annotations

import subprocess
import sys

import pytest

PROBE = '''
import gc, rclpy
from rclpy.node import Node
from stewart_ros.node import run_node
seen = {}
def factory():
    node = Node('freeze_probe')
    def tick():
        seen.setdefault('frozen', gc.get_freeze_count())
        seen.setdefault('scanned', len(gc.get_objects()))
        rclpy.try_shutdown()
    node.create_timer(0.01, tick)
    return node
code = run_node(factory, 'freeze_probe', [])
print(seen['frozen'], seen['scanned'], code)
'''


def test_run_node_freezes_the_start_up_heap_before_it_spins(graph_env) -> None:
    """What start-up built is out of the collector's scans once the node spins.

    A full collection of a node's start-up heap holds the GIL for 50-58 ms here (over 0.1 s
    on two loaded CPUs), which stalled a realtime plant's stepping thread; frozen, the objects
    are not scanned again. Judged by counts (frozen vs. still tracked), never by a time.
    """
    out = subprocess.run([sys.executable, '-c', PROBE], env=graph_env, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    frozen, scanned, code = (int(v) for v in out.stdout.split())
    assert code == 0
    # rclpy + numpy alone leave tens of thousands of objects; what a full collection still
    # scans in the spin is a small remainder.
    assert frozen > 20_000
    assert scanned < frozen / 10


def test_publish_outputs_counts_while_up_and_stops_quietly_on_a_dead_context() -> None:
    """Publishing on a context that SIGINT shut down ends quietly (no FATAL per Ctrl-C)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    from stewart_ros.lockstep import publish_outputs
    from stewart_ros.wire import encode_clock

    class Counter:
        def __init__(self) -> None:
            self.counts: dict[str, int] = {}

        def count(self, topic: str) -> None:
            self.counts[topic] = self.counts.get(topic, 0) + 1

    context = Context()
    rclpy.init(context=context)
    node = Node('publish_probe', context=context)
    pubs = {'/clock': node.create_publisher(Clock, '/clock', 10)}
    counter = Counter()
    data = encode_clock(1_000_000)
    assert publish_outputs(context, pubs, [('/clock', data), ('/clock', data)], counter)
    assert counter.counts == {'/clock': 2}
    with pytest.raises(KeyError):                  # a wrong topic is still an error
        publish_outputs(context, pubs, [('/nope', data)], counter)
    rclpy.try_shutdown(context=context)
    assert not publish_outputs(context, pubs, [('/clock', data)], counter)
    assert counter.counts == {'/clock': 2}
    node.destroy_node()

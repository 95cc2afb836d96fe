"""In-process node test helpers: a private rclpy Context per test, an executor spinning nodes."""
from __future__ import annotations

import time
from typing import Callable, Iterator

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from support.spin import spin_until


class Harness:
    """A private context and executor; spin until a condition holds (bounded)."""

    def __init__(self, context: Context) -> None:
        self.context = context
        self.executor = SingleThreadedExecutor(context=context)

    def add(self, node):  # noqa: ANN001, ANN201
        self.executor.add_node(node)
        return node

    def spin_until(self, condition: Callable[[], bool], timeout_s: float = 10.0) -> bool:
        return spin_until(self.executor, condition, timeout_s)

    def spin_for(self, duration_s: float) -> None:
        end = time.monotonic() + duration_s
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)


@pytest.fixture
def harness() -> Iterator[Harness]:
    context = Context()
    rclpy.init(context=context)
    h = Harness(context)
    try:
        yield h
    finally:
        for node in list(h.executor.get_nodes()):
            h.executor.remove_node(node)
            node.destroy_node()
        h.executor.shutdown()
        rclpy.try_shutdown(context=context)

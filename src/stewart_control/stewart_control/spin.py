"""How the suite's node processes spin: the Jazzy main() idiom, in one place.

rclpy 7.1 also ships the C++ ``rclpy.experimental.EventsExecutor``, which would take the Python
executor's per-iteration wait-set rebuild off the lockstep critical path; tried here, it stalled
the plant after two lockstep steps, so the nodes keep the classic ``SingleThreadedExecutor``.
"""
from __future__ import annotations

from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

__all__ = ['spin']


def spin(node: Node) -> None:
    """Spin ``node`` until shutdown or Ctrl-C."""
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()

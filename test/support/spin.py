"""The bounded spin loop the in-process node tests share (``support.spin``)."""
from __future__ import annotations

import time
from typing import Callable

from rclpy.executors import Executor

__all__ = ['spin_until']


def spin_until(executor: Executor, condition: Callable[[], bool], timeout_s: float,
               period_s: float = 0.01) -> bool:
    """Spin ``executor`` until ``condition()`` holds or ``timeout_s`` (wall) passed.

    The timeout is a bound against hangs, never an assertion on speed; returns the condition.
    """
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        executor.spin_once(timeout_sec=period_s)
    return condition()

"""The lock a periodic stepping thread shares with executor callbacks, fair to the callbacks.

CPython's locks are not fair. A thread that takes a lock again right after releasing it keeps
it: the waiter the release woke finds it taken again and sleeps on. A 1 kHz loop whose step,
under the lock, takes longer than its period (behind schedule on a loaded machine) never
sleeps between steps, so every callback that needs the lock starves. Measured here with a
stand-in loop: a callback got the lock 8 times in 5 s against 1.2 ms steps, once against 2 ms
steps (about 3000 times against 0.9 ms steps, which leave a sleep in every period). That is
how a realtime plant, holding in its safe state (no command grace to wait in) on a loaded CI
machine, took no command from a restarted controller for 36 s (2026-12-24).

:class:`StepLock` counts the callbacks waiting for it; the loop calls
:meth:`StepLock.yield_to_waiters` before it takes the lock for a step, and lets them in first
(for a bounded time, so a callback that cannot run does not stop the clock). Callbacks take it
with ``with lock.for_callback():``; the loop takes it with ``with lock:``. It is also the
condition of the loop's waits (:meth:`wait_for`, :meth:`notify`), as ``threading.Condition``.

A loop that holds the lock inside compiled code (a lockstep node's compiled hops,
:mod:`stewart_ros.hops`) cannot see a Python count: it reads :attr:`StepLock.waiting_flag`
(the same count in an ``int64`` array) between hops, and a waiting callback also calls the
loop's :attr:`StepLock.wake` (a guard condition's trigger) so a loop blocked in its wait
returns at once.
"""
from __future__ import annotations

import threading
import time
from typing import Any, Callable

import numpy as np

__all__ = ['StepLock', 'YIELD_POLL_S']

#: How often the loop looks again whether the waiting callbacks have taken the lock (s).
YIELD_POLL_S = 50e-6


class StepLock:
    """A re-entrant condition lock whose waiting callbacks go before the stepping thread."""

    def __init__(self) -> None:
        self._condition = threading.Condition(threading.RLock())
        self._count_lock = threading.Lock()       # guards _waiting (callbacks on any thread)
        self._waiting = 0
        #: The count of waiting callbacks for compiled code, which reads ``waiting_flag[0]``.
        self.waiting_flag = np.zeros(1, np.int64)
        #: Called by a callback that starts to wait (None: nothing to wake).
        self.wake: Callable[[], Any] | None = None
        #: Times the loop let a waiting callback in first (for a report).
        self.handoffs = 0
        self._callback_hold = _CallbackHold(self)

    @property
    def waiting(self) -> int:
        """Callbacks waiting for the lock now."""
        return self._waiting

    def __enter__(self) -> bool:
        return self._condition.__enter__()

    def __exit__(self, *exc: Any) -> None:
        self._condition.__exit__(*exc)

    def for_callback(self) -> '_CallbackHold':
        """Hold the lock in a callback; the stepping thread lets it in before its next step.

        The same context object every time (a 1 kHz command callback allocates nothing for it).
        """
        return self._callback_hold

    def yield_to_waiters(self, until_s: float) -> bool:
        """Let the waiting callbacks take the lock first, until ``until_s`` (monotonic, s) at most.

        Called by the stepping thread, not holding the lock. Returns whether any waited.
        """
        if not self._waiting:
            return False
        self.handoffs += 1
        while self._waiting and time.monotonic() < until_s:
            time.sleep(YIELD_POLL_S)
        return True

    def wait_for(self, predicate: Callable[[], bool], timeout: float | None = None) -> bool:
        """``threading.Condition.wait_for`` on this lock (held by the caller)."""
        return self._condition.wait_for(predicate, timeout)

    def notify(self, n: int = 1) -> None:
        """``threading.Condition.notify`` on this lock (held by the caller)."""
        self._condition.notify(n)


class _CallbackHold:
    """``with lock.for_callback():`` -- counted as waiting until the lock is taken."""

    __slots__ = ('_lock',)

    def __init__(self, lock: StepLock) -> None:
        self._lock = lock

    def __enter__(self) -> None:
        lock = self._lock
        with lock._count_lock:
            lock._waiting += 1
            lock.waiting_flag[0] = lock._waiting
        wake = lock.wake
        if wake is not None:
            wake()
        try:
            lock._condition.acquire()
        finally:
            with lock._count_lock:
                lock._waiting -= 1
                lock.waiting_flag[0] = lock._waiting

    def __exit__(self, *exc: Any) -> None:
        self._lock._condition.release()

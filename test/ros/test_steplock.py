"""StepLock: a stepping loop behind schedule still lets its callbacks in (stewart_ros.steplock).

The loop here stands in for the realtime plant's: each step holds the lock longer than the
loop waits between steps (none: behind schedule), the callback stands in for a command
callback. Counted in steps, not timed. The GIL switch interval is set below the step, as a
realtime node sets it (stewart_ros.realtime): with the default 5 ms a callback waits for the GIL
that long first, and gets in once per switch interval rather than once per step.
"""
from __future__ import annotations

import sys
import threading
import time

from stewart_ros.steplock import StepLock

STEPS = 100
STEP_BUSY_S = 1.5e-3          # each step's work under the lock (longer than a 1 kHz period)


def _run(lock, handoff: bool) -> int:
    """Run a loop behind schedule against a callback trying all along; count its entries."""
    done = threading.Event()
    entries = [0]

    def callback() -> None:
        while not done.is_set():
            with (lock.for_callback() if handoff else lock):
                entries[0] += 1
            time.sleep(0.5e-3)

    switch = sys.getswitchinterval()
    sys.setswitchinterval(1e-4)
    thread = threading.Thread(target=callback)
    thread.start()
    try:
        for _ in range(STEPS):
            if handoff:
                lock.yield_to_waiters(time.monotonic() + 0.05)
            with lock:
                end = time.perf_counter() + STEP_BUSY_S
                while time.perf_counter() < end:
                    pass
    finally:
        done.set()
        thread.join(timeout=5.0)
        sys.setswitchinterval(switch)
    return entries[0]


def test_a_loop_behind_schedule_lets_a_waiting_callback_in_at_every_step() -> None:
    lock = StepLock()
    entries = _run(lock, handoff=True)
    # About one entry per step (the callback waits again 0.5 ms after each); a plain lock gave
    # it a handful in these 100 steps, or none (the next test shows it, not asserting a count).
    assert entries >= STEPS // 2, entries
    assert lock.handoffs >= STEPS // 2


def test_the_plain_lock_it_replaces_starves_the_callback() -> None:
    """The failure StepLock fixes, shown (reported, not asserted: it depends on the scheduler)."""
    plain = threading.Condition(threading.RLock())
    entries = _run(plain, handoff=False)
    print(f'plain lock: the callback got in {entries} times in {STEPS} steps')


def test_the_yield_is_bounded_by_its_deadline() -> None:
    """A waiter that cannot take the lock (another thread holds it) does not stop the loop."""
    lock = StepLock()
    held, release = threading.Event(), threading.Event()

    def holder() -> None:
        with lock:
            held.set()
            release.wait(5.0)

    def waiter() -> None:
        with lock.for_callback():
            pass

    threads = [threading.Thread(target=holder)]
    threads[0].start()
    assert held.wait(5.0)
    threads.append(threading.Thread(target=waiter))
    threads[1].start()
    while lock.waiting == 0:
        time.sleep(1e-3)
    t0 = time.monotonic()
    assert lock.yield_to_waiters(t0 + 0.01) is True
    waited = time.monotonic() - t0
    release.set()
    for t in threads:
        t.join(timeout=5.0)
    assert waited < 4.0, waited           # back at its deadline, not at the holder's release
    assert lock.waiting == 0
    assert lock.yield_to_waiters(time.monotonic() + 1.0) is False   # nobody waits: no pause


def test_it_is_the_loops_condition_and_re_entrant() -> None:
    lock = StepLock()
    got = []

    def notifier() -> None:
        with lock.for_callback():
            got.append(1)
            lock.notify()

    with lock:
        with lock:                                    # re-entrant, as the RLock it wraps
            threading.Thread(target=notifier).start()
            assert lock.wait_for(lambda: bool(got), timeout=5.0)
    assert got == [1]

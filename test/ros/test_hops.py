"""stewart_ros.hops and the StepLock's flag: what a node's hop thread relies on.

* A callback waiting for the lock shows in ``waiting_flag`` (what a compiled run reads
  between hops) and calls the lock's ``wake`` (the port's guard trigger) before it blocks;
  the loop lets it in before its next round.
* A round that raises ends the loop and reports the error once (the node fails its run); a
  stopped loop says whether it ended (its port may be closed only then).
"""
from __future__ import annotations

import threading
import time

from stewart_ros.hops import HopThread
from stewart_ros.steplock import StepLock


def test_a_waiting_callback_sets_the_flag_and_wakes_the_loop_which_lets_it_in() -> None:
    lock = StepLock()
    woken = threading.Event()
    lock.wake = woken.set
    seen_flag: list[int] = []
    served = threading.Event()

    def round_() -> None:
        # A compiled run: hold the lock until a callback waits (the flag), as run_hops does.
        if served.is_set():
            time.sleep(0.001)
            return
        deadline = time.monotonic() + 5.0
        while lock.waiting_flag[0] == 0 and time.monotonic() < deadline:
            time.sleep(0.001)
        seen_flag.append(int(lock.waiting_flag[0]))

    errors: list[str] = []
    loop = HopThread('test hops', lock, round_, errors.append)
    loop.start()
    time.sleep(0.05)

    def callback() -> None:
        with lock.for_callback():
            served.set()

    caller = threading.Thread(target=callback)
    caller.start()
    assert served.wait(5.0), 'the loop never let the callback in'
    caller.join(5.0)
    assert woken.is_set()
    assert seen_flag and seen_flag[0] == 1
    assert lock.waiting_flag[0] == 0                 # counted down once it had the lock
    assert loop.stop() and not loop.running
    assert errors == []


def test_a_round_that_raises_ends_the_loop_and_is_reported_once() -> None:
    lock = StepLock()
    errors: list[str] = []
    calls = []

    def round_() -> None:
        calls.append(1)
        raise RuntimeError('rcl said no')

    loop = HopThread('test hops', lock, round_, errors.append)
    loop.start()
    deadline = time.monotonic() + 5.0
    while loop.running and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not loop.running
    assert len(calls) == 1
    assert errors == ['test hops: RuntimeError: rcl said no']
    assert loop.stop()


def test_stop_says_whether_the_loop_ended() -> None:
    lock = StepLock()
    release = threading.Event()
    loop = HopThread('test hops', lock, lambda: release.wait(5.0) and None, lambda _t: None)
    loop.start()
    time.sleep(0.05)
    assert loop.stop(timeout_s=0.05) is False        # still in its round
    release.set()
    assert loop.stop(timeout_s=5.0) is True

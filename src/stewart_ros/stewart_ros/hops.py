"""A lockstep node's compiled hops: its step input taken, stepped and answered by compiled code.

A lockstep step is a hop: the plant's LegState to the controller, the controller's currents
back. Through rclpy each hop pays the executor's wake-up, take and dispatch, a ``bytes``
object, the node's Python message path and a pybind11 publish (~120-150 us a step in a node,
docs/PERFORMANCE.md). The plant and the controller instead take their step input in a loop
thread of their own: most steps (*plain* steps: no event, no periodic output beyond the loop
message) are taken, stepped, encoded and published in one compiled call per run of steps, with
the GIL released; every other message goes to the node's Python handler unchanged, which stays
the reference (the bags are the same message for message, ``test/system/test_engines.py``).

What this module gives both nodes:

* :class:`HopPort` -- the step subscription on the node's hidden *companion* node
  (``_<node>_lockstep``, :func:`stewart_ros.names.companion_name`) that no executor spins, and a
  :class:`~stewart_ros.rcl_direct.SerializedPort` over it and the node's publisher of the
  answer. The node itself (its services, parameters, timers, other subscriptions, life cycle)
  stays on its executor. A start gate counts the companion's subscription as the node's
  (:func:`stewart_ros.names.role_of`).
* :class:`HopThread` -- runs the node's *round* (one compiled run of hops, or one message
  through the Python handler) under the node's :class:`~stewart_ros.steplock.StepLock`, in a
  thread, until stopped. A callback that needs the node's state takes the lock with
  ``for_callback()``: that triggers the port's guard condition and sets the lock's
  ``waiting_flag``, so the compiled run returns after its current hop (or at once from its
  wait) and the loop lets the callback in before its next round.

Lockstep only: a realtime node keeps its own loops.
"""
from __future__ import annotations

import ctypes
import threading
import time
from typing import Any, Callable, NamedTuple, Optional

import numpy as np
import rclpy
from numba import njit
from numpy.typing import NDArray
from rclpy.guard_condition import GuardCondition
from rclpy.node import Node

from stewart_model.errors import StewartError

from . import rcl_direct
from .names import companion_name
from .steplock import StepLock

__all__ = ['HopPort', 'HopThread', 'NodeHops', 'HopRun', 'next_input', 'send_answer', 'HOP_ON',
           'WAIT_NS', 'THREAD_NAME', 'RUN_DONE', 'RUN_HANDBACK', 'RUN_YIELD', 'RUN_IDLE',
           'RUN_ERROR', 'RUN_UNSENT', 'RUN_NAMES', 'count_run']

#: How long one wait for the step input lasts before the loop looks at its stop flag [ns]
#: (a callback's trigger ends it at once).
WAIT_NS = 50_000_000
#: How long the loop lets waiting callbacks go first, at most, before a round [s].
YIELD_S = 0.005
#: Why a node's compiled run of hops returned (its ``run_hops``; the plant's adds its own
#: after these): ``max_hops`` done; a message refused or larger than the inbox
#: (:meth:`HopPort.handed_over`); a callback waits for the lock; a wait ended with nothing
#: taken (timeout or the port's guard); rcl failed to take (its code in ``length``); the
#: last step's answer could not be published (rcl's code in ``length``).
RUN_DONE, RUN_HANDBACK, RUN_YIELD, RUN_IDLE, RUN_ERROR, RUN_UNSENT = range(6)
#: The RUN_* names in the counters :func:`count_run` keeps.
RUN_NAMES = ('done', 'handback', 'yield', 'idle', 'error', 'unsent')


def count_run(counters: dict[str, int], why: int, names: tuple[str, ...] = RUN_NAMES) -> None:
    """Count a run's end in a reporter's ``counters`` as ``hop_runs_<why>``.

    ``names``: the node's RUN_* names (the plant adds its own). Where the runs end says what
    the loop waited for (a demand refused, the recorder's window, a callback's lock), in the
    run's ``run.yaml`` and on ``/lockstep/report``.
    """
    key = f'hop_runs_{names[why]}'
    counters[key] = counters.get(key, 0) + 1


class HopPort:
    """A node's step input on its companion node, and the port its compiled hops use.

    Parameters
    ----------
    node : Node
        The lockstep node (its name, namespace and context; its executor keeps spinning it).
    msg_type, topic, qos
        The step input: message class, the topic as the node names it (resolved in the
        node's namespace with its remappings), QoS.
    publisher
        The node's publisher of the answer (the compiled hops publish on it).
    lock : StepLock
        The node's lock: its callbacks' ``for_callback()`` wakes the port (:attr:`guard`).
    capacity_bytes : int
        Largest step input taken [bytes] (a larger one is refused and reported).
    """

    def __init__(self, node: Node, msg_type: Any, topic: str, qos: Any, publisher: Any,
                 lock: StepLock, capacity_bytes: int = 1 << 14) -> None:
        context = node.context
        resolved = node.resolve_topic_name(topic)
        # No global arguments: a process-wide '-r __node:=x' must not rename the companion
        # to its node's name; the topic is passed resolved instead.
        self.companion = rclpy.create_node(
            companion_name(node.get_name()), namespace=node.get_namespace(), context=context,
            use_global_arguments=False, start_parameter_services=False, enable_rosout=False)
        self.subscription = self.companion.create_subscription(
            msg_type, resolved, _never_called, qos, raw=True)
        self.guard = GuardCondition(None, None, context)
        self.port = rcl_direct.SerializedPort(context, self.subscription, publisher,
                                              capacity_bytes, guard=self.guard)
        self._lock = lock
        lock.wake = self.guard.trigger

    def take(self, timeout_ns: int = WAIT_NS) -> int:
        """Wait for one step input (GIL released); its length, 0 if none, < 0 an rcl error.

        ``-RET_TOO_LARGE`` is no error: :meth:`message` has the message.
        """
        return int(rcl_direct.take(self.port.addresses, self.port.words, timeout_ns))

    def message(self, length: int) -> bytes:
        """Return the input just taken (``length``: from :meth:`take` or a run).

        ``-RET_TOO_LARGE`` (larger than the inbox): the whole message all the same, for the
        node's Python handler, which judges it as any other.
        """
        if length == -rcl_direct.RET_TOO_LARGE:
            return self.port.taken()
        return self.port.inbox[:length].tobytes()

    def handed_over(self, length: int, context_ok: bool) -> bytes | None:
        """Return the message a run or :meth:`take` left for the node's Python handler.

        ``length`` is what they returned for it; None when there is none. An rcl error
        raises, unless ``context_ok`` is false (the context is going down: SIGINT).
        """
        if length > 0 or length == -rcl_direct.RET_TOO_LARGE:
            return self.message(length)
        if length < 0 and context_ok:
            raise StewartError(f'taking {self.subscription.topic_name} failed (rcl return '
                               f'code {-length})')
        return None

    def close(self) -> None:
        """Release the port and the companion node (the node's publisher stays)."""
        self._lock.wake = None
        self.port.close()
        self.guard.destroy()
        self.companion.destroy_node()


def _never_called(_data: bytes) -> None:
    """Do nothing: no executor spins the companion (:class:`HopPort`)."""


#: The hop thread's name in the OS (``top -H``, ``/proc/<pid>/task/<tid>/comm``).
THREAD_NAME = 'stewart.hops'


def _name_os_thread(name: str) -> None:
    """Name the calling thread for the OS (Python names it only for itself); best effort."""
    try:
        libc = ctypes.CDLL(None)
        libc.prctl(15, name.encode()[:15], 0, 0, 0)       # PR_SET_NAME
    except (OSError, AttributeError):
        pass


class HopThread:
    """Run ``round_`` under ``lock`` in a thread until :meth:`stop`; waiting callbacks first.

    ``round_()`` is the node's: one compiled run of hops or one message through its handler,
    returning when a callback waits (the lock's ``waiting_flag``) or its wait ends. An
    exception ends the loop: ``on_error(text)`` reports it (the node fails its run: a lockstep
    step lost is a run lost, never a silent gap).
    """

    def __init__(self, name: str, lock: StepLock, round_: Callable[[], None],
                 on_error: Callable[[str], None]) -> None:
        self._lock, self._round, self._on_error = lock, round_, on_error
        self._running = False
        self._thread: Optional[threading.Thread] = None
        self._name = name

    @property
    def running(self) -> bool:
        """The loop runs (started, not stopped, no error)."""
        return self._running

    def start(self) -> None:
        """Start the loop thread."""
        self._running = True
        self._thread = threading.Thread(target=self._run, name=self._name, daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 1.0) -> bool:
        """Stop the loop and wait for it, ``timeout_s`` [s] at most (a wait lasts WAIT_NS).

        Returns whether it has ended: only then may its port be closed (a loop still in
        its wait would use the freed wait set).
        """
        self._running = False
        wake = self._lock.wake
        if wake is not None:
            wake()
        thread = self._thread
        if thread is None or thread is threading.current_thread():
            return thread is None
        thread.join(timeout_s)
        return not thread.is_alive()

    def _run(self) -> None:
        _name_os_thread(THREAD_NAME)
        lock = self._lock
        try:
            while self._running:
                lock.yield_to_waiters(time.monotonic() + YIELD_S)
                with lock:
                    if not self._running:
                        break
                    self._round()
        except Exception as err:  # noqa: BLE001 - reported, the run fails; never a dead thread
            self._running = False
            self._on_error(f'{self._name}: {type(err).__name__}: {err}')


#: :func:`next_input`'s second value when a message was taken and the hop may go on.
HOP_ON = -1


@njit(cache=True, nogil=True)
def next_input(addresses: NDArray[np.int64], words: NDArray[np.int64],
               waiting: NDArray[np.int64], timeout_ns: int) -> tuple[int, int]:
    """Before a compiled hop: take the next step input, or say why the run returns.

    Returns ``(length, HOP_ON)`` for a message in the port's inbox, else ``(length or 0,
    RUN_*)``: a callback waits (``RUN_YIELD``), nothing came (``RUN_IDLE``), one larger than
    the inbox (``RUN_HANDBACK``: the node's handler judges it), an rcl error (``RUN_ERROR``).
    """
    if waiting[0] != 0:
        return 0, RUN_YIELD
    length = rcl_direct.take(addresses, words, timeout_ns)
    if length == 0:
        return 0, RUN_IDLE
    if length == -rcl_direct.RET_TOO_LARGE:
        return length, RUN_HANDBACK
    if length < 0:
        return length, RUN_ERROR
    return length, HOP_ON


@njit(cache=True, nogil=True)
def send_answer(addresses: NDArray[np.int64], words: NDArray[np.int64], size: int,
                outbox: NDArray[np.uint8], sent: NDArray[np.uint8],
                sent_sizes: NDArray[np.int64], i: int) -> int:
    """Publish the outbox's ``size`` bytes, kept as the run's answer ``i``; rcl's code."""
    ret = rcl_direct.publish(addresses, words, size)
    if ret == 0:
        sent[i, :size] = outbox[:size]
        sent_sizes[i] = size
    return ret


class HopRun(NamedTuple):
    """What one run did: steps hopped, why it returned (``RUN_*``), a length or rcl's code.

    Every hopped step's answer was published, but the last one's when its node says so
    (``RUN_UNSENT``; the plant's ``RUN_WINDOW``).
    """

    done: int
    why: int
    length: int


class NodeHops:
    """A node's side of its compiled hops: its port once attached, what a run published.

    Built at configure (a subclass loads the compiled code then); :meth:`attach_port`
    creates the port at activation, :meth:`close` releases it. ``answer_bytes``: the largest
    answer a hop writes; ``max_run``: most steps of one run (rows of :attr:`sent`).
    """

    def __init__(self, answer_bytes: int, max_run: int = 64) -> None:
        self.port: HopPort | None = None
        self.max_run = int(max_run)
        #: Copies of the answers the last run published (``published``), one row a step.
        self.sent = np.zeros((self.max_run, answer_bytes), dtype=np.uint8)
        self.sent_sizes = np.zeros(self.max_run, dtype=np.int64)
        #: The lock's waiting_flag once attached (before: a flag no callback sets).
        self.waiting = np.zeros(1, np.int64)
        #: Steps hopped so far (the node reports it: ``compiled_steps``).
        self.steps = 0

    def attach_port(self, node: Node, msg_type: Any, topic: str, qos: Any, publisher: Any,
                    lock: StepLock) -> HopPort:
        """Create the port (:class:`HopPort`'s arguments); the lock's callbacks wake it."""
        self.port = HopPort(node, msg_type, topic, qos, publisher, lock)
        self.waiting = lock.waiting_flag
        return self.port

    def wake(self) -> None:
        """End the port's wait now (another thread changed what the loop waits for)."""
        if self.port is not None:
            self.port.guard.trigger()

    def published(self, count: int) -> list[bytes]:
        """Return the first ``count`` answers the last run published, in order."""
        return [self.sent[i, :self.sent_sizes[i]].tobytes() for i in range(count)]

    def close(self) -> None:
        """Release the port and its companion node (if attached)."""
        if self.port is not None:
            self.port.close()
            self.port = None

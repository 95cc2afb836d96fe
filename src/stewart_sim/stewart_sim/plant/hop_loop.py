"""The lockstep plant node's compiled runs of hops: commands taken, LegStates published.

:func:`run_hops` waits for the controller's commands on the node's
:class:`~stewart_ros.hops.HopPort`, steps the drive on each plain one with
:func:`.hop.plant_hop` and publishes the next step's LegState, all in compiled code with the
GIL released, for up to ``max_hops`` steps. It returns to the node (:class:`PlantHops`) on
the first command the hop refuses (the node hands it to the adapter, the reference path),
after a step with a plant event (soft limits, an end stop, the end of the run: the adapter
notes it and publishes its status), before publishing a LegState the recorder's window does
not allow yet (the node holds it, as its Python path does), when a callback waits for the
node's lock, when a wait ends with nothing taken, or after ``max_hops``: the node sets that so
the last hop of a run is the next step with more outputs than the LegState (``/clock``, the
monitor topics, a status, markers, a tracker sample), which the adapter then builds.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from stewart_interfaces.msg import ActuatorCurrents
from stewart_ros import rcl_direct
from stewart_ros.hops import (HOP_ON, RUN_DONE, RUN_ERROR, RUN_HANDBACK, RUN_IDLE,
                              RUN_NAMES, RUN_UNSENT, RUN_YIELD, WAIT_NS, HopPort, HopRun,
                              NodeHops, count_run, next_input, send_answer)
from stewart_ros.steplock import StepLock
from stewart_ros.topics import SUITE_TOPICS, TOPIC_CURRENTS, endpoint_name

from .adapter import PlantIO
from .hop import HopArgs, PlantHop, plant_hop

__all__ = ['run_hops', 'PlantHops', 'HopRun', 'RUN_DONE', 'RUN_HANDBACK', 'RUN_YIELD',
           'RUN_IDLE', 'RUN_ERROR', 'RUN_UNSENT', 'RUN_EVENT', 'RUN_WINDOW',
           'PLANT_RUN_NAMES', 'count_run']

#: Why a run returned: stewart_ros.hops' RUN_* (a command refused or larger than the inbox,
#: a callback waiting, ...), and the plant's own: the last step carries a plant event (its
#: LegState published); the last step's LegState is beyond the recorder's window (not
#: published: in the outbox).
RUN_EVENT, RUN_WINDOW = 6, 7
#: Every RUN_* of the plant's runs by name (stewart_ros.hops.count_run).
PLANT_RUN_NAMES = (*RUN_NAMES, 'event', 'window')

Bytes = NDArray[np.uint8]


@njit(cache=True, nogil=True, error_model='numpy')
def run_hops(addresses: NDArray[np.int64], words: NDArray[np.int64], inbox: Bytes,
             timeout_ns: int, max_hops: int, waiting: NDArray[np.int64], step0: int,
             window_ns: int, acked_ns: NDArray[np.int64], args: HopArgs, outbox: Bytes,
             sent: Bytes, sent_sizes: NDArray[np.int64]) -> tuple[int, int, int]:
    """Hop from step ``step0`` (at most ``max_hops`` steps); ``(steps done, RUN_*, length)``.

    ``addresses``, ``words``, ``inbox``, ``outbox``: the port's; ``waiting``: the node
    lock's ``waiting_flag``; ``window_ns``: the recorder's window [ns] (0: none) past the
    stamp in ``acked_ns[0]`` it acknowledged, read before each publish (the node's executor
    writes it as acknowledgements arrive). Each published LegState is copied into ``sent[i]``
    (``sent_sizes[i]`` bytes) for the node's counts and recorder feed.
    """
    dt_ns = args.config.dt_ns
    for i in range(max_hops):
        length, why = next_input(addresses, words, waiting, timeout_ns)
        if why != HOP_ON:
            return i, why, length
        size = plant_hop(inbox, length, step0 + i, args, outbox)
        if size <= 0:
            return i, RUN_HANDBACK, length            # refused: the adapter applies it
        if window_ns > 0 and (step0 + i + 1) * dt_ns - window_ns > acked_ns[0]:
            return i + 1, RUN_WINDOW, size        # as the Python path's _emit holds it
        ret = send_answer(addresses, words, size, outbox, sent, sent_sizes, i)
        if ret != 0:
            return i + 1, RUN_UNSENT, ret
        if args.progress.events[0] != 0:
            return i + 1, RUN_EVENT, size
    return max_hops, RUN_DONE, 0


# Called through an Any: mypy types a numba dispatcher's call without its parameters.
_run_hops: Any = run_hops


class PlantHops(NodeHops):
    """The plant node's side: the hop's arguments, its port, the LegStates a run published.

    Built at configure (:meth:`load` loads the compiled code then); :meth:`attach` creates
    the port at activation, :meth:`close` releases it.

    Parameters
    ----------
    io : PlantIO
        The lockstep adapter.
    max_run : int
        Most steps of one run.
    """

    def __init__(self, io: PlantIO, max_run: int = 64) -> None:
        self.io = io
        self.hop = PlantHop(io)
        super().__init__(self.hop.outbox.size, max_run)

    def load(self) -> None:
        """Load the compiled run and hop (numba's cache) by a run of no steps, no port."""
        addresses = np.zeros(rcl_direct.GUARD + 1, np.int64)
        words = np.zeros(1, np.int64)
        inbox = np.zeros(1, np.uint8)
        _run_hops(addresses, words, inbox, WAIT_NS, 0, self.waiting, 0, 0, words,
                  self.hop.begin(), self.hop.outbox, self.sent, self.sent_sizes)
        self.hop.finish()

    def attach(self, node: Any, legs_publisher: Any, lock: StepLock) -> HopPort:
        """Create the port: the commands on the node's companion, ``legs_publisher`` out.

        ``lock`` is the node's: its callbacks wake the port.
        """
        return self.attach_port(node, ActuatorCurrents, endpoint_name(TOPIC_CURRENTS),
                                SUITE_TOPICS[TOPIC_CURRENTS].qos, legs_publisher, lock)

    def run(self, max_hops: int, window_ns: int, acked_ns: NDArray[np.int64]) -> HopRun:
        """Hop from the plant's step, at most ``max_hops``; the adapter is told after.

        ``window_ns``, ``acked_ns``: the recorder's window [ns] (0: none) and its newest
        acknowledged stamp (``run_hops``).
        """
        assert self.port is not None, 'attach() first'
        args = self.hop.begin()
        p = self.port.port
        try:
            done, why, length = _run_hops(
                p.addresses, p.words, p.inbox, WAIT_NS, min(max_hops, self.max_run),
                self.waiting, self.io.step_index, window_ns, acked_ns, args, p.outbox,
                self.sent, self.sent_sizes)
        finally:
            self.hop.finish()
        self.steps += int(done)
        return HopRun(int(done), int(why), int(length))

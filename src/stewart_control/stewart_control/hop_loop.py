"""The lockstep controller node's compiled runs of hops: LegStates taken, currents published.

:func:`run_hops` waits for the plant's LegStates on the node's
:class:`~stewart_ros.hops.HopPort`, steps each plain one with :func:`.hop.controller_hop`
and publishes its ActuatorCurrents, all in compiled code with the GIL released, for up to
``max_hops`` steps. It returns to the node (:class:`ControllerHops`) on the first LegState
the hop refuses (the node hands it to the adapter, the reference path), when a callback
waits for the node's lock, when a wait ends with nothing taken, or after ``max_hops``: the
node sets that so the last hop of a run is the next step with more outputs than the currents
(a monitor or status step, the end step), whose other outputs the adapter then builds.
"""
from __future__ import annotations

from typing import Any, Optional

import numpy as np
from numba import njit
from numpy.typing import NDArray

from stewart_interfaces.msg import LegState
from stewart_ros import rcl_direct, wire
from stewart_ros.hops import (HOP_ON, RUN_DONE, RUN_ERROR, RUN_HANDBACK, RUN_IDLE,
                              RUN_UNSENT, RUN_YIELD, WAIT_NS, HopPort, HopRun, NodeHops,
                              count_run, next_input, send_answer)
from stewart_ros.steplock import StepLock
from stewart_ros.topics import SUITE_TOPICS, TOPIC_LEG_STATE, endpoint_name

from .controller_io import ControllerIO, Outputs
from .hop import OUTBOX_BYTES, ControllerHop, HopArgs, controller_hop

__all__ = ['run_hops', 'ControllerHops', 'HopRun', 'RUN_DONE', 'RUN_HANDBACK',
           'RUN_YIELD', 'RUN_IDLE', 'RUN_ERROR', 'RUN_UNSENT', 'count_run']

Bytes = NDArray[np.uint8]


@njit(cache=True, nogil=True, error_model='numpy')
def run_hops(addresses: NDArray[np.int64], words: NDArray[np.int64], inbox: Bytes,
             timeout_ns: int, max_hops: int, waiting: NDArray[np.int64], step0: int,
             saturated_before: bool, args: HopArgs, outbox: Bytes, sent: Bytes,
             sent_sizes: NDArray[np.int64]) -> tuple[int, int, int]:
    """Hop steps ``step0 ..`` (at most ``max_hops``); ``(steps done, RUN_*, length)``.

    ``addresses``, ``words``, ``inbox``, ``outbox``: the port's; ``waiting``: the node
    lock's ``waiting_flag``. Each published currents message is copied into ``sent[i]``
    (``sent_sizes[i]`` bytes) for the node's counts and recorder feed.
    """
    for i in range(max_hops):
        length, why = next_input(addresses, words, waiting, timeout_ns)
        if why != HOP_ON:
            return i, why, length
        size = controller_hop(inbox, length, step0 + i, saturated_before, args, outbox)
        if size <= 0:
            return i, RUN_HANDBACK, length            # refused: the adapter steps it
        ret = send_answer(addresses, words, size, outbox, sent, sent_sizes, i)
        if ret != 0:
            return i + 1, RUN_UNSENT, ret
    return max_hops, RUN_DONE, 0


# Called through an Any: mypy types a numba dispatcher's call without its parameters.
_run_hops: Any = run_hops


class ControllerHops(NodeHops):
    """The controller node's side: the hop's arguments, its port, the currents a run published.

    Built at configure (:meth:`load` loads the compiled code then); :meth:`attach` creates
    the port at activation, :meth:`close` releases it.

    Parameters
    ----------
    io : ControllerIO
        The lockstep adapter.
    max_run : int
        Most steps of one run.
    """

    def __init__(self, io: ControllerIO, max_run: int = 64) -> None:
        self.io = io
        self.hop = ControllerHop(io)
        self._last_step = io.last_step
        super().__init__(OUTBOX_BYTES, max_run)

    def load(self) -> None:
        """Load the compiled run and hop (numba's cache) by a run of no steps, no port."""
        self.hop.load()
        addresses = np.zeros(rcl_direct.GUARD + 1, np.int64)
        _run_hops(addresses, np.zeros(1, np.int64), np.zeros(1, np.uint8), WAIT_NS, 0,
                  self.waiting, 0, False, self.hop.args, self.hop.outbox, self.sent,
                  self.sent_sizes)

    def attach(self, node: Any, currents_publisher: Any, lock: StepLock) -> HopPort:
        """Create the port: the LegStates on the node's companion, ``currents_publisher`` out.

        ``lock`` is the node's: its callbacks wake the port.
        """
        return self.attach_port(node, LegState, endpoint_name(TOPIC_LEG_STATE),
                                SUITE_TOPICS[TOPIC_LEG_STATE].qos, currents_publisher, lock)

    def on_demand(self, data: bytes, decoded: Optional[wire.Motion] = None) -> Outputs:
        """Take a demand: into the adapter (its outputs returned) and the hop's store."""
        return self.hop.on_demand(data, decoded)

    def run(self, max_hops: int) -> HopRun:
        """Hop from the adapter's next step, at most ``max_hops``; the adapter is told after."""
        assert self.port is not None, 'attach() first'
        io = self.io
        self.note_step()
        if self.hop.stale:
            self.hop.refresh()                # a parameter changed the law or its model
        p = self.port.port
        done, why, length = _run_hops(
            p.addresses, p.words, p.inbox, WAIT_NS, min(max_hops, self.max_run), self.waiting,
            io.last_step + 1, io.saturated_any, self.hop.args, p.outbox, self.sent,
            self.sent_sizes)
        self.steps += int(done)
        self._last_step = io.last_step + int(done)
        return HopRun(int(done), int(why), int(length))

    def note_step(self) -> None:
        """Note the adapter's step; one back in time (a plant reset) empties the store."""
        if self.io.last_step < self._last_step:
            self.hop.demands.clear()          # its demands are of the steps before the reset
        self._last_step = self.io.last_step

    def after(self, last_step: int) -> Outputs:
        """Tell the adapter the run's last hopped step; return that step's other outputs."""
        return self.io.after_hop(last_step * self.io.config.dt_ns, last_step)

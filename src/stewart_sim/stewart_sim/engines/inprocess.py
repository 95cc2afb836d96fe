"""The in-process engine: plant, controller and trajectory stepped in one process.

In lockstep, without DDS — for speed and for studies of many runs.

It builds the three cores exactly as their nodes do (the same parameter tables, the same
``make_*_io`` factories) and drives their message-level adapters (:mod:`stewart_sim.plant.adapter`,
:mod:`stewart_control.controller_io`, :mod:`stewart_sim.trajectory.adapter`) in the order the
lockstep protocol guarantees: the trajectory's look-ahead demands for each ``/clock`` tick, the
controller's command for each LegState, the plant's next step for each command. What the
adapters return is what the DDS nodes publish — the same CDR bytes — and what the recorder
would keep (same topics, rate limits, header log times, QoS metadata, custom data) is written
into a rosbag2 bag. So the two engines' bags are equal message for message
(``test/system/test_engines.py``); only ``custom_data['stewart/engine']`` says which made it.

That is the *message path*. By default the engine takes the *block path*
(:mod:`stewart_sim.engines.block`): the plain steps between those that need the adapters
(statuses, events, the first and the end step) are stepped compiled in segments and their
messages encoded and written a block at a time, the others by the message path itself; the
rule, and the runs it refuses (then the whole run takes the message path), are in that
module's docstring. Both paths write the same bag (``test/system/test_inprocess_blocks.py``).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

import numpy as np
from numpy.typing import NDArray

from stewart_control.controller_node import make_controller_io, resolve_controller
from stewart_model.errors import StewartError
from stewart_ros.params import resolve_parameters
from stewart_ros.types import make_typestore
from stewart_ros.topics import (SUITE_TOPICS, TOPIC_CLOCK, TOPIC_CONTROLLER_STATUS,
                                TOPIC_CURRENTS, TOPIC_DEMAND, TOPIC_LEG_STATE, TOPIC_PLANT_STATUS,
                                TOPIC_TRAJECTORY_STATUS)
from stewart_ros.wire import stamp_of
from stewart_sim.bags import BagWriter, RateLimiter, has_leading_stamp, recorder_node
from stewart_sim.bags.write import BagWriterThread
from stewart_sim.engines.block import BlockLoop, block_path_refusal, step_plant
from stewart_sim.engines.scenario import RunSpec
from stewart_sim.plant import node as plant_node
from stewart_sim.trajectory import node as trajectory_node

__all__ = ['InProcessResult', 'InProcessEngine', 'run_inprocess']

Outputs = list[tuple[str, bytes]]


@dataclass
class InProcessResult:
    """What an in-process run did."""

    bag: Path | None
    steps: int
    sim_time_s: float
    wall_time_s: float
    messages: dict[str, int] = field(default_factory=dict)   # written to the bag per topic
    log: list[tuple[str, str, str]] = field(default_factory=list)  # (node, level, text)
    #: Wall time [s] of the run's parts: ``startup`` (building the cores and adapters),
    #: ``stepping`` (the loop, messages and bag writes included), ``bag_close`` (the last
    #: chunk, summary and metadata); ``wall_time_s`` is stepping + bag_close.
    timings_s: dict[str, float] = field(default_factory=dict)
    #: ``block`` or ``messages`` (:mod:`stewart_sim.engines.block`), and why not ``block``.
    path: str = 'messages'
    path_reason: str = ''


class _Recorder:
    """What the recorder node keeps of a stream of messages, written into a bag.

    ``thread``: the bag written in a thread of its own (:class:`BagWriterThread`: the same
    file), overlapping the compiled segments, which release the GIL.
    """

    def __init__(self, spec: RunSpec, bag: Path, thread: bool = False) -> None:
        values = resolve_parameters(recorder_node.PARAMETERS,
                                    {**spec.sections['recorder'], 'output': str(bag)},
                                    node='recorder')
        self.config = recorder_node.recorder_config(values)
        if self.config.log_time != 'header':
            raise StewartError("the in-process engine records with log_time 'header' (there is "
                               'no receive time without a transport)')
        writer = BagWriter(self.config.output, chunk_size_bytes=self.config.chunk_size_bytes,
                           custom_data=self.config.custom_data).open()
        self.writer: BagWriter | BagWriterThread = BagWriterThread(writer) if thread else writer
        self.topics = frozenset(self.config.topics)
        self._limiters = {t: RateLimiter(self.config.topic_max_rate_hz.get(
            t, self.config.max_rate_hz)) for t in self.topics}
        self._stamped = {t: has_leading_stamp(self.writer.typestore, SUITE_TOPICS[t].msgtype)
                         for t in self.topics if t in SUITE_TOPICS}
        self.counts = dict.fromkeys(self.topics, 0)
        self.now_ns = 0    # simulated time: the "receive time" of unstamped messages

    def write(self, outputs: Iterable[tuple[str, bytes]]) -> None:
        for topic, data in outputs:
            if topic not in self.topics:
                continue
            stamp = stamp_of(data) if self._stamped.get(topic) else self.now_ns
            if not self._limiters[topic].accept(stamp):
                continue
            if not self.writer.has_topic(topic):
                self.writer.add_topic(topic, SUITE_TOPICS[topic].msgtype,
                                      recorder_node.offered_qos_of(topic))
            self.writer.write(topic, stamp, data)
            self.counts[topic] += 1

    def write_rows(self, topic: str, stamp_ns: NDArray[np.int64], rows: NDArray[np.uint8]
                   ) -> None:
        """Write a block of one stamped topic's messages (``rows[i]`` stamped ``stamp_ns[i]``)."""
        if topic not in self.topics or not len(rows):
            return
        limiter = self._limiters[topic]
        if limiter.max_rate_hz:
            keep = np.array([limiter.accept(t) for t in stamp_ns.tolist()], dtype=bool)
            stamp_ns, rows = stamp_ns[keep], rows[keep]
        if not self.writer.has_topic(topic):
            self.writer.add_topic(topic, SUITE_TOPICS[topic].msgtype,
                                  recorder_node.offered_qos_of(topic))
        self.writer.write_block(topic, stamp_ns, rows)
        self.counts[topic] += len(rows)

    def close(self) -> None:
        self.writer.close()


class InProcessEngine:
    """The three cores and their adapters, ready to step (see the module docstring).

    Parameters
    ----------
    spec : RunSpec
        A lockstep run (``build_run_spec(..., engine='inprocess')``).
    log : callable, optional
        ``log(node, level, text)`` for what the nodes would log (its return value is ignored).
    """

    def __init__(self, spec: RunSpec,
                 log: Callable[[str, str, str], object] | None = None) -> None:
        t0 = time.perf_counter()
        if spec.timing_mode != 'lockstep':
            raise StewartError('the in-process engine runs lockstep scenarios only')
        self.spec = spec
        self.log_lines: list[tuple[str, str, str]] = []

        def logger(node: str) -> Callable[[str, str], None]:
            def emit(level: str, text: str) -> None:
                self.log_lines.append((node, level, text))
                if log is not None:
                    log(node, level, text)
            return emit

        s = spec.sections
        plant_cfg = plant_node.plant_config(resolve_parameters(
            plant_node.PARAMETERS, s['plant'], node='plant'))
        self.plant = plant_node.make_plant_io(plant_cfg, logger('plant'))
        settings, config, platform = resolve_controller(s['controller'])
        self.controller = make_controller_io(settings, platform, config, logger('controller'))
        traj_cfg = trajectory_node.trajectory_config(resolve_parameters(
            trajectory_node.PARAMETERS, s['trajectory'], node='trajectory'))
        self.trajectory = trajectory_node.make_trajectory_io(traj_cfg, logger('trajectory'))
        if self.trajectory.profile is None:
            raise StewartError(f'trajectory refused the profile: {self.trajectory.message}')
        make_typestore()        # the bag's type store, built once per process (cached)
        # The block path's compiled segment, loaded once per process (not in the first run).
        BlockLoop(self.plant, self.controller, self.trajectory, None).load_kernel()
        #: Wall time [s] of building the cores and adapters (and the type store).
        self.startup_s = time.perf_counter() - t0

    def run(self, bag: Path | None, path: str = 'auto', bag_thread: bool = False
            ) -> InProcessResult:
        """Step to the end time; write the bag (None: record nothing, e.g. for benchmarks).

        Messages of topics the bag does not record are not built (the loop's own are).
        ``path``: ``auto`` (the block path unless it refuses the run), ``block`` (raise
        StewartError if it refuses) or ``messages`` (:mod:`stewart_sim.engines.block`).
        ``bag_thread``: write the bag in a thread of its own (the same file): it overlaps the
        compiled segments only with a core to spare; on the shared 2-core machine (load 3-5)
        it gained nothing (docs/PERFORMANCE.md), so the default writes in this thread.
        """
        if path not in ('auto', 'block', 'messages'):
            raise StewartError(f"path must be 'auto', 'block' or 'messages', got {path!r}")
        wall0 = time.perf_counter()
        rec = _Recorder(self.spec, bag, bag_thread) if bag is not None else None
        needed = (set(rec.topics) if rec is not None else set()) | {TOPIC_CLOCK,
                                                                    TOPIC_LEG_STATE,
                                                                    TOPIC_DEMAND,
                                                                    TOPIC_CURRENTS}
        skip = frozenset(SUITE_TOPICS) - needed
        self.plant.skip = self.controller.skip = self.trajectory.skip = skip
        reason = block_path_refusal(self.plant, self.controller, self.trajectory)
        if path == 'block' and reason:
            raise StewartError(f'the block path cannot run this scenario: {reason}')
        use_blocks = path != 'messages' and not reason
        plant = self.plant
        try:
            # What each node publishes when it starts (statuses), then the steps.
            if rec is not None:
                rec.write([(TOPIC_PLANT_STATUS, plant.status()),
                           (TOPIC_CONTROLLER_STATUS, self.controller.status()),
                           (TOPIC_TRAJECTORY_STATUS, self.trajectory.status())])
            if use_blocks:
                BlockLoop(plant, self.controller, self.trajectory, rec).run()
            else:
                self._run_messages(rec)
        finally:
            stepped = time.perf_counter()
            if rec is not None:
                rec.close()
        end = time.perf_counter()
        result = InProcessResult(bag, plant.step_index, plant.core.time_s, end - wall0,
                                 dict(rec.counts) if rec is not None else {}, self.log_lines)
        result.timings_s = {'startup': self.startup_s, 'stepping': stepped - wall0,
                            'bag_close': end - stepped}
        result.path = 'block' if use_blocks else 'messages'
        result.path_reason = reason if path != 'messages' else 'asked for'
        return result

    def _run_messages(self, rec: _Recorder | None) -> None:
        """Run the message path: every step through the three adapters."""
        sink: Callable[[Outputs], None] = rec.write if rec is not None else (lambda out: None)
        plant, ctrl, traj = self.plant, self.controller, self.trajectory
        outputs = plant.outputs()
        while True:
            if rec is not None:
                rec.now_ns = plant.stamp_ns
            sink(outputs)
            legs = clock = None
            for topic, data in outputs:
                if topic == TOPIC_LEG_STATE:
                    legs = data
                elif topic == TOPIC_CLOCK:
                    clock = data
            assert legs is not None
            # The trajectory answers the ticks the plant publishes (its look-ahead covers
            # the steps between them: plant clock_rate_hz).
            demands = traj.on_tick(stamp_of(clock)) if clock is not None else []
            sink(demands)
            for topic, data in demands:
                if topic == TOPIC_DEMAND:
                    ctrl.on_lockstep_demand(data)
            control = ctrl.on_lockstep_legs(legs)
            sink(control)
            if plant.finished:
                break
            outputs = step_plant(plant, control)


def run_inprocess(spec: RunSpec, bag: Path | None,
                  log: Callable[[str, str, str], object] | None = None,
                  path: str = 'auto') -> InProcessResult:
    """Build the engine for ``spec`` and run it; see :class:`InProcessEngine`."""
    return InProcessEngine(spec, log).run(bag, path)

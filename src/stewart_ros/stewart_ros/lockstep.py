"""What every node shares beyond its step logic: start gate, stall report, conflict watch.

The conflict watch looks for a second publisher of a topic only this run may publish.

Lockstep is a pure function of its inputs: no wall-clock timer may change what a node computes
or publishes. The wall clock is used here only to *report*:

* :class:`StartGate` — a node publishes its first message only once each of its output
  topics has the subscribers it expects and each of its input topics has a publisher. An
  entry ``'/topic=N'`` asks for N subscribers; ``'/topic=controller+recorder'`` for those
  nodes among the subscribers (what the orchestrator uses: a tool that subscribes too — rqt,
  PlotJuggler, a test's observer — must not open the gate before the peer it is for; the
  nodes' standalone defaults are such role gates too). A message written before the reader
  matched would be lost; waiting for the match is what makes the start deterministic, in any
  start order: a named reader must be in the graph *and* matched by the writer (every reader
  of the graph it can match is). Inputs each need a publisher. While closed, the gate tells
  the reporter what it waits for (``'start gate: /clock not yet subscribed by trajectory'``),
  so a report and the orchestrator name who is missing; such a wait is start-up, not a
  stall. Checked on a wall timer (when, never what). Topics are suite names
  (:mod:`stewart_ros.names`), resolved in the node's namespace; a role is a node name in that
  namespace.
* :class:`LockstepReporter` — the node tells it, at no cost on the step path (two attribute
  writes), which step it is at and what it waits for. A wall timer notices when the step has
  not advanced for ``stall_warning_s``, logs a warning naming the topic and the peer node, and
  publishes a :class:`stewart_interfaces.msg.LockstepReport` on ``/lockstep/report`` (also
  periodically, with the node's per-topic message counts, so the orchestrator can check that
  the recorder received everything). The node never gives up on its own: the orchestrator
  ends a run whose stall exceeds ``stall_abort_s``. Named event counters (:attr:`counters`,
  e.g. a realtime plant's deadline misses) travel in the same report.
* :class:`ConflictWatch` — a node names the topics it must be the only publisher of (the
  plant: ``/clock``, ``/legs/state``) or whose publisher must be unique (the plant reads
  ``/legs/currents``: one controller); a graph query on the report timer finds a second one
  (another run on the same ROS domain, a stray ``ros2 topic pub``) within about a second and
  names its node. Both timing modes. In realtime a peer may be restarted (a controller killed
  and started again): the killed process's endpoints stay in the graph until its DDS lease
  expires (Fast DDS: 20 s), so there an excess counts only once it has lasted
  :data:`REALTIME_CONFLICT_GRACE_S`; two live commanders are found at once by content (the
  plant's two commands for one step, a foreign step sequence).

The start gate and the reports are used in realtime too: a realtime plant starts stepping, a
realtime controller commanding and a realtime trajectory moving only once their peers are
connected. A demand producer follows the plant's clock through :class:`ClockFollower`
(lockstep: answers each ``/clock`` tick) or :class:`RealtimeFollower` (realtime: a timer on
the node clock).
"""
from __future__ import annotations

import time
from typing import Any, Callable, Iterable, List, Mapping, Optional, Sequence

from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.node import Node
from rclpy.publisher import Publisher
from rosgraph_msgs.msg import Clock as ClockMsg

from stewart_interfaces.msg import LockstepReport, PlantStatus, MessageBlock
from stewart_model.errors import ParameterError

from . import convert, wire
from .blocks import FEED_FLUSH_PERIOD_S, RecordFeed
from .names import role_of
from .steplock import StepLock
from .topics import (QOS_CLOCK, QOS_BLOCKS, QOS_REPORT, QOS_STATUS, QOS_STREAM_REALTIME_READER,
                     TOPIC_CLOCK, TOPIC_LOCKSTEP_REPORT, TOPIC_PLANT_STATUS,
                     TOPIC_RECORDER_FEED, endpoint_name)

__all__ = ['parse_subscriber_counts', 'StartGate', 'START_GATE', 'LockstepReporter',
           'ConflictWatch', 'ClockFollower', 'RealtimeFollower', 'publish_outputs',
           'note_published', 'start_feed',
           'REPORT_PERIOD_S']

REPORT_PERIOD_S = 0.5    # wall-clock period of the reports and of the stall check
#: Realtime: how long (wall, s) a second publisher must last to be a conflict; longer than
#: the DDS lease (Fast DDS: 20 s) after which a killed peer's endpoints leave the graph.
REALTIME_CONFLICT_GRACE_S = 25.0


def parse_subscriber_counts(entries: Iterable[str], name: str = 'wait_for_subscribers'
                            ) -> dict[str, int | frozenset[str]]:
    """Parse ``['/topic=N' | '/topic=node+node', ...]`` into ``{topic: N or node names}``.

    ParameterError names a bad entry.
    """
    out: dict[str, int | frozenset[str]] = {}
    for entry in entries:
        if not entry:
            continue
        topic, sep, value = entry.partition('=')
        want: int | frozenset[str]
        try:
            want = int(value)
            ok = want >= 0
        except ValueError:
            names = [n.strip() for n in value.split('+')]
            want = frozenset(names)
            ok = all(n and (n[0].isalpha() or n[0] == '_')
                     and all(c.isalnum() or c == '_' for c in n) for n in names)
        if not sep or not topic.startswith('/') or not ok:
            raise ParameterError(f"parameter {name}: expected '/topic=N' with N >= 0 or "
                                 f"'/topic=node+node' (node names), got {entry!r}")
        out[topic] = want
    return out


#: How a node's report says it waits at its start gate (``waiting_for`` starts with it): the
#: orchestrator counts such a wait as start-up, never as a stall.
START_GATE = 'start gate'


class StartGate:
    """Open once every output topic has its subscribers and every input its publisher.

    Parameters
    ----------
    node : Node
        The node whose endpoints are checked.
    outputs : dict
        ``{topic: N or node names}`` (:func:`parse_subscriber_counts`).
    inputs : dict or sequence
        Topics that need a publisher, ``{topic: the peer expected to publish it}`` (the name is
        used in the report only: a second publisher is a :class:`ConflictWatch` matter).
    reporter : LockstepReporter, optional
        Told what the gate still waits for (``waiting_for`` = ``'start gate: ...'``, no peer),
        so the node's reports and the orchestrator name who is missing.
    """

    def __init__(self, node: Node, outputs: dict[str, int | frozenset[str]],
                 inputs: Mapping[str, str] | Sequence[str] = (),
                 reporter: 'LockstepReporter | None' = None) -> None:
        self._node = node
        self._outputs = dict(outputs)
        self._inputs = (dict(inputs) if isinstance(inputs, Mapping)
                        else dict.fromkeys(inputs, ''))
        self._reporter = reporter
        self.is_open = False
        #: What the gate waited for at the last check ('' once open).
        self.missing = ''
        self._since = time.monotonic()
        self._logged = 0.0
        if reporter is not None:
            reporter.at_gate = True
            reporter.waiting_for, reporter.peer = f'{START_GATE}: not checked yet', ''

    def check(self, publishers: Mapping[str, Publisher]) -> bool:
        """Return True once open (then it stays open); ``publishers``: topic -> Publisher."""
        if self.is_open:
            return True
        missing = [m for m in (self._output_missing(topic, want, publishers.get(topic))
                               for topic, want in self._outputs.items()) if m]
        for topic, peer in self._inputs.items():
            if self._node.count_publishers(endpoint_name(topic)) < 1:
                missing.append(f'{topic} not yet published' + (f' by {peer}' if peer else ''))
        self.missing = '; '.join(missing)
        if not missing:
            self.is_open = True
            self._node.get_logger().info('start gate open: every peer is connected')
            if self._reporter is not None:
                self._reporter.at_gate = False
                self._reporter.waiting_for = ''
            return True
        if self._reporter is not None:
            self._reporter.waiting_for = f'{START_GATE}: {self.missing}'
        waited = time.monotonic() - self._since
        if waited - self._logged >= 5.0:
            self._logged = waited
            self._node.get_logger().info(f'waiting for peers ({waited:.0f} s): {self.missing}')
        return False

    def _output_missing(self, topic: str, want: int | frozenset[str],
                        pub: Publisher | None) -> str:
        """Describe what ``topic`` still lacks ('' when nothing)."""
        if not isinstance(want, frozenset):
            have = pub.get_subscription_count() if pub is not None else 0
            return f'{topic} has {have} of {want} subscribers' if have < want else ''
        if pub is None:
            return f'{topic} not yet subscribed by {", ".join(sorted(want))} (no publisher)'
        # The graph names the readers; a reader in the graph may not yet be matched by this
        # writer (discovery and matching are separate steps): a message written then would be
        # lost to it. So also wait until the writer has matched every reader of the graph it
        # can match (same type, compatible QoS) -- a foreign reader then delays the gate by a
        # match, and never opens it.
        infos = self._node.get_subscriptions_info_by_topic(pub.topic_name)
        # A role is a node of this node's namespace (node names are namespace-qualified): a
        # 'controller' of another platform reading this topic is not this platform's.
        namespace = self._node.get_namespace()
        # A node's companion (its step input, stewart_ros.hops) stands for the node.
        absent = sorted(want - {role_of(i.node_name) for i in infos
                                if i.node_namespace == namespace})
        if absent:
            return f'{topic} not yet subscribed by {", ".join(absent)}'
        matchable = sum(1 for i in infos if _matchable(pub, i))
        matched = pub.get_subscription_count()
        if matched < matchable:
            return (f'{topic}: {", ".join(sorted(want))} discovered, {matched} of {matchable} '
                    'readers matched')
        return ''


def _matchable(pub: Publisher, info: Any) -> bool:
    """Whether ``pub`` can match the graph's reader ``info`` (its type, a compatible QoS)."""
    from rclpy.qos import QoSCompatibility, qos_check_compatible

    cls: Any = pub.msg_type
    if info.topic_type != f'{cls.__module__.split(".")[0]}/msg/{cls.__name__}':
        return False
    compat, _ = qos_check_compatible(pub.qos_profile, info.qos_profile)
    return compat != QoSCompatibility.ERROR


def publish_outputs(context: Context, publishers: Mapping[str, Any],
                    outputs: Iterable[tuple[str, bytes]],
                    reporter: 'LockstepReporter | None' = None) -> bool:
    """Publish ``(topic, CDR bytes)`` pairs on ``publishers[topic]``, counted by ``reporter``.

    Returns False, without raising, once ``context`` is shutting down: SIGINT/SIGTERM may
    invalidate the publishers while a timer or subscription callback publishes, and the
    executor would log that as a FATAL callback exception on every Ctrl-C. While the context
    is up a failure is raised as before.
    """
    for topic, data in outputs:
        try:
            publishers[topic].publish(data)
        except Exception:  # noqa: BLE001 - RCLError / InvalidHandle on the dying context
            if context.ok():
                raise
            return False
        if reporter is not None:
            note_published(reporter, topic, data)
    return True


def note_published(reporter: Any, topic: str, data: bytes) -> None:
    """Count a message published on ``topic`` and copy it to the node's recorder feed.

    What :func:`publish_outputs` does after each publish; a node whose compiled hops published
    a message itself (:mod:`stewart_ros.hops`) calls it in the same order.
    """
    # Any object with count() may be the reporter; only a LockstepReporter keeps the status
    # and may carry the node's recorder feed (a copy of each recorded message, in order).
    reporter.count(topic)
    if topic == getattr(reporter, 'status_topic', None):
        reporter.last_status = data      # what /diagnostics reports (1 Hz)
    feed = getattr(reporter, 'feed', None)
    if feed is not None:
        feed.add(topic, data)


def start_feed(node: Node, topics: Sequence[str], reporter: 'LockstepReporter', dt_ns: int,
               publishers: dict[str, Any], lock: 'StepLock | None' = None
               ) -> 'RecordFeed | None':
    """Lockstep: hand ``topics`` (the recorded ones the node publishes) to the recorder in blocks.

    Returns None (no feed) when ``topics`` is empty. Else the feed's publisher joins
    ``publishers`` under ``/recorder/feed`` (the node's start gate checks its reader like any
    output's), every message published through :func:`publish_outputs` with ``reporter`` is
    copied into the feed, a finish or failure hands the last block over, and a wall timer
    hands over what waits (:mod:`stewart_ros.blocks`), under ``lock`` when given (a node
    that steps in a thread of its own). The node calls ``hold_until(gate)``.
    """
    if not topics:
        return None
    pub = node.create_publisher(MessageBlock, endpoint_name(TOPIC_RECORDER_FEED), QOS_BLOCKS)
    feed = RecordFeed(reporter.name, topics, pub, dt_ns, context_ok=node.context.ok)
    publishers[TOPIC_RECORDER_FEED] = pub
    reporter.feed = feed
    flush: Callable[[], Any] = feed.flush
    if lock is not None:
        # The node steps in a thread of its own (stewart_ros.hops), which adds to the feed.
        def flush() -> None:
            with lock.for_callback():
                feed.flush()
    node.create_timer(FEED_FLUSH_PERIOD_S, flush, clock=Clock(clock_type=ClockType.STEADY_TIME))
    return feed


class LockstepReporter:
    """Stall detection and message counts of one lockstep node (module docstring).

    The node calls :meth:`count` for each message it publishes (or records) and sets
    :attr:`step`, :attr:`stamp_ns`, :attr:`waiting_for` and :attr:`peer` when it starts
    waiting for a new input. It reports every ``period_s`` (wall; :data:`REPORT_PERIOD_S`),
    and at once on :meth:`finish` and :meth:`fail`.
    """

    def __init__(self, node: Node, name: str, topics: Sequence[str],
                 stall_warning_s: float, realtime: bool = False,
                 period_s: float = REPORT_PERIOD_S) -> None:
        self._node = node
        self.name = name
        #: A realtime node's waits are not lockstep stalls: its log lines say "waiting".
        self.realtime = realtime
        self.topics = list(topics)
        self.counts = dict.fromkeys(self.topics, 0)
        #: Named event counts reported with the message counts (name -> count).
        self.counters: dict[str, int] = {}
        self.step = 0
        self.stamp_ns = 0
        self.waiting_for = ''
        self.peer = ''
        #: True while the node waits at its :class:`StartGate` (set by the gate): start-up,
        #: which the gate itself reports with the missing peers, not a stall.
        self.at_gate = False
        self.state = LockstepReport.STATE_RUNNING
        self.message = ''
        #: The node's status topic and the CDR of its latest status there (/diagnostics).
        self.status_topic = ''
        self.last_status: bytes | None = None
        #: The node's recorder feed (:func:`start_feed`), handed over at finish and failure.
        self.feed: RecordFeed | None = None
        self.stall_warning_s = float(stall_warning_s)
        self._pub = node.create_publisher(LockstepReport, endpoint_name(TOPIC_LOCKSTEP_REPORT),
                                          QOS_REPORT)
        self._seen = (-1, '')
        self._since = time.monotonic()
        self._warned_at = 0.0
        self._stalled = False
        node.create_timer(period_s, self._on_timer,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def waited_s(self) -> float:
        """Return how long (wall, s) the step and the awaited input have been unchanged."""
        return time.monotonic() - self._since

    def count(self, topic: str, n: int = 1) -> None:
        """``n`` more messages published (recorded) on ``topic``."""
        self.counts[topic] = self.counts.get(topic, 0) + n

    def finish(self, message: str = '') -> None:
        """Report that the run reached its end: publish the final counts now."""
        self.state = LockstepReport.STATE_FINISHED
        self.message = message
        if self.feed is not None:
            self.feed.flush()            # the counts reported below are then in the recorder's
        self.publish()

    def fail(self, message: str) -> None:
        """Report that the node cannot continue the run (e.g. an inconsistent peer)."""
        self.state = LockstepReport.STATE_FAILED
        self.message = message
        self._node.get_logger().error(message)
        if self.feed is not None:
            self.feed.flush()
        self.publish()

    def publish(self, waited_s: float = 0.0) -> None:
        """Publish the report now."""
        msg = LockstepReport()
        msg.stamp = convert.stamp_from_ns(self.stamp_ns)
        msg.node = self.name
        msg.state = self.state
        msg.step = max(0, int(self.step))
        if self.state in (LockstepReport.STATE_RUNNING, LockstepReport.STATE_WAITING):
            # Also below stall_warning_s: the orchestrator follows the chain of waits through
            # nodes whose wait is still short (the first to cross the threshold is not
            # necessarily the one nearest the late node).
            msg.waiting_for, msg.peer, msg.waited_s = self.waiting_for, self.peer, waited_s
        topics = list(self.counts)
        msg.topics = topics
        msg.counts = [int(self.counts[t]) for t in topics]
        names = list(self.counters)
        msg.counters = names
        msg.counter_values = [int(self.counters[n]) for n in names]
        msg.message = self.message
        try:
            self._pub.publish(msg)
        except Exception:  # noqa: BLE001 - a timer firing while SIGINT tears the context down
            if self._node.context.ok():
                raise

    def _on_timer(self) -> None:
        now = time.monotonic()
        key = (self.step, self.waiting_for)
        if key != self._seen:
            self._seen, self._since = key, now
            if self._stalled:
                self._stalled = False
                self._node.get_logger().info(f'{self.waiting_for or "peer"} arrived: '
                                             + ('continuing' if self.realtime
                                                else 'lockstep continues'))
                if self.state == LockstepReport.STATE_WAITING:
                    self.state = LockstepReport.STATE_RUNNING
            self.publish()
            return
        waited = now - self._since
        if (self.state in (LockstepReport.STATE_RUNNING, LockstepReport.STATE_WAITING)
                and self.waiting_for and not self.at_gate and waited >= self.stall_warning_s):
            self.state = LockstepReport.STATE_WAITING
            if not self._stalled or waited >= 2.0 * self._warned_at:
                self._stalled = True
                self._warned_at = waited
                self._node.get_logger().warning(
                    f'waiting for {self.waiting_for} for {waited:.1f} s (wall clock)'
                    if self.realtime else
                    f'lockstep stalled for {waited:.1f} s (wall): waiting for '
                    f'{self.waiting_for}; the run waits for it and does not change')
        self.publish(waited if self.waiting_for else 0.0)


class ConflictWatch:
    """Find a second publisher of topics that must have one (see the module docstring).

    Parameters
    ----------
    node : Node
        The node that asks the graph.
    limits : dict
        ``{topic: largest number of publishers allowed}`` (the node's own publisher counts).
    """

    def __init__(self, node: Node, limits: dict[str, int], grace_s: float = 0.0) -> None:
        self._node = node
        self.limits = dict(limits)
        #: How long (wall, s) an excess must last before it is a conflict (0: at once).
        self.grace_s = float(grace_s)
        self._excess_since: dict[str, float] = {}
        #: The first conflict found ('' while none).
        self.found = ''

    def check(self, now_s: float | None = None) -> str:
        """Query the graph per topic; return the conflict's description ('' when none)."""
        if self.found:
            return self.found
        now = time.monotonic() if now_s is None else now_s
        for topic, allowed in self.limits.items():
            try:
                # The count first (an int from the graph cache): the endpoint infos, which
                # rclpy builds as Python objects with their QoS (0.5 ms a check in a realtime
                # plant's executor), only when there are too many publishers.
                name = endpoint_name(topic)
                if self._node.count_publishers(name) <= allowed:
                    self._excess_since.pop(topic, None)
                    continue
                infos = self._node.get_publishers_info_by_topic(name)
            except Exception:  # noqa: BLE001 - the graph is gone with the context (shutdown)
                if self._node.context.ok():
                    raise
                return ''
            if len(infos) <= allowed:
                self._excess_since.pop(topic, None)
                continue
            since = self._excess_since.setdefault(topic, now)
            if now - since < self.grace_s:
                continue
            names = sorted({f'{i.node_namespace.rstrip("/")}/{i.node_name}' for i in infos})
            lasted = f' for {now - since:.0f} s' if self.grace_s > 0 else ''
            self.found = (f'{len(infos)} publishers of {topic} (nodes {", ".join(names)})'
                          f'{lasted}, {allowed} expected: another run or node on ROS_DOMAIN_ID '
                          f'{_domain()} publishes it')
            return self.found
        return ''


class ClockFollower:
    """A lockstep demand producer's side of the plant's clock (trajectory, command).

    Subscribes to ``/clock`` (raw), checks the :class:`StartGate` every 50 ms (wall), holds the
    ticks that come before the gate opens and answers them in order once it is open, then each
    tick as it comes. ``answer(stamp_ns)`` publishes the node's answer to one tick and returns
    the end step once the run's end is answered (``None`` before). The reporter then names
    the next tick awaited, or reports the end.
    """

    def __init__(self, node: Node, gate: StartGate, publishers: Mapping[str, Any],
                 reporter: LockstepReporter, dt_ns: int,
                 answer: Callable[[int], Optional[int]]) -> None:
        self._node, self._gate, self._pubs = node, gate, publishers
        self._reporter, self._dt_ns, self._answer = reporter, int(dt_ns), answer
        self._held: List[bytes] = []
        node.create_subscription(ClockMsg, endpoint_name(TOPIC_CLOCK), self._on_clock,
                                 QOS_CLOCK, raw=True)
        self._timer = node.create_timer(0.05, self._on_gate,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _await(self, step: int) -> None:
        r = self._reporter
        r.step, r.stamp_ns = step, step * self._dt_ns
        r.waiting_for, r.peer = f'{TOPIC_CLOCK} step {step} (plant)', 'plant'

    def _on_gate(self) -> None:
        if not self._gate.check(self._pubs):
            return
        self._timer.cancel()
        # Open: what is waited for now is the plant's first tick (not the gate: the report
        # and a stall warning must not say "start gate" once it said "open").
        self._await(0)
        held, self._held = self._held, []
        for data in held:
            self._on_clock(data)

    def _on_clock(self, data: bytes) -> None:
        if not self._gate.is_open:
            self._held.append(data)
            return
        try:
            stamp_ns = wire.decode_clock(data)
        except wire.WireError as err:
            self._node.get_logger().error(f'malformed /clock message ignored: {err}')
            return
        end_step = self._answer(stamp_ns)
        r = self._reporter
        if end_step is None:
            self._await(int(round(stamp_ns / self._dt_ns)) + 1)
        elif r.state != LockstepReport.STATE_FINISHED:
            r.step, r.waiting_for, r.peer = end_step, '', ''
            r.finish(f'demand of the end step {end_step} published')


class RealtimeFollower:
    """A realtime demand producer's side of the plant's clock (trajectory, command).

    Checks the :class:`StartGate` every 50 ms (wall) and, with ``wait_for_plant_running``,
    waits for a ``/plant/status`` saying running (the controller's commands reach the plant;
    part of the start gate, named in the report). Then, with ``use_sim_time`` true, each
    ``/clock`` tick of the plant (raw, as it comes) that reaches the next multiple of the
    period ``1 / rate_hz`` calls ``sample(stamp_ns)`` and publishes what it returns; without
    sim time a wall timer at ``rate_hz`` does, on the node clock. (A sim-time timer fires off
    the ROS time rclpy's time source sets a callback later: at 1 kHz here it fired for 785 of
    1000 ticks a second, and the two callbacks cost more CPU than the one raw tick.) The run
    ends at the first tick at or after ``end_ns`` (0: no
    end) or when ``/plant/status`` says the plant finished its run, whichever comes first
    (rclpy takes ``/clock`` best effort, so the plant's last tick may never arrive): then the
    demand of the end time, when it is ahead of the last one published, and FINISHED. Timers
    and subscriptions are the node's, so a managed node's deactivate destroys them.
    """

    def __init__(self, node: Node, gate: StartGate, publishers: Mapping[str, Any],
                 reporter: LockstepReporter, dt_ns: int, rate_hz: float, end_ns: int,
                 wait_for_plant_running: bool,
                 sample: Callable[[int], List[tuple[str, bytes]]],
                 publish: Callable[[List[tuple[str, bytes]]], None]) -> None:
        self._node, self._gate, self._pubs, self._reporter = node, gate, publishers, reporter
        self._dt_ns, self._end_ns = int(dt_ns), int(end_ns)
        self._sample, self._publish = sample, publish
        self.plant_running = not wait_for_plant_running
        #: Time of the newest demand published [ns] (None before the first).
        self.last_ns: Optional[int] = None
        node.create_subscription(PlantStatus, endpoint_name(TOPIC_PLANT_STATUS),
                                 self._on_plant_status, QOS_STATUS)
        self._gate_timer = node.create_timer(0.05, self._on_gate,
                                             clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._period_ns = max(1, int(round(1e9 / rate_hz)))
        self._next_ns = 0                 # the next tick at or after this is answered
        self._done = False
        self._timer = None
        if node.get_parameter('use_sim_time').value:
            node.create_subscription(ClockMsg, endpoint_name(TOPIC_CLOCK), self._on_clock,
                                     QOS_STREAM_REALTIME_READER, raw=True)
        else:
            self._timer = node.create_timer(1.0 / rate_hz, self._on_timer)

    def _on_plant_status(self, msg: PlantStatus) -> None:
        if msg.mode in (PlantStatus.MODE_RUNNING, PlantStatus.MODE_END_STOP):
            self.plant_running = True
        elif msg.mode == PlantStatus.MODE_FINISHED:
            self.finish('the plant finished its run')

    def _on_gate(self) -> None:
        if not self._gate.check(self._pubs):
            return
        r = self._reporter
        if not self.plant_running:
            r.at_gate = True
            r.waiting_for = f'{START_GATE}: {TOPIC_PLANT_STATUS} not yet running (plant)'
            return
        r.at_gate, r.waiting_for = False, ''
        self._gate_timer.cancel()
        self._node.get_logger().info('realtime start gate open: the motion starts at the next '
                                     'tick')

    def _on_clock(self, data: bytes) -> None:
        try:
            stamp_ns = wire.decode_clock(data)
        except wire.WireError as err:
            self._node.get_logger().error(f'malformed /clock message ignored: {err}',
                                          throttle_duration_sec=1.0)
            return
        if stamp_ns < self._next_ns:
            return                        # within the period of the tick answered last
        self._next_ns = (stamp_ns // self._period_ns + 1) * self._period_ns
        self._tick(stamp_ns)

    def _on_timer(self) -> None:
        self._tick(self._node.get_clock().now().nanoseconds)

    def _tick(self, now_ns: int) -> None:
        if self._done or not self._gate.is_open or not self.plant_running:
            return
        if now_ns <= 0:  # no time yet (sim time not yet received): keep waiting
            return
        if self._end_ns and now_ns >= self._end_ns:
            self.finish('end time reached')
            return
        self.last_ns = now_ns
        self._publish(self._sample(now_ns))

    def finish(self, reason: str) -> None:
        """End the run: the demand of the end time (when it is ahead), then FINISHED."""
        r = self._reporter
        if r.state in (LockstepReport.STATE_FINISHED, LockstepReport.STATE_FAILED):
            return
        last = self.last_ns
        # The end's demand continues the motion that ran (none before its first tick).
        ahead = bool(self._end_ns) and last is not None and self._end_ns >= last
        if ahead:
            self._publish(self._sample(self._end_ns))
        stamp_ns = self._end_ns if ahead else (last or 0)
        self._done = True
        if self._timer is not None:
            self._timer.cancel()
        r.step, r.stamp_ns = int(round(stamp_ns / self._dt_ns)), stamp_ns
        r.finish(f'{reason}: the demand of the end time published' if ahead
                 else f'{reason}: no demand of the end time published')


def conflict_grace_s(timing_mode: str) -> float:
    """Return how long a graph excess must last to be a conflict (s).

    At once in lockstep (a peer is not restarted there), :data:`REALTIME_CONFLICT_GRACE_S` in
    realtime (:class:`ConflictWatch`).
    """
    return REALTIME_CONFLICT_GRACE_S if timing_mode == 'realtime' else 0.0


def _domain() -> str:
    import os

    return os.environ.get('ROS_DOMAIN_ID', '0')

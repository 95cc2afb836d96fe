"""`recorder`: record suite topics into a rosbag2 bag (MCAP, Jazzy layout) from rclpy.

The node subscribes with ``raw=True`` (it never deserialises), and writes each message's CDR
bytes with :class:`stewart_sim.bags.BagWriter`. Each topic's connection is created at its
first message, with the QoS profiles its publishers offer (``get_publishers_info_by_topic``),
so ``ros2 bag play`` and our ``replay`` can republish with matching QoS.

Log time (the time a message is stored under) follows rosbag2: the receive time on the node's
clock, i.e. simulated time when ``use_sim_time`` is true (``log_time:=receive``). With
``log_time:=header`` the message's own ``header.stamp`` (or ``Clock.clock``) is used instead,
which makes lockstep bags identical from run to run; types without a stamp fall back to the
receive time. Analysis and regression align by header stamp either way.

Namespaces: the suite's topics are subscribed in the recorder's namespace
(``-r __ns:=/platform_a`` records ``/platform_a/legs/state``) and stored under their suite names
(``/legs/state``), so a platform's bag is analysed and compared like any other; the namespace
is stored in ``custom_data`` (:data:`NAMESPACE_KEY`). Other topics are recorded as named.

Suite topics (``stewart_ros.topics``) are subscribed at once with the suite's QoS; other
topics are subscribed when a publisher appears, with a QoS adapted to it (as rosbag2 does).
SIGINT and SIGTERM close the bag cleanly (last chunk, MCAP summary, ``metadata.yaml``); after a
SIGKILL the complete chunks remain readable and ``bag_io.recover_bag`` restores the bag.
"""
from __future__ import annotations

import stewart_ros.startup  # noqa: F401 - first: a stop while importing is a clean exit

import sys
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg

from stewart_interfaces.msg import MessageBlock
from stewart_ros import topics as T
from stewart_ros.blocks import decode_block_arrays
from stewart_ros.lockstep import LockstepReporter
from stewart_ros.cpus import CPU_AFFINITY_PARAM, pin_process
from stewart_ros.node import log_to, run_node
from stewart_ros.params import Param, declare_parameters
from stewart_ros.topics import message_class
from stewart_ros.wire import WireError, encode_clock
from stewart_model.errors import ParameterError
from stewart_sim.bags import (DEFAULT_CHUNK_SIZE_BYTES, BagError, BagWriter, RateLimiter,
                              has_leading_stamp, qos_from_values, stamp_ns_from_cdr,
                              stamps_ns_of_rows)

__all__ = ['SUITE_TOPICS', 'DEFAULT_TOPICS', 'RecorderConfig', 'Recorder', 'parse_key_values',
           'parse_topic_rates', 'default_bag_path', 'recorder_config', 'offered_qos_of',
           'PARAMETERS', 'NAMESPACE_KEY', 'main']

# Suite topics: their type and the QoS their publishers offer (stewart_ros.topics: one home).
SUITE_TOPICS: dict[str, tuple[str, QoSProfile]] = {
    t: (spec.msgtype, spec.qos) for t, spec in T.SUITE_TOPICS.items()}
DEFAULT_TOPICS = T.DEFAULT_RECORDED_TOPICS
LOG_TIME_CHOICES = ('receive', 'header')
#: custom_data key of the namespace a bag was recorded in (absent in the root namespace).
NAMESPACE_KEY = 'stewart/namespace'
#: Wall-clock period of the recorder's /lockstep/report (s). A lockstep run ends when the
#: recorder's counts reach the producers' final ones; the producers report those the moment
#: they finish, the recorder only on this timer, so it is shorter than theirs (0.5 s): the
#: orchestrator saw the end 0.25 s late on average.
REPORT_PERIOD_S = 0.1


def parse_key_values(entries: Sequence[str], what: str) -> dict[str, str]:
    """Parse ``['key=value', ...]``; raise ParameterError naming ``what`` and the bad entry."""
    out: dict[str, str] = {}
    for entry in entries:
        if not entry:
            continue
        key, sep, value = entry.partition('=')
        if not sep or not key.strip():
            raise ParameterError(f"{what}: expected 'key=value', got {entry!r}")
        out[key.strip()] = value.strip()
    return out


def parse_topic_rates(entries: Sequence[str]) -> dict[str, float]:
    """Parse ``topic_max_rate_hz`` entries ``'/topic=RATE'`` (Hz, >= 0) into a dict."""
    rates: dict[str, float] = {}
    for topic, value in parse_key_values(entries, 'topic_max_rate_hz').items():
        try:
            rate = float(value)
        except ValueError:
            rate = float('nan')
        if not rate >= 0.0 or rate == float('inf'):
            raise ParameterError(f'topic_max_rate_hz: rate of {topic} must be a finite number '
                                 f'>= 0 (Hz), got {value!r}')
        rates[topic] = rate
    return rates


def default_bag_path(now_s: float | None = None) -> Path:
    """``rosbag2_YYYY_MM_DD-HH_MM_SS`` in the working directory (``ros2 bag record``'s name)."""
    return Path(time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S', time.localtime(now_s)))


PARAMETERS = (
    Param('output', '', '', 'bag directory to create (must not exist); empty: '
          'rosbag2_<date>-<time> in the working directory'),
    Param('topics', list(DEFAULT_TOPICS), '', 'absolute topic names to record (default: the '
          "control loop, the monitors and the statuses of the suite); the suite's names are "
          "resolved in the recorder's namespace and stored as given", kind='str[]'),
    Param('max_rate_hz', 0.0, 'Hz', 'keep at most this many messages per second per topic, in '
          'message time; 0 keeps all', 0.0, 1e6, read_only=False),
    Param('topic_max_rate_hz', None, 'Hz', "per-topic overrides of max_rate_hz, entries "
          "'/topic=RATE' (0 keeps all)", kind='str[]', read_only=False),
    Param('chunk_size_bytes', DEFAULT_CHUNK_SIZE_BYTES, 'bytes', 'MCAP chunk size '
          '(uncompressed); a chunk is written to disk when full', 1024, 1 << 30),
    Param('flush_period_s', 1.0, 's', 'wall-clock period to write the pending chunk even when '
          'not full; bounds what a SIGKILL loses; 0 disables', 0.0, 3600.0),
    Param('queue_depth', 1000, '1', 'subscription queue depth so that bursts are not dropped',
          1, 1_000_000),
    Param('log_time', 'receive', '', "log time of each message: 'receive' (node clock at "
          "reception, rosbag2's convention) or 'header' (header.stamp / Clock.clock; receive "
          'time otherwise)', choices=LOG_TIME_CHOICES),
    Param('discovery_period_s', 0.5, 's', 'period to look for publishers of non-suite topics',
          0.01, 60.0),
    Param('custom_data', None, '', "entries 'key=value' stored in metadata.yaml custom_data",
          kind='str[]'),
    Param('lockstep_ack_period_s', 0.0, 's', 'lockstep: acknowledge on /recorder/progress, '
          'every this much simulated time, the newest step of which every recorded stream has '
          'arrived (the plant waits for it, so nothing is lost under load); 0 = off', 0.0,
          3600.0),
    Param('fed_topics', None, '', 'lockstep: recorded topics taken from the producers\' blocks on '
          '/recorder/feed (stewart_ros.blocks) instead of subscribing them; the orchestrator sets '
          'them with each producer\'s record_feed_topics; each must be among topics',
          kind='str[]'),
    CPU_AFFINITY_PARAM,
)


@dataclass(frozen=True)
class RecorderConfig:
    """Recorder parameters, read once (units in :data:`PARAMETERS`)."""

    output: Path
    topics: tuple[str, ...]
    max_rate_hz: float
    topic_max_rate_hz: Mapping[str, float]
    chunk_size_bytes: int
    flush_period_s: float
    queue_depth: int
    log_time: str
    discovery_period_s: float
    custom_data: Mapping[str, str]
    lockstep_ack_period_s: float
    fed_topics: frozenset[str] = frozenset()
    cpu_affinity: tuple[int, ...] = ()


def recorder_config(values: Mapping[str, Any]) -> RecorderConfig:
    """Build the config from validated parameter values; ParameterError names a bad one."""
    output = values['output'] or str(default_bag_path())
    topics = tuple(t for t in values['topics'] if t)
    if not topics:
        raise ParameterError('parameter topics: empty list; name at least one topic')
    for topic in topics:
        if not topic.startswith('/'):
            raise ParameterError(f'parameter topics: {topic!r} is not an absolute topic name')
    fed = frozenset(t for t in (values.get('fed_topics') or ()) if t)
    for topic in sorted(fed):
        if topic not in topics or topic not in SUITE_TOPICS:
            raise ParameterError(f'parameter fed_topics: {topic!r} is not a suite topic among '
                                 'topics (the feed carries only those)')
    if Path(output).exists():
        raise ParameterError(f'parameter output: {output} exists already; rosbag2 bags are '
                             'never overwritten')
    return RecorderConfig(
        output=Path(output), topics=topics, max_rate_hz=float(values['max_rate_hz']),
        topic_max_rate_hz=parse_topic_rates(values['topic_max_rate_hz']),
        chunk_size_bytes=int(values['chunk_size_bytes']),
        flush_period_s=float(values['flush_period_s']), queue_depth=int(values['queue_depth']),
        log_time=values['log_time'], discovery_period_s=float(values['discovery_period_s']),
        custom_data=parse_key_values(values['custom_data'], 'custom_data'),
        lockstep_ack_period_s=float(values['lockstep_ack_period_s']), fed_topics=fed,
        cpu_affinity=tuple(int(c) for c in values.get('cpu_affinity') or ()))


def offered_qos_of(topic: str) -> list[Any]:
    """Return the offered-QoS metadata of a suite topic: its publisher's profile (table)."""
    q = SUITE_TOPICS[topic][1]
    return [qos_from_values(q.history.value, q.depth, q.reliability.value, q.durability.value,
                            liveliness=q.liveliness.value)]


class Recorder(Node):
    """Record topics into a rosbag2 MCAP bag; see the module docstring."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('recorder', **kwargs)
        self.config = recorder_config(declare_parameters(self, PARAMETERS))
        pin_process(self.config.cpu_affinity, partial(log_to, self.get_logger()), 'recorder')

        self._bag = BagWriter(self.config.output, chunk_size_bytes=self.config.chunk_size_bytes,
                              custom_data=self._custom_data()).open()
        try:
            self._setup()
        except BaseException:
            # A signal (or an error) while the node is still being built: the bag opened above
            # is closed all the same, complete and readable.
            self._bag.close()
            raise

    def _custom_data(self) -> dict[str, str]:
        """Return the bag's custom data: the configured entries, the namespace when not root.

        The bag stores the suite names (``/legs/state``) in every namespace, so a platform's
        bag reads, compares and analyses like any other; where it was recorded is said here.
        """
        custom = dict(self.config.custom_data)
        if self.get_namespace() != T.ROOT_NAMESPACE:
            custom.setdefault(NAMESPACE_KEY, self.get_namespace())
        return custom

    def _setup(self) -> None:
        self._limiters = {t: RateLimiter(self._rate_for(t, self.config)) for t in
                          self.config.topics}
        self._types: dict[str, str] = {}
        self._stamped: dict[str, bool] = {}
        self._subs: dict[str, Any] = {}
        self._counts: dict[str, int] = {t: 0 for t in self.config.topics}
        self._warned: set[str] = set()
        self.reporter = LockstepReporter(self, 'recorder', self.config.topics, 3600.0,
                                         period_s=REPORT_PERIOD_S)
        # Lockstep acknowledgements: the newest stamp every recorded stream has reached.
        self._newest_keys = frozenset(T.acknowledged_streams(self.config.topics))
        self._newest: dict[str, int] = {}
        self._acked_ns = -1
        self._ack_period_ns = int(round(self.config.lockstep_ack_period_s * 1e9))
        if self._ack_period_ns:
            self._ack_pub = self.create_publisher(
                ClockMsg, T.endpoint_name(T.TOPIC_RECORDER_PROGRESS), T.QOS_PROGRESS)
        self._pending = [t for t in self.config.topics if t not in SUITE_TOPICS]
        for topic in self.config.topics:
            if topic in self.config.fed_topics:
                self._types[topic] = SUITE_TOPICS[topic][0]
                self._stamped[topic] = has_leading_stamp(self._bag.typestore, self._types[topic])
            elif topic in SUITE_TOPICS:
                msgtype, qos = SUITE_TOPICS[topic]
                self._subscribe(topic, msgtype, self._deep(qos))
        if self.config.fed_topics:
            self._feed_sequence: dict[str, int] = {}
            self.create_subscription(MessageBlock, T.endpoint_name(T.TOPIC_RECORDER_FEED),
                                     self._on_block, self._deep(T.QOS_BLOCKS), raw=True)
        if self._pending:
            self._discover()
            self._discovery_timer = self.create_timer(self.config.discovery_period_s,
                                                      self._discover)
        if self.config.flush_period_s > 0:
            # Wall clock (not sim time): a stalled simulation must still flush.
            from rclpy.clock import Clock, ClockType

            self._flush_timer = self.create_timer(self.config.flush_period_s, self._flush,
                                                  clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.get_logger().info(f'Recording {len(self.config.topics)} topics to '
                               f'{self.config.output} (log time: {self.config.log_time})')

    @staticmethod
    def _rate_for(topic: str, config: RecorderConfig) -> float:
        return config.topic_max_rate_hz.get(topic, config.max_rate_hz)

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        rates = dict(self.config.topic_max_rate_hz)
        max_rate = self.config.max_rate_hz
        for p in params:
            if p.name == 'max_rate_hz':
                if not (isinstance(p.value, float) and p.value >= 0.0):
                    return SetParametersResult(
                        successful=False, reason=f'max_rate_hz must be >= 0 Hz, got {p.value}')
                max_rate = p.value
            elif p.name == 'topic_max_rate_hz':
                try:
                    rates = parse_topic_rates(p.value)
                except ParameterError as err:
                    return SetParametersResult(successful=False, reason=str(err))
        from dataclasses import replace

        self.config = replace(self.config, max_rate_hz=max_rate, topic_max_rate_hz=rates)
        for topic, limiter in self._limiters.items():
            limiter.set_rate(self._rate_for(topic, self.config))
        return SetParametersResult(successful=True)

    def _deep(self, qos: QoSProfile) -> QoSProfile:
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.config.queue_depth,
                          reliability=qos.reliability, durability=qos.durability)

    # subscriptions ---------------------------------------------------------------------------
    def _subscribe(self, topic: str, msgtype: str, qos: QoSProfile) -> None:
        try:
            cls = message_class(msgtype)
        except (ImportError, AttributeError, ValueError) as err:
            self.get_logger().error(f'Cannot record {topic}: no Python class for {msgtype} '
                                    f'({err})')
            return
        self._types[topic] = msgtype
        self._stamped[topic] = has_leading_stamp(self._bag.typestore, msgtype)
        # A suite topic in this node's namespace (its bag name stays the suite name).
        self._subs[topic] = self.create_subscription(
            cls, T.endpoint_name(topic), partial(self._on_message, topic), qos, raw=True)
        self.get_logger().debug(f'Subscribed to {topic} [{msgtype}]')

    def _discover(self) -> None:
        """Subscribe to pending non-suite topics once a publisher shows their type and QoS."""
        if not self._pending:
            return
        types = dict(self.get_topic_names_and_types())
        for topic in list(self._pending):
            infos = self.get_publishers_info_by_topic(topic)
            if topic not in types or not infos:
                continue
            reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
            latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                          for i in infos)
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST, depth=self.config.queue_depth,
                reliability=ReliabilityPolicy.RELIABLE if reliable
                else ReliabilityPolicy.BEST_EFFORT,
                durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                else DurabilityPolicy.VOLATILE)
            self._pending.remove(topic)
            self._subscribe(topic, types[topic][0], qos)

    def _offered_qos(self, topic: str) -> list[Any]:
        if topic in SUITE_TOPICS:
            # The suite's publishers offer exactly the table's profile; taking it from the
            # table makes the metadata the same whatever discovery reports, and the same as
            # the in-process engine's.
            return offered_qos_of(topic)
        out = []
        for info in self.get_publishers_info_by_topic(topic):
            q = info.qos_profile
            out.append(qos_from_values(
                q.history.value, q.depth, q.reliability.value, q.durability.value,
                deadline_ns=q.deadline.nanoseconds, lifespan_ns=q.lifespan.nanoseconds,
                liveliness=q.liveliness.value,
                liveliness_lease_ns=q.liveliness_lease_duration.nanoseconds,
                avoid_ros_namespace_conventions=q.avoid_ros_namespace_conventions))
        return out

    def _on_message(self, topic: str, data: bytes) -> None:
        if not self._bag.is_open:
            return
        self.reporter.count(topic)        # received (the orchestrator compares with published)
        stamp_ns = stamp_ns_from_cdr(data) if self._stamped.get(topic) else None
        if stamp_ns is None or self.config.log_time != 'header':
            receive_ns = self.get_clock().now().nanoseconds
        else:
            receive_ns = stamp_ns             # not needed: the stamp is the log time
        message_ns = receive_ns if stamp_ns is None else stamp_ns
        if self._ack_period_ns and stamp_ns is not None and topic in self._newest_keys:
            self._acknowledge(topic, stamp_ns)
        if not self._limiters[topic].accept(message_ns):
            return
        log_ns = message_ns if self.config.log_time == 'header' else receive_ns
        self._to_bag(topic, 1, partial(self._bag.write, topic, log_ns, data))

    def _to_bag(self, topic: str, n: int, write: Callable[[], None]) -> None:
        """Write ``n`` messages of ``topic`` by ``write()`` (the topic added first), counted.

        A write that fails is logged once per topic, not per message, and the run goes on.
        """
        try:
            if not self._bag.has_topic(topic):
                self._bag.add_topic(topic, self._types[topic], self._offered_qos(topic))
            write()
            self._counts[topic] += n
        except (BagError, OSError) as err:
            if topic not in self._warned:
                self._warned.add(topic)
                self.get_logger().error(f'Cannot write {topic} to {self.config.output}: {err}')

    def _on_block(self, data: bytes) -> None:
        """Write a producer's block: each message as if received on its topic.

        A topic's messages in the block are written at once (:meth:`_write_rows`) when they
        are all one size and need nothing per message (stamped, header log time, no rate
        limit); the others go through :meth:`_on_message`. Each topic keeps its order; the
        order across topics within a block is not a topic's content (compare_bags_exact).
        """
        try:
            block = decode_block_arrays(data)
        except WireError as err:
            self.get_logger().error(f'malformed {T.TOPIC_RECORDER_FEED} block ignored: {err}')
            return
        expected = self._feed_sequence.get(block.publisher, 0)
        if block.sequence != expected:
            # Reliable and within the plant's window this does not happen; if it does, the
            # end-of-run counts name the topics that lost messages.
            self.get_logger().error(
                f'{T.TOPIC_RECORDER_FEED}: block {block.sequence} of {block.publisher} after '
                f'{expected - 1}: {block.sequence - expected} block(s) lost')
        self._feed_sequence[block.publisher] = block.sequence + 1
        for i, topic in enumerate(block.topics):
            if topic not in self.config.fed_topics:
                if topic not in self._warned:
                    self._warned.add(topic)
                    self.get_logger().warning(f'{T.TOPIC_RECORDER_FEED}: {topic} from '
                                              f'{block.publisher} is not a fed topic; not '
                                              'recorded')
                continue
            rows = block.rows_of(i) if self._writes_rows(topic) else None
            if rows is None or not self._write_rows(topic, rows):
                for message in block.messages_of(i):
                    self._on_message(topic, message)

    def _writes_rows(self, topic: str) -> bool:
        """Whether ``topic``'s messages may be written a block at a time (:meth:`_on_block`)."""
        return (self._bag.is_open and bool(self._stamped.get(topic))
                and self.config.log_time == 'header'
                and self._limiters[topic].max_rate_hz == 0.0)

    def _write_rows(self, topic: str, rows: Any) -> bool:
        """Write one topic's messages of a block as :meth:`_on_message` would, one call.

        False (nothing done) when a message's stamp is not a plain CDR stamp: the caller then
        hands each to :meth:`_on_message`.
        """
        stamps = stamps_ns_of_rows(rows)
        if stamps is None:
            return False
        n = len(rows)
        self.reporter.count(topic, n)
        if self._ack_period_ns and topic in self._newest_keys:
            self._acknowledge(topic, int(stamps[-1]))
        self._to_bag(topic, n, partial(self._bag.write_block, topic, stamps, rows))
        return True

    def _acknowledge(self, topic: str, stamp_ns: int) -> None:
        """Publish the newest stamp every recorded stream has reached, every ack period."""
        self._newest[topic] = stamp_ns
        if len(self._newest) < len(self._newest_keys):
            return                       # some stream has not delivered anything yet
        reached = min(self._newest.values())
        if reached - self._acked_ns >= self._ack_period_ns:
            self._acked_ns = reached
            self._ack_pub.publish(encode_clock(reached))

    def _flush(self) -> None:
        if self._bag.is_open:
            try:
                self._bag.flush()
            except OSError as err:
                self.get_logger().error(f'Cannot flush {self.config.output}: {err}')

    # shutdown --------------------------------------------------------------------------------
    @property
    def message_counts(self) -> dict[str, int]:
        """Messages written so far, per topic."""
        return dict(self._counts)

    def close_bag(self) -> None:
        """Write the last chunk, the summary and metadata.yaml (idempotent)."""
        if self._bag.is_open:
            self._bag.close()
            text = f'Closed {self.config.output}: {sum(self._counts.values())} messages'
            if self.context.ok():
                self.get_logger().info(text)
            else:  # after SIGINT/SIGTERM the context is down: /rosout cannot take it
                print(f'[recorder] {text}', file=sys.stderr, flush=True)

    def destroy_node(self) -> None:
        """Close the bag, then destroy the node."""
        self.close_bag()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Run the recorder until SIGINT/SIGTERM, then close the bag; exit 2 on bad parameters."""
    return run_node(Recorder, 'recorder', args, parameters=PARAMETERS)


if __name__ == '__main__':
    sys.exit(main())

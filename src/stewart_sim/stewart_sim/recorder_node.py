"""`recorder`: record suite topics into a rosbag2 bag (MCAP, Jazzy layout) from rclpy.

The node subscribes with ``raw=True`` (it never deserialises), and writes each message's CDR
bytes with :class:`stewart_sim.bag_io.BagWriter`. Each topic's connection is created at its
first message, with the QoS profiles its publishers offer (``get_publishers_info_by_topic``),
so ``ros2 bag play`` and our ``replay`` can republish with matching QoS.

Log time (the time a message is stored under) follows rosbag2: the receive time on the node's
clock, i.e. simulated time when ``use_sim_time`` is true (``log_time:=receive``). With
``log_time:=header`` the message's own ``header.stamp`` (or ``Clock.clock``) is used instead,
which makes lockstep bags identical from run to run; types without a stamp fall back to the
receive time. Analysis and regression align by header stamp either way.

Suite topics (``stewart_control.topics``) are subscribed at once with the suite's QoS; other
topics are subscribed when a publisher appears, with a QoS adapted to it (as rosbag2 does).
SIGINT and SIGTERM close the bag cleanly (last chunk, MCAP summary, ``metadata.yaml``); after a
SIGKILL the complete chunks remain readable and ``bag_io.recover_bag`` restores the bag.
"""
from __future__ import annotations

import importlib
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from stewart_control.ros_params import descriptor
from stewart_control.spin import spin
from stewart_control import topics as T
from stewart_model.errors import ParameterError
from stewart_sim.bag_io import (DEFAULT_CHUNK_SIZE_BYTES, BagError, BagWriter, RateLimiter,
                                has_leading_stamp, qos_from_values, stamp_ns_from_cdr)

__all__ = ['SUITE_TOPICS', 'DEFAULT_TOPICS', 'RecorderConfig', 'Recorder', 'parse_key_values',
           'parse_topic_rates', 'default_bag_path', 'message_class', 'main']

# Suite topics: type and the QoS their publishers use (topics.py is the one source of names).
SUITE_TOPICS: dict[str, tuple[str, QoSProfile]] = {
    T.TOPIC_CLOCK: ('rosgraph_msgs/msg/Clock', T.QOS_CLOCK),
    T.TOPIC_DEMAND: ('stewart_interfaces/msg/PlatformMotion', T.QOS_STREAM),
    T.TOPIC_TRUE_MOTION: ('stewart_interfaces/msg/PlatformMotion', T.QOS_STREAM),
    T.TOPIC_LEG_STATE: ('stewart_interfaces/msg/LegState', T.QOS_STREAM),
    T.TOPIC_JOINT_STATES: ('sensor_msgs/msg/JointState', T.QOS_STREAM),
    T.TOPIC_DEMAND_JOINT_STATES: ('sensor_msgs/msg/JointState', T.QOS_STREAM),
    T.TOPIC_CURRENTS: ('stewart_interfaces/msg/ActuatorCurrents', T.QOS_STREAM),
    T.TOPIC_POSE_ESTIMATE: ('stewart_interfaces/msg/PoseEstimate', T.QOS_STREAM),
    T.TOPIC_CONTROLLER_STATUS: ('stewart_interfaces/msg/ControllerStatus', T.QOS_STATUS),
    T.TOPIC_PLANT_STATUS: ('stewart_interfaces/msg/PlantStatus', T.QOS_STATUS),
    T.TOPIC_TRAJECTORY_STATUS: ('stewart_interfaces/msg/TrajectoryStatus', T.QOS_STATUS),
    T.TOPIC_MARKERS: ('visualization_msgs/msg/MarkerArray', T.QOS_DISPLAY),
}
# Markers are display-only and large: not recorded unless asked for.
DEFAULT_TOPICS = tuple(t for t in SUITE_TOPICS if t != T.TOPIC_MARKERS)
LOG_TIME_CHOICES = ('receive', 'header')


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


def message_class(msgtype: str) -> Any:
    """Import the rclpy message class of ``pkg/msg/Name``."""
    pkg, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


@dataclass(frozen=True)
class RecorderConfig:
    """Recorder parameters, read once (see the parameter descriptors for units)."""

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


_descriptor = descriptor


class Recorder(Node):
    """Record topics into a rosbag2 MCAP bag; see the module docstring."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('recorder', **kwargs)
        sa = ParameterType.PARAMETER_STRING_ARRAY
        self.declare_parameter('output', '', _descriptor(
            'Bag directory to create (must not exist); empty: rosbag2_<date>-<time> in the '
            'working directory'))
        self.declare_parameter('topics', list(DEFAULT_TOPICS), _descriptor(
            'Absolute topic names to record (default: every suite topic but the markers)'))
        self.declare_parameter('max_rate_hz', 0.0, _descriptor(
            'Keep at most this many messages per second per topic, in message time (Hz); '
            '0 keeps all', read_only=False, fmin=0.0, fmax=1e6))
        self.declare_parameter('topic_max_rate_hz', [''], ParameterDescriptor(
            type=sa, description="Per-topic overrides of max_rate_hz, entries '/topic=RATE' "
            '(Hz; 0 keeps all)', read_only=False))
        self.declare_parameter('chunk_size_bytes', DEFAULT_CHUNK_SIZE_BYTES, _descriptor(
            'MCAP chunk size (bytes, uncompressed); a chunk is written to disk when full',
            imin=1024, imax=1 << 30))
        self.declare_parameter('flush_period_s', 1.0, _descriptor(
            'Wall-clock period to write the pending chunk even when not full (s); bounds what '
            'a SIGKILL loses; 0 disables', fmin=0.0, fmax=3600.0))
        self.declare_parameter('queue_depth', 1000, _descriptor(
            'Subscription queue depth (messages) so that bursts are not dropped', imin=1,
            imax=1_000_000))
        self.declare_parameter('log_time', 'receive', _descriptor(
            "Log time of each message: 'receive' (node clock at reception, rosbag2's "
            "convention) or 'header' (header.stamp / Clock.clock; receive time otherwise)"))
        self.declare_parameter('discovery_period_s', 0.5, _descriptor(
            'Period to look for publishers of non-suite topics (s)', fmin=0.01, fmax=60.0))
        self.declare_parameter('custom_data', [''], ParameterDescriptor(
            type=sa, description="Entries 'key=value' stored in metadata.yaml custom_data",
            read_only=True))
        self.config = self._read_config()

        self._bag = BagWriter(self.config.output, chunk_size_bytes=self.config.chunk_size_bytes,
                              custom_data=self.config.custom_data).open()
        self._limiters = {t: RateLimiter(self._rate_for(t, self.config)) for t in
                          self.config.topics}
        self._types: dict[str, str] = {}
        self._stamped: dict[str, bool] = {}
        self._subs: dict[str, Any] = {}
        self._counts: dict[str, int] = {t: 0 for t in self.config.topics}
        self._warned: set[str] = set()
        self._pending = [t for t in self.config.topics if t not in SUITE_TOPICS]
        for topic in self.config.topics:
            if topic in SUITE_TOPICS:
                msgtype, qos = SUITE_TOPICS[topic]
                self._subscribe(topic, msgtype, self._deep(qos))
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

    # configuration ---------------------------------------------------------------------------
    def _read_config(self) -> RecorderConfig:
        g = self.get_parameter
        output = g('output').value or str(default_bag_path())
        topics = tuple(t for t in g('topics').value if t)
        if not topics:
            raise ParameterError('topics: empty list; name at least one topic')
        for topic in topics:
            if not topic.startswith('/'):
                raise ParameterError(f'topics: {topic!r} is not an absolute topic name')
        log_time = g('log_time').value
        if log_time not in LOG_TIME_CHOICES:
            raise ParameterError(f'log_time: {log_time!r} is not one of {LOG_TIME_CHOICES}')
        if Path(output).exists():
            raise ParameterError(f'output: {output} exists already; rosbag2 bags are never '
                                 'overwritten')
        return RecorderConfig(
            output=Path(output), topics=topics, max_rate_hz=float(g('max_rate_hz').value),
            topic_max_rate_hz=parse_topic_rates(g('topic_max_rate_hz').value),
            chunk_size_bytes=int(g('chunk_size_bytes').value),
            flush_period_s=float(g('flush_period_s').value),
            queue_depth=int(g('queue_depth').value), log_time=log_time,
            discovery_period_s=float(g('discovery_period_s').value),
            custom_data=parse_key_values(g('custom_data').value, 'custom_data'))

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
        self._subs[topic] = self.create_subscription(
            cls, topic, lambda data, t=topic: self._on_message(t, data), qos, raw=True)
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
        out = []
        for info in self.get_publishers_info_by_topic(topic):
            q = info.qos_profile
            out.append(qos_from_values(
                q.history.value, q.depth, q.reliability.value, q.durability.value,
                deadline_ns=q.deadline.nanoseconds, lifespan_ns=q.lifespan.nanoseconds,
                liveliness=q.liveliness.value,
                liveliness_lease_ns=q.liveliness_lease_duration.nanoseconds,
                avoid_ros_namespace_conventions=q.avoid_ros_namespace_conventions))
        if not out and topic in SUITE_TOPICS:  # publisher already gone: the suite's profile
            q = SUITE_TOPICS[topic][1]
            out.append(qos_from_values(q.history.value, q.depth, q.reliability.value,
                                       q.durability.value, liveliness=q.liveliness.value))
        return out

    def _on_message(self, topic: str, data: bytes) -> None:
        if not self._bag.is_open:
            return
        receive_ns = self.get_clock().now().nanoseconds
        stamp_ns = stamp_ns_from_cdr(data) if self._stamped.get(topic) else None
        message_ns = receive_ns if stamp_ns is None else stamp_ns
        if not self._limiters[topic].accept(message_ns):
            return
        log_ns = message_ns if self.config.log_time == 'header' else receive_ns
        try:
            if not self._bag.has_topic(topic):
                self._bag.add_topic(topic, self._types[topic], self._offered_qos(topic))
            self._bag.write(topic, log_ns, data)
            self._counts[topic] += 1
        except (BagError, OSError) as err:
            if topic not in self._warned:  # once per topic, not per message
                self._warned.add(topic)
                self.get_logger().error(f'Cannot write {topic} to {self.config.output}: {err}')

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
    """Run the recorder until SIGINT/SIGTERM, then close the bag; exit 1 on bad parameters."""
    rclpy.init(args=args)
    node = None
    try:
        node = Recorder()
        spin(node)
    except (ParameterError, BagError) as err:
        print(f'recorder: {err}', file=sys.stderr)
        return 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())

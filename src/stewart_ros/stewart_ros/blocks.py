"""Messages handed to one reader in blocks: the lockstep recorder's feed, the demand blocks.

A lockstep step's own messages are two: the plant's LegState to the controller and its
ActuatorCurrents back, as in a 2-process ring. Every other delivery on the step path is a send
in the publisher and a wake-up of the receiving process on the machine's cores, preempting the
plant and the controller (docs/PERFORMANCE.md, *Lockstep over DDS: fewer deliveries per step*).
Two of them come a block at a time instead, as ``stewart_interfaces/msg/MessageBlock`` (each
message's CDR as published, in order; the reader takes each as if received on its topic):

* **The recorder's feed** (``/recorder/feed``, :class:`RecordFeed`): the producers still publish
  every message on its topic, for the peer and any tool that subscribes, and append a copy of
  those the run records to a block, handed over every :data:`FEED_BLOCK_STEPS` steps of
  simulated time or :data:`FEED_BLOCK_MESSAGES` messages, whichever comes first, and at the
  node's finish. The recorder writes them as if it had received them one by one, so the bag is
  the bag it recorded before, message for message. A wall timer
  (:data:`FEED_FLUSH_PERIOD_S`) only hands over a partial block (a status published while the
  loop waits, say): *when*, never *what*. Nothing is sent before the node's start gate opens
  (it names the recorder among the feed's readers), so the statuses a node publishes as it
  configures reach the recorder in its first block.
* **The demand blocks** (``/platform/demand_blocks``): the trajectory answers a ``/clock`` tick
  with the demands of the next steps of its look-ahead (ten at the orchestrator's 100 Hz clock);
  it publishes each on ``/platform/demand`` as before and all of them, in one block, to the
  controller, which takes them in order as it took each demand.

The orchestrator (``stewart_sim.engines.scenario``) sets both up for lockstep runs: each
producer's ``record_feed_topics`` (the recorded topics it publishes) and the recorder's
``fed_topics``; the trajectory's and the controller's ``demand_blocks``. Realtime runs, users'
own recorders and nodes started alone take every message on its topic.

The block's CDR is written here (as :mod:`stewart_ros.wire` writes the per-step messages);
``test/ros/test_blocks.py`` holds it to ``rclpy.serialization`` of the message.
"""
from __future__ import annotations

import struct
from typing import Any, Iterable, NamedTuple, Optional, Protocol, Sequence

import numpy as np
from numpy.typing import NDArray

from stewart_model.errors import ParameterError

from .names import FEED_BLOCK_MESSAGES, FEED_BLOCK_STEPS
from .params import Param
from .wire import CDR_HEADER, WireError, pad4

__all__ = ['FeedBlock', 'BlockArrays', 'encode_block', 'encode_messages', 'decode_block',
           'decode_block_arrays', 'RecordFeed',
           'FEED_FLUSH_PERIOD_S', 'FEED_TOPICS_PARAM', 'DEMAND_BLOCKS_PARAM', 'feed_topics']

#: Each producer's parameter (plant, controller, trajectory): what it feeds the recorder.
FEED_TOPICS_PARAM = Param(
    'record_feed_topics', None, '', 'lockstep: recorded topics this node also hands the '
    'recorder in blocks on /recorder/feed (stewart_ros.blocks; the orchestrator sets them and '
    "the recorder's fed_topics); empty = none", kind='str[]')

#: The trajectory's and the controller's parameter: the demands by /platform/demand_blocks.
DEMAND_BLOCKS_PARAM = Param(
    'demand_blocks', False, '', 'lockstep: the demands go to the controller in blocks on '
    '/platform/demand_blocks (stewart_ros.blocks), one every few /clock ticks, before the '
    'controller needs them; the controller takes them there instead of from /platform/demand '
    '(then sent only while something subscribes); the orchestrator sets it on both, and the '
    "trajectory's start gate to /platform/demand_blocks=controller")


def feed_topics(values: Sequence[str] | None, published: Iterable[str],
                param: str = FEED_TOPICS_PARAM.name) -> tuple[str, ...]:
    """Check a feed's topics: each one the node publishes; ParameterError names one that is not."""
    topics = tuple(t for t in (values or ()) if t)
    own = set(published)
    for topic in topics:
        if topic not in own:
            raise ParameterError(f'parameter {param}: {topic!r} is not a topic this node '
                                 f'publishes ({", ".join(sorted(own))})')
    return topics

#: Wall-clock period of handing a partial block over (when, never what).
FEED_FLUSH_PERIOD_S = 0.05
_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')        # builtin_interfaces/Time: sec, nanosec


class FeedBlock(NamedTuple):
    """A decoded ``MessageBlock``: who sent it, its number, and its ``(topic, CDR bytes)``."""

    publisher: str
    sequence: int
    messages: list[tuple[str, bytes]]


def _align4(buf: bytearray) -> None:
    buf.extend(b'\x00' * ((-len(buf)) % 4))


def _put_string(buf: bytearray, text: str) -> None:
    if '\x00' in text:      # a ROS string is a C string: rcl would cut it at the NUL
        raise WireError(f'MessageBlock: {text!r} holds a NUL character')
    raw = text.encode() + b'\x00'
    _align4(buf)
    buf += _U32.pack(len(raw))
    buf += raw


def encode_block(publisher: str, sequence: int, topics: Sequence[str],
                 topic_index: bytes | bytearray, end_byte: Sequence[int],
                 data: bytes | bytearray) -> bytes:
    """``stewart_interfaces/MessageBlock`` bytes (CDR, as rclpy serializes the message)."""
    buf = bytearray()                                  # the payload, after the CDR header
    _put_string(buf, publisher)
    _align4(buf)
    buf += struct.pack('<II', int(sequence), len(topics))
    for topic in topics:
        _put_string(buf, topic)
    _align4(buf)
    buf += _U32.pack(len(topic_index))
    buf += topic_index
    _align4(buf)
    buf += _U32.pack(len(end_byte))
    buf += np.asarray(end_byte, dtype='<u4').tobytes()
    buf += _U32.pack(len(data))                        # uint32s end aligned
    buf += data
    return pad4(CDR_HEADER + bytes(buf))


def encode_messages(publisher: str, sequence: int,
                    messages: Sequence[tuple[str, bytes]]) -> bytes:
    """``MessageBlock`` bytes of ``(topic, CDR bytes)`` pairs, in their order."""
    topics: list[str] = []
    index = bytearray()
    ends: list[int] = []
    size = 0
    for topic, data in messages:
        if topic not in topics:
            topics.append(topic)
        index.append(topics.index(topic))
        size += len(data)
        ends.append(size)
    return encode_block(publisher, sequence, topics, index, ends,
                        b''.join(data for _, data in messages))


class _Reader:
    """Read CDR fields of a payload, each checked against the message's length."""

    def __init__(self, data: bytes) -> None:
        if len(data) < 4 or data[:2] != CDR_HEADER[:2]:
            raise WireError(f'MessageBlock: {len(data)} bytes, not little-endian CDR')
        self.data, self.pos = data, 4

    def take(self, size: int, align: int, what: str) -> bytes:
        self.pos += (-(self.pos - 4)) % align
        end = self.pos + size
        if size < 0 or end > len(self.data):
            raise WireError(f'MessageBlock: {what} ({size} bytes at {self.pos}) beyond the '
                            f'{len(self.data)}-byte message')
        out, self.pos = self.data[self.pos:end], end
        return out

    def u32(self, what: str) -> int:
        return int(_U32.unpack(self.take(4, 4, what))[0])

    def string(self, what: str) -> str:
        raw = self.take(self.u32(f'{what} length'), 1, what)
        if not raw or raw[-1:] != b'\x00':
            raise WireError(f'MessageBlock: {what} is not a NUL-terminated string')
        return raw[:-1].decode()


class BlockArrays(NamedTuple):
    """A decoded ``MessageBlock`` as arrays.

    Message ``j`` is on ``topics[topic_index[j]]``, its CDR bytes ``payload[starts[j]:ends[j]]``.
    """

    publisher: str
    sequence: int
    topics: list[str]
    topic_index: NDArray[np.uint8]
    starts: NDArray[np.int64]
    ends: NDArray[np.int64]
    payload: bytes

    def rows_of(self, topic_index: int) -> NDArray[np.uint8] | None:
        """Return the messages on ``topics[topic_index]`` as rows ``(n, size)``, if one size.

        None when their sizes differ (or there are none).
        """
        picked = np.flatnonzero(self.topic_index == topic_index)
        if not len(picked):
            return None
        sizes = self.ends[picked] - self.starts[picked]
        if np.any(sizes != sizes[0]):
            return None
        buf = np.frombuffer(self.payload, dtype=np.uint8)
        return buf[self.starts[picked][:, None] + np.arange(int(sizes[0]))]

    def messages_of(self, topic_index: int) -> list[bytes]:
        """Return the messages on ``topics[topic_index]``, in order."""
        return [self.payload[self.starts[j]:self.ends[j]]
                for j in np.flatnonzero(self.topic_index == topic_index)]


def decode_block_arrays(data: bytes) -> BlockArrays:
    """Decode a ``MessageBlock``; WireError names what is malformed (nothing is half-taken)."""
    r = _Reader(bytes(data))
    publisher = r.string('publisher')
    sequence = r.u32('sequence')
    topics = [r.string(f'topic {i}') for i in range(r.u32('topics count'))]
    index = np.frombuffer(r.take(r.u32('topic_index count'), 1, 'topic_index'), np.uint8)
    n_ends = r.u32('end_byte count')
    ends = np.frombuffer(r.take(4 * n_ends, 4, 'end_byte'), dtype='<u4').astype(np.int64)
    payload = r.take(r.u32('data count'), 1, 'data')
    if len(index) != len(ends):
        raise WireError(f'MessageBlock: {len(index)} topic indices for {len(ends)} messages')
    if np.any(index >= len(topics)):
        raise WireError(f'MessageBlock: a topic index beyond the {len(topics)} topics')
    starts = np.concatenate((np.zeros(1, np.int64), ends))[:-1]
    if len(ends) and (ends[-1] != len(payload) or np.any(ends < starts)):
        raise WireError('MessageBlock: message ends not increasing to the end of data')
    return BlockArrays(publisher, sequence, topics, index, starts, ends, payload)


def decode_block(data: bytes) -> FeedBlock:
    """Decode a ``MessageBlock`` into its ``(topic, CDR bytes)`` pairs, in order.

    WireError names what is malformed (nothing is half-taken).
    """
    b = decode_block_arrays(data)
    return FeedBlock(b.publisher, b.sequence,
                     [(b.topics[i], b.payload[s:e])
                      for i, s, e in zip(b.topic_index.tolist(), b.starts.tolist(),
                                         b.ends.tolist())])


class _Publisher(Protocol):
    def publish(self, msg: Any) -> None: ...


class _Gate(Protocol):
    @property
    def is_open(self) -> bool: ...


class RecordFeed:
    """One node's side of the feed (module docstring).

    ``add(topic, data)`` after each publish (``stewart_ros.lockstep.publish_outputs`` calls it
    through the node's reporter); ``flush()`` hands the block over, once :meth:`hold_until`'s
    gate is open. ``context_ok()`` tells a dying context (SIGINT) from a real failure.
    """

    def __init__(self, node_name: str, topics: Iterable[str], publisher: _Publisher,
                 dt_ns: int, context_ok: Any = lambda: True,
                 max_messages: int = FEED_BLOCK_MESSAGES,
                 span_steps: int = FEED_BLOCK_STEPS) -> None:
        self.topics = frozenset(topics)
        self.publisher = publisher
        self._name, self._context_ok = node_name, context_ok
        self._max_messages = int(max_messages)
        self._span_ns = int(span_steps) * int(dt_ns)
        self._gate: Optional[_Gate] = None
        #: Blocks handed over so far (the next block's ``sequence``).
        self.sequence = 0
        self._clear()

    def _clear(self) -> None:
        self._names: list[str] = []
        self._index: dict[str, int] = {}
        self._which = bytearray()
        self._ends: list[int] = []
        self._data = bytearray()
        self._first_ns: Optional[int] = None

    @property
    def pending(self) -> int:
        """Messages added and not yet handed over."""
        return len(self._ends)

    def hold_until(self, gate: _Gate) -> None:
        """Send nothing before ``gate`` is open (it waits for the recorder's reader)."""
        self._gate = gate

    def add(self, topic: str, data: bytes) -> None:
        """Append a message just published on ``topic`` (ignored unless the feed carries it)."""
        if topic not in self.topics:
            return
        i = self._index.get(topic)
        if i is None:
            i = self._index[topic] = len(self._names)
            self._names.append(topic)
        self._which.append(i)
        self._data += data
        self._ends.append(len(self._data))
        # Every suite message starts with its stamp (a Header or a Time); a block spans at most
        # span_steps of it, so the recorder's acknowledgements keep up with the plant's window.
        sec, nsec = _STAMP.unpack_from(data, 4) if len(data) >= 12 else (0, 0)
        stamp_ns = sec * 1_000_000_000 + nsec
        if self._first_ns is None:
            self._first_ns = stamp_ns
        if len(self._ends) >= self._max_messages or \
                stamp_ns - self._first_ns >= self._span_ns:
            self.flush()

    def flush(self) -> bool:
        """Hand the pending messages over; False when held (gate closed) or nothing is sent."""
        if not self._ends or self._gate is None or not self._gate.is_open:
            return False
        block = encode_block(self._name, self.sequence, self._names, self._which, self._ends,
                             self._data)
        try:
            self.publisher.publish(block)
        except Exception:  # noqa: BLE001 - RCLError / InvalidHandle on the dying context
            if self._context_ok():
                raise
            return False
        self.sequence += 1
        self._clear()
        return True

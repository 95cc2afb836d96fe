"""The lockstep recorder's feed (stewart_ros.blocks): its CDR, its blocks, when it hands them over.

The block's bytes are held to rclpy's serialisation of ``MessageBlock`` (``canonical_cdr``: zero
padding) and read back by ``deserialize_message``; the decoder refuses malformed blocks by
name; the producer side keeps every message in order, sends nothing before its gate opens,
and cuts blocks by message count and by simulated time (the recorder's acknowledgements must
keep up with the plant's window).
"""
from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message

from stewart_interfaces.msg import MessageBlock
from stewart_model.errors import ParameterError
from stewart_ros import wire
from stewart_ros.blocks import RecordFeed, decode_block, encode_block, feed_topics
from stewart_ros.names import FEED_BLOCK_MESSAGES, FEED_BLOCK_STEPS
from stewart_ros.types import canonical_cdr

topics_st = st.lists(st.sampled_from(['/legs/state', '/legs/currents', '/platform/demand',
                                      '/plant/status', '/a', '/bb/ccc']), min_size=1,
                     max_size=4, unique=True)
message_st = st.binary(min_size=0, max_size=40)


#: A ROS string is a C string: rcl stops at a NUL, so a node name never holds one (hypothesis
#: found that rclpy serializes 'a\x00b' as 'a'; nothing in the suite names a node so).
names_st = st.text(alphabet=st.characters(blacklist_characters='\x00'), max_size=12)


@settings(max_examples=80, deadline=None)
@given(names_st, st.integers(0, 2**32 - 1), topics_st, st.data())
def test_block_bytes_equal_rclpy_and_read_back(publisher, sequence, topics, data):
    picks = data.draw(st.lists(st.tuples(st.integers(0, len(topics) - 1), message_st),
                               max_size=8))
    index = bytes(i for i, _ in picks)
    payload = b''.join(m for _, m in picks)
    ends, end = [], 0
    for _, m in picks:
        end += len(m)
        ends.append(end)
    raw = encode_block(publisher, sequence, topics, index, ends, payload)
    msg = MessageBlock(publisher=publisher, sequence=sequence, topics=topics,
                      topic_index=list(index), end_byte=ends, data=list(payload))
    assert raw == canonical_cdr(msg)
    back = deserialize_message(raw, MessageBlock)
    assert (back.publisher, back.sequence, list(back.topics)) == (publisher, sequence, topics)
    block = decode_block(raw)
    assert (block.publisher, block.sequence) == (publisher, sequence)
    assert block.messages == [(topics[i], m) for i, m in picks]


def test_a_name_with_a_nul_is_refused_not_encoded_differently():
    with pytest.raises(wire.WireError, match='holds a NUL'):
        encode_block('pl\x00ant', 0, ['/a'], b'', [], b'')


def _good() -> bytes:
    return encode_block('plant', 3, ['/a', '/b'], bytes([0, 1]), [4, 8], b'12345678')


@pytest.mark.parametrize('raw, what', [
    (b'\x01\x00\x00\x00' + _good()[4:], 'not little-endian CDR'),
    (_good()[:30], 'beyond'),
    (encode_block('p', 0, ['/a'], bytes([1]), [2], b'xy'), 'topic index beyond'),
    (encode_block('p', 0, ['/a'], bytes([0, 0]), [2], b'xy'), '2 topic indices for 1'),
    (encode_block('p', 0, ['/a'], bytes([0, 0]), [2, 1], b'xy'), 'not increasing'),
    (encode_block('p', 0, ['/a'], bytes([0]), [3], b'xy'), 'not increasing'),
])
def test_a_malformed_block_is_refused_by_name(raw, what):
    with pytest.raises(wire.WireError, match=what):
        decode_block(raw)


class _Pub:
    def __init__(self) -> None:
        self.sent: list[bytes] = []

    def publish(self, data: bytes) -> None:
        self.sent.append(data)


class _Gate:
    is_open = False


DT_NS = 1_000_000


def _feed(**kw):
    pub, gate = _Pub(), _Gate()
    feed = RecordFeed('plant', ['/legs/state', '/plant/status'], pub, DT_NS, **kw)
    feed.hold_until(gate)
    return feed, pub, gate


def _messages(pub: _Pub) -> list[tuple[str, bytes]]:
    out = []
    for i, raw in enumerate(pub.sent):
        block = decode_block(raw)
        assert (block.publisher, block.sequence) == ('plant', i)
        out += block.messages
    return out


def test_the_feed_keeps_every_message_in_order_and_only_its_topics():
    feed, pub, gate = _feed()
    sent = []
    for k in range(300):
        legs = wire.encode_leg_state(k * DT_NS, [k] * 6, [0.0] * 6, [1.0] * 6)
        feed.add('/legs/state', legs)
        feed.add('/clock', wire.encode_clock(k * DT_NS))            # not fed: ignored
        sent.append(('/legs/state', legs))
        if k % 100 == 0:
            status = wire.encode_clock(k * DT_NS) + b'status'        # stamped like a Header
            feed.add('/plant/status', status)
            sent.append(('/plant/status', status))
        if k == 10:
            gate.is_open = True
    feed.flush()
    assert feed.pending == 0
    assert _messages(pub) == sent


def test_nothing_goes_before_the_gate_opens():
    feed, pub, gate = _feed()
    feed.add('/plant/status', wire.encode_clock(0))
    for k in range(200):
        feed.add('/legs/state', wire.encode_clock(k * DT_NS))
    assert pub.sent == [] and not feed.flush() and feed.pending == 201
    gate.is_open = True
    assert feed.flush() and feed.pending == 0 and len(_messages(pub)) == 201


def test_blocks_are_cut_by_simulated_time_and_by_count():
    feed, pub, gate = _feed()
    gate.is_open = True
    for k in range(10 * FEED_BLOCK_STEPS):          # one message a step: cut by time
        feed.add('/legs/state', wire.encode_clock(k * DT_NS))
    spans = [[wire.stamp_of(m) // DT_NS for _, m in decode_block(b).messages] for b in pub.sent]
    assert all(s[-1] - s[0] == FEED_BLOCK_STEPS for s in spans), spans[:2]
    assert sum(map(len, spans)) + feed.pending == 10 * FEED_BLOCK_STEPS
    feed, pub, gate = _feed()
    gate.is_open = True
    for k in range(3 * FEED_BLOCK_MESSAGES):        # many messages of one stamp: cut by count
        feed.add('/plant/status', wire.encode_clock(0))
    assert [len(decode_block(b).messages) for b in pub.sent] == [FEED_BLOCK_MESSAGES] * 3


def test_a_dying_context_drops_the_block_quietly_a_live_one_raises():
    class Broken:
        def publish(self, data):
            raise RuntimeError('publisher invalid')

    alive = [True]
    feed = RecordFeed('plant', ['/legs/state'], Broken(), DT_NS, context_ok=lambda: alive[0])
    feed.hold_until(type('G', (), {'is_open': True})())
    feed.add('/legs/state', wire.encode_clock(0))
    with pytest.raises(RuntimeError):
        feed.flush()
    alive[0] = False
    assert feed.flush() is False


def test_a_feed_names_a_topic_the_node_does_not_publish():
    assert feed_topics(None, ['/a']) == ()
    assert feed_topics(['/a', ''], ['/a', '/b']) == ('/a',)
    with pytest.raises(ParameterError, match="record_feed_topics: '/c' is not a topic"):
        feed_topics(['/c'], ['/a', '/b'])


@settings(max_examples=80, deadline=None)
@given(topics_st, st.data())
def test_block_arrays_give_each_topics_messages_in_order_and_as_rows(topics, data) -> None:
    """What the recorder writes a topic at a time: the same messages as decode_block's."""
    from stewart_ros.blocks import decode_block_arrays, encode_messages

    messages = data.draw(st.lists(st.tuples(st.sampled_from(topics), message_st), max_size=24))
    encoded = encode_messages('plant', 7, messages)
    block = decode_block_arrays(encoded)
    assert (block.publisher, block.sequence) == ('plant', 7)
    assert decode_block(encoded).messages == messages
    for i, topic in enumerate(block.topics):
        mine = [m for t, m in messages if t == topic]
        assert block.messages_of(i) == mine
        rows = block.rows_of(i)
        if len({len(m) for m in mine}) == 1:
            assert rows is not None and [r.tobytes() for r in rows] == mine
        else:
            assert rows is None                       # sizes differ: one at a time

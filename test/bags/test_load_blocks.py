"""The block decoding of a bag's per-step topics (raw CDR -> numpy, a topic at a time).

(a) :func:`stewart_ros.wire.decode_leg_state_rows` and its siblings against rosbags' own
    deserialisation of the same recorded bytes (an independent reader), field by field, bit for
    bit, on the committed reference bags;
(b) ``load_run`` and ``bag_facts`` by the block path equal the per-message path they fall back
    to: a bag whose frame_id changes half way (two message lengths per topic, so every block
    topic goes message by message) holds the same values as one that does not;
(c) a truncated message is refused with an error naming its topic, never a numpy traceback.
"""
from __future__ import annotations

import dataclasses
import math
import struct
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest

from stewart_model.errors import StewartError
from stewart_model.params import default_params_path
from stewart_ros import wire
from stewart_sim.analysis import load as L
from stewart_sim.analysis import verdict as V
from stewart_sim.bags import BagError, BagWriter, bag_custom_data, bag_topics, read_messages

ROOT = Path(__file__).resolve().parents[2]
REFERENCE_BAGS = [ROOT / 'bags' / s for s in ('heave_300mm', 'roll_13deg')]
LEGS, CURRENTS, DEMAND, TRUE = (L.TOPIC_LEG_STATE, L.TOPIC_CURRENTS, L.TOPIC_DEMAND,
                                L.TOPIC_TRUE_MOTION)
BLOCK_TOPICS = (DEMAND, TRUE, CURRENTS, LEGS)


def same_bits(a: Any, b: Any) -> bool:
    """Equal shape, dtype and bytes (NaNs compare by their bits)."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def messages(bag: Path, topic: str) -> tuple[list[bytes], list[Any]]:
    """Return a topic's raw CDR and rosbags' message objects of the same messages."""
    raw = [bytes(m.raw) for m in read_messages(bag, [topic], raw=True)]
    objects = [m.msg for m in read_messages(bag, [topic])]
    assert len(raw) == len(objects) > 100
    return raw, objects


def stamps(objects: list[Any]) -> np.ndarray:
    return np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in objects],
                    dtype=np.int64)


def flag_offset(leg: int) -> int:
    """Byte offset of leg ``leg``'s saturated flag in ActuatorCurrents (frame_id ``world``).

    Found from the encoder's output (the byte that one flag changes), not from its layout.
    """
    z = np.zeros(6)
    flags = [i == leg for i in range(6)]
    a, b = (wire.encode_currents(0, 0, z, z, z, f, z, z, z, 'm') for f in ([False] * 6, flags))
    return next(i for i, (x, y) in enumerate(zip(a, b)) if x != y)


def rows_of(objects: list[Any], get: Callable[[Any], Any], dtype: Any = np.float64
            ) -> np.ndarray:
    return np.array([np.asarray(get(m), dtype=dtype) for m in objects], dtype=dtype)


# ---------------------------------------------------------------------------------------------
# (a) against rosbags
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize('bag', REFERENCE_BAGS, ids=lambda p: p.name)
def test_leg_state_rows_equal_rosbags(bag: Path) -> None:
    raw, objects = messages(bag, LEGS)
    b = wire.decode_leg_state_rows(wire.stack_rows(raw, LEGS))
    assert same_bits(b.stamp_ns, stamps(objects))
    for name in ('length_m', 'velocity_m_s', 'force_n'):
        assert same_bits(getattr(b, name), rows_of(objects, lambda m: getattr(m, name))), name
    assert b.frame_id == objects[0].header.frame_id


@pytest.mark.parametrize('bag', REFERENCE_BAGS, ids=lambda p: p.name)
@pytest.mark.parametrize('topic', (DEMAND, TRUE))
def test_motion_fields_rows_equal_rosbags(bag: Path, topic: str) -> None:
    raw, objects = messages(bag, topic)
    b = wire.decode_motion_fields_rows(wire.stack_rows(raw, topic))
    assert same_bits(b.stamp_ns, stamps(objects))
    p = [m.pose.position for m in objects]
    o = [m.pose.orientation for m in objects]
    assert same_bits(b.position_m, np.array([[v.x, v.y, v.z] for v in p]))
    assert same_bits(b.orientation_xyzw, np.array([[v.x, v.y, v.z, v.w] for v in o]))
    for name in ('twist', 'accel'):
        want = np.array([[getattr(m, name).linear.x, getattr(m, name).linear.y,
                          getattr(m, name).linear.z, getattr(m, name).angular.x,
                          getattr(m, name).angular.y, getattr(m, name).angular.z]
                         for m in objects])
        assert same_bits(getattr(b, name), want), name
    pose = np.hstack([b.position_m, b.orientation_xyzw])
    assert len(np.unique(pose, axis=0)) > 100                   # a moving platform


@pytest.mark.parametrize('bag', REFERENCE_BAGS, ids=lambda p: p.name)
def test_currents_rows_equal_rosbags(bag: Path) -> None:
    raw, objects = messages(bag, CURRENTS)
    b = wire.decode_currents_rows(wire.stack_rows(raw, CURRENTS))
    assert same_bits(b.stamp_ns, stamps(objects))
    assert same_bits(b.step, np.array([int(m.step) for m in objects], dtype=np.int64))
    for name in ('total_a', 'feedforward_a', 'feedback_a', 'demanded_length_m',
                 'demanded_velocity_m_s', 'demanded_force_n'):
        assert same_bits(getattr(b, name), rows_of(objects, lambda m: getattr(m, name))), name
    assert same_bits(b.saturated, rows_of(objects, lambda m: m.saturated, bool))
    assert {b.feedforward_model} == {m.feedforward_model for m in objects}
    assert b.frame_id == objects[0].header.frame_id


def test_row_decoders_refuse_what_is_not_their_layout() -> None:
    zeros = np.zeros(6)
    legs = wire.encode_leg_state(5, zeros, zeros, zeros)
    cur = wire.encode_currents(5, 7, zeros, zeros, zeros, [False] * 6, zeros, zeros, zeros,
                               'rigid')
    with pytest.raises(wire.WireError, match='/legs/state: messages of 2 different lengths'):
        wire.stack_rows([legs, wire.encode_leg_state(5, zeros, zeros, zeros, 'world/spliced')],
                        '/legs/state')
    with pytest.raises(wire.WireError, match='/x: no messages'):
        wire.stack_rows([], '/x')
    same_length_other_frame = wire.encode_leg_state(5, zeros, zeros, zeros, 'wOrld')
    with pytest.raises(wire.WireError, match='string at byte 12 changes'):
        wire.decode_leg_state_rows(wire.stack_rows([legs, same_length_other_frame], 'x'))
    big_endian = b'\x00\x00' + legs[2:]
    with pytest.raises(wire.WireError, match='little-endian'):
        wire.decode_leg_state_rows(wire.stack_rows([legs, big_endian], 'x'))
    # a saturated flag byte of 2 and a step beyond int64: not guessed at
    at = flag_offset(0)
    with pytest.raises(wire.WireError, match='neither 0 nor 1'):
        wire.decode_currents_rows(wire.stack_rows([cur, cur[:at] + b'\x02' + cur[at + 1:]], 'x'))
    huge = wire.encode_currents(5, 2**63, zeros, zeros, zeros, [False] * 6, zeros, zeros, zeros,
                                'rigid')
    with pytest.raises(wire.WireError, match='beyond int64'):
        wire.decode_currents_rows(wire.stack_rows([cur, huge], 'x'))
    # without the trailing pad4 zeros (as rclpy may serialise) the block still decodes
    assert len(cur) == 344 and cur[-2:] == b'\x00\x00'
    assert wire.decode_currents_rows(wire.stack_rows([cur[:-2]], 'x')).step.tolist() == [7]
    with pytest.raises(wire.WireError, match='341-byte message'):
        wire.decode_currents_rows(wire.stack_rows([cur[:-3]], 'x'))


# ---------------------------------------------------------------------------------------------
# (b) the block path equals the per-message path
# ---------------------------------------------------------------------------------------------
def splice_frame(data: bytes) -> bytes:
    """Return the message with 8 more characters of frame_id (later fields shift by 8)."""
    (n,) = struct.unpack_from('<I', data, 12)
    return data[:12] + struct.pack('<I', n + 8) + data[16:15 + n] + b'/spliced' + data[15 + n:]


def edited_bag(tmp: Path, name: str, source: Path, *, splice_from: float | None = None,
               truncate: tuple[str, int] | None = None) -> Path:
    """Copy ``source`` with re-sends and saturations added (so that dedupe and counts bite).

    ``splice_from``: from this fraction of each block topic on, its frame_id is 8 characters
    longer (two lengths: the per-message path). ``truncate``: (topic, index) of a message cut
    short by 8 bytes.
    """
    topics = bag_topics(source)
    by_topic: dict[str, list[tuple[int, bytes]]] = {t: [] for t in topics}
    for m in read_messages(source, raw=True):
        by_topic[m.topic].append((m.log_time_ns, bytes(m.raw)))
    cur, at = by_topic[CURRENTS], flag_offset(1)
    for k in range(100, 110):       # leg 2 saturated on ten steps
        t, data = cur[k]
        cur[k] = (t, data[:at] + b'\x01' + data[at + 1:])
    # a re-send (same stamp, same step) with other content: a force, a demanded force, a rate
    for topic, byte in ((LEGS, -20), (CURRENTS, -20), (DEMAND, -60)):
        t, data = by_topic[topic][50]
        flipped = bytearray(data)
        flipped[byte] ^= 0x10
        by_topic[topic].insert(51, (t + 1, bytes(flipped)))
    for topic in BLOCK_TOPICS if splice_from is not None else ():
        msgs = by_topic[topic]
        first = int(splice_from * len(msgs))
        msgs[first:] = [(t, splice_frame(d)) for t, d in msgs[first:]]
    if truncate is not None:
        t, data = by_topic[truncate[0]][truncate[1]]
        by_topic[truncate[0]][truncate[1]] = (t, data[:-8])
    out = tmp / name
    with BagWriter(out, custom_data=bag_custom_data(source)) as bag:
        for topic, info in topics.items():
            bag.add_topic(topic, info.msgtype, info.offered_qos)
        for t, topic, data in sorted((t, topic, d) for topic, ms in by_topic.items()
                                     for t, d in ms):
            bag.write(topic, t, data)
    return out


def run_arrays(bag: Path) -> dict[str, Any]:
    run = L.load_run(bag)
    out: dict[str, Any] = {}
    for f in dataclasses.fields(run):
        value = getattr(run, f.name)
        if not dataclasses.is_dataclass(value):
            continue
        for g in dataclasses.fields(value):
            v = getattr(value, g.name)
            for key, col in (v.items() if isinstance(v, dict) else [(None, v)]):
                out[f'{f.name}.{g.name}' + (f'.{key}' if key else '')] = col
    return out


@pytest.fixture(scope='module')
def edited(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp('blocks')
    source = REFERENCE_BAGS[0]
    return {'block': edited_bag(tmp, 'block', source),
            'per_message': edited_bag(tmp, 'per_message', source, splice_from=0.5)}


def test_the_spliced_bag_cannot_go_by_blocks(edited: dict[str, Path]) -> None:
    for topic in BLOCK_TOPICS:
        raw = [m.raw for m in read_messages(edited['per_message'], [topic], raw=True)]
        with pytest.raises(wire.WireError, match='2 different lengths'):
            wire.stack_rows(raw, topic)
        wire.stack_rows([m.raw for m in read_messages(edited['block'], [topic], raw=True)],
                        topic)


def test_load_run_blocks_equal_the_per_message_path(edited: dict[str, Path]) -> None:
    block, per_message = run_arrays(edited['block']), run_arrays(edited['per_message'])
    assert block.keys() == per_message.keys()
    for key in block:
        if key == 'currents.feedforward_model':
            assert block[key] == per_message[key] and len(block[key]) > 100
        else:
            assert same_bits(block[key], per_message[key]), key
    # the edits are there: one re-send per topic dropped (the later kept), ten saturated steps
    n = len(list(read_messages(REFERENCE_BAGS[0], [LEGS], raw=True)))
    assert len(block['legs.stamp_ns']) == len(block['currents.step']) == n
    assert int(block['currents.saturated'][:, 1].sum()) == 10
    original = L.load_run(REFERENCE_BAGS[0])
    # the re-sends won
    assert not same_bits(original.legs.force_n, block['legs.force_n'])
    assert not same_bits(original.currents.demanded_force_n, block['currents.demanded_force_n'])
    assert not same_bits(original.demand.twist, block['demand.twist'])
    assert same_bits(original.true.pose, block['true.pose'])


def test_status_objects_from_raw_equal_rosbags_reading(edited: dict[str, Path],
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """The status topics decoded from the one raw pass equal rosbags' reading of the bag."""
    bag = edited['block']
    second_reads: list[Any] = []
    read_objects = L.read_objects
    monkeypatch.setattr(L, 'read_objects', lambda *a: second_reads.append(a) or read_objects(*a))
    fast, fast_facts = L.load_run(bag), V.bag_facts(bag, default_params_path())
    assert not second_reads                                     # one pass over the bag each
    assert len(fast.plant_status) > 10 and len(fast.controller_status) > 10
    monkeypatch.setattr(L, '_type_hashes', lambda bag: {})     # no hash: rosbags reads them
    slow = L.load_run(bag)
    assert V.bag_facts(bag, default_params_path()) == fast_facts
    assert len(second_reads) == 2
    for name in ('plant_status', 'controller_status'):
        a, b = getattr(fast, name), getattr(slow, name)
        assert same_bits(a.stamp_ns, b.stamp_ns) and a.values.keys() == b.values.keys()
        assert all(same_bits(a.values[k], b.values[k]) for k in a.values), name


def narrow_stroke_params(tmp: Path) -> Path:
    """Write the default platform with a shorter stroke, so that the legs leave it."""
    text = Path(default_params_path()).read_text(encoding='utf-8')
    for key, value in (('min_actuated_length_m', 0.95), ('max_actuated_length_m', 1.2)):
        lines = [f'  {key}: {value}' if line.strip().startswith(f'{key}:') else line
                 for line in text.splitlines()]
        text = '\n'.join(lines) + '\n'
    path = tmp / 'narrow.yaml'
    path.write_text(text, encoding='utf-8')
    return path


def test_bag_facts_blocks_equal_the_per_message_path(edited: dict[str, Path], tmp_path: Path
                                                     ) -> None:
    for params in (Path(default_params_path()), narrow_stroke_params(tmp_path)):
        facts = [V.bag_facts(edited[k], params) for k in ('block', 'per_message')]
        for f in facts:
            f.pop('bag')
        assert facts[0] == facts[1]
        assert facts[0]['saturated_steps'] == 10
    assert facts[0]['stroke_excess_m'] > 0.01 and facts[0]['stroke_excess_leg'] > 0


def test_stroke_excess_block_equals_the_message_loop_with_ties_and_nans() -> None:
    rng = np.random.default_rng(3)
    length = rng.uniform(0.9, 1.3, (400, 6))
    length[10, 2] = length[200, 4] = 1.5             # a tie (zero offsets): the first wins
    length[300] = [1.6, math.nan, 1.0, 1.0, 1.0, 1.0]  # NaN at argmax: passed over
    length[301, 3] = math.nan                          # NaN elsewhere in a row
    stamp_ns = np.arange(400, dtype=np.int64) * 1_000_000 + 123
    raw = [wire.encode_leg_state(int(s), row, np.zeros(6), np.zeros(6))
           for s, row in zip(stamp_ns, length)]
    for offsets in (np.zeros(6), rng.uniform(-1e-3, 1e-3, 6)):
        for lo, hi in ((0.95, 1.2), (0.0, 2.0), (0.95, 1.55)):
            want = V._stroke_excess_per_message(raw, offsets, lo, hi)
            assert V._stroke_excess_block(stamp_ns, length, offsets, lo, hi) == want
            assert V._stroke_excess(raw, offsets, lo, hi) == want
    # row 300's 1.6 m is passed over (NaN at its argmax), the tie goes to row 10, leg 3
    assert V._stroke_excess(raw, np.zeros(6), 0.95, 1.2) == (1.5 - 1.2, 3, 10_000_123 * 1e-9)


# ---------------------------------------------------------------------------------------------
# (c) malformed messages
# ---------------------------------------------------------------------------------------------
def test_a_truncated_message_is_refused_naming_its_topic(tmp_path: Path) -> None:
    bag = edited_bag(tmp_path, 'cut', REFERENCE_BAGS[0], truncate=(LEGS, 300))
    with pytest.raises(BagError, match='/legs/state'):
        L.load_run(bag)
    with pytest.raises(StewartError, match='/legs/state'):
        V.bag_facts(bag, default_params_path())
    raw = [m.raw for m in read_messages(bag, [LEGS], raw=True)][299:302]
    with pytest.raises(wire.WireError, match='/legs/state: messages of 2 different lengths'):
        wire.stack_rows(raw, LEGS)
    cut = [raw[1]] * 2      # one length, but not the layout: refused, not misread
    with pytest.raises(wire.WireError, match='LegState: 164-byte messages; the layout'):
        wire.decode_leg_state_rows(wire.stack_rows(cut, LEGS))

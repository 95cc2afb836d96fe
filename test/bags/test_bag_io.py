"""bag_io: the bags are real rosbag2/MCAP bags, readable by rosbags, mcap and rclpy; recovery."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml

from stewart_ros.types import InterfaceError
from stewart_sim import bags as B
from stewart_sim.bags.write import BagWriterThread

LEG = 'stewart_interfaces/msg/LegState'
CUR = 'stewart_interfaces/msg/ActuatorCurrents'


def _leg_msg(k: int):
    from stewart_ros.convert import legs_to_msg

    return legs_to_msg(k * 1_000_000, [1.0 + k * 1e-3] * 6, [0.01 * k] * 6,
                       [100.0 + i + k for i in range(6)])


def _write_sample(path: Path, n: int = 50, **kw) -> Path:
    from stewart_interfaces.msg import ActuatorCurrents

    with B.BagWriter(path, **kw) as w:
        w.add_topic('/legs/state', LEG, [B.qos_from_values(1, 10, 1, 2)])
        w.add_topic('/legs/currents', CUR, [B.qos_from_values(1, 1, 1, 1)])
        for k in range(n):
            w.write_message('/legs/state', k * 1_000_000, _leg_msg(k))
            cur = ActuatorCurrents()
            cur.step = k
            cur.total_a = [0.5 * i + k for i in range(6)]
            cur.saturated = [i == k % 6 for i in range(6)]
            cur.feedforward_model = 'enhanced'
            w.write_message('/legs/currents', k * 1_000_000 + 1, cur)
    return path


def test_custom_types_registered_with_rosidl_hashes() -> None:
    from ament_index_python.packages import get_package_share_directory

    store = B.make_typestore()
    share = Path(get_package_share_directory('stewart_interfaces'))
    for msg_file in B.interface_msg_files('stewart_interfaces'):
        name = f'stewart_interfaces/msg/{msg_file.stem}'
        assert name in store.fielddefs
        rosidl = json.loads((share / 'msg' / f'{msg_file.stem}.json').read_text())
        assert store.hash_rihs01(name) == rosidl['type_hashes'][0]['hash_string']


def test_missing_interface_package_is_named() -> None:
    with pytest.raises(InterfaceError, match="'no_such_pkg' not found"):
        B.interface_msg_files('no_such_pkg')


def test_metadata_is_jazzy_mcap_v9(tmp_path) -> None:
    bag = _write_sample(tmp_path / 'bag', custom_data={'stewart/run': 'unit'})
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == ['bag.mcap'] and info['message_count'] == 100
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    leg = topics['/legs/state']['topic_metadata']
    assert leg['type'] == LEG and leg['serialization_format'] == 'cdr'
    assert leg['type_description_hash'].startswith('RIHS01_')
    assert leg['offered_qos_profiles'][0]['reliability'] == 'reliable'
    assert topics['/legs/currents']['topic_metadata']['offered_qos_profiles'][0][
        'durability'] == 'transient_local'
    assert info['custom_data'] == {'stewart/run': 'unit'}
    assert B.bag_custom_data(bag) == {'stewart/run': 'unit'}


def test_rosbags_anyreader_without_type_registration(tmp_path) -> None:
    from rosbags.highlevel import AnyReader

    bag = _write_sample(tmp_path / 'bag')
    with AnyReader([bag]) as reader:  # types come from the bag's embedded definitions only
        conns = [c for c in reader.connections if c.topic == '/legs/currents']
        msgs = [reader.deserialize(d, c.msgtype) for c, _, d in reader.messages(conns)]
    assert len(msgs) == 50
    assert list(msgs[7].total_a) == [0.5 * i + 7 for i in range(6)]
    assert msgs[7].feedforward_model == 'enhanced' and bool(msgs[7].saturated[1])


def test_mcap_reader_with_ros2_decoder(tmp_path) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    bag = _write_sample(tmp_path / 'bag')
    with open(bag / 'bag.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == 'ros2'
        summary = reader.get_summary()
        schemas = {s.name: s for s in summary.schemas.values()}
        assert schemas[LEG].encoding == 'ros2msg'
        assert b'std_msgs/Header' in schemas[LEG].data  # dependencies embedded
        assert all(c.message_encoding == 'cdr' for c in summary.channels.values())
        decoded = [(ch.topic, m) for _, ch, _, m in reader.iter_decoded_messages()]
    legs = [m for t, m in decoded if t == '/legs/state']
    assert len(legs) == 50
    assert list(legs[3].force_n) == [103.0 + i for i in range(6)]
    assert legs[3].header.stamp.nanosec == 3_000_000


def test_rclpy_deserialises_bag_bytes(tmp_path) -> None:
    from rclpy.serialization import deserialize_message

    from stewart_interfaces.msg import LegState

    bag = _write_sample(tmp_path / 'bag')
    raw = [m for m in B.read_messages(bag, ['/legs/state'], raw=True)]
    assert deserialize_message(bytes(raw[9].raw), LegState) == _leg_msg(9)


def test_stamp_from_cdr_matches_header() -> None:
    from rclpy.serialization import serialize_message

    msg = _leg_msg(0)
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345_678_901
    assert B.stamp_ns_from_cdr(serialize_message(msg)) == 12_345_678_901
    assert B.stamp_ns_from_cdr(b'\x00\x00' + bytes(10)) is None  # big-endian CDR: not parsed
    store = B.make_typestore()
    assert B.has_leading_stamp(store, LEG)
    assert B.has_leading_stamp(store, 'rosgraph_msgs/msg/Clock')
    assert not B.has_leading_stamp(store, 'std_msgs/msg/String')


def test_writer_errors_name_the_cause(tmp_path) -> None:
    _write_sample(tmp_path / 'bag')
    with pytest.raises(B.BagError, match='exists'):
        B.BagWriter(tmp_path / 'bag').open()
    with B.BagWriter(tmp_path / 'b2') as w:
        with pytest.raises(B.BagError, match="Unknown message type 'nope/msg/X'"):
            w.add_topic('/t', 'nope/msg/X')
        with pytest.raises(B.BagError, match='not added'):
            w.write('/t', 0, b'')
    with pytest.raises(B.BagError, match='no metadata.yaml'):
        (tmp_path / 'empty').mkdir()
        list(B.read_messages(tmp_path / 'empty'))


def test_writer_closes_bag_after_exception(tmp_path) -> None:
    with pytest.raises(RuntimeError):
        with B.BagWriter(tmp_path / 'bag') as w:
            w.add_topic('/legs/state', LEG)
            w.write_message('/legs/state', 5, _leg_msg(1))
            raise RuntimeError('boom')
    assert [m.log_time_ns for m in B.read_messages(tmp_path / 'bag')] == [5]


def test_chunk_size_controls_chunks(tmp_path) -> None:
    from mcap.reader import make_reader

    _write_sample(tmp_path / 'small', n=200, chunk_size_bytes=2048)
    _write_sample(tmp_path / 'big', n=200)
    counts = []
    for name in ('small', 'big'):
        with open(tmp_path / name / f'{name}.mcap', 'rb') as f:
            counts.append(len(make_reader(f).get_summary().chunk_indexes))
    assert counts[1] == 1 and counts[0] > 10


def test_rate_limiter_decimates_1khz_to_100hz() -> None:
    lim = B.RateLimiter(100.0)
    kept = [k for k in range(1000) if lim.accept(k * 1_000_000)]
    assert kept == list(range(0, 1000, 10))
    assert B.RateLimiter(0.0).accept(0) and B.RateLimiter(0.0).accept(0)
    lim.set_rate(0.0)
    assert all(lim.accept(1) for _ in range(3))
    back = B.RateLimiter(1.0)
    assert back.accept(5_000_000_000) and back.accept(0)  # time going back re-arms
    with pytest.raises(ValueError, match='>= 0'):
        B.RateLimiter(-1.0)


def test_qos_roundtrip_values() -> None:
    q = B.qos_from_values(1, 7, 2, 1, deadline_ns=2**63 - 1, lifespan_ns=1_500_000_000)
    assert B.qos_to_values(q) == {'history': 1, 'depth': 7, 'reliability': 2, 'durability': 1}
    assert q.deadline == B.INFINITE_DURATION and q.lifespan == (1, 500_000_000)


_KILLED_WRITER = textwrap.dedent('''
    import sys, time
    from stewart_sim.bags import BagWriter
    from stewart_ros.convert import legs_to_msg
    w = BagWriter(sys.argv[1], chunk_size_bytes=4096).open()
    w.add_topic('/legs/state', 'stewart_interfaces/msg/LegState')
    for k in range(int(sys.argv[2])):
        w.write_message('/legs/state', k * 1_000_000,
                        legs_to_msg(k * 1_000_000, [float(k)] * 6, [0.0] * 6, [0.0] * 6))
    print(len(w._writer.storage.chunks), len(w._writer.storage.chunk.msgs.get(1, [])),
          flush=True)
    time.sleep(60)   # killed here, with a pending, unwritten chunk
''')


def _killed_bag(tmp_path: Path, n: int = 1000) -> tuple[Path, int, int]:
    bag = tmp_path / 'killed'
    proc = subprocess.Popen([sys.executable, '-c', _KILLED_WRITER, str(bag), str(n)],
                            stdout=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        chunks, pending = (int(x) for x in line.split())
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    assert proc.returncode == -signal.SIGKILL
    return bag, chunks, pending


def test_killed_writer_readable_up_to_last_chunk(tmp_path) -> None:
    from mcap.exceptions import EndOfFile
    from mcap.reader import NonSeekingReader
    from mcap_ros2.decoder import DecoderFactory

    bag, chunks, pending = _killed_bag(tmp_path)
    assert not (bag / 'metadata.yaml').exists() and chunks > 5 and 0 < pending < 1000
    decoded = []
    with open(bag / 'killed.mcap', 'rb') as f:
        reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        with pytest.raises(EndOfFile):  # no footer: the stream just ends
            for _, _, _, msg in reader.iter_decoded_messages(log_time_order=False):
                decoded.append(msg)
    assert len(decoded) == 1000 - pending  # every message of the complete chunks
    assert [m.length_m[0] for m in decoded] == [float(k) for k in range(len(decoded))]


def test_recover_killed_bag(tmp_path) -> None:
    from rosbags.highlevel import AnyReader

    bag, _, pending = _killed_bag(tmp_path)
    report = B.recover_bag(bag)
    assert report.method == 'rewrite' and report.message_count == 1000 - pending
    assert report.topics == {'/legs/state': 1000 - pending}
    assert report.original is not None and report.original.exists()
    with AnyReader([bag]) as reader:
        assert reader.message_count == 1000 - pending
        conn = reader.connections[0]
        assert conn.msgtype == LEG
        assert conn.digest == B.make_typestore().hash_rihs01(LEG)
    last = list(B.read_messages(bag))[-1]
    assert last.msg.length_m[0] == float(1000 - pending - 1)


def test_recover_complete_mcap_without_metadata(tmp_path) -> None:
    bag = _write_sample(tmp_path / 'bag')
    original = yaml.safe_load((bag / 'metadata.yaml').read_text())
    (bag / 'metadata.yaml').unlink()
    report = B.recover_bag(bag)
    assert report.method == 'summary' and report.message_count == 100
    assert yaml.safe_load((bag / 'metadata.yaml').read_text()) == original


def test_recover_nothing_raises(tmp_path) -> None:
    bag = tmp_path / 'bad'
    bag.mkdir()
    (bag / 'bad.mcap').write_bytes(b'\x89MCAP0\r\n')
    with pytest.raises(B.BagError, match='Nothing to recover'):
        B.recover_bag(bag)


def test_fast_writes_give_the_same_file_as_rosbags_write(tmp_path) -> None:
    """BagWriter.write packs the MCAP message record itself: the same file as rosbags' write.

    The files must be byte-identical to what rosbags' own Writer.write produces (chunks closed
    by size included).
    """
    from stewart_ros import wire

    files = []
    for fast in (True, False):
        bag = tmp_path / f'fast_{fast}' / 'bag'      # same name: the metadata names the file
        with B.BagWriter(bag, chunk_size_bytes=4096) as w:
            w.fast_writes = fast
            w.add_topic('/legs/state', LEG)
            w.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
            for k in range(500):
                w.write('/legs/state', k * 1_000_000,
                        wire.encode_leg_state(k * 1_000_000, [k] * 6, [0.5] * 6, [-1.0] * 6))
                if k % 3 == 0:
                    w.write('/clock', k * 1_000_000, wire.encode_clock(k * 1_000_000))
        files.append(((bag / f'{bag.name}.mcap').read_bytes(),
                      (bag / 'metadata.yaml').read_text()))
    assert files[0][0] == files[1][0]
    assert files[0][1] == files[1][1]
    assert [m.msg.length_m[0] for m in B.read_messages(tmp_path / 'fast_True' / 'bag',
                                                       ['/legs/state'])] \
        == [float(k) for k in range(500)]


def _leg_rows(first: int, n: int):
    import numpy as np

    from stewart_ros import wire

    k = np.arange(first, first + n)
    values = np.outer(k, np.ones(6)) * 1e-3
    return k * 1_000_000, wire.leg_state_rows(k * 1_000_000, values, values + 0.5, -values)


@pytest.mark.parametrize('chunk_size', [4096, 1 << 20, 4 << 20])
def test_block_writes_give_the_same_file_as_per_message_writes(tmp_path, chunk_size) -> None:
    """write_block: the file of write() once per message, chunks closed after the same messages.

    4 MiB chunks leave the closing to rosbags' own 1 MiB rule, 4 KiB to ours, 1 MiB to both.
    ``mixed``: blocks and single messages of one topic in one chunk (its index holds both).
    """
    from stewart_ros import wire

    blocks = [(0, 3), (3, 1), (4, 2500), (2504, 7), (2511, 6000)]
    files = []
    for mode in ('block', 'message', 'mixed'):
        bag = tmp_path / mode / 'bag'
        with B.BagWriter(bag, chunk_size_bytes=chunk_size) as w:
            w.add_topic('/legs/state', LEG)
            w.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
            for b, (first, n) in enumerate(blocks):
                times, rows = _leg_rows(first, n)
                if mode == 'block' or (mode == 'mixed' and b % 2 == 0):
                    w.write_block('/legs/state', times, rows)
                    w.write_block('/clock', times[::3], wire.clock_rows(times[::3]))
                else:
                    for t, row in zip(times.tolist(), rows):
                        w.write('/legs/state', t, row.tobytes())
                    for t in times[::3].tolist():
                        w.write('/clock', t, wire.encode_clock(t))
            assert w.message_count == 8511 + sum(len(range(0, n, 3)) for _, n in blocks)
        files.append(((bag / 'bag.mcap').read_bytes(), (bag / 'metadata.yaml').read_text()))
    assert files[0] == files[1] == files[2]
    got = [m.msg.length_m[0] for m in B.read_messages(tmp_path / 'block' / 'bag',
                                                      ['/legs/state'])]
    assert got == [k * 1e-3 for k in range(8511)]


def test_packed_chunk_index_is_rosbags_own(tmp_path) -> None:
    """The writer's chunk closing (_close_chunk) writes the bytes rosbags' close_chunk writes."""
    from rosbags.rosbag2 import Writer

    from stewart_ros.types import make_typestore

    times, rows = _leg_rows(0, 12000)          # > 2 MiB: chunks closed by rosbags' 1 MiB rule
    ours, theirs = tmp_path / 'ours' / 'bag', tmp_path / 'theirs' / 'bag'
    with B.BagWriter(ours, chunk_size_bytes=1 << 30) as w:
        w.add_topic('/legs/state', LEG)
        w.write_block('/legs/state', times, rows)
    ref = Writer(theirs, version=B.BAG_VERSION, storage_plugin=B.STORAGE_PLUGIN)
    ref.open()
    conn = ref.add_connection('/legs/state', LEG, typestore=make_typestore(),
                              offered_qos_profiles=[])
    for t, row in zip(times.tolist(), rows):
        ref.write(conn, t, row.tobytes())
    ref.close()
    assert (ours / 'bag.mcap').read_bytes() == (theirs / 'bag.mcap').read_bytes()


def test_own_connections_and_close_give_rosbags_metadata(tmp_path) -> None:
    """add_topic and close do rosbags' add_connection and close themselves: the same files.

    Their YAML by yaml_text: the same MCAP file and metadata.yaml as rosbags' own, with the
    suite's QoS, custom data (long values, quoted ones) and a topic without messages.
    """
    from stewart_ros import wire
    from stewart_ros.topics import SUITE_TOPICS
    from stewart_sim.bags import recorder_node

    custom = {'stewart/scenario': 'heave_300mm', 'stewart/end_time_s': '8.0',
              'stewart/machine': 'Intel(R) Xeon(R) Processor; numpy 2.4.6; numba 0.68.1',
              'stewart/plant_params': 'package://stewart_model/config/platform.yaml',
              'stewart/long': 'x' * 90, 'stewart/empty': '', 'stewart/flag': 'false',
              'stewart/quoted': "it's: quoted"}
    files = []
    for fast in (True, False):
        bag = tmp_path / f'fast_{fast}' / 'bag'
        with B.BagWriter(bag, chunk_size_bytes=4096, custom_data=custom) as w:
            w.fast_writes = fast
            for topic in ('/plant/status', '/legs/state', '/clock', '/legs/currents'):
                w.add_topic(topic, SUITE_TOPICS[topic].msgtype,
                            recorder_node.offered_qos_of(topic))
            for k in range(300):
                w.write('/legs/state', k * 1_000_000,
                        wire.encode_leg_state(k * 1_000_000, [k] * 6, [0.5] * 6, [-1.0] * 6))
                w.write('/clock', k * 1_000_000, wire.encode_clock(k * 1_000_000))
            w.set_custom_data('stewart/late', 'set before close')
        files.append(((bag / f'{bag.name}.mcap').read_bytes(),
                      (bag / 'metadata.yaml').read_text()))
    assert files[0][0] == files[1][0]
    assert files[0][1] == files[1][1]
    info = yaml.safe_load(files[0][1])['rosbag2_bagfile_information']
    assert info['custom_data']['stewart/quoted'] == "it's: quoted"
    assert {t['topic_metadata']['name']: t['message_count']
            for t in info['topics_with_message_count']}['/legs/currents'] == 0


def _write_mixed(w, n_blocks: int = 6) -> None:
    """Blocks and single messages of two topics, and a topic added midway."""
    from stewart_ros import wire

    w.add_topic('/legs/state', LEG)
    for b in range(n_blocks):
        times, rows = _leg_rows(b * 700, 700)
        w.write_block('/legs/state', times, rows)
        if b == 2:
            w.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        if b >= 2:
            for t in times[::7].tolist():
                w.write('/clock', t, wire.encode_clock(t))


def test_writer_thread_gives_the_same_file(tmp_path) -> None:
    """BagWriterThread: the calls made in its thread, in order: the file of BagWriter itself."""
    files = []
    for threaded in (True, False):
        bag = tmp_path / f'thread_{threaded}' / 'bag'
        writer = B.BagWriter(bag, chunk_size_bytes=64 << 10, custom_data={'a': 'b'})
        with (BagWriterThread(writer.open()) if threaded else writer) as w:
            _write_mixed(w)
            assert w.has_topic('/clock')
        assert not writer.is_open
        with pytest.raises(B.BagError, match='not open'):
            w.write('/clock', 0, b'')
        files.append(((bag / 'bag.mcap').read_bytes(), (bag / 'metadata.yaml').read_text()))
    assert files[0] == files[1]
    assert len(list(B.read_messages(tmp_path / 'thread_True' / 'bag', ['/legs/state']))) == 4200


def test_writer_thread_keeps_what_was_written_before_an_exception(tmp_path) -> None:
    """An exception in the caller: close (the context's exit) writes all queued, then closes."""
    bag = tmp_path / 'bag'
    with pytest.raises(RuntimeError, match='mid-run'):
        with BagWriterThread(B.BagWriter(bag).open()) as w:
            _write_mixed(w)
            raise RuntimeError('mid-run')
    assert (bag / 'metadata.yaml').exists()
    got = [m.log_time_ns for m in B.read_messages(bag, ['/legs/state'])]
    assert got == [k * 1_000_000 for k in range(4200)]


def test_writer_thread_raises_a_queued_calls_error(tmp_path) -> None:
    """A write the thread refuses (an unknown topic) raises in the caller; the bag is closed."""
    bag = tmp_path / 'bag'
    w = BagWriterThread(B.BagWriter(bag).open())
    _write_mixed(w, 2)
    w.write('/not/added', 0, b'\x00\x01\x00\x00')
    with pytest.raises(B.BagError, match='/not/added'):
        w.close()
    assert (bag / 'metadata.yaml').exists()
    assert len(list(B.read_messages(bag, ['/legs/state']))) == 1400
    w.close()                                   # idempotent
    with pytest.raises(B.BagError, match='/not/added'):     # and later calls raise it
        w.write('/legs/state', 0, b'')


def test_stamps_of_rows_read_each_row_as_stamp_ns_from_cdr() -> None:
    """The recorder's block path reads the stamps of a topic's rows as its message path does."""
    import numpy as np

    from stewart_ros import wire

    stamps = np.array([0, 1, 999_999_999, 1_000_000_000, 7_123_456_789, 2**40], np.int64)
    zeros = np.zeros((len(stamps), 6))
    rows = wire.motion_rows(stamps, zeros, zeros, zeros, 1.0)
    got = B.stamps_ns_of_rows(rows)
    assert got is not None
    assert got.tolist() == [B.stamp_ns_from_cdr(r.tobytes()) for r in rows] == stamps.tolist()
    bad = rows.copy()
    bad[2, 1] = 0                                     # not a little-endian CDR header
    assert B.stamp_ns_from_cdr(bad[2].tobytes()) is None and B.stamps_ns_of_rows(bad) is None
    bad = rows.copy()
    bad[3, 8:12] = np.frombuffer(np.uint32(1_000_000_000).tobytes(), np.uint8)
    assert B.stamp_ns_from_cdr(bad[3].tobytes()) is None and B.stamps_ns_of_rows(bad) is None
    assert B.stamps_ns_of_rows(rows[:, :11]) is None  # too short for a stamp

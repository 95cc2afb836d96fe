"""Write rosbag2 bags (MCAP) from CDR bytes or message objects; the recorder's rate limiter.

This module relies on internals of ``rosbags`` 0.11 (pinned in requirements.lock): the MCAP
storage writer's pending chunk (``storage.chunk``) and ``close_chunk()``, used to choose the chunk
size and to flush a chunk on demand, so that a killed writer loses at most its pending chunk;
and its message bookkeeping, which :meth:`BagWriter.write` does in one ``struct.pack`` instead of
rosbags' dozen calls per message, and :meth:`BagWriter.write_block` for a whole block of one
topic's messages in a few numpy operations (the in-process engine writes thousands of messages
per simulated second). A chunk's message index is packed in one call (:func:`_close_chunk`)
instead of two calls per message. Its ``add_connection`` and ``close`` are done here too
(:func:`_add_connection`, :func:`_close_writer`: the same calls on its storage, the same
metadata) with their YAML written by :func:`~stewart_sim.bags.yaml_text.dump_block_yaml` (the
text of rosbags' ruamel dumps, ≈ 65 ms of pure Python per bag otherwise). ``test_bag_io.py``
holds the files to rosbags' own bytes.
"""
from __future__ import annotations

import os
import queue
import threading
from collections import defaultdict
from io import BytesIO
from pathlib import Path
from types import TracebackType
from typing import Any, Mapping, Sequence, cast

from rosbags.interfaces import (Connection, ConnectionExtRosbag2, MessageDefinition,
                                MessageDefinitionFormat, Qos)
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import CompressionMode
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.storage_mcap import (McapWriter, PendingChunk, write_record, write_string,
                                          write_uint16, write_uint32, write_uint64)

import numpy as np
from numpy.typing import NDArray

from stewart_ros.types import INTERFACE_PACKAGES, make_typestore
from stewart_sim.bags.layout import (BAG_VERSION, DEFAULT_CHUNK_SIZE_BYTES, MESSAGE_RECORD,
                                     PENDING_CUSTOM_DATA, STORAGE_PLUGIN, BagError)
from stewart_sim.bags.yaml_text import dump_block_yaml, ruamel_block_yaml

__all__ = ['BagWriter', 'BagWriterThread', 'RateLimiter']


class BagWriter:
    """Write a rosbag2 bag (MCAP, version 9) from serialized CDR or from message objects.

    Use as a context manager; on leaving (also after an exception, so recorded data survives)
    the last chunk, the MCAP summary and ``metadata.yaml`` are written.

    Parameters
    ----------
    path
        Bag directory to create (must not exist).
    chunk_size_bytes
        Uncompressed size at which a chunk is closed and flushed to disk (rosbag2's default is
        1 MiB). A writer killed by SIGKILL loses at most the pending chunk.
    typestore
        Typestore for message definitions and serialisation; default :func:`make_typestore`.
    custom_data
        String pairs stored in ``metadata.yaml`` ``custom_data`` (e.g. run configuration).

    Examples
    --------
    >>> with BagWriter(tmp / 'bag') as bag:                      # doctest: +SKIP
    ...     bag.add_topic('/legs/state', 'stewart_interfaces/msg/LegState')
    ...     bag.write_message('/legs/state', stamp_ns, msg)
    """

    def __init__(self, path: str | os.PathLike[str], *,
                 chunk_size_bytes: int = DEFAULT_CHUNK_SIZE_BYTES, typestore: Any = None,
                 custom_data: Mapping[str, str] | None = None) -> None:
        if chunk_size_bytes < 1:
            raise BagError(f'chunk_size_bytes must be >= 1, got {chunk_size_bytes}')
        self.path = Path(path)
        self.chunk_size_bytes = int(chunk_size_bytes)
        self.typestore = typestore if typestore is not None else make_typestore()
        try:
            self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=STORAGE_PLUGIN)
        except Exception as err:  # rosbags' WriterError: the path exists
            raise BagError(f'Cannot create bag {self.path}: {err}') from None
        self._custom = {str(k): str(v) for k, v in (custom_data or {}).items()}
        for key, value in self._custom.items():
            self._writer.set_custom_data(key, value)
        self._connections: dict[str, Connection] = {}
        self._open = False
        self.fast_writes = True     # False: through rosbags' public write (for the test)
        self.message_count = 0

    # context manager -------------------------------------------------------------------------
    def open(self) -> BagWriter:
        """Create the bag directory and the MCAP file."""
        try:
            self._writer.open()
        except Exception as err:  # rosbags raises WriterError (exists) or OSError
            raise BagError(f'Cannot create bag {self.path}: {err}') from None
        self._open = True
        if self._custom:
            import yaml

            (self.path / PENDING_CUSTOM_DATA).write_text(
                yaml.safe_dump(self._custom, sort_keys=True), encoding='utf-8')
        return self

    def __enter__(self) -> BagWriter:
        return self.open()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    @property
    def is_open(self) -> bool:
        """True between :meth:`open` and :meth:`close`."""
        return self._open

    def close(self) -> None:
        """Write the last chunk, the MCAP summary and ``metadata.yaml`` (idempotent)."""
        if not self._open:
            return
        self._open = False
        storage = self._writer.storage
        if type(storage) is McapWriter and storage.chunk.msgs:
            _close_chunk(storage)      # what rosbags' close would do first, index packed at once
        if self.fast_writes:
            _close_writer(self._writer)
        else:
            self._writer.close()
        (self.path / PENDING_CUSTOM_DATA).unlink(missing_ok=True)

    # topics ----------------------------------------------------------------------------------
    def add_topic(self, topic: str, msgtype: str, offered_qos: Sequence[Qos] = (), *,
                  msgdef: str | None = None, rihs01: str | None = None) -> None:
        """Register a topic (one connection) before writing to it.

        Parameters
        ----------
        topic, msgtype
            Topic name and ROS type name (``pkg/msg/Name``).
        offered_qos
            QoS profiles the publishers offered (stored for replay and ``ros2 bag``).
        msgdef, rihs01
            Explicit definition and type hash; default from the typestore.
        """
        if not self._open:
            raise BagError(f'Bag {self.path} is not open')
        if topic in self._connections:
            raise BagError(f'Topic {topic} already added to {self.path}')
        if msgdef is None and msgtype not in self.typestore.fielddefs:
            raise BagError(f"Unknown message type '{msgtype}' for topic {topic}: not in the "
                           'Jazzy typestore nor in ' + ', '.join(INTERFACE_PACKAGES))
        if self.fast_writes:
            self._connections[topic] = _add_connection(self._writer, topic, msgtype,
                                                       self.typestore, msgdef, rihs01,
                                                       list(offered_qos))
        else:
            self._connections[topic] = self._writer.add_connection(
                topic, msgtype, typestore=self.typestore, msgdef=msgdef, rihs01=rihs01,
                offered_qos_profiles=list(offered_qos))

    def has_topic(self, topic: str) -> bool:
        """Return True once :meth:`add_topic` registered ``topic``."""
        return topic in self._connections

    def msgtype(self, topic: str) -> str:
        """Type name of a registered topic."""
        return self._connections[topic].msgtype

    # messages --------------------------------------------------------------------------------
    def _fast(self) -> bool:
        """Return True when messages go straight into rosbags' pending MCAP chunk (write)."""
        return (self.fast_writes and type(self._writer.storage) is McapWriter
                and self._writer.compression_mode != CompressionMode.MESSAGE)

    def _connection(self, topic: str) -> Connection:
        if not self._open:
            raise BagError(f'Bag {self.path} is not open')
        try:
            return self._connections[topic]
        except KeyError:
            raise BagError(f'Topic {topic} not added to {self.path}') from None

    def write(self, topic: str, log_time_ns: int, data: bytes | memoryview) -> None:
        """Write one serialized CDR message under its log time (ns)."""
        conn = self._connection(topic)
        t = int(log_time_ns)
        storage = self._writer.storage
        chunk: PendingChunk | None
        if self._fast():
            # What rosbags' Writer.write + McapWriter.write do, in one pack: the same record
            # bytes, chunk bookkeeping and counts (test_bag_io checks the files are equal).
            storage = cast(McapWriter, storage)
            chunk = storage.chunk
            storage.message_start_time = min(t, storage.message_start_time)
            storage.message_end_time = max(t, storage.message_end_time)
            storage.channel_stats[conn.id] += 1
            chunk.message_start_time = min(t, chunk.message_start_time)
            chunk.message_end_time = max(t, chunk.message_end_time)
            bio = chunk.bio
            chunk.msgs[conn.id].append((t, bio.tell()))
            bio.write(MESSAGE_RECORD.pack(0x05, 22 + len(data), conn.id, 0, t, t))
            bio.write(data)
            writer = self._writer
            writer.counts[conn.id] += 1
            writer.min_timestamp = min(t, writer.min_timestamp)
            writer.max_timestamp = max(t, writer.max_timestamp)
            if bio.tell() > _ROSBAGS_CHUNK_BYTES:
                _close_chunk(storage)
        else:
            self._writer.write(conn, t, data)
            chunk = getattr(storage, 'chunk', None)
        self.message_count += 1
        if chunk is not None and chunk.bio.tell() >= self.chunk_size_bytes:
            self.flush()

    def write_block(self, topic: str, log_time_ns: NDArray[np.int64],
                    rows: NDArray[np.uint8]) -> None:
        """Write ``len(rows)`` messages of one topic: ``rows[i]`` the CDR bytes of message ``i``.

        The file is the one :meth:`write` called once per message in this order gives, byte
        for byte (chunks close after the same messages; ``test_bag_io.py``), written with a
        few numpy operations per chunk instead of a call per message.

        Parameters
        ----------
        topic
            A registered topic.
        log_time_ns : ndarray (n,) of int
            Log time of each message [ns].
        rows : ndarray (n, size) of uint8
            The messages (all of one size, e.g. :mod:`stewart_ros.wire`'s row encoders).
        """
        conn = self._connection(topic)
        n = len(rows)
        if n == 0:
            return
        times = np.asarray(log_time_ns, dtype=np.int64)
        if not self._fast():
            for i in range(n):
                self.write(topic, int(times[i]), rows[i].tobytes())
            return
        records = _message_records(conn.id, times, rows)
        size = records.shape[1]
        i = 0
        while i < n:
            storage = cast(McapWriter, self._writer.storage)     # _fast(): the MCAP writer
            start = storage.chunk.bio.tell()
            # The messages up to the one after which write() would close the chunk.
            ends = start + size * np.arange(1, n - i + 1, dtype=np.int64)
            over = np.flatnonzero((ends > _ROSBAGS_CHUNK_BYTES) | (ends >= self.chunk_size_bytes))
            m = int(over[0]) + 1 if over.size else n - i
            self._append(conn, storage, times[i:i + m], records[i:i + m], start)
            i += m
            if over.size:
                if ends[m - 1] > _ROSBAGS_CHUNK_BYTES:
                    _close_chunk(storage)
                if ends[m - 1] >= self.chunk_size_bytes:
                    self.flush()

    def _append(self, conn: Connection, storage: McapWriter, times: NDArray[np.int64],
                records: NDArray[np.uint8], start: int) -> None:
        """Append message records to the pending chunk with rosbags' bookkeeping (as write)."""
        m, size = records.shape
        t_min, t_max = int(times.min()), int(times.max())
        chunk = storage.chunk
        storage.message_start_time = min(t_min, storage.message_start_time)
        storage.message_end_time = max(t_max, storage.message_end_time)
        storage.channel_stats[conn.id] += m
        chunk.message_start_time = min(t_min, chunk.message_start_time)
        chunk.message_end_time = max(t_max, chunk.message_end_time)
        # The chunk's message index of these messages as one (m, 2) array of (log time,
        # offset), where write() appends a tuple per message: _close_chunk packs both.
        index = np.empty((m, 2), dtype='<u8')
        index[:, 0] = times
        index[:, 1] = start + size * np.arange(m, dtype=np.int64)
        cast(list, chunk.msgs[conn.id]).append(index)
        chunk.bio.write(records.data)
        writer = self._writer
        writer.counts[conn.id] += m
        writer.min_timestamp = min(t_min, writer.min_timestamp)
        writer.max_timestamp = max(t_max, writer.max_timestamp)
        self.message_count += m

    def write_message(self, topic: str, log_time_ns: int, msg: Any) -> None:
        """Serialize a rosbags message object (or an rclpy message) and write it."""
        if hasattr(msg, '__msgtype__'):
            data = self.typestore.serialize_cdr(msg, msg.__msgtype__)
        elif hasattr(msg, 'get_fields_and_field_types'):
            from rclpy.serialization import serialize_message  # only for rclpy messages

            data = serialize_message(msg)
        else:
            raise BagError(f'Cannot serialize {type(msg).__name__} for topic {topic}')
        self.write(topic, log_time_ns, data)

    def flush(self) -> None:
        """Close the pending chunk (if it holds anything) and push it to disk."""
        storage = self._writer.storage
        if storage is None or not hasattr(storage, 'close_chunk'):
            return
        mcap = cast(McapWriter, storage)    # only the MCAP storage has chunks (close_chunk)
        if mcap.chunk.msgs:
            _close_chunk(mcap)
        mcap.bio.flush()

    def set_custom_data(self, key: str, value: str) -> None:
        """Set a ``custom_data`` entry of ``metadata.yaml`` (before :meth:`close`)."""
        self._custom[str(key)] = str(value)
        self._writer.set_custom_data(str(key), str(value))


#: rosbags' McapWriter closes its pending chunk once it holds more than this many bytes.
_ROSBAGS_CHUNK_BYTES = 2**20
_RECORD_HEAD = MESSAGE_RECORD.size          # opcode, length, channel, sequence, two times


def _message_records(channel_id: int, times: NDArray[np.int64],
                     rows: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """MCAP Message records of ``rows`` (one per row), as ``MESSAGE_RECORD.pack`` + data."""
    n, size = rows.shape
    head = np.zeros(n, dtype=np.dtype([('op', 'u1'), ('length', '<u8'), ('channel', '<u2'),
                                       ('sequence', '<u4'), ('log', '<u8'), ('publish', '<u8')]))
    assert head.dtype.itemsize == _RECORD_HEAD
    head['op'] = 0x05
    head['length'] = 22 + size
    head['channel'] = channel_id
    head['log'] = times
    head['publish'] = times
    records = np.empty((n, _RECORD_HEAD + size), dtype=np.uint8)
    records[:, :_RECORD_HEAD] = head.view(np.uint8).reshape(n, _RECORD_HEAD)
    records[:, _RECORD_HEAD:] = rows
    return records


def _index_array(entries: list[Any]) -> NDArray[np.uint64]:
    """One channel's message index, ``(n, 2)`` little-endian uint64: ``(log time, offset)``.

    ``entries``: tuples and ``(m, 2)`` arrays of them, in the order written.
    """
    parts: list[NDArray[np.uint64]] = []
    pairs: list[tuple[int, int]] = []
    for entry in entries:
        if isinstance(entry, tuple):
            pairs.append(entry)
            continue
        if pairs:
            parts.append(np.array(pairs, dtype='<u8').reshape(-1, 2))
            pairs = []
        parts.append(entry)
    if pairs or not parts:
        parts.append(np.array(pairs, dtype='<u8').reshape(-1, 2))
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


def _close_chunk(storage: McapWriter) -> None:
    """``McapWriter.close_chunk`` of rosbags 0.11, the same bytes, each index packed at once.

    rosbags writes a chunk's message index with two calls per message; here each channel's
    ``(log time, offset)`` pairs are one array's bytes (the same little-endian uint64 pairs).
    A channel's entries are tuples (:meth:`BagWriter.write`) and ``(m, 2)`` arrays
    (:meth:`BagWriter.write_block`), in the order written.
    """
    chunk = storage.chunk
    rec = BytesIO()
    write_uint64(rec, chunk.message_start_time)
    write_uint64(rec, chunk.message_end_time)
    write_uint64(rec, chunk.bio.tell())
    write_uint32(rec, 0)
    compressed = storage.compressor(chunk.bio.getvalue())
    write_string(rec, storage.compression)
    write_uint64(rec, len(compressed))
    rec.write(compressed)
    chunk_start = storage.bio.tell()
    write_record(storage.bio, 0x06, rec)
    chunk_end = storage.bio.tell()
    offsets: list[tuple[int, int]] = []
    for cid, msgs in chunk.msgs.items():
        offsets.append((cid, storage.bio.tell()))
        rec = BytesIO()
        write_uint16(rec, cid)
        index = _index_array(msgs)
        write_uint32(rec, len(index) * 16)
        rec.write(index.tobytes())
        write_record(storage.bio, 0x07, rec)
    rec = BytesIO()
    write_uint64(rec, chunk.message_start_time)
    write_uint64(rec, chunk.message_end_time)
    write_uint64(rec, chunk_start)
    write_uint64(rec, chunk_end - chunk_start)
    write_uint32(rec, len(offsets) * 10)
    for cid, offset in offsets:
        write_uint16(rec, cid)
        write_uint64(rec, offset)
    write_uint64(rec, storage.bio.tell() - chunk_end)
    write_string(rec, storage.compression)
    write_uint64(rec, len(compressed))
    write_uint64(rec, chunk.bio.tell())
    storage.chunks.append(rec)
    storage.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))


class BagWriterThread:
    """A :class:`BagWriter` whose writes run in a thread of their own, in the order called.

    :meth:`add_topic`, :meth:`write` and :meth:`write_block` queue the call and return; one
    thread makes the calls in that order, so the bag is the file the writer called directly
    gives, byte for byte (``test_bag_io.py``). What the caller computes meanwhile — the
    in-process engine's compiled segments release the GIL — overlaps the writing. The
    arrays given to :meth:`write_block` are copied. :meth:`close` (also after an exception:
    use it as a context manager) waits for every queued call, then closes the bag, then
    raises the first error a queued call raised (a later call raises it too).

    Parameters
    ----------
    writer
        An open :class:`BagWriter`; only this object uses it until :meth:`close`.
    """

    def __init__(self, writer: BagWriter) -> None:
        self.writer = writer
        self.typestore = writer.typestore
        self._topics: set[str] = set()
        self._calls: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = threading.Thread(
            target=self._work, name=f'bag writer {writer.path.name}', daemon=True)
        self._thread.start()

    def _work(self) -> None:
        while True:
            call = self._calls.get()
            if call is None:
                return
            if self._error is None:
                try:
                    call[0](*call[1:])
                except BaseException as err:     # re-raised in the caller's thread
                    self._error = err

    def _queue(self, *call: Any) -> None:
        if self._error is not None:
            raise self._error
        if self._thread is None:
            raise BagError(f'Bag {self.writer.path} is not open')
        self._calls.put(call)

    def __enter__(self) -> BagWriterThread:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def add_topic(self, topic: str, msgtype: str, offered_qos: Sequence[Qos] = ()) -> None:
        """:meth:`BagWriter.add_topic`, queued (a topic added twice raises here)."""
        if topic in self._topics:
            raise BagError(f'Topic {topic} already added to {self.writer.path}')
        self._topics.add(topic)
        self._queue(self.writer.add_topic, topic, msgtype, list(offered_qos))

    def has_topic(self, topic: str) -> bool:
        """Return True once :meth:`add_topic` was called for ``topic``."""
        return topic in self._topics

    def write(self, topic: str, log_time_ns: int, data: bytes | memoryview) -> None:
        """:meth:`BagWriter.write`, queued."""
        self._queue(self.writer.write, topic, int(log_time_ns), bytes(data))

    def write_block(self, topic: str, log_time_ns: NDArray[np.int64],
                    rows: NDArray[np.uint8]) -> None:
        """:meth:`BagWriter.write_block`, queued (the arrays copied)."""
        self._queue(self.writer.write_block, topic, np.array(log_time_ns, dtype=np.int64),
                    np.array(rows, dtype=np.uint8))

    def close(self) -> None:
        """Wait for the queued writes, close the bag, raise a queued write's error (idempotent)."""
        thread, self._thread = self._thread, None
        if thread is None:
            return
        self._calls.put(None)
        thread.join()
        self.writer.close()
        if self._error is not None:
            raise self._error


def _yaml(document: Any) -> str:
    """Return rosbags' ruamel dump of ``document`` (our emitter's text, else ruamel's)."""
    text = dump_block_yaml(document)
    return text if text is not None else ruamel_block_yaml(document)


def _add_connection(writer: Writer, topic: str, msgtype: str, typestore: Any,
                    msgdef: str | None, rihs01: str | None, qos: list[Qos]) -> Connection:
    """``Writer.add_connection`` of rosbags 0.11 for a bag of version 9, its QoS YAML by _yaml.

    The caller checked that the writer is open and the topic new (:meth:`BagWriter.add_topic`).
    """
    if writer.version < 9:
        return writer.add_connection(topic, msgtype, typestore=typestore, msgdef=msgdef,
                                     rihs01=rihs01, offered_qos_profiles=qos)
    if msgdef is None or rihs01 is None:
        msgdef, _ = typestore.generate_msgdef(msgtype, ros_version=2)
        rihs01 = typestore.hash_rihs01(msgtype)
    assert msgdef is not None and rihs01 and writer.storage is not None
    fmt = MessageDefinitionFormat.IDL if msgdef.startswith('=' * 80 + '\nIDL: ') \
        else MessageDefinitionFormat.MSG
    connection = Connection(
        id=len(writer.connections) + 1, topic=topic, msgtype=msgtype,
        msgdef=MessageDefinition(fmt, msgdef), digest=rihs01, msgcount=0,
        ext=ConnectionExtRosbag2(serialization_format='cdr', offered_qos_profiles=qos),
        owner=writer)
    dumped = _yaml(dump_qos_v9(qos)).strip()
    if msgtype not in writer.added_types:
        writer.storage.add_msgtype(connection)
        writer.added_types.add(msgtype)
    writer.storage.add_connection(connection, dumped)
    writer.connections.append(connection)
    writer.counts[connection.id] = 0
    return connection


def _close_writer(writer: Writer) -> None:
    """``Writer.close`` of rosbags 0.11: the same metadata, its two YAML dumps by _yaml.

    A bag compressed per file or per message is closed by rosbags itself.
    """
    if writer.compression_mode not in (CompressionMode.NONE, CompressionMode.STORAGE) \
            or writer.version < 9:
        writer.close()
        return
    assert writer.storage is not None
    name = writer.storage.path.name
    duration = max(0, writer.max_timestamp - writer.min_timestamp)
    start = writer.min_timestamp
    count = sum(writer.counts.values())
    info = {
        'version': writer.version,
        'storage_identifier': writer.storage_plugin.name.lower(),
        'relative_file_paths': [name],
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': count,
        'topics_with_message_count': [
            {'topic_metadata': {'name': c.topic, 'type': c.msgtype,
                                'serialization_format': c.ext.serialization_format,
                                'offered_qos_profiles': dump_qos_v9(c.ext.offered_qos_profiles),
                                'type_description_hash': c.digest},
             'message_count': writer.counts[c.id]}
            for c in writer.connections if isinstance(c.ext, ConnectionExtRosbag2)],
        'compression_format': '',
        'compression_mode': '',
        'files': [{'path': name, 'starting_time': {'nanoseconds_since_epoch': start},
                   'duration': {'nanoseconds': duration}, 'message_count': count}],
        'custom_data': writer.custom_data or None,
        'ros_distro': 'rosbags',
    }
    text = _yaml({'rosbag2_bagfile_information': info})
    writer.storage.close(writer.version, _yaml(info).strip())
    writer.storage = None
    tmp = writer.metapath.with_suffix('.yaml.tmp')
    tmp.write_text(text, 'utf8')
    tmp.replace(writer.metapath)


class RateLimiter:
    """Keep at most ``max_rate_hz`` messages per second of message time (0: keep all).

    A message is kept when at least 0.99 / ``max_rate_hz`` has passed since the last kept one:
    the 1 % slack makes a 1 kHz stream decimated to 100 Hz keep exactly every 10th sample
    despite rounding of the stamps. A time going backwards (loop, reset) re-arms the limiter.
    """

    def __init__(self, max_rate_hz: float = 0.0) -> None:
        self.set_rate(max_rate_hz)
        self._last_ns: int | None = None

    def set_rate(self, max_rate_hz: float) -> None:
        """Change the limit (Hz, 0 = unlimited)."""
        if not max_rate_hz >= 0.0:
            raise ValueError(f'max_rate_hz must be >= 0, got {max_rate_hz}')
        self.max_rate_hz = float(max_rate_hz)
        self._min_gap_ns = 0 if max_rate_hz == 0 else int(0.99e9 / max_rate_hz)

    def accept(self, time_ns: int) -> bool:
        """Return True if the message at ``time_ns`` is to be kept (and remember it)."""
        if self._min_gap_ns == 0:
            return True
        if self._last_ns is None or time_ns < self._last_ns or \
                time_ns - self._last_ns >= self._min_gap_ns:
            self._last_ns = time_ns
            return True
        return False

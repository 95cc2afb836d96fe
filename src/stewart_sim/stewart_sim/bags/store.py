"""rosbag2 bag helpers of the stewart suite: write, read, recover (pure Python, no rclpy).

Bags are real rosbag2 bags in the Jazzy layout: a directory holding ``metadata.yaml``
(version 9) and one MCAP file whose channels carry ``cdr`` data, ``ros2msg`` schemas with all
dependencies and the offered QoS profiles. They open with ``ros2 bag info``/``play`` on a
Jazzy install, Foxglove, PlotJuggler, ``rosbags``' ``AnyReader`` and ``mcap`` + ``mcap_ros2``.

Timestamps are integer nanoseconds everywhere (``*_ns``). The *log time* of a message is the
time the recorder stored it under (rosbag2's ``recv_timestamp``); see ``docs/BAGS.md``.

The suite's own types (``stewart_interfaces``) are registered in a rosbags typestore from the
installed ``.msg`` files (found through the ament index), on top of rosbags' Jazzy store.

This module relies on internals of ``rosbags`` 0.11 (pinned in requirements.lock): the MCAP
storage writer's pending chunk (``storage.chunk``) and ``close_chunk()``, used to choose the chunk
size and to flush a chunk on demand, so that a killed writer loses at most its pending chunk;
and its message bookkeeping, which :meth:`BagWriter.write` does in one ``struct.pack`` instead of
rosbags' dozen calls per message (the in-process engine writes thousands of messages per
simulated second; ``test_bag_io.py`` holds the files to rosbags' own bytes).
"""
from __future__ import annotations

import os
import shutil
import struct
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any, Final, Generator, Mapping, Sequence, cast

from rosbags.highlevel import AnyReader
from rosbags.interfaces import (Connection, Qos, QosDurability, QosHistory, QosLiveliness,
                                QosReliability, QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionMode
from rosbags.rosbag2.storage_mcap import McapWriter, PendingChunk
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from stewart_model.errors import StewartError
from stewart_ros.types import INTERFACE_PACKAGES, interface_msg_files, make_typestore

__all__ = [
    'BAG_VERSION', 'STORAGE_PLUGIN', 'DEFAULT_CHUNK_SIZE_BYTES', 'INTERFACE_PACKAGES',
    'BagError', 'BagWriter', 'BagMessage', 'RecoveryReport', 'TopicInfo',
    'interface_msg_files', 'make_typestore', 'qos_from_values', 'qos_to_values',
    'stamp_ns_from_cdr', 'has_leading_stamp', 'read_messages', 'bag_topics', 'bag_custom_data',
    'find_mcap_file', 'scan_mcap', 'recover_bag', 'RateLimiter', 'INFINITE_DURATION',
    'BagDiff', 'compare_bags_exact', 'PROVENANCE_KEYS', 'ensure_readable', 'PENDING_CUSTOM_DATA',
    'mcap_is_complete',
]

BAG_VERSION: Final = 9               # rosbag2 metadata version Jazzy writes
STORAGE_PLUGIN = StoragePlugin.MCAP  # Jazzy's default storage
DEFAULT_CHUNK_SIZE_BYTES = 1 << 20   # rosbag2_storage_mcap's default chunk size (1 MiB)
# RMW_DURATION_INFINITE as rosbag2 writes it (sec, nsec).
INFINITE_DURATION = QosTime(9223372036, 854775807)
_CDR_LE = b'\x00\x01'
_STAMP_TYPES = ('std_msgs/msg/Header', 'builtin_interfaces/msg/Time')
# MCAP Message record: opcode, record length, channel id, sequence, log time, publish time.
_MESSAGE_RECORD = struct.Struct('<BQHIQQ')
#: While a bag is being written, its ``custom_data`` also sits in this file of the bag directory
#: (removed by a clean close), so a bag whose writer was killed keeps its provenance: the run's
#: parameters, its planned end time. :func:`recover_bag` puts it back into ``metadata.yaml``.
PENDING_CUSTOM_DATA = 'custom_data.pending.yaml'
_MCAP_MAGIC = b'\x89MCAP0\r\n'


class BagError(StewartError):
    """A bag cannot be written, read or recovered; the message names the path and the cause."""


# --------------------------------------------------------------------------------------------
# Types
# --------------------------------------------------------------------------------------------
def has_leading_stamp(typestore: Any, msgtype: str) -> bool:
    """Return True when the first field of ``msgtype`` is a ``std_msgs/Header`` or ``Time``.

    Such messages (and ``rosgraph_msgs/Clock``) carry their stamp in the first 8 CDR bytes,
    which :func:`stamp_ns_from_cdr` reads without deserialising.
    """
    if msgtype in _STAMP_TYPES:
        return True
    try:
        fields = typestore.fielddefs[msgtype][1]
    except KeyError:
        return False
    if not fields:
        return False
    _, (kind, sub) = fields[0]
    return kind == 2 and sub in _STAMP_TYPES  # Nodetype.NAME: a nested message


def stamp_ns_from_cdr(data: bytes | memoryview) -> int | None:
    """Stamp (ns) of a CDR little-endian message whose first field is a Header/Time, else None.

    The CDR stream is a 4-byte encapsulation header followed by ``int32 sec, uint32 nanosec``.
    """
    if len(data) < 12 or bytes(data[:2]) != _CDR_LE:
        return None
    sec, nanosec = struct.unpack_from('<iI', data, 4)
    if nanosec >= 1_000_000_000:
        return None
    return sec * 1_000_000_000 + nanosec


# --------------------------------------------------------------------------------------------
# QoS
# --------------------------------------------------------------------------------------------
def _qos_time(ns: int | None) -> QosTime:
    if not ns or ns <= 0:
        return QosTime(0, 0)  # unspecified (rmw default)
    if ns >= 2147483647 * 1_000_000_000:  # DDS and rmw spell "infinite" in several ways
        return INFINITE_DURATION
    return QosTime(int(ns // 1_000_000_000), int(ns % 1_000_000_000))


def qos_from_values(history: int, depth: int, reliability: int, durability: int, *,
                    deadline_ns: int = 0, lifespan_ns: int = 0, liveliness: int = 1,
                    liveliness_lease_ns: int = 0,
                    avoid_ros_namespace_conventions: bool = False) -> Qos:
    """Build a rosbags ``Qos`` from rmw enum values (rclpy's policy ``.value`` numbering).

    rclpy's ``HistoryPolicy``, ``ReliabilityPolicy``, ``DurabilityPolicy`` and
    ``LivelinessPolicy`` use the rmw numbering, which rosbags' ``Qos*`` enums share. Durations of
    0 ns mean "unspecified" and stay 0; ``RMW_DURATION_INFINITE`` is written as rosbag2 does.
    """
    return Qos(QosHistory(int(history)), int(depth), QosReliability(int(reliability)),
               QosDurability(int(durability)), _qos_time(deadline_ns), _qos_time(lifespan_ns),
               QosLiveliness(int(liveliness)), _qos_time(liveliness_lease_ns),
               bool(avoid_ros_namespace_conventions))


def qos_to_values(qos: Qos) -> dict[str, int]:
    """Return the rmw enum values and depth of a rosbags ``Qos`` (keys: history, depth, ...)."""
    return {'history': qos.history.value, 'depth': int(qos.depth),
            'reliability': qos.reliability.value, 'durability': qos.durability.value}


# --------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------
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
    def write(self, topic: str, log_time_ns: int, data: bytes | memoryview) -> None:
        """Write one serialized CDR message under its log time (ns)."""
        if not self._open:
            raise BagError(f'Bag {self.path} is not open')
        try:
            conn = self._connections[topic]
        except KeyError:
            raise BagError(f'Topic {topic} not added to {self.path}') from None
        t = int(log_time_ns)
        storage = self._writer.storage
        chunk: PendingChunk | None
        if self.fast_writes and type(storage) is McapWriter \
                and self._writer.compression_mode != CompressionMode.MESSAGE:
            # What rosbags' Writer.write + McapWriter.write do, in one pack: the same record
            # bytes, chunk bookkeeping and counts (test_bag_io checks the files are equal).
            chunk = storage.chunk
            storage.message_start_time = min(t, storage.message_start_time)
            storage.message_end_time = max(t, storage.message_end_time)
            storage.channel_stats[conn.id] += 1
            chunk.message_start_time = min(t, chunk.message_start_time)
            chunk.message_end_time = max(t, chunk.message_end_time)
            bio = chunk.bio
            chunk.msgs[conn.id].append((t, bio.tell()))
            bio.write(_MESSAGE_RECORD.pack(0x05, 22 + len(data), conn.id, 0, t, t))
            bio.write(data)
            writer = self._writer
            writer.counts[conn.id] += 1
            writer.min_timestamp = min(t, writer.min_timestamp)
            writer.max_timestamp = max(t, writer.max_timestamp)
            if bio.tell() > 2**20:
                storage.close_chunk()
        else:
            self._writer.write(conn, t, data)
            chunk = getattr(storage, 'chunk', None)
        self.message_count += 1
        if chunk is not None and chunk.bio.tell() >= self.chunk_size_bytes:
            self.flush()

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
            mcap.close_chunk()
        mcap.bio.flush()

    def set_custom_data(self, key: str, value: str) -> None:
        """Set a ``custom_data`` entry of ``metadata.yaml`` (before :meth:`close`)."""
        self._custom[str(key)] = str(value)
        self._writer.set_custom_data(str(key), str(value))


# --------------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag: type, message count and the QoS its publishers offered."""

    topic: str
    msgtype: str
    message_count: int
    offered_qos: tuple[Qos, ...]


@dataclass(frozen=True)
class BagMessage:
    """One message read from a bag: topic, type, log time (ns), and the message or raw CDR."""

    topic: str
    msgtype: str
    log_time_ns: int
    msg: Any
    raw: bytes | memoryview | None = None


def _one_line(err: BaseException) -> str:
    """Return the first line of an error's text (YAML and MCAP errors span several)."""
    text = str(err).strip().splitlines()
    return text[0] if text else type(err).__name__


def mcap_is_complete(path: str | os.PathLike[str]) -> bool:
    """Return True when the file ends with the MCAP magic (a writer closed it)."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if size < 2 * len(_MCAP_MAGIC):
            return False
        with open(p, 'rb') as stream:
            stream.seek(size - len(_MCAP_MAGIC))
            return stream.read() == _MCAP_MAGIC
    except OSError:
        return False


def _open_reader(path: str | os.PathLike[str]) -> AnyReader:
    p = Path(path)
    if not p.exists():
        raise BagError(f'No bag at {p}')
    if p.is_dir() and not (p / 'metadata.yaml').exists():
        raise BagError(f'{p} has no metadata.yaml (its recorder was killed?): run '
                       f'`stewart-sim bag recover {p}` first')
    if not p.is_dir():
        raise BagError(f'{p} is not a bag directory (a rosbag2 bag is a directory holding '
                       'metadata.yaml and the storage file)')
    return AnyReader([p], default_typestore=make_typestore())


def bag_topics(path: str | os.PathLike[str]) -> dict[str, TopicInfo]:
    """Return ``{topic: TopicInfo}`` of a bag directory."""
    try:
        with _open_reader(path) as reader:
            out: dict[str, TopicInfo] = {}
            for conn in reader.connections:
                qos = tuple(getattr(conn.ext, 'offered_qos_profiles', ()) or ())
                prev = out.get(conn.topic)
                count = conn.msgcount + (prev.message_count if prev else 0)
                out[conn.topic] = TopicInfo(conn.topic, conn.msgtype, count,
                                            qos or (prev.offered_qos if prev else ()))
            return out
    except BagError:
        raise
    except Exception as err:
        raise BagError(f'Could not read bag {path}: {_one_line(err)}') from None


def bag_custom_data(path: str | os.PathLike[str]) -> dict[str, str]:
    """Return the ``custom_data`` of a bag's ``metadata.yaml`` (empty when none)."""
    import yaml

    meta = Path(path) / 'metadata.yaml'
    try:
        info = yaml.safe_load(meta.read_text(encoding='utf-8'))['rosbag2_bagfile_information']
    except (OSError, KeyError, TypeError, yaml.YAMLError) as err:
        raise BagError(f'Could not read metadata at {meta}: {_one_line(err)}') from None
    return {str(k): str(v) for k, v in (info.get('custom_data') or {}).items()}


def read_messages(path: str | os.PathLike[str], topics: Sequence[str] | None = None, *,
                  raw: bool = False, start_ns: int | None = None,
                  stop_ns: int | None = None) -> Generator[BagMessage, None, None]:
    """Yield the messages of a bag in log-time order.

    Parameters
    ----------
    path
        Bag directory (with ``metadata.yaml``).
    topics
        Topics to read (default all).
    raw
        When true, ``msg`` is None and ``raw`` holds the CDR bytes (no deserialisation).
    start_ns, stop_ns
        Log-time window ``[start_ns, stop_ns)``.
    """
    try:
        reader = _open_reader(path)
        reader.open()
    except BagError:
        raise
    except Exception as err:
        raise BagError(f'Could not read bag {path}: {_one_line(err)}') from None
    try:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        if not conns:
            return
        for conn, log_time_ns, data in reader.messages(connections=conns, start=start_ns,
                                                       stop=stop_ns):
            msg = None if raw else reader.deserialize(data, conn.msgtype)
            yield BagMessage(conn.topic, conn.msgtype, int(log_time_ns), msg,
                             data if raw else None)
    finally:
        reader.close()


# --------------------------------------------------------------------------------------------
# Recovery of a bag whose writer died (no metadata.yaml, no MCAP summary)
# --------------------------------------------------------------------------------------------
@dataclass
class RecoveryReport:
    """What :func:`recover_bag` found and wrote."""

    path: Path
    method: str                               # 'summary' (complete MCAP) or 'rewrite' (scan)
    message_count: int = 0
    topics: dict[str, int] = field(default_factory=dict)
    truncated_bytes: int = 0                  # bytes after the last complete record (dropped)
    original: Path | None = None              # the damaged MCAP, kept next to the new one
    error: str = ''                           # why the scan stopped ('' at a clean end)
    first_ns: int = 0                         # log time of the first message recovered
    last_ns: int = 0                          # log time of the last message recovered
    planned_end_ns: int | None = None         # the run's planned end (custom_data), if known
    custom_data_restored: bool = False        # provenance put back from the pending file

    @property
    def missing_s(self) -> float | None:
        """Return the log time between the last message recovered and the planned end (s).

        What the killed writer had not yet put on disk; None when the end is not known.
        """
        if self.planned_end_ns is None or not self.message_count:
            return None
        return max(0.0, (self.planned_end_ns - self.last_ns) * 1e-9)

    def describe(self) -> str:
        """Describe what was recovered and what was lost, for people."""
        lines = [f'{self.path}: recovered {self.message_count} messages on '
                 f'{len(self.topics)} topics ({self.method})']
        if self.message_count:
            lines.append(f'  log time {self.first_ns * 1e-9:.3f} .. {self.last_ns * 1e-9:.3f} s')
        for topic, n in sorted(self.topics.items()):
            lines.append(f'  {topic}: {n}')
        if self.method == 'summary':
            lines.append('  lost: nothing (the MCAP was complete; metadata.yaml rewritten)')
        else:
            lost = [f'{self.truncated_bytes} bytes after the last complete chunk dropped']
            missing = self.missing_s
            if missing is not None and self.planned_end_ns is not None:   # (one implies both)
                lost.append(f'{missing:.3f} s of log time before the planned end '
                            f'({self.planned_end_ns * 1e-9:.3f} s) not on disk (the writer\'s '
                            'pending chunk and what came after the kill)')
            else:
                lost.append("the writer's pending chunk (at most chunk_size_bytes or "
                            'flush_period_s of data; the planned end is not known)')
            lines.append('  lost: ' + '; '.join(lost))
        if self.original is not None:
            lines.append(f'  damaged file kept as {self.original}')
        if self.custom_data_restored:
            lines.append('  custom_data (provenance) restored')
        return '\n'.join(lines)


def find_mcap_file(path: str | os.PathLike[str]) -> Path:
    """Return the MCAP file of a bag directory (or ``path`` itself if it is a file)."""
    p = Path(path)
    if p.is_file():
        return p
    files = sorted(p.glob('*.mcap'))
    if len(files) != 1:
        raise BagError(f'Expected one .mcap file in {p}, found {len(files)}')
    return files[0]


@dataclass
class _Scan:
    schemas: dict[int, Any] = field(default_factory=dict)
    channels: dict[int, Any] = field(default_factory=dict)
    messages: list[tuple[int, int, bytes]] = field(default_factory=list)  # channel, log_ns, data
    good_bytes: int = 0
    error: str = ''
    complete: bool = False
    metadata: dict[str, str] = field(default_factory=dict)


def scan_mcap(mcap_path: str | os.PathLike[str]) -> _Scan:
    """Read an MCAP linearly up to its last complete record (no summary needed).

    A chunk is only used whole: a chunk cut short by a killed writer ends the scan, so the
    messages returned are those of the complete chunks.
    """
    from mcap.records import Chunk, Channel, Footer, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader, breakup_chunk

    scan = _Scan()
    with open(mcap_path, 'rb') as stream:
        reader = StreamReader(stream, emit_chunks=True)
        try:
            for record in reader.records:
                items = breakup_chunk(record) if isinstance(record, Chunk) else [record]
                for rec in items:
                    if isinstance(rec, Schema):
                        scan.schemas[rec.id] = rec
                    elif isinstance(rec, Channel):
                        scan.channels[rec.id] = rec
                    elif isinstance(rec, Message):
                        scan.messages.append((rec.channel_id, rec.log_time, bytes(rec.data)))
                    elif isinstance(rec, Metadata) and rec.name == 'rosbag2':
                        scan.metadata = dict(rec.metadata)
                    elif isinstance(rec, Footer):
                        scan.complete = True
                scan.good_bytes = stream.tell()
        except Exception as err:  # EndOfFile or a record cut in the middle
            scan.error = f'{type(err).__name__}: {err}'.rstrip(': ')
    return scan


def recover_bag(path: str | os.PathLike[str], *, keep_original: bool = True) -> RecoveryReport:
    """Make a bag whose writer died readable again: write a complete MCAP and ``metadata.yaml``.

    Works without stewart_sim's nodes (only ``mcap``, ``rosbags`` and the ament index).

    * If the MCAP is complete (footer present: the writer died between the MCAP and the
      metadata file), ``metadata.yaml`` is rewritten from the rosbag2 metadata record stored
      in the MCAP; nothing else changes.
    * Otherwise the MCAP is scanned up to its last complete chunk and its messages are written
      into a new, complete MCAP of the same name; the damaged file is kept as
      ``<name>.mcap.damaged`` (or deleted with ``keep_original=False``).

    Parameters
    ----------
    path
        Bag directory.
    keep_original
        Keep the damaged MCAP next to the recovered one.

    Returns
    -------
    RecoveryReport
        Counts per topic, dropped bytes and the method used.

    Raises
    ------
    BagError
        If there is no MCAP, or nothing could be read (no complete chunk).
    """
    bag = Path(path)
    if not bag.exists():
        raise BagError(f'No bag at {bag}')
    mcap_path = find_mcap_file(bag)
    if mcap_path.parent != bag:
        bag = mcap_path.parent
    had_metadata = (bag / 'metadata.yaml').exists()
    if had_metadata and mcap_is_complete(mcap_path) \
            and not (bag / PENDING_CUSTOM_DATA).exists():
        raise BagError(f'{bag} is complete (metadata.yaml and a closed MCAP): nothing to '
                       'recover')
    scan = scan_mcap(mcap_path)
    size = mcap_path.stat().st_size
    topics: dict[str, int] = defaultdict(int)
    for cid, _, _ in scan.messages:
        if cid in scan.channels:
            topics[scan.channels[cid].topic] += 1
    report = RecoveryReport(bag, 'summary' if scan.complete else 'rewrite',
                            len(scan.messages), dict(topics), size - scan.good_bytes,
                            error=scan.error)
    if scan.messages:
        report.first_ns = min(m[1] for m in scan.messages)
        report.last_ns = max(m[1] for m in scan.messages)
    pending: dict[str, str] = {}
    pending_file = bag / PENDING_CUSTOM_DATA
    if pending_file.is_file():
        import yaml

        try:
            loaded = yaml.safe_load(pending_file.read_text(encoding='utf-8')) or {}
            pending = {str(k): str(v) for k, v in loaded.items()}
        except (OSError, yaml.YAMLError, AttributeError):
            pending = {}
    if not pending and had_metadata:
        try:                      # a truncated MCAP whose metadata.yaml survived
            pending = bag_custom_data(bag)
        except BagError:
            pending = {}
    end = pending.get('stewart/end_time_s')
    try:
        if end is not None and float(end) > 0:
            report.planned_end_ns = int(round(float(end) * 1e9))
    except ValueError:
        pass

    if scan.complete and 'serialized_metadata' in scan.metadata:
        import yaml

        info = yaml.safe_load(scan.metadata['serialized_metadata'])
        text = yaml.safe_dump({'rosbag2_bagfile_information': info}, default_flow_style=False)
        (bag / 'metadata.yaml').write_text(text, encoding='utf-8')
        pending_file.unlink(missing_ok=True)
        return report

    if not scan.channels:
        raise BagError(f'Nothing to recover in {mcap_path}: no complete chunk '
                       f'({scan.error or "empty"})')
    report.method = 'rewrite'
    tmp = bag.parent / f'.{bag.name}.recovering'
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    store = get_typestore(Stores.ROS2_JAZZY)
    new_bag = tmp / bag.name
    with BagWriter(new_bag, typestore=store) as writer:
        for cid, chan in sorted(scan.channels.items()):
            schema = scan.schemas.get(chan.schema_id)
            if schema is None:
                continue
            msgdef = schema.data.decode('utf-8')
            if schema.name not in store.fielddefs:
                store.register(get_types_from_msg(msgdef, schema.name))
            qos_text = chan.metadata.get('offered_qos_profiles', '')
            qos = parse_qos(qos_text) if qos_text else []
            writer.add_topic(chan.topic, schema.name, qos, msgdef=msgdef,
                             rihs01=store.hash_rihs01(schema.name))
        for key, value in pending.items():
            writer.set_custom_data(key, value)
        report.custom_data_restored = bool(pending)
        writer.set_custom_data('stewart/recovered_from', mcap_path.name)
        for cid, log_ns, data in sorted(scan.messages, key=lambda m: m[1]):
            chan = scan.channels.get(cid)
            if chan is not None and writer.has_topic(chan.topic):
                writer.write(chan.topic, log_ns, data)
    new_mcap = find_mcap_file(new_bag)
    if keep_original:
        report.original = mcap_path.with_name(mcap_path.name + '.damaged')
        mcap_path.replace(report.original)
    else:
        mcap_path.unlink()
    target = bag / f'{bag.name}.mcap'
    shutil.move(str(new_mcap), str(target))
    shutil.move(str(new_bag / 'metadata.yaml'), str(bag / 'metadata.yaml'))
    shutil.rmtree(tmp, ignore_errors=True)
    pending_file.unlink(missing_ok=True)
    return report


def ensure_readable(path: str | os.PathLike[str], notice: Any = None) -> RecoveryReport | None:
    """Recover a bag whose writer was killed before a tool reads it (with a notice).

    Returns the :class:`RecoveryReport` when a recovery was needed, else None.

    Raises
    ------
    BagError
        No bag at ``path``, or nothing to recover.
    """
    p = Path(path)
    if not p.exists():
        raise BagError(f'No bag at {p}')
    if not p.is_dir():
        return None                   # the reader names what is wrong
    files = sorted(p.glob('*.mcap'))
    missing_meta = not (p / 'metadata.yaml').exists()
    truncated = len(files) == 1 and not mcap_is_complete(files[0])
    if files and (missing_meta or truncated):
        report = recover_bag(p)
        if notice is not None:
            why = ('had no metadata.yaml (its recorder was killed?)' if missing_meta
                   else 'has a truncated MCAP')
            notice(f'notice: {p} {why}; recovered:\n' + report.describe())
        return report
    return None


# --------------------------------------------------------------------------------------------
# Rate limiting for the recorder
# --------------------------------------------------------------------------------------------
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


# --------------------------------------------------------------------------------------------
# Exact comparison
# --------------------------------------------------------------------------------------------
#: custom_data keys that say how a bag was made, not what it holds (ignored by default).
PROVENANCE_KEYS = ('stewart/engine',)


@dataclass
class BagDiff:
    """Result of :func:`compare_bags_exact`: empty ``differences`` means identical."""

    topics: dict[str, int] = field(default_factory=dict)    # topic -> messages compared
    differences: list[str] = field(default_factory=list)

    @property
    def identical(self) -> bool:
        """True when every topic, type, QoS, custom datum and message is the same."""
        return not self.differences

    def __str__(self) -> str:
        if self.identical:
            return (f'identical: {sum(self.topics.values())} messages on '
                    f'{len(self.topics)} topics')
        return 'different:\n  ' + '\n  '.join(self.differences[:20])


def compare_bags_exact(bag_a: str | os.PathLike[str], bag_b: str | os.PathLike[str], *,
                       ignore_custom: Sequence[str] = PROVENANCE_KEYS) -> BagDiff:
    """Compare two bags message for message.

    Same topics, types, offered QoS, custom data (but ``ignore_custom``), and per topic the
    same sequence of (log time, CDR bytes).

    The interleaving of *different* topics at one log time is not compared: it is the order in
    which a transport delivered them, not part of any topic's content (readers sort by time).
    """
    diff = BagDiff()
    ta, tb = bag_topics(bag_a), bag_topics(bag_b)
    if set(ta) != set(tb):
        diff.differences.append(f'topics: only in A {sorted(set(ta) - set(tb))}, only in B '
                                f'{sorted(set(tb) - set(ta))}')
    for topic in sorted(set(ta) & set(tb)):
        a, b = ta[topic], tb[topic]
        if a.msgtype != b.msgtype:
            diff.differences.append(f'{topic}: type {a.msgtype} vs {b.msgtype}')
        if [qos_to_values(q) for q in a.offered_qos] != [qos_to_values(q) for q in b.offered_qos]:
            diff.differences.append(f'{topic}: offered QoS {a.offered_qos} vs {b.offered_qos}')
    ca = {k: v for k, v in bag_custom_data(bag_a).items() if k not in ignore_custom}
    cb = {k: v for k, v in bag_custom_data(bag_b).items() if k not in ignore_custom}
    if ca != cb:
        keys = sorted(k for k in set(ca) | set(cb) if ca.get(k) != cb.get(k))
        diff.differences.append(f'custom_data differs in {keys}')
    common = sorted(set(ta) & set(tb))
    seq_a: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
    seq_b: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
    for bag, seq in ((bag_a, seq_a), (bag_b, seq_b)):
        for m in read_messages(bag, common, raw=True):
            seq[m.topic].append((m.log_time_ns, bytes(m.raw or b'')))
    for topic in common:
        a_msgs, b_msgs = _sorted_stable(seq_a[topic]), _sorted_stable(seq_b[topic])
        diff.topics[topic] = min(len(a_msgs), len(b_msgs))
        if len(a_msgs) != len(b_msgs):
            diff.differences.append(f'{topic}: {len(a_msgs)} vs {len(b_msgs)} messages')
        for i, (x, y) in enumerate(zip(a_msgs, b_msgs)):
            if x != y:
                what = 'log time' if x[0] != y[0] else 'bytes'
                diff.differences.append(f'{topic}: message {i} differs in {what} (log times '
                                        f'{x[0]} / {y[0]} ns)')
                break
    return diff


def _sorted_stable(messages: list[tuple[int, bytes]]) -> list[tuple[int, bytes]]:
    """Return the messages in log-time order, keeping the written order of equal times.

    A reader merging chunks may hand equal times of one topic back in either order.
    """
    return [m for _, m in sorted(enumerate(messages), key=lambda im: (im[1][0], im[0]))]

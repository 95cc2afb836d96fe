"""The rosbag2 layout the suite writes: version, storage, QoS values, stamps in CDR, errors.

Shared by the writer (:mod:`.write`), the readers (:mod:`.read`), the recovery (:mod:`.recover`)
and the comparison (:mod:`.compare`). Timestamps are integer nanoseconds everywhere (``*_ns``).
"""
from __future__ import annotations

import struct
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import StoragePlugin

from stewart_model.errors import StewartError

__all__ = [
    'BAG_VERSION', 'STORAGE_PLUGIN', 'DEFAULT_CHUNK_SIZE_BYTES', 'INFINITE_DURATION',
    'PENDING_CUSTOM_DATA', 'MCAP_MAGIC', 'MESSAGE_RECORD', 'BagError', 'has_leading_stamp',
    'stamp_ns_from_cdr', 'stamps_ns_of_rows', 'qos_from_values', 'qos_to_values',
]

BAG_VERSION: Final = 9               # rosbag2 metadata version Jazzy writes
STORAGE_PLUGIN = StoragePlugin.MCAP  # Jazzy's default storage
DEFAULT_CHUNK_SIZE_BYTES = 1 << 20   # rosbag2_storage_mcap's default chunk size (1 MiB)
# RMW_DURATION_INFINITE as rosbag2 writes it (sec, nsec).
INFINITE_DURATION = QosTime(9223372036, 854775807)
_CDR_LE = b'\x00\x01'
_STAMP_TYPES = ('std_msgs/msg/Header', 'builtin_interfaces/msg/Time')
# MCAP Message record: opcode, record length, channel id, sequence, log time, publish time.
MESSAGE_RECORD = struct.Struct('<BQHIQQ')
#: While a bag is being written, its ``custom_data`` also sits in this file of the bag directory
#: (removed by a clean close), so a bag whose writer was killed keeps its provenance: the run's
#: parameters, its planned end time. :func:`recover_bag` puts it back into ``metadata.yaml``.
PENDING_CUSTOM_DATA = 'custom_data.pending.yaml'
MCAP_MAGIC = b'\x89MCAP0\r\n'


class BagError(StewartError):
    """A bag cannot be written, read or recovered; the message names the path and the cause."""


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


def stamps_ns_of_rows(rows: NDArray[np.uint8]) -> NDArray[np.int64] | None:
    """Return the stamps [ns] of ``(n, size)`` rows of CDR messages.

    Each is read as :func:`stamp_ns_from_cdr` reads one; None unless every row has one.
    """
    if rows.ndim != 2 or rows.shape[1] < 12 or not len(rows):
        return None
    if np.any(rows[:, 0] != _CDR_LE[0]) or np.any(rows[:, 1] != _CDR_LE[1]):
        return None
    sec = np.ascontiguousarray(rows[:, 4:8]).view('<i4')[:, 0].astype(np.int64)
    nanosec = np.ascontiguousarray(rows[:, 8:12]).view('<u4')[:, 0].astype(np.int64)
    if np.any(nanosec >= 1_000_000_000):
        return None
    return sec * 1_000_000_000 + nanosec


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

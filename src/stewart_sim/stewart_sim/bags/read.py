"""Read rosbag2 bags: topics and counts, ``custom_data``, messages (deserialised or raw CDR)."""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Generator, Sequence

from rosbags.highlevel import AnyReader
from rosbags.interfaces import Qos

from stewart_ros.types import make_typestore
from stewart_sim.bags.layout import MCAP_MAGIC, BagError

__all__ = ['TopicInfo', 'BagMessage', 'mcap_is_complete', 'bag_topics', 'bag_custom_data',
           'read_messages', 'one_line']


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


def one_line(err: BaseException) -> str:
    """Return the first line of an error's text (YAML and MCAP errors span several)."""
    text = str(err).strip().splitlines()
    return text[0] if text else type(err).__name__


def mcap_is_complete(path: str | os.PathLike[str]) -> bool:
    """Return True when the file ends with the MCAP magic (a writer closed it)."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if size < 2 * len(MCAP_MAGIC):
            return False
        with open(p, 'rb') as stream:
            stream.seek(size - len(MCAP_MAGIC))
            return stream.read() == MCAP_MAGIC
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
        raise BagError(f'Could not read bag {path}: {one_line(err)}') from None


def bag_custom_data(path: str | os.PathLike[str]) -> dict[str, str]:
    """Return the ``custom_data`` of a bag's ``metadata.yaml`` (empty when none)."""
    import yaml

    meta = Path(path) / 'metadata.yaml'
    try:
        info = yaml.safe_load(meta.read_text(encoding='utf-8'))['rosbag2_bagfile_information']
    except (OSError, KeyError, TypeError, yaml.YAMLError) as err:
        raise BagError(f'Could not read metadata at {meta}: {one_line(err)}') from None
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
        raise BagError(f'Could not read bag {path}: {one_line(err)}') from None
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

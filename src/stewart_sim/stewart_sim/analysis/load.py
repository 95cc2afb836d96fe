"""Read a run's bag into arrays: the analysed topics as time series in model conventions.

The series (:class:`RunData` and its parts) are what the metrics (:mod:`.metrics`) and the
figures (:mod:`.figures`) work on. A stamp that comes more than once (the plant re-publishes
while it waits) keeps its last message.

The four per-step topics (~97 % of a bag's messages) are read as raw CDR and decoded a topic at
a time with numpy (:func:`stewart_ros.wire.decode_leg_state_rows` and its siblings): a
message object per message cost rosbags ~40 us each. A topic whose messages are not all one
fixed layout (a frame_id or model name that changed, a malformed message) is read again as
message objects and decoded by :mod:`stewart_ros.decode`, as it always was: the two paths give
the same arrays, bit for bit (``test/bags/test_load_blocks.py``). The status topics are few:
message objects, deserialised from the same single pass over the bag (:func:`_objects_from_raw`).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import yaml
from numpy.typing import NDArray

from stewart_model.kinematics import DOF_NAMES as _MODEL_DOF_NAMES
from stewart_ros import wire
from stewart_ros.decode import (field_rows, poses_from_arrays, poses_from_msgs, stamp_ns,
                                twists_from_msgs)
from stewart_ros.names import (TOPIC_CONTROLLER_STATUS, TOPIC_CURRENTS, TOPIC_DEMAND,
                               TOPIC_LEG_STATE, TOPIC_PLANT_STATUS, TOPIC_TRUE_MOTION)
from stewart_sim.bags import BagError, bag_custom_data, read_messages
from stewart_sim.bags.read import one_line

__all__ = [
    'DOF_NAMES', 'LINEAR_DOFS', 'ANGULAR_DOFS', 'ANALYSED_TOPICS', 'NEUTRAL_HEIGHT_KEY',
    'N_LEGS', 'MotionSeries', 'CurrentSeries', 'LegSeries', 'StatusSeries', 'RunData',
    'default_neutral_height_m', 'load_run', 'read_objects', 'run_parameters',
]

Array = NDArray[np.float64]

# The topic names' one home (stewart_ros.names imports no rclpy, so analysis runs without ROS).
ANALYSED_TOPICS = (TOPIC_DEMAND, TOPIC_TRUE_MOTION, TOPIC_CURRENTS, TOPIC_LEG_STATE,
                   TOPIC_PLANT_STATUS, TOPIC_CONTROLLER_STATUS)

# Decoded a block at a time from raw CDR (the rest: message objects).
_BLOCK_TOPICS = (TOPIC_DEMAND, TOPIC_TRUE_MOTION, TOPIC_CURRENTS, TOPIC_LEG_STATE)
_STATUS_TOPICS = (TOPIC_PLANT_STATUS, TOPIC_CONTROLLER_STATUS)

DOF_NAMES = _MODEL_DOF_NAMES                   # the model's (one home)
LINEAR_DOFS = (0, 1, 2)
ANGULAR_DOFS = (3, 4, 5)
NEUTRAL_HEIGHT_KEY = 'stewart/neutral_height_m'
N_LEGS = 6


# --------------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------------
@dataclass
class MotionSeries:
    """PlatformMotion samples: stamps (ns), pose (N, 6) (x, y, heave, roll, pitch, yaw), twist."""

    stamp_ns: NDArray[np.int64]
    pose: Array
    twist: Array

    def __len__(self) -> int:
        return len(self.stamp_ns)


@dataclass
class CurrentSeries:
    """ActuatorCurrents samples (one per control step after de-duplication), (N, 6) arrays."""

    stamp_ns: NDArray[np.int64]
    step: NDArray[np.int64]
    total_a: Array
    feedforward_a: Array
    feedback_a: Array
    saturated: NDArray[np.bool_]
    demanded_force_n: Array
    feedforward_model: list[str]

    def __len__(self) -> int:
        return len(self.stamp_ns)


@dataclass
class LegSeries:
    """LegState samples: stamps (ns), length (m), velocity (m/s), force (N), (N, 6) arrays."""

    stamp_ns: NDArray[np.int64]
    length_m: Array
    velocity_m_s: Array
    force_n: Array

    def __len__(self) -> int:
        return len(self.stamp_ns)


@dataclass
class StatusSeries:
    """Counters of a status topic over time: stamps (ns) and named integer columns."""

    stamp_ns: NDArray[np.int64]
    values: dict[str, NDArray[np.int64]]

    def __len__(self) -> int:
        return len(self.stamp_ns)


@dataclass
class RunData:
    """Everything the analysis reads from one bag."""

    path: Path
    neutral_height_m: float
    demand: MotionSeries
    true: MotionSeries
    currents: CurrentSeries
    legs: LegSeries
    plant_status: StatusSeries
    controller_status: StatusSeries

    @property
    def t0_ns(self) -> int:
        """Time origin of the figures: the first stamp of the demand (else of anything)."""
        for series in (self.demand, self.true, self.currents, self.legs):
            if len(series):
                return int(series.stamp_ns[0])
        return 0


def _dedupe(stamps: list[int]) -> NDArray[np.int64]:
    """Return the indices keeping the last message of each stamp, sorted by stamp.

    The plant re-publishes while waiting, so a stamp can come more than once.
    """
    last: dict[int, int] = {}
    for i, s in enumerate(stamps):
        last[s] = i
    return np.array([last[s] for s in sorted(last)], dtype=np.int64)


def _motion(msgs: list[Any], neutral_height_m: float) -> MotionSeries:
    stamps = [stamp_ns(m) for m in msgs]
    keep = _dedupe(stamps)
    msgs = [msgs[i] for i in keep]
    return MotionSeries(np.array([stamps[i] for i in keep], dtype=np.int64),
                        poses_from_msgs([m.pose for m in msgs], neutral_height_m),
                        twists_from_msgs([m.twist for m in msgs]))


def _arr(msgs: list[Any], name: str, dtype: Any = float) -> Any:
    return field_rows(msgs, name, N_LEGS, dtype)


def _currents(msgs: list[Any]) -> CurrentSeries:
    # One command per control step: keep the last message of each step (re-sends are equal).
    last: dict[int, int] = {}
    for i, m in enumerate(msgs):
        last[int(m.step)] = i
    keep = [last[s] for s in sorted(last)]
    msgs = [msgs[i] for i in keep]
    return CurrentSeries(
        np.array([stamp_ns(m) for m in msgs], dtype=np.int64),
        np.array([int(m.step) for m in msgs], dtype=np.int64),
        _arr(msgs, 'total_a'), _arr(msgs, 'feedforward_a'), _arr(msgs, 'feedback_a'),
        _arr(msgs, 'saturated', bool), _arr(msgs, 'demanded_force_n'),
        [str(m.feedforward_model) for m in msgs])


def _legs(msgs: list[Any]) -> LegSeries:
    keep = _dedupe([stamp_ns(m) for m in msgs])
    msgs = [msgs[i] for i in keep]
    return LegSeries(np.array([stamp_ns(m) for m in msgs], dtype=np.int64),
                     _arr(msgs, 'length_m'), _arr(msgs, 'velocity_m_s'), _arr(msgs, 'force_n'))


def _status(msgs: list[Any], names: Sequence[str]) -> StatusSeries:
    return StatusSeries(np.array([stamp_ns(m) for m in msgs], dtype=np.int64),
                        {n: np.array([int(getattr(m, n)) for m in msgs], dtype=np.int64)
                         for n in names})


def default_neutral_height_m(bag: str | os.PathLike[str] | None = None) -> float:
    """Neutral height z_p0 (m): the bag's ``custom_data`` entry, else the model's default."""
    if bag is not None:
        try:
            value = bag_custom_data(bag).get(NEUTRAL_HEIGHT_KEY)
            if value is not None:
                return float(value)
        except (BagError, ValueError):
            pass
    from stewart_model.params import default_params

    return float(default_params().geometry.neutral_height_m)


# The block path: raw CDR rows of one layout -> the same series as the functions above.
def _last_of_each(keys: NDArray[np.int64]) -> NDArray[np.int64]:
    """Return the indices keeping the last row of each key, sorted by key (:func:`_dedupe`)."""
    _, first_from_end = np.unique(keys[::-1], return_index=True)
    return (len(keys) - 1 - first_from_end).astype(np.int64)


def _motion_block(rows: Any, neutral_height_m: float) -> MotionSeries:
    b = wire.decode_motion_fields_rows(rows)
    keep = _last_of_each(b.stamp_ns)
    return MotionSeries(b.stamp_ns[keep],
                        poses_from_arrays(b.position_m[keep], b.orientation_xyzw[keep],
                                          neutral_height_m), b.twist[keep])


def _currents_block(rows: Any) -> CurrentSeries:
    b = wire.decode_currents_rows(rows)
    keep = _last_of_each(b.step)
    return CurrentSeries(b.stamp_ns[keep], b.step[keep], b.total_a[keep], b.feedforward_a[keep],
                         b.feedback_a[keep], b.saturated[keep], b.demanded_force_n[keep],
                         [b.feedforward_model] * len(keep))


def _legs_block(rows: Any) -> LegSeries:
    b = wire.decode_leg_state_rows(rows)
    keep = _last_of_each(b.stamp_ns)
    return LegSeries(b.stamp_ns[keep], b.length_m[keep], b.velocity_m_s[keep], b.force_n[keep])


def _decoders(neutral_height_m: float) -> dict[str, tuple[Any, Any]]:
    """``{topic: (block decoder of rows, per-message decoder of message objects)}``."""
    return {
        TOPIC_DEMAND: (lambda r: _motion_block(r, neutral_height_m),
                       lambda m: _motion(m, neutral_height_m)),
        TOPIC_TRUE_MOTION: (lambda r: _motion_block(r, neutral_height_m),
                            lambda m: _motion(m, neutral_height_m)),
        TOPIC_CURRENTS: (_currents_block, _currents),
        TOPIC_LEG_STATE: (_legs_block, _legs)}


def read_objects(bag: str | os.PathLike[str], topics: Sequence[str]) -> dict[str, list[Any]]:
    """``{topic: [message objects]}`` of ``topics`` in bag order (rosbags' deserialisation).

    A message rosbags cannot deserialise raises :class:`BagError` naming the topics read.
    """
    out: dict[str, list[Any]] = {t: [] for t in topics}
    if not topics:
        return out
    try:
        for m in read_messages(bag, topics):
            out[m.topic].append(m.msg)
    except BagError:
        raise
    except Exception as err:
        raise BagError(f'{bag}: a message of {", ".join(topics)} could not be decoded: '
                       f'{one_line(err)}') from None
    return out


def _read_raw(bag: str | os.PathLike[str], topics: Sequence[str]
              ) -> tuple[dict[str, list[bytes | memoryview]], dict[str, str]]:
    """``{topic: [raw CDR messages]}`` of ``topics`` in bag order, and ``{topic: msgtype}``."""
    out: dict[str, list[bytes | memoryview]] = {t: [] for t in topics}
    types: dict[str, str] = {}
    for m in read_messages(bag, topics, raw=True):
        assert m.raw is not None                    # raw=True: the CDR bytes, always
        out[m.topic].append(m.raw)
        types[m.topic] = m.msgtype
    return out, types


def _type_hashes(bag: str | os.PathLike[str]) -> dict[str, str]:
    """``{topic: RIHS01 type hash}`` from the bag's ``metadata.yaml`` (empty when unreadable)."""
    loader = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
    try:
        text = (Path(bag) / 'metadata.yaml').read_text(encoding='utf-8')
        info = yaml.load(text, Loader=loader)['rosbag2_bagfile_information']
        return {str(t['topic_metadata']['name']): str(t['topic_metadata']['type_description_hash'])
                for t in info['topics_with_message_count']}
    except (OSError, KeyError, TypeError, yaml.YAMLError):
        return {}


def _objects_from_raw(bag: str | os.PathLike[str], raw: dict[str, list[bytes | memoryview]],
                      types: dict[str, str], topics: Sequence[str]) -> dict[str, list[Any]]:
    """Message objects of ``topics`` (a few status messages), from raw CDR already read.

    rosbags deserialises a bag by the definitions stored in it; the installed ones
    (:func:`stewart_ros.types.make_typestore`) give the same objects when their RIHS01 hash is
    the bag's. Otherwise, or on any trouble, the topics are read again the rosbags way
    (:func:`read_objects`), which also names a topic that cannot be decoded.
    """
    from stewart_ros.types import make_typestore

    store, hashes = make_typestore(), _type_hashes(bag)
    present = [t for t in topics if raw.get(t)]
    try:
        if all(hashes.get(t) == store.hash_rihs01(types[t]) for t in present):
            return {t: [store.deserialize_cdr(bytes(d), types[t]) for d in raw.get(t, [])]
                    for t in topics}
    except Exception:       # noqa: BLE001 - rosbags' own reading decides (and explains)
        pass
    return read_objects(bag, topics)


def _block_or_none(decode: Any, raw: list[bytes | memoryview], topic: str) -> Any:
    """Decode a topic's raw messages as one block; None when they are not one layout."""
    if not raw:
        return None
    try:
        return decode(wire.stack_rows(raw, topic))
    except wire.WireError:
        return None     # read again as message objects: the per-message path decides


def load_run(bag: str | os.PathLike[str], neutral_height_m: float | None = None) -> RunData:
    """Read the analysed topics of a bag into arrays (missing topics give empty series).

    Parameters
    ----------
    bag
        Bag directory.
    neutral_height_m
        z_p0 (m) subtracted from the absolute z of PlatformMotion; default
        :func:`default_neutral_height_m`.

    Raises
    ------
    BagError
        The bag cannot be read, or a message of a topic cannot be decoded (the topic named).
    """
    if neutral_height_m is None:
        neutral_height_m = default_neutral_height_m(bag)
    decoders = _decoders(float(neutral_height_m))
    raw, types = _read_raw(bag, _BLOCK_TOPICS + _STATUS_TOPICS)     # one pass over the bag
    series = {t: _block_or_none(decoders[t][0], raw[t], t) for t in _BLOCK_TOPICS}
    objects = _objects_from_raw(bag, raw, types, _STATUS_TOPICS)
    for t in _BLOCK_TOPICS:
        if series[t] is None:   # one topic at a time, so that an error names its topic
            series[t] = decoders[t][1](read_objects(bag, [t])[t] if raw[t] else [])
    return RunData(
        Path(bag), float(neutral_height_m), series[TOPIC_DEMAND], series[TOPIC_TRUE_MOTION],
        series[TOPIC_CURRENTS], series[TOPIC_LEG_STATE],
        _status(objects[TOPIC_PLANT_STATUS], ('mode', 'watchdog_trips', 'rejected_commands')),
        _status(objects[TOPIC_CONTROLLER_STATUS], ('saturation_events', 'rejected_demands')))


def run_parameters(bag: str | os.PathLike[str]) -> dict[str, Any] | None:
    """Return the ``parameters`` of the run a bag belongs to (its ``run.yaml``), or None.

    ``run.yaml`` is looked for beside the bag folder, then inside it.
    """
    bag = Path(bag)
    for folder in (bag.parent, bag):
        path = folder / 'run.yaml'
        if path.is_file():
            data = yaml.safe_load(path.read_text(encoding='utf-8')) or {}
            return dict(data.get('parameters') or {})
    return None

"""CDR bytes of the suite's per-step messages, to and from numpy: the hot path of both engines.

The DDS nodes publish these bytes (``Publisher.publish(bytes)``) and subscribe with
``raw=True``; the in-process engine writes the same bytes into its bag. So the two engines'
bags hold the same serialized messages by construction, and no Python message object is built
per step on the 1 kHz path. ``test/ros/test_wire.py`` holds every encoder to
``rclpy.serialization.serialize_message`` of the message that :mod:`stewart_ros.convert` builds
from the same arrays (byte for byte), and every decoder to ``deserialize_message``.

Encoding: what rmw_fastrtps writes for ROS 2 — a 4-byte encapsulation header ``00 01 00 00``
(plain CDR, little endian), then the fields, each primitive aligned to its size relative to the
end of that header; strings are ``uint32`` length (with the NUL) + bytes + NUL; sequences are a
``uint32`` count + elements; fixed arrays have no count. Every padding byte is zero, and the
message is zero-padded to a whole 4-byte word, as a DDS reader receives it (:func:`pad4`).

Stamps are integer nanoseconds (``stamp_ns``). Poses are the model's ``(x, y, heave, roll,
pitch, yaw)``, converted at this boundary exactly as :func:`stewart_ros.convert.pose_to_msg`
does (absolute z, unit quaternion ``(x, y, z, w)``).
"""
from __future__ import annotations

import math
import struct
from functools import lru_cache
from typing import Any, NamedTuple, Sequence, Union

import numpy as np
from numpy.typing import NDArray

from stewart_model.errors import StewartError

from .names import LEG_JOINT_NAMES, WORLD_FRAME  # names, not topics: no rclpy here

__all__ = [
    'WireError', 'CDR_HEADER', 'stamp_of', 'encode_clock', 'decode_clock', 'encode_leg_state',
    'decode_leg_state', 'encode_motion', 'decode_motion', 'encode_currents', 'decode_currents',
    'encode_joint_state', 'encode_pose_estimate', 'quaternion_xyzw', 'rpy_of_quaternion',
    'Currents', 'Motion', 'Legs', 'pad4', 'FloatVector', 'BoolVector',
    'Rows', 'quaternion_xyzw_rows', 'rpy_of_quaternion_rows', 'clock_rows', 'leg_state_rows',
    'motion_rows', 'decode_motion_rows', 'currents_rows', 'joint_state_rows',
    'pose_estimate_rows', 'encode_plant_status', 'encode_controller_status',
    'encode_trajectory_status', 'MarkerShape', 'encode_marker_array',
    'encode_pose_with_covariance', 'stack_rows', 'LegStateBlock', 'MotionBlock', 'CurrentsBlock',
    'decode_leg_state_rows', 'decode_motion_fields_rows', 'decode_currents_rows',
    'Template', 'leg_state_template', 'currents_template', 'decode_motions',
]

Array = NDArray[np.float64]
#: A vector argument of the encoders: a sequence of floats or a float array (packed as doubles).
FloatVector = Union[Sequence[float], NDArray[np.floating[Any]]]
#: The ``saturated`` flags of :func:`encode_currents`: a sequence of bools or a bool array.
BoolVector = Union[Sequence[bool], NDArray[np.bool_]]
CDR_HEADER = b'\x00\x01\x00\x00'  # plain CDR, little endian (what Fast DDS writes on x86)
_NS = 1_000_000_000


class WireError(StewartError):
    """Bytes that are not the expected message (too short, big endian, malformed)."""


class _Layout:
    """Build a ``struct`` format with CDR alignment (offsets relative to the payload start).

    ``marks`` records where each primitive starts in the message (header included), for the
    row encoders (:class:`Rows`); ``widths`` its size in bytes, ``strings`` each fixed string's
    ``(start, size)`` (length word included) and ``texts`` its encoded bytes, for the row
    decoders (:func:`decode_leg_state_rows` ...).
    """

    def __init__(self) -> None:
        self.fmt = ['<']
        self.offset = 0
        self.marks: list[int] = []
        self.widths: list[int] = []
        self.strings: list[tuple[int, int]] = []
        self.texts: list[bytes] = []

    def align(self, size: int) -> None:
        pad = (-self.offset) % size
        if pad:
            self.fmt.append(f'{pad}x')
            self.offset += pad

    def prim(self, code: str, size: int, count: int = 1) -> None:
        self.align(size)
        self.marks.append(len(CDR_HEADER) + self.offset)
        self.widths.append(size * count)
        self.fmt.append(f'{count}{code}' if count > 1 else code)
        self.offset += size * count

    def const_string(self, text: str) -> bytes:
        """Append a string whose content is fixed; return its encoded bytes (length + NUL)."""
        data = text.encode() + b'\x00'
        self.align(4)
        self.strings.append((len(CDR_HEADER) + self.offset, 4 + len(data)))
        self.texts.append(data)
        self.fmt.append(f'I{len(data)}s')
        self.offset += 4 + len(data)
        return data

    def compile(self) -> struct.Struct:
        return struct.Struct(''.join(self.fmt))


def pad4(data: bytes) -> bytes:
    """Zero-pad ``data`` to a multiple of 4 bytes.

    That is what a DDS reader receives (Fast DDS transmits whole 4-byte words), so bags hold
    the same bytes whichever engine wrote them.
    """
    extra = (-len(data)) % 4
    return data + b'\x00' * extra if extra else data


def _split(stamp_ns: int) -> tuple[int, int]:
    return int(stamp_ns // _NS), int(stamp_ns % _NS)


# ---------------------------------------------------------------------------------------------
# Orientation at the boundary (the same arithmetic as stewart_model.rotations, scalar form)
# ---------------------------------------------------------------------------------------------
def quaternion_xyzw(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """Return the unit quaternion ``(x, y, z, w)`` of ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    The single-sample conversion at the ROS boundary, used by both the object conversions
    (:func:`stewart_ros.convert.pose_to_msg`) and the encoders here, so the two cannot differ;
    it agrees with the batch :func:`stewart_model.rotations.quaternion_from_rpy` to rounding
    (``test_wire.py``).
    """
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def rpy_of_quaternion(qx: float, qy: float, qz: float, qw: float) -> tuple[float, float, float]:
    """``(roll, pitch, yaw)`` of a quaternion, normalised first (NaNs for a zero/non-finite one).

    The scalar form of :func:`stewart_model.rotations.rpy_from_quaternion` (quaternion ->
    matrix -> angles, the same formulas), the one conversion used at the ROS boundary by
    :mod:`stewart_ros.convert` and the decoders here; agrees with the batch form to rounding
    (``test_wire.py``).
    """
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if not math.isfinite(norm) or norm < 1e-9:
        return (math.nan, math.nan, math.nan)
    x, y, z, w = qx / norm, qy / norm, qz / norm, qw / norm
    r00 = 1.0 - 2.0 * (y * y + z * z)
    r10 = 2.0 * (x * y + z * w)
    r20 = 2.0 * (x * z - y * w)
    r21 = 2.0 * (y * z + x * w)
    r22 = 1.0 - 2.0 * (x * x + y * y)
    return (math.atan2(r21, r22), math.atan2(-r20, math.hypot(r00, r10)), math.atan2(r10, r00))


# ---------------------------------------------------------------------------------------------
# Header-led readers
# ---------------------------------------------------------------------------------------------
def _floats(values: Any) -> Any:
    """``values`` as Python numbers for ``struct.pack``: an array's ``tolist()``, else as given.

    The same numbers bit for bit; unpacking an array element by element makes a numpy scalar
    of each (an ActuatorCurrents' 42 of them took 10 us to pack, 3 us from lists).
    """
    return values.tolist() if isinstance(values, np.ndarray) else values


def _check(data: bytes, minimum: int, what: str) -> None:
    if len(data) < minimum:
        raise WireError(f'{what}: {len(data)} bytes, expected at least {minimum}')
    if data[:2] != CDR_HEADER[:2]:
        raise WireError(f'{what}: encapsulation {data[:2].hex()} is not little-endian CDR '
                        f'({CDR_HEADER[:2].hex()})')


def stamp_of(data: bytes) -> int:
    """Stamp (ns) of a message whose first field is a Header or a Time (e.g. Clock)."""
    _check(data, 12, 'stamped message')
    sec, nsec = struct.unpack_from('<iI', data, 4)
    return sec * _NS + nsec


def _after_header(data: bytes, what: str) -> tuple[int, int]:
    """(stamp_ns, payload offset after Header) of a Header-led message."""
    _check(data, 16, what)
    sec, nsec, n = struct.unpack_from('<iII', data, 4)
    end = 16 + n
    if n < 1 or end > len(data):
        raise WireError(f'{what}: frame_id length {n} beyond the {len(data)}-byte message')
    return sec * _NS + nsec, end


def _aligned(offset: int, size: int) -> int:
    payload = offset - 4
    return offset + (-payload) % size


# ---------------------------------------------------------------------------------------------
# rosgraph_msgs/Clock
# ---------------------------------------------------------------------------------------------
_CLOCK = struct.Struct('<4siI')


def encode_clock(stamp_ns: int) -> bytes:
    """``rosgraph_msgs/Clock`` at ``stamp_ns``."""
    return _CLOCK.pack(CDR_HEADER, *_split(stamp_ns))


def decode_clock(data: bytes) -> int:
    """Stamp (ns) of a ``rosgraph_msgs/Clock``."""
    return stamp_of(data)


# ---------------------------------------------------------------------------------------------
# stewart_interfaces/LegState: header, float64[6] length_m, velocity_m_s, force_n
# ---------------------------------------------------------------------------------------------
@lru_cache(maxsize=None)
def _leg_state_plan(frame: str) -> _Layout:
    lay = _Layout()
    lay.prim('i', 4)
    lay.prim('I', 4)
    lay.const_string(frame)
    lay.prim('d', 8, 18)
    return lay


@lru_cache(maxsize=None)
def _leg_state_layout(frame: str) -> tuple[struct.Struct, bytes, tuple[int, ...]]:
    lay = _leg_state_plan(frame)
    return lay.compile(), lay.texts[0], tuple(lay.marks)


class Legs:
    """Decoded LegState.

    ``stamp_ns`` and (6,) arrays ``length_m``, ``velocity_m_s``, ``force_n``.
    """

    __slots__ = ('stamp_ns', 'length_m', 'velocity_m_s', 'force_n')

    def __init__(self, stamp_ns: int, values: Array) -> None:
        self.stamp_ns = stamp_ns
        self.length_m, self.velocity_m_s, self.force_n = values[:6], values[6:12], values[12:]


def encode_leg_state(stamp_ns: int, length_m: FloatVector, velocity_m_s: FloatVector,
                     force_n: FloatVector, frame_id: str = WORLD_FRAME) -> bytes:
    """``stewart_interfaces/LegState`` bytes (as :func:`convert.legs_to_msg`)."""
    st, text, _ = _leg_state_layout(frame_id)
    sec, nsec = _split(stamp_ns)
    return CDR_HEADER + st.pack(sec, nsec, len(text), text, *_floats(length_m),
                                *_floats(velocity_m_s), *_floats(force_n))


def decode_leg_state(data: bytes) -> Legs:
    """Decode ``stewart_interfaces/LegState`` bytes (any frame_id)."""
    stamp, off = _after_header(data, 'LegState')
    off = _aligned(off, 8)
    if off + 144 > len(data):
        raise WireError(f'LegState: {len(data)} bytes, too short for 18 float64 at {off}')
    return Legs(stamp, np.frombuffer(data, dtype='<f8', count=18, offset=off).copy())


# ---------------------------------------------------------------------------------------------
# stewart_interfaces/PlatformMotion: header, Pose (3+4), Twist (6), Accel (6)
# ---------------------------------------------------------------------------------------------
@lru_cache(maxsize=None)
def _motion_plan(frame: str) -> _Layout:
    lay = _Layout()
    lay.prim('i', 4)
    lay.prim('I', 4)
    lay.const_string(frame)
    lay.prim('d', 8, 19)
    return lay


@lru_cache(maxsize=None)
def _motion_layout(frame: str) -> tuple[struct.Struct, bytes, tuple[int, ...]]:
    lay = _motion_plan(frame)
    return lay.compile(), lay.texts[0], tuple(lay.marks)


class Motion:
    """Decoded PlatformMotion in model conventions.

    ``stamp_ns``, ``pose`` (6,), ``twist`` (6,), ``accel`` (6,).
    """

    __slots__ = ('stamp_ns', 'pose', 'twist', 'accel')

    def __init__(self, stamp_ns: int, pose: Array, twist: Array, accel: Array) -> None:
        self.stamp_ns, self.pose, self.twist, self.accel = stamp_ns, pose, twist, accel


def encode_motion(stamp_ns: int, pose: FloatVector, twist: FloatVector,
                  accel: FloatVector, neutral_height_m: float,
                  frame_id: str = WORLD_FRAME) -> bytes:
    """``stewart_interfaces/PlatformMotion`` bytes (as :func:`convert.motion_to_msg`)."""
    st, text, _ = _motion_layout(frame_id)
    sec, nsec = _split(stamp_ns)
    x, y, z, roll, pitch, yaw = (float(v) for v in _floats(pose))
    return CDR_HEADER + st.pack(
        sec, nsec, len(text), text, x, y, z + neutral_height_m,
        *quaternion_xyzw(roll, pitch, yaw), *_floats(twist), *_floats(accel))


def decode_motion(data: bytes, neutral_height_m: float) -> Motion:
    """Decode ``stewart_interfaces/PlatformMotion`` bytes into model conventions."""
    stamp, off = _after_header(data, 'PlatformMotion')
    off = _aligned(off, 8)
    if off + 152 > len(data):
        raise WireError(f'PlatformMotion: {len(data)} bytes, too short for 19 float64 at {off}')
    v = struct.unpack_from('<19d', data, off)
    rpy = rpy_of_quaternion(v[3], v[4], v[5], v[6])
    pose = np.array([v[0], v[1], v[2] - neutral_height_m, *rpy])
    return Motion(stamp, pose, np.array(v[7:13]), np.array(v[13:19]))


# ---------------------------------------------------------------------------------------------
# stewart_interfaces/ActuatorCurrents
# ---------------------------------------------------------------------------------------------
@lru_cache(maxsize=None)
def _currents_plan(frame: str, model: str) -> _Layout:
    lay = _Layout()
    lay.prim('i', 4)
    lay.prim('I', 4)
    lay.const_string(frame)
    lay.prim('Q', 8)           # step
    lay.prim('d', 8, 18)       # total, feedforward, feedback
    lay.prim('?', 1, 6)        # saturated
    lay.prim('d', 8, 18)       # demanded length, velocity, force
    lay.const_string(model)
    return lay


@lru_cache(maxsize=None)
def _currents_layout(frame: str, model: str
                     ) -> tuple[struct.Struct, bytes, bytes, tuple[int, ...]]:
    lay = _currents_plan(frame, model)
    return lay.compile(), lay.texts[0], lay.texts[1], tuple(lay.marks)


class Currents:
    """Decoded ActuatorCurrents: ``stamp_ns``, ``step``, ``total_a`` (6,) and the model name."""

    __slots__ = ('stamp_ns', 'step', 'total_a', 'feedforward_model')

    def __init__(self, stamp_ns: int, step: int, total_a: Array, model: str) -> None:
        self.stamp_ns, self.step, self.total_a, self.feedforward_model = (
            stamp_ns, step, total_a, model)


def encode_currents(stamp_ns: int, step: int, total_a: FloatVector,
                    feedforward_a: FloatVector, feedback_a: FloatVector,
                    saturated: BoolVector, demanded_length_m: FloatVector,
                    demanded_velocity_m_s: FloatVector, demanded_force_n: FloatVector,
                    feedforward_model: str, frame_id: str = WORLD_FRAME) -> bytes:
    """``stewart_interfaces/ActuatorCurrents`` bytes."""
    st, text, model, _ = _currents_layout(frame_id, feedforward_model)
    sec, nsec = _split(stamp_ns)
    return pad4(CDR_HEADER + st.pack(
        sec, nsec, len(text), text, int(step), *_floats(total_a), *_floats(feedforward_a),
        *_floats(feedback_a), *(bool(s) for s in _floats(saturated)),
        *_floats(demanded_length_m), *_floats(demanded_velocity_m_s),
        *_floats(demanded_force_n), len(model), model))


def decode_currents(data: bytes) -> Currents:
    """Decode the step, the total currents and the model of ``ActuatorCurrents`` bytes."""
    stamp, off = _after_header(data, 'ActuatorCurrents')
    off = _aligned(off, 8)
    if off + 8 + 48 > len(data):
        raise WireError(f'ActuatorCurrents: {len(data)} bytes, too short at {off}')
    (step,) = struct.unpack_from('<Q', data, off)
    total = np.frombuffer(data, dtype='<f8', count=6, offset=off + 8).copy()
    end = _aligned(off + 8 + 144 + 6, 8) + 144
    model = ''
    if end + 4 <= len(data):
        (n,) = struct.unpack_from('<I', data, end)
        model = data[end + 4:end + 3 + n].decode(errors='replace')
    return Currents(stamp, int(step), total, model)


# ---------------------------------------------------------------------------------------------
# sensor_msgs/JointState of the six legs (names fixed)
# ---------------------------------------------------------------------------------------------
@lru_cache(maxsize=None)
def _joint_state_layout(frame: str, names: tuple[str, ...]
                        ) -> tuple[struct.Struct, list, tuple[int, ...]]:
    lay = _Layout()
    lay.prim('i', 4)
    lay.prim('I', 4)
    consts: list = [lay.const_string(frame)]
    lay.prim('I', 4)
    for name in names:
        consts.append(lay.const_string(name))
    for _ in range(3):          # position, velocity, effort: count + doubles
        lay.prim('I', 4)
        lay.prim('d', 8, len(names))
    return lay.compile(), consts, tuple(lay.marks)


def encode_joint_state(stamp_ns: int, position: FloatVector, velocity: FloatVector,
                       effort: FloatVector, frame_id: str = WORLD_FRAME,
                       names: tuple[str, ...] = LEG_JOINT_NAMES) -> bytes:
    """``sensor_msgs/JointState`` bytes (as :func:`convert.legs_to_joint_state`)."""
    st, consts, _ = _joint_state_layout(frame_id, names)
    sec, nsec = _split(stamp_ns)
    n = len(names)
    head: list = [sec, nsec, len(consts[0]), consts[0], n]
    for c in consts[1:]:
        head += [len(c), c]
    return CDR_HEADER + st.pack(*head, n, *_floats(position), n, *_floats(velocity), n,
                                *_floats(effort))


# ---------------------------------------------------------------------------------------------
# stewart_interfaces/PoseEstimate
# ---------------------------------------------------------------------------------------------
@lru_cache(maxsize=None)
def _pose_estimate_layout(frame: str) -> tuple[struct.Struct, bytes, tuple[int, ...]]:
    lay = _Layout()
    lay.prim('i', 4)
    lay.prim('I', 4)
    text = lay.const_string(frame)
    lay.prim('d', 8, 7)     # pose
    lay.prim('?', 1)        # converged
    lay.prim('I', 4)        # iterations
    lay.prim('d', 8, 2)     # residual, condition
    return lay.compile(), text, tuple(lay.marks)


def encode_pose_estimate(stamp_ns: int, pose: FloatVector, neutral_height_m: float,
                         converged: bool, iterations: int, residual_m: float,
                         jacobian_condition: float, frame_id: str = WORLD_FRAME) -> bytes:
    """``stewart_interfaces/PoseEstimate`` bytes."""
    st, text, _ = _pose_estimate_layout(frame_id)
    sec, nsec = _split(stamp_ns)
    q = quaternion_xyzw(float(pose[3]), float(pose[4]), float(pose[5]))
    return CDR_HEADER + st.pack(sec, nsec, len(text), text, float(pose[0]), float(pose[1]),
                                float(pose[2]) + neutral_height_m, *q, bool(converged),
                                int(iterations), float(residual_m), float(jacobian_condition))


# ---------------------------------------------------------------------------------------------
# geometry_msgs/PoseWithCovarianceStamped: header, Pose (3+4), float64[36] covariance
# ---------------------------------------------------------------------------------------------
@lru_cache(maxsize=None)
def _pose_with_covariance_layout(frame: str) -> tuple[struct.Struct, bytes]:
    lay = _Layout()
    lay.prim('i', 4)
    lay.prim('I', 4)
    text = lay.const_string(frame)
    lay.prim('d', 8, 7)     # pose: position, orientation (x, y, z, w)
    lay.prim('d', 8, 36)    # covariance, row-major 6x6 (x, y, z, rot X, rot Y, rot Z)
    return lay.compile(), text


def encode_pose_with_covariance(stamp_ns: int, position_m: FloatVector,
                                quaternion_xyzw: FloatVector, covariance: FloatVector,
                                frame_id: str = WORLD_FRAME) -> bytes:
    """``geometry_msgs/PoseWithCovarianceStamped`` bytes (as ``canonical_cdr`` of the message).

    ``position_m`` (3,) and ``quaternion_xyzw`` (4,) are written as given (no conversion:
    the caller's pose is already in ROS form), ``covariance`` (36,) row-major. The simulated
    tracker's ``/tracker/pose``: one ``struct.pack`` instead of an rclpy message and its
    serialisation per sample.
    """
    st, text = _pose_with_covariance_layout(frame_id)
    sec, nsec = _split(stamp_ns)
    return pad4(CDR_HEADER + st.pack(sec, nsec, len(text), text, *position_m,
                                     *quaternion_xyzw, *covariance))


# ---------------------------------------------------------------------------------------------
# The statuses (strings inside: laid out per message)
# ---------------------------------------------------------------------------------------------
class _Cdr:
    """Append CDR fields, each aligned to its size relative to the end of the CDR header."""

    def __init__(self, stamp_ns: int, frame_id: str) -> None:
        self.parts: list[bytes] = [CDR_HEADER]
        self.size = 0                      # payload bytes so far
        sec, nsec = _split(stamp_ns)
        self.put('<iI', 4, sec, nsec)
        self.string(frame_id)

    def put(self, fmt: str, align: int, *values: Any) -> None:
        pad = (-self.size) % align
        data = (b'\x00' * pad) + struct.pack(fmt, *values)
        self.parts.append(data)
        self.size += len(data)

    def string(self, text: str) -> None:
        data = text.encode() + b'\x00'
        self.put(f'<I{len(data)}s', 4, len(data), data)

    def bytes(self) -> bytes:
        return pad4(b''.join(self.parts))


def encode_plant_status(stamp_ns: int, mode: int, mode_name: str, timing_mode: str, step: int,
                        sim_time_s: float, achieved_rate_hz: float, jitter_p99_s: float,
                        rejected_commands: int, watchdog_trips: int, on_end_stop: BoolVector,
                        message: str, frame_id: str = WORLD_FRAME) -> bytes:
    """``stewart_interfaces/PlantStatus`` bytes (as ``canonical_cdr`` of the message)."""
    w = _Cdr(stamp_ns, frame_id)
    w.put('<B', 1, int(mode))
    w.string(mode_name)
    w.string(timing_mode)
    w.put('<Q', 8, int(step))
    w.put('<3d', 8, float(sim_time_s), float(achieved_rate_hz), float(jitter_p99_s))
    w.put('<2I', 4, int(rejected_commands), int(watchdog_trips))
    w.put('<6?', 1, *(bool(f) for f in on_end_stop))
    w.string(message)
    return w.bytes()


def encode_controller_status(stamp_ns: int, feedforward_model: str, coupling_compensation: bool,
                             demand_valid: bool, legs_fresh: bool, saturated: BoolVector,
                             saturation_events: int, rejected_demands: int, message: str,
                             frame_id: str = WORLD_FRAME) -> bytes:
    """``stewart_interfaces/ControllerStatus`` bytes (as ``canonical_cdr`` of the message)."""
    w = _Cdr(stamp_ns, frame_id)
    w.string(feedforward_model)
    w.put('<3?', 1, bool(coupling_compensation), bool(demand_valid), bool(legs_fresh))
    w.put('<6?', 1, *(bool(f) for f in saturated))
    w.put('<2I', 4, int(saturation_events), int(rejected_demands))
    w.string(message)
    return w.bytes()


def encode_trajectory_status(stamp_ns: int, profile: str, state: int, elapsed_s: float,
                             duration_s: float, message: str,
                             frame_id: str = WORLD_FRAME) -> bytes:
    """``stewart_interfaces/TrajectoryStatus`` bytes (as ``canonical_cdr`` of the message)."""
    w = _Cdr(stamp_ns, frame_id)
    w.string(profile)
    w.put('<B', 1, int(state))
    w.put('<2d', 8, float(elapsed_s), float(duration_s))
    w.string(message)
    return w.bytes()


# ---------------------------------------------------------------------------------------------
# visualization_msgs/MarkerArray of simple shapes (the plant's display markers)
# ---------------------------------------------------------------------------------------------
class MarkerShape(NamedTuple):
    """One ``visualization_msgs/Marker`` with ``action`` ADD, no lifetime, no per-point colours.

    ``position_m`` (3,), ``orientation_xyzw`` (4,), ``scale_m`` (3,), ``color_rgba`` (4,) in
    [0, 1], and ``points_m`` (n, 3) for the list types (empty for a single shape).
    """

    ns: str
    id: int
    type: int                  # Marker.CYLINDER = 3, LINE_LIST = 5, SPHERE_LIST = 7, ...
    position_m: FloatVector
    orientation_xyzw: FloatVector
    scale_m: FloatVector
    color_rgba: FloatVector
    points_m: NDArray[np.float64]


_EMPTY = b'\x00'        # an empty string's bytes (its NUL)


@lru_cache(maxsize=None)
def _marker_array_layout(frame: str, shapes: tuple[tuple[str, int], ...]
                         ) -> tuple[struct.Struct, bytes, tuple[bytes, ...]]:
    """Return the struct of a MarkerArray whose markers have these ``(ns, point count)``.

    Fields in the order of Jazzy's Marker.msg (5.3.6); every string is fixed for a layout.
    """
    lay = _Layout()
    lay.prim('I', 4)                         # markers: count
    names = []
    for ns, n_points in shapes:
        lay.prim('i', 4)
        lay.prim('I', 4)                     # header stamp
        text = lay.const_string(frame)
        names.append(lay.const_string(ns))
        lay.prim('i', 4, 3)                  # id, type, action
        lay.prim('d', 8, 7)                  # pose
        lay.prim('d', 8, 3)                  # scale
        lay.prim('f', 4, 4)                  # color
        lay.prim('i', 4)
        lay.prim('I', 4)                     # lifetime
        lay.prim('?', 1)                     # frame_locked
        lay.prim('I', 4)                     # points: count
        if n_points:
            lay.prim('d', 8, 3 * n_points)
        lay.prim('I', 4)                     # colors: count 0
        lay.const_string('')                 # texture_resource
        lay.prim('i', 4)
        lay.prim('I', 4)                     # texture: header stamp
        lay.const_string('')                 # texture: header frame_id
        lay.const_string('')                 # texture: format
        lay.prim('I', 4)                     # texture: data, count 0
        lay.prim('I', 4)                     # uv_coordinates: count 0
        lay.const_string('')                 # text
        lay.const_string('')                 # mesh_resource
        lay.const_string('')                 # mesh_file: filename
        lay.prim('I', 4)                     # mesh_file: data, count 0
        lay.prim('?', 1)                     # mesh_use_embedded_materials
    return lay.compile(), text if shapes else b'', tuple(names)


def encode_marker_array(stamp_ns: int, shapes: Sequence[MarkerShape],
                        frame_id: str = WORLD_FRAME) -> bytes:
    """``visualization_msgs/MarkerArray`` bytes of ``shapes``, all stamped ``stamp_ns``.

    The plant publishes its markers at 30 Hz from its realtime stepping thread: building them
    as rclpy messages and serializing took 1.3 ms there (a late command every 33 steps). Here
    one ``struct.pack`` per array, its layout cached per shape list.
    """
    points = [np.asarray(s.points_m, dtype=float).reshape(-1, 3) for s in shapes]
    st, text, names = _marker_array_layout(
        frame_id, tuple((s.ns, len(p)) for s, p in zip(shapes, points)))
    sec, nsec = _split(stamp_ns)
    values: list[Any] = [len(shapes)]
    for shape, pts, name in zip(shapes, points, names):
        values += (sec, nsec, len(text), text, len(name), name, int(shape.id), int(shape.type),
                   0)
        values += shape.position_m
        values += shape.orientation_xyzw
        values += shape.scale_m
        values += shape.color_rgba
        values += (0, 0, False, len(pts))
        values += pts.ravel().tolist()
        values += (0, 1, _EMPTY, 0, 0, 1, _EMPTY, 1, _EMPTY, 0, 0, 1, _EMPTY, 1, _EMPTY, 1,
                   _EMPTY, 0, False)
    return pad4(CDR_HEADER + st.pack(*values))


# ---------------------------------------------------------------------------------------------
# Rows: many messages of one type at once (the in-process engine's block path)
# ---------------------------------------------------------------------------------------------
#: ``n`` messages of one type as the rows of an ``(n, size)`` uint8 array: row ``i`` holds the
#: CDR bytes the per-message encoder gives for sample ``i`` (``rows[i].tobytes()``), so a block
#: of steps is encoded with a few numpy operations instead of ``n`` ``struct.pack`` calls.
#: ``test/ros/test_wire.py`` holds every row encoder to its per-message encoder, byte for byte.
Rows = NDArray[np.uint8]


def _math_map(fn: Any, *arrays: NDArray[np.float64]) -> NDArray[np.float64]:
    """``fn`` (a :mod:`math` function) applied element by element, as the scalar codecs call it.

    The transcendental functions go through :mod:`math` itself, never numpy's vector
    versions (which may round differently): the rows then hold the scalar path's bits by
    construction. The arithmetic around them is numpy's, which is IEEE per operation.
    """
    n = arrays[0].size
    return np.fromiter(map(fn, *(a.tolist() for a in arrays)), dtype=np.float64, count=n)


def quaternion_xyzw_rows(roll: Array, pitch: Array, yaw: Array
                         ) -> tuple[Array, Array, Array, Array]:
    """:func:`quaternion_xyzw` of ``(n,)`` angle arrays, bit for bit: ``(qx, qy, qz, qw)``."""
    cr, sr = _math_map(math.cos, 0.5 * roll), _math_map(math.sin, 0.5 * roll)
    cp, sp = _math_map(math.cos, 0.5 * pitch), _math_map(math.sin, 0.5 * pitch)
    cy, sy = _math_map(math.cos, 0.5 * yaw), _math_map(math.sin, 0.5 * yaw)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def rpy_of_quaternion_rows(qx: Array, qy: Array, qz: Array, qw: Array
                           ) -> tuple[Array, Array, Array]:
    """:func:`rpy_of_quaternion` of ``(n,)`` arrays, bit for bit (NaNs where it gives NaNs)."""
    with np.errstate(invalid='ignore', divide='ignore', over='ignore'):
        norm = np.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        bad = ~np.isfinite(norm) | (norm < 1e-9)
        x, y, z, w = qx / norm, qy / norm, qz / norm, qw / norm
        r00 = 1.0 - 2.0 * (y * y + z * z)
        r10 = 2.0 * (x * y + z * w)
        r20 = 2.0 * (x * z - y * w)
        r21 = 2.0 * (y * z + x * w)
        r22 = 1.0 - 2.0 * (x * x + y * y)
    angles = (_math_map(math.atan2, r21, r22),
              _math_map(math.atan2, -r20, _math_map(math.hypot, r00, r10)),
              _math_map(math.atan2, r10, r00))
    for a in angles:
        a[bad] = math.nan
    return angles


class Template(NamedTuple):
    """One message's bytes with its variable fields zero, and where those fields are.

    For compiled encoders and decoders (the nodes' compiled lockstep hops): ``data`` is the
    whole message as published (header and padding included), ``marks`` the byte offset of
    each primitive field group in the order of the layout (the stamp's ``sec`` and
    ``nanosec`` first), ``strings`` each fixed string's ``(start, size)`` (its length word
    included). Held to the scalar encoders by ``test/ros/test_wire.py``.
    """

    data: NDArray[np.uint8]
    marks: tuple[int, ...]
    strings: tuple[tuple[int, int], ...]


def leg_state_template(frame_id: str = WORLD_FRAME) -> Template:
    """``LegState``: marks sec, nanosec, then the 18 float64 (length, velocity, force)."""
    zeros = np.zeros(6)
    lay = _leg_state_plan(frame_id)
    return Template(np.frombuffer(encode_leg_state(0, zeros, zeros, zeros, frame_id),
                                  dtype=np.uint8).copy(), tuple(lay.marks), tuple(lay.strings))


def currents_template(feedforward_model: str, frame_id: str = WORLD_FRAME) -> Template:
    """``ActuatorCurrents`` of ``feedforward_model``.

    Marks: sec, nanosec, step (uint64), the 18 float64 (total, feedforward, feedback), the 6
    saturated bytes, the 18 float64 (demanded length, velocity, force); strings: the frame and
    the model.
    """
    zeros = np.zeros(6)
    lay = _currents_plan(frame_id, feedforward_model)
    data = encode_currents(0, 0, zeros, zeros, zeros, [False] * 6, zeros, zeros, zeros,
                           feedforward_model, frame_id)
    return Template(np.frombuffer(data, dtype=np.uint8).copy(), tuple(lay.marks),
                    tuple(lay.strings))


def _template_rows(template: bytes, n: int) -> Rows:
    return np.tile(np.frombuffer(template, dtype=np.uint8), (n, 1))


def _put(rows: Rows, offset: int, values: Any, dtype: str) -> None:
    """Write ``values`` ((n,) or (n, k), cast to ``dtype``) into each row from ``offset``."""
    if not rows.shape[0]:
        return
    v = np.ascontiguousarray(values, dtype=dtype)
    v = v.reshape(rows.shape[0], -1)
    width = v.shape[1] * v.itemsize
    rows[:, offset:offset + width] = v.view(np.uint8).reshape(rows.shape[0], width)


def _put_stamps(rows: Rows, marks: Sequence[int], stamp_ns: NDArray[np.int64]) -> None:
    stamps = np.asarray(stamp_ns, dtype=np.int64)
    _put(rows, marks[0], stamps // _NS, '<i4')
    _put(rows, marks[1], stamps % _NS, '<u4')


def clock_rows(stamp_ns: NDArray[np.int64]) -> Rows:
    """``rosgraph_msgs/Clock`` rows (as :func:`encode_clock`)."""
    rows = _template_rows(encode_clock(0), len(stamp_ns))
    _put_stamps(rows, (4, 8), stamp_ns)
    return rows


def leg_state_rows(stamp_ns: NDArray[np.int64], length_m: Array, velocity_m_s: Array,
                   force_n: Array, frame_id: str = WORLD_FRAME) -> Rows:
    """``LegState`` rows (as :func:`encode_leg_state`); the arrays are ``(n, 6)``."""
    _, _, marks = _leg_state_layout(frame_id)
    zeros = np.zeros(6)
    rows = _template_rows(encode_leg_state(0, zeros, zeros, zeros, frame_id), len(stamp_ns))
    _put_stamps(rows, marks, stamp_ns)
    _put(rows, marks[2], np.hstack((length_m, velocity_m_s, force_n)), '<f8')
    return rows


def motion_rows(stamp_ns: NDArray[np.int64], pose: Array, twist: Array, accel: Array,
                neutral_height_m: float, frame_id: str = WORLD_FRAME) -> Rows:
    """``PlatformMotion`` rows (as :func:`encode_motion`); the arrays are ``(n, 6)``."""
    _, _, marks = _motion_layout(frame_id)
    zeros = np.zeros(6)
    rows = _template_rows(encode_motion(0, zeros, zeros, zeros, 0.0, frame_id), len(stamp_ns))
    _put_stamps(rows, marks, stamp_ns)
    pose = np.asarray(pose, dtype=float)
    q = quaternion_xyzw_rows(pose[:, 3], pose[:, 4], pose[:, 5])
    values = np.column_stack((pose[:, 0], pose[:, 1], pose[:, 2] + neutral_height_m, *q,
                              twist, accel))
    _put(rows, marks[2], values, '<f8')
    return rows


def decode_motion_rows(rows: Rows, neutral_height_m: float,
                       frame_id: str = WORLD_FRAME) -> tuple[Array, Array, Array]:
    """Decode :func:`motion_rows` rows into ``(pose, twist, accel)`` (n, 6): decode_motion's."""
    _, _, marks = _motion_layout(frame_id)
    off = marks[2]
    v = np.ascontiguousarray(rows[:, off:off + 152]).view('<f8')
    rpy = rpy_of_quaternion_rows(v[:, 3], v[:, 4], v[:, 5], v[:, 6])
    pose = np.column_stack((v[:, 0], v[:, 1], v[:, 2] - neutral_height_m, *rpy))
    return pose, v[:, 7:13].copy(), v[:, 13:19].copy()


def decode_motions(messages: Sequence[Union[bytes, memoryview]],
                   neutral_height_m: float) -> list[Motion]:
    """Decode PlatformMotion messages of one layout at once, as :func:`decode_motion` each.

    The same values bit for bit (:func:`decode_motion_rows`), for a node that takes a block of
    demands at a time. :class:`WireError` when they are not all of the first one's layout
    (length, encapsulation, frame_id): decode them one by one then.
    """
    rows = stack_rows(messages, 'PlatformMotion')
    frame = _frame_of_rows(rows, 'PlatformMotion')
    lay = _motion_plan(frame)
    _check_rows(rows, lay, 'PlatformMotion')
    pose, twist, accel = decode_motion_rows(rows, neutral_height_m, frame)
    stamps = _stamps_of_rows(rows, lay).tolist()
    return [Motion(stamp, pose[i], twist[i], accel[i]) for i, stamp in enumerate(stamps)]


def currents_rows(stamp_ns: NDArray[np.int64], step: NDArray[np.int64], total_a: Array,
                  feedforward_a: Array, feedback_a: Array, saturated: NDArray[Any],
                  demanded_length_m: Array, demanded_velocity_m_s: Array,
                  demanded_force_n: Array, feedforward_model: str,
                  frame_id: str = WORLD_FRAME) -> Rows:
    """``ActuatorCurrents`` rows (as :func:`encode_currents`); the vectors are ``(n, 6)``."""
    _, _, _, marks = _currents_layout(frame_id, feedforward_model)
    zeros = np.zeros(6)
    rows = _template_rows(encode_currents(0, 0, zeros, zeros, zeros, [False] * 6, zeros, zeros,
                                          zeros, feedforward_model, frame_id), len(stamp_ns))
    _put_stamps(rows, marks, stamp_ns)
    _put(rows, marks[2], step, '<u8')
    _put(rows, marks[3], np.hstack((total_a, feedforward_a, feedback_a)), '<f8')
    _put(rows, marks[4], np.asarray(saturated, dtype=bool), 'u1')
    _put(rows, marks[5], np.hstack((demanded_length_m, demanded_velocity_m_s,
                                    demanded_force_n)), '<f8')
    return rows


def joint_state_rows(stamp_ns: NDArray[np.int64], position: Array, velocity: Array,
                     effort: Array, frame_id: str = WORLD_FRAME,
                     names: tuple[str, ...] = LEG_JOINT_NAMES) -> Rows:
    """``sensor_msgs/JointState`` rows (as :func:`encode_joint_state`); ``(n, len(names))``."""
    _, _, marks = _joint_state_layout(frame_id, names)
    zeros = np.zeros(len(names))
    rows = _template_rows(encode_joint_state(0, zeros, zeros, zeros, frame_id, names),
                          len(stamp_ns))
    _put_stamps(rows, marks, stamp_ns)
    for mark, values in zip(marks[4::2], (position, velocity, effort)):
        _put(rows, mark, values, '<f8')
    return rows


def pose_estimate_rows(stamp_ns: NDArray[np.int64], pose: Array, neutral_height_m: float,
                       converged: NDArray[Any], iterations: NDArray[np.int64],
                       residual_m: Array, jacobian_condition: Array,
                       frame_id: str = WORLD_FRAME) -> Rows:
    """``PoseEstimate`` rows (as :func:`encode_pose_estimate`); ``pose`` is ``(n, 6)``."""
    _, _, marks = _pose_estimate_layout(frame_id)
    rows = _template_rows(encode_pose_estimate(0, np.zeros(6), 0.0, False, 0, 0.0, 0.0,
                                               frame_id), len(stamp_ns))
    _put_stamps(rows, marks, stamp_ns)
    pose = np.asarray(pose, dtype=float)
    q = quaternion_xyzw_rows(pose[:, 3], pose[:, 4], pose[:, 5])
    _put(rows, marks[2], np.column_stack((pose[:, 0], pose[:, 1],
                                          pose[:, 2] + neutral_height_m, *q)), '<f8')
    _put(rows, marks[3], np.asarray(converged, dtype=bool), 'u1')
    _put(rows, marks[4], iterations, '<u4')
    _put(rows, marks[5], np.column_stack((residual_m, jacobian_condition)), '<f8')
    return rows


# ---------------------------------------------------------------------------------------------
# Row decoders: a block of recorded messages of one layout at once (the analysis' bag reading)
# ---------------------------------------------------------------------------------------------
class LegStateBlock(NamedTuple):
    """``n`` decoded LegState messages: ``stamp_ns`` (n,), (n, 6) arrays, the frame_id."""

    stamp_ns: NDArray[np.int64]
    length_m: Array
    velocity_m_s: Array
    force_n: Array
    frame_id: str


class MotionBlock(NamedTuple):
    """``n`` PlatformMotion messages as their fields: absolute position, quaternion ``xyzw``."""

    stamp_ns: NDArray[np.int64]
    position_m: Array           # (n, 3), z absolute (not heave)
    orientation_xyzw: Array     # (n, 4), as sent (not normalised)
    twist: Array                # (n, 6) linear, angular
    accel: Array                # (n, 6)
    frame_id: str


class CurrentsBlock(NamedTuple):
    """``n`` decoded ActuatorCurrents messages: every field, (n, 6) vectors."""

    stamp_ns: NDArray[np.int64]
    step: NDArray[np.int64]
    total_a: Array
    feedforward_a: Array
    feedback_a: Array
    saturated: NDArray[np.bool_]
    demanded_length_m: Array
    demanded_velocity_m_s: Array
    demanded_force_n: Array
    feedforward_model: str
    frame_id: str


def stack_rows(messages: Sequence[Union[bytes, memoryview]], what: str) -> Rows:
    """Join messages of one byte length into ``(n, length)`` rows (one copy, no per-message work).

    Raises :class:`WireError` (naming ``what``, e.g. the topic) when there are none or their
    lengths differ: a string field (frame_id, model name) that changed, or a malformed message;
    the caller then decodes message by message.
    """
    if not messages:
        raise WireError(f'{what}: no messages')
    lengths = {len(m) for m in messages}
    if len(lengths) > 1:
        raise WireError(f'{what}: messages of {len(lengths)} different lengths '
                        f'({min(lengths)}-{max(lengths)} bytes), not one fixed layout')
    size = lengths.pop()
    return np.frombuffer(b''.join(messages), dtype=np.uint8).reshape(len(messages), size)


def _text_at(row: bytes, start: int, what: str) -> str:
    """Return the string whose length word is at ``start`` (strict UTF-8, as rosbags reads it)."""
    if start + 4 > len(row):
        raise WireError(f'{what}: {len(row)} bytes, too short for a string at {start}')
    (n,) = struct.unpack_from('<I', row, start)
    if n < 1 or start + 4 + n > len(row):
        raise WireError(f'{what}: string length {n} beyond the {len(row)}-byte message')
    try:
        return row[start + 4:start + 3 + n].decode()
    except UnicodeDecodeError as err:
        raise WireError(f'{what}: a string that is not UTF-8 ({err})') from None


def _check_rows(rows: Rows, lay: _Layout, what: str) -> None:
    """Refuse rows that are not all messages of ``lay`` (the layout of the first row's strings).

    The length must be the layout's, with or without the trailing zero words of :func:`pad4`;
    the encapsulation must be little-endian CDR and every string (length word, bytes, NUL) the
    layout's. Alignment padding is not checked: a CDR reader skips it, as rosbags does.
    """
    size = rows.shape[1]
    end = len(CDR_HEADER) + lay.offset
    if not end <= size <= end + (-end) % 4:
        raise WireError(f'{what}: {size}-byte messages; the layout of their strings has {end}')
    if not (rows[:, :2] == np.frombuffer(CDR_HEADER[:2], dtype=np.uint8)).all():
        raise WireError(f'{what}: a message that is not little-endian CDR '
                        f'({CDR_HEADER[:2].hex()})')
    for (start, width), text in zip(lay.strings, lay.texts):
        want = np.frombuffer(struct.pack('<I', len(text)) + text, dtype=np.uint8)
        if width != len(want) or not (rows[:, start:start + width] == want).all():
            raise WireError(f'{what}: the string at byte {start} changes between messages')


def _field(rows: Rows, lay: _Layout, index: int, dtype: str) -> NDArray[Any]:
    """Primitive ``index`` of ``lay`` in every row, as an ``(n, count)`` array of ``dtype``."""
    start, width = lay.marks[index], lay.widths[index]
    return np.ascontiguousarray(rows[:, start:start + width]).view(dtype)


def _stamps_of_rows(rows: Rows, lay: _Layout) -> NDArray[np.int64]:
    sec = _field(rows, lay, 0, '<i4')[:, 0].astype(np.int64)
    return sec * _NS + _field(rows, lay, 1, '<u4')[:, 0].astype(np.int64)


def _frame_of_rows(rows: Rows, what: str) -> str:
    if rows.ndim != 2 or not rows.shape[0]:
        raise WireError(f'{what}: no messages')
    first = rows[0].tobytes()
    _check(first, 16, what)
    return _text_at(first, 12, what)


def _split_columns(values: Array, count: int) -> list[Array]:
    """``values`` (n, k * count) as k C-contiguous (n, count) arrays."""
    return [values[:, i:i + count].copy() for i in range(0, values.shape[1], count)]


def decode_leg_state_rows(rows: Rows) -> LegStateBlock:
    """Decode ``(n, size)`` LegState rows (:func:`stack_rows`) at once: :func:`decode_leg_state`.

    The layout is the first row's (its frame_id); :class:`WireError` when a row does not fit it.
    """
    frame = _frame_of_rows(rows, 'LegState')
    lay = _leg_state_plan(frame)
    _check_rows(rows, lay, 'LegState')
    length, velocity, force = _split_columns(_field(rows, lay, 2, '<f8'), 6)
    return LegStateBlock(_stamps_of_rows(rows, lay), length, velocity, force, frame)


def decode_motion_fields_rows(rows: Rows) -> MotionBlock:
    """Decode ``(n, size)`` PlatformMotion rows into their fields, as a CDR reader gives them.

    No convention is applied (z absolute, the quaternion as sent): the analysis converts them
    as it converts message objects. :class:`WireError` when a row does not fit the first's
    layout.
    """
    frame = _frame_of_rows(rows, 'PlatformMotion')
    lay = _motion_plan(frame)
    _check_rows(rows, lay, 'PlatformMotion')
    v = _field(rows, lay, 2, '<f8')
    return MotionBlock(_stamps_of_rows(rows, lay), v[:, 0:3].copy(), v[:, 3:7].copy(),
                       v[:, 7:13].copy(), v[:, 13:19].copy(), frame)


def decode_currents_rows(rows: Rows) -> CurrentsBlock:
    """Decode ``(n, size)`` ActuatorCurrents rows at once (every field).

    :class:`WireError` when a row does not fit the first's layout (frame_id and model), a flag
    is neither 0 nor 1, or a step does not fit an int64.
    """
    what = 'ActuatorCurrents'
    frame = _frame_of_rows(rows, what)
    model_at = _currents_plan(frame, '').strings[1][0]   # where the model string starts
    lay = _currents_plan(frame, _text_at(rows[0].tobytes(), model_at, what))
    _check_rows(rows, lay, what)
    step = _field(rows, lay, 2, '<u8')[:, 0]
    if step.size and int(step.max()) > np.iinfo(np.int64).max:
        raise WireError(f'{what}: a step beyond int64 ({int(step.max())})')
    flags = _field(rows, lay, 4, 'u1')
    if (flags > 1).any():
        raise WireError(f'{what}: a saturated flag that is neither 0 nor 1')
    total, feedforward, feedback = _split_columns(_field(rows, lay, 3, '<f8'), 6)
    length, velocity, force = _split_columns(_field(rows, lay, 5, '<f8'), 6)
    return CurrentsBlock(_stamps_of_rows(rows, lay), step.astype(np.int64), total, feedforward,
                         feedback, flags.astype(bool), length, velocity, force,
                         lay.texts[1][:-1].decode(), frame)

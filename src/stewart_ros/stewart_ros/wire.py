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
from typing import Any, Sequence, Union

import numpy as np
from numpy.typing import NDArray

from stewart_model.errors import StewartError

from .names import LEG_JOINT_NAMES, WORLD_FRAME  # names, not topics: no rclpy here

__all__ = [
    'WireError', 'CDR_HEADER', 'stamp_of', 'encode_clock', 'decode_clock', 'encode_leg_state',
    'decode_leg_state', 'encode_motion', 'decode_motion', 'encode_currents', 'decode_currents',
    'encode_joint_state', 'encode_pose_estimate', 'quaternion_xyzw', 'rpy_of_quaternion',
    'Currents', 'Motion', 'Legs', 'pad4', 'FloatVector', 'BoolVector',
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
    """Build a ``struct`` format with CDR alignment (offsets relative to the payload start)."""

    def __init__(self) -> None:
        self.fmt = ['<']
        self.offset = 0

    def align(self, size: int) -> None:
        pad = (-self.offset) % size
        if pad:
            self.fmt.append(f'{pad}x')
            self.offset += pad

    def prim(self, code: str, size: int, count: int = 1) -> None:
        self.align(size)
        self.fmt.append(f'{count}{code}' if count > 1 else code)
        self.offset += size * count

    def const_string(self, text: str) -> bytes:
        """Append a string whose content is fixed; return its encoded bytes (length + NUL)."""
        data = text.encode() + b'\x00'
        self.align(4)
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
def _leg_state_layout(frame: str) -> tuple[struct.Struct, bytes]:
    lay = _Layout()
    lay.prim('i', 4)
    lay.prim('I', 4)
    text = lay.const_string(frame)
    lay.prim('d', 8, 18)
    return lay.compile(), text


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
    st, text = _leg_state_layout(frame_id)
    sec, nsec = _split(stamp_ns)
    return CDR_HEADER + st.pack(sec, nsec, len(text), text, *length_m, *velocity_m_s, *force_n)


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
def _motion_layout(frame: str) -> tuple[struct.Struct, bytes]:
    lay = _Layout()
    lay.prim('i', 4)
    lay.prim('I', 4)
    text = lay.const_string(frame)
    lay.prim('d', 8, 19)
    return lay.compile(), text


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
    st, text = _motion_layout(frame_id)
    sec, nsec = _split(stamp_ns)
    q = quaternion_xyzw(float(pose[3]), float(pose[4]), float(pose[5]))
    return CDR_HEADER + st.pack(
        sec, nsec, len(text), text, float(pose[0]), float(pose[1]),
        float(pose[2]) + neutral_height_m, *q, *twist, *accel)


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
def _currents_layout(frame: str, model: str) -> tuple[struct.Struct, bytes, bytes]:
    lay = _Layout()
    lay.prim('i', 4)
    lay.prim('I', 4)
    text = lay.const_string(frame)
    lay.prim('Q', 8)           # step
    lay.prim('d', 8, 18)       # total, feedforward, feedback
    lay.prim('?', 1, 6)        # saturated
    lay.prim('d', 8, 18)       # demanded length, velocity, force
    model_text = lay.const_string(model)
    return lay.compile(), text, model_text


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
    st, text, model = _currents_layout(frame_id, feedforward_model)
    sec, nsec = _split(stamp_ns)
    return pad4(CDR_HEADER + st.pack(
        sec, nsec, len(text), text, int(step), *total_a, *feedforward_a, *feedback_a,
        *(bool(s) for s in saturated), *demanded_length_m, *demanded_velocity_m_s,
        *demanded_force_n, len(model), model))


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
def _joint_state_layout(frame: str, names: tuple[str, ...]) -> tuple[struct.Struct, list]:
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
    return lay.compile(), consts


def encode_joint_state(stamp_ns: int, position: FloatVector, velocity: FloatVector,
                       effort: FloatVector, frame_id: str = WORLD_FRAME,
                       names: tuple[str, ...] = LEG_JOINT_NAMES) -> bytes:
    """``sensor_msgs/JointState`` bytes (as :func:`convert.legs_to_joint_state`)."""
    st, consts = _joint_state_layout(frame_id, names)
    sec, nsec = _split(stamp_ns)
    n = len(names)
    head: list = [sec, nsec, len(consts[0]), consts[0], n]
    for c in consts[1:]:
        head += [len(c), c]
    return CDR_HEADER + st.pack(*head, n, *position, n, *velocity, n, *effort)


# ---------------------------------------------------------------------------------------------
# stewart_interfaces/PoseEstimate
# ---------------------------------------------------------------------------------------------
@lru_cache(maxsize=None)
def _pose_estimate_layout(frame: str) -> tuple[struct.Struct, bytes]:
    lay = _Layout()
    lay.prim('i', 4)
    lay.prim('I', 4)
    text = lay.const_string(frame)
    lay.prim('d', 8, 7)     # pose
    lay.prim('?', 1)        # converged
    lay.prim('I', 4)        # iterations
    lay.prim('d', 8, 2)     # residual, condition
    return lay.compile(), text


def encode_pose_estimate(stamp_ns: int, pose: FloatVector, neutral_height_m: float,
                         converged: bool, iterations: int, residual_m: float,
                         jacobian_condition: float, frame_id: str = WORLD_FRAME) -> bytes:
    """``stewart_interfaces/PoseEstimate`` bytes."""
    st, text = _pose_estimate_layout(frame_id)
    sec, nsec = _split(stamp_ns)
    q = quaternion_xyzw(float(pose[3]), float(pose[4]), float(pose[5]))
    return CDR_HEADER + st.pack(sec, nsec, len(text), text, float(pose[0]), float(pose[1]),
                                float(pose[2]) + neutral_height_m, *q, bool(converged),
                                int(iterations), float(residual_m), float(jacobian_condition))

"""Message objects -> the model's numpy arrays, without rclpy: one set of conventions for all.

The decoding half of :mod:`stewart_ros.convert`, which builds messages and so needs the rclpy
message classes; this module imports neither rclpy nor a message package. Its functions read
fields by name, so they take any object with the ROS field layout: the dataclasses
``rosbags`` deserialises from a bag (the analysis, the calibration, the bag tools) and the
rclpy message objects alike (:mod:`stewart_ros.convert` re-exports the single-message ones).

Conventions (docs/MODEL.md): messages carry absolute positions and unit quaternions
``(x, y, z, w)`` (REP 103); the model uses ``pose = (x, y, z_heave, roll, pitch, yaw)`` with
heave measured from the neutral height ``z_p0`` and world-frame twists/accelerations
``(linear, angular)``. An orientation that cannot be normalised (zero or non-finite) gives NaN
angles, so it stays visibly invalid.

Single messages go through the scalar :func:`stewart_ros.wire.rpy_of_quaternion` (the one the
CDR decoders use); series of messages through the batch
:func:`stewart_model.rotations.rpy_from_quaternion` (the same formulas, agreeing to rounding,
``test_wire.py``), as the analysis always has, so its numbers do not move.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from stewart_model.rotations import rpy_from_quaternion

from .wire import rpy_of_quaternion

__all__ = [
    'NS_PER_S', 'ns_from_stamp', 'stamp_ns', 'pose_from_msg', 'twist_to_vec6',
    'accel_to_vec6', 'motion_from_msg', 'legs_from_msg', 'stamps_ns', 'poses_from_msgs',
    'poses_from_arrays',
    'twists_from_msgs', 'rpy_from_quaternions', 'field_rows',
]

Array = NDArray[np.float64]
NS_PER_S = 1_000_000_000
#: Below this norm a quaternion is taken as unset (NaN angles), as in :mod:`stewart_ros.wire`.
_MIN_QUATERNION_NORM = 1e-9
_IDENTITY_XYZW = np.array([0.0, 0.0, 0.0, 1.0])


# ---------------------------------------------------------------------------------------------
# One message
# ---------------------------------------------------------------------------------------------
def ns_from_stamp(stamp: Any) -> int:
    """builtin_interfaces/Time -> integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def stamp_ns(msg: Any) -> int:
    """Return the header stamp (ns) of a message with a ``std_msgs/Header``."""
    return ns_from_stamp(msg.header.stamp)


def pose_from_msg(msg: Any, neutral_height_m: float) -> Array:
    """geometry_msgs/Pose -> model pose (x, y, heave, roll, pitch, yaw); quaternion normalised."""
    o = msg.orientation
    rpy = rpy_of_quaternion(o.x, o.y, o.z, o.w)
    return np.array([msg.position.x, msg.position.y, msg.position.z - neutral_height_m, *rpy])


def twist_to_vec6(msg: Any) -> Array:
    """geometry_msgs/Twist or Accel -> (linear, angular) 6-vector."""
    return np.array([msg.linear.x, msg.linear.y, msg.linear.z,
                     msg.angular.x, msg.angular.y, msg.angular.z])


accel_to_vec6 = twist_to_vec6


def motion_from_msg(msg: Any, neutral_height_m: float) -> tuple[Array, Array, Array]:
    """stewart_interfaces/PlatformMotion -> (pose, twist, accel) model arrays."""
    return (pose_from_msg(msg.pose, neutral_height_m), twist_to_vec6(msg.twist),
            accel_to_vec6(msg.accel))


def legs_from_msg(msg: Any) -> tuple[Array, Array, Array]:
    """stewart_interfaces/LegState -> (length_m, velocity_m_s, force_n) arrays."""
    return (np.asarray(msg.length_m, dtype=float), np.asarray(msg.velocity_m_s, dtype=float),
            np.asarray(msg.force_n, dtype=float))


# ---------------------------------------------------------------------------------------------
# Series of messages (rows in message order)
# ---------------------------------------------------------------------------------------------
def stamps_ns(msgs: Sequence[Any]) -> NDArray[np.int64]:
    """Header stamps (ns) of ``msgs``, shape (N,)."""
    return np.array([stamp_ns(m) for m in msgs], dtype=np.int64)


def rpy_from_quaternions(quat_xyzw: Array) -> Array:
    """Roll, pitch, yaw of (N, 4) quaternions ``(x, y, z, w)``, normalised; NaN rows if unset."""
    if len(quat_xyzw) == 0:
        return np.zeros((0, 3))
    norm = np.linalg.norm(quat_xyzw, axis=-1, keepdims=True)
    bad = ~np.isfinite(norm[:, 0]) | (norm[:, 0] < _MIN_QUATERNION_NORM)
    q = np.where(bad[:, None], _IDENTITY_XYZW, quat_xyzw)
    rpy = rpy_from_quaternion(q)
    rpy[bad] = np.nan
    return rpy


def poses_from_arrays(position_m: Array, orientation_xyzw: Array,
                      neutral_height_m: float) -> Array:
    """Message positions (N, 3) (absolute z) and quaternions (N, 4) -> (N, 6) model poses.

    The conversion of :func:`poses_from_msgs`, for fields already in arrays (the analysis'
    block decoding, :func:`stewart_ros.wire.decode_motion_fields_rows`); the inputs are not
    modified.
    """
    pos = np.array(position_m, dtype=float).reshape(-1, 3)
    pos[:, 2] -= neutral_height_m
    quat = np.ascontiguousarray(orientation_xyzw, dtype=float).reshape(-1, 4)
    return np.hstack([pos, rpy_from_quaternions(quat)])


def poses_from_msgs(poses: Sequence[Any], neutral_height_m: float) -> Array:
    """geometry_msgs/Pose objects -> (N, 6) model poses (x, y, heave, roll, pitch, yaw)."""
    n = len(poses)
    pos = np.array([[p.position.x, p.position.y, p.position.z] for p in poses]).reshape(n, 3)
    quat = np.array([[p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w]
                     for p in poses]).reshape(n, 4)
    return poses_from_arrays(pos, quat, neutral_height_m)


def twists_from_msgs(twists: Sequence[Any]) -> Array:
    """geometry_msgs/Twist (or Accel) objects -> (N, 6) (linear, angular) rows."""
    return np.array([[t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y,
                      t.angular.z] for t in twists]).reshape(len(twists), 6)


def field_rows(msgs: Sequence[Any], name: str, width: int, dtype: Any = float) -> Any:
    """Return the fixed-size array field ``name`` of every message as rows, (N, ``width``)."""
    return np.array([np.asarray(getattr(m, name), dtype=dtype) for m in msgs],
                    dtype=dtype).reshape(len(msgs), width)

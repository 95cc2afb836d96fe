"""Conversions between stewart_interfaces / standard messages and the model's numpy arrays.

The one place where the ROS boundary meets the model's conventions (docs/MODEL.md): messages
carry absolute positions and unit quaternions (REP 103), the model uses
``pose = (x, y, z_heave, roll, pitch, yaw)`` with heave measured from the neutral height ``z_p0``,
and world-frame twists/accelerations ``(linear, angular)``.

These build and read message *objects* (for tools, services and tests); the reading half
lives in :mod:`stewart_ros.decode` (no rclpy, for bag readers too) and is re-exported here.
The per-step hot paths of the nodes and the in-process engine use the CDR byte codecs of
:mod:`stewart_ros.wire`, which share the orientation conversion with this module and are
tested byte for byte against ``serialize_message`` of the objects built here.
"""
from __future__ import annotations


import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Accel, Pose, Twist
from numpy.typing import NDArray
from sensor_msgs.msg import JointState

# the decoders' one home is the rclpy-free decode module; convert re-exports them
from .decode import (accel_to_vec6, legs_from_msg, motion_from_msg, ns_from_stamp,
                     pose_from_msg, twist_to_vec6)
from .topics import LEG_JOINT_NAMES, WORLD_FRAME
from .wire import FloatVector, quaternion_xyzw
from stewart_interfaces.msg import LegState, PlatformMotion

__all__ = [
    'pose_to_msg', 'pose_from_msg', 'vec6_to_twist', 'twist_to_vec6', 'vec6_to_accel',
    'accel_to_vec6', 'motion_to_msg', 'motion_from_msg', 'legs_to_msg', 'legs_from_msg',
    'legs_to_joint_state', 'stamp_from_ns', 'ns_from_stamp', 'all_finite',
]

Array = NDArray[np.float64]


def stamp_from_ns(stamp_ns: int) -> Time:
    """Integer nanoseconds → builtin_interfaces/Time."""
    return Time(sec=int(stamp_ns // 1_000_000_000), nanosec=int(stamp_ns % 1_000_000_000))


def pose_to_msg(pose: FloatVector, neutral_height_m: float) -> Pose:
    """Model pose (x, y, heave, roll, pitch, yaw) → geometry_msgs/Pose (absolute z, quaternion)."""
    msg = Pose()
    msg.position.x, msg.position.y = float(pose[0]), float(pose[1])
    msg.position.z = float(pose[2]) + neutral_height_m
    qx, qy, qz, qw = quaternion_xyzw(float(pose[3]), float(pose[4]), float(pose[5]))
    msg.orientation.x, msg.orientation.y = float(qx), float(qy)
    msg.orientation.z, msg.orientation.w = float(qz), float(qw)
    return msg


def vec6_to_twist(v: FloatVector) -> Twist:
    """(v_x, v_y, v_z, ω_x, ω_y, ω_z) world frame → geometry_msgs/Twist."""
    msg = Twist()
    msg.linear.x, msg.linear.y, msg.linear.z = (float(x) for x in v[:3])
    msg.angular.x, msg.angular.y, msg.angular.z = (float(x) for x in v[3:6])
    return msg


def vec6_to_accel(a: FloatVector) -> Accel:
    """(a_x, a_y, a_z, α_x, α_y, α_z) world frame → geometry_msgs/Accel."""
    msg = Accel()
    msg.linear.x, msg.linear.y, msg.linear.z = (float(x) for x in a[:3])
    msg.angular.x, msg.angular.y, msg.angular.z = (float(x) for x in a[3:6])
    return msg



def motion_to_msg(stamp_ns: int, pose: FloatVector, twist: FloatVector,
                  accel: FloatVector, neutral_height_m: float) -> PlatformMotion:
    """Model (pose, twist, accel) → stewart_interfaces/PlatformMotion."""
    msg = PlatformMotion()
    msg.header.stamp = stamp_from_ns(stamp_ns)
    msg.header.frame_id = WORLD_FRAME
    msg.pose = pose_to_msg(pose, neutral_height_m)
    msg.twist = vec6_to_twist(twist)
    msg.accel = vec6_to_accel(accel)
    return msg


def legs_to_msg(stamp_ns: int, length_m: FloatVector, velocity_m_s: FloatVector,
                force_n: FloatVector) -> LegState:
    """Six leg lengths, rates and forces → stewart_interfaces/LegState."""
    msg = LegState()
    msg.header.stamp = stamp_from_ns(stamp_ns)
    msg.header.frame_id = WORLD_FRAME
    msg.length_m = [float(x) for x in length_m]
    msg.velocity_m_s = [float(x) for x in velocity_m_s]
    msg.force_n = [float(x) for x in force_n]
    return msg


def legs_to_joint_state(stamp_ns: int, length_m: FloatVector, velocity_m_s: FloatVector,
                        force_n: FloatVector) -> JointState:
    """Six legs → sensor_msgs/JointState (prismatic joints leg_1..leg_6: m, m/s, N)."""
    msg = JointState()
    msg.header.stamp = stamp_from_ns(stamp_ns)
    msg.header.frame_id = WORLD_FRAME
    msg.name = list(LEG_JOINT_NAMES)
    msg.position = [float(x) for x in length_m]
    msg.velocity = [float(x) for x in velocity_m_s]
    msg.effort = [float(x) for x in force_n]
    return msg


def all_finite(*arrays: FloatVector) -> bool:
    """Return whether every value of every array is finite."""
    return all(bool(np.all(np.isfinite(np.asarray(a, dtype=float)))) for a in arrays)

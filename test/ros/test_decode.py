"""stewart_ros.decode: message objects -> model arrays without rclpy, one set of conventions.

The decoder takes rosbags' deserialised dataclasses (what the analysis reads from bags) and
rclpy message objects alike, and agrees with the CDR decoders of :mod:`stewart_ros.wire`.
"""
from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from stewart_ros import convert, decode, wire
from stewart_ros.types import make_typestore

finite = st.floats(-10.0, 10.0, allow_nan=False)
angle = st.floats(-3.0, 3.0, allow_nan=False)
vec6 = st.lists(finite, min_size=6, max_size=6)
stamp = st.integers(0, 2**40)
MOTION = 'stewart_interfaces/msg/PlatformMotion'
LEGS = 'stewart_interfaces/msg/LegState'


def test_importing_decode_imports_no_rclpy_and_no_message_package() -> None:
    code = ('import sys, stewart_ros.decode; '
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'geometry_msgs', 'std_msgs', 'builtin_interfaces', 'stewart_interfaces'));"
            'print(bad); sys.exit(1 if bad else 0)')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr


def test_the_check_sees_rclpy_when_it_is_imported() -> None:
    # the same probe on convert (which builds rclpy messages) must find them
    out = subprocess.run([sys.executable, '-c', 'import sys, stewart_ros.convert; '
                          "sys.exit(0 if 'rclpy' in sys.modules or 'geometry_msgs' in "
                          'sys.modules else 1)'], capture_output=True, timeout=120)
    assert out.returncode == 0


def _rosbags_motion(store, stamp_ns, pose, twist, accel, z0):
    """Return a PlatformMotion as the analysis gets it: CDR bytes deserialised by rosbags."""
    data = wire.encode_motion(stamp_ns, pose, twist, accel, z0)
    return store.deserialize_cdr(data, MOTION)


@settings(max_examples=60, deadline=None)
@given(stamp, st.tuples(finite, finite, finite, angle, st.floats(-1.5, 1.5), angle), vec6, vec6,
       st.floats(0.5, 2.0))
def test_rosbags_motion_decodes_as_the_wire_decoder(stamp_ns, pose, twist, accel, z0) -> None:
    store = make_typestore()
    msg = _rosbags_motion(store, stamp_ns, pose, twist, accel, z0)
    ref = wire.decode_motion(wire.encode_motion(stamp_ns, pose, twist, accel, z0), z0)
    got_pose, got_twist, got_accel = decode.motion_from_msg(msg, z0)
    assert decode.stamp_ns(msg) == ref.stamp_ns == stamp_ns
    np.testing.assert_array_equal(got_pose, ref.pose)
    np.testing.assert_array_equal(got_twist, ref.twist)
    np.testing.assert_array_equal(got_accel, ref.accel)
    # the batch path (the analysis') agrees with the single-message one to rounding
    batch = decode.poses_from_msgs([msg.pose, msg.pose], z0)
    assert batch.shape == (2, 6)
    np.testing.assert_allclose(batch[1], got_pose, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(decode.twists_from_msgs([msg.twist]), [got_twist])


def test_rclpy_objects_decode_the_same_as_rosbags_ones() -> None:
    store = make_typestore()
    pose, twist, accel = [0.01, -0.02, 0.03, 0.1, -0.2, 0.3], [1.0] * 6, [2.0] * 6
    obj = convert.motion_to_msg(1_500_000_123, pose, twist, accel, 1.2)
    bag = _rosbags_motion(store, 1_500_000_123, pose, twist, accel, 1.2)
    for a, b in zip(decode.motion_from_msg(obj, 1.2), decode.motion_from_msg(bag, 1.2)):
        np.testing.assert_array_equal(a, b)
    assert decode.stamp_ns(obj) == decode.stamp_ns(bag) == 1_500_000_123
    assert convert.motion_from_msg is decode.motion_from_msg      # one home, re-exported


def test_leg_fields_as_rows() -> None:
    store = make_typestore()
    msgs = [store.deserialize_cdr(wire.encode_leg_state(k, np.full(6, k + 0.5), np.arange(6.0),
                                                        -np.arange(6.0)), LEGS)
            for k in range(3)]
    np.testing.assert_array_equal(decode.stamps_ns(msgs), [0, 1, 2])
    rows = decode.field_rows(msgs, 'length_m', 6)
    assert rows.shape == (3, 6) and rows[2, 0] == 2.5
    length, velocity, force = decode.legs_from_msg(msgs[1])
    np.testing.assert_array_equal(velocity, np.arange(6.0))
    np.testing.assert_array_equal(force, -np.arange(6.0))
    assert decode.field_rows([], 'length_m', 6).shape == (0, 6)


def test_unset_orientation_gives_nan_angles_in_both_paths() -> None:
    store = make_typestore()
    msg = _rosbags_motion(store, 0, [0.0] * 6, [0.0] * 6, [0.0] * 6, 1.0)
    msg.pose.orientation.x = msg.pose.orientation.y = 0.0
    msg.pose.orientation.z = msg.pose.orientation.w = 0.0
    single = decode.pose_from_msg(msg.pose, 1.0)
    batch = decode.poses_from_msgs([msg.pose], 1.0)[0]
    assert all(math.isnan(v) for v in single[3:]) and np.isnan(batch[3:]).all()
    assert single[2] == batch[2] == 0.0          # absolute z 1.0 at z_p0 1.0
    assert decode.poses_from_msgs([], 1.0).shape == (0, 6)

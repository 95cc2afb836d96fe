"""The CDR codecs of stewart_ros.wire, held byte for byte to rclpy's serialisation.

The DDS nodes publish these bytes and the in-process engine writes them into its bags, so an
encoder that differed from the serialisation of the message object would give bags that ROS
tools read differently. ``serialize_message`` leaves padding bytes uninitialised, so the
reference is :func:`stewart_ros.types.canonical_cdr` (the same bytes with zero padding), and
rclpy's ``deserialize_message`` must read our bytes back to the same fields. Hypothesis draws
the values.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock

from stewart_interfaces.msg import ActuatorCurrents, PlatformMotion, PoseEstimate
from stewart_model.rotations import quaternion_from_rpy, rpy_from_quaternion
from stewart_ros import convert, wire
from stewart_ros.types import canonical_cdr


def assert_same_fields(a, b) -> None:
    """Rclpy messages equal field by field (arrays compared exactly)."""
    for name in a.get_fields_and_field_types():
        x, y = getattr(a, name), getattr(b, name)
        if hasattr(x, 'get_fields_and_field_types'):
            assert_same_fields(x, y)
        elif isinstance(x, (list, tuple, np.ndarray)) or hasattr(x, 'tolist'):
            np.testing.assert_array_equal(np.asarray(x), np.asarray(y), err_msg=name)
        else:
            assert x == y, name

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)
vec6 = st.lists(finite, min_size=6, max_size=6)
angles = st.lists(st.floats(min_value=-3.0, max_value=3.0), min_size=6, max_size=6)
stamps = st.integers(min_value=0, max_value=10**15)
frames = st.sampled_from(['world', '', 'w', 'base_link', 'a_longer_frame_name'])


@settings(max_examples=60, deadline=None)
@given(stamps, vec6, vec6, vec6, frames)
def test_leg_state_bytes_equal_rclpy(stamp, length, velocity, force, frame):
    msg = convert.legs_to_msg(stamp, length, velocity, force)
    msg.header.frame_id = frame
    data = wire.encode_leg_state(stamp, length, velocity, force, frame_id=frame)
    assert data == canonical_cdr(msg)
    assert_same_fields(deserialize_message(data, type(msg)), msg)
    back = wire.decode_leg_state(data)
    assert back.stamp_ns == stamp
    np.testing.assert_array_equal(back.length_m, length)
    np.testing.assert_array_equal(back.velocity_m_s, velocity)
    np.testing.assert_array_equal(back.force_n, force)


@settings(max_examples=60, deadline=None)
@given(stamps, angles, vec6, vec6, st.floats(min_value=0.0, max_value=2.0))
def test_motion_bytes_equal_rclpy_and_round_trip(stamp, pose, twist, accel, z0):
    msg = convert.motion_to_msg(stamp, pose, twist, accel, z0)
    data = wire.encode_motion(stamp, pose, twist, accel, z0)
    assert data == canonical_cdr(msg)
    assert_same_fields(deserialize_message(data, type(msg)), msg)
    back = wire.decode_motion(data, z0)
    ref_pose, ref_twist, ref_accel = convert.motion_from_msg(
        deserialize_message(data, PlatformMotion), z0)
    np.testing.assert_array_equal(back.pose, ref_pose)
    np.testing.assert_array_equal(back.twist, twist)
    np.testing.assert_array_equal(back.accel, accel)
    # The orientation itself round-trips (pitch within +-90 deg is unique).
    if abs(pose[4]) < 1.5:
        wrapped = (back.pose[3:] - np.asarray(pose[3:]) + np.pi) % (2 * np.pi) - np.pi
        assert np.max(np.abs(wrapped)) < 1e-8


@settings(max_examples=40, deadline=None)
@given(stamps, st.integers(min_value=0, max_value=2**63), vec6, vec6, vec6,
       st.lists(st.booleans(), min_size=6, max_size=6), vec6, vec6, vec6,
       st.sampled_from(['none', 'rigid', 'enhanced', 'exact', '']))
def test_currents_bytes_equal_rclpy(stamp, step, total, ff, fb, sat, dl, dv, df, model):
    msg = ActuatorCurrents()
    msg.header.stamp = convert.stamp_from_ns(stamp)
    msg.header.frame_id = 'world'
    msg.step = step
    msg.total_a, msg.feedforward_a, msg.feedback_a = total, ff, fb
    msg.saturated = sat
    msg.demanded_length_m, msg.demanded_velocity_m_s, msg.demanded_force_n = dl, dv, df
    msg.feedforward_model = model
    data = wire.encode_currents(stamp, step, total, ff, fb, sat, dl, dv, df, model)
    assert data == canonical_cdr(msg)
    assert_same_fields(deserialize_message(data, type(msg)), msg)
    back = wire.decode_currents(data)
    assert (back.stamp_ns, back.step, back.feedforward_model) == (stamp, step, model)
    np.testing.assert_array_equal(back.total_a, total)


@settings(max_examples=30, deadline=None)
@given(stamps, vec6, vec6, vec6)
def test_joint_state_bytes_equal_rclpy(stamp, pos, vel, eff):
    assert wire.encode_joint_state(stamp, pos, vel, eff) == canonical_cdr(
        convert.legs_to_joint_state(stamp, pos, vel, eff))


@settings(max_examples=30, deadline=None)
@given(stamps, angles, st.booleans(), st.integers(min_value=0, max_value=2**32 - 1), finite,
       finite)
def test_pose_estimate_bytes_equal_rclpy(stamp, pose, converged, iterations, residual, cond):
    msg = PoseEstimate()
    msg.header.stamp = convert.stamp_from_ns(stamp)
    msg.header.frame_id = 'world'
    msg.pose = convert.pose_to_msg(pose, 1.0)
    msg.converged, msg.iterations = converged, iterations
    msg.residual_m, msg.jacobian_condition = residual, cond
    assert wire.encode_pose_estimate(stamp, pose, 1.0, converged, iterations, residual,
                                     cond) == canonical_cdr(msg)


@given(stamps)
def test_clock_bytes_equal_rclpy(stamp):
    msg = Clock(clock=convert.stamp_from_ns(stamp))
    assert wire.encode_clock(stamp) == canonical_cdr(msg)
    assert wire.decode_clock(serialize_message(msg)) == stamp


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(min_value=-10.0, max_value=10.0), min_size=3, max_size=3))
def test_boundary_quaternion_agrees_with_the_batch_model(rpy):
    q = wire.quaternion_xyzw(*rpy)
    np.testing.assert_allclose(q, quaternion_from_rpy(rpy), rtol=0, atol=4e-16)
    assert math.isclose(sum(x * x for x in q), 1.0, rel_tol=1e-14)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(min_value=-1.0, max_value=1.0), min_size=4, max_size=4).filter(
    lambda q: sum(x * x for x in q) > 1e-6))
def test_boundary_angles_agree_with_the_batch_model(q):
    np.testing.assert_allclose(wire.rpy_of_quaternion(*q), rpy_from_quaternion(np.array(q)),
                               rtol=0, atol=1e-14)


def test_decoders_reject_bad_bytes_with_a_reason():
    good = wire.encode_leg_state(5, [1.0] * 6, [0.0] * 6, [0.0] * 6)
    with pytest.raises(wire.WireError, match='bytes'):
        wire.decode_leg_state(good[:40])
    with pytest.raises(wire.WireError, match='little-endian'):
        wire.decode_leg_state(b'\x00\x00' + good[2:])
    with pytest.raises(wire.WireError):
        wire.decode_currents(b'')
    with pytest.raises(wire.WireError, match='frame_id length'):
        wire.decode_motion(good[:12] + b'\xff\xff\xff\x7f' + good[16:], 1.0)


def test_invalid_quaternion_decodes_to_nan_angles():
    msg = PlatformMotion()
    msg.pose.orientation.w = 0.0
    out = wire.decode_motion(serialize_message(msg), 1.0)
    assert np.all(np.isnan(out.pose[3:]))


# ---------------------------------------------------------------------------------------------
# Row encoders (the in-process engine's block path): each row is the per-message encoder's bytes
# ---------------------------------------------------------------------------------------------
def _samples(seed: int, n: int = 200) -> dict:
    """Values of every kind the rows meet: wide magnitudes, zeros of both signs, NaN, inf."""
    rng = np.random.default_rng(seed)

    def vec(k: int = 6) -> np.ndarray:
        v = rng.normal(size=(n, k)) * 10.0 ** rng.integers(-12, 7, size=(n, k))
        v[rng.random((n, k)) < 0.05] = 0.0
        v[rng.random((n, k)) < 0.05] = -0.0
        return v

    angles = rng.uniform(-3.2, 3.2, size=(n, 6))
    angles[rng.random((n, 6)) < 0.2] = 0.0
    angles[rng.random((n, 6)) < 0.05] = -0.0
    special = vec()
    special[0, 0], special[1, 1], special[2, 2] = math.nan, math.inf, -math.inf
    return {'stamps': np.sort(rng.integers(-10**12, 10**15, size=n)), 'a': vec(), 'b': vec(),
            'c': special, 'pose': np.column_stack((vec()[:, :3], angles[:, 3:])),
            'flags': rng.random((n, 6)) < 0.3, 'ints': rng.integers(0, 10**6, size=n)}


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_leg_state_and_clock_rows_are_the_per_message_bytes(seed):
    s = _samples(seed)
    for frame in ('world', '', 'a_longer_frame_name'):
        rows = wire.leg_state_rows(s['stamps'], s['a'], s['b'], s['c'], frame)
        for i, t in enumerate(s['stamps'].tolist()):
            assert rows[i].tobytes() == wire.encode_leg_state(t, s['a'][i], s['b'][i],
                                                              s['c'][i], frame)
    clock = wire.clock_rows(s['stamps'])
    assert [r.tobytes() for r in clock] == [wire.encode_clock(t) for t in s['stamps'].tolist()]


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_motion_rows_are_the_per_message_bytes_and_decode_alike(seed):
    s = _samples(seed)
    for frame, z0 in (('world', 1.0), ('w', 0.123456789)):
        rows = wire.motion_rows(s['stamps'], s['pose'], s['a'], s['b'], z0, frame)
        pose, twist, accel = wire.decode_motion_rows(rows, z0, frame)
        for i, t in enumerate(s['stamps'].tolist()):
            data = wire.encode_motion(t, s['pose'][i], s['a'][i], s['b'][i], z0, frame)
            assert rows[i].tobytes() == data
            back = wire.decode_motion(data, z0)
            # bit for bit, the sign of a zero and NaNs included
            assert pose[i].tobytes() == back.pose.tobytes()
            assert twist[i].tobytes() == back.twist.tobytes()
            assert accel[i].tobytes() == back.accel.tobytes()


def test_a_block_of_motions_decodes_as_each_message_does():
    s = _samples(3)
    for frame, z0 in (('world', 1.0), ('w', 0.123456789)):
        data = [wire.encode_motion(t, s['pose'][i], s['a'][i], s['b'][i], z0, frame)
                for i, t in enumerate(s['stamps'].tolist())]
        for got, message in zip(wire.decode_motions(data, z0), data):
            want = wire.decode_motion(message, z0)
            assert got.stamp_ns == want.stamp_ns
            for a, b in ((got.pose, want.pose), (got.twist, want.twist),
                         (got.accel, want.accel)):
                assert a.tobytes() == b.tobytes()    # NaNs and signed zeros included
    mixed = [wire.encode_motion(0, s['pose'][0], s['a'][0], s['b'][0], 1.0, 'world'),
             wire.encode_motion(0, s['pose'][0], s['a'][0], s['b'][0], 1.0, 'wörld')]
    for bad in (mixed, [mixed[0], mixed[0][:-8]], []):
        with pytest.raises(wire.WireError):
            wire.decode_motions(bad, 1.0)


def test_angle_rows_equal_the_scalar_conversions_bit_for_bit():
    rng = np.random.default_rng(5)
    rpy = rng.uniform(-4.0, 4.0, size=(5000, 3))
    rpy[::7] = 0.0
    rpy[::11, 1] = -0.0
    q = wire.quaternion_xyzw_rows(rpy[:, 0], rpy[:, 1], rpy[:, 2])
    quats = rng.normal(size=(5000, 4)) * 10.0 ** rng.integers(-12, 3, size=(5000, 1))
    quats[0] = 0.0
    quats[1, 0] = math.nan
    back = wire.rpy_of_quaternion_rows(*quats.T)
    for i in range(len(rpy)):
        assert np.array([c[i] for c in q]).tobytes() == \
            np.array(wire.quaternion_xyzw(*rpy[i])).tobytes()
        assert np.array([c[i] for c in back]).tobytes() == \
            np.array(wire.rpy_of_quaternion(*quats[i])).tobytes()


@pytest.mark.parametrize('seed', [0, 1])
def test_currents_joint_state_and_pose_estimate_rows_are_the_per_message_bytes(seed):
    s = _samples(seed)
    for model in ('enhanced', 'rigid', 'exact'):
        rows = wire.currents_rows(s['stamps'], s['ints'], s['a'], s['b'], s['c'], s['flags'],
                                  s['b'], s['c'], s['a'], model)
        for i, t in enumerate(s['stamps'].tolist()):
            assert rows[i].tobytes() == wire.encode_currents(
                t, int(s['ints'][i]), s['a'][i], s['b'][i], s['c'][i], s['flags'][i],
                s['b'][i], s['c'][i], s['a'][i], model)
    joints = wire.joint_state_rows(s['stamps'], s['a'], s['b'], s['c'])
    estimates = wire.pose_estimate_rows(s['stamps'], s['pose'], 1.0, s['flags'][:, 0],
                                        s['ints'] % 50, s['a'][:, 0], s['b'][:, 1])
    for i, t in enumerate(s['stamps'].tolist()):
        assert joints[i].tobytes() == wire.encode_joint_state(t, s['a'][i], s['b'][i],
                                                              s['c'][i])
        assert estimates[i].tobytes() == wire.encode_pose_estimate(
            t, s['pose'][i], 1.0, bool(s['flags'][i, 0]), int(s['ints'][i] % 50),
            float(s['a'][i, 0]), float(s['b'][i, 1]))


def _fill(template, values):
    """Return a template's bytes with ``values`` ((mark, dtype, array) ...) at its marks."""
    data = template.data.copy()
    for index, dtype, array in values:
        raw = np.ascontiguousarray(array, dtype=dtype).view(np.uint8)
        data[template.marks[index]:template.marks[index] + raw.size] = raw
    return data.tobytes()


@pytest.mark.parametrize('seed', [0, 1])
def test_templates_filled_at_their_marks_are_the_encoders_bytes(seed):
    s = _samples(seed)
    for frame in ('world', '', 'a_longer_frame_name'):
        legs = wire.leg_state_template(frame)
        assert [legs.data[a:a + 4].view('<u4')[0] for a, _ in legs.strings] == [len(frame) + 1]
        for model in ('enhanced', 'rigid'):
            cur = wire.currents_template(model, frame)
            assert len(cur.strings) == 2
            for i, t in enumerate(s['stamps'][:20].tolist()):
                sec, nsec = divmod(t, 1_000_000_000)
                stamp = [(0, '<i4', [sec]), (1, '<u4', [nsec])]
                assert _fill(legs, stamp + [(2, '<f8', np.hstack(
                    (s['a'][i], s['b'][i], s['c'][i])))]) == wire.encode_leg_state(
                        t, s['a'][i], s['b'][i], s['c'][i], frame)
                assert _fill(cur, stamp + [
                    (2, '<u8', [s['ints'][i]]),
                    (3, '<f8', np.hstack((s['a'][i], s['b'][i], s['c'][i]))),
                    (4, 'u1', s['flags'][i]),
                    (5, '<f8', np.hstack((s['b'][i], s['c'][i], s['a'][i])))]) == \
                    wire.encode_currents(t, int(s['ints'][i]), s['a'][i], s['b'][i], s['c'][i],
                                         s['flags'][i], s['b'][i], s['c'][i], s['a'][i], model,
                                         frame)


# ROS strings: UTF-8 without NUL (no lone surrogates either: they have no UTF-8 encoding, and
# hypothesis drew one now and then, failing the status tests in the encoder's str.encode).
texts = st.text(st.characters(blacklist_characters='\x00', blacklist_categories=('Cs',)),
                max_size=40)


@settings(max_examples=80, deadline=None)
@given(stamps, st.integers(0, 4), texts, texts, st.integers(0, 2**40), finite, finite, finite,
       st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1),
       st.lists(st.booleans(), min_size=6, max_size=6), texts, frames)
def test_plant_status_bytes_equal_canonical_cdr(stamp, mode, name, timing, step, t, rate,
                                                jitter, rejected, trips, stops, text, frame):
    from stewart_interfaces.msg import PlantStatus

    msg = PlantStatus()
    msg.header.stamp = convert.stamp_from_ns(stamp)
    msg.header.frame_id = frame
    msg.mode, msg.mode_name, msg.timing_mode, msg.step = mode, name, timing, step
    msg.sim_time_s, msg.achieved_rate_hz, msg.jitter_p99_s = t, rate, jitter
    msg.rejected_commands, msg.watchdog_trips, msg.on_end_stop = rejected, trips, stops
    msg.message = text
    assert wire.encode_plant_status(stamp, mode, name, timing, step, t, rate, jitter, rejected,
                                    trips, stops, text, frame) == canonical_cdr(msg)


@settings(max_examples=80, deadline=None)
@given(stamps, texts, st.booleans(), st.booleans(), st.booleans(),
       st.lists(st.booleans(), min_size=6, max_size=6), st.integers(0, 2**32 - 1),
       st.integers(0, 2**32 - 1), texts, frames)
def test_controller_status_bytes_equal_canonical_cdr(stamp, model, comp, valid, fresh, sat,
                                                     events, rejected, text, frame):
    from stewart_interfaces.msg import ControllerStatus

    msg = ControllerStatus()
    msg.header.stamp = convert.stamp_from_ns(stamp)
    msg.header.frame_id = frame
    msg.feedforward_model, msg.coupling_compensation = model, comp
    msg.demand_valid, msg.legs_fresh, msg.saturated = valid, fresh, sat
    msg.saturation_events, msg.rejected_demands, msg.message = events, rejected, text
    assert wire.encode_controller_status(stamp, model, comp, valid, fresh, sat, events,
                                         rejected, text, frame) == canonical_cdr(msg)


@settings(max_examples=80, deadline=None)
@given(stamps, texts, st.integers(0, 3), finite, finite, texts, frames)
def test_trajectory_status_bytes_equal_canonical_cdr(stamp, profile, state, elapsed, duration,
                                                     text, frame):
    from stewart_interfaces.msg import TrajectoryStatus

    msg = TrajectoryStatus()
    msg.header.stamp = convert.stamp_from_ns(stamp)
    msg.header.frame_id = frame
    msg.profile, msg.state, msg.elapsed_s, msg.duration_s = profile, state, elapsed, duration
    msg.message = text
    assert wire.encode_trajectory_status(stamp, profile, state, elapsed, duration, text,
                                         frame) == canonical_cdr(msg)


unit = st.floats(min_value=0.0, max_value=1.0, allow_nan=False)
shapes = st.builds(
    wire.MarkerShape, texts, st.integers(0, 2**31 - 1), st.sampled_from([1, 2, 3, 5, 7, 8]),
    st.lists(finite, min_size=3, max_size=3), st.lists(finite, min_size=4, max_size=4),
    st.lists(finite, min_size=3, max_size=3), st.lists(unit, min_size=4, max_size=4),
    st.integers(0, 12).flatmap(lambda n: st.lists(finite, min_size=3 * n, max_size=3 * n)
                               .map(lambda v: np.array(v).reshape(-1, 3))))


@settings(max_examples=80, deadline=None)
@given(stamps, st.lists(shapes, max_size=4), frames)
def test_marker_array_bytes_equal_canonical_cdr(stamp, drawn, frame):
    """The plant's markers, encoded without rclpy, are the serialized MarkerArray."""
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker, MarkerArray

    array = MarkerArray()
    for shape in drawn:
        mk = Marker()
        mk.header.stamp, mk.header.frame_id = convert.stamp_from_ns(stamp), frame
        mk.ns, mk.id, mk.type, mk.action = shape.ns, shape.id, shape.type, Marker.ADD
        p, q = mk.pose.position, mk.pose.orientation
        p.x, p.y, p.z = shape.position_m
        q.x, q.y, q.z, q.w = shape.orientation_xyzw
        mk.scale.x, mk.scale.y, mk.scale.z = shape.scale_m
        mk.color.r, mk.color.g, mk.color.b, mk.color.a = shape.color_rgba
        mk.points = [Point(x=float(a), y=float(b), z=float(c)) for a, b, c in shape.points_m]
        array.markers.append(mk)
    data = wire.encode_marker_array(stamp, drawn, frame)
    assert data == canonical_cdr(array)
    # (The colours are float32: the message object holds the doubles it was given, its
    # serialisation and ours the rounded values; so the round trip is judged on bytes.)
    assert canonical_cdr(deserialize_message(data, MarkerArray)) == data


@settings(max_examples=80, deadline=None)
@given(stamps, st.lists(finite, min_size=3, max_size=3), st.lists(unit, min_size=4, max_size=4),
       st.lists(finite, min_size=36, max_size=36), frames)
def test_pose_with_covariance_bytes_equal_canonical_cdr(stamp, position, quat, cov, frame):
    """The tracker's pose, encoded without rclpy, is the serialized PoseWithCovarianceStamped."""
    from geometry_msgs.msg import PoseWithCovarianceStamped

    msg = PoseWithCovarianceStamped()
    msg.header.stamp, msg.header.frame_id = convert.stamp_from_ns(stamp), frame
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = position
    o.x, o.y, o.z, o.w = quat
    msg.pose.covariance = cov
    data = wire.encode_pose_with_covariance(stamp, position, quat, cov, frame)
    assert data == canonical_cdr(msg)
    assert_same_fields(deserialize_message(data, PoseWithCovarianceStamped), msg)
    assert wire.stamp_of(data) == stamp

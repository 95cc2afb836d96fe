"""Rotations, Euler-rate maps and quaternions."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from stewart_model.rotations import (angular_accel_to_euler_accels,
                                     angular_velocity_to_euler_rates,
                                     euler_accels_to_angular_accel, euler_rate_matrix,
                                     euler_rate_matrix_derivative,
                                     euler_rates_to_angular_velocity, matrix_from_quaternion,
                                     quaternion_from_matrix, quaternion_from_rpy,
                                     rotation_matrix, rpy_from_matrix, rpy_from_quaternion, skew)

rpy_st = st.tuples(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1)).map(np.array)
vec_st = st.tuples(*[st.floats(-2, 2)] * 3).map(np.array)


def test_elementary_rotations():
    np.testing.assert_allclose(rotation_matrix([0, 0, np.pi / 2]) @ [1, 0, 0], [0, 1, 0],
                               atol=1e-15)
    np.testing.assert_allclose(rotation_matrix([np.pi / 2, 0, 0]) @ [0, 1, 0], [0, 0, 1],
                               atol=1e-15)
    np.testing.assert_allclose(rotation_matrix([0, np.pi / 2, 0]) @ [0, 0, 1], [1, 0, 0],
                               atol=1e-15)


@settings(max_examples=200, deadline=None)
@given(rpy=rpy_st)
def test_orthonormal_and_round_trip(rpy):
    R = rotation_matrix(rpy)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-13)
    assert np.linalg.det(R) > 0
    np.testing.assert_allclose(rpy_from_matrix(R), rpy, atol=1e-9)
    q = quaternion_from_rpy(rpy)
    np.testing.assert_allclose(np.linalg.norm(q), 1.0)
    np.testing.assert_allclose(matrix_from_quaternion(q), R, atol=1e-13)
    np.testing.assert_allclose(rpy_from_quaternion(q), rpy, atol=1e-9)
    q2 = quaternion_from_matrix(R)
    np.testing.assert_allclose(q2, q * np.sign(q[3]) if q[3] != 0 else q2, atol=1e-12)


def test_quaternion_from_matrix_all_branches():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(500, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q *= np.sign(q[:, 3:4])
    np.testing.assert_allclose(quaternion_from_matrix(matrix_from_quaternion(q)), q, atol=1e-12)
    # 180 deg about x: w = 0 branch.
    np.testing.assert_allclose(np.abs(quaternion_from_matrix(np.diag([1.0, -1, -1]))),
                               [1, 0, 0, 0], atol=1e-15)


@settings(max_examples=100, deadline=None)
@given(rpy=rpy_st, rates=vec_st)
def test_euler_rates_match_rotation_derivative(rpy, rates):
    """dR/dt = [omega]x R with omega = E(rpy) rpy'."""
    h = 1e-6
    Rd = (rotation_matrix(rpy + h * rates) - rotation_matrix(rpy - h * rates)) / (2 * h)
    omega = euler_rates_to_angular_velocity(rpy, rates)
    np.testing.assert_allclose(Rd, skew(omega) @ rotation_matrix(rpy), atol=1e-7)
    np.testing.assert_allclose(angular_velocity_to_euler_rates(rpy, omega), rates, atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(rpy=rpy_st, rates=vec_st, accs=vec_st)
def test_euler_accel_maps(rpy, rates, accs):
    h = 1e-6
    Ed = (euler_rate_matrix(rpy + h * rates) - euler_rate_matrix(rpy - h * rates)) / (2 * h)
    np.testing.assert_allclose(euler_rate_matrix_derivative(rpy, rates), Ed, atol=1e-7)
    wd = euler_accels_to_angular_accel(rpy, rates, accs)
    np.testing.assert_allclose(angular_accel_to_euler_accels(rpy, rates, wd), accs, atol=1e-8)


def test_batched_shapes():
    rpy = np.zeros((4, 5, 3))
    assert rotation_matrix(rpy).shape == (4, 5, 3, 3)
    assert quaternion_from_rpy(rpy).shape == (4, 5, 4)
    assert quaternion_from_matrix(rotation_matrix(rpy)).shape == (4, 5, 4)


def test_wrap_angle_range_and_compiled_twin():
    """One wrap: [-pi, pi), a shift by 2 pi k, the controller's compiled copy bit-identical."""
    from stewart_control._compiled_step import _wrap
    from stewart_model.rotations import wrap_angle
    a = np.concatenate([np.linspace(-20.0, 20.0, 4001), [np.pi, -np.pi, 0.0, 1e-300]])
    w = wrap_angle(a)
    assert np.all((w >= -np.pi) & (w < np.pi))
    k = (a - w) / (2 * np.pi)
    np.testing.assert_allclose(k, np.round(k), atol=1e-12)
    assert wrap_angle(np.pi) == -np.pi
    assert [_wrap(float(x)) for x in a] == w.tolist()


def _sine_motion(t: float):
    """Return a closed-form motion in all six DOF: pose, twist and accel from exact derivatives."""
    from stewart_model.rotations import euler_derivatives_to_angular
    amp = np.array([0.05, -0.04, 0.1, 0.2, -0.15, 0.25])
    w = np.array([2.0, 3.0, 1.5, 2.5, 1.7, 3.3])
    ph = np.array([0.1, 0.7, -0.3, 0.4, 1.1, -0.8])
    q = amp * np.sin(w * t + ph)
    dq = amp * w * np.cos(w * t + ph)
    ddq = -amp * w ** 2 * np.sin(w * t + ph)
    omega, omega_dot = euler_derivatives_to_angular(q[3:], dq[3:], ddq[3:])
    return q, np.concatenate([dq[:3], omega]), np.concatenate([ddq[:3], omega_dot])


def test_carried_motion_is_third_order_accurate():
    """carry_motion against the closed form: error ~ jerk dt^3, and it falls 8x per halving."""
    from stewart_model.rotations import carry_motion
    t0 = 0.37
    pose, twist, accel = _sine_motion(t0)
    errors = []
    for dt in (4e-3, 2e-3, 1e-3):
        carried, carried_twist = carry_motion(pose, twist, accel, dt)
        truth, truth_twist, _ = _sine_motion(t0 + dt)
        errors.append(np.max(np.abs(carried - truth)))
        # The twist is first-order carried: its error is second order.
        assert np.max(np.abs(carried_twist - truth_twist)) < 2.0 * dt ** 2 * 40.0
    assert errors[2] < 1e-8                               # a 1 kHz step: ~1e-9 of the motion
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 6.0) & (ratios < 10.0)), ratios
    # Backwards too, and zero dt is the sample itself.
    back, _ = carry_motion(pose, twist, accel, -1e-3)
    np.testing.assert_allclose(back, _sine_motion(t0 - 1e-3)[0], atol=1e-8)
    same, same_twist = carry_motion(pose, twist, accel, 0.0)
    np.testing.assert_array_equal(same, pose)
    np.testing.assert_array_equal(same_twist, twist)

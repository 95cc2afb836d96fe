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

"""Inverse kinematics (paper eqs 15-24), Jacobian, workspace checks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings

from support.strategies import in_workspace, pose_strategy, twist_strategy
from stewart_model import (InvalidInputError, StewartError, StrokeLimitError, check_workspace,
                           inverse_kinematics, leg_jacobian, leg_lengths, pose_accels_to_accel,
                           pose_derivatives_to_twist_accel, pose_rates_to_twist,
                           require_in_workspace, rotation_matrix)
from stewart_model.rotations import euler_rate_matrix

AMP = np.array([0.05, -0.04, 0.08, 0.12, -0.10, 0.15])
FREQ = np.array([0.7, 1.1, 0.5, 0.9, 1.3, 0.6]) * 2 * np.pi
PHASE = np.array([0.3, 1.0, -0.5, 0.2, 2.0, -1.0])
BIAS = np.array([0.01, 0.02, 0.05, 0.0, 0.03, -0.02])


def traj(t):
    """Smooth pose trajectory and its world twist and acceleration."""
    t = np.asarray(t, dtype=float)[..., None]
    pose = BIAS + AMP * np.sin(FREQ * t + PHASE)
    rate = AMP * FREQ * np.cos(FREQ * t + PHASE)
    acc = -AMP * FREQ ** 2 * np.sin(FREQ * t + PHASE)
    return pose, pose_rates_to_twist(pose, rate), pose_accels_to_accel(pose, rate, acc)


T_SAMPLES = np.linspace(0.0, 2.0, 41)
H = 1e-5


@pytest.fixture(scope='module')
def fd(platform):
    """IK at t and t +- H along the trajectory."""
    out = {}
    for key, dt in (('0', 0.0), ('+', H), ('-', -H)):
        out[key] = inverse_kinematics(platform, *traj(T_SAMPLES + dt))
    return out


def _central(fd, name):
    return (getattr(fd['+'], name) - getattr(fd['-'], name)) / (2 * H)


def test_trajectory_in_workspace(platform):
    assert check_workspace(platform, traj(T_SAMPLES)[0]).all_in_workspace


@pytest.mark.parametrize('value, rate, atol', [
    ('lengths_m', 'length_rates_m_s', 1e-8),
    ('length_rates_m_s', 'length_accels_m_s2', 1e-7),
    ('top_joints_world', 'top_joint_velocity_world', 1e-8),
    ('top_joint_velocity_world', 'top_joint_accel_world', 1e-7),
    ('unit_vectors', 'unit_rates', 1e-8),
    ('unit_rates', 'unit_accels', 1e-7),
    ('leg_spin_rates_rad_s', 'leg_spin_accels_rad_s2', 1e-7),
    ('leg_angular_velocity_world', 'leg_angular_accel_world', 1e-7),
])
def test_rates_match_finite_differences(fd, value, rate, atol):
    np.testing.assert_allclose(_central(fd, value), getattr(fd['0'], rate), atol=atol)


def test_ujoint_axis_moves_with_platform(fd):
    k = fd['0']
    np.testing.assert_allclose(_central(fd, 'ujoint_axes_world'),
                               np.cross(k.twist[:, None, 3:], k.ujoint_axes_world), atol=1e-8)


def test_leg_angular_velocity_from_frame(fd):
    """omega_leg = vee(dF/dt F^T) of the leg frame (x_leg, y_leg, n)."""
    Fd = _central(fd, 'leg_frames')
    W = Fd @ np.swapaxes(fd['0'].leg_frames, -1, -2)
    np.testing.assert_allclose(W + np.swapaxes(W, -1, -2), 0.0, atol=1e-8)
    omega = np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], axis=-1)
    np.testing.assert_allclose(omega, fd['0'].leg_angular_velocity_world, atol=1e-8)
    # The spin really is non-zero along this trajectory (so the test can fail).
    assert np.abs(fd['0'].leg_spin_rates_rad_s).max() > 1e-3


def test_ujoint_constraint(fd):
    """Relative rotation leg/platform only about u1 (platform) and y_leg (leg)."""
    k = fd['0']
    w_p = k.twist[:, None, 3:]
    y = k.leg_frames[..., :, 1]
    normal = np.cross(k.ujoint_axes_world, y)
    np.testing.assert_allclose(np.sum((k.leg_angular_velocity_world - w_p) * normal, -1), 0.0,
                               atol=1e-12)
    np.testing.assert_allclose(np.sum(y * k.ujoint_axes_world, -1), 0.0, atol=1e-12)


def test_leg_frame_components(fd):
    k = fd['0']
    comp = np.einsum('...ji,...j->...i', k.leg_frames, k.leg_angular_velocity_world)
    np.testing.assert_allclose(comp, k.leg_angular_velocity_leg, atol=1e-12)
    np.testing.assert_allclose(comp[..., 2], k.leg_spin_rates_rad_s, atol=1e-12)
    comp_a = np.einsum('...ji,...j->...i', k.leg_frames, k.leg_angular_accel_world)
    np.testing.assert_allclose(comp_a, k.leg_angular_accel_leg, atol=1e-12)


def test_paper_eq23_coriolis_term_is_wrong(platform, fd):
    """The paper's 2 w x v_T(p) term disagrees with finite differences; ours agrees."""
    k = fd['0']
    R = k.rotation
    Rt = np.swapaxes(R, -1, -2)
    w_p = np.einsum('nij,nj->ni', Rt, k.twist[:, 3:])
    a_pp = np.einsum('nij,nj->ni', Rt, k.accel[:, :3])
    al_p = np.einsum('nij,nj->ni', Rt, k.accel[:, 3:])
    v_pp = np.einsum('nij,nj->ni', Rt, k.twist[:, :3])
    x_t = platform.top_joints_platform
    v_tp = v_pp[:, None] + np.cross(w_p[:, None], x_t)
    a_paper_p = a_pp[:, None] + np.cross(al_p[:, None], x_t) + 2 * np.cross(w_p[:, None], v_tp)
    a_paper = np.einsum('nij,nkj->nki', R, a_paper_p)
    fd_acc = _central(fd, 'top_joint_velocity_world')
    assert np.abs(a_paper - fd_acc).max() > 1e-2
    np.testing.assert_allclose(k.top_joint_accel_world, fd_acc, atol=1e-7)


def test_jacobian_matches_rates(platform, fd):
    k = fd['0']
    J = leg_jacobian(platform, k.pose)
    np.testing.assert_allclose(np.einsum('nij,nj->ni', J, k.twist), k.length_rates_m_s,
                               atol=1e-13)


def test_jacobian_vs_pose_finite_differences(platform):
    pose = np.array([0.03, -0.02, 0.1, 0.05, -0.08, 0.1])
    J = leg_jacobian(platform, pose)
    Jpose = J.copy()
    Jpose[:, 3:] = J[:, 3:] @ euler_rate_matrix(pose[3:])
    num = np.empty((6, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = 1e-6
        num[:, j] = (leg_lengths(platform, pose + e) - leg_lengths(platform, pose - e)) / 2e-6
    np.testing.assert_allclose(num, Jpose, atol=1e-8)


def test_velocity_outputs_linear_in_twist(platform):
    pose = np.array([0.02, 0.01, 0.05, 0.1, 0.0, -0.1])
    t1 = np.array([0.1, -0.2, 0.05, 0.3, -0.1, 0.2])
    t2 = np.array([-0.05, 0.1, 0.2, -0.2, 0.4, 0.1])
    k1, k2 = inverse_kinematics(platform, pose, t1), inverse_kinematics(platform, pose, t2)
    k12 = inverse_kinematics(platform, pose, 2.0 * t1 - 3.0 * t2)
    for name in ('length_rates_m_s', 'top_joint_velocity_world', 'unit_rates',
                 'leg_spin_rates_rad_s', 'leg_angular_velocity_world',
                 'leg_angular_velocity_leg'):
        np.testing.assert_allclose(getattr(k12, name),
                                   2.0 * getattr(k1, name) - 3.0 * getattr(k2, name),
                                   atol=1e-13, err_msg=name)


def test_pure_heave_symmetry(platform):
    pose = np.array([0, 0, 0.15, 0, 0, 0])
    k = inverse_kinematics(platform, pose, [0, 0, 0.2, 0, 0, 0], [0, 0, 0.3, 0, 0, 0])
    for name in ('lengths_m', 'length_rates_m_s', 'length_accels_m_s2',
                 'leg_spin_rates_rad_s'):
        v = getattr(k, name)
        np.testing.assert_allclose(v, v[0], atol=1e-13, err_msg=name)
    assert k.length_rates_m_s[0] > 0
    # Leg swing is in the leg's plane: magnitudes equal and 3-fold symmetric.
    mag = np.linalg.norm(k.leg_angular_velocity_world, axis=-1)
    np.testing.assert_allclose(mag, mag[0], rtol=1e-12)


def test_neutral_pose(platform):
    k = inverse_kinematics(platform, np.zeros(6))
    np.testing.assert_allclose(k.lengths_m, platform.neutral_lengths_m, rtol=1e-14)
    np.testing.assert_allclose(k.rotation, np.eye(3))
    np.testing.assert_allclose(k.platform_position_world, [0, 0, platform.neutral_height_m])
    np.testing.assert_allclose(k.length_rates_m_s, 0.0)


def test_heave_is_from_neutral_height(platform):
    k = inverse_kinematics(platform, [0, 0, 0.1, 0, 0, 0])
    assert k.platform_position_world[2] == pytest.approx(platform.neutral_height_m + 0.1)


@pytest.mark.parametrize('shape', [(), (5,), (2, 3)])
def test_shapes(platform, shape):
    pose = np.zeros(shape + (6,))
    k = inverse_kinematics(platform, pose, pose, pose)
    assert k.lengths_m.shape == shape + (6,)
    assert k.leg_frames.shape == shape + (6, 3, 3)
    assert k.rotation.shape == shape + (3, 3)
    assert leg_jacobian(platform, pose).shape == shape + (6, 6)
    assert leg_lengths(platform, pose).shape == shape + (6,)


def test_rotation_convention(platform):
    """R = Rz Ry Rx maps platform to world: the top joints follow it."""
    rpy = np.array([0.1, -0.2, 0.3])
    k = inverse_kinematics(platform, np.r_[0, 0, 0, rpy])
    np.testing.assert_allclose(k.top_joints_rel_world,
                               platform.top_joints_platform @ rotation_matrix(rpy).T)


def test_nan_pose_rejected(platform):
    with pytest.raises(InvalidInputError, match=r'pose: non-finite value nan at sample 1'):
        inverse_kinematics(platform, [[0] * 6, [0, 0, np.nan, 0, 0, 0]])
    with pytest.raises(StewartError, match='twist'):
        inverse_kinematics(platform, np.zeros(6), [np.inf, 0, 0, 0, 0, 0])
    with pytest.raises(InvalidInputError, match=r'expected shape \(\.\.\., 6\)'):
        inverse_kinematics(platform, np.zeros(5))


def test_workspace_report(platform):
    poses = np.zeros((3, 6))
    poses[1, 2] = 0.45   # far above the stroke
    poses[2, 2] = -0.3   # below
    rep = check_workspace(platform, poses)
    assert rep.in_workspace.tolist() == [True, False, False]
    assert rep.above_max[1].all() and rep.below_min[2].all()
    assert rep.first_violation == (1, 0)
    assert rep.min_margin_m < 0
    with pytest.raises(StrokeLimitError, match=r'pose sample 1, leg 0: actuated length .* '
                                               r'outside the allowed range'):
        require_in_workspace(platform, poses)
    assert require_in_workspace(platform, poses[0]).all_in_workspace


def test_workspace_margin(platform):
    pose = np.array([0, 0, 0.25, 0, 0, 0])
    assert check_workspace(platform, pose).all_in_workspace
    margin = check_workspace(platform, pose).min_margin_m
    assert not check_workspace(platform, pose, margin_m=margin + 1e-6).all_in_workspace
    with pytest.raises(InvalidInputError, match='margin_m'):
        check_workspace(platform, pose, margin_m=-0.1)


@settings(max_examples=150, deadline=None)
@given(pose=pose_strategy, twist=twist_strategy)
def test_property_invariants(platform, pose, twist):
    assume(in_workspace(platform, pose))
    k = inverse_kinematics(platform, pose, twist)
    np.testing.assert_allclose(leg_jacobian(platform, pose) @ twist, k.length_rates_m_s,
                               atol=1e-12)
    np.testing.assert_allclose(np.sum(k.unit_vectors * k.unit_rates, -1), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(k.unit_vectors, axis=-1), 1.0, rtol=1e-14)
    F = k.leg_frames
    np.testing.assert_allclose(np.swapaxes(F, -1, -2) @ F, np.broadcast_to(np.eye(3), F.shape),
                               atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(F), 1.0, atol=1e-12)
    # Top joints stay at their platform-frame distance from p.
    np.testing.assert_allclose(np.linalg.norm(k.top_joints_rel_world, axis=-1),
                               np.linalg.norm(platform.top_joints_platform, axis=-1))
    # v_T . r = v_p . r (rigid body: omega x r is perpendicular to r).
    np.testing.assert_allclose(np.sum(k.top_joint_velocity_world * k.top_joints_rel_world, -1),
                               k.top_joints_rel_world @ twist[:3], atol=1e-12)


def test_batch_equals_single(platform):
    rng = np.random.default_rng(3)
    poses = rng.uniform(-0.05, 0.05, (20, 6))
    twists = rng.uniform(-0.2, 0.2, (20, 6))
    batch = inverse_kinematics(platform, poses, twists)
    for i in (0, 7, 19):
        one = inverse_kinematics(platform, poses[i], twists[i])
        np.testing.assert_allclose(batch.leg_angular_velocity_world[i],
                                   one.leg_angular_velocity_world, atol=1e-15)
        np.testing.assert_allclose(batch.lengths_m[i], one.lengths_m, atol=1e-15)


def test_roll_demand_lengths_symmetric(platform):
    """+-13 deg roll: leg lengths of the mirrored legs (about the x-z plane) swap."""
    k_p = inverse_kinematics(platform, [0, 0, 0, math.radians(13), 0, 0])
    k_m = inverse_kinematics(platform, [0, 0, 0, -math.radians(13), 0, 0])
    mirror = [1, 0, 5, 4, 3, 2]
    np.testing.assert_allclose(k_p.lengths_m[mirror], k_m.lengths_m, rtol=1e-13)


# ------------------------------------------- fast paths (docs/PERFORMANCE.md)

def _random_motion(n, seed=5):
    rng = np.random.default_rng(seed)
    pose = rng.uniform(-1, 1, (n, 6)) * [0.05, 0.05, 0.1, 0.15, 0.15, 0.2] + [0, 0, 0.05, 0, 0, 0]
    twist = rng.uniform(-1, 1, (n, 6)) * [0.3, 0.3, 0.3, 0.5, 0.5, 0.5]
    accel = rng.uniform(-1, 1, (n, 6)) * [1.0, 1.0, 1.0, 2.0, 2.0, 2.0]
    return pose, twist, accel


def test_rotation_entries_equal_rotation_matrix():
    from stewart_model.kinematics import rotation_entries
    for rpy in np.random.default_rng(2).uniform(-3, 3, (20, 3)):
        np.testing.assert_allclose(np.reshape(rotation_entries(*rpy.tolist()), (3, 3)),
                                   rotation_matrix(rpy), rtol=0, atol=1e-15)


def test_single_sample_floats_equal_batch_arrays_for_every_field(platform):
    """One sample runs the kernels on floats per leg, a batch on arrays: same numbers."""
    pose, twist, accel = _random_motion(8)
    batch = inverse_kinematics(platform, pose, twist, accel)
    for i in range(8):
        one = inverse_kinematics(platform, pose[i], twist[i], accel[i])
        for name in one.FIELDS:
            np.testing.assert_allclose(getattr(one, name), getattr(batch, name)[i],
                                       rtol=1e-12, atol=1e-12, err_msg=name)


def test_blocked_batch_equals_one_block(platform, monkeypatch):
    """Batches are processed in blocks of CHUNK_SAMPLES; the blocks join seamlessly."""
    from stewart_model import kinematics as kin_mod
    pose, twist, accel = _random_motion(23)
    whole = inverse_kinematics(platform, pose, twist, accel)
    monkeypatch.setattr(kin_mod, 'CHUNK_SAMPLES', 5)
    blocked = inverse_kinematics(platform, pose, twist, accel)
    for name in whole.FIELDS:
        np.testing.assert_allclose(getattr(blocked, name), getattr(whole, name), rtol=1e-14,
                                   atol=1e-14, err_msg=name)
    np.testing.assert_allclose(leg_lengths(platform, pose), whole.lengths_m, rtol=1e-15)
    np.testing.assert_allclose(leg_jacobian(platform, pose)[:, :, :3], whole.unit_vectors,
                               rtol=1e-15)


def test_spin_rate_identity_equals_direct_derivative_of_m(platform):
    """Check omega_s' against the direct m' = (w x u1) x y + u1 x (omega_leg x y).

    omega_s' uses (omega_rel . m') in the orthonormal frame (u1, y, m).
    """
    pose, twist, accel = _random_motion(12, seed=9)
    k = inverse_kinematics(platform, pose, twist, accel)
    n, u1, y = k.unit_vectors, k.ujoint_axes_world, k.leg_frames[..., 1]
    w = np.broadcast_to(twist[:, None, 3:], n.shape)
    wd = np.broadcast_to(accel[:, None, 3:], n.shape)
    w_leg, spin = k.leg_angular_velocity_world, k.leg_spin_rates_rad_s[..., None]
    m = np.cross(u1, y)
    m_dot = np.cross(np.cross(w, u1), y) + np.cross(u1, np.cross(w_leg, y))
    a_perp = np.cross(n, k.unit_accels)
    sigma = np.sum(m * n, -1)
    direct = (np.sum((wd - a_perp - spin * k.unit_rates) * m, -1)
              - np.sum((w_leg - w) * m_dot, -1)) / sigma
    np.testing.assert_allclose(k.leg_spin_accels_rad_s2, direct, rtol=1e-12, atol=1e-12)


def test_fields_are_lazy_and_read_only(platform):
    k = inverse_kinematics(platform, np.zeros(6), np.ones(6) * 0.1, np.ones(6) * 0.2)
    assert 'none' in repr(k)
    k.lengths_m
    assert 'velocity' not in repr(k)               # lengths need only the pose level
    with pytest.raises(ValueError):
        k.lengths_m[0] = 1.0
    k.length_accels_m_s2
    assert 'accel' in repr(k) and 'angular' not in repr(k)


def test_caller_arrays_are_copied(platform):
    """Lazy fields are computed from a copy: changing the input later changes nothing."""
    pose = np.array([0.01, 0.0, 0.05, 0.0, 0.02, 0.0])
    k = inverse_kinematics(platform, pose)
    pose[2] = 0.2
    np.testing.assert_allclose(k.lengths_m, leg_lengths(platform, [0.01, 0, 0.05, 0, 0.02, 0]))


@pytest.mark.parametrize('shape', [(6,), (5, 6), (2, 3, 6)])
def test_one_call_conversion_equals_the_two_bit_for_bit(shape):
    """``pose_derivatives_to_twist_accel`` (E built once, for profiles) is the two calls."""
    rng = np.random.default_rng(7)
    pose, rate, acc = (rng.uniform(-1.2, 1.2, shape) for _ in range(3))
    twist, accel = pose_derivatives_to_twist_accel(pose, rate, acc)
    assert twist.shape == accel.shape == shape
    assert np.array_equal(twist, pose_rates_to_twist(pose, rate))
    assert np.array_equal(accel, pose_accels_to_accel(pose, rate, acc))
    # and it is a conversion, not a copy: a roll rate alone is omega along the world x axis
    z = np.zeros(6)
    tw, ac = pose_derivatives_to_twist_accel(z, np.eye(6)[3] * 0.5, z)
    assert np.array_equal(tw, [0, 0, 0, 0.5, 0, 0]) and np.array_equal(ac, z)

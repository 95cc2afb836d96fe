"""Tests of the inverse dynamics (stewart_model.dynamics): rigid, enhanced, exact."""

from __future__ import annotations

import numpy as np
import pytest

from support.dynamics_fixtures import heave_demand, make_platform, roll_demand, smooth_demand
from stewart_model.dynamics import (MODELS, exact_generalised_inertia_force, exact_terms,
                                    inverse_dynamics, mechanical_energy, platform_wrench)
from stewart_model.errors import InvalidInputError
from stewart_model.kinematics import inverse_kinematics, leg_jacobian
from stewart_model.rotations import rotation_matrix

NO_FRICTION = {'joint_friction.spherical_m': 0.0, 'joint_friction.universal_m': 0.0}
NO_LEGS = {'legs.lower.mass_kg': 0.0, 'legs.upper.mass_kg': 0.0,
           'legs.lower.inertia_transverse_kg_m2': 0.0, 'legs.upper.inertia_transverse_kg_m2': 0.0,
           'legs.lower.inertia_axial_kg_m2': 0.0, 'legs.upper.inertia_axial_kg_m2': 0.0}
#: Mass properties with the CoM at p (the paper's assumption), for the closed form.
CENTRED = {'top_assembly.inertia_override': {
    'mass_kg': 700.0, 'com_in_platform_m': [0.0, 0.0, 0.0],
    'inertia_about_com_kg_m2': [[180.0, 5.0, -3.0], [5.0, 170.0, 2.0], [-3.0, 2.0, 260.0]]}}


@pytest.fixture(scope='module')
def platform():
    return make_platform()


def _power_and_energy_rate(plat, model, t, h=1e-3):
    """Actuator power sum F l' and dE/dt (4th-order central difference, step h)."""
    pose, twist, accel = smooth_demand(t)
    force = inverse_dynamics(plat, pose, twist, accel, model).axial_force_n
    power = (force * inverse_kinematics(plat, pose, twist).length_rates_m_s).sum(-1)

    def energy(tt):
        p, v, _ = smooth_demand(tt)
        return mechanical_energy(plat, p, v)
    rate = (-energy(t + 2 * h) + 8 * energy(t + h) - 8 * energy(t - h) + energy(t - 2 * h)) / (
        12 * h)
    return power, rate


# ------------------------------------------------------------------------- interface

def test_unknown_model_lists_valid_ones(platform):
    with pytest.raises(InvalidInputError,
                       match="'rigid', 'enhanced', 'enhanced_paper', 'exact'"):
        inverse_dynamics(platform, np.zeros(6), np.zeros(6), np.zeros(6), model='full')


@pytest.mark.parametrize('model', MODELS)
def test_nan_input_rejected(platform, model):
    bad = np.zeros(6)
    bad[4] = np.nan
    with pytest.raises(InvalidInputError, match='non-finite'):
        inverse_dynamics(platform, np.zeros(6), bad, np.zeros(6), model)


@pytest.mark.parametrize('model', MODELS)
def test_single_and_batched_agree(platform, model):
    pose, twist, accel = smooth_demand(np.linspace(0.0, 2.0, 5))
    batch = inverse_dynamics(platform, pose, twist, accel, model)
    assert batch.axial_force_n.shape == (5, 6)
    one = inverse_dynamics(platform, pose[3], twist[3], accel[3], model)
    assert one.axial_force_n.shape == (6,)
    np.testing.assert_allclose(one.axial_force_n, batch.axial_force_n[3], rtol=1e-9, atol=1e-6)


@pytest.mark.parametrize('model', MODELS)
def test_breakdown_sums_to_total(platform, model):
    pose, twist, accel = roll_demand(np.linspace(0.1, 3.9, 7))
    r = inverse_dynamics(platform, pose, twist, accel, model)
    np.testing.assert_allclose(r.platform_n + r.legs_n + r.friction_n, r.axial_force_n,
                               rtol=1e-10, atol=1e-6)


# ----------------------------------------------------------------------------- rigid

def test_rigid_equals_closed_form_for_com_at_p():
    plat = make_platform(**CENTRED)
    pose, twist, accel = smooth_demand(np.linspace(0.0, 3.0, 9))
    F = inverse_dynamics(plat, pose, twist, accel, 'rigid').axial_force_n
    R = rotation_matrix(pose[:, 3:])
    inertia = np.einsum('nij,jk,nlk->nil', R, np.asarray(CENTRED['top_assembly.inertia_override']
                                                         ['inertia_about_com_kg_m2']), R)
    w, wd = twist[:, 3:], accel[:, 3:]
    force = 700.0 * (accel[:, :3] + np.array([0.0, 0.0, 9.81]))
    moment = (np.einsum('nij,nj->ni', inertia, wd)
              + np.cross(w, np.einsum('nij,nj->ni', inertia, w)))
    J = leg_jacobian(plat, pose)
    expected = np.linalg.solve(np.swapaxes(J, 1, 2),
                               np.concatenate([force, moment], -1)[..., None])[..., 0]
    np.testing.assert_allclose(F, expected, rtol=1e-10, atol=1e-7)


def test_rigid_static_load_matches_weight_over_six_sin_beta():
    plat = make_platform(**CENTRED)
    F = inverse_dynamics(plat, np.zeros(6), np.zeros(6), np.zeros(6), 'rigid').axial_force_n
    n = inverse_kinematics(plat, np.zeros(6)).unit_vectors
    np.testing.assert_allclose(F, 700.0 * 9.81 / (6 * n[:, 2]), rtol=1e-12)


def test_rigid_with_com_offset_satisfies_power_balance_with_massless_legs():
    plat = make_platform(**NO_LEGS, **NO_FRICTION)
    assert np.linalg.norm(plat.com_platform) > 0.1      # default payload raises the CoM
    power, rate = _power_and_energy_rate(plat, 'rigid', np.linspace(0.0, 3.0, 13))
    np.testing.assert_allclose(power, rate, atol=1e-6 * np.abs(power).max())


def test_platform_wrench_static_moment_is_offset_cross_weight(platform):
    pose = np.array([0.0, 0.0, 0.0, 0.1, -0.05, 0.2])
    W = platform_wrench(platform, pose, np.zeros(6), np.zeros(6))
    c = rotation_matrix(pose[3:]) @ platform.com_platform
    weight = np.array([0.0, 0.0, platform.mass_kg * 9.81])
    np.testing.assert_allclose(W[3:], np.cross(c, weight), atol=1e-9)


# -------------------------------------------------------------------------- enhanced

def test_enhanced_reduces_to_rigid_without_leg_mass_and_friction():
    plat = make_platform(**NO_LEGS, **NO_FRICTION)
    pose, twist, accel = smooth_demand(np.linspace(0.0, 3.0, 9))
    F_e = inverse_dynamics(plat, pose, twist, accel, 'enhanced').axial_force_n
    F_r = inverse_dynamics(plat, pose, twist, accel, 'rigid').axial_force_n
    np.testing.assert_allclose(F_e, F_r, rtol=1e-12, atol=1e-8)


def test_enhanced_leg_and_friction_parts_are_not_zero(platform):
    pose, twist, accel = roll_demand(np.array([0.2, 0.5]))
    r = inverse_dynamics(platform, pose, twist, accel, 'enhanced')
    assert np.all(np.abs(r.legs_n) > 1.0)
    assert np.all(np.abs(r.friction_n) > 1e-3)


# --------------------------------------------------------------------------- all models

@pytest.mark.parametrize('model', MODELS)
def test_pure_heave_gives_six_equal_forces(platform, model):
    pose, twist, accel = heave_demand(np.linspace(0.1, 1.9, 7))
    F = inverse_dynamics(platform, pose, twist, accel, model).axial_force_n
    np.testing.assert_allclose(F, np.repeat(F[:, :1], 6, axis=1), rtol=1e-10)
    assert np.ptp(F[:, 0]) > 10.0                        # the test sees the acceleration


# ----------------------------------------------------------------------------- exact

def test_exact_power_balance_without_friction():
    """Sum F_i l'_i = d(KE + PE)/dt along a smooth 6-DOF trajectory."""
    plat = make_platform(**NO_FRICTION)
    power, rate = _power_and_energy_rate(plat, 'exact', np.linspace(0.0, 3.0, 31))
    # FD truncation ~h^4 E^(5) ~ 1e-8 W; the residual measured is ~3e-9 W of ~1.4 kW.
    assert np.abs(power - rate).max() < 1e-6 * np.abs(power).max()


def test_exact_power_balance_detects_a_missing_leg_term():
    # The balance is sensitive: dropping the upper legs' inertia from the forces
    # (but not from the energy) breaks it by orders of magnitude.
    plat = make_platform(**NO_FRICTION)
    light = make_platform(**NO_FRICTION, **{'legs.upper.inertia_transverse_kg_m2': 0.0})
    t = np.linspace(0.0, 3.0, 31)
    pose, twist, accel = smooth_demand(t)
    F = inverse_dynamics(light, pose, twist, accel, 'exact').axial_force_n
    power = (F * inverse_kinematics(plat, pose, twist).length_rates_m_s).sum(-1)
    _, rate = _power_and_energy_rate(plat, 'exact', t)
    assert np.abs(power - rate).max() > 1e-3


def test_exact_friction_only_dissipates(platform):
    power, rate = _power_and_energy_rate(platform, 'exact', np.linspace(0.0, 3.0, 31))
    loss = power - rate                                  # power the actuators lose to friction
    assert loss.min() > -1e-6
    assert loss.max() > 0.1


def test_exact_reduces_to_rigid_without_leg_mass_and_friction():
    plat = make_platform(**NO_LEGS, **NO_FRICTION)
    pose, twist, accel = smooth_demand(np.linspace(0.0, 3.0, 9))
    np.testing.assert_allclose(inverse_dynamics(plat, pose, twist, accel, 'exact').axial_force_n,
                               inverse_dynamics(plat, pose, twist, accel, 'rigid').axial_force_n,
                               rtol=1e-10, atol=1e-7)


def test_exact_base_reactions_balance_the_whole_mechanism(platform):
    """Newton for everything: sum of base reactions = sum m (a + g) of all bodies."""
    pose, twist, accel = smooth_demand(np.array([0.4, 1.7]))
    r = inverse_dynamics(platform, pose, twist, accel, 'exact')
    terms = exact_terms(platform, pose, twist)
    q_p, _, bodies = exact_generalised_inertia_force(platform, terms, accel[:, None])
    total = q_p[:, 0, :3] + (bodies['f_lower'] + bodies['f_upper'])[:, 0].sum(axis=-2)
    np.testing.assert_allclose(r.base_joint_force_on_leg_n.sum(axis=-2), total, rtol=1e-9)
    # and the platform feels the six top-joint forces: sum = m_p (a_c + g)
    np.testing.assert_allclose(r.top_joint_force_on_platform_n.sum(axis=-2), q_p[:, 0, :3],
                               rtol=1e-9)


def test_exact_top_joint_axial_force_differs_by_upper_leg_load(platform):
    r = inverse_dynamics(platform, np.zeros(6), np.zeros(6), np.zeros(6), 'exact')
    n_z = inverse_kinematics(platform, np.zeros(6)).unit_vectors[:, 2]
    np.testing.assert_allclose(r.axial_force_n - r.top_joint_axial_force_n,
                               platform.upper_leg.mass_kg * 9.81 * n_z, rtol=1e-9)


def test_exact_friction_fixed_point_converges_fast(platform):
    pose, twist, accel = roll_demand(np.linspace(0.05, 3.95, 11))
    r = inverse_dynamics(platform, pose, twist, accel, 'exact')
    assert 1 <= r.friction_iterations <= 10


def test_partial_velocities_match_kinematics(platform):
    pose, twist, _ = smooth_demand(np.array([0.3, 2.2]))
    terms = exact_terms(platform, pose, twist)
    np.testing.assert_allclose(terms.leg_jacobian, leg_jacobian(platform, pose), atol=1e-12)
    # the partial velocities reproduce the leg angular velocity
    w = np.einsum('nlik,nk->nli', terms.jw_leg, twist)
    np.testing.assert_allclose(w, terms.kin.leg_angular_velocity_world, atol=1e-12)


def test_body_accelerations_are_affine_in_platform_acceleration(platform):
    """Kane terms at accel == kinematics evaluated with that accel (tests the split)."""
    pose, twist, accel = smooth_demand(np.array([0.8]))
    terms = exact_terms(platform, pose, twist)
    _, _, bodies = exact_generalised_inertia_force(platform, terms, accel[:, None])
    kin = inverse_kinematics(platform, pose, twist, accel)
    np.testing.assert_allclose(bodies['alpha'][:, 0], kin.leg_angular_accel_world, atol=1e-10)
    d_u = platform.upper_leg.com_from_top_joint_m
    np.testing.assert_allclose(bodies['a_upper'][:, 0],
                               kin.top_joint_accel_world - d_u * kin.unit_accels, atol=1e-10)


def test_leg_angular_velocity_matches_finite_difference_of_leg_frames(platform):
    """Independent check of the U-joint spin that the exact model relies on."""
    t, h = 1.3, 1e-5
    frames = [inverse_kinematics(platform, smooth_demand(np.array([t + s * h]))[0]).leg_frames[0]
              for s in (-1, 1)]
    Rd = (frames[1] - frames[0]) / (2 * h)
    R = inverse_kinematics(platform, smooth_demand(np.array([t]))[0]).leg_frames[0]
    S = Rd @ np.swapaxes(R, -1, -2)
    w_fd = np.stack([S[:, 2, 1], S[:, 0, 2], S[:, 1, 0]], axis=-1)
    pose, twist, _ = smooth_demand(np.array([t]))
    w = inverse_kinematics(platform, pose, twist).leg_angular_velocity_world[0]
    np.testing.assert_allclose(w_fd, w, atol=1e-8)


def test_mass_matrix_is_symmetric_positive_definite(platform):
    pose, twist, _ = smooth_demand(np.array([0.6]))
    terms = exact_terms(platform, pose, twist)
    probes = np.concatenate([np.zeros((1, 1, 6)), np.eye(6)[None]], axis=1)
    q_p, q_l, _ = exact_generalised_inertia_force(platform, terms, probes)
    q = q_p + q_l
    M = np.swapaxes(q[0, 1:] - q[0, :1], 0, 1)
    np.testing.assert_allclose(M, M.T, atol=1e-9 * np.abs(M).max())
    assert np.linalg.eigvalsh(M).min() > 0.0


# ----------------------------------------------------- enhanced vs exact (reported)

def enhanced_vs_exact_report(platform, model='enhanced', dt_s=0.01):
    """RMS and max |F_model - F_exact| over the two paper demands [N]."""
    out = {}
    for name, demand, t_end in (('heave', heave_demand, 2.0), ('roll', roll_demand, 8.0)):
        t = np.arange(0.0, t_end + 1e-9, dt_s)
        pose, twist, accel = demand(t)
        fe = inverse_dynamics(platform, pose, twist, accel, model)
        fx = inverse_dynamics(platform, pose, twist, accel, 'exact')
        fr = inverse_dynamics(platform, pose, twist, accel, 'rigid')
        d = fe.axial_force_n - fx.axial_force_n
        dr = fr.axial_force_n - fx.axial_force_n
        out[name] = {
            'rms_n': float(np.sqrt(np.mean(d ** 2))), 'max_n': float(np.abs(d).max()),
            'peak_exact_n': float(np.abs(fx.axial_force_n).max()),
            'rigid_vs_exact_rms_n': float(np.sqrt(np.mean(dr ** 2))),
            'rigid_vs_exact_max_n': float(np.abs(dr).max()),
            'legs_model_max_n': float(np.abs(fe.legs_n).max()),
            'legs_exact_max_n': float(np.abs(fx.legs_n).max()),
            'friction_model_max_n': float(np.abs(fe.friction_n).max()),
            'friction_exact_max_n': float(np.abs(fx.friction_n).max()),
        }
    return out


def test_enhanced_vs_exact_difference_is_reported_and_bounded(platform, capsys):
    """Check D-E2: with the lever arm l_a, enhanced is closer to exact than rigid.

    With l_a (and D-E10, D-E11) on both paper demands; the printed lever l_a - l^u
    (enhanced_paper) is not.
    """
    report = enhanced_vs_exact_report(platform)
    paper = enhanced_vs_exact_report(platform, 'enhanced_paper')
    with capsys.disabled():
        for label, rep in (('enhanced', report), ('enhanced_paper', paper)):
            for name, r in rep.items():
                print(f'\n[{label} vs exact] {name}: ' + ', '.join(f'{k}={v:.4g}'
                                                               for k, v in r.items()))
    for name, r in report.items():
        assert 0.0 < r['max_n'] < r['rigid_vs_exact_max_n'], name
        assert r['rms_n'] < r['rigid_vs_exact_rms_n'], name
        assert r['max_n'] < 0.01 * r['peak_exact_n'], name        # measured 0.002 % / 0.27 %
    for name, r in paper.items():
        # as printed the leg loads come out ~2-3x too large: worse than the rigid model
        assert r['max_n'] > r['rigid_vs_exact_max_n'] * 0.5, name
        assert r['max_n'] > 5.0 * report[name]['max_n'], name


# ----------------------------------------------- fast paths (docs/PERFORMANCE.md)

def _random_demand(n, seed=7):
    rng = np.random.default_rng(seed)
    pose = rng.uniform(-1, 1, (n, 6)) * [0.05, 0.05, 0.1, 0.1, 0.1, 0.15] + [0, 0, 0.05, 0, 0, 0]
    twist = rng.uniform(-1, 1, (n, 6)) * [0.2, 0.2, 0.2, 0.3, 0.3, 0.3]
    accel = rng.uniform(-1, 1, (n, 6)) * [0.5, 0.5, 0.5, 1.0, 1.0, 1.0]
    return pose, twist, accel


_FIELDS = ('axial_force_n', 'platform_n', 'legs_n', 'friction_n', 'top_joint_axial_force_n',
           'top_joint_force_on_platform_n', 'base_joint_force_on_leg_n')


def _assert_same_breakdown(a, b, rtol, atol):
    for f in _FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        if x is None:
            assert y is None
            continue
        np.testing.assert_allclose(x, y, rtol=rtol, atol=atol, err_msg=f)


@pytest.mark.parametrize('model', MODELS)
def test_single_sample_floats_equal_batch_arrays(platform, model):
    """One sample runs the per-leg kernels on floats, a batch on arrays: same forces."""
    pose, twist, accel = _random_demand(6)
    batch = inverse_dynamics(platform, pose, twist, accel, model)
    for i in range(6):
        one = inverse_dynamics(platform, pose[i], twist[i], accel[i], model)
        for f in _FIELDS:
            x = getattr(one, f)
            if x is not None:
                np.testing.assert_allclose(x, getattr(batch, f)[i], rtol=1e-12, atol=1e-9,
                                           err_msg=f)


@pytest.mark.parametrize('model', MODELS)
def test_blocked_batch_equals_one_block(platform, model, monkeypatch):
    from stewart_model import dynamics as dyn_mod
    from stewart_model import kinematics as kin_mod
    pose, twist, accel = _random_demand(17)
    whole = inverse_dynamics(platform, pose, twist, accel, model)
    monkeypatch.setattr(kin_mod, 'CHUNK_SAMPLES', 4)
    monkeypatch.setattr(dyn_mod, 'CHUNK_SAMPLES', 4)
    blocked = inverse_dynamics(platform, pose, twist, accel, model)
    _assert_same_breakdown(blocked, whole, 1e-13, 1e-10)


@pytest.mark.parametrize('shape', [(), (5,)])
def test_reused_kinematics_give_the_same_forces(platform, shape):
    pose, twist, accel = (x[0] if shape == () else x for x in _random_demand(5))
    kin = inverse_kinematics(platform, pose, twist, accel)
    kin.length_rates_m_s                      # partly computed already: still consistent
    for model in ('rigid', 'enhanced', 'enhanced_paper'):
        _assert_same_breakdown(inverse_dynamics(platform, pose, twist, accel, model,
                                                kinematics=kin),
                               inverse_dynamics(platform, pose, twist, accel, model), 0, 0)
    with pytest.raises(InvalidInputError, match='different accel'):
        inverse_dynamics(platform, pose, twist, np.asarray(accel) * 2.0, kinematics=kin)
    other = make_platform()
    with pytest.raises(InvalidInputError, match='this platform'):
        inverse_dynamics(other, pose, twist, accel, kinematics=kin)


def test_platform_matrix_form_equals_wrench(platform):
    """W = M_p accel + h_p (plant, exact) and the direct product (rigid, enhanced) agree."""
    from stewart_model.dynamics.common import (dyn_constants, platform_kernel, platform_matrix,
                                               platform_world_inertia, wrench_array)
    from stewart_model.kinematics import rotation_parts, sample_parts
    dc = dyn_constants(platform)
    for pose, twist, accel in zip(*_random_demand(5)):
        # The numpy kernels take batches: each sample as a batch of one.
        R, w = rotation_parts(pose[None]), sample_parts(twist[None])[3:]
        M, h = (x[0] for x in platform_matrix(*platform_kernel(R, *w, dc,
                                                               platform_world_inertia)))
        W = wrench_array(platform_kernel(R, *w, dc, platform_world_inertia,
                                         sample_parts(accel[None])))[0]
        np.testing.assert_allclose(M @ accel + h, W, rtol=1e-13, atol=1e-9)
        np.testing.assert_allclose(W, platform_wrench(platform, pose, twist, accel), rtol=1e-14)
        np.testing.assert_allclose(M, M.T, atol=1e-12)


def test_enhanced_rod_moment_is_spin_free(platform):
    """Check I_B alpha + w x I_B w = I_B n x n'' for a slender rod, zero axial inertia.

    The spin terms cancel: the identity the enhanced kernel uses.
    """
    pose, twist, accel = _random_demand(10, seed=3)
    k = inverse_kinematics(platform, pose, twist, accel)
    n, a, w = k.unit_vectors, k.leg_angular_accel_world, k.leg_angular_velocity_world
    assert np.abs(k.leg_spin_rates_rad_s).max() > 1e-3

    def i_b(x):
        return x - np.sum(n * x, -1)[..., None] * n
    np.testing.assert_allclose(i_b(a) + np.cross(w, i_b(w)), np.cross(n, k.unit_accels),
                               atol=1e-12)


def test_enhanced_sign_resolve_under_tension(platform):
    """Check the re-solve with |N| (D-E7) when falling faster than g tensions the legs.

    The normal loads change sign and the system is re-solved, in the float and in the array
    path alike.
    """
    pose = np.array([[0.0, 0.0, 0.05, 0.02, 0.0, 0.0], [0.01, 0.0, 0.0, 0.0, 0.03, 0.0]])
    twist = np.array([[0.0, 0.0, -0.2, 0.1, 0.0, 0.0], [0.1, 0.0, 0.0, 0.0, 0.2, 0.0]])
    accel = np.array([[0.0, 0.0, -25.0, 0.0, 0.0, 0.0], [0.0, 0.0, -20.0, 0.5, 0.0, 0.0]])
    batch = inverse_dynamics(platform, pose, twist, accel, 'enhanced')
    assert batch.friction_iterations >= 2
    assert (batch.axial_force_n < 0.0).all()
    exact = inverse_dynamics(platform, pose, twist, accel, 'exact')
    for i in range(2):
        one = inverse_dynamics(platform, pose[i], twist[i], accel[i], 'enhanced')
        assert one.friction_iterations >= 2
        _assert_same_breakdown(one, type(one)(**{
            f: (getattr(batch, f)[i] if isinstance(getattr(batch, f), np.ndarray)
                else getattr(batch, f)) for f in one.__dataclass_fields__}), 1e-12, 1e-9)
    np.testing.assert_allclose(batch.axial_force_n, exact.axial_force_n, rtol=0.02)

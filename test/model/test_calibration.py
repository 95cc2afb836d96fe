"""Kinematic calibration (stewart_model.calibration): offline, simulated measurements.

The truth is an as-built platform drawn with 3 mm joint errors (std, each axis) and 2 mm
encoder offsets (std). Measurements: the true inverse kinematics at the excitation poses plus
the true offsets, quantised like the plant's 17-bit encoders (10 mm lead / 131072 = 76 nm),
and a tracker with 0.05 mm position and 0.01 deg orientation noise (std per axis).

Tolerances, and why:

* noise-free data are fitted to rounding: every parameter within 1e-9 m of the truth;
* with noise, each parameter error must lie within 4.5 standard deviations of the *a-priori*
  covariance ``(J^T J)^-1 J^T S J (J^T J)^-1``, ``S`` the residual variance the noise spec
  implies (``s^2 = sp^2 + sa^2 |r x n|^2 + q^2/12`` per residual: tracker position, tracker
  angle on the lever ``r x n`` of the leg, quantisation). 4.5 sigma: for 42 parameters the
  chance that one exceeds it by bad luck is 3e-4 (and the seeds are fixed);
* the fit's own noise estimate must agree with that model within 25 %;
* the forward kinematics of the calibrated platform must reproduce true poses (not used in
  the fit) to the tracker's noise: 0.1 mm and 0.02 deg at worst (twice the stds), while the
  nominal platform is off by millimetres.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from stewart_model import build_platform, default_params
from stewart_model.asbuilt import ToleranceSpec, draw_as_built, write_as_built
from stewart_model.calibration import (EXCITATION_PERIOD_S, PARAMETER_NAMES, CalibrationData,
                                       calibrate, compare_with_truth, excitation_poses,
                                       excitation_trajectory, identification_jacobian,
                                       parameter_vector, residuals_m, simulate_measurements)
from stewart_model.errors import InvalidInputError
from stewart_model.forward_kinematics import forward_kinematics
from stewart_model.kinematics import check_workspace, inverse_kinematics, leg_lengths
from stewart_model.params import load_params

TRACKER_POSITION_M = 0.05e-3
TRACKER_ANGLE_RAD = math.radians(0.01)
QUANTUM_M = 0.010 / 131072


@pytest.fixture(scope='module')
def nominal():
    return default_params()


@pytest.fixture(scope='module')
def nominal_platform(nominal):
    return build_platform(nominal)


@pytest.fixture(scope='module')
def truth(nominal):
    spec = ToleranceSpec(base_joint_mm=3.0, top_joint_mm=3.0, encoder_offset_mm=2.0)
    return build_platform(draw_as_built(nominal, spec, seed=11))


@pytest.fixture(scope='module')
def poses(nominal_platform):
    return excitation_poses(nominal_platform, 60)


@pytest.fixture(scope='module')
def noisy(truth, poses, nominal):
    data = simulate_measurements(truth, poses, tracker_position_noise_m=TRACKER_POSITION_M,
                                 tracker_angle_noise_rad=TRACKER_ANGLE_RAD,
                                 encoder_quantum_m=QUANTUM_M, seed=3)
    return data, calibrate(data, nominal)


def _a_priori_std(platform, data):
    """Parameter stds from the noise spec alone (see the module docstring)."""
    theta = parameter_vector(platform)
    J = identification_jacobian(theta, data, platform.neutral_height_m)
    kin = inverse_kinematics(platform, data.poses)
    lever = np.linalg.norm(np.cross(kin.top_joints_rel_world, kin.unit_vectors), axis=-1)
    var = (TRACKER_POSITION_M ** 2 + (TRACKER_ANGLE_RAD * lever) ** 2
           + QUANTUM_M ** 2 / 12.0).ravel()
    inv = np.linalg.inv(J.T @ J)
    cov = inv @ (J.T * var) @ J @ inv
    return np.sqrt(np.diag(cov)), math.sqrt(var.mean())


def _errors(cal, truth):
    c = compare_with_truth(cal, truth)
    return np.concatenate([c['base_joint_error_m'].ravel(), c['top_joint_error_m'].ravel(),
                           c['offset_error_m']])


def test_parameter_names_and_vector(nominal_platform):
    assert len(PARAMETER_NAMES) == 42 and PARAMETER_NAMES[0] == 'B[0].x'
    assert PARAMETER_NAMES[18] == 'T[0].x' and PARAMETER_NAMES[41] == 'offset[5]'
    theta = parameter_vector(nominal_platform)
    np.testing.assert_array_equal(theta[:3], nominal_platform.base_joints_world[0])
    np.testing.assert_array_equal(theta[36:], np.zeros(6))


def test_residuals_vanish_for_the_true_platform(truth, poses):
    data = simulate_measurements(truth, poses)
    r = residuals_m(parameter_vector(truth), data, truth.neutral_height_m)
    assert r.shape == (6 * len(poses),)
    assert np.abs(r).max() < 1e-14


def test_analytic_jacobian_matches_finite_differences(truth, poses):
    data = simulate_measurements(truth, poses[:12])
    theta = parameter_vector(truth) + 1e-3
    z0 = truth.neutral_height_m
    J = identification_jacobian(theta, data, z0)
    h = 1e-6
    fd = np.stack([(residuals_m(theta + h * e, data, z0) - residuals_m(theta - h * e, data, z0))
                   / (2 * h) for e in np.eye(42)], axis=1)
    # central differences: truncation ~h^2 |r'''| ~ 1e-12, rounding ~1e-16 / h = 1e-10
    np.testing.assert_allclose(J, fd, rtol=0, atol=1e-8)
    assert np.abs(J).max() > 0.5


def test_noise_free_recovery_is_exact(truth, poses, nominal, nominal_platform):
    result = calibrate(simulate_measurements(truth, poses), nominal)
    rep = result.report
    assert rep.full_rank and rep.rank == 42 and rep.unobservable == []
    assert rep.residual_rms_m < 1e-12 and rep.initial_residual_rms_m > 1e-3
    err = _errors(result.platform, truth)
    assert np.abs(err).max() < 1e-9
    cmp = compare_with_truth(result.platform, truth, nominal_platform)
    assert cmp['max_true_joint_deviation_m'] > 3e-3          # there was something to find
    print(f'\n[calibration] noise-free: max parameter error {np.abs(err).max():.2e} m, '
          f'condition number {rep.condition_number:.1f}, singular values '
          f'{rep.singular_values[0]:.3f} .. {rep.singular_values[-1]:.4f}')


def test_noisy_recovery_within_the_noise_bounds(noisy, truth, nominal_platform):
    data, result = noisy
    rep = result.report
    assert rep.full_rank
    std, sigma_model = _a_priori_std(truth, data)
    err = _errors(result.platform, truth)
    ratio = np.abs(err) / std
    worst = int(np.argmax(ratio))
    assert ratio.max() < 4.5, (f'{PARAMETER_NAMES[worst]}: {err[worst]:.3g} m, '
                               f'{ratio.max():.2f} std')
    # the fit's residual noise matches the noise model
    assert rep.noise_estimate_m == pytest.approx(sigma_model, rel=0.25)
    # the fit's own (a-posteriori) stds agree with the a-priori ones
    np.testing.assert_allclose(rep.parameter_std_m, std, rtol=0.3)
    cmp = compare_with_truth(result.platform, truth, nominal_platform)
    dev = np.concatenate([cmp['true_base_joint_deviation_m'].ravel(),
                          cmp['true_top_joint_deviation_m'].ravel(), cmp['true_offset_m']])
    print(f'\n[calibration] tracker {TRACKER_POSITION_M * 1e3:g} mm / '
          f'{math.degrees(TRACKER_ANGLE_RAD):g} deg, 60 poses: residual RMS '
          f'{rep.residual_rms_m * 1e3:.3f} mm (model {sigma_model * 1e3:.3f}); joint error max '
          f'{cmp["max_joint_error_m"] * 1e3:.3f} mm, offset error max '
          f'{cmp["max_offset_error_m"] * 1e3:.3f} mm, RMS {np.sqrt(np.mean(err ** 2)) * 1e3:.3f}'
          f' mm (true deviations RMS {np.sqrt(np.mean(dev ** 2)) * 1e3:.3f} mm); a-priori std '
          f'{std.min() * 1e3:.3f} .. {std.max() * 1e3:.3f} mm; worst {ratio.max():.2f} std')
    # the weakest direction is each encoder offset traded against its joints along the leg
    for leg in rep.legs:
        assert f'offset[{leg.leg}]' in leg.weakest


def test_forward_kinematics_of_the_calibrated_platform(noisy, truth, nominal_platform):
    """True poses the fit never saw, from the encoder readings: calibrated FK ~ tracker noise."""
    _, result = noisy
    cal = result.platform
    rng = np.random.default_rng(5)
    test = rng.uniform(-1, 1, (4000, 6)) * [0.15, 0.15, 0.1, 0.2, 0.2, 0.3]
    test[:, 2] += 0.05
    test = test[check_workspace(truth, test, 0.005).in_workspace][:200]
    readings = np.round((leg_lengths(truth, test) + truth.encoder_offsets_m)
                        / QUANTUM_M) * QUANTUM_M
    err = {}
    for name, plat in (('calibrated', cal), ('nominal', nominal_platform)):
        fk = forward_kinematics(plat, readings - plat.encoder_offsets_m, initial_pose=test).pose
        err[name] = (np.abs(fk[:, :3] - test[:, :3]).max(), np.abs(fk[:, 3:] - test[:, 3:]).max())
    assert err['calibrated'][0] < 2 * TRACKER_POSITION_M
    assert err['calibrated'][1] < 2 * TRACKER_ANGLE_RAD
    assert err['nominal'][0] > 1e-3                            # millimetres without it
    print(f'\n[calibration] FK on 200 new poses: calibrated max {err["calibrated"][0] * 1e3:.4f} '
          f'mm / {math.degrees(err["calibrated"][1]):.4f} deg; nominal max '
          f'{err["nominal"][0] * 1e3:.3f} mm / {math.degrees(err["nominal"][1]):.3f} deg')


def test_heave_only_is_detected_as_rank_deficient(truth, nominal):
    poses = np.zeros((30, 6))
    poses[:, 2] = np.linspace(-0.1, 0.25, 30)
    rep = calibrate(simulate_measurements(truth, poses), nominal).report
    assert not rep.full_rank and rep.rank == 18
    for leg in rep.legs:
        i = leg.leg
        assert leg.rank == 3
        assert leg.unobservable == [f'B[{i}], T[{i}] moved together along x',
                                    f'B[{i}], T[{i}] moved together along y',
                                    f'B[{i}], T[{i}] moved together along z',
                                    f'T[{i}] turned about the vertical through B[{i}]']
    assert 'unobservable: B[0], T[0] moved together along x' in rep.summary()
    assert rep.condition_number > 1e12


def test_translations_only_leave_the_joint_pairs_unobservable(truth, nominal):
    rng = np.random.default_rng(2)
    poses = np.zeros((40, 6))
    poses[:, :3] = rng.uniform(-1, 1, (40, 3)) * [0.1, 0.1, 0.1]
    rep = calibrate(simulate_measurements(truth, poses), nominal).report
    assert rep.rank == 24
    assert rep.legs[3].unobservable == [f'B[3], T[3] moved together along {a}' for a in 'xyz']


def test_calibrated_parameters_write_and_read_back(noisy, tmp_path):
    _, result = noisy
    path = write_as_built(result.params, tmp_path / 'calibrated.yaml',
                          note=result.report.summary().splitlines())
    assert load_params(path) == result.params
    assert '# calibration: 60 samples' in path.read_text(encoding='utf-8')
    plat = build_platform(load_params(path))
    np.testing.assert_array_equal(plat.base_joints_world, result.theta[:18].reshape(6, 3))
    np.testing.assert_array_equal(plat.top_joints_platform, result.theta[18:36].reshape(6, 3))
    np.testing.assert_array_equal(plat.encoder_offsets_m, result.theta[36:])


def test_too_few_samples_rejected(truth, poses, nominal):
    with pytest.raises(InvalidInputError, match='at least 7 samples'):
        calibrate(simulate_measurements(truth, poses[:6]), nominal)
    with pytest.raises(InvalidInputError, match=r'equal shape \(N, 6\)'):
        CalibrationData(np.zeros((5, 6)), np.zeros((4, 6)))


# ------------------------------------------------------------------------- excitation

@pytest.mark.parametrize('design', ['optimal', 'trajectory'])
def test_excitation_poses_fit_and_excite_every_parameter(nominal_platform, design):
    P = excitation_poses(nominal_platform, 60, margin_m=0.01, design=design)
    assert P.shape == (60, 6)
    assert check_workspace(nominal_platform, P, 0.01).all_in_workspace
    # every DOF moves
    assert (P.max(axis=0) - P.min(axis=0) > [0.05] * 3 + [math.radians(5)] * 3).all()
    J = identification_jacobian(parameter_vector(nominal_platform), CalibrationData(
        np.zeros_like(P), P), nominal_platform.neutral_height_m)
    s = np.linalg.svd(J, compute_uv=False)
    assert s[-1] > (0.1 if design == 'optimal' else 0.04)
    np.testing.assert_array_equal(P, excitation_poses(nominal_platform, 60, design=design))


def test_excitation_trajectory_fits_the_default_platform_with_margin(nominal_platform):
    t = np.linspace(0.0, EXCITATION_PERIOD_S, 6001)
    pose, rate, _ = excitation_trajectory(t)
    assert check_workspace(nominal_platform, pose, 0.010).all_in_workspace
    assert np.abs(rate[:, :3]).max() < 0.5 and np.abs(rate[:, 3:]).max() < math.radians(30)
    # periodic: the period closes on itself
    np.testing.assert_allclose(excitation_trajectory(EXCITATION_PERIOD_S)[0],
                               excitation_trajectory(0.0)[0], atol=1e-12)


def test_excitation_trajectory_derivatives_are_analytic():
    t = np.linspace(0.3, 59.0, 40)
    h = 1e-4
    p, v, a = excitation_trajectory(t)
    pp, pm = excitation_trajectory(t + h)[0], excitation_trajectory(t - h)[0]
    np.testing.assert_allclose(v, (pp - pm) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(a, (pp - 2 * p + pm) / h ** 2, atol=1e-5)


def test_bad_excitation_arguments(nominal_platform):
    with pytest.raises(InvalidInputError, match='at least 7'):
        excitation_poses(nominal_platform, 5)
    with pytest.raises(InvalidInputError, match='is not one of optimal, trajectory'):
        excitation_poses(nominal_platform, 20, design='random')

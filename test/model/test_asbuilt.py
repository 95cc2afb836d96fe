"""As-built platforms (stewart_model.asbuilt): tolerance specs, random draws, the worst case."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stewart_model import build_platform, default_params
from stewart_model.asbuilt import (ToleranceSpec, WORST_CASE_PATTERNS, draw_as_built,
                                   load_tolerance_spec, static_pose_error,
                                   tolerance_spec_from_dict, worst_case_as_built,
                                   worst_case_joint_errors_m, write_as_built)
from stewart_model.dynamics import MODELS, inverse_dynamics
from stewart_model.errors import ParameterError
from stewart_model.params import default_params_path, load_params

FULL = ToleranceSpec(base_joint_mm=3.0, top_joint_mm=(2.0, 2.0, 4.0), payload_com_mm=10.0,
                     joint_friction_percent=20.0, screw_friction_percent=20.0,
                     leg_mass_percent=5.0, encoder_offset_mm=2.0)


@pytest.fixture(scope='module')
def nominal():
    return default_params()


@pytest.fixture(scope='module')
def nominal_platform(nominal):
    return build_platform(nominal)


# ------------------------------------------------------------------------------- spec

def test_example_spec_file_loads():
    spec = load_tolerance_spec(default_params_path().parent / 'tolerances.yaml')
    assert spec.distribution == 'normal'
    assert spec.base_joint_mm == (3.0, 3.0, 3.0) and spec.top_joint_mm == (3.0, 3.0, 3.0)
    assert spec.payload_com_mm == (10.0, 10.0) and spec.encoder_offset_mm == 2.0


def test_spec_scalars_lists_and_round_trip():
    spec = tolerance_spec_from_dict({'base_joint_mm': 2, 'top_joint_mm': [1, 1, 3],
                                     'distribution': 'uniform'})
    assert spec.base_joint_mm == (2.0, 2.0, 2.0) and spec.top_joint_mm == (1.0, 1.0, 3.0)
    assert spec.leg_mass_percent == 0.0
    assert tolerance_spec_from_dict(spec.to_dict()) == spec


@pytest.mark.parametrize('data, match', [
    ({'distribution': 'gauss'}, r"distribution: 'gauss' is not one of normal, uniform"),
    ({'base_joint_mm': [1.0, 2.0]}, r'base_joint_mm: expected one number or a list of 3'),
    ({'encoder_offset_mm': -1.0}, r'encoder_offset_mm: must be finite and >= 0, got -1\.0'),
    ({'top_joint_mm': [1.0, 'a', 1.0]}, r"top_joint_mm\[1\]: expected a number >= 0"),
    ({'joint_mm': 1.0}, r"joint_mm: unknown key; valid keys are \['distribution'"),
])
def test_bad_spec_names_the_key(data, match):
    with pytest.raises(ParameterError, match=match):
        tolerance_spec_from_dict(data)


# ------------------------------------------------------------------------------ draws

def test_draw_is_reproducible_and_loads_back(nominal, tmp_path):
    a = draw_as_built(nominal, FULL, seed=4)
    assert draw_as_built(nominal, FULL, seed=4) == a
    assert draw_as_built(nominal, FULL, seed=5) != a
    path = write_as_built(a, tmp_path / 'asbuilt.yaml', seed=4, spec=FULL)
    text = path.read_text(encoding='utf-8')
    assert '# drawn by stewart_model.asbuilt.draw_as_built, seed 4' in text
    assert '# tolerance spec: distribution=normal, base_joint_mm=[3.0, 3.0, 3.0]' in text
    assert load_params(path) == a
    plat = build_platform(a)
    assert np.abs(plat.encoder_offsets_m).max() > 0.0
    assert isinstance(a.legs.lower.mass_kg, tuple) and isinstance(a.joint_friction.universal_m,
                                                                   tuple)
    assert a.top_assembly.payload.centroid_x_m != 0.0


def test_zero_spec_gives_the_nominal_numbers(nominal, nominal_platform):
    """Parametric -> measured-joint format with zero errors: the same joints, axes, forces."""
    same = build_platform(draw_as_built(nominal, ToleranceSpec(), seed=1))
    np.testing.assert_array_equal(same.base_joints_world, nominal_platform.base_joints_world)
    np.testing.assert_array_equal(same.top_joints_platform, nominal_platform.top_joints_platform)
    np.testing.assert_array_equal(same.ujoint_axes_platform,
                                  nominal_platform.ujoint_axes_platform)
    pose = np.array([0.02, -0.01, 0.1, 0.05, 0.03, -0.04])
    twist = np.array([0.1, 0.0, 0.2, 0.1, -0.2, 0.1])
    for model in MODELS:
        np.testing.assert_array_equal(
            inverse_dynamics(same, pose, twist, twist, model).axial_force_n,
            inverse_dynamics(nominal_platform, pose, twist, twist, model).axial_force_n)


def test_drawn_errors_have_the_specified_spread(nominal, nominal_platform):
    draws = [build_platform(draw_as_built(nominal, FULL, seed=s)) for s in range(150)]
    dB = np.array([p.base_joints_world - nominal_platform.base_joints_world for p in draws])
    dT = np.array([p.top_joints_platform - nominal_platform.top_joints_platform for p in draws])
    off = np.array([p.encoder_offsets_m for p in draws])
    mass = np.array([p.per_leg.lower_mass_kg for p in draws]) / 16.0 - 1.0
    mu = np.array([p.per_leg.screw_friction_coefficient for p in draws]) / 0.005 - 1.0
    # 900 samples each (150 draws x 6 legs): the sample std is within ~5 % (3 sigma: 7 %)
    for values, std in ((dB, 3e-3), (dT[..., :2], 2e-3), (dT[..., 2], 4e-3), (off, 2e-3),
                        (mass, 0.05), (mu, 0.20)):
        assert np.std(values) == pytest.approx(std, rel=0.08)
        assert abs(np.mean(values)) < 0.15 * std
    # inertias scale with their mass
    p = draws[0]
    np.testing.assert_allclose(p.per_leg.lower_inertia_transverse_kg_m2 / p.per_leg.lower_mass_kg,
                               0.75 ** 2 / 12.0, rtol=1e-14)


def test_uniform_errors_stay_inside_the_band(nominal, nominal_platform):
    spec = ToleranceSpec(distribution='uniform', base_joint_mm=1.0, encoder_offset_mm=0.5)
    for seed in range(20):
        p = build_platform(draw_as_built(nominal, spec, seed))
        dB = p.base_joints_world - nominal_platform.base_joints_world
        assert np.abs(dB).max() <= 1e-3 and np.abs(p.encoder_offsets_m).max() <= 0.5e-3
        np.testing.assert_array_equal(p.top_joints_platform, nominal_platform.top_joints_platform)


def test_common_random_numbers_across_specs(nominal):
    """Changing one tolerance leaves the errors drawn for the others unchanged."""
    a = build_platform(draw_as_built(nominal, FULL, seed=9))
    b = build_platform(draw_as_built(nominal, ToleranceSpec(**{**FULL.to_dict(),
                                                               'leg_mass_percent': 0.0}), 9))
    np.testing.assert_array_equal(a.base_joints_world, b.base_joints_world)
    np.testing.assert_array_equal(a.encoder_offsets_m, b.encoder_offsets_m)
    np.testing.assert_array_equal(b.per_leg.lower_mass_kg, np.full(6, 16.0))


# ------------------------------------------------------------------------- worst case

def test_static_pose_error_is_zero_for_the_model_itself(nominal_platform):
    P = np.array([[0.0, 0.0, 0.3, 0.0, 0.0, 0.0], [0.01, 0.02, 0.1, 0.1, -0.05, 0.2]])
    np.testing.assert_allclose(static_pose_error(nominal_platform, nominal_platform, P), 0.0,
                               atol=1e-12)


def test_encoder_offsets_enter_the_static_pose_error(nominal):
    spec = ToleranceSpec(encoder_offset_mm=2.0)
    true = build_platform(draw_as_built(nominal, spec, seed=3))
    nominal_platform = build_platform(nominal)
    P = np.array([0.0, 0.0, 0.1, 0.0, 0.0, 0.0])
    assert np.abs(static_pose_error(true, nominal_platform, P)).max() > 1e-4
    # a controller that knows the offsets (a calibrated model) sees none of it
    np.testing.assert_allclose(static_pose_error(true, true, P), 0.0, atol=1e-12)


def test_worst_case_pattern_reproduces_the_measured_coupled_surge(nominal, nominal_platform):
    """5.3 mm on every joint -> 2.51 % coupled surge under +300 mm heave (issue #12)."""
    true = build_platform(worst_case_as_built(nominal, 5.3))
    P = np.zeros((31, 6))
    P[:, 2] = np.linspace(0.0, 0.30, 31)
    e = static_pose_error(true, nominal_platform, P)
    coupled = np.abs(e[:, 0] - e[0, 0]).max() / 0.30
    assert coupled == pytest.approx(0.0251, abs=0.0005)
    # the pattern: every joint 5.3 mm off, mostly in height, the signs alternating
    dB, dT = worst_case_joint_errors_m(nominal_platform, 5.3)
    for d in (dB, dT):
        np.testing.assert_allclose(np.linalg.norm(d, axis=1), 5.3e-3, rtol=1e-12)
        assert (np.abs(d[:, 2]) > 0.98 * 5.3e-3).all()
    np.testing.assert_array_equal(np.sign(dB[:, 2]), [1, 1, -1, 1, 1, -1])
    np.testing.assert_array_equal(np.sign(dT[:, 2]), -np.sign(dB[:, 2]))
    # it is the worst case: random patterns of the same size couple less
    base = nominal_platform
    for seed in range(5):
        rng = np.random.default_rng(seed)
        d = rng.normal(size=(12, 3))
        d *= 5.3e-3 / np.linalg.norm(d, axis=1)[:, None]
        from stewart_model.asbuilt import with_measured_joints
        rand = build_platform(with_measured_joints(nominal, base.base_joints_world + d[:6],
                                                   base.top_joints_platform + d[6:]))
        er = static_pose_error(rand, base, P[[0, -1]])
        assert abs(er[1, 0] - er[0, 0]) / 0.30 < coupled
    print(f'\n[as-built] worst case 5.3 mm: coupled surge {coupled * 100:.3f} % of 300 mm heave '
          f'(static surge offset {e[0, 0] * 1e3:.2f} mm at neutral)')


def test_worst_case_patterns_by_name(nominal, nominal_platform):
    assert set(WORST_CASE_PATTERNS) == {'surge_under_heave', 'sway_under_roll'}
    true = build_platform(worst_case_as_built(nominal, 5.3, 'sway_under_roll'))
    P = np.zeros((2, 6))
    P[1, 3] = math.radians(13.0)
    e = static_pose_error(true, nominal_platform, P)
    assert abs(e[1, 1] - e[0, 1]) > 3e-3
    with pytest.raises(ParameterError, match="pattern: 'surge' is not one of"):
        worst_case_as_built(nominal, 5.3, 'surge')
    # linear in the amplitude for small errors
    small = build_platform(worst_case_as_built(nominal, 0.5))
    big = build_platform(worst_case_as_built(nominal, 1.0))
    Q = np.zeros((2, 6))
    Q[1, 2] = 0.3
    es, eb = (static_pose_error(p, nominal_platform, Q) for p in (small, big))
    assert (eb[1, 0] - eb[0, 0]) == pytest.approx(2 * (es[1, 0] - es[0, 0]), rel=0.02)

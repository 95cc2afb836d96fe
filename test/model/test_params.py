"""Parameter loading and validation (stewart_model.params)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from stewart_model import (ParameterError, build_platform, check_workspace, default_params_path,
                           load_params, params_from_dict, params_to_dict)


def test_default_file_exists_and_loads(params):
    assert default_params_path().is_file()
    assert params.geometry.base_radius_m == 1.0
    assert params.actuator.screw_lead_m == pytest.approx(0.010)
    assert params.gravity_m_s2 == pytest.approx(9.81)


def test_slender_rod_defaults(params):
    lo, up = params.legs.lower, params.legs.upper
    assert lo.com_from_base_joint_m == pytest.approx(lo.length_m / 2)
    assert lo.inertia_transverse_kg_m2 == pytest.approx(lo.mass_kg * lo.length_m ** 2 / 12)
    assert up.com_from_top_joint_m == pytest.approx(up.length_m / 2)
    assert up.inertia_axial_kg_m2 == 0.0


def test_round_trip_dict(params):
    again = params_from_dict(params_to_dict(params))
    assert again == params


@pytest.mark.parametrize('path, value, match', [
    (('geometry', 'base_radius_m'), -1.0, r'geometry\.base_radius_m: must be > 0'),
    (('geometry', 'top_radius_m'), float('nan'), r'geometry\.top_radius_m: must be finite'),
    (('stroke', 'max_actuated_length_m'), 'long',
     r'stroke\.max_actuated_length_m: expected a number'),
    (('actuator', 'screw_lead_m'), 0.0, r'actuator\.screw_lead_m: must be > 0'),
    (('actuator', 'rotor_inertia_kg_m2'), -1e-4, r'actuator\.rotor_inertia_kg_m2: must be >= 0'),
    (('joint_friction', 'spherical_m'), -0.1, r'joint_friction\.spherical_m: must be >= 0'),
    (('top_assembly', 'payload', 'mass_kg'), float('inf'), r'payload\.mass_kg: must be finite'),
])
def test_bad_values_name_field(fresh_dict, path, value, match):
    node = fresh_dict
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    with pytest.raises(ParameterError, match=match):
        params_from_dict(fresh_dict)


@pytest.mark.parametrize('field', ['rotor_inertia_kg_m2', 'screw_inertia_kg_m2',
                                   'screw_friction_coefficient'])
def test_zero_allowed_independently(fresh_dict, field):
    fresh_dict['actuator'][field] = 0.0
    assert getattr(params_from_dict(fresh_dict).actuator, field) == 0.0


def test_zero_joint_friction_allowed(fresh_dict):
    fresh_dict['joint_friction']['spherical_m'] = 0.0
    fresh_dict['joint_friction']['universal_m'] = 0.0
    p = params_from_dict(fresh_dict)
    assert p.joint_friction.spherical_m == 0.0 and p.joint_friction.universal_m == 0.0


def test_missing_field(fresh_dict):
    del fresh_dict['geometry']['neutral_height_m']
    with pytest.raises(ParameterError, match=r'geometry\.neutral_height_m: missing'):
        params_from_dict(fresh_dict)


def test_missing_group(fresh_dict):
    del fresh_dict['control']
    with pytest.raises(ParameterError, match=r'^control: missing'):
        params_from_dict(fresh_dict)


def test_unknown_key(fresh_dict):
    fresh_dict['actuator']['screw_leed_m'] = 0.01
    with pytest.raises(ParameterError, match=r'actuator\.screw_leed_m: unknown key'):
        params_from_dict(fresh_dict)


def test_unknown_top_level_key(fresh_dict):
    fresh_dict['extra'] = 1
    with pytest.raises(ParameterError, match=r'extra: unknown key'):
        params_from_dict(fresh_dict)


def test_stroke_min_ge_max(fresh_dict):
    fresh_dict['stroke']['min_actuated_length_m'] = 1.4
    fresh_dict['stroke']['max_actuated_length_m'] = 1.3
    with pytest.raises(ParameterError, match=r'stroke\.min_actuated_length_m: must be <'):
        params_from_dict(fresh_dict)


def test_neutral_outside_stroke(fresh_dict):
    fresh_dict['stroke']['min_actuated_length_m'] = 1.1
    fresh_dict['stroke']['max_actuated_length_m'] = 1.4
    with pytest.raises(ParameterError, match=r'neutral actuated length of leg 0'):
        params_from_dict(fresh_dict)


def test_stub_longer_than_leg(fresh_dict):
    fresh_dict['geometry']['base_stub_m'] = 1.0
    fresh_dict['geometry']['top_stub_m'] = 0.5
    with pytest.raises(ParameterError, match=r'base_stub_m \+ geometry\.top_stub_m'):
        params_from_dict(fresh_dict)


def test_stroke_vs_upper_leg(fresh_dict):
    fresh_dict['legs']['upper']['length_m'] = 0.9
    with pytest.raises(ParameterError, match=r'must exceed legs\.upper\.length_m'):
        params_from_dict(fresh_dict)


def test_com_outside_leg(fresh_dict):
    fresh_dict['legs']['lower']['com_from_base_joint_m'] = 2.0
    with pytest.raises(ParameterError, match=r'legs\.lower\.com_from_base_joint_m'):
        params_from_dict(fresh_dict)


def test_measured_joints_need_both(fresh_dict, platform):
    fresh_dict['geometry']['base_joints_in_world_m'] = platform.base_joints_world.tolist()
    with pytest.raises(ParameterError, match='give both'):
        params_from_dict(fresh_dict)


def test_measured_joints_reproduce_parametric(fresh_dict, platform):
    fresh_dict['geometry']['base_joints_in_world_m'] = platform.base_joints_world.tolist()
    fresh_dict['geometry']['top_joints_in_platform_m'] = platform.top_joints_platform.tolist()
    del fresh_dict['geometry']['base_stub_m']
    del fresh_dict['geometry']['top_stub_m']
    measured = build_platform(params_from_dict(fresh_dict))
    assert measured.base_stub_ends_world is None
    np.testing.assert_allclose(measured.neutral_lengths_m, platform.neutral_lengths_m, rtol=1e-12)
    np.testing.assert_allclose(measured.ujoint_axes_platform, platform.ujoint_axes_platform,
                               atol=1e-12)


def test_measured_joints_bad_shape(fresh_dict):
    fresh_dict['geometry']['base_joints_in_world_m'] = [[0.0, 0.0, 0.0]] * 5
    fresh_dict['geometry']['top_joints_in_platform_m'] = [[0.0, 0.0, 0.0]] * 6
    with pytest.raises(ParameterError, match=r'base_joints_in_world_m: expected a list of 6'):
        params_from_dict(fresh_dict)


def test_ujoint_axis_along_leg_rejected(fresh_dict, platform):
    n0 = platform.top_joints_platform + [0, 0, platform.neutral_height_m] \
        - platform.base_joints_world
    fresh_dict['geometry']['ujoint_platform_axes_in_platform'] = n0.tolist()
    with pytest.raises(ParameterError, match=r'ujoint_platform_axes_in_platform\[0\]'):
        params_from_dict(fresh_dict)


def test_inertia_override(fresh_dict):
    fresh_dict['top_assembly']['inertia_override'] = {
        'mass_kg': 700.0, 'com_in_platform_m': [0.0, 0.0, 0.25],
        'inertia_about_com_kg_m2': [[100.0, 0, 0], [0, 100.0, 0], [0, 0, 150.0]]}
    pf = build_platform(params_from_dict(fresh_dict))
    assert pf.mass_kg == 700.0
    np.testing.assert_allclose(pf.inertia_p_platform[0, 0], 100.0 + 700.0 * 0.25 ** 2)


def test_inertia_override_not_psd(fresh_dict):
    fresh_dict['top_assembly']['inertia_override'] = {
        'mass_kg': 700.0, 'com_in_platform_m': [0.0, 0.0, 0.25],
        'inertia_about_com_kg_m2': [[-1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]}
    with pytest.raises(ParameterError, match='positive semi-definite'):
        params_from_dict(fresh_dict)


def test_load_params_names_file(tmp_path, params_dict):
    bad = dict(params_dict)
    bad['gravity_m_s2'] = -9.81
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(bad))
    with pytest.raises(ParameterError, match=r'bad\.yaml: gravity_m_s2: must be >= 0'):
        load_params(path)


def test_load_params_missing_file(tmp_path):
    with pytest.raises(ParameterError, match='Could not read parameter file'):
        load_params(tmp_path / 'nope.yaml')


def _heave_demand(t_s):
    """+300 mm raised cosine over 2 s, hold, return (paper section 5 / PARAMETERS.md)."""
    z = np.where(t_s < 2.0, 0.15 * (1 - np.cos(np.pi * t_s / 2.0)),
                 np.where(t_s < 4.0, 0.3,
                          0.15 * (1 + np.cos(np.pi * np.clip(t_s - 4.0, 0, 2) / 2.0))))
    pose = np.zeros((len(t_s), 6))
    pose[:, 2] = z
    return pose


def _roll_demand(t_s, freq_hz=0.25):
    pose = np.zeros((len(t_s), 6))
    pose[:, 3] = math.radians(13.0) * np.sin(2 * np.pi * freq_hz * t_s)
    return pose


@pytest.mark.parametrize('demand', ['heave', 'roll'])
def test_paper_demands_keep_50mm_margin(platform, demand):
    t = np.linspace(0.0, 8.0, 4001)
    pose = _heave_demand(t) if demand == 'heave' else _roll_demand(t)
    rep = check_workspace(platform, pose, margin_m=0.050)
    assert rep.all_in_workspace, (demand, rep.first_violation, rep.min_margin_m)
    assert rep.min_margin_m >= 0.050


def test_heave_demand_peaks_at_300mm():
    t = np.linspace(0.0, 8.0, 4001)
    assert _heave_demand(t)[:, 2].max() == pytest.approx(0.3)

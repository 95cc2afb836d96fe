"""Shared fixtures of the dynamics tests: platform parameters and demand trajectories.

The default parameter file is used when it exists; otherwise an in-test copy of
the values in PARAMETERS.md, so these tests do not depend on file layout.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from stewart_model.geometry import build_platform
from stewart_model.params import default_params_path, load_params, params_from_dict

__all__ = ['PARAMS_DICT', 'make_platform', 'heave_demand', 'roll_demand', 'smooth_demand']

PARAMS_DICT = {
    'geometry': {'base_radius_m': 1.0, 'top_radius_m': 0.7, 'half_pair_angle_deg': 10.0,
                 'neutral_height_m': 1.0, 'base_stub_m': 0.10, 'top_stub_m': 0.08},
    'stroke': {'min_actuated_length_m': 0.83, 'max_actuated_length_m': 1.33},
    'top_assembly': {
        'disc': {'density_kg_m3': 2700.0, 'thickness_m': 0.02},
        'frame': {'density_kg_m3': 7850.0, 'thickness_m': 0.05, 'width_m': 0.12},
        'payload': {'mass_kg': 500.0, 'size_x_m': 1.0, 'size_y_m': 1.0, 'size_z_m': 0.8,
                    'centroid_height_m': 0.46}},
    'legs': {'lower': {'mass_kg': 16.0, 'length_m': 0.75},
             'upper': {'mass_kg': 6.0, 'length_m': 0.75}},
    'joint_friction': {'spherical_m': 0.0025, 'universal_m': 0.0020,
                       'regularisation_velocity_rad_s': 0.01},
    'actuator': {'screw_lead_m': 0.010, 'screw_radius_m': 0.016,
                 'screw_friction_coefficient': 0.005, 'torque_constant_nm_per_a': 1.0,
                 'rotor_inertia_kg_m2': 4.0e-4, 'screw_inertia_kg_m2': 5.5e-4,
                 'current_limit_a': 30.0, 'regularisation_velocity_m_s': 1.0e-3},
    'control': {'kp_a_per_m': 870.0, 'ki_a_per_m_s': 2700.0, 'kd_a_s_per_m': 44.0,
                'rate_hz': 1000.0},
    'gravity_m_s2': 9.81,
}


def as_built_spec():
    """Tolerances of the as-built draws the batch tests step (each plant its own platform)."""
    from stewart_model.asbuilt import ToleranceSpec
    return ToleranceSpec(base_joint_mm=3.0, top_joint_mm=(2.0, 2.0, 4.0), payload_com_mm=10.0,
                         joint_friction_percent=20.0, screw_friction_percent=20.0,
                         leg_mass_percent=5.0, encoder_offset_mm=2.0)


def make_platform(**overrides):
    """Platform from the default file (or PARAMS_DICT), with dotted-path overrides.

    ``make_platform(**{'legs.lower.mass_kg': 0.0})`` sets one field.
    """
    path = default_params_path()
    if path.is_file():
        from stewart_model.params import params_to_dict
        data = params_to_dict(load_params(path))
    else:
        data = copy.deepcopy(PARAMS_DICT)
    for dotted, value in overrides.items():
        node = data
        keys = dotted.split('.')
        for k in keys[:-1]:
            node = node[k]
        node[keys[-1]] = value
    return build_platform(params_from_dict(data))


def heave_demand(t_s):
    """Paper heave demand: raised cosine 0 -> +0.30 m over 2 s; pose, twist, accel."""
    t = np.asarray(t_s, float)
    T, A = 2.0, 0.30
    tc = np.clip(t, 0.0, T)
    inside = (t >= 0.0) & (t <= T)
    pose = np.zeros(t.shape + (6,))
    twist = np.zeros_like(pose)
    accel = np.zeros_like(pose)
    pose[..., 2] = A / 2 * (1 - np.cos(math.pi * tc / T))
    twist[..., 2] = np.where(inside, A / 2 * math.pi / T * np.sin(math.pi * tc / T), 0.0)
    accel[..., 2] = np.where(inside, A / 2 * (math.pi / T) ** 2 * np.cos(math.pi * tc / T), 0.0)
    return pose, twist, accel


def roll_demand(t_s, amplitude_deg=13.0, freq_hz=0.25):
    """Paper roll demand ``13 deg sin(2 pi 0.25 t)``; pose, twist, accel (omega = roll')."""
    t = np.asarray(t_s, float)
    a, w = math.radians(amplitude_deg), 2 * math.pi * freq_hz
    pose = np.zeros(t.shape + (6,))
    twist = np.zeros_like(pose)
    accel = np.zeros_like(pose)
    pose[..., 3] = a * np.sin(w * t)
    twist[..., 3] = a * w * np.cos(w * t)     # pure roll: omega_x = roll rate
    accel[..., 3] = -a * w * w * np.sin(w * t)
    return pose, twist, accel


def smooth_demand(t_s):
    """Return a smooth 6-DOF trajectory exercising all axes; pose, twist, accel (world)."""
    from stewart_model.kinematics import pose_accels_to_accel, pose_rates_to_twist
    t = np.asarray(t_s, float)[..., None]
    amp = np.array([0.05, -0.04, 0.08, 0.06, -0.05, 0.08])
    om = np.array([1.3, 1.7, 2.1, 1.9, 1.1, 2.3])
    ph = np.array([0.3, 1.1, 0.0, 0.7, 2.0, 0.4])
    pose = amp * np.sin(om * t + ph)
    rates = amp * om * np.cos(om * t + ph)
    acc = -amp * om ** 2 * np.sin(om * t + ph)
    return pose, pose_rates_to_twist(pose, rates), pose_accels_to_accel(pose, rates, acc)

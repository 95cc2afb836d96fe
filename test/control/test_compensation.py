"""Coupling compensation: the sway coupled into a pure roll demand shrinks when it is on."""
from __future__ import annotations

import math

import numpy as np
import pytest

from support.simple_plant import SimplePlant
from stewart_control.controller import Controller, ControllerConfig, Demand, LegMeasurement
from stewart_model import build_platform, params_from_dict, params_to_dict
from stewart_model.kinematics import pose_accels_to_accel, pose_rates_to_twist

DT_S = 1.0e-3
AMPLITUDE_RAD = math.radians(13.0)
OMEGA_RAD_S = 2.0 * math.pi * 0.25


def _roll(t_s):
    """13 deg sin(2 pi 0.25 t) roll (paper section 5), started at t = 0 with its velocity."""
    q, r, a = np.zeros(6), np.zeros(6), np.zeros(6)
    if t_s > 0.0:
        q[3] = AMPLITUDE_RAD * math.sin(OMEGA_RAD_S * t_s)
        r[3] = AMPLITUDE_RAD * OMEGA_RAD_S * math.cos(OMEGA_RAD_S * t_s)
        a[3] = -AMPLITUDE_RAD * OMEGA_RAD_S ** 2 * math.sin(OMEGA_RAD_S * t_s)
    return q, pose_rates_to_twist(q, r), pose_accels_to_accel(q, r, a)


@pytest.fixture(scope='module')
def heavier_plant_platform(params):
    """Return a plant carrying 650 kg where the controller's model assumes 500 kg."""
    d = params_to_dict(params)
    d['top_assembly']['payload']['mass_kg'] = 650.0
    return build_platform(params_from_dict(d))


def _run(platform, plant_platform, params, compensation, steps=1800, start_s=0.3, **kw):
    plant = SimplePlant(plant_platform)
    ctrl = Controller(platform, ControllerConfig.from_params(
        params, feedforward_model='rigid', coupling_compensation=compensation, **kw))
    errors, corrections = [], []
    for k in range(steps):
        t = k * DT_S
        q, v, a = _roll(t - start_s)
        length, rate, force = plant.legs()
        cmd = ctrl.step(t, Demand(q, v, a), LegMeasurement(length, rate, force))
        plant.step(cmd.total_a, DT_S)
        if t > start_s:
            errors.append(plant.pose - q)
            corrections.append(cmd.pose_correction)
    return np.array(errors), np.array(corrections), ctrl


def test_compensation_reduces_the_coupled_sway(platform, heavier_plant_platform, params):
    off, corr_off, ctrl_off = _run(platform, heavier_plant_platform, params, False)
    on, corr_on, ctrl_on = _run(platform, heavier_plant_platform, params, True)
    sway_off, sway_on = np.abs(off[:, 1]).max(), np.abs(on[:, 1]).max()
    assert sway_off > 1e-4                      # there is a coupled sway to remove (> 0.1 mm)
    assert sway_on < 0.35 * sway_off            # measured ~0.2x with the default gains
    # The other undemanded DOFs improve too; the demanded roll is left to the leg loops.
    for dof in (0, 2, 4, 5):
        assert np.abs(on[:, dof]).max() < np.abs(off[:, dof]).max()
    assert np.abs(on[:, 3]).max() == pytest.approx(np.abs(off[:, 3]).max(), rel=0.1)
    np.testing.assert_array_equal(corr_off, 0.0)
    assert np.all(corr_on[:, 3] == 0.0)         # roll is demanded: never corrected
    assert np.abs(corr_on[:, 1]).max() > 0.0
    assert ctrl_on.demanded_dofs == ('roll',)
    assert ctrl_on.saturation_events == 0 and ctrl_off.saturation_events == 0


def test_all_dofs_option_also_corrects_the_demanded_dof(platform, heavier_plant_platform,
                                                        params):
    _, corr, _ = _run(platform, heavier_plant_platform, params, True, steps=600,
                      compensation_dofs='all')
    assert np.abs(corr[:, 3]).max() > 0.0


def test_switching_compensation_off_clears_its_state(platform, heavier_plant_platform, params):
    plant = SimplePlant(heavier_plant_platform)
    ctrl = Controller(platform, ControllerConfig.from_params(
        params, feedforward_model='rigid', coupling_compensation=True))
    for k in range(300):   # the heavier plant sags in z (undemanded): the compensation acts
        length, rate, force = plant.legs()
        cmd = ctrl.step(k * DT_S, Demand(np.zeros(6)), LegMeasurement(length, rate, force))
        plant.step(cmd.total_a, DT_S)
    assert cmd.coupling_compensation and np.abs(cmd.length_correction_m).max() > 0.0
    ctrl.reconfigure(coupling_compensation=False)
    length, rate, force = plant.legs()
    cmd = ctrl.step(300 * DT_S, Demand(np.zeros(6)), LegMeasurement(length, rate, force))
    assert not cmd.coupling_compensation
    np.testing.assert_array_equal(cmd.length_correction_m, 0.0)
    np.testing.assert_array_equal(cmd.compensated_dofs, False)


@pytest.mark.parametrize('offset_dof, quiet_dof', [(5, 'pitch'), (4, 'yaw')])
def test_a_pure_roll_at_an_angle_offset_demands_only_roll(platform, params, offset_dof,
                                                          quiet_dof):
    """A roll at a 2 deg yaw (pitch) offset leaves pitch (yaw) undemanded and compensated.

    The rate test is on the Euler-angle rates (docs/CONTROLLER.md): at a yaw offset the
    world angular velocity of a pure roll has a y component (sin 2 deg of the roll rate,
    above the threshold), which marked pitch demanded before (#27).
    """
    offset = np.zeros(6)
    offset[offset_dof] = math.radians(2.0)
    ctrl = Controller(platform, ControllerConfig.from_params(params, coupling_compensation=True))
    for k in range(1000):
        t = k * DT_S
        q, rates, accels = np.zeros(6), np.zeros(6), np.zeros(6)
        q[3] = AMPLITUDE_RAD * math.sin(OMEGA_RAD_S * t)
        rates[3] = AMPLITUDE_RAD * OMEGA_RAD_S * math.cos(OMEGA_RAD_S * t)
        accels[3] = -AMPLITUDE_RAD * OMEGA_RAD_S ** 2 * math.sin(OMEGA_RAD_S * t)
        q = q + offset
        twist = pose_rates_to_twist(q, rates)
        if k == 0:
            # the world angular velocity has a component the threshold would see
            assert np.abs(twist[[4, 5]]).max() > 10.0 * ctrl.config.demanded_threshold_rad
        legs = LegMeasurement(*inverse_kinematics_legs(platform, 0.999 * q + 0.001 * offset,
                                                       twist))
        cmd = ctrl.step(t, Demand(q, twist, pose_accels_to_accel(q, rates, accels)), legs)
    assert ctrl.demanded_dofs == ('roll',)
    names = ('x', 'y', 'z', 'roll', 'pitch', 'yaw')
    assert cmd.compensated_dofs[names.index(quiet_dof)]
    assert not cmd.compensated_dofs[3]


def inverse_kinematics_legs(platform, pose, twist):
    """Leg lengths, rates and zero forces of a pose and twist."""
    from stewart_model.kinematics import inverse_kinematics
    kin = inverse_kinematics(platform, pose, twist)
    return kin.lengths_m, kin.length_rates_m_s, np.zeros(6)

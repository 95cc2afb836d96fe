"""Tests of the ball-screw actuator law (paper eqs 34-37), stewart_model.actuator."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stewart_model import actuator as act
from stewart_model.errors import InvalidInputError, ParameterError
from stewart_model.params import ActuatorParams

ACT = ActuatorParams(screw_lead_m=0.010, screw_radius_m=0.016, screw_friction_coefficient=0.005,
                     torque_constant_nm_per_a=1.0, rotor_inertia_kg_m2=4.0e-4,
                     screw_inertia_kg_m2=5.5e-4, current_limit_a=30.0,
                     regularisation_velocity_m_s=1e-3)

forces = st.floats(-2e4, 2e4, allow_nan=False)
speeds = st.floats(-1.0, 1.0, allow_nan=False)
accels = st.floats(-5.0, 5.0, allow_nan=False)


def test_reflected_inertia_value():
    expected = (4.0e-4 + 5.5e-4) * (2 * math.pi / 0.010) ** 2
    assert act.reflected_inertia_kg(ACT) == pytest.approx(expected, rel=1e-12)
    assert 370.0 < act.reflected_inertia_kg(ACT) < 380.0  # PARAMETERS.md: about 375 kg


def test_frictionless_static_torque_is_force_times_lead_over_2pi():
    a = dataclasses.replace(ACT, screw_friction_coefficient=0.0)
    torque = act.motor_torque_nm(a, 1500.0, 0.2)
    assert torque == pytest.approx(1500.0 * 0.010 / (2 * math.pi), rel=1e-12)


def test_inertia_term_uses_total_inertia():
    torque = act.motor_torque_nm(ACT, 0.0, 0.0, 2.0)
    assert torque == pytest.approx((4.0e-4 + 5.5e-4) * 2 * math.pi / 0.010 * 2.0, rel=1e-12)
    spin = act.motor_torque_nm(ACT, 0.0, 0.0, 0.0, spin_accel_rad_s2=3.0)
    assert spin == pytest.approx((4.0e-4 + 5.5e-4) * 3.0, rel=1e-12)


def test_driving_needs_more_and_backdriving_less_torque_than_frictionless():
    ideal = 1000.0 * 0.010 / (2 * math.pi)
    assert act.motor_torque_nm(ACT, 1000.0, 0.1) > ideal  # motor drives the load
    assert act.motor_torque_nm(ACT, 1000.0, -0.1) < ideal  # load back-drives the screw


def test_paper_sign_of_velocity_would_create_energy_when_backdriven():
    # Deviation D-A1: with sgn(v) (eq 35 as printed) a back-driven screw (F v < 0)
    # would deliver more power to the motor than it receives: negative loss.
    force, vel = -1000.0, 0.1
    lam, phi = act.lead_angle_rad(ACT), act.friction_angle_rad(ACT)
    torque_paper = force * ACT.screw_radius_m * math.tan(lam + math.copysign(phi, vel))
    loss_paper = torque_paper * 2 * math.pi / ACT.screw_lead_m * vel - force * vel
    assert loss_paper < 0.0
    assert act.screw_power_loss_w(ACT, force, vel) > 0.0


def test_current_saturation_flag():
    demand = act.motor_current(ACT, np.array([1000.0, 1e6, -1e6]), np.zeros(3))
    np.testing.assert_array_equal(demand.saturated, [False, True, True])
    np.testing.assert_allclose(demand.current_limited_a[1:], [30.0, -30.0])
    np.testing.assert_allclose(demand.current_a, demand.torque_nm / 1.0)


@settings(max_examples=300, deadline=None)
@given(forces, speeds, accels, st.floats(-50, 50))
def test_round_trip_force_current_force(force, vel, acc, spin):
    demand = act.motor_current(ACT, force, vel, acc, spin)
    back = act.axial_force_from_current_n(ACT, demand.current_a, vel, acc, spin)
    np.testing.assert_allclose(back, force, rtol=1e-10, atol=1e-8)


@settings(max_examples=300, deadline=None)
@given(forces, speeds, st.floats(0.0, 0.05))
def test_dissipated_power_is_nonnegative(force, vel, mu):
    a = dataclasses.replace(ACT, screw_friction_coefficient=mu)
    assert act.screw_power_loss_w(a, force, vel) >= -1e-9 * (1 + abs(force * vel))


@settings(max_examples=200, deadline=None)
@given(forces, speeds)
def test_motor_power_covers_load_when_driving(force, vel):
    # Steady motion: shaft power T_m theta' >= load power F v (friction dissipates).
    torque = act.motor_torque_nm(ACT, force, vel)
    shaft_w = torque * 2 * math.pi / ACT.screw_lead_m * vel
    assert shaft_w - force * vel >= -1e-9 * (1 + abs(force * vel))


def test_self_locking_screw_rejected_in_forward_direction():
    a = dataclasses.replace(ACT, screw_friction_coefficient=0.2)  # phi > lambda
    with pytest.raises(ParameterError, match='self-locking'):
        act.axial_force_from_current_n(a, 1.0, 0.0)


def test_nan_rejected():
    with pytest.raises(InvalidInputError, match='force_n'):
        act.motor_torque_nm(ACT, float('nan'), 0.0)


def test_vectorised_shapes():
    f = np.full((4, 6), 1500.0)
    v = np.linspace(-0.2, 0.2, 24).reshape(4, 6)
    assert act.motor_current(ACT, f, v, 0.0).current_a.shape == (4, 6)

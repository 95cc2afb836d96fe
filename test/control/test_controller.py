"""Controller core: feedforward models, feedback, saturation, bad input, configuration."""
from __future__ import annotations

import math

import numpy as np
import pytest

from stewart_control.controller import (FEEDFORWARD_MODELS, Controller, ControllerConfig,
                                        Demand, LegMeasurement)
from stewart_model.actuator import motor_current
from stewart_model.dynamics import inverse_dynamics
from stewart_model.errors import ParameterError
from stewart_model.kinematics import inverse_kinematics

POSE = np.array([0.01, -0.02, 0.1, 0.05, -0.03, 0.02])
TWIST = np.array([0.02, 0.01, 0.2, 0.1, 0.05, -0.02])
ACCEL = np.array([0.1, -0.2, 0.3, 0.4, -0.1, 0.2])


def _legs_at(platform, pose, twist=np.zeros(6), offset_m=0.0):
    kin = inverse_kinematics(platform, pose, twist)
    return LegMeasurement(kin.lengths_m + offset_m, kin.length_rates_m_s, np.zeros(6))


def _ctrl(platform, params, **kw):
    return Controller(platform, ControllerConfig.from_params(params, **kw))


def test_defaults_come_from_the_platform_file(params, platform):
    c = Controller(platform).config
    assert (c.kp_a_per_m, c.ki_a_per_m_s, c.kd_a_s_per_m) == (
        params.control.kp_a_per_m, params.control.ki_a_per_m_s, params.control.kd_a_s_per_m)
    assert c.nominal_dt_s == pytest.approx(1.0 / params.control.rate_hz)
    assert c.feedforward_model == 'enhanced'


def test_none_model_gives_zero_feedforward(params, platform):
    cmd = _ctrl(platform, params, feedforward_model='none').step(
        0.0, Demand(POSE, TWIST, ACCEL), _legs_at(platform, POSE, TWIST))
    np.testing.assert_array_equal(cmd.feedforward_a, np.zeros(6))
    np.testing.assert_array_equal(cmd.demanded_force_n, np.zeros(6))


@pytest.mark.parametrize('model', [m for m in FEEDFORWARD_MODELS if m != 'none'])
def test_feedforward_is_the_model_force_through_the_actuator(params, platform, model):
    cmd = _ctrl(platform, params, feedforward_model=model).step(
        0.0, Demand(POSE, TWIST, ACCEL), _legs_at(platform, POSE, TWIST))
    force = inverse_dynamics(platform, POSE, TWIST, ACCEL, model=model).axial_force_n
    kin = inverse_kinematics(platform, POSE, TWIST, ACCEL)
    current = motor_current(platform, force, kin.length_rates_m_s, kin.length_accels_m_s2,
                            kin.leg_spin_accels_rad_s2).current_a
    np.testing.assert_allclose(cmd.demanded_force_n, force, rtol=1e-12)
    np.testing.assert_allclose(cmd.feedforward_a, current, rtol=1e-12)
    # Legs exactly on the demand: no feedback on the first step.
    np.testing.assert_allclose(cmd.feedback_a, 0.0, atol=1e-9)
    np.testing.assert_allclose(cmd.demanded_length_m, kin.lengths_m, rtol=1e-14)
    np.testing.assert_allclose(cmd.demanded_velocity_m_s, kin.length_rates_m_s, rtol=1e-14)


def test_models_differ_the_way_the_model_says(params, platform):
    """Enhanced adds leg inertia/weight and joint friction to rigid: heavier at rest."""
    ff = {}
    for model in FEEDFORWARD_MODELS:
        ff[model] = _ctrl(platform, params, feedforward_model=model).step(
            0.0, Demand(np.zeros(6)), _legs_at(platform, np.zeros(6))).feedforward_a
    assert np.all(ff['rigid'] > 0.0)                   # carries the weight
    assert np.all(ff['enhanced'] > ff['rigid'])         # plus the legs' weight
    assert np.all(np.abs(ff['exact'] - ff['enhanced']) < 0.2 * ff['rigid'])
    from stewart_model import feedforward
    for model in FEEDFORWARD_MODELS:    # every model of the model's one list, as the model says
        np.testing.assert_allclose(
            ff[model], feedforward(platform, np.zeros(6), np.zeros(6), np.zeros(6),
                                   model).current_a, rtol=1e-12, atol=1e-12)


def test_feedback_is_eq_33_on_the_first_step(params, platform):
    ctrl = _ctrl(platform, params, feedforward_model='none')
    legs = _legs_at(platform, POSE, offset_m=-0.001)      # legs 1 mm short
    velocity = np.asarray(legs.velocity_m_s) - 0.01       # and 10 mm/s slow
    cmd = ctrl.step(0.0, Demand(POSE, TWIST, ACCEL),
                    LegMeasurement(legs.length_m, velocity, legs.force_n))
    kin = inverse_kinematics(platform, POSE, TWIST)
    c = ctrl.config
    expected = (c.kp_a_per_m * 0.001 + c.ki_a_per_m_s * 0.001 * c.nominal_dt_s
                + c.kd_a_s_per_m * (kin.length_rates_m_s - velocity))
    np.testing.assert_allclose(cmd.feedback_a, expected, rtol=1e-9)
    np.testing.assert_allclose(cmd.total_a, expected, rtol=1e-9)


def test_dt_is_the_step_time(params, platform):
    ctrl = _ctrl(platform, params, feedforward_model='none', kp_a_per_m=0.0, kd_a_s_per_m=0.0)
    legs = _legs_at(platform, np.zeros(6), offset_m=-0.001)
    ctrl.step(0.0, Demand(np.zeros(6)), legs)
    cmd = ctrl.step(0.005, Demand(np.zeros(6)), legs)
    np.testing.assert_allclose(cmd.pid_integral_a, 2700.0 * 0.001 * (0.001 + 0.005))


def test_saturation_is_clipped_and_reported(params, platform):
    ctrl = _ctrl(platform, params, feedforward_model='none')
    cmd = ctrl.step(0.0, Demand(np.zeros(6)), _legs_at(platform, np.zeros(6), offset_m=-0.1))
    limit = platform.actuator.current_limit_a
    np.testing.assert_array_equal(cmd.total_a, np.full(6, limit))
    assert cmd.saturated.all() and cmd.saturation_events == 1
    assert np.all(cmd.feedback_a > limit)                 # reported before saturation
    for k in range(1, 200):                               # anti-windup: integral stays put
        cmd = ctrl.step(k * 1e-3, Demand(np.zeros(6)),
                        _legs_at(platform, np.zeros(6), offset_m=-0.1))
    np.testing.assert_array_equal(cmd.pid_integral_a, np.zeros(6))


def test_pose_estimate_by_forward_kinematics(params, platform):
    ctrl = _ctrl(platform, params)
    cmd = ctrl.step(0.0, Demand(np.zeros(6)), _legs_at(platform, POSE))
    est = cmd.pose_estimate
    assert est.converged and est.valid and est.iterations >= 1
    np.testing.assert_allclose(est.pose, POSE, atol=1e-9)
    assert est.residual_m < 1e-9 and 1.0 < est.jacobian_condition < 10.0
    cmd = ctrl.step(1e-3, Demand(np.zeros(6)), _legs_at(platform, POSE + 1e-5))
    assert cmd.pose_estimate.iterations <= 3             # warm start


@pytest.mark.parametrize('bad', [
    Demand(np.array([0.0, 0.0, math.nan, 0.0, 0.0, 0.0])),
    Demand(np.zeros(6), np.array([0.0, math.inf, 0, 0, 0, 0])),
    Demand(np.zeros(5)),
    Demand(np.array([0.0, 0.0, 0.6, 0.0, 0.0, 0.0])),          # beyond the stroke
])
def test_bad_demand_holds_the_last_valid_at_rest(params, platform, bad):
    ctrl = _ctrl(platform, params)
    good = Demand(POSE, TWIST, ACCEL)
    legs = _legs_at(platform, POSE)
    first = ctrl.step(0.0, good, legs)
    assert first.demand_valid and first.events == ()
    held = ctrl.step(1e-3, bad, legs)
    assert not held.demand_valid and held.rejected_demands == 1
    assert len(held.events) == 1 and 'holding the last valid demand' in held.events[0]
    np.testing.assert_array_equal(held.demand.pose, POSE)
    np.testing.assert_array_equal(held.demand.twist, np.zeros(6))
    np.testing.assert_array_equal(held.demand.accel, np.zeros(6))
    np.testing.assert_allclose(held.demanded_length_m, first.demanded_length_m)
    np.testing.assert_array_equal(held.demanded_velocity_m_s, np.zeros(6))
    assert np.all(np.isfinite(held.total_a))
    again = ctrl.step(2e-3, bad, legs)                    # reported once per episode
    assert again.events == () and again.rejected_demands == 2
    back = ctrl.step(3e-3, good, legs)
    assert back.demand_valid and back.events == ('valid demands again',)


def test_near_singular_demand_is_rejected(params, platform):
    ctrl = _ctrl(platform, params, demand_condition_limit=1.5)   # neutral is ~2.6
    cmd = ctrl.step(0.0, Demand(np.zeros(6)), _legs_at(platform, np.zeros(6)))
    assert not cmd.demand_valid and 'singularity' in cmd.events[0]
    np.testing.assert_allclose(cmd.demanded_length_m, platform.neutral_lengths_m)


def test_stale_legs_stop_the_feedback(params, platform):
    ctrl = _ctrl(platform, params, legstate_timeout_s=0.01)
    legs = _legs_at(platform, np.zeros(6), offset_m=-0.002)
    fresh = ctrl.step(0.0, Demand(np.zeros(6)), legs)
    assert fresh.legs_fresh and np.all(fresh.feedback_a > 0)
    still = ctrl.step(0.005, Demand(np.zeros(6)), None)      # within the timeout
    assert still.legs_fresh and np.all(still.feedback_a > 0)
    stale = ctrl.step(0.02, Demand(np.zeros(6)), None)
    assert not stale.legs_fresh
    assert 'feedback stopped' in stale.events[0]
    np.testing.assert_array_equal(stale.feedback_a, np.zeros(6))
    np.testing.assert_allclose(stale.total_a, stale.feedforward_a)
    integral = stale.pid_integral_a
    assert ctrl.step(0.03, Demand(np.zeros(6)), None).events == ()
    back = ctrl.step(0.04, Demand(np.zeros(6)), legs)
    assert back.legs_fresh and 'feedback resumed' in back.events[0]
    assert np.all(back.pid_integral_a > integral)


def test_stale_zero_action_and_non_finite_legs(params, platform):
    ctrl = _ctrl(platform, params, legstate_timeout_s=0.01, stale_action='zero')
    bad = LegMeasurement(np.full(6, math.nan), np.zeros(6), np.zeros(6))
    cmd = ctrl.step(0.0, Demand(np.zeros(6)), bad)        # never a valid measurement
    assert not cmd.legs_fresh
    assert any('non-finite' in e for e in cmd.events)
    np.testing.assert_array_equal(cmd.total_a, np.zeros(6))
    assert not cmd.saturated.any()


def test_stale_zero_action_still_reports_the_feedforward(params, platform):
    """Under ``zero`` the command is 0 A, and feedforward_a is c^(f) as documented (#27)."""
    legs = _legs_at(platform, np.zeros(6))
    for_ff = _ctrl(platform, params, legstate_timeout_s=0.01)
    for_zero = _ctrl(platform, params, legstate_timeout_s=0.01, stale_action='zero')
    for ctrl in (for_ff, for_zero):
        ctrl.step(0.0, Demand(np.zeros(6)), legs)
    ff, zero = (ctrl.step(0.05, Demand(np.zeros(6)), None) for ctrl in (for_ff, for_zero))
    assert not ff.legs_fresh and not zero.legs_fresh
    np.testing.assert_array_equal(ff.total_a, ff.feedforward_a)    # feedforward only
    assert np.all(ff.feedforward_a > 0.0)                          # holds the platform up
    np.testing.assert_array_equal(zero.feedforward_a, ff.feedforward_a)
    np.testing.assert_array_equal(zero.total_a, np.zeros(6))
    np.testing.assert_array_equal(zero.feedback_a, np.zeros(6))


def test_configuration_is_validated(params, platform):
    ctrl = _ctrl(platform, params)
    with pytest.raises(ParameterError,
                       match="'none', 'rigid', 'enhanced', 'enhanced_paper', 'exact'"):
        ctrl.set_feedforward_model('magic')
    with pytest.raises(ParameterError, match='kp_a_per_m'):
        ctrl.reconfigure(kp_a_per_m=-1.0)
    with pytest.raises(ParameterError, match='unknown controller setting'):
        ctrl.reconfigure(kp=1.0)
    with pytest.raises(ParameterError, match='stale_action'):
        ControllerConfig.from_params(params, stale_action='panic')
    assert ctrl.config.feedforward_model == 'enhanced'     # nothing changed
    ctrl.reconfigure(feedforward_model='rigid', kp_a_per_m=100.0)
    assert ctrl.config.feedforward_model == 'rigid'
    legs = _legs_at(platform, np.zeros(6), offset_m=-0.001)
    cmd = ctrl.step(0.0, Demand(np.zeros(6)), legs)
    assert cmd.feedforward_model == 'rigid'
    np.testing.assert_allclose(cmd.feedback_a, 100.0 * 0.001 + 2700.0 * 0.001 * 1e-3)


def test_time_going_back_resets(params, platform):
    ctrl = _ctrl(platform, params)
    legs = _legs_at(platform, np.zeros(6), offset_m=-0.001)
    for k in range(10):
        ctrl.step(k * 1e-3, Demand(np.zeros(6)), legs)
    cmd = ctrl.step(0.0, Demand(np.zeros(6)), legs)
    assert 'controller reset' in cmd.events[0]
    np.testing.assert_allclose(cmd.pid_integral_a, 2700.0 * 0.001 * 1e-3)


def test_deterministic(params, platform):
    def run():
        ctrl = _ctrl(platform, params, coupling_compensation=True)
        out = []
        for k in range(50):
            pose = np.array([0, 0, 0, 0.1 * math.sin(k * 0.01), 0, 0])
            cmd = ctrl.step(k * 1e-3, Demand(pose), _legs_at(platform, 0.99 * pose))
            out.append(cmd.total_a)
        return np.array(out)
    np.testing.assert_array_equal(run(), run())


def test_encoder_offsets_of_the_controllers_platform_are_removed_from_the_measurement(params):
    """Check that a controller with encoder zero offsets corrects the measured lengths.

    A calibrated platform file with encoder zero offsets: the controller commands what a
    nominal controller commands from true lengths.
    """
    from stewart_model import build_platform, params_from_dict, params_to_dict

    offsets = [0.002, -0.001, 0.0005, 0.0, -0.003, 0.0015]
    data = params_to_dict(params)
    data['sensors'] = {'encoder_offset_m': offsets}
    calibrated = build_platform(params_from_dict(data))
    nominal = build_platform(params)
    a = Controller(nominal, ControllerConfig.from_params(params))
    b = Controller(calibrated, ControllerConfig.from_params(params))
    pose = np.array([0.0, 0.0, 0.02, 0.01, 0.0, 0.0])
    true_lengths = nominal.neutral_lengths_m + 0.001
    for k in range(5):
        t = k * 1e-3
        ca = a.step(t, Demand(pose), LegMeasurement(true_lengths, np.zeros(6)))
        cb = b.step(t, Demand(pose), LegMeasurement(true_lengths + offsets, np.zeros(6)))
        np.testing.assert_array_equal(ca.total_a, cb.total_a)
    assert np.any(ca.feedback_a != 0.0)


def test_a_rejected_demand_is_reported_in_plain_numbers(params, platform):
    """The hold reason shows the demand as plain numbers, never a numpy repr (fuzzing found it)."""
    ctrl = _ctrl(platform, params)
    bad = Demand(np.array([0.0, 0.0, -1.0, math.nan, math.nan, math.nan]))
    cmd = ctrl.step(0.0, bad, _legs_at(platform, np.zeros(6)))
    text = ' '.join(cmd.events)
    assert 'non-finite or malformed demand' in text and 'nan' in text
    assert 'array(' not in text, text


def test_estimate_condition_limit_decides_when_an_estimate_is_singular(params, platform):
    """The estimate's singularity threshold is a setting (default forward_kinematics' 1e6)."""
    legs = _legs_at(platform, np.zeros(6))
    default = _ctrl(platform, params).step(0.0, Demand(np.zeros(6)), legs)
    assert default.pose_estimate.converged and default.events == ()
    cond = default.pose_estimate.jacobian_condition                # ~2.3 at neutral
    strict = _ctrl(platform, params, estimate_condition_limit=0.5 * cond)
    cmd = strict.step(0.0, Demand(np.zeros(6)), legs)
    assert not cmd.pose_estimate.converged and not cmd.pose_estimate.valid
    assert any('forward kinematics did not converge' in e for e in cmd.events)
    with pytest.raises(ParameterError,
                       match='estimate_condition_limit: must be a finite number > 1'):
        ControllerConfig.from_params(params, estimate_condition_limit=1.0)

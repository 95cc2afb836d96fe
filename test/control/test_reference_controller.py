"""The compiled controller step held to the plain-numpy reference of the law (issue #22 item 4).

``stewart_control.reference`` is written from the paper (eqs 32-33) and docs/CONTROLLER.md,
not from the compiled source; these tests run both on the same randomized sequences of
demands, leg readings, configurations, resets and clocks and compare every published field
of every step.

Tolerance: ``|compiled - reference| <= RTOL * max(1, max|reference|) + ATOL`` per vector.
Both sides run the same model kernels (feedforward, forward kinematics); what differs is
summation order and FMA use in the compensation (``J diag(I, E) delta``, the twist solve,
numpy's BLAS against the compiled loops): ~1e-16 relative on ``dl``, ``dv`` [m, m/s], which
the leg gains (<= 1e5 A/m here, times ``1 + k_task_p``) turn into <= ~1e-10 A. RTOL 1e-9 with
ATOL 1e-9 [A, m, rad] covers that with margin (measured over 12 such runs: <= 1.4e-11 A in the
currents, 3.5e-18 m in ``dl``, every other field bit-identical) and is still ~8 orders below
any rule change (a mask, a freeze or a clip that differs moves currents by mA to A). Masks,
flags, counters and event kinds must be equal.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stewart_control.controller import Controller, ControllerConfig
from stewart_control.reference import ReferenceController
from stewart_model import (euler_rate_matrix, feedforward, leg_jacobian, leg_lengths,
                           pose_accels_to_accel, pose_rates_to_twist)

RTOL = 1e-9
ATOL = 1e-9

VECTORS = ('total_a', 'feedforward_a', 'feedback_a', 'demanded_length_m',
           'demanded_velocity_m_s', 'demanded_force_n', 'length_correction_m',
           'pose_correction', 'demand_pose', 'demand_twist', 'demand_accel', 'estimate_pose',
           'pid_integral_a')
MASKS = ('saturated', 'compensated_dofs')
SCALARS = ('demand_valid', 'legs_fresh', 'estimate_valid', 'estimate_converged',
           'saturation_events', 'rejected_demands')
# Event texts of Controller._events -> the reference's event names (first matching prefix).
EVENT_KINDS = (('time went back', 'time_back'), ('valid demands again', 'demand_end'),
               ('leg measurements valid again', 'legs_end'),
               ('leg measurements fresh again', 'stale_end'),
               ('forward kinematics converging again', 'fk_end'),
               ('feedforward model working again', 'ff_end'),
               ('non-finite or malformed leg', 'legs'), ('no valid leg measurement', 'stale'),
               ('forward kinematics did not converge', 'fk'), ('feedforward model', 'ff'))


def event_kinds(texts):
    kinds = []
    for text in texts:
        kinds.append(next((k for p, k in EVENT_KINDS if text.startswith(p)), 'demand'))
    return sorted(kinds)


def assert_step_equal(out, ref, k, worst):
    """Compare one step of StepOutput with ReferenceOutput; record the worst deviation."""
    for name in VECTORS:
        a, b = np.asarray(getattr(out, name), float), np.asarray(getattr(ref, name), float)
        dev = float(np.max(np.abs(a - b)))
        worst[name] = max(worst.get(name, 0.0), dev)
        bound = RTOL * max(1.0, float(np.max(np.abs(b)))) + ATOL
        assert dev <= bound, f'step {k}: {name} {a.tolist()} != reference {b.tolist()}'
    for name in MASKS:
        assert np.array_equal(getattr(out, name), getattr(ref, name)), f'step {k}: {name}'
    for name in SCALARS:
        assert getattr(out, name) == getattr(ref, name), f'step {k}: {name}'
    assert event_kinds(out.events) == sorted(ref.events), f'step {k}: events'


# ------------------------------------------------------------------ randomized sequences
def smooth_demand(rng, n):
    """Return a smooth profile: offsets (yaw/pitch up to 3 deg) plus sines in random DOFs."""
    offset = np.zeros(6)
    offset[3:] = rng.uniform(-0.05, 0.05, 3) * rng.integers(0, 2, 3)
    amp = rng.uniform(0.0, 1.0, 6) * rng.integers(0, 2, 6) * np.array([.02, .02, .02, .1, .1, .1])
    freq_hz = rng.uniform(0.5, 3.0, 6)

    def at(t_s):
        w = 2.0 * np.pi * freq_hz
        pose = offset + amp * np.sin(w * t_s)
        rates = amp * w * np.cos(w * t_s)
        accels = -amp * w * w * np.sin(w * t_s)
        return pose, pose_rates_to_twist(pose, rates), pose_accels_to_accel(pose, rates, accels)
    return at


def scenario(platform, seed, n, uneven, bad):
    """Return the steps ``(t_s, pose, twist, accel, length_m, velocity_m_s, action)``."""
    rng = np.random.default_rng(seed)
    at = smooth_demand(rng, n)
    sway = rng.normal(0.0, 5e-4, 6)
    steps, t_s = [], 0.0
    for k in range(n):
        if k:
            t_s += 1e-3 * (rng.uniform(0.3, 2.0) if uneven else 1.0)
        if bad and k == n // 2:
            t_s -= 0.02                       # time going back: a plant reset
        pose, twist, accel = at(t_s)
        true = pose + sway * math.sin(7.0 * t_s) + rng.normal(0.0, 2e-5, 6)
        length, velocity = leg_lengths(platform, true), leg_jacobian(platform, true) @ twist
        action = None
        if bad:
            pose, length, velocity, action = corrupt(rng, k, n, pose, length, velocity)
        steps.append((t_s, pose, twist, accel, length, velocity, action))
    return steps


def corrupt(rng, k, n, pose, length, velocity):
    """Return bad input in windows: bad or missing demands, legs NaN or missing; a reset."""
    u = rng.random()
    if k < 0.03 * n:
        pose = np.full(6, np.nan)             # rejected first: the neutral pose is held
    if 0.15 * n <= k < 0.25 * n:
        pose = None if u < 0.3 else (np.full(6, np.nan) if u < 0.6 else
                                     np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0]))
    if 0.3 * n <= k < 0.35 * n:
        length = length.copy()
        length[int(rng.integers(6))] = np.nan
    if k < 0.05 * n or (0.6 * n <= k < 0.75 * n and u < 0.8):
        length = velocity = None              # a gap longer than a short timeout: stale
    action = 'reset' if k == int(0.7 * n) else None   # inside the stale window
    return pose, length, velocity, action


def run_both(platform, config, steps, changes=None):
    """Run compiled and reference over the steps; return the worst deviation per field."""
    ctrl, ref = Controller(platform, config), ReferenceController(platform, config)
    worst = {}
    for k, (t_s, pose, twist, accel, length, velocity, action) in enumerate(steps):
        if action == 'reset':
            ctrl.reset()
            ref.reset()
        if changes and k in changes:
            ctrl.reconfigure(**changes[k])
            ref.reconfigure(**changes[k])
        out = ctrl.step_arrays(t_s, pose, twist, accel, length, velocity, monitor=False)
        assert_step_equal(out, ref.step(t_s, pose, twist, accel, length, velocity), k, worst)
    return worst


CONFIGS = st.fixed_dictionaries({
    'feedforward_model': st.sampled_from(['none', 'rigid', 'enhanced', 'enhanced_paper']),
    'coupling_compensation': st.booleans(),
    'compensation_dofs': st.sampled_from(['undemanded', 'all']),
    'gain_scale': st.sampled_from([0.3, 1.0, 3.0, 100.0]),   # 100: saturation is hit
    'k_task_p': st.sampled_from([0.0, 4.0, 10.0]),
    'k_task_i_per_s': st.sampled_from([0.0, 20.0, 200.0]),
    'stale_action': st.sampled_from(['feedforward', 'zero']),
    'legstate_timeout_s': st.sampled_from([0.0025, 0.1]),
    'demand_condition_limit': st.sampled_from([2.62, 100.0]),  # 2.62: near-neutral rejected
    'demand_stroke_margin_m': st.sampled_from([0.0, 0.05]),
})


def make_config(platform, d):
    c = platform.params.control
    g = d['gain_scale']
    fields = {k: v for k, v in d.items() if k != 'gain_scale'}
    return ControllerConfig.from_params(
        platform.params, kp_a_per_m=g * c.kp_a_per_m, ki_a_per_m_s=g * c.ki_a_per_m_s,
        kd_a_s_per_m=g * c.kd_a_s_per_m, **fields)


@settings(max_examples=30, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(d=CONFIGS, seed=st.integers(0, 2**31), uneven=st.booleans(), bad=st.booleans())
def test_compiled_step_equals_reference(platform, d, seed, uneven, bad):
    steps = scenario(platform, seed, 80, uneven, bad)
    # switching compensation off mid-run (and on again) must zero the task integral
    changes = {50: {'coupling_compensation': False}, 60: {'coupling_compensation': True}} \
        if d['coupling_compensation'] and seed % 2 else None
    run_both(platform, make_config(platform, d), steps, changes)


@pytest.mark.parametrize('stale_action', ['feedforward', 'zero'])
def test_exact_feedforward_equals_reference(platform, stale_action):
    """The ``exact`` model (compiled in the step; the reference: numpy), bad input included."""
    config = ControllerConfig.from_params(
        platform.params, feedforward_model='exact', coupling_compensation=True,
        stale_action=stale_action, legstate_timeout_s=0.0025)
    run_both(platform, config, scenario(platform, 7, 40, True, True))


def test_encoder_offsets_equal_reference(params):
    """A calibrated platform file: both subtract its encoder offsets before any use."""
    from stewart_model import build_platform, params_from_dict, params_to_dict
    data = params_to_dict(params)
    data['sensors'] = {'encoder_offset_m': [0.002, -0.001, 0.0005, 0.0, -0.003, 0.0015]}
    calibrated = build_platform(params_from_dict(data))
    config = ControllerConfig.from_params(params, coupling_compensation=True)
    steps = [(t_s, pose, twist, accel, None if length is None else
              length + calibrated.encoder_offsets_m, velocity, action)
             for t_s, pose, twist, accel, length, velocity, action
             in scenario(calibrated, 11, 60, True, False)]
    run_both(calibrated, config, steps)


def test_closed_loop_with_plant_core_equals_reference(platform):
    """A few hundred steps of the exact plant driven by the compiled law, the reference alongside.

    The reference gets the same measurements and must give the same command each step (its
    own command is not applied: the loop is the compiled one, the reference is the check).
    """
    from stewart_sim.plant.core import PlantCore
    plant = PlantCore(platform, dt_s=1e-3)
    config = ControllerConfig.from_params(platform.params, coupling_compensation=True)
    ctrl, ref = Controller(platform, config), ReferenceController(platform, config)
    at = lambda t_s: roll_at_offset(t_s, yaw_rad=math.radians(2.0), pitch_rad=0.0)  # noqa: E731
    meas, worst = plant.measurement, {}
    for k in range(300):
        t_s = meas.time_s
        pose, twist, accel = at(t_s)
        out = ctrl.step_arrays(t_s, pose, twist, accel, meas.length_m, meas.velocity_m_s)
        assert_step_equal(out, ref.step(t_s, pose, twist, accel, meas.length_m,
                                        meas.velocity_m_s), k, worst)
        meas = plant.step(out.total_a)
    assert ctrl.demanded_dofs == ('roll',)


# ------------------------------------------------------------------ the compensation itself
def roll_at_offset(t_s, yaw_rad, pitch_rad, amp_rad=math.radians(13.0), freq_hz=0.25):
    """Return the paper's 13 deg, 0.25 Hz roll about a yaw / pitch offset (only roll moves)."""
    w = 2.0 * math.pi * freq_hz
    pose = np.array([0.0, 0.0, 0.0, amp_rad * math.sin(w * t_s), pitch_rad, yaw_rad])
    rates = np.array([0.0, 0.0, 0.0, amp_rad * w * math.cos(w * t_s), 0.0, 0.0])
    accels = np.array([0.0, 0.0, 0.0, -amp_rad * w * w * math.sin(w * t_s), 0.0, 0.0])
    return pose, pose_rates_to_twist(pose, rates), pose_accels_to_accel(pose, rates, accels)


def test_compensation_is_the_jacobian_map_of_delta_and_nu(platform):
    """Check dl = J(pose_d) diag(I, E(rpy_d)) delta and dv = J(pose_d) nu (numpy.linalg.solve).

    With k_p = k_i = 0 the feedback is ``k_D (v_d + dv - v)``, so ``dv`` is read back from the
    published ``feedback_a``; ``nu = k_task_p S (V_d - J(est)^-1 v)`` with numpy.linalg.solve.
    """
    kd = 44.0
    config = ControllerConfig.from_params(
        platform.params, kp_a_per_m=0.0, ki_a_per_m_s=0.0, kd_a_s_per_m=kd,
        coupling_compensation=True, compensation_dofs='all')
    ctrl = Controller(platform, config)
    rng = np.random.default_rng(3)
    checked = 0
    for k in range(40):
        t_s = 1e-3 * k
        pose, twist, accel = roll_at_offset(t_s, math.radians(8.0), math.radians(6.0))
        true = pose + rng.normal(0.0, 1e-3, 6)
        velocity = leg_jacobian(platform, true) @ twist + rng.normal(0.0, 1e-3, 6)
        out = ctrl.step_arrays(t_s, pose, twist, accel, leg_lengths(platform, true), velocity)
        if not (out.estimate_valid and out.legs_fresh):
            continue
        J_d = leg_jacobian(platform, out.demand_pose)
        T = np.eye(6)
        T[3:, 3:] = euler_rate_matrix(out.demand_pose[3:])
        np.testing.assert_allclose(out.length_correction_m, J_d @ T @ out.pose_correction,
                                   rtol=0, atol=1e-15)
        v_est = np.linalg.solve(leg_jacobian(platform, out.estimate_pose), velocity)
        nu = config.k_task_p * (out.demand_twist - v_est)
        dv = out.feedback_a / kd - out.demanded_velocity_m_s + velocity
        np.testing.assert_allclose(dv, J_d @ nu, rtol=1e-9, atol=1e-12)
        assert np.abs(out.pose_correction).max() > 1e-5   # the correction is not trivially 0
        checked += 1
    assert checked >= 35


# ------------------------------------------------------------------ issue #27
@pytest.mark.parametrize('yaw_deg, pitch_deg', [(2.0, 0.0), (0.0, 2.0), (-3.0, 4.0)])
def test_pure_roll_at_an_offset_demands_roll_only(platform, yaw_deg, pitch_deg):
    """#27: the rate test is on the Euler-angle rates, so pitch and yaw stay compensated.

    A pure roll about a yaw offset has a world omega_y = sin(yaw) roll' (and a pitch offset a
    world omega_z = -sin(pitch) roll'); neither is a pitch or yaw rate.
    """
    config = ControllerConfig.from_params(platform.params, coupling_compensation=True)
    ctrl = Controller(platform, config)
    for k in range(200):
        t_s = 1e-3 * k
        pose, twist, accel = roll_at_offset(t_s, math.radians(yaw_deg), math.radians(pitch_deg))
        out = ctrl.step_arrays(t_s, pose, twist, accel, leg_lengths(platform, pose),
                               leg_jacobian(platform, pose) @ twist)
    assert ctrl.demanded_dofs == ('roll',)
    assert out.compensated_dofs.tolist() == [True, True, True, False, True, True]


def test_stale_zero_commands_zero_and_reports_the_feedforward(platform):
    """#27: under ``stale_action: zero`` the command is 0 A and ``feedforward_a`` is c^(f)."""
    config = ControllerConfig.from_params(platform.params, stale_action='zero',
                                          legstate_timeout_s=0.005)
    ctrl = Controller(platform, config)
    pose = np.array([0.01, 0.0, 0.02, 0.05, 0.0, 0.0])
    ctrl.step_arrays(0.0, pose, None, None, leg_lengths(platform, pose), np.zeros(6))
    for k in range(1, 10):
        out = ctrl.step_arrays(1e-3 * k, pose)
    assert not out.legs_fresh
    np.testing.assert_array_equal(out.total_a, 0.0)
    expected = feedforward(platform, pose, np.zeros(6), np.zeros(6), 'enhanced').current_a
    np.testing.assert_allclose(out.feedforward_a, expected, rtol=1e-11, atol=1e-12)
    assert np.abs(out.feedforward_a).min() > 0.1   # gravity: c^(f) is far from zero

"""PID of eq 33: the discrete law against closed forms, anti-windup, gain validation."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from stewart_control.pid import PID, PIDGains
from stewart_model.errors import InvalidInputError, ParameterError

# Leg-like plant: reflected mass ~525 kg, ~628 N/A (PARAMETERS.md), so b = 1.2 (m/s^2)/A.
B_M_S2_PER_A = 628.0 / 525.0
GAINS = PIDGains(870.0, 2700.0, 44.0)
DT_S = 1.0e-3


def _simulate_pid(gains: PIDGains, steps: int, ref_m: float = 0.01,
                  limit_a: float = math.inf) -> np.ndarray:
    """Double integrator x'' = b u with u held over each step (exact ZOH), PID in the loop."""
    pid = PID(gains, n=1)
    x = v = 0.0
    out = np.empty(steps)
    for k in range(steps):
        out[k] = x
        u = pid.update([ref_m - x], [0.0 - v], DT_S, limit_a=limit_a).output_a[0]
        u = min(max(u, -limit_a), limit_a)
        x, v = x + v * DT_S + 0.5 * B_M_S2_PER_A * u * DT_S ** 2, v + B_M_S2_PER_A * u * DT_S
    return out


def test_discrete_law_matches_closed_loop_state_space():
    """Bit-level check of the documented law: backward-Euler integral, D on velocity error."""
    kp, ki, kd, b, h = GAINS.kp_a_per_m, GAINS.ki_a_per_m_s, GAINS.kd_a_s_per_m, B_M_S2_PER_A, DT_S
    ref = 0.01
    # State z_k = (x_k, v_k, I_{k-1}); I_k = I_{k-1} + ki h (r - x_k); u_k = kp e + I_k - kd v_k.
    # u_k = (kp + ki h)(r - x_k) + I_{k-1} - kd v_k
    ku = np.array([-(kp + ki * h), -kd, 1.0])
    kr = kp + ki * h
    a_ol = np.array([[1.0, h, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    b_u = np.array([0.5 * b * h * h, b * h, 0.0])
    a_cl = a_ol + np.outer(b_u, ku)
    a_cl[2] += np.array([-ki * h, 0.0, 0.0])
    b_r = b_u * kr + np.array([0.0, 0.0, ki * h])
    z = np.zeros(3)
    expected = []
    for _ in range(3000):
        expected.append(z[0])
        z = a_cl @ z + b_r * ref
    np.testing.assert_allclose(_simulate_pid(GAINS, 3000, ref), expected, rtol=0, atol=1e-14)


def test_step_response_close_to_continuous_closed_loop():
    """At 1 kHz the discrete loop follows the continuous PID / double-integrator step response."""
    kp, ki, kd, b = GAINS.kp_a_per_m, GAINS.ki_a_per_m_s, GAINS.kd_a_s_per_m, B_M_S2_PER_A
    # X/R = b (kp s + ki) / (s^3 + b kd s^2 + b kp s + b ki): D acts on -v only (v_d = 0).
    system = signal.lti([b * kp, b * ki], [1.0, b * kd, b * kp, b * ki])
    steps = 3000
    t = np.arange(steps) * DT_S
    _, y = signal.step(system, T=t)
    ref = 0.01
    x = _simulate_pid(GAINS, steps, ref)
    assert np.max(np.abs(x / ref - y)) < 0.02          # O(dt) discretisation difference
    assert abs(x[-1] / ref - 1.0) < 0.01                # integral action: no steady error
    assert x.max() / ref > 1.0                          # the zero of kp s + ki overshoots


def test_without_integral_a_constant_load_leaves_the_static_error():
    """PD only against a constant disturbance: error = load / kp (checks k_i really is k_i)."""
    pid = PID(PIDGains(870.0, 0.0, 44.0), n=1)
    x = v = 0.0
    load_a = -2.0                                   # a constant current-equivalent load
    for _ in range(5000):
        u = pid.update([0.0 - x], [0.0 - v], DT_S).output_a[0] + load_a
        x, v = x + v * DT_S + 0.5 * B_M_S2_PER_A * u * DT_S ** 2, v + B_M_S2_PER_A * u * DT_S
    assert x == pytest.approx(load_a / 870.0, rel=1e-3)


def test_conditional_integration_holds_the_integral_under_saturation():
    pid = PID(GAINS, n=2)
    free = PID(GAINS, n=2)
    for _ in range(500):
        out = pid.update([0.1, 0.1], [0.0, 0.0], DT_S, offset_a=[0.0, 0.0], limit_a=30.0)
        free.update([0.1, 0.1], [0.0, 0.0], DT_S)
    # kp e = 87 A > 30 A: integrating would push further into saturation, so it is held.
    np.testing.assert_array_equal(pid.integral_a, [0.0, 0.0])
    assert not out.integrating.any()
    assert free.integral_a[0] == pytest.approx(2700.0 * 0.1 * 0.5, rel=1e-9)
    # Reversing error unwinds at once (the update points back into the linear range).
    out = pid.update([-0.001, -0.001], [0.0, 0.0], DT_S, limit_a=30.0)
    assert out.integrating.all()
    assert pid.integral_a[0] == pytest.approx(-2700.0 * 0.001 * DT_S)


def test_integral_limit_bounds_the_integral():
    pid = PID(PIDGains(0.0, 2700.0, 0.0, integral_limit_a=5.0), n=1)
    for _ in range(10000):
        pid.update([0.01], [0.0], DT_S)
    assert pid.integral_a[0] == pytest.approx(5.0)


def test_gain_change_is_bumpless():
    pid = PID(GAINS, n=1)
    for _ in range(100):
        pid.update([0.01], [0.0], DT_S)
    before = pid.update([0.0], [0.0], 0.0).output_a[0]
    pid.set_gains(PIDGains(870.0, 10.0, 44.0))
    after = pid.update([0.0], [0.0], 0.0).output_a[0]
    assert before == after != 0.0


@pytest.mark.parametrize('field, value', [('kp_a_per_m', -1.0), ('ki_a_per_m_s', math.nan),
                                          ('kd_a_s_per_m', math.inf)])
def test_bad_gains_are_rejected_by_name(field, value):
    kwargs = dict(kp_a_per_m=1.0, ki_a_per_m_s=1.0, kd_a_s_per_m=1.0)
    kwargs[field] = value
    with pytest.raises(ParameterError, match=field):
        PIDGains(**kwargs)
    with pytest.raises(ParameterError, match='integral_limit_a'):
        PIDGains(1.0, 1.0, 1.0, integral_limit_a=0.0)


def test_non_finite_inputs_raise():
    pid = PID(GAINS, n=1)
    with pytest.raises(InvalidInputError, match='error_m'):
        pid.update([math.nan], [0.0], DT_S)
    with pytest.raises(InvalidInputError, match='dt_s'):
        pid.update([0.0], [0.0], -1.0)
